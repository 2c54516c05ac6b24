find_package(CLI11 REQUIRED)
argraph_executable(calibrator SOURCES main.cpp commands.cpp LIBS argraph::calib argraph::scene CLI11::CLI11)

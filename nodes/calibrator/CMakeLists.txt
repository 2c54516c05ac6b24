find_package(CLI11 REQUIRED)
# The bus node mode (`calibrator node`) needs the node runtime; without it (a build limited to
# some components) the tool is file-only.
if(TARGET argraph::node AND TARGET argraph::convert)
  argraph_executable(calibrator
    SOURCES main.cpp commands.cpp bus_mode.cpp
    LIBS argraph::calib argraph::scene argraph::node argraph::convert argraph::msgs CLI11::CLI11)
  target_compile_definitions(calibrator PRIVATE ARGRAPH_CALIBRATOR_NODE=1)
else()
  argraph_executable(calibrator SOURCES main.cpp commands.cpp LIBS argraph::calib argraph::scene CLI11::CLI11)
endif()

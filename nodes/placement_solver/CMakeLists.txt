find_package(CLI11 CONFIG REQUIRED)
argraph_executable(placement_solver
  SOURCES main.cpp offline.cpp bus_mode.cpp
  LIBS argraph::placement argraph::scene argraph::node argraph::convert argraph::msgs CLI11::CLI11)

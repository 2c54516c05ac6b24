find_package(CLI11 CONFIG REQUIRED)
argraph_executable(placement_solver
  SOURCES main.cpp offline.cpp
  LIBS argraph::placement argraph::scene CLI11::CLI11)

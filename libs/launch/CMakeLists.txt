find_package(yaml-cpp REQUIRED)
argraph_library(launch
  SOURCES src/launch_file.cpp src/schema.cpp src/supervisor.cpp
  PUBLIC_LIBS argraph::core
  PRIVATE_LIBS yaml-cpp Threads::Threads)
# The bus is optional: when its library is built, the supervisor removes the graph's dead
# segments after the graph stops.
if(TARGET argraph::bus)
  target_link_libraries(argraph_launch PRIVATE argraph::bus)
  target_compile_definitions(argraph_launch PRIVATE ARGRAPH_LAUNCH_HAVE_BUS=1)
endif()

argraph_library(bus
  SOURCES src/bus.cpp src/segment.cpp src/os.cpp
  PUBLIC_LIBS argraph::core Threads::Threads
  PRIVATE_LIBS rt)

# Needs the bus (recorder/player cores): skipped in builds without libs/bus.
if(NOT TARGET argraph::bus)
  return()
endif()
argraph_test(bag_process_test
  SOURCES bag_process_test.cpp
  LIBS argraph::bag argraph::msgs
  LABELS integration
  TIMEOUT 300)
# The CLI and relay executables these tests start.
if(TARGET argraph)
  add_dependencies(bag_process_test argraph)
endif()
if(TARGET relay)
  add_dependencies(bag_process_test relay)
endif()
if(TARGET bag_recorder)
  add_dependencies(bag_process_test bag_recorder)
endif()

# Multi-process tests of the bus: bus_peer is the helper process they start.
argraph_executable(bus_peer SOURCES bus_peer.cpp LIBS argraph::bus)
target_include_directories(bus_peer PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
argraph_test(test_bus_processes SOURCES test_bus_processes.cpp LIBS argraph::bus
  LABELS integration TIMEOUT 600)
target_include_directories(test_bus_processes PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_dependencies(test_bus_processes bus_peer)

# Stand-in node executables (two variants of one program, for the swap test) and the
# multi-process launch tests that run `argraph launch` on them.
foreach(variant a b)
  argraph_executable(launch_probe_${variant} SOURCES probe_node.cpp)
  target_compile_definitions(launch_probe_${variant} PRIVATE PROBE_VARIANT="${variant}")
endforeach()

if(TARGET argraph)
  argraph_test(test_launch_integration
    SOURCES test_launch_integration.cpp
    LIBS argraph::core
    LABELS integration
    TIMEOUT 120)
  add_dependencies(test_launch_integration argraph launch_probe_a launch_probe_b)
endif()

# With the bus and node runtime built: graphs of real bus nodes (nodes/relay, launch_echo).
if(TARGET argraph AND TARGET argraph::node AND TARGET relay)
  argraph_executable(launch_echo SOURCES echo_node.cpp LIBS argraph::node)
  argraph_test(test_launch_bus
    SOURCES test_launch_bus.cpp
    LIBS argraph::bus argraph::core
    LABELS integration
    TIMEOUT 180)
  add_dependencies(test_launch_bus argraph relay launch_echo)
endif()

# Needs the relay node and the argraph tool (components relay and argraph).
if(TARGET relay AND TARGET argraph)
  argraph_test(test_node_processes SOURCES test_node_processes.cpp LIBS argraph::node
               LABELS integration TIMEOUT 120)
  add_dependencies(test_node_processes relay argraph)
endif()

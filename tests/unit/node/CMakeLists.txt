argraph_test(test_node_params SOURCES test_params.cpp test_names.cpp LIBS argraph::node LABELS unit)
argraph_test(test_node_runtime SOURCES test_runtime.cpp test_reflect.cpp test_qos.cpp LIBS argraph::node LABELS unit)

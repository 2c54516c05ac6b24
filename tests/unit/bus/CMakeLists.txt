argraph_test(test_bus SOURCES test_bus.cpp LIBS argraph::bus LABELS unit)

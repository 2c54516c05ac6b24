argraph_test(test_core SOURCES test_expected.cpp LIBS argraph::core LABELS unit)

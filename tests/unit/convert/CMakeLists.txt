argraph_test(test_convert SOURCES test_convert.cpp LIBS argraph::convert LABELS unit)

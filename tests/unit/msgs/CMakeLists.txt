argraph_test(test_msgs SOURCES test_msgs.cpp LIBS argraph::msgs LABELS unit)

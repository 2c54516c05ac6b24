argraph_test(test_bus SOURCES test_bus.cpp test_typed.cpp LIBS argraph::bus argraph::msgs
  LABELS unit)

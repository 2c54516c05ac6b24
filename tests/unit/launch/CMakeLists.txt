argraph_test(test_launch
  SOURCES test_broken_files.cpp test_launch_file.cpp test_schema.cpp test_supervisor.cpp
  LIBS argraph::launch
  LABELS unit
  TIMEOUT 60)

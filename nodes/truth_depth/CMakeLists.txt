if(TARGET argraph::node)
  argraph_executable(truth_depth SOURCES main.cpp LIBS argraph::node)
endif()

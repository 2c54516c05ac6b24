argraph_executable(tracker
  SOURCES main.cpp tracker_node.cpp
  LIBS argraph::calib argraph::scene argraph::node argraph::convert argraph::msgs)

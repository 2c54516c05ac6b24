# The tracker is a bus node: it needs the node runtime (skipped in builds limited to
# components without node/bus/convert).
if(TARGET argraph::node AND TARGET argraph::convert)
  argraph_executable(tracker
    SOURCES main.cpp tracker_node.cpp
    LIBS argraph::calib argraph::scene argraph::node argraph::convert argraph::msgs)
else()
  message(STATUS "nodes/tracker skipped: needs the node and convert components")
endif()

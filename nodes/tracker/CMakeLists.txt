# The tracker is a bus node: it needs the node runtime (skipped in builds limited to
# components without node/bus/convert/bag).
# MCAP recordings of an external tracker are read with libs/bag (bag_mcap); natural-feature
# tracking comes from libs/track.
if(TARGET argraph::node AND TARGET argraph::convert AND TARGET argraph::bag_mcap AND TARGET argraph::track)
  argraph_executable(tracker
    SOURCES main.cpp tracker_node.cpp external_poses.cpp
    LIBS argraph::calib argraph::scene argraph::node argraph::convert argraph::msgs argraph::bag_mcap
      argraph::track)
else()
  message(STATUS "nodes/tracker skipped: needs the node, convert, bag and track components")
endif()

argraph_test(test_placement
  SOURCES test_depth_collider.cpp test_drop.cpp
  LIBS argraph::placement
  LABELS unit)

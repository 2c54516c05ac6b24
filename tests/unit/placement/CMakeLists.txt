find_package(ZLIB REQUIRED)
argraph_test(test_placement
  SOURCES test_depth_collider.cpp test_drop.cpp
  LIBS argraph::placement
  LABELS unit)
argraph_test(test_placement_model
  SOURCES test_model.cpp test_middlebury.cpp
  LIBS argraph::placement ZLIB::ZLIB
  LABELS unit)
if(TARGET placement_solver)
  argraph_test(test_placement_solver_cli
    SOURCES test_solver_cli.cpp
    LIBS argraph::placement argraph::scene
    LABELS unit)
  add_dependencies(test_placement_solver_cli placement_solver)
endif()

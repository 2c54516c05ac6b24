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
  argraph_test(test_placement_solver
    SOURCES test_solver_cli.cpp test_solver_bus.cpp
    LIBS argraph::placement argraph::scene argraph::node argraph::convert
    LABELS unit
    RUN_SERIAL)
  add_dependencies(test_placement_solver placement_solver)
endif()

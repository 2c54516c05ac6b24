find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
argraph_test(test_calib
  SOURCES
    test_board.cpp
    test_intrinsics.cpp
    test_stereo.cpp
    test_registration.cpp
    test_markers.cpp
    test_pointer.cpp
    test_chessboard_target.cpp
  LIBS argraph::calib argraph::scene
  LABELS unit)
if(TARGET tracker AND TARGET calibrator AND TARGET argraph::node)
  argraph_test(test_tracker_node
    SOURCES test_tracker_bus.cpp test_calibrator_bus.cpp
    LIBS argraph::calib argraph::scene argraph::node argraph::convert
    LABELS unit
    RUN_SERIAL)
  add_dependencies(test_tracker_node tracker calibrator)
endif()
if(TARGET calibrator)
  argraph_test(test_calibrator_cli
    SOURCES test_calibrator_cli.cpp
    LIBS argraph::calib argraph::scene
    LABELS unit)
  add_dependencies(test_calibrator_cli calibrator)
endif()

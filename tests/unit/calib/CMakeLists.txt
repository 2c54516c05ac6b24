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
    LIBS argraph::calib argraph::scene argraph::node argraph::convert argraph::msgs argraph::bag_mcap
    LABELS unit
    RUN_SERIAL)
  add_dependencies(test_tracker_node tracker calibrator)
  # The tracker node's external-recording reader, in process.
  argraph_test(test_external_poses
    SOURCES test_external_poses.cpp ${CMAKE_SOURCE_DIR}/nodes/tracker/external_poses.cpp
    LIBS argraph::calib argraph::convert argraph::msgs argraph::bag_mcap
    LABELS unit)
  target_include_directories(test_external_poses PRIVATE ${CMAKE_SOURCE_DIR}/nodes/tracker)
endif()
if(TARGET calibrator)
  argraph_test(test_calibrator_cli
    SOURCES test_calibrator_cli.cpp
    LIBS argraph::calib argraph::scene
    LABELS unit)
  add_dependencies(test_calibrator_cli calibrator)
endif()

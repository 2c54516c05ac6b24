find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
argraph_test(test_calib
  SOURCES
    test_board.cpp
    test_intrinsics.cpp
    test_stereo.cpp
    test_registration.cpp
    test_markers.cpp
    test_pointer.cpp
  LIBS argraph::calib argraph::scene
  LABELS unit)

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs aruco)
argraph_test(test_track
  SOURCES markerless_tracker_test.cpp
  LIBS argraph::track argraph::scene opencv_imgcodecs opencv_imgproc
  LABELS unit)
# The marker-to-features hand-over, with marker poses from libs/calib.
if(TARGET argraph::calib)
  argraph_test(test_hybrid_tracker
    SOURCES hybrid_tracker_test.cpp
    LIBS argraph::track argraph::calib argraph::scene opencv_imgcodecs opencv_imgproc opencv_aruco
    LABELS unit)
endif()

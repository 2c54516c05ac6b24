find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
argraph_test(test_track
  SOURCES markerless_tracker_test.cpp
  LIBS argraph::track argraph::scene opencv_imgcodecs opencv_imgproc
  LABELS unit)

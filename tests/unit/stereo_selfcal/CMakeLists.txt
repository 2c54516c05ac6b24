find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(ZLIB REQUIRED)
argraph_test(test_stereo_selfcal
  SOURCES self_calibration_test.cpp
  LIBS argraph::stereo argraph::calib argraph::scene opencv_imgcodecs opencv_calib3d ZLIB::ZLIB
  LABELS unit)

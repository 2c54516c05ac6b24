find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(ZLIB REQUIRED)
# The perturbed-pair tests use bench_selfcal's datasets and scoring (read in place).
argraph_test(test_stereo_selfcal
  SOURCES self_calibration_test.cpp ${CMAKE_SOURCE_DIR}/bench/stereo/datasets.cpp
          ${CMAKE_SOURCE_DIR}/bench/stereo/perturbed_pair.cpp
  LIBS argraph::stereo argraph::calib argraph::scene opencv_imgcodecs opencv_calib3d ZLIB::ZLIB
  LABELS unit)

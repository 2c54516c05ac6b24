# bench_stereo: argraph's disparity pipeline vs plain OpenCV StereoBM / StereoSGBM on real
# pairs with ground truth, plus depth-mesh decimation figures. JSON lines on stdout.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(ZLIB REQUIRED)
argraph_executable(bench_stereo
  SOURCES bench_stereo.cpp datasets.cpp
  LIBS argraph::stereo opencv_imgcodecs opencv_calib3d opencv_imgproc ZLIB::ZLIB)

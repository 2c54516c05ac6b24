find_package(OpenCV 4 REQUIRED COMPONENTS core imgcodecs)
argraph_executable(stereo_depth
  SOURCES main.cpp offline.cpp bus_mode.cpp
  LIBS argraph::stereo argraph::scene argraph::node argraph::convert argraph::msgs opencv_imgcodecs)

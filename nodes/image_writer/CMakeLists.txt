find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
argraph_executable(image_writer SOURCES main.cpp
  LIBS argraph::node argraph::convert argraph::scene opencv_imgcodecs opencv_imgproc)

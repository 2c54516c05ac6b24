find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
argraph_test(test_camera SOURCES test_camera.cpp
  LIBS argraph::camera opencv_core opencv_imgproc opencv_imgcodecs LABELS unit)

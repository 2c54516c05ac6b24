find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs aruco calib3d)
argraph_test(test_camera SOURCES test_camera.cpp
  LIBS argraph::camera opencv_core opencv_imgproc opencv_imgcodecs opencv_aruco LABELS unit)

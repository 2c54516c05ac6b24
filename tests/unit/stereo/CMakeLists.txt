find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
argraph_test(stereo_unit_test
  SOURCES disparity_test.cpp depth_test.cpp rectifier_test.cpp depth_mesh_test.cpp
          pipeline_test.cpp
  LIBS argraph::stereo opencv_imgproc opencv_imgcodecs opencv_calib3d
  LABELS unit)

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs aruco calib3d)
argraph_test(test_camera SOURCES test_camera.cpp
  LIBS argraph::camera opencv_core opencv_imgproc opencv_imgcodecs opencv_aruco LABELS unit)
# The tracker against the synthetic room's true poses, when libs/calib is built.
if(TARGET argraph::calib)
  target_link_libraries(test_camera PRIVATE argraph::calib)
  target_compile_definitions(test_camera PRIVATE ARGRAPH_HAVE_CALIB=1)
endif()

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
argraph_test(test_render
  SOURCES test_egl_context.cpp test_projection.cpp test_occlusion.cpp test_model.cpp
  LIBS argraph::render argraph::scene opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
  LABELS unit)

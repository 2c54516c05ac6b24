find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
argraph_test(test_render
  SOURCES test_egl_context.cpp test_projection.cpp test_occlusion.cpp test_model.cpp test_distortion.cpp
          test_culling.cpp test_level_of_detail.cpp test_lod_background.cpp
  LIBS argraph::render argraph::scene opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
  LABELS unit)

# The offline node, run as a process (needs the occlusion_renderer executable in this build).
if(TARGET occlusion_renderer)
  argraph_test(test_occlusion_renderer_node
    SOURCES test_occlusion_renderer_node.cpp
    LIBS argraph::scene opencv_core opencv_imgcodecs opencv_imgproc opencv_calib3d
    LABELS unit)
  add_dependencies(test_occlusion_renderer_node occlusion_renderer)
endif()

# The node in bus mode, as a process on a private graph.
if(TARGET occlusion_renderer AND TARGET argraph::node AND TARGET argraph::convert)
  argraph_test(test_occlusion_renderer_bus
    SOURCES test_occlusion_renderer_bus.cpp
    LIBS argraph::node argraph::convert argraph::msgs argraph::scene opencv_core opencv_imgproc
         opencv_calib3d
    LABELS unit)
  add_dependencies(test_occlusion_renderer_bus occlusion_renderer)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
find_package(glm REQUIRED)
find_package(assimp REQUIRED)
find_package(meshoptimizer CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
argraph_library(render
  SOURCES
    src/platform/egl_context.cpp
    src/gl/shader_program.cpp
    src/gl/texture2d.cpp
    src/gl/framebuffer.cpp
    src/gl/mesh_buffer.cpp
    src/projection.cpp
    src/model.cpp
    src/model_loader.cpp
    src/distortion_warp.cpp
    src/mesh_distance.cpp
    src/level_of_detail.cpp
    src/lod_builder.cpp
    src/occlusion_renderer.cpp
  PUBLIC_LIBS argraph::core argraph::scene opencv_core
  PRIVATE_LIBS PkgConfig::EPOXY glm::glm assimp::assimp meshoptimizer::meshoptimizer opencv_imgproc opencv_imgcodecs opencv_calib3d)

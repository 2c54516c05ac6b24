# argraph::stereo: rectification, disparity (SGBM + confidence-guided edge-aware refinement),
# depth, depth-map tessellation and decimation. Never includes the bus.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d ximgproc)
find_package(meshoptimizer CONFIG REQUIRED)
argraph_library(stereo
  SOURCES src/rectifier.cpp src/disparity.cpp src/depth.cpp src/depth_mesh.cpp src/pipeline.cpp
  PUBLIC_LIBS argraph::core argraph::scene opencv_core
  PRIVATE_LIBS opencv_imgproc opencv_calib3d opencv_ximgproc meshoptimizer::meshoptimizer)
include(${CMAKE_CURRENT_SOURCE_DIR}/self_calibration.cmake)

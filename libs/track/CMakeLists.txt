# argraph::track: natural-feature (markerless) tracking against keyframes with known depth.
# ORB + FLANN LSH matching, OpenGV P3P (Kneip) RANSAC + nonlinear refinement, all PRIVATE.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc features2d video)
find_package(opengv REQUIRED)
find_package(Eigen3 REQUIRED)
find_library(ARGRAPH_TRACK_LZ4 lz4 REQUIRED)
argraph_library(track
  SOURCES src/markerless_tracker.cpp src/hybrid_tracker.cpp
  PUBLIC_LIBS argraph::core argraph::scene opencv_core Eigen3::Eigen
  PRIVATE_LIBS opencv_imgproc opencv_features2d opencv_video opengv ${ARGRAPH_TRACK_LZ4})

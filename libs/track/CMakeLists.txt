# argraph::track: natural-feature (markerless) tracking against keyframes with known depth.
# ORB + FLANN matching, OpenGV P3P (Kneip) RANSAC, Ceres refinement through libs/calib's
# refine_registration; all PRIVATE.
if(NOT TARGET argraph::calib)
  message(FATAL_ERROR "libs/track needs libs/calib (add calib to ARGRAPH_COMPONENTS)")
endif()
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc features2d video)
find_package(opengv REQUIRED)
find_package(Eigen3 REQUIRED)
find_library(ARGRAPH_TRACK_LZ4 lz4 REQUIRED)
argraph_library(track
  SOURCES src/markerless_tracker.cpp src/hybrid_tracker.cpp
  PUBLIC_LIBS argraph::core argraph::scene opencv_core Eigen3::Eigen
  PRIVATE_LIBS argraph::calib opencv_imgproc opencv_features2d opencv_video opengv ${ARGRAPH_TRACK_LZ4})

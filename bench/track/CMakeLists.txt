# bench_track: relative-pose accuracy against pixel noise and outlier ratio (argraph's
# five-point RANSAC + Ceres vs OpenCV findEssentialMat + recoverPose, same correspondences,
# same run), tracking frames/s at 640x480 (MarkerlessTracker), and feature matching throughput (ORB + FLANN LSH) on real 640x480 pairs.
# JSON lines on stdout.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
if(TARGET argraph::stereo)
  argraph_executable(bench_track
    SOURCES bench_track.cpp
    LIBS argraph::stereo argraph::track opencv_imgcodecs opencv_calib3d opencv_imgproc)
else()
  message(STATUS "bench/track skipped: needs the stereo component")
endif()
# bench_hybrid: the tracker's marker-to-features hand-over (HybridTracker + MarkerTracker), per
# FLANN index; needs libs/calib for the marker poses.
if(TARGET argraph::calib)
  find_package(OpenCV 4 REQUIRED COMPONENTS aruco)
  argraph_executable(bench_hybrid
    SOURCES bench_hybrid.cpp
    LIBS argraph::track argraph::calib opencv_imgcodecs opencv_imgproc opencv_aruco)
endif()

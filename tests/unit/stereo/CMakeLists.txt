find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(ZLIB REQUIRED)
# census_sgm_test scores on bench_stereo's datasets with its loader (read in place).
argraph_test(stereo_unit_test
  SOURCES disparity_test.cpp depth_test.cpp rectifier_test.cpp depth_mesh_test.cpp
          pipeline_test.cpp census_sgm_test.cpp ${CMAKE_SOURCE_DIR}/bench/stereo/datasets.cpp
  LIBS argraph::stereo opencv_imgproc opencv_imgcodecs opencv_calib3d ZLIB::ZLIB
  LABELS unit)

# Runs the stereo_depth executable (offline mode) from ARGRAPH_BIN_DIR.
if(TARGET stereo_depth)
  argraph_test(stereo_depth_cli_test
    SOURCES stereo_depth_cli_test.cpp
    LIBS argraph::stereo argraph::scene opencv_imgcodecs
    LABELS unit)
  add_dependencies(stereo_depth_cli_test stereo_depth)
endif()

# stereo_depth in bus mode, as a process on a private graph.
if(TARGET stereo_depth AND TARGET argraph::node AND TARGET argraph::convert)
  argraph_test(stereo_depth_bus_test
    SOURCES stereo_depth_bus_test.cpp
    LIBS argraph::node argraph::convert argraph::msgs opencv_imgproc
    LABELS integration RUN_SERIAL TIMEOUT 120)
  add_dependencies(stereo_depth_bus_test stereo_depth)
endif()

# stereo_depth --self-calibrate as a process, against argraph::calib's chessboard stereo
# calibration of the opencv-doc pairs.
# Its file then drives camera_grabber -> stereo_depth (bus mode) on a private graph.
if(TARGET stereo_depth AND TARGET argraph::calib AND TARGET camera_grabber
   AND TARGET argraph::node AND TARGET argraph::convert)
  argraph_test(stereo_depth_selfcal_cli_test
    SOURCES stereo_depth_selfcal_cli_test.cpp
    LIBS argraph::calib argraph::scene argraph::stereo argraph::node argraph::convert
         argraph::msgs opencv_imgcodecs opencv_calib3d
    LABELS unit)
  add_dependencies(stereo_depth_selfcal_cli_test stereo_depth camera_grabber)
endif()

# stereo_depth --self-calibrate --marker as a process, on the synthetic room's rendered pairs
# (libs/camera's synthetic source, libs/render on EGL: llvmpipe on CPU machines) against the
# rig's true baseline. Needs stereo_depth built with libs/calib (its ArUco detector).
# Also the ChArUco tutorial photos of ARGRAPH_DATA_DIR (skipped without it), their reference
# from cv::aruco's board pose.
if(TARGET stereo_depth AND TARGET argraph::calib AND TARGET argraph::camera)
  find_package(OpenCV 4 REQUIRED COMPONENTS aruco)
  argraph_test(stereo_depth_marker_cli_test
    SOURCES stereo_depth_marker_cli_test.cpp
    LIBS argraph::camera argraph::scene opencv_imgcodecs opencv_imgproc opencv_calib3d
         opencv_aruco
    LABELS unit)
  add_dependencies(stereo_depth_marker_cli_test stereo_depth)
endif()

# bench_stereo: argraph's disparity pipeline vs plain OpenCV StereoBM / StereoSGBM on real
# pairs with ground truth, plus depth-mesh decimation figures (meshoptimizer vs VTK's
# quadric decimation, the one PCL wraps, when VTK is installed). JSON lines on stdout.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(ZLIB REQUIRED)
find_package(VTK QUIET COMPONENTS CommonCore CommonDataModel FiltersCore)
set(sources bench_stereo.cpp datasets.cpp)
if(VTK_FOUND)
  list(APPEND sources vtk_decimate.cpp)
endif()
argraph_executable(bench_stereo
  SOURCES ${sources}
  LIBS argraph::stereo opencv_imgcodecs opencv_calib3d opencv_imgproc ZLIB::ZLIB)
if(VTK_FOUND)
  target_link_libraries(bench_stereo PRIVATE ${VTK_LIBRARIES})
  target_compile_definitions(bench_stereo PRIVATE ARGRAPH_HAVE_VTK=1)
endif()

# bench_selfcal: self-calibrated vs calibrated stereo on perturbed pairs (issue #10), and the
# relative pose on the opencv-doc chessboard pairs when argraph::calib is built.
argraph_executable(bench_selfcal
  SOURCES bench_selfcal.cpp datasets.cpp perturbed_pair.cpp
  LIBS argraph::stereo opencv_imgcodecs opencv_calib3d opencv_imgproc ZLIB::ZLIB)
if(TARGET argraph::calib)
  target_link_libraries(bench_selfcal PRIVATE argraph::calib)
  target_compile_definitions(bench_selfcal PRIVATE ARGRAPH_HAVE_CALIB=1)
endif()

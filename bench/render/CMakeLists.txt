# bench_render: frames/s of the occlusion renderer per mode, image size and object count,
# beside the transfer floor (upload image + depth, read back, draw nothing). JSON lines.
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
argraph_executable(bench_render
  SOURCES bench_render.cpp
  LIBS argraph::render argraph::scene PkgConfig::EPOXY opencv_core opencv_imgproc)

# The model-based occlusion figure (docs/figures, made by scripts/make-figures.sh).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
argraph_executable(render_figure_model_based
  SOURCES figure_model_based.cpp
  LIBS argraph::render argraph::scene opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d)

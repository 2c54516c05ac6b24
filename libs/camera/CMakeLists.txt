find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio aruco)
argraph_library(camera
  SOURCES src/source.cpp src/file_source.cpp src/aravis_source.cpp src/libcamera_source.cpp src/synthetic.cpp
  PUBLIC_LIBS argraph::core argraph::scene opencv_core
  PRIVATE_LIBS PkgConfig::ARAVIS PkgConfig::LIBCAMERA opencv_core opencv_imgproc
               opencv_imgcodecs opencv_videoio opencv_aruco argraph::render)

find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
argraph_executable(occlusion_renderer
  SOURCES main.cpp offline.cpp bus_mode.cpp
  LIBS argraph::render argraph::scene argraph::node argraph::convert argraph::msgs CLI11::CLI11 opencv_core opencv_imgcodecs)

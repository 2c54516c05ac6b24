find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs imgproc)
# The bus mode needs libs/node and libs/convert; a build limited to other components
# (ARGRAPH_COMPONENTS) still gets the offline mode.
if(TARGET argraph::node AND TARGET argraph::convert)
  argraph_executable(occlusion_renderer
    SOURCES main.cpp offline.cpp bus_mode.cpp
    LIBS argraph::render argraph::scene argraph::node argraph::convert argraph::msgs CLI11::CLI11
         opencv_core opencv_imgcodecs opencv_imgproc)
  target_compile_definitions(occlusion_renderer PRIVATE ARGRAPH_OCCLUSION_BUS_MODE=1)
else()
  argraph_executable(occlusion_renderer
    SOURCES main.cpp offline.cpp
    LIBS argraph::render argraph::scene CLI11::CLI11 opencv_core opencv_imgcodecs)
endif()

find_package(OpenCV REQUIRED COMPONENTS core)
argraph_library(convert SOURCES src/convert.cpp
  PUBLIC_LIBS argraph::msgs argraph::scene opencv_core)

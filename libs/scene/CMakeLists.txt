find_package(OpenCV REQUIRED COMPONENTS core)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
argraph_library(scene
  SOURCES src/camera_model.cpp src/pose.cpp src/pfm.cpp src/scene_file.cpp
  PUBLIC_LIBS argraph::core opencv_core Eigen3::Eigen
  PRIVATE_LIBS yaml-cpp)

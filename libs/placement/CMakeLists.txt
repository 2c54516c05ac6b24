find_package(OpenCV REQUIRED COMPONENTS core)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(fcl REQUIRED)
find_package(assimp REQUIRED)
find_package(Qhull REQUIRED)
# FCL, assimp and qhull stay out of the public headers (each lives in one .cpp).
argraph_library(placement
  SOURCES src/mesh.cpp src/hull.cpp src/depth_collider.cpp src/engine.cpp src/placement.cpp
          src/model_collider.cpp
  PUBLIC_LIBS argraph::core argraph::scene opencv_core Eigen3::Eigen
  PRIVATE_LIBS fcl assimp::assimp Qhull::qhull_r)

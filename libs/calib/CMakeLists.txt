# argraph::calib: camera and stereo calibration, landmark and marker registration, pointer
# calibration. OpenCV types (cv::Mat images, rectification maps) appear in public headers;
# Ceres and OpenGV stay private (src/ only).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
find_package(Ceres REQUIRED)
find_package(opengv REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Eigen3 REQUIRED)

argraph_library(calib
  SOURCES
    src/errors.cpp
    src/board.cpp
    src/intrinsics.cpp
    src/stereo.cpp
    src/registration.cpp
    src/markers.cpp
    src/pointer.cpp
    src/synthetic.cpp
    src/point_files.cpp
  PUBLIC_LIBS argraph::core argraph::scene Eigen3::Eigen ${OpenCV_LIBS}
  PRIVATE_LIBS Ceres::ceres opengv yaml-cpp)

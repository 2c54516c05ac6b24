# Self-calibrating stereo (src/self_calibration.cpp), included from CMakeLists.txt.
# ORB from features2d, FLANN's LSH index (header templates of libflann-dev), OpenGV's
# five-point RANSAC and Ceres, all PRIVATE: none of their types reach the public header.
find_package(OpenCV 4 REQUIRED COMPONENTS features2d calib3d video)
find_package(Ceres REQUIRED)
find_package(opengv REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARGRAPH_FLANN REQUIRED flann)
find_library(ARGRAPH_LZ4_LIBRARY lz4 REQUIRED)
target_sources(argraph_stereo PRIVATE ${CMAKE_CURRENT_LIST_DIR}/src/self_calibration.cpp)
target_link_libraries(argraph_stereo PRIVATE opencv_features2d opencv_video Ceres::ceres opengv Eigen3::Eigen
                      ${ARGRAPH_LZ4_LIBRARY})

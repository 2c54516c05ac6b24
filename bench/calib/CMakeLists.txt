find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d aruco)
argraph_executable(bench_calib SOURCES bench_calib.cpp LIBS argraph::calib ${OpenCV_LIBS})

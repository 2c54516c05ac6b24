argraph_executable(bench_camera SOURCES bench_camera.cpp LIBS argraph::camera argraph::bus argraph::core)

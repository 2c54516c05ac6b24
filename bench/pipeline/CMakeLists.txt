# bench_pipeline: frames/s, end-to-end latency and the bus's share for the free-running stereo
# pipeline (stereo_pipeline.yaml) at 640x480. JSON lines; not a ctest test.
if(TARGET argraph::node AND TARGET argraph)
  argraph_executable(bench_pipeline SOURCES bench_pipeline.cpp LIBS argraph::node argraph::core)
  target_compile_definitions(bench_pipeline PRIVATE ARGRAPH_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    ARGRAPH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(bench_pipeline argraph camera_grabber stereo_depth scenario placement_solver
    occlusion_renderer)
endif()

# bench_pipeline_alloc: CPU and page faults per frame of stereo_depth's per-pair work with
# glibc's default allocator settings vs the node's (nodes/stereo_depth/malloc_tuning.h).
if(TARGET argraph::stereo)
  find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
  argraph_executable(bench_pipeline_alloc SOURCES bench_pipeline_alloc.cpp
    LIBS argraph::stereo argraph::scene opencv_imgproc opencv_imgcodecs)
  target_include_directories(bench_pipeline_alloc PRIVATE ${CMAKE_SOURCE_DIR}/nodes/stereo_depth)
endif()

# bench_placement: ms and collision queries per placement, paper vs fast, bounding-box and
# all-vertex objects, dropped 100 and 300 px onto an analytic floor. JSON lines; not a test.
argraph_executable(bench_placement SOURCES bench_placement.cpp LIBS argraph::placement)

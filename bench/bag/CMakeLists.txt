# bench_bag: MCAP recording throughput (none/lz4/zstd vs raw disk writes), the CRC-32
# implementations against zlib, replay jitter at 30 Hz and lockstep replay through a 3-relay
# graph. JSON lines; not a ctest test.
if(NOT TARGET argraph::bus)
  return()
endif()
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio)
find_package(zstd CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
argraph_executable(bench_bag SOURCES bench_bag.cpp LIBS argraph::bag argraph::msgs Threads::Threads
                   PkgConfig::LZ4 zstd::libzstd_shared ZLIB::ZLIB
                   ${OpenCV_LIBS})
# The bag_crc rows time each CRC-32 implementation (libs/bag/src/crc32_impl.h).
target_include_directories(bench_bag PRIVATE ${ARGRAPH_BAG_DIR}/src)
target_compile_definitions(bench_bag PRIVATE ARGRAPH_BIN_DIR="${CMAKE_BINARY_DIR}/bin")

# bench_bus: cross-process latency/throughput of argraph::bus vs iceoryx, ZeroMQ and a Unix
# socket (see bench_bus.cpp). Not a ctest test.
find_package(iceoryx_posh CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZMQ REQUIRED IMPORTED_TARGET libzmq)
argraph_executable(bench_bus SOURCES bench_bus.cpp
  LIBS argraph::bus iceoryx_posh::iceoryx_posh PkgConfig::ZMQ Threads::Threads rt)

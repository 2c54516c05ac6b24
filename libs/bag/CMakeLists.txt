# libs/bag: argraph::bag_mcap (the MCAP format: writer, readers, info, recover; no bus) and
# argraph::bag (recorder and player cores over the bus, when the bus is built).
find_package(zstd CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET GLOBAL liblz4)

set(ARGRAPH_BAG_MCAP_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mcap_records.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/codec.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mcap_writer.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mcap_reader.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mcap_indexed.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mcap_info.cpp
  CACHE INTERNAL "MCAP sources (also compiled with sanitizers by tests/unit/bag)")
set(ARGRAPH_BAG_MCAP_LIBS argraph::core zstd::libzstd_shared PkgConfig::LZ4 ZLIB::ZLIB
  CACHE INTERNAL "")
set(ARGRAPH_BAG_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "")

argraph_library(bag_mcap
  SOURCES ${ARGRAPH_BAG_MCAP_SOURCES}
  PUBLIC_LIBS argraph::core
  PRIVATE_LIBS zstd::libzstd_shared PkgConfig::LZ4 ZLIB::ZLIB)

# libs/bag is configured before libs/bus (alphabetical order): test the selection, not the target.
if(ARGRAPH_COMPONENTS STREQUAL "all" OR "bus" IN_LIST ARGRAPH_COMPONENTS)
  argraph_library(bag
    SOURCES src/recorder.cpp src/player.cpp
    PUBLIC_LIBS argraph::bag_mcap argraph::bus argraph::msgs Threads::Threads)
else()
  add_library(argraph_bag INTERFACE)
  add_library(argraph::bag ALIAS argraph_bag)
  target_link_libraries(argraph_bag INTERFACE argraph::bag_mcap)
endif()

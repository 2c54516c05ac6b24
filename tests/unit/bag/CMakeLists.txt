find_package(ZLIB REQUIRED)
argraph_test(bag_mcap_test
  SOURCES mcap_roundtrip_test.cpp mcap_conformance_test.cpp mcap_python_test.cpp
          mcap_damage_test.cpp mcap_direct_io_test.cpp mcap_lent_test.cpp mcap_crc_test.cpp
          mcap_lz4_abort_test.cpp
  LIBS argraph::bag_mcap ZLIB::ZLIB
  LABELS unit)
# mcap_crc_test checks each CRC implementation (src/crc32_impl.h) against zlib.
target_include_directories(bag_mcap_test PRIVATE ${ARGRAPH_BAG_DIR}/src)

# The damage, direct I/O, lent-data, CRC and lz4 early-abort tests again, with the MCAP sources compiled under
# AddressSanitizer and UBSan.
find_package(zstd CONFIG REQUIRED)
argraph_test(bag_mcap_damage_asan_test
  SOURCES mcap_damage_test.cpp mcap_direct_io_test.cpp mcap_lent_test.cpp mcap_crc_test.cpp
          mcap_lz4_abort_test.cpp ${ARGRAPH_BAG_MCAP_SOURCES}
  LIBS argraph::core zstd::libzstd_shared PkgConfig::LZ4 ZLIB::ZLIB
  LABELS unit)
target_include_directories(bag_mcap_damage_asan_test PRIVATE ${ARGRAPH_BAG_DIR}/include
  ${ARGRAPH_BAG_DIR}/src)
target_compile_options(bag_mcap_damage_asan_test PRIVATE -fsanitize=address,undefined
  -fno-omit-frame-pointer -fno-sanitize-recover=all)
target_link_options(bag_mcap_damage_asan_test PRIVATE -fsanitize=address,undefined)

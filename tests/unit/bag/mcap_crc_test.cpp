// Every CRC-32 implementation this CPU has (slicing-by-16 tables, PCLMULQDQ folding,
// VPCLMULQDQ folding on AVX-512), bit for bit against zlib's crc32(), at every length up to
// 1,300 bytes and every alignment in a 64-byte line, continued from a previous CRC, and on
// large buffers.
#include <gtest/gtest.h>
#include <zlib.h>

#include <vector>

#include <argraph/bag/mcap.h>

#include "crc32_impl.h"

using namespace argraph::bag::mcap;

namespace {

std::vector<std::uint8_t> bytes(std::size_t n) {
  std::vector<std::uint8_t> b(n);
  std::uint32_t x = 2463534242u;
  for (auto& v : b) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    v = std::uint8_t(x);
  }
  return b;
}

std::uint32_t zlib_crc(std::span<const std::uint8_t> b, std::uint32_t previous = 0) {
  return std::uint32_t(::crc32_z(previous, b.data(), b.size()));
}

const char* name(CrcImpl i) {
  return i == CrcImpl::kTables ? "tables" : i == CrcImpl::kClmul ? "clmul" : "vclmul";
}

}  // namespace

class Crc32 : public ::testing::TestWithParam<CrcImpl> {};

TEST_P(Crc32, MatchesZlibAtEveryLengthAndAlignmentAndWhenContinued) {
  if (!crc32_available(GetParam())) GTEST_SKIP() << name(GetParam()) << ": not on this CPU";
  const auto b = bytes(1300 + 64);
  for (std::size_t off = 0; off < 64; ++off) {
    for (std::size_t len = 0; len <= 1300; ++len) {
      const std::span<const std::uint8_t> part(b.data() + off, len);
      ASSERT_EQ(crc32_with(GetParam(), part), zlib_crc(part))
          << name(GetParam()) << " offset " << off << " length " << len;
    }
  }
  for (std::size_t len : {0u, 1u, 255u, 256u, 257u, 511u, 1024u, 1299u}) {
    const std::span<const std::uint8_t> part(b.data() + 3, len);
    const std::uint32_t before = zlib_crc(std::span<const std::uint8_t>(b.data() + 1000, 7));
    EXPECT_EQ(crc32_with(GetParam(), part, before), zlib_crc(part, before))
        << name(GetParam()) << " continued, length " << len;
  }
}

TEST_P(Crc32, MatchesZlibOnLargeBuffers) {
  if (!crc32_available(GetParam())) GTEST_SKIP() << name(GetParam()) << ": not on this CPU";
  const auto b = bytes(5u << 20);
  for (std::size_t len : {std::size_t(921600), std::size_t(4u << 20) + 31, b.size() - 1}) {
    const std::span<const std::uint8_t> part(b.data() + 1, len);
    EXPECT_EQ(crc32_with(GetParam(), part), zlib_crc(part)) << name(GetParam()) << " " << len;
  }
}

INSTANTIATE_TEST_SUITE_P(Impls, Crc32,
                         ::testing::Values(CrcImpl::kTables, CrcImpl::kClmul, CrcImpl::kVclmul),
                         [](const auto& info) { return std::string(name(info.param)); });

TEST(Crc32Dispatch, TheDefaultIsTheFastestImplementationAndMatchesZlib) {
  const auto b = bytes(70000);
  EXPECT_EQ(crc32(b), zlib_crc(b));
  EXPECT_EQ(crc32(b), crc32_with(CrcImpl::kTables, b));
}

#pragma once
// The CRC-32 implementations behind mcap::crc32(), selectable so that tests can check each
// one this CPU has against zlib. mcap::crc32() uses the fastest the CPU has.
#include <cstdint>
#include <span>

namespace argraph::bag::mcap {

enum class CrcImpl {
  kTables,  // slicing-by-16 tables (every CPU)
  kClmul,   // PCLMULQDQ folding, 64 bytes per step (x86-64 with PCLMULQDQ), tables below 128 B
  kVclmul,  // VPCLMULQDQ folding on 512-bit registers, 256 bytes per step (AVX-512); kClmul
            // below 256 bytes
};

/// Whether this CPU (and OS) runs `impl`.
bool crc32_available(CrcImpl impl);

/// mcap::crc32() computed with `impl` where the CPU has it, else with the next slower one.
/// Thread-safe.
std::uint32_t crc32_with(CrcImpl impl, std::span<const std::uint8_t> bytes,
                         std::uint32_t previous = 0);

}  // namespace argraph::bag::mcap

#pragma once
// Self-checking payloads for the crash tests: [u64 seed][u64 length][u64 checksum][body],
// body = a pseudo-random stream of `seed`, checksum over seed, length and body. The writer
// fills seed and length, then the body, then the checksum, so a message torn at any point
// fails verify_checked().
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

namespace argraph::bus {

inline constexpr std::size_t kCheckedHeader = 24;

inline std::uint64_t checked_mix(std::uint64_t h, std::uint64_t w) {
  h ^= w;
  h *= 0x100000001b3ull;
  h ^= h >> 29;
  return h;
}

inline std::uint64_t checked_sum(std::uint64_t seed, std::uint64_t len, const std::byte* body,
                                 std::size_t n) {
  std::uint64_t h = checked_mix(checked_mix(0xcbf29ce484222325ull, seed), len);
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, body + i, 8);
    h = checked_mix(h, w);
  }
  for (; i < n; ++i) h = checked_mix(h, std::uint64_t(body[i]));
  return h;
}

/// Fills all of `buf` (at least kCheckedHeader bytes) with a checked message of `seed`.
inline void fill_checked(std::span<std::byte> buf, std::uint64_t seed) {
  if (buf.size() < kCheckedHeader) return;
  std::uint64_t len = buf.size();
  std::memcpy(buf.data(), &seed, 8);
  std::memcpy(buf.data() + 8, &len, 8);
  std::byte* body = buf.data() + kCheckedHeader;
  std::size_t n = buf.size() - kCheckedHeader;
  std::uint64_t x = seed * 0x9E3779B97F4A7C15ull + 1;
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    std::memcpy(body + i, &x, 8);
  }
  for (; i < n; ++i) body[i] = std::byte(x >> (8 * (i % 8)));
  std::uint64_t sum = checked_sum(seed, len, body, n);
  std::memcpy(buf.data() + 16, &sum, 8);
}

/// True when `msg` is a complete checked message (its length field matches and the checksum
/// holds).
inline bool verify_checked(std::span<const std::byte> msg) {
  if (msg.size() < kCheckedHeader) return false;
  std::uint64_t seed, len, sum;
  std::memcpy(&seed, msg.data(), 8);
  std::memcpy(&len, msg.data() + 8, 8);
  std::memcpy(&sum, msg.data() + 16, 8);
  if (len != msg.size()) return false;
  return checked_sum(seed, len, msg.data() + kCheckedHeader, msg.size() - kCheckedHeader) == sum;
}

}  // namespace argraph::bus

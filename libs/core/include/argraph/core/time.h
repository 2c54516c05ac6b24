#pragma once
// Time helpers. All stamps in argraph are int64/uint64 nanoseconds: wall stamps since the
// Unix epoch (CLOCK_REALTIME), durations from CLOCK_MONOTONIC. Thread-safe.

#include <cstdint>
#include <ctime>

namespace argraph {

/// Wall-clock time, ns since the Unix epoch.
inline std::int64_t wall_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return std::int64_t(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

/// Monotonic time, ns since an arbitrary origin (for durations and timeouts).
inline std::int64_t steady_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return std::int64_t(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

}  // namespace argraph

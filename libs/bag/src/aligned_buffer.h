#pragma once
// A byte buffer whose storage starts on a kDirectIoAlign boundary and whose capacity is a
// multiple of it, as O_DIRECT writes need. It only grows: reserve() keeps a prefix of the
// old contents and never zero-fills, so a recycled buffer costs no pass over its bytes.
// Not thread-safe; owned by one chunk job at a time.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>
#include <utility>

namespace argraph::bag {

/// File offsets, lengths and buffer addresses of O_DIRECT writes are multiples of this
/// (4 KiB: the page size, and a multiple of every disk's logical block size).
inline constexpr std::size_t kDirectIoAlign = 4096;

class AlignedBuffer {
 public:
  AlignedBuffer() = default;
  ~AlignedBuffer() { std::free(data_); }
  AlignedBuffer(AlignedBuffer&& o) noexcept
      : data_(std::exchange(o.data_, nullptr)), capacity_(std::exchange(o.capacity_, 0)) {}
  AlignedBuffer& operator=(AlignedBuffer&& o) noexcept {
    std::swap(data_, o.data_);
    std::swap(capacity_, o.capacity_);
    return *this;
  }
  AlignedBuffer(const AlignedBuffer&) = delete;
  AlignedBuffer& operator=(const AlignedBuffer&) = delete;

  std::uint8_t* data() { return data_; }
  std::size_t capacity() const { return capacity_; }

  /// Makes capacity() >= n, keeping the first `keep` bytes (<= the old capacity). Throws
  /// std::bad_alloc when memory is exhausted, like std::vector.
  void reserve(std::size_t n, std::size_t keep) {
    if (n <= capacity_) return;
    const std::size_t want = (n + n / 8 + kDirectIoAlign - 1) / kDirectIoAlign * kDirectIoAlign;
    auto* p = static_cast<std::uint8_t*>(std::aligned_alloc(kDirectIoAlign, want));
    if (!p) throw std::bad_alloc();
    if (keep > 0) std::memcpy(p, data_, keep);
    std::free(data_);
    data_ = p;
    capacity_ = want;
  }

 private:
  std::uint8_t* data_ = nullptr;
  std::size_t capacity_ = 0;
};

}  // namespace argraph::bag

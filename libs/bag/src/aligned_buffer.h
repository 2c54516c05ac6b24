#pragma once
// A byte buffer whose storage starts on a kDirectIoAlign boundary and whose capacity is a
// multiple of it, as O_DIRECT writes need. It only grows: reserve() keeps a prefix of the
// old contents and never zero-fills, so a recycled buffer costs no pass over its bytes.
// Buffers of 2 MiB and more start on a 2 MiB boundary and ask for transparent huge pages
// (madvise MADV_HUGEPAGE; where the kernel has none, or refuses, they stay 4 KiB pages):
// 512x fewer page faults when first filled, and cheaper page pinning for each O_DIRECT write.
// Not thread-safe; owned by one chunk job at a time.
#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>
#include <utility>

namespace argraph::bag {

/// File offsets, lengths and buffer addresses of O_DIRECT writes are multiples of this
/// (4 KiB: the page size, and a multiple of every disk's logical block size).
inline constexpr std::size_t kDirectIoAlign = 4096;
/// Buffers of at least this size are huge-page aligned and sized (x86-64's 2 MiB pages).
inline constexpr std::size_t kHugePageBytes = 2u << 20;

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
    const std::size_t grow = n + n / 8;
    const std::size_t align = grow >= kHugePageBytes ? kHugePageBytes : kDirectIoAlign;
    const std::size_t want = (grow + align - 1) / align * align;
    auto* p = static_cast<std::uint8_t*>(std::aligned_alloc(align, want));
    if (!p) throw std::bad_alloc();
    // A hint: without huge pages the buffer works the same, with more page faults.
    if (align == kHugePageBytes) (void)::madvise(p, want, MADV_HUGEPAGE);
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

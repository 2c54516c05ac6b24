#pragma once
// Chunk compression codecs: zstd (one frame) and lz4 (LZ4 frame format), as the MCAP
// specification names them. Contexts are reused between calls; not thread-safe.
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <argraph/bag/mcap.h>
#include <argraph/bag/mcap_writer.h>

namespace argraph::bag::codec {

class Compressor {
 public:
  /// `level` as WriterOptions::compression_level; `lz4_min_saving` as
  /// WriterOptions::lz4_min_saving (0: every slice is offered to lz4).
  Compressor(Compression c, int level, double lz4_min_saving = 0);
  ~Compressor();
  Compressor(Compressor&&) noexcept;
  Compressor& operator=(Compressor&&) noexcept;
  /// Input pieces that compress_segments() reads in order as one stream: a chunk's records
  /// where they lie (the writer's own buffer, messages the caller lent it), not copied first.
  using Segments = std::span<const std::span<const std::uint8_t>>;
  /// The most bytes compress_segments() writes for `in` cut into `slice_bytes` slices.
  std::size_t bound(Segments in, std::size_t slice_bytes) const;
  /// What compress_segments() hands to its callback: a slice of the input and the output
  /// bytes produced since the previous call (both still in the CPU cache).
  using SliceFn = std::function<void(std::span<const std::uint8_t> in_slice,
                                     std::span<const std::uint8_t> out_bytes)>;
  /// Compresses the concatenation of `in` into dst[0, capacity) (capacity >=
  /// bound(in, slice_bytes)) as one frame, each segment `slice_bytes` of input at a time
  /// (lz4: one independent block per slice, so a segment boundary ends a block; zstd: one
  /// streamed frame), calling on_slice after each slice and once more for the frame's end
  /// (empty input slice), so that the caller can checksum input and output while they are in
  /// the cache instead of reading them again. kNone copies. `keys` (empty, or one per
  /// segment) groups the segments into streams for lz4's early abort (lz4_min_saving): a
  /// stream found incompressible is stored raw for a while, the others are not; key 0 and
  /// no keys are one stream. Returns the compressed size; fails with kIo (codec error) or
  /// kInvalidArgument (capacity too small, slice_bytes below 64 KiB or above 4 MiB, lz4's
  /// largest block, a key count that is not the segment count).
  BagResult<std::size_t> compress_segments(Segments in, std::uint8_t* dst, std::size_t capacity,
                                           std::size_t slice_bytes, const SliceFn& on_slice,
                                           std::span<const std::uint32_t> keys = {});
  /// Input bytes of the last compress_segments() that lz4 stored in raw blocks without
  /// trying them, after a probe found the data incompressible (lz4_min_saving).
  std::size_t skipped_bytes() const;
  /// Compresses `in` into *out (resized to the compressed size).
  BagResult<void> compress(std::span<const std::uint8_t> in, std::vector<std::uint8_t>* out);
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Decompresses a chunk's records into *out, which must end up exactly `uncompressed_size`
/// bytes. `compression` is the chunk's string ("", "zstd", "lz4"); `where` names the chunk in
/// error messages. Fails with kUnsupported (unknown codec) or kCorrupt.
BagResult<void> decompress(const std::string& compression, std::span<const std::uint8_t> in,
                           std::uint64_t uncompressed_size, std::vector<std::uint8_t>* out,
                           const std::string& where);

}  // namespace argraph::bag::codec

#pragma once
// Chunk compression codecs: zstd (one frame) and lz4 (LZ4 frame format), as the MCAP
// specification names them. Contexts are reused between calls; not thread-safe.
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <argraph/bag/mcap.h>
#include <argraph/bag/mcap_writer.h>

namespace argraph::bag::codec {

class Compressor {
 public:
  Compressor(Compression c, int level);
  ~Compressor();
  Compressor(Compressor&&) noexcept;
  Compressor& operator=(Compressor&&) noexcept;
  /// Compresses `in` into *out (resized to the compressed size).
  BagResult<void> compress(std::span<const std::uint8_t> in, std::vector<std::uint8_t>* out);
  /// Compresses `in` into the first bytes of *out, which only grows (to the codec's bound),
  /// so a recycled buffer is not zero-filled again; returns the compressed size.
  BagResult<std::size_t> compress_into(std::span<const std::uint8_t> in,
                                       std::vector<std::uint8_t>* out);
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

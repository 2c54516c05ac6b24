#include "codec.h"

#include <lz4frame.h>
#include <zstd.h>

#include <cstring>

namespace argraph::bag::codec {

struct Compressor::Impl {
  Compression kind;
  int level;
  ZSTD_CCtx* zstd = nullptr;
  LZ4F_cctx* lz4 = nullptr;
  ~Impl() {
    if (zstd) ZSTD_freeCCtx(zstd);
    if (lz4) LZ4F_freeCompressionContext(lz4);
  }
};

Compressor::Compressor(Compression c, int level) : impl_(std::make_unique<Impl>()) {
  impl_->kind = c;
  impl_->level = level;
}
Compressor::~Compressor() = default;
Compressor::Compressor(Compressor&&) noexcept = default;
Compressor& Compressor::operator=(Compressor&&) noexcept = default;

BagResult<void> Compressor::compress(std::span<const std::uint8_t> in,
                                     std::vector<std::uint8_t>* out) {
  if (impl_->kind == Compression::kNone) {
    out->assign(in.begin(), in.end());
    return {};
  }
  auto n = compress_into(in, out);
  if (!n) return unexpected(n.error());
  out->resize(*n);
  return {};
}

BagResult<std::size_t> Compressor::compress_into(std::span<const std::uint8_t> in,
                                                 std::vector<std::uint8_t>* out) {
  auto reserve = [&](std::size_t bound) {
    if (out->size() < bound) out->resize(bound);
  };
  switch (impl_->kind) {
    case Compression::kNone:
      reserve(in.size());
      if (!in.empty()) std::memcpy(out->data(), in.data(), in.size());
      return in.size();
    case Compression::kZstd: {
      if (!impl_->zstd) impl_->zstd = ZSTD_createCCtx();
      if (!impl_->zstd) return fail(Error::kIo, "ZSTD_createCCtx failed");
      reserve(ZSTD_compressBound(in.size()));
      const int level = impl_->level == 0 ? 1 : impl_->level;
      const std::size_t n =
          ZSTD_compressCCtx(impl_->zstd, out->data(), out->size(), in.data(), in.size(), level);
      if (ZSTD_isError(n)) return fail(Error::kIo, std::string("zstd: ") + ZSTD_getErrorName(n));
      return n;
    }
    case Compression::kLz4: {
      if (!impl_->lz4) {
        if (LZ4F_isError(LZ4F_createCompressionContext(&impl_->lz4, LZ4F_VERSION))) {
          return fail(Error::kIo, "LZ4F_createCompressionContext failed");
        }
      }
      // One frame of independent 4 MiB blocks without block or content checksums (the chunk
      // has its own CRC), content size stored; level <= 0 is lz4's fast mode (acceleration
      // -level, 0 meaning 1).
      LZ4F_preferences_t prefs;
      std::memset(&prefs, 0, sizeof prefs);
      prefs.frameInfo.blockSizeID = LZ4F_max4MB;
      prefs.frameInfo.blockMode = LZ4F_blockIndependent;
      prefs.frameInfo.contentSize = in.size();
      prefs.compressionLevel = impl_->level;
      reserve(LZ4F_compressBound(in.size(), &prefs) + LZ4F_HEADER_SIZE_MAX + 16);
      std::size_t n = LZ4F_compressBegin(impl_->lz4, out->data(), out->size(), &prefs);
      if (LZ4F_isError(n)) return fail(Error::kIo, std::string("lz4: ") + LZ4F_getErrorName(n));
      const std::size_t body = LZ4F_compressUpdate(impl_->lz4, out->data() + n, out->size() - n,
                                                   in.data(), in.size(), nullptr);
      if (LZ4F_isError(body)) {
        return fail(Error::kIo, std::string("lz4: ") + LZ4F_getErrorName(body));
      }
      n += body;
      const std::size_t end =
          LZ4F_compressEnd(impl_->lz4, out->data() + n, out->size() - n, nullptr);
      if (LZ4F_isError(end)) return fail(Error::kIo, std::string("lz4: ") + LZ4F_getErrorName(end));
      n += end;
      return n;
    }
  }
  return fail(Error::kUnsupported, "unknown compression");
}

BagResult<void> decompress(const std::string& compression, std::span<const std::uint8_t> in,
                           std::uint64_t uncompressed_size, std::vector<std::uint8_t>* out,
                           const std::string& where) {
  if (compression.empty()) {
    if (in.size() != uncompressed_size) {
      return fail(Error::kCorrupt, where + ": uncompressed chunk holds " +
                                       std::to_string(in.size()) + " bytes but declares " +
                                       std::to_string(uncompressed_size));
    }
    out->assign(in.begin(), in.end());
    return {};
  }
  if (compression == "zstd") {
    const unsigned long long declared = ZSTD_getFrameContentSize(in.data(), in.size());
    if (declared == ZSTD_CONTENTSIZE_ERROR) {
      return fail(Error::kCorrupt, where + ": not a zstd frame");
    }
    if (declared != ZSTD_CONTENTSIZE_UNKNOWN && declared != uncompressed_size) {
      return fail(Error::kCorrupt, where + ": zstd frame holds " + std::to_string(declared) +
                                       " bytes but the chunk declares " +
                                       std::to_string(uncompressed_size));
    }
    out->resize(uncompressed_size);
    const std::size_t n = ZSTD_decompress(out->data(), out->size(), in.data(), in.size());
    if (ZSTD_isError(n)) {
      return fail(Error::kCorrupt, where + ": zstd: " + ZSTD_getErrorName(n));
    }
    if (n != uncompressed_size) {
      return fail(Error::kCorrupt, where + ": zstd produced " + std::to_string(n) +
                                       " bytes, expected " + std::to_string(uncompressed_size));
    }
    return {};
  }
  if (compression == "lz4") {
    LZ4F_dctx* dctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&dctx, LZ4F_VERSION))) {
      return fail(Error::kIo, "LZ4F_createDecompressionContext failed");
    }
    struct Free {
      LZ4F_dctx* d;
      ~Free() { LZ4F_freeDecompressionContext(d); }
    } guard{dctx};
    // An lz4 block expands at most ~255x; a larger declared size means a corrupt header.
    if (uncompressed_size > in.size() * 256 + 4096) {
      return fail(Error::kCorrupt, where + ": declares " + std::to_string(uncompressed_size) +
                                       " uncompressed bytes from " + std::to_string(in.size()) +
                                       " lz4 bytes (impossible ratio)");
    }
    out->resize(uncompressed_size);
    std::size_t in_pos = 0, out_pos = 0;
    for (;;) {
      std::size_t src_n = in.size() - in_pos;
      std::size_t dst_n = out->size() - out_pos;
      const std::size_t hint =
          LZ4F_decompress(dctx, out->data() + out_pos, &dst_n, in.data() + in_pos, &src_n, nullptr);
      if (LZ4F_isError(hint)) {
        return fail(Error::kCorrupt, where + ": lz4: " + LZ4F_getErrorName(hint));
      }
      in_pos += src_n;
      out_pos += dst_n;
      if (hint == 0) break;  // frame complete
      if (src_n == 0 && dst_n == 0) {
        return fail(Error::kCorrupt, where + ": lz4 frame is truncated or larger than declared");
      }
    }
    if (out_pos != uncompressed_size || in_pos != in.size()) {
      return fail(Error::kCorrupt, where + ": lz4 produced " + std::to_string(out_pos) +
                                       " bytes from " + std::to_string(in_pos) + " of " +
                                       std::to_string(in.size()) + ", expected " +
                                       std::to_string(uncompressed_size));
    }
    return {};
  }
  return fail(Error::kUnsupported, where + ": unknown compression '" + compression + "'");
}

}  // namespace argraph::bag::codec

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
  impl_->level = effective_compression_level(c, level);
}
Compressor::~Compressor() = default;
Compressor::Compressor(Compressor&&) noexcept = default;
Compressor& Compressor::operator=(Compressor&&) noexcept = default;

std::size_t Compressor::bound(std::size_t n) const {
  switch (impl_->kind) {
    case Compression::kNone:
      return n;
    case Compression::kZstd:
      return ZSTD_compressBound(n);
    case Compression::kLz4: {
      // Every slice (>= 64 KiB) is one block: 64 KiB blocks bound the worst case.
      LZ4F_preferences_t prefs;
      std::memset(&prefs, 0, sizeof prefs);
      prefs.frameInfo.blockSizeID = LZ4F_max64KB;
      prefs.autoFlush = 1;
      return LZ4F_compressBound(n, &prefs) + LZ4F_HEADER_SIZE_MAX + 16;
    }
  }
  return n;
}

namespace {
// The smallest LZ4 frame block size that holds a slice.
LZ4F_blockSizeID_t lz4_block_for(std::size_t slice_bytes) {
  if (slice_bytes <= (64u << 10)) return LZ4F_max64KB;
  if (slice_bytes <= (256u << 10)) return LZ4F_max256KB;
  if (slice_bytes <= (1u << 20)) return LZ4F_max1MB;
  return LZ4F_max4MB;
}
}  // namespace

BagResult<std::size_t> Compressor::compress_sliced(std::span<const std::uint8_t> in,
                                                   std::uint8_t* dst, std::size_t capacity,
                                                   std::size_t slice_bytes,
                                                   const SliceFn& on_slice) {
  if (slice_bytes < (64u << 10)) {
    return fail(Error::kInvalidArgument,
                "compress: slice_bytes must be >= 64 KiB, got " + std::to_string(slice_bytes));
  }
  if (capacity < bound(in.size())) {
    return fail(Error::kInvalidArgument, "compress: output capacity " + std::to_string(capacity) +
                                             " below the bound " +
                                             std::to_string(bound(in.size())) + " for " +
                                             std::to_string(in.size()) + " input bytes");
  }
  auto slice_at = [&](std::size_t at) {
    return in.subspan(at, std::min(slice_bytes, in.size() - at));
  };
  switch (impl_->kind) {
    case Compression::kNone:
      for (std::size_t at = 0; at < in.size(); at += slice_bytes) {
        const auto s = slice_at(at);
        std::memcpy(dst + at, s.data(), s.size());
        on_slice(s, std::span<const std::uint8_t>(dst + at, s.size()));
      }
      return in.size();
    case Compression::kZstd: {
      if (!impl_->zstd) impl_->zstd = ZSTD_createCCtx();
      if (!impl_->zstd) return fail(Error::kIo, "ZSTD_createCCtx failed");
      ZSTD_CCtx* z = impl_->zstd;
      auto zfail = [](std::size_t e) {
        return fail(Error::kIo, std::string("zstd: ") + ZSTD_getErrorName(e));
      };
      std::size_t e = ZSTD_CCtx_reset(z, ZSTD_reset_session_only);
      if (!ZSTD_isError(e)) e = ZSTD_CCtx_setParameter(z, ZSTD_c_compressionLevel, impl_->level);
      if (!ZSTD_isError(e)) e = ZSTD_CCtx_setPledgedSrcSize(z, in.size());  // content size
      if (ZSTD_isError(e)) return zfail(e);
      ZSTD_outBuffer out{dst, capacity, 0};
      std::size_t reported = 0;
      for (std::size_t at = 0; at < in.size(); at += slice_bytes) {
        const auto s = slice_at(at);
        ZSTD_inBuffer src{s.data(), s.size(), 0};
        while (src.pos < src.size) {
          e = ZSTD_compressStream2(z, &out, &src, ZSTD_e_continue);
          if (ZSTD_isError(e)) return zfail(e);
        }
        on_slice(s, std::span<const std::uint8_t>(dst + reported, out.pos - reported));
        reported = out.pos;
      }
      ZSTD_inBuffer none{nullptr, 0, 0};
      do {
        e = ZSTD_compressStream2(z, &out, &none, ZSTD_e_end);
        if (ZSTD_isError(e)) return zfail(e);
      } while (e != 0);
      on_slice({}, std::span<const std::uint8_t>(dst + reported, out.pos - reported));
      return out.pos;
    }
    case Compression::kLz4: {
      if (!impl_->lz4) {
        if (LZ4F_isError(LZ4F_createCompressionContext(&impl_->lz4, LZ4F_VERSION))) {
          return fail(Error::kIo, "LZ4F_createCompressionContext failed");
        }
      }
      auto lfail = [](std::size_t e) {
        return fail(Error::kIo, std::string("lz4: ") + LZ4F_getErrorName(e));
      };
      // One frame of independent blocks, one per slice (autoFlush: straight from the input,
      // no staging copy), without block or content checksums (the chunk has its own CRC),
      // content size stored. LZ4F levels < 3 are lz4's fast mode, acceleration 1 - level
      // for levels < 0 (the level is already effective_compression_level()).
      LZ4F_preferences_t prefs;
      std::memset(&prefs, 0, sizeof prefs);
      prefs.frameInfo.blockSizeID = lz4_block_for(slice_bytes);
      prefs.frameInfo.blockMode = LZ4F_blockIndependent;
      prefs.frameInfo.contentSize = in.size();
      prefs.compressionLevel = impl_->level;
      prefs.autoFlush = 1;
      std::size_t n = LZ4F_compressBegin(impl_->lz4, dst, capacity, &prefs);
      if (LZ4F_isError(n)) return lfail(n);
      std::size_t reported = 0;
      for (std::size_t at = 0; at < in.size(); at += slice_bytes) {
        const auto s = slice_at(at);
        const std::size_t k =
            LZ4F_compressUpdate(impl_->lz4, dst + n, capacity - n, s.data(), s.size(), nullptr);
        if (LZ4F_isError(k)) return lfail(k);
        n += k;
        on_slice(s, std::span<const std::uint8_t>(dst + reported, n - reported));
        reported = n;
      }
      const std::size_t end = LZ4F_compressEnd(impl_->lz4, dst + n, capacity - n, nullptr);
      if (LZ4F_isError(end)) return lfail(end);
      n += end;
      on_slice({}, std::span<const std::uint8_t>(dst + reported, n - reported));
      return n;
    }
  }
  return fail(Error::kUnsupported, "unknown compression");
}

BagResult<void> Compressor::compress(std::span<const std::uint8_t> in,
                                     std::vector<std::uint8_t>* out) {
  out->resize(bound(in.size()));
  auto n = compress_sliced(in, out->data(), out->size(), 256u << 10,
                           [](std::span<const std::uint8_t>, std::span<const std::uint8_t>) {});
  if (!n) return unexpected(n.error());
  out->resize(*n);
  return {};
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

#include "codec.h"

#define LZ4F_STATIC_LINKING_ONLY  // LZ4F_uncompressedUpdate (exported by liblz4 >= 1.9.3)
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>

namespace argraph::bag::codec {

struct Compressor::Impl {
  Compression kind;
  int level;
  double lz4_min_saving = 0;
  std::size_t skipped_bytes = 0;  // of the last compress_segments()
  ZSTD_CCtx* zstd = nullptr;
  LZ4F_cctx* lz4 = nullptr;
  ~Impl() {
    if (zstd) ZSTD_freeCCtx(zstd);
    if (lz4) LZ4F_freeCompressionContext(lz4);
  }
};

Compressor::Compressor(Compression c, int level, double lz4_min_saving)
    : impl_(std::make_unique<Impl>()) {
  impl_->kind = c;
  impl_->level = effective_compression_level(c, level);
  impl_->lz4_min_saving = lz4_min_saving;
}
Compressor::~Compressor() = default;
Compressor::Compressor(Compressor&&) noexcept = default;
Compressor& Compressor::operator=(Compressor&&) noexcept = default;

std::size_t Compressor::skipped_bytes() const { return impl_->skipped_bytes; }

namespace {
// The smallest LZ4 frame block size that holds a slice.
LZ4F_blockSizeID_t lz4_block_for(std::size_t slice_bytes) {
  if (slice_bytes <= (64u << 10)) return LZ4F_max64KB;
  if (slice_bytes <= (256u << 10)) return LZ4F_max256KB;
  if (slice_bytes <= (1u << 20)) return LZ4F_max1MB;
  return LZ4F_max4MB;
}

// Early abort: the smallest slice that probes the data, and how much input a probe that
// finds it incompressible stores raw (8 of the writer's 256 KiB slices).
constexpr std::size_t kLz4ProbeMin = 64u << 10;
constexpr std::size_t kLz4SkipBytes = 2u << 20;

std::size_t total_bytes(Compressor::Segments in) {
  std::size_t n = 0;
  for (const auto& s : in) n += s.size();
  return n;
}
}  // namespace

std::size_t Compressor::bound(Segments in, std::size_t slice_bytes) const {
  const std::size_t n = total_bytes(in);
  switch (impl_->kind) {
    case Compression::kNone:
      return n;
    case Compression::kZstd:
      return ZSTD_compressBound(n);
    case Compression::kLz4: {
      // Each slice is one block (stored raw where lz4 does not shrink it): its bytes, the
      // 4-byte block header, and the 4 bytes of end mark LZ4F_compressUpdate() wants room for
      // on every call; then the frame header and end mark.
      std::size_t b = LZ4F_HEADER_SIZE_MAX + 16;
      const std::size_t slice = std::max<std::size_t>(slice_bytes, 1);
      for (const auto& s : in) b += s.size() + 8 * ((s.size() + slice - 1) / slice);
      return b;
    }
  }
  return n;
}

BagResult<std::size_t> Compressor::compress_segments(Segments in, std::uint8_t* dst,
                                                     std::size_t capacity, std::size_t slice_bytes,
                                                     const SliceFn& on_slice,
                                                     std::span<const std::uint32_t> keys) {
  if (!keys.empty() && keys.size() != in.size()) {
    return fail(Error::kInvalidArgument, "compress: " + std::to_string(keys.size()) + " keys for " +
                                             std::to_string(in.size()) + " segments");
  }
  if (slice_bytes < (64u << 10) || slice_bytes > (4u << 20)) {
    return fail(Error::kInvalidArgument, "compress: slice_bytes must be in [64 KiB, 4 MiB], got " +
                                             std::to_string(slice_bytes));
  }
  impl_->skipped_bytes = 0;
  const std::size_t need = bound(in, slice_bytes);
  if (capacity < need) {
    return fail(Error::kInvalidArgument, "compress: output capacity " + std::to_string(capacity) +
                                             " below the bound " + std::to_string(need) + " for " +
                                             std::to_string(total_bytes(in)) + " input bytes");
  }
  // Calls f(slice, segment index) for every slice of every segment, in order; stops at f's
  // first error.
  auto each_slice = [&](auto&& f) -> BagResult<void> {
    for (std::size_t i = 0; i < in.size(); ++i) {
      const auto& seg = in[i];
      for (std::size_t at = 0; at < seg.size(); at += slice_bytes) {
        auto r = f(seg.subspan(at, std::min(slice_bytes, seg.size() - at)), i);
        if (!r) return r;
      }
    }
    return {};
  };
  switch (impl_->kind) {
    case Compression::kNone: {
      std::size_t n = 0;
      (void)each_slice([&](std::span<const std::uint8_t> s, std::size_t) -> BagResult<void> {
        std::memcpy(dst + n, s.data(), s.size());
        on_slice(s, std::span<const std::uint8_t>(dst + n, s.size()));
        n += s.size();
        return {};
      });
      return n;
    }
    case Compression::kZstd: {
      if (!impl_->zstd) impl_->zstd = ZSTD_createCCtx();
      if (!impl_->zstd) return fail(Error::kIo, "ZSTD_createCCtx failed");
      ZSTD_CCtx* z = impl_->zstd;
      auto zfail = [](std::size_t e) {
        return fail(Error::kIo, std::string("zstd: ") + ZSTD_getErrorName(e));
      };
      std::size_t e = ZSTD_CCtx_reset(z, ZSTD_reset_session_only);
      if (!ZSTD_isError(e)) e = ZSTD_CCtx_setParameter(z, ZSTD_c_compressionLevel, impl_->level);
      if (!ZSTD_isError(e)) e = ZSTD_CCtx_setPledgedSrcSize(z, total_bytes(in));  // content size
      if (ZSTD_isError(e)) return zfail(e);
      ZSTD_outBuffer out{dst, capacity, 0};
      std::size_t reported = 0;
      auto r = each_slice([&](std::span<const std::uint8_t> s, std::size_t) -> BagResult<void> {
        ZSTD_inBuffer src{s.data(), s.size(), 0};
        while (src.pos < src.size) {
          e = ZSTD_compressStream2(z, &out, &src, ZSTD_e_continue);
          if (ZSTD_isError(e)) return zfail(e);
        }
        on_slice(s, std::span<const std::uint8_t>(dst + reported, out.pos - reported));
        reported = out.pos;
        return {};
      });
      if (!r) return unexpected(r.error());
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
      // no staging copy, so a block ends where a segment does), without block or content
      // checksums (the chunk has its own CRC), content size stored. LZ4F levels < 3 are lz4's
      // fast mode, acceleration 1 - level for levels < 0 (the level is already
      // effective_compression_level()).
      LZ4F_preferences_t prefs;
      std::memset(&prefs, 0, sizeof prefs);
      prefs.frameInfo.blockSizeID = lz4_block_for(slice_bytes);
      prefs.frameInfo.blockMode = LZ4F_blockIndependent;
      prefs.frameInfo.contentSize = total_bytes(in);
      prefs.compressionLevel = impl_->level;
      prefs.autoFlush = 1;
      std::size_t n = LZ4F_compressBegin(impl_->lz4, dst, capacity, &prefs);
      if (LZ4F_isError(n)) return lfail(n);
      // Early abort (lz4_min_saving > 0): a slice of at least kLz4ProbeMin bytes that lz4
      // shrinks by less than that fraction marks its stream as incompressible, and the
      // stream's next kLz4SkipBytes go into raw blocks (the LZ4 frame format's uncompressed
      // blocks) without being offered to lz4; the stream's slice after them is the next
      // probe. A stream is the segments of one key (the writer: a channel's large messages;
      // key 0 and no keys: everything else, as one stream), so a topic that compresses is
      // not stored raw for following one that does not. The state is the call's own, so a
      // chunk's bytes do not depend on the thread or the chunks before it. Small slices
      // (record headers, small messages) are always compressed and change no state.
      const double min_saving = impl_->lz4_min_saving;
      struct Stream {
        std::uint32_t key;
        std::size_t seen = 0, raw_until = 0;  // bytes of the stream
      };
      std::vector<Stream> streams;
      auto stream_of = [&](std::size_t seg) -> Stream& {
        const std::uint32_t key = keys.empty() ? 0 : keys[seg];
        for (auto& st : streams)
          if (st.key == key) return st;
        return streams.emplace_back(Stream{key});
      };
      std::size_t reported = 0;
      auto r = each_slice([&](std::span<const std::uint8_t> s, std::size_t seg) -> BagResult<void> {
        std::size_t k;
        const bool probe = min_saving > 0 && s.size() >= kLz4ProbeMin;
        Stream* st = probe ? &stream_of(seg) : nullptr;
        if (st && st->seen < st->raw_until) {
          k = LZ4F_uncompressedUpdate(impl_->lz4, dst + n, capacity - n, s.data(), s.size(),
                                      nullptr);
          if (LZ4F_isError(k)) return lfail(k);
          impl_->skipped_bytes += s.size();
        } else {
          k = LZ4F_compressUpdate(impl_->lz4, dst + n, capacity - n, s.data(), s.size(), nullptr);
          if (LZ4F_isError(k)) return lfail(k);
          // k: the block's 4-byte header and its bytes (the slice itself when stored raw).
          if (st && double(k - 4) > double(s.size()) * (1.0 - min_saving)) {
            st->raw_until = st->seen + s.size() + kLz4SkipBytes;
          }
        }
        if (st) st->seen += s.size();
        n += k;
        on_slice(s, std::span<const std::uint8_t>(dst + reported, n - reported));
        reported = n;
        return {};
      });
      if (!r) return unexpected(r.error());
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
  constexpr std::size_t kSlice = 256u << 10;
  const std::span<const std::uint8_t> one[] = {in};
  out->resize(bound(one, kSlice));
  auto n =
      compress_segments(one, out->data(), out->size(), kSlice,
                        [](std::span<const std::uint8_t>, std::span<const std::uint8_t>) {}, {});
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

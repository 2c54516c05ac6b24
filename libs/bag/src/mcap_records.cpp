// MCAP record serialisation and parsing (see mcap.h and the public specification).
#include <zlib.h>
#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <cstring>
#include <limits>

#include <argraph/bag/mcap.h>

#include "byte_io.h"
#include "crc32_impl.h"

namespace argraph::bag::mcap {

std::string opcode_name(std::uint8_t opcode) {
  static const char* kNames[] = {"Invalid",    "Header",        "Footer",          "Schema",
                                 "Channel",    "Message",       "Chunk",           "MessageIndex",
                                 "ChunkIndex", "Attachment",    "AttachmentIndex", "Statistics",
                                 "Metadata",   "MetadataIndex", "SummaryOffset",   "DataEnd"};
  if (opcode < 16) return kNames[opcode];
  char buf[32];
  std::snprintf(buf, sizeof buf, "Unknown(0x%02x)", opcode);
  return buf;
}

namespace {
// CRC-32 (reflected polynomial 0xEDB88320) by slicing-by-16: 16 table lookups per 16 bytes,
// about 4x zlib 1.2's byte-wise speed here (the recorder computes two CRCs per byte).
struct CrcTables {
  std::uint32_t t[16][256];
  CrcTables() {
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
      t[0][i] = c;
    }
    for (int k = 1; k < 16; ++k) {
      for (std::uint32_t i = 0; i < 256; ++i)
        t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xff];
    }
  }
};
const CrcTables& crc_tables() {
  static const CrcTables tables;
  return tables;
}
inline std::uint32_t load32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;  // little-endian host
}

// Raw (no pre/post inversion) table CRC over bytes, from state `crc`.
std::uint32_t crc_raw_tables(const std::uint8_t* p, std::size_t n, std::uint32_t crc) {
  const auto& T = crc_tables().t;
  while (n >= 16) {
    const std::uint32_t a = crc ^ load32(p), b = load32(p + 4), c = load32(p + 8),
                        d = load32(p + 12);
    crc = T[15][a & 0xff] ^ T[14][(a >> 8) & 0xff] ^ T[13][(a >> 16) & 0xff] ^ T[12][a >> 24] ^
          T[11][b & 0xff] ^ T[10][(b >> 8) & 0xff] ^ T[9][(b >> 16) & 0xff] ^ T[8][b >> 24] ^
          T[7][c & 0xff] ^ T[6][(c >> 8) & 0xff] ^ T[5][(c >> 16) & 0xff] ^ T[4][c >> 24] ^
          T[3][d & 0xff] ^ T[2][(d >> 8) & 0xff] ^ T[1][(d >> 16) & 0xff] ^ T[0][d >> 24];
    p += 16;
    n -= 16;
  }
  while (n-- > 0) crc = T[0][(crc ^ *p++) & 0xff] ^ (crc >> 8);
  return crc;
}

#if defined(__x86_64__)
// Carry-less multiplication folding (Intel, "Fast CRC Computation for Generic Polynomials
// Using PCLMULQDQ", reflected CRC-32): four 128-bit lanes are folded 64 bytes at a time,
// then into one lane; the last 128-bit remainder and the tail go through the tables (a raw
// CRC from state 0 over the remainder equals the CRC of everything folded into it).
__attribute__((target("pclmul,sse2"))) inline __m128i load(const std::uint8_t* q) {
  return _mm_loadu_si128(reinterpret_cast<const __m128i*>(q));
}
__attribute__((target("pclmul,sse2"))) inline __m128i fold(__m128i x, __m128i k) {
  return _mm_xor_si128(_mm_clmulepi64_si128(x, k, 0x00), _mm_clmulepi64_si128(x, k, 0x11));
}
__attribute__((target("pclmul,sse2"))) std::uint32_t crc_raw_clmul(const std::uint8_t* p,
                                                                   std::size_t n,
                                                                   std::uint32_t crc) {
  const __m128i k512 = _mm_set_epi64x(0x1c6e41596LL, 0x154442bd4LL);  // x^(512+-32) mod P
  const __m128i k128 = _mm_set_epi64x(0x0ccaa009eLL, 0x1751997d0LL);  // x^(128+-32) mod P
  __m128i x0 = _mm_xor_si128(load(p), _mm_cvtsi32_si128(int(crc)));
  __m128i x1 = load(p + 16), x2 = load(p + 32), x3 = load(p + 48);
  p += 64;
  n -= 64;
  while (n >= 64) {
    x0 = _mm_xor_si128(fold(x0, k512), load(p));
    x1 = _mm_xor_si128(fold(x1, k512), load(p + 16));
    x2 = _mm_xor_si128(fold(x2, k512), load(p + 32));
    x3 = _mm_xor_si128(fold(x3, k512), load(p + 48));
    p += 64;
    n -= 64;
  }
  __m128i x = _mm_xor_si128(fold(x0, k128), x1);
  x = _mm_xor_si128(fold(x, k128), x2);
  x = _mm_xor_si128(fold(x, k128), x3);
  while (n >= 16) {
    x = _mm_xor_si128(fold(x, k128), load(p));
    p += 16;
    n -= 16;
  }
  alignas(16) std::uint8_t rem[16];
  _mm_store_si128(reinterpret_cast<__m128i*>(rem), x);
  return crc_raw_tables(p, n, crc_raw_tables(rem, 16, 0));
}
bool have_clmul() {
  static const bool yes = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse2");
  return yes;
}

// The same folding four times wider (VPCLMULQDQ on 512-bit registers, AVX-512): four zmm
// accumulators of four 128-bit lanes each fold 256 bytes per step, by 2048 bits; then the
// four accumulators into one (by 512 bits, the 128-bit path's constant per lane), 64-byte
// blocks into it, and its four lanes into one 128-bit lane; the rest as above. Needs n >= 256.
#define ARGRAPH_VCLMUL __attribute__((target("avx512f,vpclmulqdq,pclmul,sse2")))
ARGRAPH_VCLMUL inline __m512i load512(const std::uint8_t* q) { return _mm512_loadu_si512(q); }
ARGRAPH_VCLMUL inline __m512i fold512(__m512i x, __m512i k, __m512i data) {
  // (x.lo * k.lo) ^ (x.hi * k.hi) ^ data per 128-bit lane (0x96: three-way XOR).
  return _mm512_ternarylogic_epi64(_mm512_clmulepi64_epi128(x, k, 0x00),
                                   _mm512_clmulepi64_epi128(x, k, 0x11), data, 0x96);
}
ARGRAPH_VCLMUL std::uint32_t crc_raw_vclmul(const std::uint8_t* p, std::size_t n,
                                            std::uint32_t crc) {
  // Per lane (lo, hi) = (x^(D+32), x^(D-32)) mod P, bit-reflected and shifted left by one.
  const __m512i k2048 =
      _mm512_set_epi64(0x1322d1430LL, 0x11542778aLL, 0x1322d1430LL, 0x11542778aLL, 0x1322d1430LL,
                       0x11542778aLL, 0x1322d1430LL, 0x11542778aLL);
  const __m512i k512 = _mm512_set_epi64(0x1c6e41596LL, 0x154442bd4LL, 0x1c6e41596LL, 0x154442bd4LL,
                                        0x1c6e41596LL, 0x154442bd4LL, 0x1c6e41596LL, 0x154442bd4LL);
  const __m128i k128 = _mm_set_epi64x(0x0ccaa009eLL, 0x1751997d0LL);
  __m512i x0 = _mm512_xor_si512(load512(p), _mm512_zextsi128_si512(_mm_cvtsi32_si128(int(crc))));
  __m512i x1 = load512(p + 64), x2 = load512(p + 128), x3 = load512(p + 192);
  p += 256;
  n -= 256;
  while (n >= 256) {
    x0 = fold512(x0, k2048, load512(p));
    x1 = fold512(x1, k2048, load512(p + 64));
    x2 = fold512(x2, k2048, load512(p + 128));
    x3 = fold512(x3, k2048, load512(p + 192));
    p += 256;
    n -= 256;
  }
  __m512i x = fold512(x0, k512, x1);
  x = fold512(x, k512, x2);
  x = fold512(x, k512, x3);
  while (n >= 64) {
    x = fold512(x, k512, load512(p));
    p += 64;
    n -= 64;
  }
  alignas(64) __m128i lane[4];  // the four 128-bit lanes, earliest data first
  _mm512_store_si512(lane, x);
  __m128i y = _mm_xor_si128(fold(lane[0], k128), lane[1]);
  y = _mm_xor_si128(fold(y, k128), lane[2]);
  y = _mm_xor_si128(fold(y, k128), lane[3]);
  while (n >= 16) {
    y = _mm_xor_si128(fold(y, k128), load(p));
    p += 16;
    n -= 16;
  }
  alignas(16) std::uint8_t rem[16];
  _mm_store_si128(reinterpret_cast<__m128i*>(rem), y);
  return crc_raw_tables(p, n, crc_raw_tables(rem, 16, 0));
}
#undef ARGRAPH_VCLMUL
bool have_vclmul() {
  static const bool yes =
      have_clmul() && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("vpclmulqdq");
  return yes;
}
#endif

}  // namespace

bool crc32_available(CrcImpl impl) {
  switch (impl) {
    case CrcImpl::kTables:
      return true;
#if defined(__x86_64__)
    case CrcImpl::kClmul:
      return have_clmul();
    case CrcImpl::kVclmul:
      return have_vclmul();
#else
    case CrcImpl::kClmul:
    case CrcImpl::kVclmul:
      return false;
#endif
  }
  return false;
}

std::uint32_t crc32_with(CrcImpl impl, std::span<const std::uint8_t> bytes,
                         std::uint32_t previous) {
  const std::uint8_t* p = bytes.data();
  const std::size_t n = bytes.size();
#if defined(__x86_64__)
  if (impl == CrcImpl::kVclmul && n >= 256 && have_vclmul()) {
    return ~crc_raw_vclmul(p, n, ~previous);
  }
  if (impl != CrcImpl::kTables && n >= 128 && have_clmul()) {
    return ~crc_raw_clmul(p, n, ~previous);
  }
#endif
  return ~crc_raw_tables(p, n, ~previous);
}

std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t previous) {
  return crc32_with(CrcImpl::kVclmul, bytes, previous);
}

std::uint32_t crc32_combine(std::uint32_t crc_a, std::uint32_t crc_b, std::uint64_t length_b) {
  return std::uint32_t(::crc32_combine64(crc_a, crc_b, z_off64_t(length_b)));
}

namespace {

struct OpcodeVisitor {
  std::uint8_t operator()(const Header&) const { return 0x01; }
  std::uint8_t operator()(const Footer&) const { return 0x02; }
  std::uint8_t operator()(const Schema&) const { return 0x03; }
  std::uint8_t operator()(const Channel&) const { return 0x04; }
  std::uint8_t operator()(const Message&) const { return 0x05; }
  std::uint8_t operator()(const Chunk&) const { return 0x06; }
  std::uint8_t operator()(const MessageIndex&) const { return 0x07; }
  std::uint8_t operator()(const ChunkIndex&) const { return 0x08; }
  std::uint8_t operator()(const Attachment&) const { return 0x09; }
  std::uint8_t operator()(const AttachmentIndex&) const { return 0x0A; }
  std::uint8_t operator()(const Statistics&) const { return 0x0B; }
  std::uint8_t operator()(const Metadata&) const { return 0x0C; }
  std::uint8_t operator()(const MetadataIndex&) const { return 0x0D; }
  std::uint8_t operator()(const SummaryOffset&) const { return 0x0E; }
  std::uint8_t operator()(const DataEnd&) const { return 0x0F; }
  std::uint8_t operator()(const UnknownRecord& r) const { return r.opcode; }
};

void put_kv(ByteWriter& w, const KeyValues& kv) {
  const std::size_t at = w.reserve_u32();
  for (const auto& [k, v] : kv) {
    w.str(k);
    w.str(v);
  }
  w.patch_u32_length(at);
}

struct Serialiser {
  ByteWriter& w;
  void operator()(const Header& r) {
    w.str(r.profile);
    w.str(r.library);
  }
  void operator()(const Footer& r) {
    w.u64(r.summary_start);
    w.u64(r.summary_offset_start);
    w.u32(r.summary_crc);
  }
  void operator()(const Schema& r) {
    w.u16(r.id);
    w.str(r.name);
    w.str(r.encoding);
    w.u32(std::uint32_t(r.data.size()));
    w.raw(r.data);
  }
  void operator()(const Channel& r) {
    w.u16(r.id);
    w.u16(r.schema_id);
    w.str(r.topic);
    w.str(r.message_encoding);
    put_kv(w, r.metadata);
  }
  void operator()(const Message& r) {
    w.u16(r.channel_id);
    w.u32(r.sequence);
    w.u64(r.log_time_ns);
    w.u64(r.publish_time_ns);
    w.raw(r.data);
  }
  void operator()(const Chunk& r) {
    w.u64(r.message_start_time_ns);
    w.u64(r.message_end_time_ns);
    w.u64(r.uncompressed_size);
    w.u32(r.uncompressed_crc);
    w.str(r.compression);
    w.u64(r.records.size());
    w.raw(r.records);
  }
  void operator()(const MessageIndex& r) {
    w.u16(r.channel_id);
    w.u32(std::uint32_t(r.records.size() * 16));
    for (const auto& [t, o] : r.records) {
      w.u64(t);
      w.u64(o);
    }
  }
  void operator()(const ChunkIndex& r) {
    w.u64(r.message_start_time_ns);
    w.u64(r.message_end_time_ns);
    w.u64(r.chunk_start_offset);
    w.u64(r.chunk_length);
    w.u32(std::uint32_t(r.message_index_offsets.size() * 10));
    for (const auto& [c, o] : r.message_index_offsets) {
      w.u16(c);
      w.u64(o);
    }
    w.u64(r.message_index_length);
    w.str(r.compression);
    w.u64(r.compressed_size);
    w.u64(r.uncompressed_size);
  }
  void operator()(const Attachment& r) {
    const std::size_t start = w.size();
    w.u64(r.log_time_ns);
    w.u64(r.create_time_ns);
    w.str(r.name);
    w.str(r.media_type);
    w.u64(r.data.size());
    w.raw(r.data);
    w.u32(crc32(w.view_from(start)));
  }
  void operator()(const AttachmentIndex& r) {
    w.u64(r.offset);
    w.u64(r.length);
    w.u64(r.log_time_ns);
    w.u64(r.create_time_ns);
    w.u64(r.data_size);
    w.str(r.name);
    w.str(r.media_type);
  }
  void operator()(const Statistics& r) {
    w.u64(r.message_count);
    w.u16(r.schema_count);
    w.u32(r.channel_count);
    w.u32(r.attachment_count);
    w.u32(r.metadata_count);
    w.u32(r.chunk_count);
    w.u64(r.message_start_time_ns);
    w.u64(r.message_end_time_ns);
    w.u32(std::uint32_t(r.channel_message_counts.size() * 10));
    for (const auto& [c, n] : r.channel_message_counts) {
      w.u16(c);
      w.u64(n);
    }
  }
  void operator()(const Metadata& r) {
    w.str(r.name);
    put_kv(w, r.metadata);
  }
  void operator()(const MetadataIndex& r) {
    w.u64(r.offset);
    w.u64(r.length);
    w.str(r.name);
  }
  void operator()(const SummaryOffset& r) {
    w.u8(r.group_opcode);
    w.u64(r.group_start);
    w.u64(r.group_length);
  }
  void operator()(const DataEnd& r) { w.u32(r.data_section_crc); }
  void operator()(const UnknownRecord& r) { w.raw(r.data); }
};

bool may_pad(std::uint8_t op) { return op != 0x02 && op != 0x05 && op != 0x06 && op != 0x0F; }

}  // namespace

std::uint8_t opcode_of(const Record& record) { return std::visit(OpcodeVisitor{}, record); }

std::size_t append_record(std::vector<std::uint8_t>* out, const Record& record, bool pad) {
  const std::size_t start = out->size();
  ByteWriter w(out);
  const std::uint8_t op = opcode_of(record);
  w.u8(op);
  const std::size_t len_at = w.size();
  w.u64(0);
  std::visit(Serialiser{w}, record);
  if (pad && may_pad(op)) {
    w.u8(0x01);
    w.u8(0xff);
    w.u8(0xff);
  }
  w.patch_u64(len_at, std::uint64_t(out->size() - len_at - 8));
  return out->size() - start;
}

namespace {

BagResult<KeyValues> get_kv(ByteReader& r, const char* field) {
  KeyValues kv;
  auto len = r.u32(field);
  if (!len) return unexpected(len.error());
  auto sub = r.sub(*len, field);
  if (!sub) return unexpected(sub.error());
  while (!sub->empty()) {
    auto k = sub->str(field);
    if (!k) return unexpected(k.error());
    auto v = sub->str(field);
    if (!v) return unexpected(v.error());
    kv.emplace_back(std::move(*k), std::move(*v));
  }
  return kv;
}

template <class K, class V>
BagResult<std::vector<std::pair<K, V>>> get_fixed_map(ByteReader& r, const char* field) {
  std::vector<std::pair<K, V>> out;
  auto len = r.u32(field);
  if (!len) return unexpected(len.error());
  auto sub = r.sub(*len, field);
  if (!sub) return unexpected(sub.error());
  constexpr std::size_t kEntry = sizeof(K) + sizeof(V);
  if (*len % kEntry != 0) {
    return fail(Error::kCorrupt, std::string("field ") + field + " has " + std::to_string(*len) +
                                     " bytes, not a multiple of " + std::to_string(kEntry) +
                                     sub->where());
  }
  out.reserve(*len / kEntry);
  while (!sub->empty()) {
    auto k = sub->template uint<K>(field);
    auto v = sub->template uint<V>(field);
    if (!k || !v) return fail(Error::kCorrupt, std::string("bad ") + field);
    out.emplace_back(*k, *v);
  }
  return out;
}

// Each parse_* reads fields in order; TRY returns the first error.
#define ARGRAPH_TRY(var, expr)                      \
  auto var##_r = (expr);                            \
  if (!var##_r) return unexpected(var##_r.error()); \
  auto var = std::move(*var##_r)

BagResult<Record> parse_content(std::uint8_t op, ByteReader& r) {
  switch (op) {
    case 0x01: {
      Header h;
      ARGRAPH_TRY(profile, r.str("profile"));
      ARGRAPH_TRY(library, r.str("library"));
      h.profile = std::move(profile);
      h.library = std::move(library);
      return Record(std::move(h));
    }
    case 0x02: {
      Footer f;
      ARGRAPH_TRY(a, r.u64("summary_start"));
      ARGRAPH_TRY(b, r.u64("summary_offset_start"));
      ARGRAPH_TRY(c, r.u32("summary_crc"));
      f.summary_start = a;
      f.summary_offset_start = b;
      f.summary_crc = c;
      return Record(f);
    }
    case 0x03: {
      Schema s;
      ARGRAPH_TRY(id, r.u16("id"));
      ARGRAPH_TRY(name, r.str("name"));
      ARGRAPH_TRY(enc, r.str("encoding"));
      ARGRAPH_TRY(len, r.u32("data length"));
      ARGRAPH_TRY(data, r.bytes(len, "data"));
      s.id = id;
      s.name = std::move(name);
      s.encoding = std::move(enc);
      s.data = std::move(data);
      return Record(std::move(s));
    }
    case 0x04: {
      Channel c;
      ARGRAPH_TRY(id, r.u16("id"));
      ARGRAPH_TRY(sid, r.u16("schema_id"));
      ARGRAPH_TRY(topic, r.str("topic"));
      ARGRAPH_TRY(enc, r.str("message_encoding"));
      ARGRAPH_TRY(md, get_kv(r, "metadata"));
      c.id = id;
      c.schema_id = sid;
      c.topic = std::move(topic);
      c.message_encoding = std::move(enc);
      c.metadata = std::move(md);
      return Record(std::move(c));
    }
    case 0x05: {
      Message m;
      ARGRAPH_TRY(cid, r.u16("channel_id"));
      ARGRAPH_TRY(seq, r.u32("sequence"));
      ARGRAPH_TRY(lt, r.u64("log_time"));
      ARGRAPH_TRY(pt, r.u64("publish_time"));
      m.channel_id = cid;
      m.sequence = seq;
      m.log_time_ns = lt;
      m.publish_time_ns = pt;
      ARGRAPH_TRY(data, r.bytes(r.remaining(), "data"));
      m.data = std::move(data);
      return Record(std::move(m));
    }
    case 0x06: {
      Chunk c;
      ARGRAPH_TRY(st, r.u64("message_start_time"));
      ARGRAPH_TRY(et, r.u64("message_end_time"));
      ARGRAPH_TRY(us, r.u64("uncompressed_size"));
      ARGRAPH_TRY(crc, r.u32("uncompressed_crc"));
      ARGRAPH_TRY(comp, r.str("compression"));
      ARGRAPH_TRY(len, r.u64("records length"));
      ARGRAPH_TRY(data, r.bytes(len, "records"));
      c.message_start_time_ns = st;
      c.message_end_time_ns = et;
      c.uncompressed_size = us;
      c.uncompressed_crc = crc;
      c.compression = std::move(comp);
      c.records = std::move(data);
      return Record(std::move(c));
    }
    case 0x07: {
      MessageIndex m;
      ARGRAPH_TRY(cid, r.u16("channel_id"));
      ARGRAPH_TRY(recs, (get_fixed_map<std::uint64_t, std::uint64_t>(r, "records")));
      m.channel_id = cid;
      m.records = std::move(recs);
      return Record(std::move(m));
    }
    case 0x08: {
      ChunkIndex c;
      ARGRAPH_TRY(st, r.u64("message_start_time"));
      ARGRAPH_TRY(et, r.u64("message_end_time"));
      ARGRAPH_TRY(off, r.u64("chunk_start_offset"));
      ARGRAPH_TRY(len, r.u64("chunk_length"));
      ARGRAPH_TRY(mio, (get_fixed_map<std::uint16_t, std::uint64_t>(r, "message_index_offsets")));
      ARGRAPH_TRY(mil, r.u64("message_index_length"));
      ARGRAPH_TRY(comp, r.str("compression"));
      ARGRAPH_TRY(cs, r.u64("compressed_size"));
      ARGRAPH_TRY(us, r.u64("uncompressed_size"));
      c.message_start_time_ns = st;
      c.message_end_time_ns = et;
      c.chunk_start_offset = off;
      c.chunk_length = len;
      c.message_index_offsets = std::move(mio);
      c.message_index_length = mil;
      c.compression = std::move(comp);
      c.compressed_size = cs;
      c.uncompressed_size = us;
      return Record(std::move(c));
    }
    case 0x09: {
      Attachment a;
      const std::size_t start = r.position();
      ARGRAPH_TRY(lt, r.u64("log_time"));
      ARGRAPH_TRY(ct, r.u64("create_time"));
      ARGRAPH_TRY(name, r.str("name"));
      ARGRAPH_TRY(mt, r.str("media_type"));
      ARGRAPH_TRY(len, r.u64("data length"));
      ARGRAPH_TRY(data, r.bytes(len, "data"));
      const std::size_t end = r.position();
      ARGRAPH_TRY(crc, r.u32("crc"));
      a.log_time_ns = lt;
      a.create_time_ns = ct;
      a.name = std::move(name);
      a.media_type = std::move(mt);
      a.data = std::move(data);
      a.crc = crc;
      if (crc != 0) {
        const std::uint32_t actual = mcap::crc32(r.span(start, end - start));
        if (actual != crc) {
          return fail(Error::kCrcMismatch, "attachment '" + a.name + "' CRC mismatch (stored " +
                                               std::to_string(crc) + ", computed " +
                                               std::to_string(actual) + ")" + r.where());
        }
      }
      return Record(std::move(a));
    }
    case 0x0A: {
      AttachmentIndex a;
      ARGRAPH_TRY(off, r.u64("offset"));
      ARGRAPH_TRY(len, r.u64("length"));
      ARGRAPH_TRY(lt, r.u64("log_time"));
      ARGRAPH_TRY(ct, r.u64("create_time"));
      ARGRAPH_TRY(ds, r.u64("data_size"));
      ARGRAPH_TRY(name, r.str("name"));
      ARGRAPH_TRY(mt, r.str("media_type"));
      a.offset = off;
      a.length = len;
      a.log_time_ns = lt;
      a.create_time_ns = ct;
      a.data_size = ds;
      a.name = std::move(name);
      a.media_type = std::move(mt);
      return Record(std::move(a));
    }
    case 0x0B: {
      Statistics s;
      ARGRAPH_TRY(mc, r.u64("message_count"));
      ARGRAPH_TRY(sc, r.u16("schema_count"));
      ARGRAPH_TRY(cc, r.u32("channel_count"));
      ARGRAPH_TRY(ac, r.u32("attachment_count"));
      ARGRAPH_TRY(mdc, r.u32("metadata_count"));
      ARGRAPH_TRY(chc, r.u32("chunk_count"));
      ARGRAPH_TRY(st, r.u64("message_start_time"));
      ARGRAPH_TRY(et, r.u64("message_end_time"));
      ARGRAPH_TRY(cmc, (get_fixed_map<std::uint16_t, std::uint64_t>(r, "channel_message_counts")));
      s.message_count = mc;
      s.schema_count = sc;
      s.channel_count = cc;
      s.attachment_count = ac;
      s.metadata_count = mdc;
      s.chunk_count = chc;
      s.message_start_time_ns = st;
      s.message_end_time_ns = et;
      s.channel_message_counts = std::move(cmc);
      return Record(std::move(s));
    }
    case 0x0C: {
      Metadata m;
      ARGRAPH_TRY(name, r.str("name"));
      ARGRAPH_TRY(md, get_kv(r, "metadata"));
      m.name = std::move(name);
      m.metadata = std::move(md);
      return Record(std::move(m));
    }
    case 0x0D: {
      MetadataIndex m;
      ARGRAPH_TRY(off, r.u64("offset"));
      ARGRAPH_TRY(len, r.u64("length"));
      ARGRAPH_TRY(name, r.str("name"));
      m.offset = off;
      m.length = len;
      m.name = std::move(name);
      return Record(std::move(m));
    }
    case 0x0E: {
      SummaryOffset s;
      ARGRAPH_TRY(op2, r.u8("group_opcode"));
      ARGRAPH_TRY(gs, r.u64("group_start"));
      ARGRAPH_TRY(gl, r.u64("group_length"));
      s.group_opcode = op2;
      s.group_start = gs;
      s.group_length = gl;
      return Record(s);
    }
    case 0x0F: {
      DataEnd d;
      ARGRAPH_TRY(crc, r.u32("data_section_crc"));
      d.data_section_crc = crc;
      return Record(d);
    }
    default: {
      UnknownRecord u;
      u.opcode = op;
      ARGRAPH_TRY(data, r.bytes(r.remaining(), "data"));
      u.data = std::move(data);
      return Record(std::move(u));
    }
  }
}
#undef ARGRAPH_TRY

}  // namespace

BagResult<Record> parse_record(std::uint8_t opcode, std::span<const std::uint8_t> content,
                               std::uint64_t file_offset) {
  if (opcode == 0) {
    return fail(Error::kCorrupt, "invalid opcode 0x00 at byte " + std::to_string(file_offset));
  }
  ByteReader r(content, file_offset + kRecordPrefixBytes, opcode_name(opcode), file_offset);
  return parse_content(opcode, r);
}

}  // namespace argraph::bag::mcap

// IndexedReader (summary + chunk indexes), info() and recover().
#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstring>
#include <ctime>
#include <queue>
#include <set>

#include <argraph/bag/mcap_reader.h>

#include "codec.h"
#include "mapped_file.h"

namespace argraph::bag {

using mcap::Bytes;

struct IndexedReader::Impl {
  std::shared_ptr<MappedFile> map;
  std::string path;
  ReaderOptions opt;
  FileSummary summary;

  std::span<const std::uint8_t> bytes() const { return {map->data, map->size}; }
};

IndexedReader::IndexedReader() = default;
IndexedReader::~IndexedReader() = default;
IndexedReader::IndexedReader(IndexedReader&&) noexcept = default;
IndexedReader& IndexedReader::operator=(IndexedReader&&) noexcept = default;

const FileSummary& IndexedReader::summary() const { return impl_->summary; }

BagResult<IndexedReader> IndexedReader::open(const std::string& path,
                                             const ReaderOptions& options) {
  auto m = MappedFile::open(path);
  if (!m) return unexpected(m.error());
  IndexedReader r;
  r.impl_ = std::make_unique<Impl>();
  Impl& s = *r.impl_;
  s.map = *m;
  s.path = path;
  s.opt = options;
  const auto data = s.bytes();
  const std::size_t n = data.size();
  if (n < 8 + 9 + mcap::kFooterRecordBytes + 8) {
    return fail(Error::kTruncated, path + ": " + std::to_string(n) +
                                       " bytes is too short for an MCAP file with a Footer");
  }
  if (std::memcmp(data.data(), mcap::kMagic, 8) != 0) {
    return fail(Error::kCorrupt, path + ": bad magic at byte 0: not an MCAP file");
  }
  if (std::memcmp(data.data() + n - 8, mcap::kMagic, 8) != 0) {
    return fail(Error::kTruncated, path + ": no trailing magic at byte " + std::to_string(n - 8) +
                                       " (file truncated or not closed)");
  }
  const std::size_t footer_at = n - 8 - mcap::kFooterRecordBytes;
  std::uint64_t flen;
  std::memcpy(&flen, data.data() + footer_at + 1, 8);
  if (data[footer_at] != std::uint8_t(mcap::Opcode::kFooter) || flen != 20) {
    return fail(Error::kCorrupt, path + ": no Footer record at byte " + std::to_string(footer_at));
  }
  auto fr = mcap::parse_record(data[footer_at], data.subspan(footer_at + 9, 20), footer_at);
  if (!fr) return fail(fr.error().code, path + ": " + fr.error().message);
  s.summary.footer = std::get<mcap::Footer>(*fr);
  const mcap::Footer& f = s.summary.footer;
  // Header.
  {
    std::uint64_t hlen;
    std::memcpy(&hlen, data.data() + 9, 8);
    if (data[8] != std::uint8_t(mcap::Opcode::kHeader) || hlen > n - 17) {
      return fail(Error::kCorrupt, path + ": no Header record at byte 8");
    }
    auto h = mcap::parse_record(data[8], data.subspan(17, hlen), 8);
    if (!h) return fail(h.error().code, path + ": " + h.error().message);
    s.summary.header = std::get<mcap::Header>(*h);
  }
  if (f.summary_start == 0) {
    return fail(Error::kCorrupt, path +
                                     ": the file has no summary section (read it with "
                                     "StreamReader, or rewrite it with recover())");
  }
  if (f.summary_start < 8 || f.summary_start > footer_at ||
      (f.summary_offset_start != 0 &&
       (f.summary_offset_start < f.summary_start || f.summary_offset_start > footer_at))) {
    return fail(Error::kCorrupt, path + ": Footer at byte " + std::to_string(footer_at) +
                                     " points outside the file (summary_start " +
                                     std::to_string(f.summary_start) + ")");
  }
  if (options.validate_crcs && f.summary_crc != 0) {
    const std::uint32_t actual =
        mcap::crc32(data.subspan(f.summary_start, footer_at + 9 + 16 - f.summary_start));
    if (actual != f.summary_crc) {
      return fail(Error::kCrcMismatch, path + ": summary CRC mismatch (stored " +
                                           std::to_string(f.summary_crc) + ", computed " +
                                           std::to_string(actual) + ")");
    }
  }
  const std::size_t end = f.summary_offset_start ? f.summary_offset_start : footer_at;
  std::size_t pos = f.summary_start;
  const std::size_t stop = footer_at;
  while (pos < stop) {
    if (stop - pos < 9)
      return fail(Error::kCorrupt, path + ": summary record cut at byte " + std::to_string(pos));
    const std::uint8_t op = data[pos];
    std::uint64_t len;
    std::memcpy(&len, data.data() + pos + 1, 8);
    if (len > stop - pos - 9) {
      return fail(Error::kCorrupt, path + ": summary record at byte " + std::to_string(pos) +
                                       " runs past the Footer");
    }
    auto rec = mcap::parse_record(op, data.subspan(pos + 9, len), pos);
    if (!rec) return fail(rec.error().code, path + ": " + rec.error().message);
    std::visit(
        [&](auto& x) {
          using T = std::decay_t<decltype(x)>;
          if constexpr (std::is_same_v<T, mcap::Schema>) s.summary.schemas[x.id] = std::move(x);
          if constexpr (std::is_same_v<T, mcap::Channel>) s.summary.channels[x.id] = std::move(x);
          if constexpr (std::is_same_v<T, mcap::Statistics>) s.summary.statistics = std::move(x);
          if constexpr (std::is_same_v<T, mcap::ChunkIndex>)
            s.summary.chunk_indexes.push_back(std::move(x));
          if constexpr (std::is_same_v<T, mcap::AttachmentIndex>)
            s.summary.attachment_indexes.push_back(std::move(x));
          if constexpr (std::is_same_v<T, mcap::MetadataIndex>)
            s.summary.metadata_indexes.push_back(std::move(x));
          if constexpr (std::is_same_v<T, mcap::SummaryOffset>)
            s.summary.summary_offsets.push_back(x);
        },
        *rec);
    pos += 9 + len;
    (void)end;
  }
  return r;
}

namespace {
struct Pending {
  std::uint64_t log_time_ns;
  std::uint64_t order;
  std::uint16_t channel_id;
  mcap::Message message;
};
struct Later {
  bool operator()(const Pending& a, const Pending& b) const {
    return a.log_time_ns != b.log_time_ns ? a.log_time_ns > b.log_time_ns : a.order > b.order;
  }
};
}  // namespace

BagResult<void> IndexedReader::read_messages(
    const MessageFilter& filter,
    const std::function<bool(const mcap::Channel&, const mcap::Message&)>& fn) {
  Impl& s = *impl_;
  auto channels = s.summary.channels;
  auto wanted = [&](std::uint16_t cid) {
    if (filter.topics.empty()) return true;
    auto it = channels.find(cid);
    if (it == channels.end()) return false;
    return std::find(filter.topics.begin(), filter.topics.end(), it->second.topic) !=
           filter.topics.end();
  };
  auto in_range = [&](std::uint64_t t) { return t >= filter.start_ns && t < filter.end_ns; };

  if (s.summary.chunk_indexes.empty()) {
    // No index: scan the data section and sort.
    auto sr = StreamReader::from_bytes(s.bytes(), s.path, s.opt);
    std::vector<Pending> all;
    std::uint64_t order = 0;
    for (;;) {
      auto r = sr.next();
      if (!r) return unexpected(r.error());
      if (!*r) break;
      if (auto* c = std::get_if<mcap::Channel>(&(*r)->record)) channels.emplace(c->id, *c);
      if (auto* m = std::get_if<mcap::Message>(&(*r)->record)) {
        if (wanted(m->channel_id) && in_range(m->log_time_ns)) {
          all.push_back(Pending{m->log_time_ns, order++, m->channel_id, std::move(*m)});
        }
      }
      if (std::holds_alternative<mcap::DataEnd>((*r)->record)) break;
    }
    std::stable_sort(all.begin(), all.end(), [](const Pending& a, const Pending& b) {
      return a.log_time_ns < b.log_time_ns;
    });
    for (auto& p : all) {
      auto it = channels.find(p.channel_id);
      if (it == channels.end()) continue;
      if (!fn(it->second, p.message)) break;
    }
    return {};
  }

  std::vector<const mcap::ChunkIndex*> chunks;
  for (const auto& ci : s.summary.chunk_indexes) {
    if (ci.message_end_time_ns >= filter.start_ns && ci.message_start_time_ns < filter.end_ns) {
      chunks.push_back(&ci);
    }
  }
  std::stable_sort(chunks.begin(), chunks.end(), [](auto* a, auto* b) {
    return a->message_start_time_ns != b->message_start_time_ns
               ? a->message_start_time_ns < b->message_start_time_ns
               : a->chunk_start_offset < b->chunk_start_offset;
  });
  const auto data = s.bytes();
  std::priority_queue<Pending, std::vector<Pending>, Later> heap;
  std::uint64_t order = 0;
  Bytes buf;
  auto load = [&](const mcap::ChunkIndex& ci) -> BagResult<void> {
    const std::uint64_t at = ci.chunk_start_offset;
    const std::string where = s.path + ": Chunk at byte " + std::to_string(at);
    if (at >= data.size() || ci.chunk_length > data.size() - at || ci.chunk_length < 9 ||
        data[at] != std::uint8_t(mcap::Opcode::kChunk)) {
      return fail(Error::kCorrupt, where + " (from its Chunk Index) is not a chunk in the file");
    }
    auto rec = mcap::parse_record(data[at], data.subspan(at + 9, ci.chunk_length - 9), at);
    if (!rec) return fail(rec.error().code, s.path + ": " + rec.error().message);
    auto& c = std::get<mcap::Chunk>(*rec);
    if (c.uncompressed_size > s.opt.max_chunk_bytes) {
      return fail(Error::kCorrupt,
                  where + " claims " + std::to_string(c.uncompressed_size) + " bytes");
    }
    auto d = codec::decompress(c.compression, c.records, c.uncompressed_size, &buf, where);
    if (!d) return d;
    if (s.opt.validate_crcs && c.uncompressed_crc != 0 && mcap::crc32(buf) != c.uncompressed_crc) {
      return fail(Error::kCrcMismatch, where + ": CRC mismatch of its records");
    }
    std::size_t p = 0;
    while (p < buf.size()) {
      if (buf.size() - p < 9)
        return fail(Error::kCorrupt, where + ": record cut at chunk offset " + std::to_string(p));
      std::uint64_t len;
      std::memcpy(&len, buf.data() + p + 1, 8);
      if (len > buf.size() - p - 9) {
        return fail(Error::kCorrupt,
                    where + ": record at chunk offset " + std::to_string(p) + " too long");
      }
      const std::uint8_t op = buf[p];
      if (op == std::uint8_t(mcap::Opcode::kMessage) ||
          op == std::uint8_t(mcap::Opcode::kChannel)) {
        auto r = mcap::parse_record(op, std::span<const std::uint8_t>(buf.data() + p + 9, len), p);
        if (!r) return fail(r.error().code, where + ": " + r.error().message);
        if (auto* ch = std::get_if<mcap::Channel>(&*r)) {
          channels.emplace(ch->id, *ch);
        } else {
          auto& m = std::get<mcap::Message>(*r);
          if (wanted(m.channel_id) && in_range(m.log_time_ns)) {
            const std::uint64_t t = m.log_time_ns;
            const std::uint16_t cid = m.channel_id;
            heap.push(Pending{t, order++, cid, std::move(m)});
          }
        }
      }
      p += 9 + len;
    }
    return {};
  };
  std::size_t next_chunk = 0;
  for (;;) {
    while (next_chunk < chunks.size() &&
           (heap.empty() || chunks[next_chunk]->message_start_time_ns <= heap.top().log_time_ns)) {
      auto r = load(*chunks[next_chunk++]);
      if (!r) return r;
    }
    if (heap.empty()) break;
    Pending p = std::move(const_cast<Pending&>(heap.top()));
    heap.pop();
    auto it = channels.find(p.channel_id);
    if (it == channels.end()) continue;
    if (!fn(it->second, p.message)) break;
  }
  return {};
}

}  // namespace argraph::bag

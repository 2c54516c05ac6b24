#include <argraph/bag/mcap_reader.h>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <queue>

#include "codec.h"
#include "mapped_file.h"

namespace argraph::bag {

using mcap::Bytes;

bool ReaderOptions::IsValid(std::string* error) const {
  if (max_chunk_bytes == 0) {
    if (error) *error = "max_chunk_bytes must be > 0";
    return false;
  }
  return true;
}

BagResult<std::shared_ptr<MappedFile>> MappedFile::open(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return fail(Error::kIo, path + ": cannot open: " + std::strerror(errno));
  struct stat sb {};
  if (::fstat(fd, &sb) != 0) {
    const int e = errno;
    ::close(fd);
    return fail(Error::kIo, path + ": fstat failed: " + std::strerror(e));
  }
  auto m = std::make_shared<MappedFile>();
  m->size = std::size_t(sb.st_size);
  if (m->size > 0) {
    void* p = ::mmap(nullptr, m->size, PROT_READ, MAP_PRIVATE, fd, 0);
    if (p == MAP_FAILED) {
      const int e = errno;
      ::close(fd);
      return fail(Error::kIo, path + ": mmap failed: " + std::strerror(e));
    }
    m->data = static_cast<const std::uint8_t*>(p);
    ::madvise(p, m->size, MADV_SEQUENTIAL);
  }
  ::close(fd);
  return m;
}

MappedFile::~MappedFile() {
  if (data) ::munmap(const_cast<std::uint8_t*>(data), size);
}

// ---------------------------------------------------------------------------------------------
struct StreamReader::Impl {
  std::shared_ptr<MappedFile> map;  // may be null (borrowed bytes)
  std::span<const std::uint8_t> data;
  std::string name;
  ReaderOptions opt;

  std::uint64_t pos = 0;  // next outer record
  bool started = false, done = false, expect_magic = false;
  std::optional<Failure<Error>> error;
  std::uint64_t damaged_end = 0;  // end of the damaged record when its framing is intact
  bool damage_skippable = false;

  // Expanded chunk being returned.
  Bytes chunk;
  std::size_t chunk_pos = 0;
  bool in_chunk = false;
  std::uint64_t chunk_offset = 0, chunk_length = 0;
  std::optional<ChunkSummary> last_chunk;

  // CRC state.
  std::uint64_t summary_crc_from = 0;
  bool seen_data_end = false;

  Unexpected<Failure<Error>> set_error(Error code, std::string msg, bool skippable = false,
                                       std::uint64_t end = 0) {
    error = Failure<Error>{code, name + ": " + msg};
    damage_skippable = skippable;
    damaged_end = end;
    return unexpected(*error);
  }

  BagResult<std::optional<RecordView>> next_in_chunk() {
    const std::size_t left = chunk.size() - chunk_pos;
    const std::string where = "in the chunk at byte " + std::to_string(chunk_offset);
    if (left < mcap::kRecordPrefixBytes) {
      return set_error(
          Error::kCorrupt,
          "record prefix cut short at chunk offset " + std::to_string(chunk_pos) + " " + where,
          true, chunk_offset + chunk_length);
    }
    const std::uint8_t op = chunk[chunk_pos];
    std::uint64_t len;
    std::memcpy(&len, chunk.data() + chunk_pos + 1, 8);
    if (len > left - mcap::kRecordPrefixBytes) {
      return set_error(Error::kCorrupt,
                       mcap::opcode_name(op) + " record at chunk offset " +
                           std::to_string(chunk_pos) + " " + where + " declares " +
                           std::to_string(len) + " bytes but only " +
                           std::to_string(left - mcap::kRecordPrefixBytes) + " remain",
                       true, chunk_offset + chunk_length);
    }
    auto rec = mcap::parse_record(
        op, std::span<const std::uint8_t>(chunk.data() + chunk_pos + 9, len), chunk_pos);
    if (!rec) {
      return set_error(rec.error().code, rec.error().message + " (chunk offset) " + where, true,
                       chunk_offset + chunk_length);
    }
    RecordView v{std::move(*rec), chunk_offset, len + 9, true, chunk_pos};
    chunk_pos += 9 + len;
    if (chunk_pos >= chunk.size()) {
      in_chunk = false;
      chunk.clear();
    }
    return std::optional<RecordView>(std::move(v));
  }

  BagResult<std::optional<RecordView>> next() {
    if (error) return unexpected(*error);
    if (in_chunk) return next_in_chunk();
    if (done) return std::optional<RecordView>();
    if (expect_magic) {
      if (data.size() - pos < 8) {
        return set_error(Error::kTruncated, "file ends at byte " + std::to_string(data.size()) +
                                                " inside the trailing magic after the Footer");
      }
      if (std::memcmp(data.data() + pos, mcap::kMagic, 8) != 0) {
        return set_error(Error::kCorrupt, "bad trailing magic at byte " + std::to_string(pos));
      }
      pos += 8;
      done = true;
      return std::optional<RecordView>();
    }
    if (!started) {
      if (data.size() < 8) {
        return set_error(Error::kTruncated, "file is " + std::to_string(data.size()) +
                                                " bytes, shorter than the 8-byte MCAP magic");
      }
      if (std::memcmp(data.data(), mcap::kMagic, 8) != 0) {
        return set_error(Error::kCorrupt, "bad magic at byte 0: not an MCAP file");
      }
      started = true;
      pos = 8;
    }
    for (;;) {
      const std::uint64_t left = data.size() - pos;
      if (left == 0) {
        return set_error(Error::kTruncated,
                         "file ends at byte " + std::to_string(pos) +
                             " after a complete record but before the Footer (not closed; "
                             "`argraph bag recover` rewrites it)");
      }
      if (left < mcap::kRecordPrefixBytes) {
        return set_error(Error::kTruncated, "record prefix at byte " + std::to_string(pos) +
                                                " cut short: file ends at byte " +
                                                std::to_string(data.size()));
      }
      const std::uint8_t op = data[pos];
      std::uint64_t len;
      std::memcpy(&len, data.data() + pos + 1, 8);
      if (op == 0) {
        return set_error(Error::kCorrupt, "invalid opcode 0x00 at byte " + std::to_string(pos));
      }
      if (len > left - mcap::kRecordPrefixBytes) {
        return set_error(Error::kTruncated, mcap::opcode_name(op) + " record at byte " +
                                                std::to_string(pos) + " declares " +
                                                std::to_string(len) + " bytes but only " +
                                                std::to_string(left - mcap::kRecordPrefixBytes) +
                                                " remain (file truncated or length corrupt)");
      }
      const std::uint64_t rec_at = pos;
      const std::uint64_t rec_end = pos + 9 + len;
      const auto content = data.subspan(pos + 9, len);
      if (op == std::uint8_t(mcap::Opcode::kFooter) && len != 20) {
        return set_error(Error::kCorrupt, "Footer record at byte " + std::to_string(pos) +
                                              " has length " + std::to_string(len) +
                                              ", expected 20");
      }
      auto rec = mcap::parse_record(op, content, rec_at);
      if (!rec) return set_error(rec.error().code, rec.error().message, true, rec_end);

      if (auto* de = std::get_if<mcap::DataEnd>(&*rec)) {
        if (opt.validate_crcs && de->data_section_crc != 0) {
          const std::uint32_t actual = mcap::crc32(data.first(rec_at));
          if (actual != de->data_section_crc) {
            return set_error(Error::kCrcMismatch,
                             "data section CRC mismatch at the DataEnd record at byte " +
                                 std::to_string(rec_at) + " (stored " +
                                 std::to_string(de->data_section_crc) + ", computed " +
                                 std::to_string(actual) + "): some byte before it is damaged");
          }
        }
        seen_data_end = true;
        summary_crc_from = rec_end;
      }
      if (auto* f = std::get_if<mcap::Footer>(&*rec)) {
        if (!seen_data_end) {
          return set_error(Error::kCorrupt, "Footer at byte " + std::to_string(rec_at) +
                                                " without a DataEnd record before it");
        }
        const std::uint64_t from = seen_data_end      ? summary_crc_from
                                   : f->summary_start ? f->summary_start
                                                      : rec_at;
        if (opt.validate_crcs && f->summary_crc != 0 && from <= rec_at) {
          const std::uint32_t actual = mcap::crc32(data.subspan(from, rec_at + 9 + 16 - from));
          if (actual != f->summary_crc) {
            return set_error(Error::kCrcMismatch, "summary CRC mismatch at the Footer at byte " +
                                                      std::to_string(rec_at) + " (stored " +
                                                      std::to_string(f->summary_crc) +
                                                      ", computed " + std::to_string(actual) + ")");
          }
        }
        // The Footer is intact: return it; the trailing magic is checked by the next call.
        expect_magic = true;
        pos = rec_end;
        return std::optional<RecordView>(RecordView{std::move(*rec), rec_at, len + 9});
      }
      if (auto* c = std::get_if<mcap::Chunk>(&*rec); c && opt.expand_chunks) {
        const std::string where = "Chunk at byte " + std::to_string(rec_at);
        if (c->uncompressed_size > opt.max_chunk_bytes) {
          return set_error(Error::kCorrupt,
                           where + " claims " + std::to_string(c->uncompressed_size) +
                               " uncompressed bytes, more than the limit " +
                               std::to_string(opt.max_chunk_bytes),
                           true, rec_end);
        }
        auto d = codec::decompress(c->compression, c->records, c->uncompressed_size, &chunk, where);
        if (!d) return set_error(d.error().code, d.error().message, true, rec_end);
        if (opt.validate_crcs && c->uncompressed_crc != 0) {
          const std::uint32_t actual = mcap::crc32(chunk);
          if (actual != c->uncompressed_crc) {
            chunk.clear();
            return set_error(Error::kCrcMismatch,
                             where + ": CRC mismatch of its records (stored " +
                                 std::to_string(c->uncompressed_crc) + ", computed " +
                                 std::to_string(actual) + ")",
                             true, rec_end);
          }
        }
        pos = rec_end;
        last_chunk =
            ChunkSummary{rec_at, len + 9, c->records.size(), c->uncompressed_size, c->compression};
        if (chunk.empty()) continue;
        in_chunk = true;
        chunk_pos = 0;
        chunk_offset = rec_at;
        chunk_length = len + 9;
        return next_in_chunk();
      }
      pos = rec_end;
      return std::optional<RecordView>(RecordView{std::move(*rec), rec_at, len + 9});
    }
  }
};

StreamReader::StreamReader() = default;
StreamReader::~StreamReader() = default;
StreamReader::StreamReader(StreamReader&&) noexcept = default;
StreamReader& StreamReader::operator=(StreamReader&&) noexcept = default;

BagResult<StreamReader> StreamReader::open(const std::string& path, const ReaderOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidArgument, path + ": " + why);
  auto m = MappedFile::open(path);
  if (!m) return unexpected(m.error());
  StreamReader r = from_bytes(std::span<const std::uint8_t>((*m)->data, (*m)->size), path, options);
  r.impl_->map = *m;
  return r;
}

StreamReader StreamReader::from_bytes(std::span<const std::uint8_t> bytes, std::string name,
                                      const ReaderOptions& options) {
  StreamReader r;
  r.impl_ = std::make_unique<Impl>();
  r.impl_->data = bytes;
  r.impl_->name = std::move(name);
  r.impl_->opt = options;
  return r;
}

BagResult<std::optional<RecordView>> StreamReader::next() { return impl_->next(); }

bool StreamReader::skip_damaged_record() {
  Impl& s = *impl_;
  if (!s.error || !s.damage_skippable) return false;
  s.error.reset();
  s.in_chunk = false;
  s.chunk.clear();
  s.pos = s.damaged_end;
  s.damage_skippable = false;
  return true;
}

std::uint64_t StreamReader::position() const { return impl_->pos; }
std::uint64_t StreamReader::size() const { return impl_->data.size(); }
const StreamReader::ChunkSummary* StreamReader::last_chunk() const {
  return impl_->last_chunk ? &*impl_->last_chunk : nullptr;
}

}  // namespace argraph::bag

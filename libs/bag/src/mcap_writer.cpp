#include <argraph/bag/mcap_writer.h>

#include <fcntl.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "aligned_buffer.h"
#include "byte_io.h"
#include "codec.h"

namespace argraph::bag {

using mcap::Bytes;

std::string_view compression_name(Compression c) {
  switch (c) {
    case Compression::kNone:
      return "";
    case Compression::kLz4:
      return "lz4";
    case Compression::kZstd:
      return "zstd";
  }
  return "";
}

BagResult<Compression> parse_compression(std::string_view name) {
  if (name == "none" || name.empty()) return Compression::kNone;
  if (name == "lz4") return Compression::kLz4;
  if (name == "zstd") return Compression::kZstd;
  return fail(Error::kInvalidArgument,
              "unknown compression '" + std::string(name) + "' (expected zstd, lz4 or none)");
}

int effective_writer_threads(int writer_threads) {
  if (writer_threads > 0) return writer_threads;
  const unsigned hw = std::thread::hardware_concurrency();
  return int(std::clamp(hw == 0 ? 1u : hw, 1u, 4u));
}

int effective_compression_level(Compression c, int level) {
  if (level != 0) return level;
  switch (c) {
    case Compression::kNone:
      return 0;
    case Compression::kLz4:
      return -8;  // see WriterOptions::compression_level for the measurements
    case Compression::kZstd:
      return 1;
  }
  return 0;
}

bool WriterOptions::IsValid(std::string* error) const {
  auto bad = [&](const char* why) {
    if (error) *error = why;
    return false;
  };
  if (chunk_size_bytes < 1) return bad("chunk_size_bytes must be >= 1");
  if (chunk_size_bytes > (1ull << 32)) return bad("chunk_size_bytes must be <= 4 GiB");
  if (writer_threads < 0 || writer_threads > 64) return bad("writer_threads must be in [0, 64]");
  if (compression == Compression::kZstd && (compression_level < -7 || compression_level > 22)) {
    return bad("zstd compression_level must be in [-7, 22]");
  }
  if (!(lz4_min_saving >= 0 && lz4_min_saving < 1)) return bad("lz4_min_saving must be in [0, 1)");
  if (compression == Compression::kLz4 && compression_level > 12) {
    return bad("lz4 compression_level must be <= 12");
  }
  return true;
}

namespace {
// A piece of a chunk's records: `size` bytes at `lent` (message data the caller lent), or,
// when lent is null, at `owned_at` in the chunk's own buffer (which may move as it grows).
struct ChunkPiece {
  const std::uint8_t* lent = nullptr;
  std::size_t owned_at = 0;
  std::size_t size = 0;
  // lz4's early-abort stream (Compressor::compress_segments' keys): channel id + 1 for the
  // data of a large message, 0 for everything else.
  std::uint32_t key = 0;
};
}  // namespace

struct McapWriter::Impl {
  std::string path;
  WriterOptions opt;
  int fd = -1;   // every write but the direct chunk writes (page cache)
  int dfd = -1;  // the same file opened with O_DIRECT (direct_io), for aligned chunk writes
  bool closed = false;
  std::optional<Failure<Error>> poisoned;

  // Bytes not yet handed to the kernel, and how many were.
  Bytes out;
  std::uint64_t written = 0;
  std::uint32_t data_crc = 0;
  bool in_data_section = true;

  // Registered schemas and channels, in registration order.
  std::vector<mcap::Schema> schemas;
  std::vector<mcap::Channel> channels;
  std::map<std::uint16_t, std::size_t> schema_at, channel_at;

  // The open chunk: its records in order, as pieces of `chunk` (the bytes the writer copied:
  // record headers, definitions, small or copied messages) and message data the caller lent
  // (write_message_lent), with what keeps that data alive; chunk_bytes = their total.
  Bytes chunk;
  std::vector<ChunkPiece> chunk_pieces;
  std::vector<std::shared_ptr<const void>> chunk_keep;
  std::uint64_t chunk_bytes = 0;
  std::uint64_t chunk_start_ns = 0, chunk_end_ns = 0;
  bool chunk_has_messages = false;
  std::vector<mcap::MessageIndex> chunk_index;  // per channel, first-message order
  std::map<std::uint16_t, std::size_t> chunk_index_at;
  codec::Compressor compressor{Compression::kNone, 0};

  // Summary material.
  std::vector<mcap::ChunkIndex> chunk_indexes;
  std::vector<mcap::AttachmentIndex> attachment_indexes;
  std::vector<mcap::MetadataIndex> metadata_indexes;
  mcap::Statistics st;
  std::map<std::uint16_t, std::size_t> count_at;
  WriterStats stats;

  std::uint64_t pos() const { return written + out.size(); }
  ~Impl() {
    stop_worker();
    if (dfd >= 0) ::close(dfd);
    if (fd >= 0) ::close(fd);
  }

  BagResult<void> check() {
    std::lock_guard<std::mutex> lk(mu);
    if (poisoned) return unexpected(*poisoned);
    if (closed) return fail(Error::kClosed, path + ": writer already closed");
    return {};
  }

  // Writes bytes to the file (page cache) at its end. `known_crc` (the CRC-32 of exactly
  // these bytes, when the caller has it) saves a second pass for the data-section CRC.
  BagResult<void> write_all(std::span<const std::uint8_t> bytes,
                            std::optional<std::uint32_t> known_crc = std::nullopt) {
    if (in_data_section && opt.data_section_crc) {
      data_crc = known_crc ? mcap::crc32_combine(data_crc, *known_crc, bytes.size())
                           : mcap::crc32(bytes, data_crc);
    }
    iovec v{const_cast<std::uint8_t*>(bytes.data()), bytes.size()};
    return write_iov(fd, &v, 1);
  }

  // Writes the buffers to `to` (fd, or dfd for aligned direct writes) at the file's end, in
  // order, and advances `written`. The data-section CRC is the caller's.
  BagResult<void> write_iov(int to, iovec* v, int n) {
    while (n > 0) {
      const ssize_t w = ::pwritev(to, v, n, off_t(written));
      if (w < 0) {
        if (errno == EINTR) continue;
        std::lock_guard<std::mutex> lk(mu);
        poisoned = Failure<Error>{Error::kIo, path + ": write" + (to == dfd ? " (O_DIRECT)" : "") +
                                                  " failed at byte " + std::to_string(written) +
                                                  ": " + std::strerror(errno)};
        return unexpected(*poisoned);
      }
      if (w == 0) {
        std::lock_guard<std::mutex> lk(mu);
        poisoned = Failure<Error>{Error::kIo, path + ": write wrote nothing at byte " +
                                                  std::to_string(written) + " (disk full?)"};
        return unexpected(*poisoned);
      }
      written += std::uint64_t(w);
      std::size_t left = std::size_t(w);  // skip what was written, resume inside a buffer
      while (n > 0 && left >= v->iov_len) {
        left -= v->iov_len;
        ++v;
        --n;
      }
      if (n > 0) {
        v->iov_base = static_cast<std::uint8_t*>(v->iov_base) + left;
        v->iov_len -= left;
      }
    }
    if (opt.writeback_bytes > 0 && written - writeback_to >= opt.writeback_bytes) {
      auto wb = write_back(written);
      if (!wb) return wb;
    }
    std::lock_guard<std::mutex> lk(mu);
    stats.file_bytes = written;
    return {};
  }

  // Streaming write-back (WriterOptions::writeback_bytes): starts writing [writeback_to,
  // upto) to the disk, waits for the window before it, which was started one call ago and
  // has had the time since to complete, and drops that window from the page cache.
  std::uint64_t writeback_to = 0;    // bytes before this offset have been handed to write-back
  std::uint64_t writeback_prev = 0;  // start of the window handed over last time
  BagResult<void> write_back(std::uint64_t upto) {
    auto io_error = [&](const char* what) -> BagResult<void> {
      std::lock_guard<std::mutex> lk(mu);
      poisoned = Failure<Error>{Error::kIo, path + ": " + what + " failed at byte " +
                                                std::to_string(upto) + ": " + std::strerror(errno)};
      return unexpected(*poisoned);
    };
    if (::sync_file_range(fd, off_t(writeback_to), off_t(upto - writeback_to),
                          SYNC_FILE_RANGE_WRITE) != 0) {
      return io_error("sync_file_range");
    }
    if (writeback_to > writeback_prev) {
      const off_t from = off_t(writeback_prev), len = off_t(writeback_to - writeback_prev);
      if (::sync_file_range(fd, from, len,
                            SYNC_FILE_RANGE_WAIT_BEFORE | SYNC_FILE_RANGE_WRITE |
                                SYNC_FILE_RANGE_WAIT_AFTER) != 0) {
        return io_error("sync_file_range");
      }
      (void)::posix_fadvise(fd, from, len, POSIX_FADV_DONTNEED);
    }
    writeback_prev = writeback_to;
    writeback_to = upto;
    return {};
  }

  BagResult<void> flush_out() {
    if (out.empty()) return {};
    auto r = write_all(out);
    out.clear();
    return r;
  }

  void append(const mcap::Record& r, Bytes* to) { mcap::append_record(to, r, opt.pad_records); }

  // Extends the record at `at`, the last one in *buf, by `pad` zero bytes (counted in its
  // length): extra bytes after a record's fields, which readers skip (the MCAP `pad`
  // feature). Only for records whose format allows it (Header, Message Index, ...).
  static void pad_record(Bytes* buf, std::size_t at, std::size_t pad) {
    if (pad == 0) return;
    std::uint64_t length = 0;
    std::memcpy(&length, buf->data() + at + 1, 8);
    length += pad;
    std::memcpy(buf->data() + at + 1, &length, 8);
    buf->resize(buf->size() + pad, 0);
  }

  // Records the bytes appended to `chunk` since `from` as the chunk's next piece (of early-
  // abort stream `key`; key-0 bytes join the piece before them when it is contiguous).
  void note_owned(std::size_t from, std::uint32_t key = 0) {
    const std::size_t n = chunk.size() - from;
    if (n == 0) return;
    if (key == 0 && !chunk_pieces.empty() && !chunk_pieces.back().lent &&
        chunk_pieces.back().key == 0 &&
        chunk_pieces.back().owned_at + chunk_pieces.back().size == from) {
      chunk_pieces.back().size += n;
    } else {
      chunk_pieces.push_back(ChunkPiece{nullptr, from, n, key});
    }
    chunk_bytes += n;
  }

  // A completed chunk on its way to the file.
  struct ChunkJob {
    Bytes records;                                  // the bytes the writer copied (see ChunkPiece)
    std::vector<ChunkPiece> pieces;                 // the records, in order
    std::vector<std::shared_ptr<const void>> keep;  // lent data, released once compressed
    std::uint64_t uncompressed_bytes = 0;           // of all pieces
    std::uint64_t start_ns = 0, end_ns = 0;
    bool has_messages = false;
    std::vector<mcap::MessageIndex> index;
    std::uint64_t seq = 0;            // order of the chunk in the file
    std::uint32_t crc = 0;            // of the records (chunk_crc), computed as they are compressed
    std::uint64_t skipped_bytes = 0;  // stored raw by lz4's early abort
    // The Chunk record as it goes to the file: its header (head_bytes), then the payload
    // (payload_bytes; compressed, or the records copied for an aligned direct write),
    // then, when written, the Message Indexes. Grows only (no zero-filling per chunk).
    AlignedBuffer group;
    std::size_t head_bytes = 0, payload_bytes = 0;
    bool payload_in_records = false;  // uncompressed through the page cache: no copy
    std::uint32_t group_crc = 0;      // data-section CRC of header + payload
    Bytes tail;                       // the Message Indexes (and padding)
  };
  // Worker threads (background_thread): `threads` workers each take the oldest queued chunk,
  // compress and checksum it in parallel with the others, then write it when every earlier
  // chunk is written (file order = chunk order). At most threads + 2 chunks are in flight
  // (queued, compressing or waiting to be written), so that slow wake-ups on a loaded machine
  // do not stall the producer; jobs and their buffers are recycled.
  std::mutex mu;
  std::condition_variable cv;
  std::deque<std::unique_ptr<ChunkJob>> pending;  // to compress, oldest first
  std::size_t in_flight = 0;                      // submitted and not yet written
  std::size_t max_in_flight = 3;
  std::uint64_t next_seq = 0;    // given to the next submitted chunk
  std::uint64_t next_write = 0;  // the chunk whose turn it is to be written
  bool quit = false;
  std::vector<std::thread> workers;
  std::vector<std::unique_ptr<ChunkJob>> spare_jobs;
  std::unique_ptr<ChunkJob> inline_job;

  // Input slices in which a chunk is compressed and checksummed while in the cache (lz4:
  // one independent block each). 256 KiB in and out fit a core's L2 cache.
  static constexpr std::size_t kSliceBytes = 256u << 10;

  std::size_t chunk_head_bytes() const {
    return 1 + 8 + 8 + 8 + 8 + 4 + 4 + compression_name(opt.compression).size() + 8;
  }

  // Compresses a chunk and checksums its records and payload, building the Chunk record's
  // header and payload in job.group, then releases the lent data (any thread; touches only
  // the job and `codec`).
  BagResult<void> compress(ChunkJob& job, codec::Compressor& codec) {
    const std::size_t head = chunk_head_bytes();
    const bool none = opt.compression == Compression::kNone;
    // The payload's CRC for the data section; uncompressed, it is the chunk CRC.
    const bool payload_crc = opt.data_section_crc && !(none && opt.chunk_crc);
    std::uint32_t rcrc = 0, pcrc = 0;
    job.head_bytes = head;
    job.skipped_bytes = 0;
    job.payload_in_records =
        none && dfd < 0 && (job.pieces.empty() || (job.pieces.size() == 1 && !job.pieces[0].lent));
    if (job.payload_in_records) {
      job.group.reserve(head, 0);
      job.payload_bytes = job.records.size();
      if (opt.chunk_crc || payload_crc) rcrc = mcap::crc32(job.records);
      pcrc = rcrc;
    } else {
      std::vector<std::span<const std::uint8_t>> in;
      std::vector<std::uint32_t> keys;
      in.reserve(job.pieces.size());
      keys.reserve(job.pieces.size());
      for (const auto& p : job.pieces) {
        in.emplace_back(p.lent ? p.lent : job.records.data() + p.owned_at, p.size);
        keys.push_back(p.key);
      }
      job.group.reserve(head + codec.bound(in, kSliceBytes) + kDirectIoAlign, 0);
      auto n = codec.compress_segments(
          in, job.group.data() + head, job.group.capacity() - head, kSliceBytes,
          [&](std::span<const std::uint8_t> in_slice, std::span<const std::uint8_t> out) {
            // Both CRCs while the slice and its output are in the cache.
            if (opt.chunk_crc) rcrc = mcap::crc32(in_slice, rcrc);
            if (payload_crc) pcrc = mcap::crc32(out, pcrc);
          },
          keys);
      job.keep.clear();  // the lent data has been read
      if (!n) return unexpected(n.error());
      job.payload_bytes = *n;
      job.skipped_bytes = codec.skipped_bytes();
      if (none && !payload_crc) pcrc = rcrc;
    }
    job.crc = opt.chunk_crc ? rcrc : 0;
    const std::string_view comp = compression_name(opt.compression);
    Bytes h;
    h.reserve(head);
    mcap::ByteWriter w(&h);
    w.u8(std::uint8_t(mcap::Opcode::kChunk));
    w.u64(8 + 8 + 8 + 4 + 4 + comp.size() + 8 + job.payload_bytes);
    w.u64(job.has_messages ? job.start_ns : 0);
    w.u64(job.has_messages ? job.end_ns : 0);
    w.u64(job.uncompressed_bytes);
    w.u32(job.crc);
    w.str(comp);
    w.u64(job.payload_bytes);
    std::memcpy(job.group.data(), h.data(), h.size());
    job.group_crc =
        opt.data_section_crc ? mcap::crc32_combine(mcap::crc32(h), pcrc, job.payload_bytes) : 0;
    return {};
  }

  // Writes a compressed chunk and its message indexes. Called for one chunk at a time, in
  // chunk order (inline, or by the worker whose turn it is); the main thread touches no file
  // state meanwhile.
  BagResult<void> write_chunk(ChunkJob& job) {
    const std::string_view comp = compression_name(opt.compression);
    const std::uint64_t chunk_start = written;
    const std::size_t body = job.head_bytes + job.payload_bytes;  // the Chunk record
    mcap::ChunkIndex ci;
    ci.message_start_time_ns = job.has_messages ? job.start_ns : 0;
    ci.message_end_time_ns = job.has_messages ? job.end_ns : 0;
    ci.chunk_start_offset = chunk_start;
    ci.chunk_length = body;
    ci.compression = std::string(comp);
    ci.compressed_size = job.payload_bytes;
    ci.uncompressed_size = job.uncompressed_bytes;
    job.tail.clear();
    std::size_t last_index_at = job.tail.size();
    if (opt.message_indexes) {
      for (const auto& mi : job.index) {
        ci.message_index_offsets.emplace_back(mi.channel_id, chunk_start + body + job.tail.size());
        last_index_at = job.tail.size();
        append(mi, &job.tail);
      }
    }
    // Direct I/O: pad the last Message Index so that the next chunk starts aligned.
    const bool direct = dfd >= 0 && !job.payload_in_records && chunk_start % kDirectIoAlign == 0;
    if (dfd >= 0 && !job.tail.empty()) {
      const std::uint64_t end = chunk_start + body + job.tail.size();
      pad_record(&job.tail, last_index_at,
                 (kDirectIoAlign - end % kDirectIoAlign) % kDirectIoAlign);
    }
    ci.message_index_length = job.tail.size();
    if (in_data_section && opt.data_section_crc) {
      data_crc = mcap::crc32(job.tail, mcap::crc32_combine(data_crc, job.group_crc, body));
    }
    BagResult<void> r;
    if (direct) {
      // One buffer: the aligned part straight to the disk, the rest (if the chunk has no
      // Message Index to pad) through the page cache.
      const std::size_t total = body + job.tail.size();
      job.group.reserve(total, body);
      if (!job.tail.empty()) std::memcpy(job.group.data() + body, job.tail.data(), job.tail.size());
      const std::size_t aligned = total / kDirectIoAlign * kDirectIoAlign;
      iovec d{job.group.data(), aligned};
      if (aligned > 0) r = write_iov(dfd, &d, 1);
      iovec rest{job.group.data() + aligned, total - aligned};
      if (r && total > aligned) r = write_iov(fd, &rest, 1);
    } else {
      iovec v[3];
      int n = 0;
      if (job.payload_in_records) {
        v[n++] = {job.group.data(), job.head_bytes};
        v[n++] = {job.records.data(), job.records.size()};
      } else {
        v[n++] = {job.group.data(), body};
      }
      v[n++] = {job.tail.data(), job.tail.size()};
      r = write_iov(fd, v, n);
    }
    if (!r) return r;
    std::lock_guard<std::mutex> lk(mu);
    if (opt.chunk_indexes) chunk_indexes.push_back(std::move(ci));
    st.chunk_count++;
    stats.chunks++;
    stats.uncompressed_chunk_bytes += job.uncompressed_bytes;
    stats.compressed_chunk_bytes += job.payload_bytes;
    stats.lz4_skipped_bytes += job.skipped_bytes;
    return {};
  }

  void worker_loop() {
    codec::Compressor codec(opt.compression, opt.compression_level, opt.lz4_min_saving);
    for (;;) {
      std::unique_lock<std::mutex> lk(mu);
      cv.wait(lk, [&] { return !pending.empty() || quit; });
      if (pending.empty()) return;
      std::unique_ptr<ChunkJob> job = std::move(pending.front());
      pending.pop_front();
      const bool skip = poisoned.has_value();
      lk.unlock();
      BagResult<void> c;
      if (!skip) c = compress(*job, codec);
      lk.lock();
      if (!c && !poisoned) poisoned = c.error();
      cv.wait(lk, [&] { return next_write == job->seq; });
      const bool write = !poisoned.has_value();
      lk.unlock();
      if (write) (void)write_chunk(*job);  // errors poison the writer
      lk.lock();
      ++next_write;
      --in_flight;
      job->records.clear();
      job->pieces.clear();
      job->keep.clear();  // also where compress() was skipped
      spare_jobs.push_back(std::move(job));
      cv.notify_all();
    }
  }

  // Waits until no chunk is in flight; returns the workers' error, if any.
  BagResult<void> wait_idle() {
    std::unique_lock<std::mutex> lk(mu);
    cv.wait(lk, [&] { return in_flight == 0; });
    if (poisoned) return unexpected(*poisoned);
    return {};
  }

  void stop_worker() {
    if (workers.empty()) return;
    {
      std::lock_guard<std::mutex> lk(mu);
      quit = true;
    }
    cv.notify_all();
    for (auto& t : workers) t.join();
    workers.clear();
  }

  // Attachments and metadata lie outside chunks. File order = call order, so the open chunk
  // goes first; `indexed(offset, length)` adds the record's summary index entry.
  template <typename Indexed>
  BagResult<void> write_outside_chunk(const mcap::Record& r, Indexed indexed) {
    if (auto ok = check(); !ok) return ok;
    if (auto ok = finish_chunk(); !ok) return ok;
    if (auto ok = wait_idle(); !ok) return ok;
    const std::uint64_t offset = pos();
    append(r, &out);
    indexed(offset, pos() - offset);
    return flush_out();
  }

  BagResult<void> finish_chunk() {
    if (chunk_bytes == 0) return {};
    std::unique_ptr<ChunkJob> job;
    std::unique_lock<std::mutex> lk(mu, std::defer_lock);
    if (workers.empty()) {
      if (!inline_job) inline_job = std::make_unique<ChunkJob>();
      job = std::move(inline_job);
    } else {
      lk.lock();
      cv.wait(lk, [&] { return in_flight < max_in_flight || poisoned; });
      if (poisoned) return unexpected(*poisoned);
      if (!spare_jobs.empty()) {
        job = std::move(spare_jobs.back());
        spare_jobs.pop_back();
      } else {
        job = std::make_unique<ChunkJob>();
      }
    }
    job->records.swap(chunk);  // the job's recycled buffer becomes the next open chunk
    chunk.clear();
    job->pieces.swap(chunk_pieces);
    chunk_pieces.clear();
    job->keep.swap(chunk_keep);
    chunk_keep.clear();
    job->uncompressed_bytes = chunk_bytes;
    chunk_bytes = 0;
    if (chunk.capacity() < opt.chunk_size_bytes) chunk.reserve(opt.chunk_size_bytes + (1u << 20));
    job->start_ns = chunk_start_ns;
    job->end_ns = chunk_end_ns;
    job->has_messages = chunk_has_messages;
    job->index.swap(chunk_index);
    chunk_index.clear();
    chunk_index_at.clear();
    chunk_has_messages = false;
    if (workers.empty()) {
      auto r = compress(*job, compressor);
      if (!r) {
        std::lock_guard<std::mutex> g(mu);
        poisoned = r.error();
      } else {
        r = write_chunk(*job);
      }
      job->keep.clear();
      inline_job = std::move(job);
      return r;
    }
    job->seq = next_seq++;
    ++in_flight;
    pending.push_back(std::move(job));
    cv.notify_all();
    return {};
  }

  // Schema/Channel records go where messages go: into the open chunk, or the data section.
  void put_definition(const mcap::Record& r) {
    if (opt.use_chunks) {
      const std::size_t at = chunk.size();
      mcap::append_record(&chunk, r, false);
      note_owned(at);
    } else {
      append(r, &out);
    }
  }

  // write_message / write_message_lent: `keep` null = copy the data.
  BagResult<void> put_message(std::uint16_t channel_id, std::uint32_t sequence,
                              std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                              std::span<const std::uint8_t> data,
                              std::shared_ptr<const void> keep) {
    auto ok = check();
    if (!ok) return ok;
    if (!channel_at.count(channel_id)) {
      return fail(Error::kInvalidArgument,
                  path + ": message on unknown channel id " + std::to_string(channel_id));
    }
    const bool lend = keep && opt.use_chunks && data.size() >= McapWriter::kMinLentBytes;
    // lz4's early abort looks at each channel's large messages on their own, so with lz4 a
    // copied one is a piece of its own too, as a lent one is (also with lz4_min_saving 0,
    // whose files then differ only where the abort stored bytes raw).
    const bool keyed = opt.use_chunks && opt.compression == Compression::kLz4 &&
                       data.size() >= McapWriter::kMinLentBytes;
    Bytes* dst = opt.use_chunks ? &chunk : &out;
    const std::uint64_t offset_in_chunk = chunk_bytes;
    const std::size_t from = chunk.size();
    {
      mcap::ByteWriter w(dst);
      w.u8(std::uint8_t(mcap::Opcode::kMessage));
      w.u64(2 + 4 + 8 + 8 + data.size());
      w.u16(channel_id);
      w.u32(sequence);
      w.u64(log_time_ns);
      w.u64(publish_time_ns);
      if (!lend && !keyed) w.raw(data);
    }
    if (opt.use_chunks) {
      note_owned(from);
      const std::uint32_t key = keyed ? std::uint32_t(channel_id) + 1 : 0;
      if (lend) {
        chunk_pieces.push_back(ChunkPiece{data.data(), 0, data.size(), key});
        chunk_bytes += data.size();
        chunk_keep.push_back(std::move(keep));
      } else if (keyed) {
        const std::size_t at = chunk.size();
        chunk.insert(chunk.end(), data.begin(), data.end());
        note_owned(at, key);
      }
      if (!chunk_has_messages) {
        chunk_start_ns = chunk_end_ns = log_time_ns;
        chunk_has_messages = true;
      } else {
        chunk_start_ns = std::min(chunk_start_ns, log_time_ns);
        chunk_end_ns = std::max(chunk_end_ns, log_time_ns);
      }
      if (opt.message_indexes) {
        auto [it, fresh] = chunk_index_at.try_emplace(channel_id, chunk_index.size());
        if (fresh) chunk_index.push_back(mcap::MessageIndex{channel_id, {}});
        chunk_index[it->second].records.emplace_back(log_time_ns, offset_in_chunk);
      }
    }
    keep.reset();  // copied (or handed to the chunk above)
    if (st.message_count == 0) {
      st.message_start_time_ns = st.message_end_time_ns = log_time_ns;
    } else {
      st.message_start_time_ns = std::min(st.message_start_time_ns, log_time_ns);
      st.message_end_time_ns = std::max(st.message_end_time_ns, log_time_ns);
    }
    st.message_count++;
    auto [cit, fresh] = count_at.try_emplace(channel_id, st.channel_message_counts.size());
    if (fresh) st.channel_message_counts.emplace_back(channel_id, 0);
    st.channel_message_counts[cit->second].second++;
    {
      std::lock_guard<std::mutex> lk(mu);
      stats.messages++;
      stats.message_bytes += data.size();
    }
    return after_record();
  }

  BagResult<void> after_record() {
    if (opt.use_chunks) {
      if (chunk_bytes >= opt.chunk_size_bytes) return finish_chunk();
    } else if (out.size() >= opt.chunk_size_bytes) {
      return flush_out();
    }
    return {};
  }
};

McapWriter::McapWriter() = default;
McapWriter::~McapWriter() {
  if (impl_ && !impl_->closed) (void)close();
}
McapWriter::McapWriter(McapWriter&&) noexcept = default;
McapWriter& McapWriter::operator=(McapWriter&& o) noexcept {
  if (this != &o) {
    if (impl_ && !impl_->closed) (void)close();
    impl_ = std::move(o.impl_);
  }
  return *this;
}

BagResult<McapWriter> McapWriter::open(const std::string& path, const WriterOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidArgument, path + ": " + why);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    return fail(Error::kIo, path + ": cannot create: " + std::strerror(errno));
  }
  McapWriter w;
  w.impl_ = std::make_unique<Impl>();
  Impl& s = *w.impl_;
  s.path = path;
  s.opt = options;
  s.fd = fd;
  if (options.direct_io) {
    s.dfd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC | O_DIRECT);
    if (s.dfd < 0 && errno == EINVAL && options.direct_io_fallback) {
      // The file system has no O_DIRECT: the page cache it is (stats().direct_io false).
    } else if (s.dfd < 0) {
      const std::string why = std::strerror(errno);
      s.closed = true;  // nothing to finish: the destructor only closes the descriptor
      return fail(Error::kIo, path + ": cannot open for direct I/O (O_DIRECT, " +
                                  "WriterOptions::direct_io): " + why);
    }
  }
  s.stats.direct_io = s.dfd >= 0;
  s.compressor =
      codec::Compressor(options.compression, options.compression_level, options.lz4_min_saving);
  s.out.insert(s.out.end(), mcap::kMagic, mcap::kMagic + 8);
  s.append(mcap::Header{options.profile, options.library}, &s.out);
  if (s.dfd >= 0 && s.out.size() <= kDirectIoAlign) {
    // The first chunk starts on a 4 KiB boundary.
    Impl::pad_record(&s.out, 8, kDirectIoAlign - s.out.size());
  }
  auto r = s.flush_out();
  if (!r) return unexpected(r.error());
  s.chunk.reserve(std::min<std::uint64_t>(options.chunk_size_bytes, 64u << 20) + (1u << 20));
  if (options.background_thread && options.use_chunks) {
    const int n = effective_writer_threads(options.writer_threads);
    s.max_in_flight = std::size_t(n) + 2;
    for (int i = 0; i < n; ++i)
      s.workers.emplace_back([impl = w.impl_.get()] { impl->worker_loop(); });
  }
  return w;
}

BagResult<std::uint16_t> McapWriter::add_schema(std::string_view name, std::string_view encoding,
                                                std::span<const std::uint8_t> data) {
  auto ok = impl_->check();
  if (!ok) return unexpected(ok.error());
  std::uint16_t id = 1;
  while (impl_->schema_at.count(id)) ++id;
  mcap::Schema s{id, std::string(name), std::string(encoding), Bytes(data.begin(), data.end())};
  auto r = add_schema(s);
  if (!r) return unexpected(r.error());
  return id;
}

BagResult<void> McapWriter::add_schema(const mcap::Schema& schema) {
  auto ok = impl_->check();
  if (!ok) return ok;
  Impl& s = *impl_;
  if (schema.id == 0) return fail(Error::kInvalidArgument, s.path + ": schema id 0 is reserved");
  if (auto it = s.schema_at.find(schema.id); it != s.schema_at.end()) {
    const auto& o = s.schemas[it->second];
    if (o.name == schema.name && o.encoding == schema.encoding && o.data == schema.data) return {};
    return fail(Error::kInvalidArgument, s.path + ": schema id " + std::to_string(schema.id) +
                                             " already added with other content");
  }
  s.schema_at[schema.id] = s.schemas.size();
  s.schemas.push_back(schema);
  s.st.schema_count++;
  s.put_definition(schema);
  return s.after_record();
}

BagResult<std::uint16_t> McapWriter::add_channel(std::string_view topic,
                                                 std::string_view message_encoding,
                                                 std::uint16_t schema_id,
                                                 const mcap::KeyValues& metadata) {
  auto ok = impl_->check();
  if (!ok) return unexpected(ok.error());
  std::uint16_t id = 1;
  while (impl_->channel_at.count(id)) ++id;
  mcap::Channel c{id, schema_id, std::string(topic), std::string(message_encoding), metadata};
  auto r = add_channel(c);
  if (!r) return unexpected(r.error());
  return id;
}

BagResult<void> McapWriter::add_channel(const mcap::Channel& channel) {
  auto ok = impl_->check();
  if (!ok) return ok;
  Impl& s = *impl_;
  if (channel.schema_id != 0 && !s.schema_at.count(channel.schema_id)) {
    return fail(Error::kInvalidArgument, s.path + ": channel '" + channel.topic +
                                             "' refers to unknown schema id " +
                                             std::to_string(channel.schema_id));
  }
  if (auto it = s.channel_at.find(channel.id); it != s.channel_at.end()) {
    const auto& o = s.channels[it->second];
    if (o.schema_id == channel.schema_id && o.topic == channel.topic &&
        o.message_encoding == channel.message_encoding && o.metadata == channel.metadata) {
      return {};
    }
    return fail(Error::kInvalidArgument, s.path + ": channel id " + std::to_string(channel.id) +
                                             " already added with other content");
  }
  s.channel_at[channel.id] = s.channels.size();
  s.channels.push_back(channel);
  s.st.channel_count++;
  s.put_definition(channel);
  return s.after_record();
}

BagResult<void> McapWriter::write_message(std::uint16_t channel_id, std::uint32_t sequence,
                                          std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                                          std::span<const std::uint8_t> data) {
  return impl_->put_message(channel_id, sequence, log_time_ns, publish_time_ns, data, nullptr);
}

BagResult<void> McapWriter::write_message_lent(std::uint16_t channel_id, std::uint32_t sequence,
                                               std::uint64_t log_time_ns,
                                               std::uint64_t publish_time_ns,
                                               std::span<const std::uint8_t> data,
                                               std::shared_ptr<const void> keep) {
  if (!keep) {
    return fail(Error::kInvalidArgument,
                impl_->path + ": write_message_lent needs `keep`, which keeps the " +
                    std::to_string(data.size()) + " lent bytes alive (got null)");
  }
  return impl_->put_message(channel_id, sequence, log_time_ns, publish_time_ns, data,
                            std::move(keep));
}

BagResult<void> McapWriter::write_message(const mcap::Message& m) {
  return write_message(m.channel_id, m.sequence, m.log_time_ns, m.publish_time_ns, m.data);
}

BagResult<void> McapWriter::write_attachment(const mcap::Attachment& a) {
  Impl& s = *impl_;
  return s.write_outside_chunk(a, [&](std::uint64_t offset, std::uint64_t length) {
    if (s.opt.attachment_indexes) {
      s.attachment_indexes.push_back(mcap::AttachmentIndex{
          offset, length, a.log_time_ns, a.create_time_ns, a.data.size(), a.name, a.media_type});
    }
    s.st.attachment_count++;
  });
}

BagResult<void> McapWriter::write_metadata(const mcap::Metadata& m) {
  Impl& s = *impl_;
  return s.write_outside_chunk(m, [&](std::uint64_t offset, std::uint64_t length) {
    if (s.opt.metadata_indexes)
      s.metadata_indexes.push_back(mcap::MetadataIndex{offset, length, m.name});
    s.st.metadata_count++;
  });
}

BagResult<void> McapWriter::flush() {
  auto ok = impl_->check();
  if (!ok) return ok;
  auto r = impl_->finish_chunk();
  if (!r) return r;
  r = impl_->wait_idle();
  if (!r) return r;
  return impl_->flush_out();
}

BagResult<void> McapWriter::close() {
  if (!impl_) return fail(Error::kClosed, "writer was moved from");
  auto ok = impl_->check();
  if (!ok) return ok;
  Impl& s = *impl_;
  auto r = s.finish_chunk();
  if (!r) return r;
  r = s.wait_idle();
  if (!r) return r;
  s.stop_worker();
  r = s.flush_out();
  if (!r) return r;
  s.append(mcap::DataEnd{s.opt.data_section_crc ? s.data_crc : 0u}, &s.out);
  s.in_data_section = false;

  const std::uint64_t summary_start = s.pos();
  const std::size_t summary_at = s.out.size();
  struct Group {
    mcap::Opcode op;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  auto group = [&](mcap::Opcode op, auto&& body) {
    const std::uint64_t start = s.pos();
    body();
    if (s.pos() != start) groups.push_back({op, start, s.pos() - start});
  };
  if (s.opt.repeat_schemas) {
    group(mcap::Opcode::kSchema, [&] {
      for (const auto& x : s.schemas) s.append(x, &s.out);
    });
  }
  if (s.opt.repeat_channels) {
    group(mcap::Opcode::kChannel, [&] {
      for (const auto& x : s.channels) s.append(x, &s.out);
    });
  }
  if (s.opt.statistics) group(mcap::Opcode::kStatistics, [&] { s.append(s.st, &s.out); });
  group(mcap::Opcode::kMetadataIndex, [&] {
    for (const auto& x : s.metadata_indexes) s.append(x, &s.out);
  });
  group(mcap::Opcode::kAttachmentIndex, [&] {
    for (const auto& x : s.attachment_indexes) s.append(x, &s.out);
  });
  group(mcap::Opcode::kChunkIndex, [&] {
    for (const auto& x : s.chunk_indexes) s.append(x, &s.out);
  });
  const bool has_summary = s.pos() != summary_start;
  std::uint64_t summary_offset_start = 0;
  if (s.opt.summary_offsets && has_summary) {
    summary_offset_start = s.pos();
    for (const auto& g : groups) {
      s.append(mcap::SummaryOffset{std::uint8_t(g.op), g.start, g.length}, &s.out);
    }
  }
  mcap::Footer footer{has_summary ? summary_start : 0, summary_offset_start, 0};
  {
    mcap::ByteWriter w(&s.out);
    w.u8(std::uint8_t(mcap::Opcode::kFooter));
    w.u64(20);
    w.u64(footer.summary_start);
    w.u64(footer.summary_offset_start);
  }
  if (s.opt.summary_crc) {
    footer.summary_crc = mcap::crc32(
        std::span<const std::uint8_t>(s.out.data() + summary_at, s.out.size() - summary_at));
  }
  {
    mcap::ByteWriter w(&s.out);
    w.u32(footer.summary_crc);
  }
  s.out.insert(s.out.end(), mcap::kMagic, mcap::kMagic + 8);
  r = s.flush_out();
  if (!r) return r;
  s.closed = true;
  if (s.dfd >= 0) {
    ::close(s.dfd);
    s.dfd = -1;
  }
  if (s.opt.sync_on_close && ::fdatasync(s.fd) != 0) {
    const std::string why = std::strerror(errno);
    ::close(s.fd);
    s.fd = -1;
    return fail(Error::kIo, s.path + ": fdatasync failed: " + why);
  }
  if (::close(s.fd) != 0) {
    return fail(Error::kIo, s.path + ": close failed: " + std::strerror(errno));
  }
  s.fd = -1;
  return {};
}

WriterStats McapWriter::stats() const {
  if (!impl_) return {};
  std::lock_guard<std::mutex> lk(impl_->mu);
  return impl_->stats;
}
const std::string& McapWriter::path() const { return impl_->path; }

}  // namespace argraph::bag

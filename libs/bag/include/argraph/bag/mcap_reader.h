#pragma once
// argraph::bag — reading MCAP files: a streaming reader (every record in file order, chunks
// expanded), an indexed reader (summary section, messages in log-time order through the
// chunk indexes), `info()` (what `argraph bag info` prints) and `recover()` (rewrites a
// damaged or unclosed file with a full summary).
//
// Damaged input: the streaming reader returns every intact record before the damage, then
// an error (kTruncated, kCorrupt or kCrcMismatch) whose message names the file and the byte
// offset of the damaged record. It never reads out of bounds and never allocates more than
// the input can justify (chunk sizes are checked against the codec frame before allocating).
// Unknown opcodes are returned as UnknownRecord; bytes after the known fields of a record
// are skipped (the specification's forward compatibility, the conformance `pad` feature).
//
// Ownership: a reader opened from a path maps the file read-only (mmap) and owns the map;
// from_bytes() readers borrow the caller's bytes, which must outlive the reader.
// Thread-safety: readers are not thread-safe; the free functions are reentrant.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <argraph/bag/mcap.h>
#include <argraph/bag/mcap_writer.h>

namespace argraph::bag {

struct ReaderOptions {
  /// Check chunk CRCs, the data-section CRC (at Data End), the summary CRC (at the Footer)
  /// and attachment CRCs; a mismatch is an error (kCrcMismatch). A stored CRC of 0 means
  /// "not computed" and is not checked.
  bool validate_crcs = true;
  /// Return the records inside each chunk instead of the Chunk record itself.
  bool expand_chunks = true;
  /// Refuse chunks that claim more uncompressed bytes than this (protects against corrupt
  /// size fields before anything is allocated).
  std::uint64_t max_chunk_bytes = 1ull << 32;
  bool IsValid(std::string* error) const;
};

/// One record as read, with where it was found.
struct RecordView {
  mcap::Record record;
  std::uint64_t offset = 0;  // file offset of the record (for records in a chunk: the chunk's)
  std::uint64_t length = 0;  // bytes of the record including its 9-byte prefix
  bool in_chunk = false;
  std::uint64_t offset_in_chunk = 0;  // offset in the uncompressed chunk records (in_chunk)
};

class StreamReader {
 public:
  /// Maps `path` read-only. Fails with kIo when it cannot be opened.
  static BagResult<StreamReader> open(const std::string& path, const ReaderOptions& options = {});
  /// Reads `bytes` (borrowed; must outlive the reader). `name` is used in messages.
  static StreamReader from_bytes(std::span<const std::uint8_t> bytes, std::string name,
                                 const ReaderOptions& options = {});
  StreamReader();
  ~StreamReader();
  StreamReader(StreamReader&&) noexcept;
  StreamReader& operator=(StreamReader&&) noexcept;

  /// The next record in file order, or nullopt after the Footer and the trailing magic.
  /// After an error every later call returns it again, unless skip_damaged_record() succeeds.
  BagResult<std::optional<RecordView>> next();
  /// After an error inside a record whose framing is intact (a chunk with a bad CRC or a bad
  /// compressed payload, a malformed field), moves past that record and returns true; returns
  /// false when the damage is in the framing itself (truncation, impossible length).
  bool skip_damaged_record();
  /// File offset where the next outer record starts (after an error: of the damaged one).
  std::uint64_t position() const;
  /// The chunk whose records next() returns (or returned last); nullptr before any chunk.
  struct ChunkSummary {
    std::uint64_t offset = 0, length = 0, compressed_size = 0, uncompressed_size = 0;
    std::string compression;
  };
  const ChunkSummary* last_chunk() const;
  std::uint64_t size() const;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The summary section of a file, as found through its Footer.
struct FileSummary {
  mcap::Header header;
  mcap::Footer footer;
  std::map<std::uint16_t, mcap::Schema> schemas;
  std::map<std::uint16_t, mcap::Channel> channels;
  std::optional<mcap::Statistics> statistics;
  std::vector<mcap::ChunkIndex> chunk_indexes;
  std::vector<mcap::AttachmentIndex> attachment_indexes;
  std::vector<mcap::MetadataIndex> metadata_indexes;
  std::vector<mcap::SummaryOffset> summary_offsets;
};

/// Which messages read_messages() delivers.
struct MessageFilter {
  std::uint64_t start_ns = 0;                 // log_time >= start_ns
  std::uint64_t end_ns = ~std::uint64_t(0);   // log_time < end_ns
  std::vector<std::string> topics;            // empty = all topics
};

class IndexedReader {
 public:
  /// Maps the file, reads the Header, the Footer and the summary section (checking the
  /// summary CRC when options.validate_crcs). Fails with kCorrupt/kTruncated for a file
  /// without a valid Footer and with kNotFound-like kCorrupt when it has no summary.
  static BagResult<IndexedReader> open(const std::string& path, const ReaderOptions& options = {});
  IndexedReader();
  ~IndexedReader();
  IndexedReader(IndexedReader&&) noexcept;
  IndexedReader& operator=(IndexedReader&&) noexcept;

  const FileSummary& summary() const;
  /// Calls `fn` for every message that passes `filter`, in log-time order (ties in file
  /// order), reading only the chunks whose time range overlaps the filter. Messages outside
  /// chunks are found by a scan of the data section. `fn` returns false to stop early.
  BagResult<void> read_messages(const MessageFilter& filter,
                                const std::function<bool(const mcap::Channel&,
                                                         const mcap::Message&)>& fn);
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// What `argraph bag info` reports about one channel.
struct ChannelInfo {
  std::uint16_t id = 0;
  std::string topic;
  std::string schema_name;     // "" when schemaless
  std::string message_encoding;
  mcap::KeyValues metadata;
  std::uint64_t message_count = 0;
  std::uint64_t message_bytes = 0;  // sum of message data sizes
  std::uint64_t first_log_time_ns = 0, last_log_time_ns = 0;
  double frequency_hz = 0;  // (count - 1) / (last - first), 0 when count < 2
};

struct Info {
  std::string path;
  std::uint64_t file_bytes = 0;
  std::string profile, library;
  std::uint64_t start_ns = 0, end_ns = 0;  // earliest / latest message log_time
  double duration_s = 0;
  std::uint64_t message_count = 0;
  std::uint64_t chunk_count = 0;
  std::uint64_t attachment_count = 0;
  std::uint64_t metadata_count = 0;
  /// Per compression string ("" = none): chunks, compressed and uncompressed bytes.
  struct CompressionStats {
    std::uint64_t chunks = 0, compressed_bytes = 0, uncompressed_bytes = 0;
  };
  std::map<std::string, CompressionStats> compression;
  std::vector<ChannelInfo> channels;  // by channel id
  bool has_summary = false;           // the file was closed properly
  std::string damage;                 // empty, or the reader's error for a damaged file
};

/// Reads the whole file (streaming) and summarises it. A damaged file still yields an Info
/// for its intact part, with `damage` set; only an unreadable file is an error.
BagResult<Info> info(const std::string& path, const ReaderOptions& options = {});
/// Info as one JSON object (for `argraph bag info --json`).
std::string info_to_json(const Info& info);
/// Info as human-readable text.
std::string info_to_text(const Info& info);

struct RecoverReport {
  std::uint64_t messages = 0, schemas = 0, channels = 0, attachments = 0, metadata = 0;
  std::uint64_t chunks_skipped = 0;  // damaged chunks left out
  std::uint64_t messages_dropped = 0;  // intact messages whose Channel record was lost
  std::uint64_t bytes_read = 0;      // offset up to which the input was intact
  std::string damage;                // the first error met, empty if the input was intact
};

/// Rewrites `in` (possibly truncated or damaged) to `out` with a full summary: every intact
/// Schema, Channel, Message, Attachment and Metadata record, in file order. Damaged chunks
/// whose framing is intact are skipped; reading stops at the first framing damage. When
/// options.compression is unset the compression of the first chunk of `in` is kept.
BagResult<RecoverReport> recover(const std::string& in, const std::string& out,
                                 std::optional<WriterOptions> options = std::nullopt);

}  // namespace argraph::bag

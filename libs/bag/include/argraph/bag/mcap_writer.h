#pragma once
// argraph::bag::McapWriter — writes an MCAP file: Header, Schema/Channel/Message records
// (in chunks compressed with zstd or lz4, or none), Message Indexes after each chunk,
// Attachments, Metadata, Data End with the data-section CRC, and at close() the summary
// section (repeated Schemas and Channels, Statistics, Metadata/Attachment/Chunk Indexes),
// Summary Offsets and the Footer with the summary CRC.
//
// Durability: every completed chunk (with its message indexes) is handed to the kernel with
// write(2) before the next message is accepted into a new chunk, so a writer killed at any
// moment (SIGKILL) leaves a file that reads up to its last complete chunk (also with
// direct_io); `recover()`
// (mcap_reader.h) rewrites such a file with a full summary. No fsync is done (power loss is
// not covered).
//
// Ownership: the writer owns its file descriptor; message bytes are copied (the caller's
// buffer may be reused as soon as write_message returns), except with write_message_lent,
// which holds the caller's bytes (and a reference that keeps them alive) until compressed.
// Thread-safety: not thread-safe; use from one thread (or guard externally), except stats(),
// which any thread may call.
// Failure: every call returns BagResult; after an I/O error the writer is poisoned and every
// later call returns the same error (the file is left as readable as the last good chunk).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include <argraph/bag/mcap.h>

namespace argraph::bag {

enum class Compression { kNone, kLz4, kZstd };

/// The chunk `compression` string: "" (none), "lz4" or "zstd".
std::string_view compression_name(Compression c);
/// Parses "none" / "" / "lz4" / "zstd" (what the CLI accepts).
BagResult<Compression> parse_compression(std::string_view name);

/// The number of writer worker threads WriterOptions::writer_threads asks for (0: one per
/// CPU, 1 to 4).
int effective_writer_threads(int writer_threads);

/// The codec level WriterOptions::compression_level asks for: `level`, or for 0 argraph's
/// default for the codec (zstd 1, lz4 -8; none 0).
int effective_compression_level(Compression c, int level);

struct WriterOptions {
  /// Chunk compression; lz4 is the fastest (the recorder's choice for camera frames), zstd
  /// compresses better.
  Compression compression = Compression::kZstd;
  /// Codec level: 0 = argraph's default for the codec: zstd level 1; lz4 level -8 (LZ4F fast
  /// mode, acceleration 1 - level = 9), chosen with bench_bag on camera frames: 1.5-1.7x
  /// the speed of acceleration 1 for 5 % more bytes (ratio 1.04 instead of 1.10), lz4 being
  /// the fast codec and zstd the small one. lz4 levels 1-2 are acceleration 1, 3-12 lz4hc.
  int compression_level = 0;
  /// lz4's early abort: a 256 KiB slice of a chunk that lz4 shrinks by less than this
  /// fraction (default 1/8, the share below which ZFS stores a block raw) makes the next
  /// 2 MiB of its stream in the chunk go into the LZ4 frame's raw blocks without being
  /// compressed, and the stream's slice after them is tried again. A stream: one channel's
  /// messages of kMinLentBytes and more (lent or copied), or everything else. Camera frames,
  /// which lz4 shrinks by 4 % (vtest.avi), then cost a copy instead of a compression; data
  /// that compresses is compressed as before. The chunk stays a valid "lz4" chunk for every
  /// reader. 0: every slice is compressed. In [0, 1).
  double lz4_min_saving = 0.125;
  /// A chunk is closed, compressed and written once its uncompressed records reach this many
  /// bytes. Smaller chunks lose less on a crash; larger ones compress better. >= 1.
  std::uint64_t chunk_size_bytes = 4u << 20;
  /// Put messages into chunks (false: Message records straight in the data section, no
  /// compression and no indexes — the conformance suite's files without `ch`).
  bool use_chunks = true;
  /// Write a Message Index per channel after each chunk (conformance `mx`).
  bool message_indexes = true;
  /// Summary: a Chunk Index per chunk (`chx`).
  bool chunk_indexes = true;
  /// Summary: a Statistics record (`st`).
  bool statistics = true;
  /// Summary: every Schema repeated (`rsh`) / every Channel repeated (`rch`).
  bool repeat_schemas = true;
  bool repeat_channels = true;
  /// Summary: an Attachment Index per attachment (`ax`) / Metadata Index per metadata (`mdx`).
  bool attachment_indexes = true;
  bool metadata_indexes = true;
  /// Summary Offset records, one per summary group (`sum`).
  bool summary_offsets = true;
  /// CRCs: of each chunk's uncompressed records, of the data section (in Data End) and of
  /// the summary (in the Footer). Disabling them saves one pass over the data.
  bool chunk_crc = true;
  bool data_section_crc = true;
  bool summary_crc = true;
  /// Compress, checksum and write each completed chunk on worker threads while the next
  /// ones fill (the recorder's choice). Chunks are compressed in parallel and written in
  /// order, so the file is byte for byte the one written inline. Up to writer_threads + 2
  /// chunks are in flight; a writer killed then may also lose those, besides the open one.
  bool background_thread = false;
  /// Worker threads with background_thread; 0: one per CPU, at most 4
  /// (effective_writer_threads()). In [0, 64].
  int writer_threads = 0;
  /// Streaming write-back: once this many bytes have been written since the last window,
  /// the kernel is told to start writing them to the disk (sync_file_range), the window
  /// before is waited for and dropped from the page cache (posix_fadvise DONTNEED). The
  /// disk then works while the next chunks are compressed, and a long recording neither
  /// fills the page cache nor ends in one long flush. 0: leave write-back to the kernel.
  std::uint64_t writeback_bytes = 0;
  /// close() returns only once the file's data is on the disk (fdatasync).
  bool sync_on_close = false;
  /// Write chunks with O_DIRECT: from the chunk's own buffer straight to the disk, without
  /// the kernel's copy into the page cache and its write-back (the records before, between
  /// and after the chunks go through the page cache as usual). O_DIRECT needs 4 KiB-aligned
  /// offsets and lengths, so the Header and the last Message Index after each chunk are
  /// padded (extra bytes at the end of a record, which readers skip: the MCAP `pad`
  /// feature) to end on a 4 KiB boundary; the file holds the same records otherwise. Works
  /// with use_chunks and message_indexes (a chunk without a Message Index, or one after an
  /// attachment or metadata, is written through the page cache and realigns the next).
  /// open() fails with kIo when the file system refuses O_DIRECT (tmpfs before Linux 6.6),
  /// unless direct_io_fallback.
  bool direct_io = false;
  /// With direct_io: where the file system refuses O_DIRECT at open, write everything through
  /// the page cache instead (WriterStats::direct_io says which; the recorder logs it).
  bool direct_io_fallback = false;
  /// Append 3 extra bytes to every extensible record (conformance `pad`; tests only).
  bool pad_records = false;
  /// Header fields.
  std::string profile;
  std::string library = "argraph";
  /// Checks the options; on failure writes the reason to *error.
  bool IsValid(std::string* error) const;
};

/// Totals of what a writer has written so far.
struct WriterStats {
  std::uint64_t messages = 0;
  std::uint64_t chunks = 0;
  std::uint64_t message_bytes = 0;  // sum of Message data sizes
  std::uint64_t file_bytes = 0;     // bytes handed to the kernel
  std::uint64_t uncompressed_chunk_bytes = 0;
  std::uint64_t compressed_chunk_bytes = 0;
  /// Chunk bytes stored in lz4 raw blocks by the early abort (WriterOptions::lz4_min_saving).
  std::uint64_t lz4_skipped_bytes = 0;
  bool direct_io = false;  // chunks go to the disk with O_DIRECT (WriterOptions::direct_io)
};

class McapWriter {
 public:
  /// Creates (truncates) `path` and writes the magic and Header. Fails with kInvalidArgument
  /// for bad options, kIo when the file cannot be created.
  static BagResult<McapWriter> open(const std::string& path, const WriterOptions& options = {});

  McapWriter();
  ~McapWriter();  // closes (writing the summary) if close() was not called; errors ignored
  McapWriter(McapWriter&&) noexcept;
  McapWriter& operator=(McapWriter&&) noexcept;

  /// Adds a schema with the next free id (1, 2, ...) and returns that id.
  BagResult<std::uint16_t> add_schema(std::string_view name, std::string_view encoding,
                                      std::span<const std::uint8_t> data);
  /// Adds a schema with its own id (!= 0). Adding the same id again with identical content is
  /// a no-op; with different content it fails with kInvalidArgument.
  BagResult<void> add_schema(const mcap::Schema& schema);
  /// Adds a channel with the next free id (1, 2, ...) and returns that id. schema_id 0 =
  /// schemaless; any other id must have been added.
  BagResult<std::uint16_t> add_channel(std::string_view topic, std::string_view message_encoding,
                                       std::uint16_t schema_id, const mcap::KeyValues& metadata);
  /// Adds a channel with its own id (same rules as add_schema(const Schema&)).
  BagResult<void> add_channel(const mcap::Channel& channel);

  /// Appends a message on an added channel. Times in ns. The data is copied.
  BagResult<void> write_message(std::uint16_t channel_id, std::uint32_t sequence,
                                std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                                std::span<const std::uint8_t> data);
  BagResult<void> write_message(const mcap::Message& message);
  /// Appends a message like write_message(), without copying `data`: the writer reads the
  /// bytes where they lie when it compresses the message's chunk (on a worker thread with
  /// background_thread), which saves one copy of every byte of large messages (camera frames).
  /// The bytes must stay valid and unchanged until the writer releases `keep`, which it holds
  /// until the chunk has been compressed (at the latest until close() or the destructor
  /// returns); the release may happen on any of the writer's threads. Messages under 64 KiB,
  /// and every message without use_chunks, are copied at once and `keep` is released before
  /// this returns. The file is valid MCAP either way (a lent message ends an lz4 block, so
  /// the bytes differ from write_message()'s). Fails like write_message(), and with
  /// kInvalidArgument for a null `keep`.
  /// The smallest message write_message_lent() holds instead of copying (a lent piece costs
  /// an lz4 block of its own).
  static constexpr std::size_t kMinLentBytes = 64u << 10;
  BagResult<void> write_message_lent(std::uint16_t channel_id, std::uint32_t sequence,
                                     std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                                     std::span<const std::uint8_t> data,
                                     std::shared_ptr<const void> keep);
  /// Attachments and metadata go straight to the data section (never into a chunk).
  BagResult<void> write_attachment(const mcap::Attachment& attachment);
  BagResult<void> write_metadata(const mcap::Metadata& metadata);

  /// Closes the current chunk (if any) and hands everything written so far to the kernel.
  BagResult<void> flush();
  /// Writes the remaining chunk, Data End, the summary, Summary Offsets, Footer and magic,
  /// then closes the file. Fails with kClosed when called twice.
  BagResult<void> close();

  WriterStats stats() const;
  const std::string& path() const;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::bag

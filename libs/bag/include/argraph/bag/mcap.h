#pragma once
// argraph::bag::mcap — the records of the MCAP container format (public specification,
// https://mcap.dev/spec, major version 0) and their binary serialisation.
//
// Layout of a file:  <Magic><Header><Data section>[<Summary>][<Summary offsets>]<Footer><Magic>
// Every record is <opcode:u8><content length:u64 LE><content>. All integers are little
// endian; strings are u32-length-prefixed UTF-8; maps are u32-byte-length-prefixed key/value
// sequences. Times (fields ending in _ns) are uint64 nanoseconds; argraph writes wall time
// since the Unix epoch (CLOCK_REALTIME) there.
//
// This header has no dependency on the bus: it is plain data plus pure functions.
// Thread-safety: all functions are reentrant; the structs are plain values.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include <argraph/core/expected.h>

namespace argraph::bag {

/// Why a bag operation failed. Messages always name the file (when known) and, for damaged
/// input, the byte offset of the damage.
enum class Error {
  kInvalidArgument,  // bad options, unknown channel id, duplicate id with other content
  kIo,               // open/read/write/mmap failed (message carries errno text)
  kTruncated,        // the input ends inside a record or before the Footer
  kCorrupt,          // bad magic, impossible length, malformed field, decompression failure
  kCrcMismatch,      // a chunk, data section, summary or attachment CRC does not match
  kUnsupported,      // unknown compression
  kClosed,           // the writer was already closed
  kBus,              // a bus call failed (recorder/player only)
  kTimeout,          // lockstep: the graph did not become quiescent in time
};

template <class T>
using BagResult = Result<T, Error>;

namespace mcap {

/// The 8 magic bytes at the start and the end of every MCAP file.
inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
/// Bytes of a record prefix: opcode (1) + content length (8).
inline constexpr std::size_t kRecordPrefixBytes = 9;
/// Total bytes of a Footer record (prefix + 8 + 8 + 4).
inline constexpr std::size_t kFooterRecordBytes = 9 + 20;

enum class Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

/// "Header", "Chunk", ... or "Unknown(0x..)".
std::string opcode_name(std::uint8_t opcode);

/// Map<string, string> in file order (order is kept so files can be reproduced byte for byte).
using KeyValues = std::vector<std::pair<std::string, std::string>>;
using Bytes = std::vector<std::uint8_t>;

struct Header {
  std::string profile;
  std::string library;
};
struct Footer {
  std::uint64_t summary_start = 0;         // file offset of the summary section, 0 = none
  std::uint64_t summary_offset_start = 0;  // file offset of the first SummaryOffset, 0 = none
  std::uint32_t summary_crc = 0;           // CRC32 from summary_start through summary_offset_start
};
struct Schema {
  std::uint16_t id = 0;  // never 0 in a valid file
  std::string name;      // "foxglove.RawImage"
  std::string encoding;  // "flatbuffer" (binary schema in data), "" = none
  Bytes data;
};
struct Channel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;  // 0 = schemaless
  std::string topic;
  std::string message_encoding;  // "flatbuffer"
  KeyValues metadata;
};
struct Message {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time_ns = 0;      // when it was recorded (received)
  std::uint64_t publish_time_ns = 0;  // when it was published / captured
  Bytes data;
};
struct Chunk {
  std::uint64_t message_start_time_ns = 0;
  std::uint64_t message_end_time_ns = 0;
  std::uint64_t uncompressed_size = 0;
  std::uint32_t uncompressed_crc = 0;  // 0 = not computed
  std::string compression;             // "", "zstd" or "lz4"
  Bytes records;                       // compressed records
};
struct MessageIndex {
  std::uint16_t channel_id = 0;
  std::vector<std::pair<std::uint64_t, std::uint64_t>> records;  // (log_time_ns, offset in chunk)
};
struct ChunkIndex {
  std::uint64_t message_start_time_ns = 0;
  std::uint64_t message_end_time_ns = 0;
  std::uint64_t chunk_start_offset = 0;  // file offset of the Chunk record
  std::uint64_t chunk_length = 0;        // bytes of the Chunk record incl. prefix
  std::vector<std::pair<std::uint16_t, std::uint64_t>> message_index_offsets;
  std::uint64_t message_index_length = 0;
  std::string compression;
  std::uint64_t compressed_size = 0;
  std::uint64_t uncompressed_size = 0;
};
struct Attachment {
  std::uint64_t log_time_ns = 0;
  std::uint64_t create_time_ns = 0;
  std::string name;
  std::string media_type;
  Bytes data;
  std::uint32_t crc = 0;  // CRC32 of the preceding fields; filled in by the serialiser
};
struct AttachmentIndex {
  std::uint64_t offset = 0;
  std::uint64_t length = 0;
  std::uint64_t log_time_ns = 0;
  std::uint64_t create_time_ns = 0;
  std::uint64_t data_size = 0;
  std::string name;
  std::string media_type;
};
struct Statistics {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0;
  std::uint32_t attachment_count = 0;
  std::uint32_t metadata_count = 0;
  std::uint32_t chunk_count = 0;
  std::uint64_t message_start_time_ns = 0;
  std::uint64_t message_end_time_ns = 0;
  std::vector<std::pair<std::uint16_t, std::uint64_t>> channel_message_counts;
};
struct Metadata {
  std::string name;
  KeyValues metadata;
};
struct MetadataIndex {
  std::uint64_t offset = 0;
  std::uint64_t length = 0;
  std::string name;
};
struct SummaryOffset {
  std::uint8_t group_opcode = 0;
  std::uint64_t group_start = 0;
  std::uint64_t group_length = 0;
};
struct DataEnd {
  std::uint32_t data_section_crc = 0;  // CRC32 of every byte before this record, 0 = none
};
/// A record with an opcode this reader does not know (skipped by spec; kept for tools).
struct UnknownRecord {
  std::uint8_t opcode = 0;
  Bytes data;
};

using Record = std::variant<Header, Footer, Schema, Channel, Message, Chunk, MessageIndex,
                            ChunkIndex, Attachment, AttachmentIndex, Statistics, Metadata,
                            MetadataIndex, SummaryOffset, DataEnd, UnknownRecord>;

/// The opcode of a record value.
std::uint8_t opcode_of(const Record& record);

/// CRC-32 (ISO-HDLC, as zlib / the MCAP spec). Pass a previous result to continue.
std::uint32_t crc32(std::span<const std::uint8_t> bytes, std::uint32_t previous = 0);
/// The CRC-32 of A followed by B, from crc32(A), crc32(B) and B's length (O(log n)).
std::uint32_t crc32_combine(std::uint32_t crc_a, std::uint32_t crc_b, std::uint64_t length_b);

/// Appends the full serialised record (prefix + content) to *out. When pad is true, three
/// extra bytes (0x01 0xff 0xff) are appended to the content of every record whose format
/// allows extension (all but Footer, Message, Chunk and DataEnd): the conformance suite's
/// `pad` feature, which readers must skip. Attachment::crc is computed here.
/// Returns the number of bytes appended.
std::size_t append_record(std::vector<std::uint8_t>* out, const Record& record, bool pad = false);

/// Parses the content of a record (after its 9-byte prefix). `file_offset` is the offset of
/// the record's opcode in its file (or chunk), used only in error messages. Extra bytes after
/// the known fields are ignored (forward compatibility). Fails with kCorrupt naming the field.
BagResult<Record> parse_record(std::uint8_t opcode, std::span<const std::uint8_t> content,
                               std::uint64_t file_offset);

}  // namespace mcap
}  // namespace argraph::bag

// WriterOptions::direct_io: chunks written with O_DIRECT, each starting on a 4 KiB boundary
// (the Header and the last Message Index after each chunk padded), read back as written by
// our readers and by the PyPI `mcap` reader with CRC validation, byte for byte the same with
// worker threads, and a file cut after any chunk still recovers.
#include <gtest/gtest.h>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>

#include "bag_test_util.h"

using namespace argraph::bag;
using bagtest::TempDir;

namespace {

constexpr std::uint64_t kAlign = 4096;
constexpr int kMessages = 240;
constexpr int kAttachmentAfter = 120;  // an attachment and a metadata record mid-stream

std::vector<std::uint8_t> payload(int i) {
  return bagtest::pseudo_payload(700 + std::size_t(i % 17) * 911, i);
}

mcap::Attachment attachment() {
  mcap::Attachment a;
  a.name = "calib.yaml";
  a.media_type = "text/yaml";
  a.log_time_ns = 7;
  a.data = {'f', 'x', ':', ' ', '5', '0', '0', '\n'};
  return a;
}

void write_file(const std::string& path, const WriterOptions& opt) {
  auto w = McapWriter::open(path, opt);
  ASSERT_TRUE(w) << w.error().message;
  auto sid = w->add_schema("foxglove.RawImage", "flatbuffer", std::vector<std::uint8_t>{9, 8, 7});
  ASSERT_TRUE(sid);
  auto cam = w->add_channel("/camera", "flatbuffer", *sid, {{"type", "foxglove.RawImage"}});
  auto tf = w->add_channel("/tf", "flatbuffer", 0, {});
  ASSERT_TRUE(cam && tf);
  for (int i = 0; i < kMessages; ++i) {
    if (i == kAttachmentAfter) {
      ASSERT_TRUE(w->write_attachment(attachment()));
      ASSERT_TRUE(w->write_metadata(mcap::Metadata{"session", {{"robot", "argraph"}}}));
    }
    ASSERT_TRUE(w->write_message(i % 3 ? *cam : *tf, std::uint32_t(i), 1000 + std::uint64_t(i) * 10,
                                 std::uint64_t(i), payload(i)));
  }
  auto c = w->close();
  ASSERT_TRUE(c) << c.error().message;
}

WriterOptions options(Compression c, bool direct, bool threads = false) {
  WriterOptions o;
  o.compression = c;
  o.chunk_size_bytes = 48 * 1024;
  o.direct_io = direct;
  o.background_thread = threads;
  o.writer_threads = 3;
  o.sync_on_close = true;
  return o;
}

using bagtest::stream_read;
using Seen = bagtest::StreamSeen;

}  // namespace

class DirectIo : public ::testing::TestWithParam<Compression> {};

TEST_P(DirectIo, ChunksStartOn4KiBBoundariesAndReadBackAsTheBufferedFile) {
  TempDir dir;
  const auto direct = dir.file("direct.mcap"), buffered = dir.file("buffered.mcap");
  write_file(direct, options(GetParam(), true));
  write_file(buffered, options(GetParam(), false));

  const Seen a = stream_read(direct), b = stream_read(buffered);
  ASSERT_EQ(a.records.size(), std::size_t(kMessages + 2));
  EXPECT_EQ(a.records, b.records);

  auto ix = IndexedReader::open(direct);
  ASSERT_TRUE(ix) << ix.error().message;
  const auto& chunks = ix->summary().chunk_indexes;
  ASSERT_GT(chunks.size(), 8u);
  const auto& att = ix->summary().attachment_indexes;
  ASSERT_EQ(att.size(), 1u);
  // Every chunk starts aligned, except the one right after the attachment and metadata
  // (written through the page cache, its padding realigns the next one).
  int unaligned = 0;
  for (const auto& c : chunks) {
    if (c.chunk_start_offset % kAlign == 0) continue;
    ++unaligned;
    EXPECT_GT(c.chunk_start_offset, att[0].offset) << "only the chunk after the attachment";
  }
  EXPECT_EQ(unaligned, 1);
  std::uint64_t last_end = 0;
  for (const auto& c : chunks)
    last_end = c.chunk_start_offset + c.chunk_length + c.message_index_length;
  EXPECT_EQ(last_end % kAlign, 0u) << "the last chunk's Message Index ends aligned";

  // The indexed reader finds every message through the padded Message Indexes.
  int n = 0;
  ASSERT_TRUE(ix->read_messages({}, [&](const mcap::Channel&, const mcap::Message& m) {
    EXPECT_EQ(m.data, payload(int(m.sequence)));
    ++n;
    return true;
  }));
  EXPECT_EQ(n, kMessages);
}

TEST_P(DirectIo, WorkerThreadsWriteTheSameBytesAsInline) {
  TempDir dir;
  write_file(dir.file("inline.mcap"), options(GetParam(), true, false));
  write_file(dir.file("threads.mcap"), options(GetParam(), true, true));
  const auto a = bagtest::read_bytes(dir.file("inline.mcap"));
  EXPECT_GT(a.size(), 100000u);
  EXPECT_EQ(a, bagtest::read_bytes(dir.file("threads.mcap")));
}

TEST_P(DirectIo, ReferencePythonReaderValidatesEveryCrc) {
  if (bagtest::venv_python().empty()) GTEST_SKIP() << "no venv python";
  TempDir dir;
  const auto path = dir.file("direct.mcap");
  write_file(path, options(GetParam(), true, true));
  std::string text;
  EXPECT_EQ(bagtest::python_dump_messages(path, payload, &text), kMessages);
  EXPECT_NE(text.find(" summary"), std::string::npos) << text.substr(0, 300);
}

TEST_P(DirectIo, FileCutAfterAnyChunkRecoversEveryMessageBeforeTheCut) {
  TempDir dir;
  const auto path = dir.file("direct.mcap");
  write_file(path, options(GetParam(), true, true));
  auto ix = IndexedReader::open(path);
  ASSERT_TRUE(ix) << ix.error().message;
  const auto bytes = bagtest::read_bytes(path);
  const auto& chunks = ix->summary().chunk_indexes;
  // What a killed writer leaves: the file up to the end of a chunk's Message Indexes (each
  // chunk is written whole), here after the 1st, a middle and the last chunk.
  const Seen all = stream_read(path);
  for (std::size_t k : {std::size_t(0), chunks.size() / 2, chunks.size() - 1}) {
    const auto& c = chunks[k];
    const std::uint64_t end = c.chunk_start_offset + c.chunk_length + c.message_index_length;
    std::vector<std::string> expected;  // every record that lies before the cut
    for (std::size_t i = 0; i < all.records.size(); ++i) {
      if (all.at[i] < end) expected.push_back(all.records[i]);
    }
    ASSERT_FALSE(expected.empty());
    const std::string cut = dir.file("cut" + std::to_string(k) + ".mcap");
    bagtest::write_bytes(cut, std::span<const std::uint8_t>(bytes.data(), end));
    const auto fixed = dir.file("fixed" + std::to_string(k) + ".mcap");
    auto rep = recover(cut, fixed);
    ASSERT_TRUE(rep) << rep.error().message;
    EXPECT_EQ(rep->chunks_skipped, 0u);
    EXPECT_EQ(stream_read(fixed).records, expected) << "cut after chunk " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Codecs, DirectIo,
                         ::testing::Values(Compression::kLz4, Compression::kZstd,
                                           Compression::kNone),
                         [](const auto& info) {
                           return std::string(info.param == Compression::kNone  ? "none"
                                              : info.param == Compression::kLz4 ? "lz4"
                                                                                : "zstd");
                         });

TEST(DirectIoStats, SayWhetherChunksGoWithODirect) {
  TempDir dir;
  WriterOptions o;
  o.direct_io = true;
  auto direct = McapWriter::open(dir.file("a.mcap"), o);
  ASSERT_TRUE(direct) << direct.error().message;
  EXPECT_TRUE(direct->stats().direct_io);
  auto buffered = McapWriter::open(dir.file("b.mcap"), WriterOptions{});
  ASSERT_TRUE(buffered);
  EXPECT_FALSE(buffered->stats().direct_io);
  ASSERT_TRUE(direct->close());
  ASSERT_TRUE(buffered->close());
  auto ix = IndexedReader::open(dir.file("a.mcap"));
  ASSERT_TRUE(ix) << ix.error().message;
  EXPECT_EQ(ix->summary().header.library, "argraph");
}

// /dev/null opens for writing but refuses O_DIRECT (EINVAL), like a file system without it.
TEST(DirectIoRefused, OpenFailsNamingODirectWithoutFallback) {
  WriterOptions o;
  o.direct_io = true;
  auto w = McapWriter::open("/dev/null", o);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Error::kIo);
  EXPECT_NE(w.error().message.find("O_DIRECT"), std::string::npos) << w.error().message;
  EXPECT_NE(w.error().message.find("/dev/null"), std::string::npos) << w.error().message;
}

TEST(DirectIoRefused, FallbackWritesThroughThePageCacheAndSaysSo) {
  WriterOptions o;
  o.direct_io = true;
  o.direct_io_fallback = true;
  o.compression = Compression::kLz4;
  o.chunk_size_bytes = 16 * 1024;
  auto w = McapWriter::open("/dev/null", o);
  ASSERT_TRUE(w) << w.error().message;
  EXPECT_FALSE(w->stats().direct_io);
  auto ch = w->add_channel("/camera", "flatbuffer", 0, {});
  ASSERT_TRUE(ch);
  for (int i = 0; i < 40; ++i) {
    ASSERT_TRUE(w->write_message(*ch, std::uint32_t(i), std::uint64_t(i), 0, payload(i)));
  }
  auto c = w->close();
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_GT(w->stats().chunks, 2u);
}

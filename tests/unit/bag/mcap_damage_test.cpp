// Bad input: files cut at every byte (every record boundary and mid-record) and files with a
// flipped byte at every position. The streaming reader must fail with an error that names a
// byte offset, never crash (this file is also built with AddressSanitizer + UBSan as
// bag_mcap_damage_asan_test), and return every intact record before the damage unchanged.
#include <gtest/gtest.h>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>

#include "bag_test_util.h"

using namespace argraph::bag;
using bagtest::TempDir;

namespace {

struct Read {
  std::vector<std::string> records;   // canonical, all records (chunks expanded)
  std::vector<std::uint64_t> ends;    // file offset where each record's bytes end
  std::string error;
  Error code = Error::kIo;
};

Read read_all(std::span<const std::uint8_t> bytes) {
  Read out;
  auto r = StreamReader::from_bytes(bytes, "damaged.mcap");
  for (;;) {
    auto x = r.next();
    if (!x) {
      out.error = x.error().message;
      out.code = x.error().code;
      break;
    }
    if (!*x) break;
    std::string c = bagtest::canonical((*x)->record);
    if (c.empty()) c = mcap::opcode_name(mcap::opcode_of((*x)->record));
    out.records.push_back(c);
    // Records in a chunk are intact only when the whole chunk is.
    out.ends.push_back((*x)->in_chunk ? r.last_chunk()->offset + r.last_chunk()->length
                                      : (*x)->offset + (*x)->length);
  }
  return out;
}

// A small file with every record kind: chunks of each codec would need three files; one
// file per codec is written by the parameterised suite.
std::vector<std::uint8_t> sample(Compression c, bool chunks) {
  TempDir dir;
  WriterOptions opt;
  opt.compression = c;
  opt.use_chunks = chunks;
  opt.chunk_size_bytes = 180;
  auto w = McapWriter::open(dir.file("s.mcap"), opt);
  EXPECT_TRUE(w);
  auto sid = w->add_schema("test.Blob", "flatbuffer", std::vector<std::uint8_t>{1, 2, 3, 4});
  auto ch = w->add_channel("/a", "flatbuffer", *sid, {{"type", "test.Blob"}});
  for (int i = 0; i < 8; ++i) {
    std::vector<std::uint8_t> d(40 + std::size_t(i) * 3, std::uint8_t(i * 11));
    EXPECT_TRUE(w->write_message(*ch, std::uint32_t(i), 100 + std::uint64_t(i), 90 + std::uint64_t(i), d));
    if (i == 3) {
      mcap::Attachment a;
      a.name = "a.txt";
      a.media_type = "text/plain";
      a.data = {'h', 'i'};
      EXPECT_TRUE(w->write_attachment(a));
      EXPECT_TRUE(w->write_metadata(mcap::Metadata{"m", {{"k", "v"}}}));
    }
  }
  EXPECT_TRUE(w->close());
  return bagtest::read_bytes(dir.file("s.mcap"));
}

struct Case {
  const char* name;
  Compression compression;
  bool chunks;
};

}  // namespace

class Damage : public ::testing::TestWithParam<Case> {};

TEST_P(Damage, TruncationAtEveryByteGivesAnOffsetErrorAndEveryIntactRecord) {
  const auto file = sample(GetParam().compression, GetParam().chunks);
  const Read full = read_all(file);
  ASSERT_EQ(full.error, "");
  ASSERT_GT(full.records.size(), 10u);
  for (std::size_t cut = 0; cut < file.size(); ++cut) {
    SCOPED_TRACE("cut at " + std::to_string(cut));
    const Read r = read_all(std::span<const std::uint8_t>(file.data(), cut));
    ASSERT_NE(r.error, "") << "a truncated file read without error";
    EXPECT_NE(r.error.find("byte"), std::string::npos) << r.error;
    EXPECT_TRUE(r.code == Error::kTruncated || r.code == Error::kCorrupt) << r.error;
    ASSERT_LE(r.records.size(), full.records.size());
    std::size_t intact = 0;
    while (intact < full.records.size() && full.ends[intact] <= cut) ++intact;
    ASSERT_GE(r.records.size(), intact) << r.error;
    for (std::size_t i = 0; i < r.records.size(); ++i) ASSERT_EQ(r.records[i], full.records[i]);
  }
}

TEST_P(Damage, FlippedByteAnywhereIsDetectedAndEarlierRecordsStayIntact) {
  const auto file = sample(GetParam().compression, GetParam().chunks);
  const Read full = read_all(file);
  ASSERT_EQ(full.error, "");
  std::vector<std::uint8_t> bad = file;
  for (std::size_t p = 0; p < file.size(); ++p) {
    SCOPED_TRACE("byte " + std::to_string(p) + " flipped");
    bad[p] ^= 0xff;
    const Read r = read_all(bad);
    bad[p] = file[p];
    ASSERT_NE(r.error, "") << "a damaged file read without error";
    EXPECT_NE(r.error.find("byte"), std::string::npos) << r.error;
    std::size_t intact = 0;
    while (intact < full.records.size() && full.ends[intact] <= p) ++intact;
    ASSERT_GE(r.records.size(), intact) << r.error;
    for (std::size_t i = 0; i < intact; ++i) ASSERT_EQ(r.records[i], full.records[i]);
  }
}

INSTANTIATE_TEST_SUITE_P(Files, Damage,
                         ::testing::Values(Case{"zstd", Compression::kZstd, true},
                                           Case{"lz4", Compression::kLz4, true},
                                           Case{"none", Compression::kNone, true},
                                           Case{"unchunked", Compression::kNone, false}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Damage, NotAnMcapFileIsRefusedAtByteZero) {
  const std::vector<std::uint8_t> junk(64, 'x');
  const Read r = read_all(junk);
  EXPECT_EQ(r.code, Error::kCorrupt);
  EXPECT_NE(r.error.find("magic at byte 0"), std::string::npos) << r.error;
}

TEST(Damage, HugeDeclaredChunkSizeIsRefusedBeforeAllocating) {
  auto file = sample(Compression::kZstd, true);
  // The first chunk starts after magic (8) + header; its uncompressed_size is at +9+16.
  std::size_t at = 8;
  std::uint64_t len;
  std::memcpy(&len, file.data() + at + 1, 8);
  at += 9 + len;
  ASSERT_EQ(file[at], 0x06);
  const std::uint64_t huge = 1ull << 60;
  std::memcpy(file.data() + at + 9 + 16, &huge, 8);
  const Read r = read_all(file);
  EXPECT_EQ(r.code, Error::kCorrupt);
  EXPECT_NE(r.error.find("Chunk at byte " + std::to_string(at)), std::string::npos) << r.error;
}

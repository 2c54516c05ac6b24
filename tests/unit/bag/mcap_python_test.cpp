// A reader no one here wrote: the PyPI `mcap` package reads every kind of file McapWriter
// produces (each codec, with and without summary, recovered) with CRC validation, and our
// readers read a file written by the Python `mcap` writer.
#include <gtest/gtest.h>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>

#include "bag_test_util.h"

using namespace argraph::bag;
using bagtest::TempDir;

namespace {

std::string check_script() { return std::string(ARGRAPH_SOURCE_DIR) + "/tests/unit/bag/mcap_check.py"; }

std::vector<std::uint8_t> frame(int i, std::size_t n) {
  std::vector<std::uint8_t> d(n);
  for (std::size_t k = 0; k < n; ++k) d[k] = std::uint8_t((i + int(k % 251) * 3) & 0xff);
  return d;
}

// The lines the Python dump prints for the messages we write below.
std::vector<std::string> expected_lines(int n) {
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) {
    auto d = frame(i, 1000 + std::size_t(i) * 13);
    out.push_back("M " + std::string(i % 3 ? "/camera" : "/tf") + " " + std::to_string(5000 + i * 100) +
                  " " + std::to_string(4000 + i * 100) + " " + std::to_string(i) + " " +
                  std::to_string(d.size()) + " " + std::to_string(mcap::crc32(d)));
  }
  out.push_back("A calib.yaml 8 " + std::to_string(mcap::crc32(std::vector<std::uint8_t>{
                                        'f', 'x', ':', ' ', '5', '0', '0', '\n'})));
  out.push_back("D session [('operator', 'test'), ('robot', 'argraph')]");
  return out;
}

void write_file(const std::string& path, const WriterOptions& opt, int n, bool close = true) {
  auto w = McapWriter::open(path, opt);
  ASSERT_TRUE(w) << w.error().message;
  auto sid = w->add_schema("foxglove.RawImage", "flatbuffer", std::vector<std::uint8_t>{9, 8, 7});
  auto cam = w->add_channel("/camera", "flatbuffer", *sid, {{"type", "foxglove.RawImage"}});
  auto tf = w->add_channel("/tf", "flatbuffer", 0, {});
  for (int i = 0; i < n; ++i) {
    ASSERT_TRUE(w->write_message(i % 3 ? *cam : *tf, std::uint32_t(i), 5000 + std::uint64_t(i) * 100,
                                 4000 + std::uint64_t(i) * 100, frame(i, 1000 + std::size_t(i) * 13)));
  }
  mcap::Attachment a;
  a.name = "calib.yaml";
  a.media_type = "text/yaml";
  a.log_time_ns = 1;
  a.data = {'f', 'x', ':', ' ', '5', '0', '0', '\n'};
  ASSERT_TRUE(w->write_attachment(a));
  ASSERT_TRUE(w->write_metadata(mcap::Metadata{"session", {{"robot", "argraph"}, {"operator", "test"}}}));
  if (close) {
    ASSERT_TRUE(w->close());
  }
}

std::vector<std::string> python_dump(const std::string& path, std::string* head) {
  const auto [rc, text] =
      bagtest::run(bagtest::venv_python() + " " + check_script() + " dump '" + path + "'");
  EXPECT_EQ(rc, 0) << text.substr(0, 3000);
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) {
    if (l.rfind("FILE ", 0) == 0) {
      *head = l;
      continue;
    }
    lines.push_back(l);
  }
  return lines;
}

struct Kind {
  const char* name;
  Compression compression;
  bool summary;
};

}  // namespace

class PythonReads : public ::testing::TestWithParam<Kind> {};

TEST_P(PythonReads, EveryMessageAttachmentAndMetadataWithValidCrcs) {
  if (bagtest::venv_python().empty()) GTEST_SKIP() << "no venv python";
  TempDir dir;
  WriterOptions opt;
  opt.compression = GetParam().compression;
  opt.chunk_size_bytes = 8000;
  if (!GetParam().summary) {
    opt.chunk_indexes = opt.statistics = opt.repeat_channels = opt.repeat_schemas = false;
    opt.attachment_indexes = opt.metadata_indexes = opt.summary_offsets = false;
  }
  const auto path = dir.file("ours.mcap");
  write_file(path, opt, 120);
  std::string head;
  const auto lines = python_dump(path, &head);
  EXPECT_NE(head.find(GetParam().summary ? " summary" : "nosummary"), std::string::npos) << head;
  EXPECT_EQ(lines, expected_lines(120));
}

INSTANTIATE_TEST_SUITE_P(Files, PythonReads,
                         ::testing::Values(Kind{"zstd", Compression::kZstd, true},
                                           Kind{"lz4", Compression::kLz4, true},
                                           Kind{"none", Compression::kNone, true},
                                           Kind{"zstd_nosummary", Compression::kZstd, false},
                                           Kind{"lz4_nosummary", Compression::kLz4, false},
                                           Kind{"none_nosummary", Compression::kNone, false}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(PythonReadsRecovered, FileOfAKilledWriterAfterRecover) {
  if (bagtest::venv_python().empty()) GTEST_SKIP() << "no venv python";
  TempDir dir;
  WriterOptions opt;
  opt.compression = Compression::kLz4;
  opt.chunk_size_bytes = 8000;
  const auto path = dir.file("full.mcap");
  write_file(path, opt, 120);
  // Keep the file up to the end of some chunk in the middle, plus half a record.
  auto bytes = bagtest::read_bytes(path);
  bytes.resize(bytes.size() * 2 / 3);
  bagtest::write_bytes(dir.file("cut.mcap"), bytes);
  auto rep = recover(dir.file("cut.mcap"), dir.file("fixed.mcap"));
  ASSERT_TRUE(rep) << rep.error().message;
  ASSERT_GT(rep->messages, 20u);
  std::string head;
  const auto lines = python_dump(dir.file("fixed.mcap"), &head);
  EXPECT_NE(head.find(" summary"), std::string::npos) << head;
  auto want = expected_lines(int(rep->messages));
  want.resize(rep->messages);  // attachment and metadata came after the cut
  EXPECT_EQ(lines, want);
}

// lz4's early abort (WriterOptions::lz4_min_saving) writes LZ4 frames that mix compressed
// and raw blocks; the Python reader (its own lz4 decoder) reads them with valid CRCs.
TEST(PythonReadsLz4EarlyAbort, FramesWithRawAndCompressedBlocks) {
  if (bagtest::venv_python().empty()) GTEST_SKIP() << "no venv python";
  TempDir dir;
  WriterOptions opt;
  opt.compression = Compression::kLz4;
  opt.background_thread = true;
  const auto path = dir.file("abort.mcap");
  std::vector<std::string> want;
  std::uint64_t skipped = 0;
  {
    auto w = McapWriter::open(path, opt);
    ASSERT_TRUE(w) << w.error().message;
    auto cam = w->add_channel("/camera", "flatbuffer", 0, {});
    std::uint32_t x = 12345;
    for (int i = 0; i < 14; ++i) {
      std::vector<std::uint8_t> d(921600);
      for (std::size_t k = 0; k < d.size(); ++k) {
        if (i % 4 == 3) {  // every fourth frame compresses
          d[k] = std::uint8_t(i + int(k / 100));
        } else {
          x ^= x << 13;
          x ^= x >> 17;
          x ^= x << 5;
          d[k] = std::uint8_t(x >> 24);
        }
      }
      ASSERT_TRUE(w->write_message(*cam, std::uint32_t(i), 7000 + std::uint64_t(i),
                                   6000 + std::uint64_t(i), d));
      want.push_back("M /camera " + std::to_string(7000 + i) + " " + std::to_string(6000 + i) +
                     " " + std::to_string(i) + " 921600 " + std::to_string(mcap::crc32(d)));
    }
    ASSERT_TRUE(w->close());
    skipped = w->stats().lz4_skipped_bytes;
  }
  EXPECT_GT(skipped, 4u << 20);  // raw blocks were written
  std::string head;
  EXPECT_EQ(python_dump(path, &head), want);
  EXPECT_NE(head.find(" summary"), std::string::npos) << head;
}

class OursReadsPython : public ::testing::TestWithParam<const char*> {};

TEST_P(OursReadsPython, StreamAndIndexedReadersSeeEveryRecord) {
  if (bagtest::venv_python().empty()) GTEST_SKIP() << "no venv python";
  TempDir dir;
  const auto path = dir.file("py.mcap");
  const auto [rc, text] = bagtest::run(bagtest::venv_python() + " " + check_script() + " write '" +
                                       path + "' " + GetParam());
  ASSERT_EQ(rc, 0) << text;
  auto sr = StreamReader::open(path);
  ASSERT_TRUE(sr);
  std::map<std::uint16_t, std::string> topics;
  int messages = 0, attachments = 0, metadata = 0, chunks_seen = 0;
  std::uint64_t last_chunk = 0;
  for (;;) {
    auto r = sr->next();
    ASSERT_TRUE(r) << r.error().message;
    if (!*r) break;
    if ((*r)->in_chunk && (*r)->offset != last_chunk) {
      last_chunk = (*r)->offset;
      ++chunks_seen;
      EXPECT_EQ(sr->last_chunk()->compression, std::string(GetParam()) == "none" ? "" : GetParam());
    }
    if (auto* c = std::get_if<mcap::Channel>(&(*r)->record)) topics[c->id] = c->topic;
    if (auto* m = std::get_if<mcap::Message>(&(*r)->record)) {
      if (!(*r)->in_chunk) ADD_FAILURE() << "message outside a chunk";
      const int i = int(m->sequence);
      EXPECT_EQ(i, messages);
      EXPECT_EQ(topics[m->channel_id], i % 3 ? "/a" : "/b");
      EXPECT_EQ(m->log_time_ns, 1000u + std::uint64_t(i) * 10);
      ASSERT_EQ(m->data.size(), 100u + std::size_t(i));
      for (std::size_t k = 0; k < m->data.size(); ++k) {
        ASSERT_EQ(m->data[k], std::uint8_t((i * 7 + int(k)) % 256));
      }
      ++messages;
    }
    if (auto* a = std::get_if<mcap::Attachment>(&(*r)->record)) {
      EXPECT_EQ(a->name, "calib.yaml");
      ++attachments;
    }
    if (auto* md = std::get_if<mcap::Metadata>(&(*r)->record)) {
      EXPECT_EQ(md->name, "run");
      ++metadata;
    }
  }
  EXPECT_EQ(messages, 200);
  EXPECT_EQ(attachments, 1);
  EXPECT_EQ(metadata, 1);
  EXPECT_GT(chunks_seen, 3);

  auto ix = IndexedReader::open(path);
  ASSERT_TRUE(ix) << ix.error().message;
  EXPECT_EQ(ix->summary().header.library, "python-mcap");
  EXPECT_EQ(ix->summary().channels.size(), 2u);
  int n = 0;
  std::uint64_t last = 0;
  ASSERT_TRUE(ix->read_messages({}, [&](const mcap::Channel&, const mcap::Message& m) {
    EXPECT_GE(m.log_time_ns, last);
    last = m.log_time_ns;
    ++n;
    return true;
  }));
  EXPECT_EQ(n, 200);
  auto in = info(path);
  ASSERT_TRUE(in);
  EXPECT_EQ(in->message_count, 200u);
  EXPECT_TRUE(in->has_summary);
}

INSTANTIATE_TEST_SUITE_P(Codecs, OursReadsPython, ::testing::Values("zstd", "lz4", "none"));

// McapWriter::write_message_lent: message data the writer reads where it lies when it
// compresses the chunk (no copy into the chunk), kept alive by the caller's `keep` until then.
// The files read back as the copied ones (our readers, with chunk CRCs checked, and the PyPI
// `mcap` reader with CRC validation), worker threads write the bytes the inline writer
// writes, and `keep` is released exactly when the data is no longer read.
#include <gtest/gtest.h>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>

#include <atomic>
#include <sstream>

#include "bag_test_util.h"

using namespace argraph::bag;
using bagtest::TempDir;

namespace {

constexpr int kMessages = 60;

// Large (lent: >= 64 KiB) and small (copied even when lent) messages, partly compressible.
std::vector<std::uint8_t> payload(int i) {
  return bagtest::pseudo_payload(
      i % 4 == 3 ? 900 + std::size_t(i) * 13 : 65536 + std::size_t(i) * 4099, i);
}

// Writes kMessages on two channels (and an attachment mid-stream), lent or copied. With
// `freed`, each lent buffer is freed by its `keep` (so reading it later is a use after free,
// which AddressSanitizer reports) and *freed counts the releases.
void write_file(const std::string& path, const WriterOptions& opt, bool lent,
                std::atomic<int>* freed = nullptr) {
  auto w = McapWriter::open(path, opt);
  ASSERT_TRUE(w) << w.error().message;
  auto sid = w->add_schema("foxglove.RawImage", "flatbuffer", std::vector<std::uint8_t>{9, 8, 7});
  ASSERT_TRUE(sid);
  auto cam = w->add_channel("/camera", "flatbuffer", *sid, {{"type", "foxglove.RawImage"}});
  auto tf = w->add_channel("/tf", "flatbuffer", 0, {});
  ASSERT_TRUE(cam && tf);
  for (int i = 0; i < kMessages; ++i) {
    if (i == kMessages / 2) {
      mcap::Attachment a;
      a.name = "calib.yaml";
      a.data = {'f', 'x', '\n'};
      ASSERT_TRUE(w->write_attachment(a));
    }
    const std::uint16_t ch = i % 3 ? *cam : *tf;
    const std::uint64_t t = 1000 + std::uint64_t(i) * 10;
    if (!lent) {
      ASSERT_TRUE(w->write_message(ch, std::uint32_t(i), t, std::uint64_t(i), payload(i)));
      continue;
    }
    auto* data = new std::vector<std::uint8_t>(payload(i));
    std::shared_ptr<const void> keep(data, [freed](const std::vector<std::uint8_t>* p) {
      delete p;
      if (freed) ++*freed;
    });
    auto r =
        w->write_message_lent(ch, std::uint32_t(i), t, std::uint64_t(i), *data, std::move(keep));
    ASSERT_TRUE(r) << r.error().message;
  }
  auto c = w->close();
  ASSERT_TRUE(c) << c.error().message;
}

WriterOptions options(Compression c, bool direct, bool threads) {
  WriterOptions o;
  o.compression = c;
  o.chunk_size_bytes = 400 * 1024;
  o.direct_io = direct;
  o.background_thread = threads;
  o.writer_threads = 3;
  return o;
}

// "M topic seq size crc" of every message and "A name" of every attachment, in file order.
std::vector<std::string> stream_read(const std::string& path) {
  return bagtest::stream_read(path).records;
}

struct Case {
  Compression c;
  bool direct;
};

}  // namespace

class Lent : public ::testing::TestWithParam<Case> {};

TEST_P(Lent, FileReadsBackAsTheCopiedOneAndEveryKeepIsReleased) {
  TempDir dir;
  const auto lent = dir.file("lent.mcap"), copied = dir.file("copied.mcap");
  std::atomic<int> freed{0};
  write_file(lent, options(GetParam().c, GetParam().direct, true), true, &freed);
  write_file(copied, options(GetParam().c, GetParam().direct, true), false);
  EXPECT_EQ(freed.load(), kMessages);

  const auto a = stream_read(lent);
  ASSERT_EQ(a.size(), std::size_t(kMessages + 1));
  EXPECT_EQ(a, stream_read(copied));

  // The indexed reader finds every message at its offset (lent data counted in the chunk).
  auto ix = IndexedReader::open(lent);
  ASSERT_TRUE(ix) << ix.error().message;
  EXPECT_GT(ix->summary().chunk_indexes.size(), 4u);
  int n = 0;
  ASSERT_TRUE(ix->read_messages({}, [&](const mcap::Channel&, const mcap::Message& m) {
    EXPECT_EQ(m.data, payload(int(m.sequence))) << "message " << m.sequence;
    ++n;
    return true;
  }));
  EXPECT_EQ(n, kMessages);
}

TEST_P(Lent, WorkerThreadsWriteTheSameBytesAsInline) {
  TempDir dir;
  write_file(dir.file("inline.mcap"), options(GetParam().c, GetParam().direct, false), true);
  write_file(dir.file("threads.mcap"), options(GetParam().c, GetParam().direct, true), true);
  const auto a = bagtest::read_bytes(dir.file("inline.mcap"));
  EXPECT_GT(a.size(), 100000u);
  EXPECT_EQ(a, bagtest::read_bytes(dir.file("threads.mcap")));
}

TEST_P(Lent, ReferencePythonReaderValidatesEveryCrc) {
  if (bagtest::venv_python().empty()) GTEST_SKIP() << "no venv python";
  TempDir dir;
  const auto path = dir.file("lent.mcap");
  write_file(path, options(GetParam().c, GetParam().direct, true), true);
  EXPECT_EQ(bagtest::python_dump_messages(path, payload), kMessages);
}

INSTANTIATE_TEST_SUITE_P(Codecs, Lent,
                         ::testing::Values(Case{Compression::kLz4, true},
                                           Case{Compression::kLz4, false},
                                           Case{Compression::kZstd, true},
                                           Case{Compression::kNone, true},
                                           Case{Compression::kNone, false}),
                         [](const auto& info) {
                           const Compression c = info.param.c;
                           return std::string(c == Compression::kNone  ? "none"
                                              : c == Compression::kLz4 ? "lz4"
                                                                       : "zstd") +
                                  (info.param.direct ? "_direct" : "_buffered");
                         });

TEST(LentKeep, IsHeldUntilTheChunkIsCompressedAndSmallMessagesAreCopiedAtOnce) {
  TempDir dir;
  WriterOptions o;
  o.compression = Compression::kLz4;
  o.chunk_size_bytes = 1u << 20;
  auto w = McapWriter::open(dir.file("a.mcap"), o);
  ASSERT_TRUE(w) << w.error().message;
  auto ch = w->add_channel("/camera", "flatbuffer", 0, {});
  ASSERT_TRUE(ch);
  const auto big = std::make_shared<const std::vector<std::uint8_t>>(payload(0));
  const auto small = std::make_shared<const std::vector<std::uint8_t>>(payload(3));
  ASSERT_LT(small->size(), 65536u);
  ASSERT_TRUE(w->write_message_lent(*ch, 0, 1, 1, *big, big));
  ASSERT_TRUE(w->write_message_lent(*ch, 1, 2, 2, *small, small));
  EXPECT_EQ(big.use_count(), 2) << "the open chunk still reads the big message";
  EXPECT_EQ(small.use_count(), 1) << "a small message is copied and released at once";
  ASSERT_TRUE(w->flush());
  EXPECT_EQ(big.use_count(), 1) << "released once its chunk is compressed";
  ASSERT_TRUE(w->close());
}

TEST(LentKeep, WithoutChunksTheDataIsCopiedAndReleasedAtOnce) {
  TempDir dir;
  WriterOptions o;
  o.use_chunks = false;
  auto w = McapWriter::open(dir.file("a.mcap"), o);
  ASSERT_TRUE(w) << w.error().message;
  auto ch = w->add_channel("/camera", "flatbuffer", 0, {});
  ASSERT_TRUE(ch);
  const auto big = std::make_shared<const std::vector<std::uint8_t>>(payload(0));
  ASSERT_TRUE(w->write_message_lent(*ch, 0, 1, 1, *big, big));
  EXPECT_EQ(big.use_count(), 1);
  ASSERT_TRUE(w->close());
  EXPECT_EQ(stream_read(dir.file("a.mcap")).size(), 1u);
}

TEST(LentKeep, NullKeepIsRefusedNamingIt) {
  TempDir dir;
  auto w = McapWriter::open(dir.file("a.mcap"), WriterOptions{});
  ASSERT_TRUE(w) << w.error().message;
  auto ch = w->add_channel("/camera", "flatbuffer", 0, {});
  ASSERT_TRUE(ch);
  const auto d = payload(0);
  auto r = w->write_message_lent(*ch, 0, 1, 1, d, nullptr);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidArgument);
  EXPECT_NE(r.error().message.find("keep"), std::string::npos) << r.error().message;
  ASSERT_TRUE(w->close());
}

// Round trips through McapWriter and the readers; options; info; recover; a killed writer.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>

#include "bag_test_util.h"

using namespace argraph::bag;
using bagtest::TempDir;

namespace {

std::vector<std::uint8_t> payload(int i, std::size_t n) {
  std::vector<std::uint8_t> d(n);
  for (std::size_t k = 0; k < n; ++k) d[k] = std::uint8_t((i * 31 + int(k) / 7) & 0xff);
  return d;
}

// Writes `n` messages alternating between two channels; returns the path.
std::string write_sample(const TempDir& dir, const std::string& name, WriterOptions opt, int n,
                         std::size_t size = 300) {
  const std::string path = dir.file(name);
  auto w = McapWriter::open(path, opt);
  EXPECT_TRUE(w) << (w ? "" : w.error().message);
  auto sid = w->add_schema("test.Blob", "flatbuffer", std::vector<std::uint8_t>{1, 2, 3});
  EXPECT_TRUE(sid);
  auto a = w->add_channel("/a", "flatbuffer", *sid, {{"type", "test.Blob"}, {"qos", "reliable"}});
  auto b = w->add_channel("/b", "flatbuffer", *sid, {});
  EXPECT_TRUE(a && b);
  for (int i = 0; i < n; ++i) {
    auto d = payload(i, size + std::size_t(i % 17));
    EXPECT_TRUE(w->write_message(i % 2 ? *a : *b, std::uint32_t(i), 1000 + std::uint64_t(i) * 10,
                                 900 + std::uint64_t(i) * 10, d));
  }
  EXPECT_TRUE(w->close());
  return path;
}

std::vector<mcap::Message> all_messages(const std::string& path, std::string* error = nullptr) {
  std::vector<mcap::Message> out;
  auto r = StreamReader::open(path);
  if (!r) {
    if (error) *error = r.error().message;
    return out;
  }
  for (;;) {
    auto x = r->next();
    if (!x) {
      if (error) *error = x.error().message;
      break;
    }
    if (!*x) break;
    if (auto* m = std::get_if<mcap::Message>(&(*x)->record)) out.push_back(*m);
  }
  return out;
}

}  // namespace

class RoundTrip : public ::testing::TestWithParam<Compression> {};

TEST_P(RoundTrip, EveryMessageComesBackIdenticalWithValidCrcs) {
  TempDir dir;
  WriterOptions opt;
  opt.compression = GetParam();
  opt.chunk_size_bytes = 2000;
  const auto path = write_sample(dir, "rt.mcap", opt, 100);
  std::string err;
  auto msgs = all_messages(path, &err);
  EXPECT_EQ(err, "");
  ASSERT_EQ(msgs.size(), 100u);
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(msgs[i].sequence, std::uint32_t(i));
    EXPECT_EQ(msgs[i].log_time_ns, 1000u + std::uint64_t(i) * 10);
    EXPECT_EQ(msgs[i].publish_time_ns, 900u + std::uint64_t(i) * 10);
    EXPECT_EQ(msgs[i].data, payload(i, 300 + std::size_t(i % 17)));
  }
}

TEST_P(RoundTrip, IndexedReaderDeliversInLogTimeOrderWithFilters) {
  TempDir dir;
  WriterOptions opt;
  opt.compression = GetParam();
  opt.chunk_size_bytes = 1500;
  const auto path = write_sample(dir, "ix.mcap", opt, 60);
  auto r = IndexedReader::open(path);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_TRUE(r->summary().statistics);
  EXPECT_EQ(r->summary().statistics->message_count, 60u);
  EXPECT_EQ(r->summary().channels.size(), 2u);
  EXPECT_GT(r->summary().chunk_indexes.size(), 3u);
  std::vector<std::uint32_t> seqs;
  MessageFilter f;
  f.start_ns = 1100;
  f.end_ns = 1400;
  f.topics = {"/a"};
  ASSERT_TRUE(r->read_messages(f, [&](const mcap::Channel& c, const mcap::Message& m) {
    EXPECT_EQ(c.topic, "/a");
    seqs.push_back(m.sequence);
    return true;
  }));
  std::vector<std::uint32_t> want;
  for (std::uint32_t i = 10; i < 40; ++i) {
    if (i % 2) want.push_back(i);
  }
  EXPECT_EQ(seqs, want);
}

INSTANTIATE_TEST_SUITE_P(Codecs, RoundTrip,
                         ::testing::Values(Compression::kNone, Compression::kLz4,
                                           Compression::kZstd),
                         [](const auto& info) {
                           return std::string(info.param == Compression::kNone  ? "none"
                                              : info.param == Compression::kLz4 ? "lz4"
                                                                                : "zstd");
                         });

TEST(McapCrc, MatchesTheStandardCheckValueAndCombines) {
  const std::string s = "123456789";
  const std::span<const std::uint8_t> b(reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
  EXPECT_EQ(mcap::crc32(b), 0xCBF43926u);
  EXPECT_EQ(mcap::crc32(b.subspan(4), mcap::crc32(b.first(4))), 0xCBF43926u);
  EXPECT_EQ(mcap::crc32_combine(mcap::crc32(b.first(4)), mcap::crc32(b.subspan(4)), 5),
            0xCBF43926u);
  std::vector<std::uint8_t> big(100003);
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = std::uint8_t(i * 131 + (i >> 7));
  std::uint32_t bytewise = 0xffffffffu;
  for (std::uint8_t x : big) {
    bytewise ^= x;
    for (int k = 0; k < 8; ++k)
      bytewise = (bytewise & 1) ? (bytewise >> 1) ^ 0xEDB88320u : bytewise >> 1;
  }
  EXPECT_EQ(mcap::crc32(big), ~bytewise);
  // Every length and alignment around the vectorised path's block sizes, and continuation.
  for (std::size_t off = 0; off < 17; ++off) {
    for (std::size_t len = 0; len < 400; len += (len < 200 ? 1 : 7)) {
      std::uint32_t ref = 0xffffffffu;
      for (std::size_t i = 0; i < len; ++i) {
        ref ^= big[off + i];
        for (int k = 0; k < 8; ++k) ref = (ref & 1) ? (ref >> 1) ^ 0xEDB88320u : ref >> 1;
      }
      const std::span<const std::uint8_t> part(big.data() + off, len);
      ASSERT_EQ(mcap::crc32(part), ~ref) << "offset " << off << " length " << len;
      ASSERT_EQ(mcap::crc32(part.subspan(len / 3), mcap::crc32(part.first(len / 3))), ~ref);
    }
  }
}

TEST(McapWriter, BackgroundThreadsWriteTheSameBytesAsInline) {
  TempDir dir;
  for (auto c : {Compression::kNone, Compression::kLz4, Compression::kZstd}) {
    WriterOptions a;
    a.compression = c;
    a.chunk_size_bytes = 1500;
    const auto pa = write_sample(dir, "inline.mcap", a, 200);
    const auto inline_bytes = bagtest::read_bytes(pa);
    for (int threads : {1, 3, 8}) {  // chunks compressed in parallel, written in order
      WriterOptions b = a;
      b.background_thread = true;
      b.writer_threads = threads;
      const auto pb = write_sample(dir, "thread.mcap", b, 200);
      EXPECT_EQ(inline_bytes, bagtest::read_bytes(pb))
          << compression_name(c) << " with " << threads << " threads";  // byte for byte
    }
  }
}

TEST(McapWriter, StreamingWriteBackAndSyncOnCloseWriteTheSameBytes) {
  TempDir dir;
  WriterOptions a;
  a.compression = Compression::kLz4;
  a.chunk_size_bytes = 1500;
  const auto plain = bagtest::read_bytes(write_sample(dir, "plain.mcap", a, 300));
  for (bool thread : {false, true}) {
    WriterOptions b = a;
    b.background_thread = thread;
    b.writeback_bytes = 4096;  // many windows: started, waited for and dropped as it goes
    b.sync_on_close = true;
    const auto synced = bagtest::read_bytes(write_sample(dir, "synced.mcap", b, 300));
    EXPECT_EQ(plain, synced) << (thread ? "background" : "inline");
  }
}

TEST(McapWriter, InvalidOptionsAreRefusedWithAReason) {
  WriterOptions opt;
  opt.chunk_size_bytes = 0;
  std::string why;
  EXPECT_FALSE(opt.IsValid(&why));
  EXPECT_NE(why.find("chunk_size_bytes"), std::string::npos);
  WriterOptions threads;
  threads.writer_threads = -1;
  EXPECT_FALSE(threads.IsValid(&why));
  EXPECT_NE(why.find("writer_threads must be in [0, 64]"), std::string::npos);
  TempDir dir;
  auto w = McapWriter::open(dir.file("x.mcap"), opt);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Error::kInvalidArgument);
}

TEST(McapWriter, MessageOnUnknownChannelFails) {
  TempDir dir;
  auto w = McapWriter::open(dir.file("x.mcap"));
  ASSERT_TRUE(w);
  auto r = w->write_message(7, 0, 1, 1, std::vector<std::uint8_t>{1});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidArgument);
  EXPECT_NE(r.error().message.find("7"), std::string::npos);
}

TEST(McapWriter, DuplicateChannelIdWithOtherContentFails) {
  TempDir dir;
  auto w = McapWriter::open(dir.file("x.mcap"));
  ASSERT_TRUE(w);
  ASSERT_TRUE(w->add_channel(mcap::Channel{1, 0, "/a", "json", {}}));
  EXPECT_TRUE(w->add_channel(mcap::Channel{1, 0, "/a", "json", {}}));  // identical: no-op
  auto r = w->add_channel(mcap::Channel{1, 0, "/b", "json", {}});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidArgument);
}

TEST(McapWriter, CloseTwiceFailsWithClosed) {
  TempDir dir;
  auto w = McapWriter::open(dir.file("x.mcap"));
  ASSERT_TRUE(w);
  ASSERT_TRUE(w->close());
  auto r = w->close();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kClosed);
}

TEST(McapWriter, OpenInMissingFolderFailsWithIo) {
  auto w = McapWriter::open("/nonexistent-dir/x.mcap");
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Error::kIo);
  EXPECT_NE(w.error().message.find("/nonexistent-dir/x.mcap"), std::string::npos);
}

TEST(McapInfo, ReportsDurationCountsFrequencyAndCompression) {
  TempDir dir;
  WriterOptions opt;
  opt.compression = Compression::kLz4;
  opt.chunk_size_bytes = 4000;
  const auto path = write_sample(dir, "info.mcap", opt, 101);
  auto in = info(path);
  ASSERT_TRUE(in) << in.error().message;
  EXPECT_EQ(in->message_count, 101u);
  EXPECT_EQ(in->start_ns, 1000u);
  EXPECT_EQ(in->end_ns, 2000u);
  EXPECT_NEAR(in->duration_s, 1e-6, 1e-12);
  EXPECT_TRUE(in->has_summary);
  EXPECT_EQ(in->damage, "");
  ASSERT_EQ(in->channels.size(), 2u);
  EXPECT_EQ(in->channels[0].topic, "/a");
  EXPECT_EQ(in->channels[0].schema_name, "test.Blob");
  EXPECT_EQ(in->channels[0].message_count, 50u);
  EXPECT_EQ(in->channels[1].message_count, 51u);
  // /b: messages 0, 2, ..., 100 every 20 ns -> 50 MHz.
  EXPECT_NEAR(in->channels[1].frequency_hz, 5e7, 1.0);
  ASSERT_EQ(in->compression.count("lz4"), 1u);
  EXPECT_EQ(in->compression["lz4"].chunks, in->chunk_count);
  EXPECT_GT(in->chunk_count, 5u);
  const std::string json = info_to_json(*in);
  EXPECT_NE(json.find("\"message_count\":101"), std::string::npos);
  EXPECT_NE(json.find("\"topic\":\"/a\""), std::string::npos);
  EXPECT_NE(info_to_text(*in).find("/b"), std::string::npos);
}

TEST(McapRecover, TruncatedFileIsRewrittenWithAFullSummary) {
  TempDir dir;
  WriterOptions opt;
  opt.compression = Compression::kZstd;
  opt.chunk_size_bytes = 1000;
  const auto path = write_sample(dir, "full.mcap", opt, 80);
  auto bytes = bagtest::read_bytes(path);
  // Cut in the middle of the data section.
  bytes.resize(bytes.size() / 2);
  const auto cut = dir.file("cut.mcap");
  bagtest::write_bytes(cut, bytes);
  std::string err;
  const auto intact = all_messages(cut, &err);
  EXPECT_NE(err, "");
  ASSERT_GT(intact.size(), 10u);
  auto rep = recover(cut, dir.file("fixed.mcap"));
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->messages, intact.size());
  EXPECT_NE(rep->damage.find("byte"), std::string::npos);
  auto ix = IndexedReader::open(dir.file("fixed.mcap"));
  ASSERT_TRUE(ix) << ix.error().message;
  EXPECT_EQ(ix->summary().statistics->message_count, intact.size());
  std::string err2;
  const auto again = all_messages(dir.file("fixed.mcap"), &err2);
  EXPECT_EQ(err2, "");
  ASSERT_EQ(again.size(), intact.size());
  for (std::size_t i = 0; i < again.size(); ++i) EXPECT_EQ(again[i].data, intact[i].data);
}

TEST(McapRecover, DamagedChunkInTheMiddleIsSkippedAndLaterChunksKept) {
  TempDir dir;
  WriterOptions opt;
  opt.compression = Compression::kNone;
  opt.chunk_size_bytes = 1000;
  const auto path = write_sample(dir, "full.mcap", opt, 60);
  auto bytes = bagtest::read_bytes(path);
  bytes[bytes.size() / 3] ^= 0xff;  // inside some chunk's records (uncompressed)
  const auto bad = dir.file("bad.mcap");
  bagtest::write_bytes(bad, bytes);
  auto rep = recover(bad, dir.file("fixed.mcap"));
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_GE(rep->chunks_skipped, 1u);
  EXPECT_GT(rep->messages, 40u);
  EXPECT_LT(rep->messages, 60u);
  std::string err;
  EXPECT_EQ(all_messages(dir.file("fixed.mcap"), &err).size(), rep->messages);
  EXPECT_EQ(err, "");
}

TEST(McapWriter, KilledWriterLeavesEveryCompleteChunkReadable) {
  TempDir dir;
  const auto path = dir.file("killed.mcap");
  int pipefd[2];
  ASSERT_EQ(pipe(pipefd), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(pipefd[0]);
    WriterOptions opt;
    opt.compression = Compression::kLz4;
    opt.chunk_size_bytes = 1000;
    auto w = McapWriter::open(path, opt);
    if (!w) _exit(1);
    auto c = w->add_channel("/a", "raw", 0, {});
    for (int i = 0;; ++i) {
      auto d = payload(i, 250);
      if (!w->write_message(*c, std::uint32_t(i), std::uint64_t(i), std::uint64_t(i), d)) _exit(1);
      const auto s = w->stats();
      if (s.chunks == 5) {
        std::uint64_t n = s.messages;
        (void)!write(pipefd[1], &n, sizeof n);
        pause();  // killed here, mid-chunk
      }
    }
  }
  close(pipefd[1]);
  std::uint64_t written = 0;
  ASSERT_EQ(read(pipefd[0], &written, sizeof written), ssize_t(sizeof written));
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  close(pipefd[0]);
  std::string err;
  const auto msgs = all_messages(path, &err);
  EXPECT_NE(err.find("before the Footer"), std::string::npos) << err;
  EXPECT_EQ(msgs.size(), written);  // every message of the 5 complete chunks
  for (std::size_t i = 0; i < msgs.size(); ++i) EXPECT_EQ(msgs[i].sequence, i);
  auto rep = recover(path, dir.file("fixed.mcap"));
  ASSERT_TRUE(rep);
  EXPECT_EQ(rep->messages, written);
}

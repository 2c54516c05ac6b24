// lz4's early abort (WriterOptions::lz4_min_saving): slices that lz4 cannot shrink make the
// writer store the next 2 MiB of the chunk in the LZ4 frame's raw blocks; data that compresses
// is still compressed, the probe resumes within a chunk, every reader gets the same bytes back,
// and the file does not depend on the writer's threads.
#include <gtest/gtest.h>

#include <cmath>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>

#include "bag_test_util.h"

using namespace argraph::bag;
using bagtest::TempDir;

namespace {

constexpr std::size_t kMiB = 1u << 20;

// Bytes no codec shrinks (xorshift32).
std::vector<std::uint8_t> noise(int seed, std::size_t n) {
  std::vector<std::uint8_t> d(n);
  std::uint32_t x = 2463534242u + std::uint32_t(seed) * 7919u;
  for (auto& b : d) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    b = std::uint8_t(x >> 24);
  }
  return d;
}

// Bytes lz4 shrinks many times over (a slow ramp, as a smooth image row).
std::vector<std::uint8_t> ramp(int seed, std::size_t n) {
  std::vector<std::uint8_t> d(n);
  for (std::size_t k = 0; k < n; ++k) d[k] = std::uint8_t((seed + int(k / 64)) & 0xff);
  return d;
}

struct Written {
  std::string path;
  WriterStats stats;
  std::vector<std::vector<std::uint8_t>> messages;
};

// Writes `messages` on one channel, closes, returns the writer's stats.
Written write_all(const TempDir& dir, const std::string& name, WriterOptions opt,
                  std::vector<std::vector<std::uint8_t>> messages) {
  Written out;
  out.path = dir.file(name);
  auto w = McapWriter::open(out.path, opt);
  EXPECT_TRUE(w) << (w ? "" : w.error().message);
  if (!w) return out;
  auto ch = w->add_channel("/camera/left/image", "flatbuffer", 0, {});
  for (std::size_t i = 0; i < messages.size(); ++i) {
    EXPECT_TRUE(w->write_message(*ch, std::uint32_t(i), 1000 + i, 900 + i, messages[i]));
  }
  out.stats = w->stats();
  EXPECT_TRUE(w->close());
  out.stats = w->stats();
  out.messages = std::move(messages);
  return out;
}

// Every message of the file, in file order, read with the stream reader (CRCs checked), and
// every chunk's compression string.
std::vector<std::vector<std::uint8_t>> read_back(const std::string& path,
                                                 std::vector<std::string>* compressions) {
  std::vector<std::vector<std::uint8_t>> out;
  auto r = StreamReader::open(path);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  if (!r) return out;
  std::uint64_t last_chunk = ~std::uint64_t(0);
  for (;;) {
    auto x = r->next();
    EXPECT_TRUE(x) << (x ? "" : x.error().message);
    if (!x || !*x) break;
    if (auto* m = std::get_if<mcap::Message>(&(*x)->record)) out.push_back(m->data);
    const auto* c = r->last_chunk();
    if (c && c->offset != last_chunk) {
      last_chunk = c->offset;
      compressions->push_back(c->compression);
    }
  }
  return out;
}

WriterOptions lz4(double min_saving, std::uint64_t chunk = 4 * kMiB) {
  WriterOptions o;
  o.compression = Compression::kLz4;
  o.lz4_min_saving = min_saving;
  o.chunk_size_bytes = chunk;
  return o;
}

}  // namespace

TEST(McapLz4EarlyAbort, IncompressibleFramesAreStoredRawAndReadBackIdentical) {
  TempDir dir;
  std::vector<std::vector<std::uint8_t>> frames;
  for (int i = 0; i < 12; ++i) frames.push_back(noise(i, 921600));  // 640 x 480 RGB8
  const Written on = write_all(dir, "abort.mcap", lz4(0.125), frames);
  const Written off = write_all(dir, "all.mcap", lz4(0), frames);
  // Each 4 MiB chunk tries its first slice and the one 2 MiB after it (256 KiB each) and
  // stores the rest raw: at least 3/4 of the bytes skipped; without the abort, none.
  EXPECT_GT(on.stats.chunks, 2u);
  EXPECT_GT(double(on.stats.lz4_skipped_bytes), 0.75 * double(on.stats.uncompressed_chunk_bytes))
      << on.stats.lz4_skipped_bytes << " of " << on.stats.uncompressed_chunk_bytes;
  EXPECT_EQ(off.stats.lz4_skipped_bytes, 0u);
  // Raw blocks cost their 4-byte headers: the payload is the records plus at most 0.1 %.
  EXPECT_LE(double(on.stats.compressed_chunk_bytes),
            1.001 * double(on.stats.uncompressed_chunk_bytes));
  for (const Written* w : {&on, &off}) {
    std::vector<std::string> comp;
    EXPECT_EQ(read_back(w->path, &comp), frames) << w->path;
    EXPECT_EQ(comp, std::vector<std::string>(comp.size(), "lz4")) << "still lz4 chunks";
    // The indexed reader (chunk indexes, decompression of each chunk) agrees.
    auto ir = IndexedReader::open(w->path);
    ASSERT_TRUE(ir) << ir.error().message;
    std::vector<std::vector<std::uint8_t>> seen;
    auto st = ir->read_messages({}, [&](const mcap::Channel&, const mcap::Message& m) {
      seen.push_back(m.data);
      return true;
    });
    ASSERT_TRUE(st) << st.error().message;
    EXPECT_EQ(seen, frames);
  }
}

TEST(McapLz4EarlyAbort, DataThatCompressesIsCompressedAsBefore) {
  TempDir dir;
  std::vector<std::vector<std::uint8_t>> frames;
  for (int i = 0; i < 10; ++i) frames.push_back(ramp(i, 921600));
  const Written on = write_all(dir, "abort.mcap", lz4(0.125), frames);
  const Written off = write_all(dir, "all.mcap", lz4(0), frames);
  EXPECT_EQ(on.stats.lz4_skipped_bytes, 0u);
  EXPECT_GT(double(on.stats.uncompressed_chunk_bytes),
            10.0 * double(on.stats.compressed_chunk_bytes));
  // Nothing was skipped, so the file is byte for byte the one written without the abort.
  EXPECT_EQ(bagtest::read_bytes(on.path), bagtest::read_bytes(off.path));
  std::vector<std::string> comp;
  EXPECT_EQ(read_back(on.path, &comp), frames);
}

TEST(McapLz4EarlyAbort, ThePartOfAChunkAfterTheSkipIsProbedAndCompressedAgain) {
  TempDir dir;
  // One 16 MiB chunk: 3 MiB of noise, then 8 MiB that compress. The first slice fails and
  // skips 2 MiB; the probe at 2.25 MiB fails again (noise) and skips to 4.5 MiB; the probe
  // there finds the ramp and the rest is compressed. So the skipped bytes are 2 x 2 MiB less
  // what the record headers shift, and the ramp after 4.5 MiB compresses.
  std::vector<std::vector<std::uint8_t>> msgs;
  for (int i = 0; i < 3; ++i) msgs.push_back(noise(i, kMiB));
  for (int i = 0; i < 8; ++i) msgs.push_back(ramp(i, kMiB));
  const Written w = write_all(dir, "mixed.mcap", lz4(0.125, 16 * kMiB), msgs);
  EXPECT_EQ(w.stats.chunks, 1u);
  EXPECT_GE(w.stats.lz4_skipped_bytes, 4 * kMiB - 1024);
  EXPECT_LE(w.stats.lz4_skipped_bytes, 4 * kMiB);
  // Noise (3 MiB) and the ramp's skipped 1.5 MiB stay their size; the ramp's last 6.5 MiB
  // shrink to almost nothing.
  EXPECT_LT(w.stats.compressed_chunk_bytes, 4 * kMiB + 3 * kMiB / 4);
  EXPECT_GT(w.stats.compressed_chunk_bytes, 4 * kMiB + kMiB / 4);
  std::vector<std::string> comp;
  EXPECT_EQ(read_back(w.path, &comp), msgs);
}

TEST(McapLz4EarlyAbort, TheFileDoesNotDependOnTheWriterThreads) {
  TempDir dir;
  std::vector<std::vector<std::uint8_t>> msgs;
  for (int i = 0; i < 24; ++i) msgs.push_back(i % 3 ? noise(i, 700000) : ramp(i, 700000));
  const auto inline_bytes =
      bagtest::read_bytes(write_all(dir, "inline.mcap", lz4(0.125), msgs).path);
  for (int threads : {1, 2, 4}) {
    WriterOptions o = lz4(0.125);
    o.background_thread = true;
    o.writer_threads = threads;
    const Written w = write_all(dir, "threads.mcap", o, msgs);
    EXPECT_GT(w.stats.lz4_skipped_bytes, 0u);
    EXPECT_EQ(bagtest::read_bytes(w.path), inline_bytes) << threads << " threads";
  }
}

TEST(McapLz4EarlyAbort, AMinSavingOutsideZeroToOneIsRefused) {
  for (double bad : {-0.1, 1.0, 2.0, std::nan("")}) {
    WriterOptions o = lz4(bad);
    std::string why;
    EXPECT_FALSE(o.IsValid(&why)) << bad;
    EXPECT_NE(why.find("lz4_min_saving must be in [0, 1)"), std::string::npos) << why;
  }
  WriterOptions ok = lz4(0.99);
  EXPECT_TRUE(ok.IsValid(nullptr));
}

// A camera topic lz4 cannot shrink and a depth topic it can, interleaved in the same chunks:
// each channel's large messages are their own stream, so the camera's failed probes do not
// make the writer store the depth maps raw; copied and lent messages alike.
TEST(McapLz4EarlyAbort, EachChannelIsProbedOnItsOwn) {
  TempDir dir;
  auto frames = std::make_shared<std::vector<std::vector<std::uint8_t>>>();
  for (int i = 0; i < 16; ++i) frames->push_back(i % 2 ? ramp(i, 921600) : noise(i, 921600));
  std::uint64_t noise_bytes = 0;
  for (int i = 0; i < 16; i += 2) noise_bytes += (*frames)[std::size_t(i)].size();
  for (bool lend : {false, true}) {
    const std::string path = dir.file(lend ? "lent.mcap" : "copied.mcap");
    WriterOptions o = lz4(0.125);
    auto w = McapWriter::open(path, o);
    ASSERT_TRUE(w) << w.error().message;
    auto cam = w->add_channel("/camera/left/image", "flatbuffer", 0, {});
    auto depth = w->add_channel("/stereo/depth", "flatbuffer", 0, {});
    for (std::size_t i = 0; i < frames->size(); ++i) {
      const auto& f = (*frames)[i];
      const std::uint16_t ch = i % 2 ? *depth : *cam;
      const auto r = lend ? w->write_message_lent(ch, std::uint32_t(i), 1000 + i, 900 + i, f,
                                                  std::shared_ptr<const void>(frames, &f))
                          : w->write_message(ch, std::uint32_t(i), 1000 + i, 900 + i, f);
      ASSERT_TRUE(r) << r.error().message;
    }
    ASSERT_TRUE(w->close());
    const WriterStats st = w->stats();
    // Only camera bytes were skipped (most of them), and the depth maps compressed: the
    // payload is the camera's bytes plus a small share of the depth's.
    EXPECT_LE(st.lz4_skipped_bytes, noise_bytes) << (lend ? "lent" : "copied");
    EXPECT_GT(double(st.lz4_skipped_bytes), 0.5 * double(noise_bytes));
    EXPECT_LT(double(st.compressed_chunk_bytes),
              1.01 * double(noise_bytes) + 0.1 * double(noise_bytes))
        << (lend ? "lent" : "copied") << ": the depth maps were stored raw";
    std::vector<std::string> comp;
    EXPECT_EQ(read_back(path, &comp), *frames);
  }
}

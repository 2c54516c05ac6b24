// bench_bag: recording and replay figures, one JSON object per line.
//   bag_record         McapWriter throughput for 921,600 B frames (none / lz4 / zstd; copied
//                      into the chunk, or lent: "message_data"), next to
//                      the raw sequential write speed of the same disk measured just before
//                      in the same run ("target":"disk": done when fdatasync returns, chunks
//                      with O_DIRECT or through the page cache ("direct_io"); the raw floor is
//                      the best of write + fdatasync, streaming write-back and O_DIRECT), and
//                      the same into the page cache ("target":"page_cache": done at close);
//                      lz4 with its early abort ("lz4_min_saving", the writer's default 1/8;
//                      "skipped_of_chunks": the share stored in raw blocks) and without (0)
//   bag_record_bus     the same frames published on the bus (reliable) and recorded by the
//                      Recorder core in another thread (lz4; the frames lent to the writer in
//                      their slots, lend_samples, or copied)
//   bag_crc            each CRC-32 implementation this CPU has (tables, PCLMULQDQ, VPCLMULQDQ)
//                      and zlib's crc32(), GB per CPU second on 256 KiB (in the L2 cache, as
//                      the writer checksums its slices) and 4.6 MB (a chunk) buffers
//   timer_wakeup_floor the platform's own lateness of a 30 Hz absolute clock_nanosleep, for a
//                      normal and a SCHED_FIFO thread (the floor the player sits on)
//   bag_replay_jitter  Player at 30 Hz: |actual - recorded| inter-arrival at a subscriber, with
//                      the player's defaults (SCHED_FIFO 10 where permitted) for each
//                      --spin-us, seen by a sleeping ("wait") and a busy-polling ("poll")
//                      subscriber; with normal scheduling, and with the subscriber SCHED_FIFO
//                      too; player_cpu_pct = replay thread CPU / wall; publish_p99_us = the
//                      same p99 on the bus's publish() stamps (the player's timing alone),
//                      delivery_* = publish() to take(), steal_ms = the hypervisor's steal
//   bag_lockstep       lockstep replay rate through player -> relay -> relay -> relay -> recorder
//                      (real processes, nodes/relay) and whether 3 replays gave identical outputs
// Record rows are the best of 3 interleaved runs of raw and MCAP writes (shared machine).
// Frames: 16 consecutive frames of opencv-doc's vtest.avi (a real street camera video),
// resized to 640 x 480 RGB8 ("frames_from":"vtest.avi"); without opencv-doc, synthetic
// gradient frames with sensor noise ("frames_from":"synthetic", said in every row).
// Usage: bench_bag [--dir DIR] [--frames N] [--jitter-messages N] [--quick]
//                  [--only record,bus,crc,jitter,lockstep]
//        [--writer-threads N] [--writeback-mib N] [--spin-us 1000,200] [--subscribers
//        wait,poll,poll_near]
//        [--targets direct,disk,page_cache] [--codecs none,lz4,zstd] [--levels 0,1,-4,-16]
//        (--codecs / --levels: only the record and ceiling rows of those codecs / levels)
//        (--writeback-mib: the disk rows' WriterOptions::writeback_bytes, 0 = the kernel's)   (DIR
//        default: /tmp)
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/uio.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <flatbuffers/flatbuffers.h>
#include <lz4frame.h>
#include <zlib.h>
#include <zstd.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/mcap_writer.h>
#include <argraph/bag/player.h>
#include <argraph/bag/recorder.h>
#include <argraph/bus/bus.h>
#include <argraph/bus/typed.h>
#include <argraph/core/time.h>
#include <argraph/msgs/Clock_generated.h>

#include "crc32_impl.h"

extern char** environ;
using namespace argraph;
namespace fs = std::filesystem;

namespace {

constexpr std::size_t kFrameBytes = 921600;  // 640 x 480 RGB8

// A camera-like frame: smooth gradients that move with i, plus sensor noise in the low bits.
std::vector<std::uint8_t> make_frame(int i) {
  std::vector<std::uint8_t> f(kFrameBytes);
  std::uint32_t x = 2463534242u + std::uint32_t(i) * 7919u;
  for (std::size_t p = 0, px = 0; p < kFrameBytes; p += 3, ++px) {
    const int u = int(px % 640), v = int(px / 640);
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    const int n = int(x & 7) - 4;
    f[p] = std::uint8_t(std::clamp((u + i * 3) / 3 + n, 0, 255));
    f[p + 1] = std::uint8_t(std::clamp((v + i) / 2 + n, 0, 255));
    f[p + 2] = std::uint8_t(std::clamp(((u ^ v) & 0x3f) * 2 + 64 + n, 0, 255));
  }
  return f;
}

// Frames of a real camera video, or an empty pool when it cannot be read.
std::vector<std::vector<std::uint8_t>> video_frames(const std::string& path, int n) {
  std::vector<std::vector<std::uint8_t>> out;
  cv::VideoCapture cap(path);
  if (!cap.isOpened()) return out;
  cv::Mat bgr, sized, rgb;
  while (int(out.size()) < n && cap.read(bgr)) {
    cv::resize(bgr, sized, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
    cv::cvtColor(sized, rgb, cv::COLOR_BGR2RGB);
    if (!rgb.isContinuous() || rgb.total() * rgb.elemSize() != kFrameBytes) return {};
    out.emplace_back(rgb.data, rgb.data + kFrameBytes);
  }
  return out;
}

const char* g_frames_from = "synthetic";

// Where a write counts as done: in the page cache (close), or on the disk (fdatasync before
// close; "streaming" also hands every 16 MiB to write-back as it goes, as the recorder does;
// "direct" writes 4 frames at a time with O_DIRECT from aligned buffers, no page cache).
enum class Target { kPageCache, kDisk, kDiskStreaming, kDiskDirect };

void sync_or_die(int fd, const std::string& path) {
  if (::fdatasync(fd) != 0) {
    std::fprintf(stderr, "bench_bag: fdatasync %s: %s\n", path.c_str(), std::strerror(errno));
    std::exit(1);
  }
}

// The frames again, each in a 4 KiB-aligned buffer, for O_DIRECT (921,600 B = 225 x 4 KiB).
struct AlignedFrames {
  std::vector<std::uint8_t*> frames;
  explicit AlignedFrames(const std::vector<std::vector<std::uint8_t>>& from) {
    for (const auto& f : from) {
      auto* p =
          static_cast<std::uint8_t*>(std::aligned_alloc(4096, (f.size() + 4095) / 4096 * 4096));
      std::memcpy(p, f.data(), f.size());
      frames.push_back(p);
    }
  }
  ~AlignedFrames() {
    for (auto* p : frames) std::free(p);
  }
};

double raw_direct_mb_s(const std::string& path, const AlignedFrames& frames, int n) {
  const std::int64_t t0 = steady_now_ns();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_DIRECT, 0644);
  if (fd < 0) return 0;  // no O_DIRECT on this file system: the other raw figures stand
  off_t at = 0;
  for (int i = 0; i < n; i += 4) {
    iovec v[4];
    int k = 0;
    for (; k < 4 && i + k < n; ++k) {
      v[k] = {frames.frames[std::size_t(i + k) % frames.frames.size()], kFrameBytes};
    }
    const ssize_t w = ::pwritev(fd, v, k, at);
    if (w != ssize_t(k * kFrameBytes)) {
      std::fprintf(stderr, "bench_bag: O_DIRECT write %s: %s\n", path.c_str(),
                   w < 0 ? std::strerror(errno) : "short write");
      std::exit(1);
    }
    at += w;
  }
  sync_or_die(fd, path);
  ::close(fd);
  const double s = double(steady_now_ns() - t0) * 1e-9;
  fs::remove(path);
  return double(n) * double(kFrameBytes) / 1e6 / s;
}

double raw_write_mb_s(const std::string& path, const std::vector<std::vector<std::uint8_t>>& frames,
                      int n, Target target = Target::kPageCache) {
  const std::int64_t t0 = steady_now_ns();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    std::fprintf(stderr, "bench_bag: cannot create %s: %s\n", path.c_str(), std::strerror(errno));
    std::exit(1);
  }
  std::uint64_t written = 0, handed = 0, prev = 0;
  for (int i = 0; i < n; ++i) {
    const auto& f = frames[std::size_t(i) % frames.size()];
    std::size_t off = 0;
    while (off < f.size()) {
      const ssize_t w = ::write(fd, f.data() + off, f.size() - off);
      if (w <= 0) {
        std::fprintf(stderr, "bench_bag: write %s: %s\n", path.c_str(), std::strerror(errno));
        std::exit(1);
      }
      off += std::size_t(w);
      written += std::uint64_t(w);
    }
    if (target == Target::kDiskStreaming && written - handed >= (16u << 20)) {
      (void)::sync_file_range(fd, off_t(handed), off_t(written - handed), SYNC_FILE_RANGE_WRITE);
      if (handed > prev) {
        (void)::sync_file_range(
            fd, off_t(prev), off_t(handed - prev),
            SYNC_FILE_RANGE_WAIT_BEFORE | SYNC_FILE_RANGE_WRITE | SYNC_FILE_RANGE_WAIT_AFTER);
        (void)::posix_fadvise(fd, off_t(prev), off_t(handed - prev), POSIX_FADV_DONTNEED);
      }
      prev = handed;
      handed = written;
    }
  }
  if (target != Target::kPageCache) sync_or_die(fd, path);
  ::close(fd);
  const double s = double(steady_now_ns() - t0) * 1e-9;
  fs::remove(path);
  return double(n) * double(kFrameBytes) / 1e6 / s;
}

// The disk's raw sequential write speed: the best of a plain write + fdatasync, the
// streaming write-back pattern and O_DIRECT writes of 4 frames at a time.
const AlignedFrames* g_aligned = nullptr;  // the frame pool, aligned (set in main)

double raw_disk_mb_s(const std::string& path, const std::vector<std::vector<std::uint8_t>>& frames,
                     int n) {
  return std::max({raw_write_mb_s(path, frames, n, Target::kDisk),
                   raw_write_mb_s(path, frames, n, Target::kDiskStreaming),
                   g_aligned ? raw_direct_mb_s(path, *g_aligned, n) : 0.0});
}

struct RecordResult {
  double mb_s = 0, ratio = 0;
  double mb_per_cpu_s = 0;  // MB per CPU second of the whole process (all writer threads)
  double skipped = 0;       // of the chunk bytes, stored raw by lz4's early abort
};

double process_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + double(t.tv_nsec) * 1e-9;
}

int g_writer_threads = 0;  // WriterOptions::writer_threads (0: the writer's default)
std::uint64_t g_writeback_bytes = bag::RecorderOptions{}.writer.writeback_bytes;

// The frame pool shared with the writer: lent frames (McapWriter::write_message_lent) keep it
// alive until their chunk is compressed.
using SharedFrames = std::shared_ptr<const std::vector<std::vector<std::uint8_t>>>;

// `lent`: the frames are lent to the writer (no copy into the chunk), else copied.
RecordResult mcap_write(const std::string& path, const SharedFrames& pool, int n,
                        bag::Compression c, bool thread, int level = 0,
                        Target target = Target::kPageCache, bool lent = false,
                        double min_saving = bag::WriterOptions{}.lz4_min_saving) {
  const auto& frames = *pool;
  bag::WriterOptions o;
  if (target != Target::kPageCache) {  // as the recorder writes
    o.writeback_bytes = g_writeback_bytes;
    o.sync_on_close = true;
    o.direct_io = target == Target::kDiskDirect;
  }
  o.compression = c;
  o.compression_level = level;
  o.lz4_min_saving = min_saving;
  o.background_thread = thread;
  o.writer_threads = g_writer_threads;
  const double cpu0 = process_cpu_s();
  const std::int64_t t0 = steady_now_ns();
  auto w = bag::McapWriter::open(path, o);
  if (!w) {
    std::fprintf(stderr, "bench_bag: %s\n", w.error().message.c_str());
    std::exit(1);
  }
  auto ch = w->add_channel("/camera/left/image", "flatbuffer", 0, {});
  for (int i = 0; i < n; ++i) {
    const auto& f = frames[std::size_t(i) % frames.size()];
    const auto r =
        lent ? w->write_message_lent(*ch, std::uint32_t(i), std::uint64_t(i) * 33333333,
                                     std::uint64_t(i), f, std::shared_ptr<const void>(pool, &f))
             : w->write_message(*ch, std::uint32_t(i), std::uint64_t(i) * 33333333,
                                std::uint64_t(i), f);
    if (!r) {
      std::fprintf(stderr, "bench_bag: %s\n", r.error().message.c_str());
      std::exit(1);
    }
  }
  if (auto c = w->close(); !c) {
    std::fprintf(stderr, "bench_bag: %s\n", c.error().message.c_str());
    std::exit(1);
  }
  const double s = double(steady_now_ns() - t0) * 1e-9;
  const double cpu = process_cpu_s() - cpu0;
  const auto st = w->stats();
  fs::remove(path);
  const double mb = double(n) * double(kFrameBytes) / 1e6;
  return {mb / s,
          st.compressed_chunk_bytes
              ? double(st.uncompressed_chunk_bytes) / double(st.compressed_chunk_bytes)
              : 0,
          cpu > 0 ? mb / cpu : 0,
          st.uncompressed_chunk_bytes
              ? double(st.lz4_skipped_bytes) / double(st.uncompressed_chunk_bytes)
              : 0};
}

// The codec's own ceiling: the same frames, in the writer's 4 MiB chunks, compressed in
// memory at the writer's default levels (lz4: one LZ4F frame of independent 4 MiB blocks, no
// checksums, level -8; zstd level 1) by `threads` threads at once, each on its own chunks.
// No copies, no CRCs, no I/O: compressed recording cannot be faster than this on these cores.
double codec_ceiling_mb_s(const std::vector<std::vector<std::uint8_t>>& frames, int n,
                          bag::Compression c, int threads) {
  const std::size_t chunk_bytes = 4u << 20;
  const std::size_t per_chunk = std::max<std::size_t>(1, chunk_bytes / kFrameBytes);
  std::vector<std::vector<std::uint8_t>> chunks;
  for (int i = 0; i < n;) {
    std::vector<std::uint8_t> ch;
    for (std::size_t k = 0; k < per_chunk && i < n; ++k, ++i) {
      const auto& f = frames[std::size_t(i) % frames.size()];
      ch.insert(ch.end(), f.begin(), f.end());
    }
    chunks.push_back(std::move(ch));
  }
  std::size_t total = 0;
  for (const auto& ch : chunks) total += ch.size();
  auto work = [&](int t) {
    LZ4F_preferences_t prefs;
    std::memset(&prefs, 0, sizeof prefs);
    prefs.frameInfo.blockSizeID = LZ4F_max4MB;
    prefs.frameInfo.blockMode = LZ4F_blockIndependent;
    prefs.compressionLevel = bag::effective_compression_level(c, 0);  // the writer's default
    ZSTD_CCtx* z = c == bag::Compression::kZstd ? ZSTD_createCCtx() : nullptr;
    std::vector<std::uint8_t> out;
    for (std::size_t i = std::size_t(t); i < chunks.size(); i += std::size_t(threads)) {
      const auto& in = chunks[i];
      if (z) {
        out.resize(ZSTD_compressBound(in.size()));
        (void)ZSTD_compressCCtx(z, out.data(), out.size(), in.data(), in.size(),
                                bag::effective_compression_level(c, 0));
      } else {
        prefs.frameInfo.contentSize = in.size();
        out.resize(LZ4F_compressFrameBound(in.size(), &prefs));
        (void)LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), &prefs);
      }
    }
    if (z) ZSTD_freeCCtx(z);
  };
  work(0);  // warm up: the output buffer, the caches
  const std::int64_t t0 = steady_now_ns();
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  // Thread 0 ran its share twice; time only the parallel pass.
  const double s = double(steady_now_ns() - t0) * 1e-9;
  return s > 0 ? double(total) / 1e6 / s : 0;
}

// `lend`: RecorderOptions::lend_samples (frames lent to the writer in their bus slots).
double record_over_bus(const std::string& path,
                       const std::vector<std::vector<std::uint8_t>>& frames, int n, bool lend,
                       std::uint64_t* dropped, std::uint64_t* lent, double* mb_per_cpu_s) {
  const bus::Graph g{"benchbag_" + std::to_string(::getpid())};
  bus::TopicOptions to;
  to.slot_bytes = 1 << 20;
  to.slots = 16;
  auto pub = bus::Publisher::create(g, "/camera/left/image", bus::TypeId{}, to);
  if (!pub) return 0;
  bag::RecorderOptions ro;
  ro.output_path = path;
  ro.topics = {"/camera/left/image"};
  ro.graph = g;
  ro.lend_samples = lend;
  auto rec = bag::Recorder::create(ro);
  if (!rec) return 0;
  std::atomic<bool> stop{false};
  std::thread t([&] { (void)rec->run(&stop); });
  while (pub->reliable_subscriber_count() < 1)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const std::int64_t t0 = steady_now_ns();
  const double cpu0 = process_cpu_s();
  for (int i = 0; i < n; ++i) {
    const auto& f = frames[std::size_t(i) % frames.size()];
    (void)pub->publish_copy(
        std::span<const std::byte>(reinterpret_cast<const std::byte*>(f.data()), f.size()), i);
  }
  while (rec->stats().messages < std::uint64_t(n))
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  stop = true;
  t.join();
  const double s = double(steady_now_ns() - t0) * 1e-9;
  const double cpu = process_cpu_s() - cpu0;
  const double mb = double(n) * double(kFrameBytes) / 1e6;
  *mb_per_cpu_s = cpu > 0 ? mb / cpu : 0;
  *dropped = rec->stats().dropped;
  *lent = rec->stats().lent;
  fs::remove(path);
  return double(n) * double(kFrameBytes) / 1e6 / s;
}

double thread_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + double(t.tv_nsec) * 1e-9;
}

// GB per CPU second of `crc` over `b`, best of 3 runs of ~0.1 s of CPU each.
template <typename F>
double crc_gb_per_cpu_s(const std::vector<std::uint8_t>& b, F&& crc) {
  double best = 0;
  std::uint32_t sink = 0;
  for (int rep = 0; rep < 3; ++rep) {
    const double c0 = thread_cpu_s();
    std::size_t bytes = 0;
    while (thread_cpu_s() - c0 < 0.1) {
      for (int k = 0; k < 16; ++k) sink ^= crc(b);  // the clock read costs a system call
      bytes += 16 * b.size();
    }
    best = std::max(best, double(bytes) / 1e9 / (thread_cpu_s() - c0));
  }
  if (sink == 0x12345678u) std::fputs("", stderr);  // keeps the loop from being optimised away
  return best;
}

void crc_rows(const std::vector<std::vector<std::uint8_t>>& frames) {
  using bag::mcap::CrcImpl;
  for (std::size_t n : {std::size_t(256) << 10, std::size_t(4600000)}) {
    std::vector<std::uint8_t> b;
    while (b.size() < n) {
      const auto& f = frames[(b.size() / kFrameBytes) % frames.size()];
      b.insert(b.end(), f.begin(), f.begin() + std::ptrdiff_t(std::min(n - b.size(), f.size())));
    }
    const double zlib = crc_gb_per_cpu_s(b, [](const std::vector<std::uint8_t>& v) {
      return std::uint32_t(::crc32_z(0, v.data(), v.size()));
    });
    for (CrcImpl impl : {CrcImpl::kTables, CrcImpl::kClmul, CrcImpl::kVclmul}) {
      if (!bag::mcap::crc32_available(impl)) continue;
      const double gb = crc_gb_per_cpu_s(
          b, [impl](const std::vector<std::uint8_t>& v) { return bag::mcap::crc32_with(impl, v); });
      std::printf(
          "{\"bench\":\"bag_crc\",\"impl\":\"%s\",\"bytes\":%zu,\"gb_per_cpu_s\":%.1f,"
          "\"zlib_gb_per_cpu_s\":%.1f,\"of_zlib\":%.1f,\"best_of\":3}\n",
          impl == CrcImpl::kTables  ? "tables"
          : impl == CrcImpl::kClmul ? "pclmulqdq"
                                    : "vpclmulqdq",
          n, gb, zlib, zlib > 0 ? gb / zlib : 0);
      std::fflush(stdout);
    }
  }
}

std::vector<std::uint8_t> clock_bytes(std::uint64_t stamp) {
  flatbuffers::FlatBufferBuilder fbb(64);
  fbb.Finish(argraph::CreateClock(fbb, stamp));
  return std::vector<std::uint8_t>(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
}

void write_clock_file(const std::string& path, const std::string& topic, int n,
                      std::uint64_t period_ns) {
  auto w = bag::McapWriter::open(path);
  const auto& ti = msgs::type_info<argraph::Clock>();
  auto sid = w->add_schema(ti.name, "flatbuffer", ti.bfbs);
  auto c = w->add_channel(topic, "flatbuffer", *sid,
                          {{"type", std::string(ti.name)}, {"slot_bytes", "4096"}});
  for (int i = 0; i < n; ++i) {
    const std::uint64_t t = 1'000'000'000'000ull + std::uint64_t(i) * period_ns;
    (void)w->write_message(*c, std::uint32_t(i), t, t, clock_bytes(t));
  }
  (void)w->close();
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  std::size_t i = std::size_t(std::ceil(p * double(v.size()))) - 1;
  return v[std::min(i, v.size() - 1)];
}

// The platform's own floor, in the same run: how late an absolute clock_nanosleep at 30 Hz
// wakes (1 ns timer slack), for a normal and a SCHED_FIFO thread.
void timer_floor(int n, int rt_priority) {
  std::vector<double> late_us;
  bool rt = false;
  std::thread t([&] {
    if (rt_priority > 0) {
      sched_param sp{};
      sp.sched_priority = rt_priority;
      rt = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    }
    prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
    std::int64_t deadline = steady_now_ns() + 33'333'333;
    for (int i = 0; i < n; ++i, deadline += 33'333'333) {
      const timespec ts{time_t(deadline / 1'000'000'000), long(deadline % 1'000'000'000)};
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
      }
      late_us.push_back(double(steady_now_ns() - deadline) * 1e-3);
    }
  });
  t.join();
  std::printf(
      "{\"bench\":\"timer_wakeup_floor\",\"rate_hz\":30,\"realtime\":%s,\"samples\":%zu,"
      "\"p50_us\":%.1f,\"p99_us\":%.1f,\"max_us\":%.1f}\n",
      rt ? "true" : "false", late_us.size(), pct(late_us, 0.5), pct(late_us, 0.99),
      late_us.empty() ? 0.0 : *std::max_element(late_us.begin(), late_us.end()));
  std::fflush(stdout);
}

std::string fmt1(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

// The CPU time the hypervisor gave to others while this VM's vCPUs wanted to run (all CPUs,
// /proc/stat's steal column), in ms; -1 where not readable. A stolen millisecond stalls
// player and subscriber alike, and no scheduling inside the guest can win it back.
double steal_ms() {
  std::FILE* f = std::fopen("/proc/stat", "r");
  if (!f) return -1;
  unsigned long long v[8] = {};
  const int got = std::fscanf(f, "cpu %llu %llu %llu %llu %llu %llu %llu %llu", &v[0], &v[1],
                              &v[2], &v[3], &v[4], &v[5], &v[6], &v[7]);
  std::fclose(f);
  if (got != 8) return -1;
  return double(v[7]) * 1000.0 / double(sysconf(_SC_CLK_TCK));
}

// How the bench's subscriber waits for each message.
enum class SubKind {
  kWait,      // sleeps in Subscriber::wait() (futex), as the node runtime does
  kPoll,      // busy-polls take() with normal scheduling: no wake-up of its own, but on a loaded
              // machine the scheduler preempts it (its time slice is up) and it sees messages late
  kPollNear,  // sleeps (SCHED_FIFO one below the player, absolute clock_nanosleep) until
              // kNearGuardNs before the next message is due (the last arrival + the period),
              // then polls: neither its wake-up nor preemption by normal processes in the
              // figure, only the player's timing, the bus and the VM's own stalls
};
const char* sub_kind_name(SubKind k) {
  return k == SubKind::kWait ? "wait" : k == SubKind::kPoll ? "poll" : "poll_near";
}
// How early poll_near wakes before a message is due: above this VM's timer wake-up p99
// (timer_wakeup_floor, 0.3-2.3 ms); it polls this long per message (9 % of a core at 30 Hz).
constexpr std::int64_t kNearGuardNs = 3'000'000;

// rt_priority: the player's (PlayerOptions::realtime_priority); sub_rt: the subscriber
// thread's too (always for poll_near).
void replay_jitter(const std::string& dir, int n, int rt_priority, int spin_us, bool sub_rt,
                   SubKind kind = SubKind::kWait) {
  const std::string path = dir + "/bench_bag_30hz.mcap";
  write_clock_file(path, "/cam", n, 33'333'333);
  const bus::Graph g{"benchbagj_" + std::to_string(::getpid())};
  bus::SubscriberOptions so;
  so.reliability = bus::Reliability::kReliable;
  auto sub = bus::Subscriber::create(g, "/cam", bus::TypeId{}, so);
  bag::PlayerOptions po;
  po.path = path;
  po.graph = g;
  po.realtime_priority = rt_priority;
  po.spin_before = std::chrono::microseconds(spin_us);
  auto player = bag::Player::create(po);
  if (!sub || !player) return;
  std::vector<std::int64_t> at;
  // Per message: its publish() wall time (the bus's stamp) and the wall time it was taken,
  // to split the subscriber's figure into the player's timing and the delivery.
  std::vector<std::int64_t> pub_wall, got_wall;
  pub_wall.reserve(std::size_t(n));
  got_wall.reserve(std::size_t(n));
  const auto seen = [&](const bus::Sample& s) {
    at.push_back(steady_now_ns());
    got_wall.push_back(wall_now_ns());
    pub_wall.push_back(s.publish_ns());
  };
  int woke_late = 0;  // poll_near: the message was there already when the poll began
  const std::int64_t period_ns = 33'333'333;
  if (kind == SubKind::kPollNear) sub_rt = true;
  bool sub_rt_ok = false;
  std::thread t([&] {
    if (sub_rt && rt_priority > 0) {
      // poll_near one below the player: where both land on one CPU, the player's spin and
      // publish go first (an equal FIFO priority would let the poll hold the player off).
      sched_param sp{};
      sp.sched_priority = kind == SubKind::kPollNear ? std::max(1, rt_priority - 1) : rt_priority;
      sub_rt_ok = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    }
    if (kind == SubKind::kPollNear) {
      prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
      // The first message (after the player's start-up) wakes it from wait(); from then on
      // each is awaited by polling from kNearGuardNs before it is due.
      auto w = sub->wait(std::chrono::seconds(5));
      if (!w || !*w) return;
      while (auto s = sub->take()) {
        if (!*s) break;
        seen(**s);
      }
      while (!at.empty() && int(at.size()) < n) {
        const std::int64_t wake = at.back() + period_ns - kNearGuardNs;
        const timespec ts{time_t(wake / 1'000'000'000), long(wake % 1'000'000'000)};
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
        }
        bool first_try = true, got = false;
        const std::int64_t give_up = wake + 2'000'000'000;
        while (!got && steady_now_ns() < give_up) {
          auto s = sub->take();
          if (s && *s) {
            seen(**s);
            woke_late += first_try;
            got = true;
          }
          first_try = false;
        }
        if (!got) return;
      }
      return;
    }
    if (kind == SubKind::kPoll) {
      std::int64_t give_up = steady_now_ns() + 5'000'000'000;  // first message: start-up
      while (int(at.size()) < n && steady_now_ns() < give_up) {
        auto s = sub->take();
        if (s && *s) {
          seen(**s);
          give_up = at.back() + 2'000'000'000;
        }
      }
      return;
    }
    while (int(at.size()) < n) {
      auto w = sub->wait(std::chrono::seconds(2));
      if (!w || !*w) break;
      while (auto s = sub->take()) {
        if (!*s) break;
        seen(**s);
      }
    }
  });
  timespec c0{}, c1{};
  const double steal0 = steal_ms();
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
  auto rep = player->run();
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
  const double steal1 = steal_ms();
  const double cpu_s = double(c1.tv_sec - c0.tv_sec) + double(c1.tv_nsec - c0.tv_nsec) * 1e-9;
  t.join();
  // err: the subscriber's figure; pub_err: the same on the bus's publish() stamps (the
  // player's timing alone); delivery: publish() to taken.
  std::vector<double> err_us, pub_err_us, delivery_us;
  for (std::size_t i = 1; i < at.size(); ++i) {
    err_us.push_back(std::fabs(double(at[i] - at[i - 1]) - 33'333'333.0) * 1e-3);
    pub_err_us.push_back(std::fabs(double(pub_wall[i] - pub_wall[i - 1]) - 33'333'333.0) * 1e-3);
  }
  for (std::size_t i = 0; i < at.size(); ++i)
    delivery_us.push_back(double(got_wall[i] - pub_wall[i]) * 1e-3);
  const std::string split =
      ",\"publish_p99_us\":" + fmt1(pct(pub_err_us, 0.99)) +
      ",\"delivery_p50_us\":" + fmt1(pct(delivery_us, 0.5)) +
      ",\"delivery_p99_us\":" + fmt1(pct(delivery_us, 0.99)) +
      ",\"steal_ms\":" + fmt1(steal0 >= 0 && steal1 >= 0 ? steal1 - steal0 : -1.0);
  std::printf(
      "{\"bench\":\"bag_replay_jitter\",\"rate_hz\":30,\"realtime_priority\":%d,"
      "\"realtime\":%s,\"subscriber_realtime\":%s,\"subscriber\":\"%s\",\"spin_before_us\":%d,"
      "\"messages\":%zu,\"p50_"
      "us\":%.1f,\"p99_us\":%.1f,\"max_us\":%.1f,"
      "\"publish_lateness_p50_us\":%.1f,\"publish_lateness_p99_us\":%.1f,\"player_cpu_pct\":%.1f%s%s}"
      "\n",
      rt_priority, rep && rep->realtime ? "true" : "false", sub_rt_ok ? "true" : "false",
      sub_kind_name(kind), spin_us, at.size(), pct(err_us, 0.5), pct(err_us, 0.99),
      err_us.empty() ? 0.0 : *std::max_element(err_us.begin(), err_us.end()),
      rep ? rep->lateness_p50_us : -1.0, rep ? rep->lateness_p99_us : -1.0,
      rep && rep->wall_s > 0 ? 100.0 * cpu_s / rep->wall_s : 0.0, split.c_str(),
      kind == SubKind::kPollNear
          ? (",\"subscriber_woke_late\":" + std::to_string(woke_late)).c_str()
          : "");
  std::fflush(stdout);
  fs::remove(path);
}

struct Child {
  pid_t pid = -1;
  Child(const std::vector<std::string>& argv, const std::vector<std::string>& extra) {
    std::vector<std::string> env;
    for (char** e = environ; *e; ++e) env.emplace_back(*e);
    env.insert(env.end(), extra.begin(), extra.end());
    std::vector<char*> a, en;
    for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    for (const auto& s : env) en.push_back(const_cast<char*>(s.c_str()));
    en.push_back(nullptr);
    if (posix_spawn(&pid, a[0], nullptr, nullptr, a.data(), en.data()) != 0) pid = -1;
  }
  ~Child() {
    if (pid > 0) {
      ::kill(pid, SIGTERM);
      waitpid(pid, nullptr, 0);
    }
  }
};

std::uint32_t subscribers(const bus::Graph& g, const std::string& topic) {
  auto l = bus::list_topics(g);
  if (!l) return 0;
  for (const auto& t : *l) {
    if (t.topic == topic) return t.subscribers;
  }
  return 0;
}

void lockstep(const std::string& dir, int n) {
  const std::string relay = std::string(ARGRAPH_BIN_DIR) + "/relay";
  if (::access(relay.c_str(), X_OK) != 0) {
    std::printf("{\"bench\":\"bag_lockstep\",\"skipped\":\"no %s\"}\n", relay.c_str());
    return;
  }
  const std::string in = dir + "/bench_bag_lockstep_in.mcap";
  write_clock_file(in, "/in", n, 1'000'000);
  std::vector<std::vector<std::vector<std::uint8_t>>> outs;
  std::vector<double> rates;
  for (int run = 0; run < 3; ++run) {
    const bus::Graph g{"benchbagls" + std::to_string(run) + "_" + std::to_string(::getpid())};
    const std::vector<std::string> env = {"ARGRAPH_LOCKSTEP=1", "ARGRAPH_GRAPH=" + g.name};
    Child r1({relay, "--name", "relay1", "--remap", "in:=/in", "--remap", "out:=/a"}, env);
    Child r2({relay, "--name", "relay2", "--remap", "in:=/a", "--remap", "out:=/b"}, env);
    Child r3({relay, "--name", "relay3", "--remap", "in:=/b", "--remap", "out:=/c"}, env);
    bag::RecorderOptions ro;
    ro.output_path = dir + "/bench_bag_lockstep_out" + std::to_string(run) + ".mcap";
    ro.topics = {"/c"};
    ro.graph = g;
    ro.lockstep = true;
    auto rec = bag::Recorder::create(ro);
    if (!rec) return;
    std::atomic<bool> stop{false};
    std::thread t([&] { (void)rec->run(&stop); });
    for (int i = 0; i < 4000; ++i) {
      if (subscribers(g, "/in") && subscribers(g, "/a") && subscribers(g, "/b") &&
          subscribers(g, "/c"))
        break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    bag::PlayerOptions po;
    po.path = in;
    po.graph = g;
    po.lockstep = true;
    auto player = bag::Player::create(po);
    if (player) {
      auto rep = player->run();
      if (rep)
        rates.push_back(double(rep->messages) / rep->wall_s);
      else
        std::fprintf(stderr, "bench_bag: lockstep: %s\n", rep.error().message.c_str());
    }
    stop = true;
    t.join();
    std::vector<std::vector<std::uint8_t>> o;
    if (auto ix = bag::IndexedReader::open(ro.output_path)) {
      (void)ix->read_messages({}, [&](const bag::mcap::Channel&, const bag::mcap::Message& m) {
        o.push_back(m.data);
        return true;
      });
    }
    outs.push_back(std::move(o));
    fs::remove(ro.output_path);
    (void)bus::clean_dead_segments(g);
  }
  const bool identical = outs.size() == 3 && outs[0] == outs[1] && outs[0] == outs[2];
  std::printf(
      "{\"bench\":\"bag_lockstep\",\"graph\":\"player->relay->relay->relay->recorder\","
      "\"messages\":%d,\"outputs\":%zu,\"msgs_per_s\":%.1f,\"identical_3_replays\":%s}\n",
      n, outs.empty() ? 0 : outs[0].size(), rates.empty() ? 0.0 : pct(rates, 0.5),
      identical ? "true" : "false");
  std::fflush(stdout);
  fs::remove(in);
}

}  // namespace

int main(int argc, char** argv) {
  std::string dir = "/tmp";
  int frames = 300;
  // 30 s at 30 Hz: a p99 over 900 inter-arrivals is the 1 % tail, not one hiccup (with 150,
  // a single late wake-up gives the two largest errors, late then early).
  int jitter_messages = 900;
  bool quick = false;
  std::string only = "record,bus,crc,jitter,lockstep";
  std::string sub_kinds = "wait,poll,poll_near";
  std::string targets =
      "direct,disk,page_cache";  // record rows: where a write counts as done  // jitter rows:
                                 // sleeping and/or busy-polling subscriber
  std::string codecs = "none,lz4,zstd", levels;  // record rows kept (levels: all when empty)
  std::vector<int> spins = {1000,
                            200};  // jitter rows: spin_before, us (the first: also the extra rows)
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--dir" && i + 1 < argc)
      dir = argv[++i];
    else if (a == "--frames" && i + 1 < argc)
      frames = std::atoi(argv[++i]);
    else if (a == "--jitter-messages" && i + 1 < argc)
      jitter_messages = std::max(10, std::atoi(argv[++i]));
    else if (a == "--quick")
      quick = true;
    else if (a == "--only" && i + 1 < argc)
      only = argv[++i];
    else if (a == "--targets" && i + 1 < argc)
      targets = argv[++i];
    else if (a == "--codecs" && i + 1 < argc)
      codecs = argv[++i];
    else if (a == "--levels" && i + 1 < argc)
      levels = argv[++i];
    else if (a == "--subscribers" && i + 1 < argc)
      sub_kinds = argv[++i];
    else if (a == "--writer-threads" && i + 1 < argc)
      g_writer_threads = std::atoi(argv[++i]);
    else if (a == "--writeback-mib" && i + 1 < argc)
      g_writeback_bytes = std::uint64_t(std::atoll(argv[++i])) << 20;
    else if (a == "--spin-us" && i + 1 < argc) {
      spins.clear();
      std::string list = argv[++i];
      for (std::size_t at = 0; at <= list.size();) {
        const std::size_t comma = std::min(list.find(',', at), list.size());
        spins.push_back(std::atoi(list.substr(at, comma - at).c_str()));
        at = comma + 1;
      }
    } else {
      std::fprintf(stderr, "bench_bag: unknown argument '%s' (see the header of bench_bag.cpp)\n",
                   a.c_str());
      return 2;
    }
  }
  auto want = [&](const char* part) {
    return ("," + only + ",").find(std::string(",") + part + ",") != std::string::npos;
  };
  auto in_list = [](const std::string& list, const std::string& item) {
    return ("," + list + ",").find("," + item + ",") != std::string::npos;
  };
  auto want_codec = [&](bag::Compression c) {
    return in_list(codecs, c == bag::Compression::kNone  ? "none"
                           : c == bag::Compression::kLz4 ? "lz4"
                                                         : "zstd");
  };
  auto want_sub = [&](const char* kind) {
    return ("," + sub_kinds + ",").find(std::string(",") + kind + ",") != std::string::npos;
  };
  if (quick) frames = std::min(frames, 60);
  std::vector<std::vector<std::uint8_t>> frame_pool =
      video_frames("/usr/share/doc/opencv-doc/examples/data/vtest.avi", 16);
  if (frame_pool.size() == 16) {
    g_frames_from = "vtest.avi";
  } else {
    frame_pool.clear();
    for (int i = 0; i < 8; ++i) frame_pool.push_back(make_frame(i));
  }
  const SharedFrames shared_pool =
      std::make_shared<const std::vector<std::vector<std::uint8_t>>>(std::move(frame_pool));
  const std::vector<std::vector<std::uint8_t>>& pool = *shared_pool;
  const AlignedFrames aligned(pool);
  g_aligned = &aligned;
  const std::string path = dir + "/bench_bag.mcap";
  const std::string raw_path = dir + "/bench_bag.raw";
  (void)raw_write_mb_s(raw_path, pool, frames / 4);  // warm up the page cache and allocator
  // Record rows: "target":"disk" (the figure) counts a write as done when the data
  // is on the disk (fdatasync; MCAP with the recorder's streaming write-back), next to the
  // disk's raw speed; "page_cache" rows count it done at close, next to write(2) into the
  // page cache (memory bandwidth, not the disk).
  struct Row {
    Target target;
    bag::Compression c;
    bool thread;
    int level;
    bool lent = false;  // write_message_lent (frames not copied into the chunk)
    double min_saving = bag::WriterOptions{}.lz4_min_saving;  // lz4's early abort
  };
  std::vector<Row> rows;
  // On the disk with O_DIRECT chunk writes (WriterOptions::direct_io, the recorder's), with
  // the writer threads: each codec at its default (level 0; lz4: -8, acceleration 9), the
  // frames copied and lent; and lz4 lent at levels 1 (acceleration 1), -4 (5), -16 (17) and
  // -32 (33).
  for (auto c : {bag::Compression::kNone, bag::Compression::kLz4, bag::Compression::kZstd}) {
    rows.push_back({Target::kDiskDirect, c, true, 0});
    rows.push_back({Target::kDiskDirect, c, true, 0, true});
  }
  // lz4 without the early abort (every slice compressed), lent.
  rows.push_back({Target::kDiskDirect, bag::Compression::kLz4, true, 0, true, 0.0});
  for (int level : {1, -4, -16, -32}) {
    rows.push_back({Target::kDiskDirect, bag::Compression::kLz4, true, level, true});
  }
  for (auto t : {Target::kDisk, Target::kPageCache}) {
    for (bool thread : {true, false}) {
      for (auto c : {bag::Compression::kNone, bag::Compression::kLz4, bag::Compression::kZstd}) {
        rows.push_back({t, c, thread, 0});
      }
    }
    rows.push_back({t, bag::Compression::kLz4, false, 1});  // lz4 acceleration 1
  }
  for (const Row& row : rows) {
    if (!want("record")) break;
    const char* target_name = row.target == Target::kDiskDirect ? "direct"
                              : row.target == Target::kDisk     ? "disk"
                                                                : "page_cache";
    if (("," + targets + ",").find(std::string(",") + target_name + ",") == std::string::npos)
      continue;
    if (!want_codec(row.c) || (!levels.empty() && !in_list(levels, std::to_string(row.level))))
      continue;
    // Best of 3, raw and MCAP interleaved: the machine is shared, so single runs are noisy.
    double raw = 0;
    RecordResult r;
    for (int rep = 0; rep < 3; ++rep) {
      raw = std::max(raw, row.target == Target::kPageCache ? raw_write_mb_s(raw_path, pool, frames)
                                                           : raw_disk_mb_s(raw_path, pool, frames));
      const RecordResult x = mcap_write(path, shared_pool, frames, row.c, row.thread, row.level,
                                        row.target, row.lent, row.min_saving);
      if (x.mb_s > r.mb_s) r = x;
    }
    const char* name = row.c == bag::Compression::kNone  ? "none"
                       : row.c == bag::Compression::kLz4 ? "lz4"
                                                         : "zstd";
    std::printf(
        "{\"bench\":\"bag_record\",\"target\":\"%s\",\"direct_io\":%s,\"compression\":\"%s\","
        "\"level\":%d,\"lz4_min_saving\":%.3f,\"message_data\":\"%s\","
        "\"writer_thread\":%s,\"writer_threads\":%d,\"frames_from\":\"%s\","
        "\"frame_bytes\":%zu,\"frames\":%d,\"mb_per_s\":%.1f,\"raw_mb_per_s\":%.1f,"
        "\"of_raw\":%.2f,\"ratio\":%.2f,\"skipped_of_chunks\":%.2f,\"mb_per_cpu_s\":%.1f,"
        "\"best_of\":3}\n",
        row.target == Target::kPageCache ? "page_cache" : "disk",
        row.target == Target::kDiskDirect ? "true" : "false", name, row.level,
        row.c == bag::Compression::kLz4 ? row.min_saving : 0.0, row.lent ? "lent" : "copied",
        row.thread ? "true" : "false",
        row.thread ? bag::effective_writer_threads(g_writer_threads) : 0, g_frames_from,
        kFrameBytes, frames, r.mb_s, raw, raw > 0 ? r.mb_s / raw : 0, r.ratio, r.skipped,
        r.mb_per_cpu_s);
    std::fflush(stdout);
  }
  if (want("record")) {
    // What the codec alone reaches on these cores, next to the disk's raw speed in this run:
    // "ceiling_of_raw" bounds what a compressed "of_raw" above can be on this machine.
    const int threads = bag::effective_writer_threads(g_writer_threads);
    for (auto c : {bag::Compression::kLz4, bag::Compression::kZstd}) {
      if (!want_codec(c)) continue;
      for (int t : {1, threads}) {
        double best = 0, raw = 0;
        for (int rep = 0; rep < 3; ++rep) {
          raw = std::max(raw, raw_disk_mb_s(raw_path, pool, frames));
          best = std::max(best, codec_ceiling_mb_s(pool, frames, c, t));
        }
        std::printf(
            "{\"bench\":\"bag_codec_ceiling\",\"compression\":\"%s\",\"level\":%d,\"threads\":%d,"
            "\"frames_from\":\"%s\",\"frames\":%d,\"mb_per_s\":%.1f,\"raw_mb_per_s\":%.1f,"
            "\"ceiling_of_raw\":%.2f,\"best_of\":3}\n",
            c == bag::Compression::kLz4 ? "lz4" : "zstd", bag::effective_compression_level(c, 0), t,
            g_frames_from, frames, best, raw, raw > 0 ? best / raw : 0);
        std::fflush(stdout);
        if (t == threads) break;
      }
    }
  }
  if (want("bus")) {
    // The recorder's default (frames lent in their bus slots) and copying every frame, best
    // of 3 interleaved runs each, with the disk's raw speed measured before each run.
    // mb_per_cpu_s: the whole process (publisher copying into the slots, recorder, writer).
    struct Best {
      double mb = 0, raw = 0, cpu = 0;
      std::uint64_t dropped = 0, lent = 0;
    } best[2];
    for (int rep = 0; rep < 3; ++rep) {
      for (int k = 0; k < 2; ++k) {
        Best x;
        x.raw = raw_disk_mb_s(raw_path, pool, frames);
        x.mb = record_over_bus(path, pool, frames, k == 0, &x.dropped, &x.lent, &x.cpu);
        best[k].raw = std::max(best[k].raw, x.raw);
        best[k].dropped += x.dropped;  // every run's drops count
        if (x.mb > best[k].mb) {
          best[k].mb = x.mb;
          best[k].cpu = x.cpu;
          best[k].lent = x.lent;
        }
      }
    }
    for (int k = 0; k < 2; ++k) {
      const bool lend = k == 0;
      const double mb = best[k].mb, raw = best[k].raw;
      const std::uint64_t dropped = best[k].dropped, lent = best[k].lent;
      std::printf(
          "{\"bench\":\"bag_record_bus\",\"target\":\"disk\",\"compression\":\"lz4\","
          "\"lend_samples\":%s,\"frames_from\":\"%s\",\"frame_bytes\":%zu,\"frames\":%d,"
          "\"mb_per_s\":%.1f,\"raw_mb_per_s\":%.1f,\"of_raw\":%.2f,\"mb_per_cpu_s\":%.1f,"
          "\"lent\":%llu,\"dropped\":%llu,\"best_of\":3}\n",
          lend ? "true" : "false", g_frames_from, kFrameBytes, frames, mb, raw,
          raw > 0 ? mb / raw : 0, best[k].cpu, static_cast<unsigned long long>(lent),
          static_cast<unsigned long long>(dropped));
      std::fflush(stdout);
    }
  }
  if (want("crc")) crc_rows(pool);
  if (want("jitter")) {
    // The timer floor; the player's defaults (SCHED_FIFO where permitted) for each spin
    // (200 us is the default); normal scheduling; both player and subscriber SCHED_FIFO.
    const int n = quick ? 60 : jitter_messages, rt = bag::PlayerOptions{}.realtime_priority;
    timer_floor(n, 0);
    timer_floor(n, rt);
    const bool wait_rows = want_sub("wait");
    for (int spin : spins) {
      for (SubKind k : {SubKind::kWait, SubKind::kPoll, SubKind::kPollNear}) {
        if (want_sub(sub_kind_name(k))) replay_jitter(dir, n, rt, spin, false, k);
      }
    }
    if (wait_rows) {
      replay_jitter(dir, n, 0, spins.front(), false);
      replay_jitter(dir, n, rt, spins.front(), true);
    }
  }
  if (want("lockstep")) lockstep(dir, quick ? 100 : 300);
  return 0;
}

// Recording and replay over the real bus: the Recorder and Player cores in-process, the
// `argraph bag` CLI as a process (SIGINT closes cleanly, SIGKILL leaves a recoverable file),
// and lockstep replay through a 3-process graph of relay nodes (nodes/relay).
#include <gtest/gtest.h>
#include <linux/capability.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>

#include <flatbuffers/flatbuffers.h>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/player.h>
#include <argraph/bag/recorder.h>
#include <argraph/bus/bus.h>
#include <argraph/bus/typed.h>
#include <argraph/core/time.h>
#include <argraph/msgs/Clock_generated.h>

#include "../../unit/bag/bag_test_util.h"

extern char** environ;

using namespace argraph;
using namespace std::chrono_literals;
using bagtest::TempDir;

namespace {

// A graph name of our own, so that parallel tests and other people's graphs never meet.
bus::Graph test_graph(const std::string& tag) {
  return bus::Graph{"bagtest_" + tag + "_" + std::to_string(::getpid())};
}

std::vector<std::byte> clock_msg(std::uint64_t stamp, std::size_t pad = 0) {
  flatbuffers::FlatBufferBuilder fbb(64 + pad);
  fbb.Finish(argraph::CreateClock(fbb, stamp));
  std::vector<std::byte> out(
      reinterpret_cast<const std::byte*>(fbb.GetBufferPointer()),
      reinterpret_cast<const std::byte*>(fbb.GetBufferPointer()) + fbb.GetSize());
  out.resize(out.size() + pad, std::byte{0});  // trailing bytes are ignored by readers
  return out;
}

bool wait_until(const std::function<bool()>& ok, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (ok()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return ok();
}

std::uint32_t subscribers(const bus::Graph& g, const std::string& topic) {
  auto l = bus::list_topics(g);
  if (!l) return 0;
  for (const auto& t : *l) {
    if (t.topic == topic) return t.subscribers;
  }
  return 0;
}

struct Child {
  pid_t pid = -1;
  Child(const std::vector<std::string>& argv, const std::vector<std::string>& extra_env) {
    std::vector<std::string> env;
    for (char** e = environ; *e; ++e) env.emplace_back(*e);
    for (const auto& e : extra_env) env.push_back(e);
    std::vector<char*> a, en;
    for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    for (const auto& s : env) en.push_back(const_cast<char*>(s.c_str()));
    en.push_back(nullptr);
    if (posix_spawn(&pid, a[0], nullptr, nullptr, a.data(), en.data()) != 0) pid = -1;
  }
  int wait_exit() {
    int st = 0;
    if (pid <= 0 || waitpid(pid, &st, 0) != pid) return -1;
    pid = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  void signal(int sig) {
    if (pid > 0) ::kill(pid, sig);
  }
  ~Child() {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
    }
  }
};

std::string bin(const std::string& name) { return std::string(ARGRAPH_BIN_DIR) + "/" + name; }

// Writes a file with `n` Clock messages on `topic` every `period_ns`, log times from t0.
void write_clock_file(const std::string& path, const std::string& topic, int n,
                      std::uint64_t period_ns, std::uint64_t t0 = 1'000'000'000'000ull) {
  auto w = bag::McapWriter::open(path);
  ASSERT_TRUE(w);
  const auto& ti = msgs::type_info<argraph::Clock>();
  auto sid = w->add_schema(ti.name, "flatbuffer", ti.bfbs);
  char hash[24];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(ti.schema_hash));
  auto c = w->add_channel(topic, "flatbuffer", *sid,
                          {{"type", std::string(ti.name)},
                           {"schema_hash", hash},
                           {"slot_bytes", "4096"},
                           {"slots", "64"}});
  ASSERT_TRUE(c);
  for (int i = 0; i < n; ++i) {
    const std::uint64_t t = t0 + std::uint64_t(i) * period_ns;
    auto m = clock_msg(t);
    ASSERT_TRUE(w->write_message(
        *c, std::uint32_t(i + 1), t, t - 5,
        std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(m.data()), m.size())));
  }
  ASSERT_TRUE(w->close());
}

std::vector<bag::mcap::Message> messages_of(const std::string& path, const std::string& topic) {
  std::vector<bag::mcap::Message> out;
  auto r = bag::IndexedReader::open(path);
  EXPECT_TRUE(r) << r.error().message;
  if (!r) return out;
  bag::MessageFilter f;
  f.topics = {topic};
  EXPECT_TRUE(r->read_messages(f, [&](const bag::mcap::Channel&, const bag::mcap::Message& m) {
    out.push_back(m);
    return true;
  }));
  return out;
}

}  // namespace

TEST(Recorder, RecordsEveryMessageOfReliableTopicsWithSchemaAndQosMetadata) {
  TempDir dir;
  const auto g = test_graph("rec");
  bag::RecorderOptions ro;
  ro.output_path = dir.file("rec.mcap");
  ro.topics = {"/ticks"};
  ro.graph = g;
  ro.writer.chunk_size_bytes = 2000;
  auto rec = bag::Recorder::create(ro);
  ASSERT_TRUE(rec) << rec.error().message;
  std::atomic<bool> stop{false};
  std::thread t([&] { (void)rec->run(&stop); });
  auto pub = bus::Publisher::create(g, "/ticks", bus::type_id<argraph::Clock>());
  ASSERT_TRUE(pub) << pub.error().message;
  ASSERT_TRUE(wait_until([&] { return pub->reliable_subscriber_count() >= 1; }, 5000ms));
  for (int i = 0; i < 500; ++i) {
    auto m = clock_msg(std::uint64_t(i));
    ASSERT_TRUE(pub->publish_copy(m, 1000 + i));
  }
  ASSERT_TRUE(wait_until([&] { return rec->stats().messages >= 500; }, 10000ms));
  stop = true;
  t.join();
  const auto st = rec->stats();
  EXPECT_EQ(st.messages, 500u);
  EXPECT_EQ(st.dropped, 0u);
  auto ix = bag::IndexedReader::open(ro.output_path);
  ASSERT_TRUE(ix) << ix.error().message;
  ASSERT_EQ(ix->summary().channels.size(), 1u);
  const auto& ch = ix->summary().channels.begin()->second;
  EXPECT_EQ(ch.topic, "/ticks");
  EXPECT_EQ(ch.message_encoding, "flatbuffer");
  bool type_ok = false, qos_ok = false;
  for (const auto& [k, v] : ch.metadata) {
    type_ok |= k == "type" && v == "argraph.Clock";
    qos_ok |= k == "qos" && v == "reliable";
  }
  EXPECT_TRUE(type_ok && qos_ok);
  ASSERT_EQ(ix->summary().schemas.count(ch.schema_id), 1u);
  const auto& schema = ix->summary().schemas.at(ch.schema_id);
  EXPECT_EQ(schema.encoding, "flatbuffer");
  const auto& ti = msgs::type_info<argraph::Clock>();
  EXPECT_TRUE(std::equal(schema.data.begin(), schema.data.end(), ti.bfbs.begin(), ti.bfbs.end()));
  const auto msgs = messages_of(ro.output_path, "/ticks");
  ASSERT_EQ(msgs.size(), 500u);
  for (int i = 0; i < 500; ++i) {
    EXPECT_EQ(msgs[i].sequence, std::uint32_t(i + 1));
    EXPECT_EQ(msgs[i].publish_time_ns, std::uint64_t(1000 + i));   // capture stamp
    EXPECT_GT(msgs[i].log_time_ns, 1'600'000'000'000'000'000ull);  // receive wall time
    auto want = clock_msg(std::uint64_t(i));
    EXPECT_EQ(msgs[i].data.size(), want.size());
  }
}

// A topic found by discovery while its publisher keeps publishing: listing the topics and
// subscribing are two steps, and what is published between them is recorded too (from the
// ring), so the recording of it has no gap and nothing counts as dropped. (It once started
// after the messages of that window: lost, and in lockstep never acked.)
TEST(Recorder, TopicDiscoveredWhilePublishingIsRecordedWithoutAGap) {
  TempDir dir;
  const auto g = test_graph("recdisc");
  bus::TopicOptions to;
  to.slot_bytes = 4096;
  to.slots = 256;
  auto pub = bus::Publisher::create(g, "/fast", bus::type_id<argraph::Clock>(), to);
  ASSERT_TRUE(pub) << pub.error().message;
  std::atomic<bool> done{false};
  std::atomic<int> published{0};
  std::thread writer([&] {
    for (int i = 0; i < 4000; ++i) {
      auto m = clock_msg(std::uint64_t(i));
      if (!pub->publish_copy(m, i)) break;
      ++published;
      const auto until = std::chrono::steady_clock::now() + 50us;
      while (std::chrono::steady_clock::now() < until) {
      }
    }
    done = true;
  });
  ASSERT_TRUE(wait_until([&] { return published.load() >= 200; }, 5000ms));
  bag::RecorderOptions ro;
  ro.output_path = dir.file("disc.mcap");
  ro.all = true;
  ro.graph = g;
  ro.discovery_period = 1ms;
  auto rec = bag::Recorder::create(ro);
  ASSERT_TRUE(rec) << rec.error().message;
  std::atomic<bool> stop{false};
  std::thread t([&] { (void)rec->run(&stop); });
  writer.join();
  EXPECT_EQ(published.load(), 4000);
  ASSERT_TRUE(wait_until([&] { return rec->stats().messages > 0; }, 5000ms));
  std::this_thread::sleep_for(200ms);  // the rest drained
  stop = true;
  t.join();
  EXPECT_EQ(rec->stats().dropped, 0u);
  const auto msgs = messages_of(ro.output_path, "/fast");
  ASSERT_FALSE(msgs.empty());
  EXPECT_EQ(msgs.back().sequence, 4000u);
  for (std::size_t i = 1; i < msgs.size(); ++i)
    ASSERT_EQ(msgs[i].sequence, msgs[i - 1].sequence + 1) << "gap after " << msgs[i - 1].sequence;
}

// Camera-sized messages are lent to the writer in their bus slots (no copy into the chunk)
// while at most half of the topic's slots are held, so the reliable publisher never runs out
// of slots; the file holds every message byte for byte, as when every message is copied.
TEST(Recorder, LargeMessagesAreLentFromTheirSlotsAndRecordedByteForByte) {
  constexpr int kFrames = 120;
  constexpr std::size_t kBytes = 200000;
  // A ramp that lz4 compresses, or (noisy) bytes it cannot shrink, which lz4's early abort
  // stores in raw blocks.
  auto frame = [](int i, bool noisy) {
    std::vector<std::byte> f(kBytes);
    std::uint32_t x = 2463534242u + std::uint32_t(i);
    for (std::size_t k = 0; k < f.size(); ++k) {
      x ^= x << 13;
      x ^= x >> 17;
      x ^= x << 5;
      f[k] = noisy ? std::byte(x >> 24) : std::byte((k / 3 + std::size_t(i) * 7) & 0xff);
    }
    return f;
  };
  for (auto [lend, noisy] : {std::pair{true, false}, {false, false}, {true, true}}) {
    TempDir dir;
    const auto g = test_graph(noisy ? "recnoise" : lend ? "reclend" : "reccopy");
    bus::TopicOptions to;
    to.slot_bytes = 256 * 1024;
    to.slots = 8;
    auto pub = bus::Publisher::create(g, "/camera", bus::TypeId{}, to);
    ASSERT_TRUE(pub) << pub.error().message;
    bag::RecorderOptions ro;
    ro.output_path = dir.file("cam.mcap");
    ro.topics = {"/camera"};
    ro.graph = g;
    ro.lend_samples = lend;
    ro.writer.chunk_size_bytes = 1u << 20;
    auto rec = bag::Recorder::create(ro);
    ASSERT_TRUE(rec) << rec.error().message;
    std::atomic<bool> stop{false};
    std::thread t([&] { (void)rec->run(&stop); });
    ASSERT_TRUE(wait_until([&] { return pub->reliable_subscriber_count() >= 1; }, 5000ms));
    for (int i = 0; i < kFrames; ++i) {
      auto r = pub->publish_copy(frame(i, noisy), 1000 + i);
      ASSERT_TRUE(r) << "frame " << i << ": " << r.error().message;
    }
    ASSERT_TRUE(wait_until([&] { return rec->stats().messages >= kFrames; }, 10000ms));
    stop = true;
    t.join();
    const auto st = rec->stats();
    EXPECT_EQ(st.messages, std::uint64_t(kFrames));
    EXPECT_EQ(st.dropped, 0u);
    if (lend) {
      EXPECT_GT(st.lent, 0u) << "no message was lent";
    } else {
      EXPECT_EQ(st.lent, 0u);
    }
    // 1 MiB chunks: each tries its first slices, then stores 2 MiB raw, i.e. the rest.
    if (noisy) {
      EXPECT_GT(double(st.writer.lz4_skipped_bytes),
                0.5 * double(st.writer.uncompressed_chunk_bytes));
    } else {
      EXPECT_EQ(st.writer.lz4_skipped_bytes, 0u);
    }
    const auto msgs = messages_of(ro.output_path, "/camera");
    ASSERT_EQ(msgs.size(), std::size_t(kFrames));
    for (int i = 0; i < kFrames; ++i) {
      const auto want = frame(i, noisy);
      ASSERT_EQ(msgs[i].data.size(), want.size());
      ASSERT_EQ(std::memcmp(msgs[i].data.data(), want.data(), want.size()), 0) << "frame " << i;
    }
  }
}

TEST(BagCli, RecordAllPicksUpNewTopicsAndClosesCleanlyOnSigint) {
  TempDir dir;
  const auto g = test_graph("cli");
  const auto out = dir.file("all.mcap");
  Child rec({bin("argraph"), "bag", "record", "-o", out, "--all", "--graph", g.name, "-q"}, {});
  ASSERT_GT(rec.pid, 0);
  auto x = bus::Publisher::create(g, "/x", bus::type_id<argraph::Clock>());
  ASSERT_TRUE(x);
  ASSERT_TRUE(wait_until([&] { return x->reliable_subscriber_count() >= 1; }, 10000ms));
  for (int i = 0; i < 50; ++i) ASSERT_TRUE(x->publish_copy(clock_msg(std::uint64_t(i)), i));
  auto y = bus::Publisher::create(g, "/y", bus::type_id<argraph::Clock>());  // appears later
  ASSERT_TRUE(y);
  ASSERT_TRUE(wait_until([&] { return y->reliable_subscriber_count() >= 1; }, 10000ms));
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(y->publish_copy(clock_msg(std::uint64_t(i)), i));
  std::this_thread::sleep_for(200ms);
  rec.signal(SIGINT);
  EXPECT_EQ(rec.wait_exit(), 0);
  auto in = bag::info(out);
  ASSERT_TRUE(in) << in.error().message;
  EXPECT_TRUE(in->has_summary);
  EXPECT_EQ(in->damage, "");
  std::map<std::string, std::uint64_t> counts;
  for (const auto& c : in->channels) counts[c.topic] = c.message_count;
  EXPECT_EQ(counts["/x"], 50u);
  EXPECT_EQ(counts["/y"], 20u);
  // `argraph bag info --json` prints the same.
  const auto [rc, json] = bagtest::run(bin("argraph") + " bag info --json " + out);
  EXPECT_EQ(rc, 0);
  EXPECT_NE(json.find("\"topic\":\"/y\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"type\":\"argraph.Clock\""), std::string::npos) << json;
}

TEST(BagCli, AnLz4MinSavingOutsideItsRangeIsRefusedNamingIt) {
  TempDir dir;
  const auto [rc, text] = bagtest::run(bin("argraph") + " bag record -o " + dir.file("x.mcap") +
                                       " --all --lz4-min-saving 1.5");
  EXPECT_EQ(rc, 2) << text;
  EXPECT_NE(text.find("--lz4-min-saving: Value 1.5 not in range"), std::string::npos) << text;
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.mcap")));
}

TEST(BagCli, SigkilledRecorderLeavesAFileThatRecoverRewritesWithASummary) {
  TempDir dir;
  const auto g = test_graph("kill");
  const auto out = dir.file("killed.mcap");
  Child rec({bin("argraph"), "bag", "record", "-o", out, "/big", "--graph", g.name, "-q",
             "--chunk-size", "20000", "--compression", "none"},
            {});
  auto p = bus::Publisher::create(g, "/big", bus::type_id<argraph::Clock>());
  ASSERT_TRUE(p);
  ASSERT_TRUE(wait_until([&] { return p->reliable_subscriber_count() >= 1; }, 10000ms));
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(p->publish_copy(clock_msg(std::uint64_t(i), 5000), i));
  // Wait until some chunks are on disk, then kill without warning.
  ASSERT_TRUE(wait_until(
      [&] {
        struct stat sb {};
        return ::stat(out.c_str(), &sb) == 0 && sb.st_size > 100000;
      },
      10000ms));
  std::this_thread::sleep_for(100ms);
  rec.signal(SIGKILL);
  rec.wait_exit();
  auto sr = bag::StreamReader::open(out);
  ASSERT_TRUE(sr);
  std::string err;
  const auto records = bagtest::canonical_stream(*sr, &err);
  EXPECT_NE(err.find("before the Footer"), std::string::npos) << err;
  std::size_t n = 0;
  for (const auto& r : records) n += r.rfind("Message|", 0) == 0;
  EXPECT_GE(n, 20u);
  const auto fixed = dir.file("fixed.mcap");
  const auto [rc, text] = bagtest::run(bin("argraph") + " bag recover " + out + " " + fixed);
  EXPECT_EQ(rc, 0) << text;
  EXPECT_NE(text.find("recovered " + std::to_string(n) + " messages"), std::string::npos) << text;
  auto in = bag::info(fixed);
  ASSERT_TRUE(in);
  EXPECT_TRUE(in->has_summary);
  EXPECT_EQ(in->message_count, n);
  p = bus::Publisher();  // close ours, then remove what the killed recorder left
  (void)bus::clean_dead_segments(g);
}

TEST(Player, RepublishesWithRecordedTimingRemapsAndClock) {
  TempDir dir;
  const auto g = test_graph("play");
  const auto file = dir.file("t.mcap");
  write_clock_file(file, "/cam", 20, 33'333'333);  // 30 Hz
  auto sub = bus::Subscriber::create(g, "/cam2", bus::TypeId{}, {bus::Reliability::kReliable});
  auto clk = bus::Subscriber::create(g, "/clock", bus::TypeId{}, {bus::Reliability::kReliable});
  ASSERT_TRUE(sub && clk);
  bag::PlayerOptions po;
  po.path = file;
  po.graph = g;
  po.clock = true;
  po.remaps = {{"/cam", "/cam2"}};
  auto player = bag::Player::create(po);
  ASSERT_TRUE(player) << player.error().message;
  std::vector<std::int64_t> arrivals;
  std::vector<std::uint64_t> stamps, clocks;
  std::atomic<bool> done{false};
  std::thread t([&] {
    while (!done || arrivals.size() < 20) {
      auto w = sub->wait(100ms);
      if (!w || !*w) {
        if (done) break;
        continue;
      }
      while (auto s = sub->take()) {
        if (!*s) break;
        arrivals.push_back(steady_now_ns());
        stamps.push_back(std::uint64_t((*s)->stamp_ns()));
      }
    }
  });
  auto rep = player->run();
  done = true;
  t.join();
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->messages, 20u);
  ASSERT_EQ(arrivals.size(), 20u);
  // Capture stamps are the recorded publish times.
  for (int i = 0; i < 20; ++i)
    EXPECT_EQ(stamps[i], 1'000'000'000'000ull + std::uint64_t(i) * 33'333'333 - 5);
  // The whole replay takes the recorded 19 periods (loose bound: this machine is shared).
  const double span_ms = double(arrivals.back() - arrivals.front()) * 1e-6;
  EXPECT_GT(span_ms, 19 * 33.3 * 0.9);
  EXPECT_LT(span_ms, 19 * 33.3 * 1.5);
  while (auto s = clk->take()) {
    if (!*s) break;
    const auto* c = flatbuffers::GetRoot<argraph::Clock>((*s)->data().data());
    clocks.push_back(c->stamp_ns());
  }
  ASSERT_EQ(clocks.size(), 20u);
  EXPECT_EQ(clocks[3], 1'000'000'000'000ull + 3 * 33'333'333ull);  // log time
}

TEST(Player, RateStartDurationAndTopicFiltersSelectTheRange) {
  TempDir dir;
  const auto g = test_graph("range");
  const auto file = dir.file("r.mcap");
  write_clock_file(file, "/a", 100, 10'000'000);  // 100 Hz, 1 s
  auto sub = bus::Subscriber::create(g, "/a", bus::TypeId{}, {bus::Reliability::kReliable});
  ASSERT_TRUE(sub);
  bag::PlayerOptions po;
  po.path = file;
  po.graph = g;
  po.rate = 4;
  po.start_s = 0.2;
  po.duration_s = 0.5;
  auto player = bag::Player::create(po);
  ASSERT_TRUE(player);
  auto rep = player->run();
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->messages, 50u);  // log times [0.2 s, 0.7 s)
  EXPECT_LT(rep->wall_s, 0.4);    // 0.5 s of log time at rate 4 = 0.125 s
  std::vector<std::uint64_t> stamps;
  while (auto s = sub->take()) {
    if (!*s) break;
    stamps.push_back(std::uint64_t((*s)->stamp_ns()));
  }
  ASSERT_EQ(stamps.size(), 50u);
  EXPECT_EQ(stamps.front(), 1'000'000'000'000ull + 20 * 10'000'000ull - 5);
  po.topics = {"/nothing"};
  auto none = bag::Player::create(po);
  ASSERT_TRUE(none);
  auto rep2 = none->run();
  ASSERT_TRUE(rep2);
  EXPECT_EQ(rep2->messages, 0u);
}

// A lockstep replay of 3 messages on /in, whose one subscriber never acks.
struct StalledLockstep {
  TempDir dir;
  std::optional<bus::Publisher> owner;
  std::optional<bus::Subscriber> sub;
  bag::PlayerOptions po;
  explicit StalledLockstep(const std::string& graph_stem) {
    po.graph = test_graph(graph_stem);
    po.path = dir.file("l.mcap");
    write_clock_file(po.path, "/in", 3, 1'000'000);
    bus::TopicOptions to;  // the file's options
    to.slot_bytes = 4096;
    to.slots = 64;
    auto p = bus::Publisher::create(po.graph, "/in", bus::type_id<argraph::Clock>(), to);
    EXPECT_TRUE(p) << p.error().message;
    if (p) owner.emplace(std::move(*p));
    auto s = bus::Subscriber::create(po.graph, "/in", bus::TypeId{});
    EXPECT_TRUE(s);
    if (s) sub.emplace(std::move(*s));
    po.lockstep = true;
  }
};

TEST(Player, LockstepTimeoutNamesTheTopicsStillWaiting) {
  StalledLockstep st("lsto");
  ASSERT_TRUE(st.owner && st.sub);
  st.po.lockstep_timeout = 300ms;
  auto player = bag::Player::create(st.po);
  ASSERT_TRUE(player);
  auto rep = player->run();
  ASSERT_FALSE(rep);
  EXPECT_EQ(rep.error().code, bag::Error::kTimeout);
  EXPECT_NE(rep.error().message.find("/in (sequence 1: 0 of 1 subscribers acked)"),
            std::string::npos)
      << rep.error().message;
}

// What arrives on the ack topic that the player cannot use is named in the timeout, so that a
// hang says whether an ack went missing or came malformed.
TEST(Player, LockstepTimeoutCountsMalformedAcks) {
  StalledLockstep st("lstm");
  ASSERT_TRUE(st.owner && st.sub);
  const auto g = st.po.graph;
  st.po.lockstep_timeout = 1500ms;  // the rogue below publishes 100 ms into run()
  auto player = bag::Player::create(st.po);
  ASSERT_TRUE(player) << player.error().message;
  // While the player waits for acks: two messages on /argraph/lockstep that are no
  // LockstepAck (the player subscribes to it when run() starts).
  std::atomic<bool> published{false};
  std::thread rogue_thread([&] {
    std::this_thread::sleep_for(100ms);
    bus::TopicOptions lo;
    lo.slot_bytes = 4096;
    lo.slots = 256;
    auto rogue = bus::Publisher::create(g, "/argraph/lockstep", bus::TypeId{}, lo);
    if (!rogue) return;
    const std::byte junk[7] = {std::byte{1}, std::byte{2}, std::byte{3}, std::byte{4},
                               std::byte{5}, std::byte{6}, std::byte{7}};
    published = rogue->publish_copy(junk, 0) && rogue->publish_copy(junk, 0);
    std::this_thread::sleep_for(200ms);  // the player reads them before the rogue closes
  });
  auto rep = player->run();
  rogue_thread.join();
  ASSERT_TRUE(published);
  ASSERT_FALSE(rep);
  EXPECT_EQ(rep.error().code, bag::Error::kTimeout);
  EXPECT_NE(rep.error().message.find("2 malformed acks skipped"), std::string::npos)
      << rep.error().message;
  EXPECT_EQ(rep.error().message.find("acks lost"), std::string::npos) << rep.error().message;
}

// Player -> /in -> relay1 -> /a -> relay2 (slow) -> /b -> relay3 -> /c -> recorder (acks).
TEST(Lockstep, ThreeProcessGraphGivesIdenticalOutputsOnEveryReplay) {
  if (::access(bin("relay").c_str(), X_OK) != 0) GTEST_SKIP() << "nodes/relay not built";
  TempDir dir;
  const auto file = dir.file("in.mcap");
  write_clock_file(file, "/in", 60, 1'000'000);  // 60 messages 1 ms apart (1 kHz)
  std::vector<std::vector<std::vector<std::uint8_t>>> outputs;
  for (int run = 0; run < 3; ++run) {
    SCOPED_TRACE("replay " + std::to_string(run));
    const auto g = test_graph("ls" + std::to_string(run));
    const std::vector<std::string> env = {"ARGRAPH_LOCKSTEP=1", "ARGRAPH_GRAPH=" + g.name};
    Child r1({bin("relay"), "--name", "relay1", "--remap", "in:=/in", "--remap", "out:=/a"}, env);
    Child r2({bin("relay"), "--name", "relay2", "--remap", "in:=/a", "--remap", "out:=/b",
              "--param", "delay_ms=2"},
             env);
    Child r3({bin("relay"), "--name", "relay3", "--remap", "in:=/b", "--remap", "out:=/c"}, env);
    ASSERT_TRUE(r1.pid > 0 && r2.pid > 0 && r3.pid > 0);
    bag::RecorderOptions ro;
    ro.output_path = dir.file("out" + std::to_string(run) + ".mcap");
    ro.topics = {"/c"};
    ro.graph = g;
    ro.lockstep = true;
    ro.node_name = "/recorder";
    auto rec = bag::Recorder::create(ro);
    ASSERT_TRUE(rec) << rec.error().message;
    std::atomic<bool> stop{false};
    std::thread rt([&] { (void)rec->run(&stop); });
    ASSERT_TRUE(wait_until(
        [&] {
          return subscribers(g, "/in") >= 1 && subscribers(g, "/a") >= 1 &&
                 subscribers(g, "/b") >= 1 && subscribers(g, "/c") >= 1;
        },
        20000ms));
    bag::PlayerOptions po;
    po.path = file;
    po.graph = g;
    po.lockstep = true;
    po.lockstep_timeout = 10000ms;
    auto player = bag::Player::create(po);
    ASSERT_TRUE(player);
    auto rep = player->run();
    ASSERT_TRUE(rep) << rep.error().message;
    EXPECT_EQ(rep->messages, 60u);
    stop = true;
    rt.join();
    EXPECT_EQ(rec->stats().messages, 60u);  // every input made it through the chain
    r1.signal(SIGTERM);
    r2.signal(SIGTERM);
    r3.signal(SIGTERM);
    r1.wait_exit();
    r2.wait_exit();
    r3.wait_exit();
    std::vector<std::vector<std::uint8_t>> out;
    for (const auto& m : messages_of(ro.output_path, "/c")) out.push_back(m.data);
    outputs.push_back(std::move(out));
    (void)bus::clean_dead_segments(g);
  }
  ASSERT_EQ(outputs[0].size(), 60u);
  EXPECT_EQ(outputs[0], outputs[1]);
  EXPECT_EQ(outputs[0], outputs[2]);
}

// With --clock the player also waits for the /clock acks of sim-time nodes (they ack /clock
// after the timers it made due have run).
TEST(Lockstep, ClockIsPublishedAndAckedBySimTimeNodes) {
  if (::access(bin("relay").c_str(), X_OK) != 0) GTEST_SKIP() << "nodes/relay not built";
  TempDir dir;
  const auto file = dir.file("in.mcap");
  write_clock_file(file, "/in", 20, 1'000'000);
  const auto g = test_graph("lsclock");
  Child r1({bin("relay"), "--name", "relay1", "--remap", "in:=/in", "--remap", "out:=/out"},
           {"ARGRAPH_LOCKSTEP=1", "ARGRAPH_USE_SIM_TIME=1", "ARGRAPH_GRAPH=" + g.name});
  ASSERT_GT(r1.pid, 0);
  bag::RecorderOptions ro;
  ro.output_path = dir.file("out.mcap");
  ro.topics = {"/out"};
  ro.graph = g;
  ro.lockstep = true;
  auto rec = bag::Recorder::create(ro);
  ASSERT_TRUE(rec);
  std::atomic<bool> stop{false};
  std::thread rt([&] { (void)rec->run(&stop); });
  ASSERT_TRUE(wait_until(
      [&] {
        return subscribers(g, "/in") >= 1 && subscribers(g, "/clock") >= 1 &&
               subscribers(g, "/out") >= 1;
      },
      20000ms));
  bag::PlayerOptions po;
  po.path = file;
  po.graph = g;
  po.lockstep = true;
  po.clock = true;
  auto player = bag::Player::create(po);
  ASSERT_TRUE(player);
  auto rep = player->run();
  stop = true;
  rt.join();
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->messages, 20u);
  EXPECT_EQ(rec->stats().messages, 20u);
  r1.signal(SIGTERM);
  r1.wait_exit();
  (void)bus::clean_dead_segments(g);
}

// ---- nodes/bag_recorder ------------------------------------------------------------------

TEST(BagRecorderNode, CreatesTheMissingFolderOfItsOutput) {
  TempDir dir;
  const std::string out = dir.file("day1/run2/session.mcap");
  const bus::Graph g = test_graph("recdir");
  auto pub = bus::Publisher::create(g, "/tick", bus::type_id<argraph::Clock>());
  ASSERT_TRUE(pub);
  Child rec({bin("bag_recorder"), "--param", "output=" + out, "--param", "topics=[/tick]"},
            {"ARGRAPH_GRAPH=" + g.name, "ARGRAPH_LOG_LEVEL=warn"});
  ASSERT_TRUE(wait_until([&] { return pub->reliable_subscriber_count() >= 1; }, 20s))
      << "the recorder did not subscribe /tick";
  ASSERT_TRUE(pub->publish_copy(clock_msg(42), 42));
  rec.signal(SIGTERM);  // what is published is still recorded before the summary
  EXPECT_EQ(rec.wait_exit(), 0);
  const auto msgs = messages_of(out, "/tick");
  ASSERT_EQ(msgs.size(), 1u);
  EXPECT_EQ(msgs[0].publish_time_ns, 42u);
}

TEST(BagRecorderNode, FolderThatCannotBeCreatedIsAnErrorNamingIt) {
  TempDir dir;
  const std::string file = dir.file("plain_file");
  { std::ofstream(file) << "x"; }
  const std::string out = file + "/sub/session.mcap";  // below a regular file
  const std::string log = dir.file("stderr.txt");
  const std::string cmd = bin("bag_recorder") + " --param output=" + out + " 2> " + log;
  const int rc = std::system(("ARGRAPH_GRAPH=" + test_graph("recbad").name + " " + cmd).c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  std::ifstream f(log);
  const std::string err((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(err.find("cannot create the folder '" + file + "/sub' of output '" + out + "'"),
            std::string::npos)
      << err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

// Real-time scheduling by default: taken where permitted, and where the system refuses it
// (here: CAP_SYS_NICE dropped from this thread's effective set, RLIMIT_RTPRIO 0) the replay
// goes on and the report says why.
TEST(Player, RealTimeSchedulingIsTakenWherePermittedAndARefusalIsReported) {
  TempDir dir;
  const auto g = test_graph("rt");
  const auto file = dir.file("rt.mcap");
  write_clock_file(file, "/a", 20, 5'000'000);
  auto sub = bus::Subscriber::create(g, "/a", bus::TypeId{}, {bus::Reliability::kReliable});
  ASSERT_TRUE(sub);
  bag::PlayerOptions po;
  po.path = file;
  po.graph = g;
  EXPECT_EQ(po.realtime_priority, 10);  // the default
  {
    auto player = bag::Player::create(po);
    ASSERT_TRUE(player);
    auto rep = player->run();
    ASSERT_TRUE(rep) << rep.error().message;
    EXPECT_EQ(rep->messages, 20u);
    EXPECT_NE(rep->realtime, !rep->realtime_refused.empty());  // one or the other
    int policy = 0;
    sched_param sp{};
    pthread_getschedparam(pthread_self(), &policy, &sp);
    EXPECT_EQ(policy, SCHED_OTHER);  // restored after the replay
  }
  while (auto s = sub->take()) {
    if (!*s) break;
  }
  rlimit old{};
  ASSERT_EQ(getrlimit(RLIMIT_RTPRIO, &old), 0);
  bag::BagResult<bag::PlayReport> refused = bag::PlayReport{};
  std::thread t([&] {
    __user_cap_header_struct hdr{_LINUX_CAPABILITY_VERSION_3, 0};
    __user_cap_data_struct caps[2]{};
    ASSERT_EQ(syscall(SYS_capget, &hdr, caps), 0);
    caps[0].effective &= ~(1u << CAP_SYS_NICE);
    ASSERT_EQ(syscall(SYS_capset, &hdr, caps), 0);  // this thread only
    const rlimit none{0, old.rlim_max};
    ASSERT_EQ(setrlimit(RLIMIT_RTPRIO, &none), 0);
    auto player = bag::Player::create(po);
    ASSERT_TRUE(player);
    refused = player->run();
  });
  t.join();
  ASSERT_EQ(setrlimit(RLIMIT_RTPRIO, &old), 0);
  ASSERT_TRUE(refused) << refused.error().message;
  EXPECT_FALSE(refused->realtime);
  EXPECT_NE(refused->realtime_refused.find("SCHED_FIFO priority 10 refused"), std::string::npos)
      << refused->realtime_refused;
  EXPECT_EQ(refused->messages, 20u);  // the replay went on
  std::size_t got = 0;
  while (auto s = sub->take()) {
    if (!*s) break;
    ++got;
  }
  EXPECT_EQ(got, 20u);
  // Lockstep never asks (a graph without subscribers: nothing to wait for).
  po.graph = test_graph("rt_lockstep");
  po.lockstep = true;
  po.lockstep_timeout = 5000ms;
  auto lock = bag::Player::create(po);
  ASSERT_TRUE(lock);
  auto rep = lock->run();
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_FALSE(rep->realtime);
  EXPECT_TRUE(rep->realtime_refused.empty());
}

// A stream denser than spin_before would keep a spinning replay thread busy all the time (and
// as SCHED_FIFO take a core from the graph): the spin's budget keeps it to a few percent.
TEST(Player, DenseStreamDoesNotSpinTheReplayThreadAllTheTime) {
  TempDir dir;
  const auto g = test_graph("dense");
  const auto file = dir.file("dense.mcap");
  write_clock_file(file, "/a", 4000, 100'000);  // 10 kHz for 0.4 s: 100 us apart
  auto sub = bus::Subscriber::create(g, "/a", bus::TypeId{}, {bus::Reliability::kBestEffort});
  ASSERT_TRUE(sub);
  bag::PlayerOptions po;
  po.path = file;
  po.graph = g;
  po.spin_before = 1000us;  // longer than the gaps: without a budget, a spin without end
  auto player = bag::Player::create(po);
  ASSERT_TRUE(player);
  timespec c0{}, c1{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
  auto rep = player->run();
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->messages, 4000u);
  const double cpu_s = double(c1.tv_sec - c0.tv_sec) + double(c1.tv_nsec - c0.tv_nsec) * 1e-9;
  EXPECT_GT(rep->wall_s, 0.39);  // the recorded timing was kept
  EXPECT_LT(cpu_s, 0.6 * rep->wall_s)
      << "replay thread CPU " << cpu_s << " s in " << rep->wall_s << " s";
}

TEST(PlayerOptions, SpinBeforeOutsideZeroToOneSecondIsRefusedWithItsValue) {
  bag::PlayerOptions o;
  o.path = "x.mcap";
  std::string why;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  EXPECT_EQ(o.spin_before, std::chrono::microseconds(1000));
  o.spin_before = std::chrono::microseconds(-1);
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("spin_before must be in [0, 1 s], got -1 us"), std::string::npos) << why;
  o.spin_before = std::chrono::microseconds(1000001);
  EXPECT_FALSE(o.IsValid(&why));
}

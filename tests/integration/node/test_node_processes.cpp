// Node processes (relay) and the argraph topic/node/clean commands, as real processes.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <optional>
#include <sstream>
#include <thread>

#include <argraph/core/time.h>
#include <argraph/msgs/all.h>
#include <argraph/node/node.h>

extern char** environ;

namespace argraph::node {
namespace {

using namespace std::chrono_literals;

const std::string kBin = ARGRAPH_BIN_DIR;

// A child process with stdout (and stderr) sent to files.
struct Child {
  pid_t pid = -1;
  std::string out_path;
  std::string err_path;
  std::string out() const {
    std::ifstream f(out_path);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }
  std::string err() const {
    std::ifstream f(err_path);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }
};

class NodeProcesses : public testing::Test {
 protected:
  void SetUp() override {
    graph_ = "nodeit" + std::to_string(getpid());
    setenv("ARGRAPH_GRAPH", graph_.c_str(), 1);
    setenv("ARGRAPH_LOG_LEVEL", "warn", 1);
    unsetenv("ARGRAPH_LOCKSTEP");
  }
  void TearDown() override {
    for (auto& c : children_) {
      if (c.pid > 0 && waitpid(c.pid, nullptr, WNOHANG) == 0) {
        kill(c.pid, SIGKILL);
        waitpid(c.pid, nullptr, 0);
      }
      unlink(c.out_path.c_str());
      unlink(c.err_path.c_str());
    }
    (void)bus::clean_dead_segments(bus::Graph{graph_});
  }

  Child spawn(std::vector<std::string> args) {
    Child c;
    std::string base = "/tmp/" + graph_ + "_" + std::to_string(children_.size());
    c.out_path = base + ".out";
    c.err_path = base + ".err";
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, c.out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    posix_spawn_file_actions_addopen(&fa, 2, c.err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    int rc = posix_spawn(&c.pid, argv[0], &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    EXPECT_EQ(rc, 0) << "cannot start " << args[0];
    children_.push_back(c);
    return c;
  }

  // Exit status, or -1 when it did not exit in time; -2 when killed by a signal.
  int wait_exit(pid_t pid, std::chrono::seconds limit = 20s) {
    auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      int status = 0;
      pid_t r = waitpid(pid, &status, WNOHANG);
      if (r == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : -2;
      std::this_thread::sleep_for(10ms);
    }
    return -1;
  }

  int run(std::vector<std::string> args, std::string* out = nullptr) {
    Child c = spawn(std::move(args));
    int rc = wait_exit(c.pid, 30s);
    if (out) *out = c.out();
    if (rc != 0) std::cerr << "stderr of " << c.pid << ": " << c.err() << "\n";
    return rc;
  }

  bool topic_exists(const std::string& topic, std::uint32_t min_subscribers = 0) {
    auto topics = bus::list_topics(bus::Graph{graph_});
    if (!topics) return false;
    for (const auto& t : *topics)
      if (t.topic == topic && t.subscribers >= min_subscribers) return true;
    return false;
  }
  bool wait_topic(const std::string& topic, std::uint32_t min_subscribers = 0) {
    auto end = std::chrono::steady_clock::now() + 20s;
    while (std::chrono::steady_clock::now() < end) {
      if (topic_exists(topic, min_subscribers)) return true;
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }

  Child start_relay(std::vector<std::string> extra = {}) {
    std::vector<std::string> args{kBin + "/relay", "--remap", "in:=/in", "--remap", "out:=/out"};
    args.insert(args.end(), extra.begin(), extra.end());
    Child c = spawn(args);
    EXPECT_TRUE(wait_topic("/in", 1)) << "relay did not subscribe /in";
    return c;
  }

  template <class T>
  bus::TypeId type_id() {
    const auto& ti = msgs::type_info<T>();
    return {std::string(ti.name), ti.schema_hash};
  }

  static std::vector<std::byte> clock_bytes(std::uint64_t stamp) {
    flatbuffers::FlatBufferBuilder fbb;
    fbb.Finish(argraph::CreateClock(fbb, stamp));
    auto s = std::as_bytes(std::span(fbb.GetBufferPointer(), fbb.GetSize()));
    return {s.begin(), s.end()};
  }

  std::string graph_;
  std::vector<Child> children_;
};

TEST_F(NodeProcesses, RelayRepublishesAndExitsCleanlyOnSigtermWithoutLeftoverSegments) {
  bus::Graph g{graph_};
  {
    auto out = bus::Subscriber::create(g, "/out", type_id<argraph::Clock>());
    ASSERT_TRUE(out);
    Child relay = start_relay();
    auto in = bus::Publisher::create(g, "/in", type_id<argraph::Clock>());
    ASSERT_TRUE(in);
    ASSERT_TRUE(in->publish_copy(clock_bytes(7), 7));
    ASSERT_TRUE(*out->wait(20s));
    auto s = out->take();
    ASSERT_TRUE(s && *s);
    EXPECT_EQ(flatbuffers::GetRoot<argraph::Clock>((*s)->data().data())->stamp_ns(), 7u);
    kill(relay.pid, SIGTERM);
    EXPECT_EQ(wait_exit(relay.pid), 0) << relay.err();
  }
  auto topics = bus::list_topics(g);
  ASSERT_TRUE(topics);
  for (const auto& t : *topics) ADD_FAILURE() << "leftover segment " << t.topic;
}

TEST_F(NodeProcesses, SigintAlsoStopsANodeCleanly) {
  Child relay = start_relay();
  kill(relay.pid, SIGINT);
  EXPECT_EQ(wait_exit(relay.pid), 0) << relay.err();
  auto topics = bus::list_topics(bus::Graph{graph_});
  ASSERT_TRUE(topics);
  EXPECT_TRUE(topics->empty());
}

TEST_F(NodeProcesses, StatusOfANodeProcessAppearsAndNodeListShowsIt) {
  Child relay = start_relay({"--name", "relay7", "--ns", "/cam"});
  bus::SubscriberOptions so;
  so.history = 8;
  ASSERT_TRUE(wait_topic("/argraph/status"));
  auto sub = bus::Subscriber::create(bus::Graph{graph_}, "/argraph/status",
                                     type_id<argraph::NodeStatus>(), so);
  ASSERT_TRUE(sub);
  bool seen = false;
  auto end = std::chrono::steady_clock::now() + 20s;
  while (!seen && std::chrono::steady_clock::now() < end) {
    (void)sub->wait(100ms);
    auto s = sub->take();
    if (!s || !*s) continue;
    const auto* st = flatbuffers::GetRoot<argraph::NodeStatus>((*s)->data().data());
    seen = st->node()->str() == "/cam/relay7" && st->pid() == relay.pid &&
           st->state() == argraph::NodeState::RUNNING;
  }
  EXPECT_TRUE(seen);
  std::string out;
  ASSERT_EQ(run({kBin + "/argraph", "node", "list", "--json", "--window", "2.5"}, &out), 0);
  EXPECT_NE(out.find("\"node\":\"/cam/relay7\""), std::string::npos) << out;
  EXPECT_NE(out.find("\"pid\":" + std::to_string(relay.pid)), std::string::npos) << out;
  EXPECT_NE(out.find("\"topic\":\"/in\""), std::string::npos) << out;
}

TEST_F(NodeProcesses, LockstepAcksArriveAfterTheOutputsTheyCover) {
  setenv("ARGRAPH_LOCKSTEP", "1", 1);
  bus::Graph g{graph_};
  auto acks = bus::Subscriber::create(g, "/argraph/lockstep", type_id<argraph::LockstepAck>());
  auto out = bus::Subscriber::create(g, "/out", type_id<argraph::Clock>());
  ASSERT_TRUE(acks && out);
  Child relay = start_relay({"--param", "delay_ms=5"});
  auto in = bus::Publisher::create(g, "/in", type_id<argraph::Clock>());
  ASSERT_TRUE(in);
  for (std::uint64_t i = 1; i <= 10; ++i) {
    auto seq = in->publish_copy(clock_bytes(i), std::int64_t(i));
    ASSERT_TRUE(seq);
    ASSERT_TRUE(*acks->wait(20s)) << "no ack for message " << i;
    auto a = acks->take();
    ASSERT_TRUE(a && *a);
    const auto* ack = flatbuffers::GetRoot<argraph::LockstepAck>((*a)->data().data());
    EXPECT_EQ(ack->node()->str(), "/relay");
    EXPECT_EQ(ack->topic()->str(), "/in");
    EXPECT_EQ(ack->sequence(), *seq);
    EXPECT_EQ(ack->stamp_ns(), i);
    auto o = out->take();
    ASSERT_TRUE(o && *o) << "ack of message " << i << " came before its output";
    EXPECT_EQ(flatbuffers::GetRoot<argraph::Clock>((*o)->data().data())->stamp_ns(), i);
  }
  kill(relay.pid, SIGTERM);
  EXPECT_EQ(wait_exit(relay.pid), 0);
}

TEST_F(NodeProcesses, RelayDropEveryDropsEveryNthMessage) {
  setenv("ARGRAPH_LOCKSTEP", "1", 1);  // acks tell when the relay handled each input
  bus::Graph g{graph_};
  auto acks = bus::Subscriber::create(g, "/argraph/lockstep", type_id<argraph::LockstepAck>());
  auto out = bus::Subscriber::create(g, "/out", type_id<argraph::Clock>());
  ASSERT_TRUE(acks && out);
  Child relay = start_relay({"--param", "drop_every=2"});
  auto in = bus::Publisher::create(g, "/in", type_id<argraph::Clock>());
  ASSERT_TRUE(in);
  std::vector<std::uint64_t> relayed;
  for (std::uint64_t i = 1; i <= 6; ++i) {
    ASSERT_TRUE(in->publish_copy(clock_bytes(i), std::int64_t(i)));
    ASSERT_TRUE(*acks->wait(20s)) << "no ack for message " << i;
    auto a = acks->take();
    ASSERT_TRUE(a && *a);
    while (true) {
      auto o = out->take();
      ASSERT_TRUE(o);
      if (!*o) break;
      relayed.push_back(flatbuffers::GetRoot<argraph::Clock>((*o)->data().data())->stamp_ns());
    }
  }
  EXPECT_EQ(relayed, (std::vector<std::uint64_t>{1, 3, 5}));
  kill(relay.pid, SIGTERM);
  EXPECT_EQ(wait_exit(relay.pid), 0);
}

TEST_F(NodeProcesses, TopicEchoJsonPrintsTheFieldsOfAPublishedMessage) {
  bus::TopicOptions latched;
  latched.history_depth = 1;
  auto pub = bus::Publisher::create(bus::Graph{graph_}, "/cam/image",
                                    type_id<foxglove::RawImage>(), latched);
  ASSERT_TRUE(pub);
  flatbuffers::FlatBufferBuilder fbb;
  std::vector<std::uint8_t> px(64, 3);
  foxglove::Time t(1, 2);
  fbb.Finish(foxglove::CreateRawImageDirect(fbb, &t, "cam", 8, 8, "mono8", 8, &px));
  ASSERT_TRUE(pub->publish_copy(std::as_bytes(std::span(fbb.GetBufferPointer(), fbb.GetSize())), 99));
  std::string out;
  ASSERT_EQ(run({kBin + "/argraph", "topic", "echo", "/cam/image", "--count", "1", "--json",
                 "--timeout", "20"},
                &out),
            0);
  EXPECT_NE(out.find("\"type\":\"foxglove.RawImage\""), std::string::npos) << out;
  EXPECT_NE(out.find("\"sequence\":1,"), std::string::npos) << out;
  EXPECT_NE(out.find("\"stamp_ns\":99,"), std::string::npos) << out;
  EXPECT_NE(out.find("\"msg\":{\"timestamp\":{\"sec\":1,\"nsec\":2},\"frame_id\":\"cam\","
                     "\"width\":8,\"height\":8,\"encoding\":\"mono8\",\"step\":8,"
                     "\"data\":\"<64 bytes>\"}"),
            std::string::npos)
      << out;
}

TEST_F(NodeProcesses, TopicEchoSkipsMalformedMessages) {
  auto pub = bus::Publisher::create(bus::Graph{graph_}, "/bad", type_id<argraph::Clock>());
  ASSERT_TRUE(pub);
  Child echo = spawn({kBin + "/argraph", "topic", "echo", "/bad", "--count", "1", "--json",
                      "--timeout", "20"});
  ASSERT_TRUE(wait_topic("/bad", 1));
  std::vector<std::byte> garbage(40, std::byte{0xee});
  ASSERT_TRUE(pub->publish_copy(garbage, 1));
  ASSERT_TRUE(pub->publish_copy(clock_bytes(5), 2));
  EXPECT_EQ(wait_exit(echo.pid), 0) << echo.err();
  EXPECT_NE(echo.out().find("\"msg\":{\"stamp_ns\":5}"), std::string::npos) << echo.out();
  EXPECT_NE(echo.err().find("sequence 1"), std::string::npos) << echo.err();
}

TEST_F(NodeProcesses, TopicPubRoundTripsIntoASubscriber) {
  bus::Graph g{graph_};
  auto sub = bus::Subscriber::create(g, "/cmd", type_id<foxglove::RawImage>());
  ASSERT_TRUE(sub);
  ASSERT_EQ(run({kBin + "/argraph", "topic", "pub", "/cmd", "foxglove.RawImage",
                 R"({"frame_id": "probe", "width": 3, "timestamp": {"sec": 4, "nsec": 5}, "data": [1, 2, 3]})",
                 "--count", "2", "--rate", "50"}),
            0);
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(*sub->wait(5s));
    auto s = sub->take();
    ASSERT_TRUE(s && *s);
    auto data = (*s)->data();
    flatbuffers::Verifier v(reinterpret_cast<const std::uint8_t*>(data.data()), data.size());
    ASSERT_TRUE(v.VerifyBuffer<foxglove::RawImage>(nullptr));
    const auto* m = flatbuffers::GetRoot<foxglove::RawImage>(data.data());
    EXPECT_EQ(m->frame_id()->str(), "probe");
    EXPECT_EQ(m->width(), 3u);
    EXPECT_EQ(m->timestamp()->sec(), 4u);
    ASSERT_EQ(m->data()->size(), 3u);
    EXPECT_EQ(m->data()->Get(2), 3);
  }
}

TEST_F(NodeProcesses, TopicPubRejectsBadInputWithExitCode2) {
  EXPECT_EQ(run({kBin + "/argraph", "topic", "pub", "/x", "argraph.Clock", "{stamp_ns: \"x\"}"}), 2);
  EXPECT_EQ(run({kBin + "/argraph", "topic", "pub", "/x", "no.SuchType", "{}"}), 2);
}

TEST_F(NodeProcesses, TopicListShowsTypeAndCounts) {
  Child relay = start_relay();
  auto pub = bus::Publisher::create(bus::Graph{graph_}, "/in", type_id<argraph::Clock>());
  ASSERT_TRUE(pub);
  std::string out;
  ASSERT_EQ(run({kBin + "/argraph", "topic", "list", "--json", "--window", "0.2"}, &out), 0);
  EXPECT_NE(out.find("\"topic\":\"/in\",\"type\":\"argraph.Clock\",\"publishers\":1,\"subscribers\":1"),
            std::string::npos)
      << out;
}

TEST_F(NodeProcesses, CleanRemovesTheSegmentsOfAKilledNode) {
  Child relay = start_relay();
  ASSERT_TRUE(wait_topic("/argraph/status"));
  kill(relay.pid, SIGKILL);
  EXPECT_EQ(wait_exit(relay.pid), -2);
  std::string out;
  ASSERT_EQ(run({kBin + "/argraph", "clean"}, &out), 0);
  EXPECT_NE(out.find("/in"), std::string::npos) << out;
  auto topics = bus::list_topics(bus::Graph{graph_});
  ASSERT_TRUE(topics);
  EXPECT_TRUE(topics->empty());
}

TEST_F(NodeProcesses, TopicHzReportsTheRateOfAPublisher) {
  Child pub = spawn({kBin + "/argraph", "topic", "pub", "/beat", "argraph.Clock", "{stamp_ns: 1}",
                     "--rate", "20", "--count", "200"});
  std::string out;
  ASSERT_EQ(run({kBin + "/argraph", "topic", "hz", "/beat", "--count", "2", "--timeout", "20"}, &out), 0);
  auto pos = out.rfind("average rate: ");
  ASSERT_NE(pos, std::string::npos) << out;
  double hz = std::stod(out.substr(pos + 14));
  EXPECT_GT(hz, 5.0) << out;  // 20 Hz, generous bounds for a loaded machine
  EXPECT_LT(hz, 60.0) << out;
  kill(pub.pid, SIGTERM);
  EXPECT_EQ(wait_exit(pub.pid), 0);
}

TEST_F(NodeProcesses, EveryCommandHasHelp) {
  for (std::vector<std::string> cmd :
       {std::vector<std::string>{"topic", "--help"}, {"topic", "echo", "--help"},
        {"topic", "pub", "--help"}, {"topic", "hz", "--help"}, {"topic", "list", "--help"},
        {"node", "--help"}, {"node", "list", "--help"}, {"clean", "--help"}}) {
    cmd.insert(cmd.begin(), kBin + "/argraph");
    std::string out;
    EXPECT_EQ(run(cmd, &out), 0) << cmd[1];
    EXPECT_NE(out.find("Usage"), std::string::npos) << out;
  }
  EXPECT_EQ(run({kBin + "/argraph", "topic", "echo"}), 2);  // missing TOPIC
}

TEST_F(NodeProcesses, ParamsSchemaAndBadParamsOfANodeExecutable) {
  std::string out;
  ASSERT_EQ(run({kBin + "/relay", "--params-schema"}, &out), 0);
  EXPECT_EQ(out.rfind("{\"node\":\"relay\",\"params\":[{\"name\":\"delay_ms\",\"type\":\"int\","
                      "\"default\":0,\"min\":0,\"max\":60000,",
                      0),
            0u)
      << out;
  EXPECT_EQ(run({kBin + "/relay", "--param", "delay_ms=soon"}), 2);
  EXPECT_EQ(run({kBin + "/relay", "--param", "no_such=1"}), 2);
  EXPECT_EQ(run({kBin + "/relay", "--help"}, &out), 0);
  EXPECT_NE(out.find("drop_every (int, default 0)"), std::string::npos) << out;
}

}  // namespace
}  // namespace argraph::node

namespace argraph::node {
namespace {

// ---- QoS from launch files (ARGRAPH_QOS) -----------------------------------------------

class NodeQos : public NodeProcesses {
 protected:
  std::optional<bus::TopicInfo> topic_info(const std::string& topic) {
    auto topics = bus::list_topics(bus::Graph{graph_});
    if (!topics) return std::nullopt;
    for (const auto& t : *topics)
      if (t.topic == topic) return t;
    return std::nullopt;
  }
  void TearDown() override {
    unsetenv("ARGRAPH_QOS");
    NodeProcesses::TearDown();
  }
};

TEST_F(NodeQos, LaunchFileQosSetsHistorySlotsAndSlotSizeOfTheTopicANodeCreates) {
  const std::string file = "/tmp/" + graph_ + "_qos.yaml";
  {
    std::ofstream f(file);
    f << "nodes:\n"
         "  - name: relay\n"
         "    exec: relay\n"
         "    remaps: {in: /in, out: /copy}\n"
         "    qos:\n"
         "      /copy: {history: 3, slots: 8, slot_bytes: 4096}\n";
  }
  Child launcher = spawn({kBin + "/argraph", "launch", file});
  ASSERT_TRUE(wait_topic("/in", 1)) << launcher.err();
  bus::Graph g{graph_};
  auto in = bus::Publisher::create(g, "/in", type_id<argraph::Clock>());
  ASSERT_TRUE(in);
  // 20 messages, more than the 8 slots: the ring wraps, the 3 latched ones stay.
  for (std::uint64_t i = 1; i <= 20; ++i) {
    ASSERT_TRUE(in->publish_copy(clock_bytes(i), std::int64_t(i)));
    std::this_thread::sleep_for(2ms);  // the relay's input keeps 16: no drops on /in
  }
  auto end = std::chrono::steady_clock::now() + 20s;
  std::optional<bus::TopicInfo> copy;
  while (std::chrono::steady_clock::now() < end) {
    copy = topic_info("/copy");
    if (copy && copy->last_sequence >= 20) break;
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(copy && copy->last_sequence == 20) << launcher.err();
  EXPECT_EQ(copy->history_depth, 3u);
  EXPECT_EQ(copy->slots, 8u);
  EXPECT_EQ(copy->slot_bytes, 4096u);

  // A late joiner asking for the history gets the 3 latched messages, oldest first.
  bus::SubscriberOptions so;
  so.history = 3;
  auto late = bus::Subscriber::create(g, "/copy", type_id<argraph::Clock>(), so);
  ASSERT_TRUE(late);
  std::vector<std::uint64_t> got;
  while (true) {
    auto s = late->take();
    ASSERT_TRUE(s);
    if (!*s) break;
    got.push_back(flatbuffers::GetRoot<argraph::Clock>((*s)->data().data())->stamp_ns());
  }
  EXPECT_EQ(got, (std::vector<std::uint64_t>{18, 19, 20}));

  std::string list;
  ASSERT_EQ(run({kBin + "/argraph", "topic", "list", "--json", "--window", "0.2"}, &list), 0);
  EXPECT_NE(list.find("\"topic\":\"/copy\""), std::string::npos) << list;
  kill(launcher.pid, SIGTERM);
  EXPECT_EQ(wait_exit(launcher.pid), 0) << launcher.err();
  unlink(file.c_str());
}

TEST_F(NodeQos, WithoutQosTheSameNodeKeepsItsOwnOptions) {
  Child relay = start_relay({"--param", "slot_bytes=8192"});
  auto in = bus::Publisher::create(bus::Graph{graph_}, "/in", type_id<argraph::Clock>());
  ASSERT_TRUE(in);
  ASSERT_TRUE(in->publish_copy(clock_bytes(1), 1));
  auto end = std::chrono::steady_clock::now() + 20s;
  std::optional<bus::TopicInfo> out;
  while (std::chrono::steady_clock::now() < end && !(out && out->last_sequence >= 1)) {
    out = topic_info("/out");
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(out && out->last_sequence == 1) << relay.err();
  EXPECT_EQ(out->slot_bytes, 8192u);
  EXPECT_EQ(out->slots, bus::TopicOptions{}.slots);
  EXPECT_EQ(out->history_depth, 0u);
}

TEST_F(NodeQos, MalformedQosStopsTheNodeAtStartWithExitCode2AndSaysWhatWasExpected) {
  struct Case {
    const char* value;
    const char* says;
  };
  for (Case c : {Case{"/out:history=three", "history: expected an integer"},
                 Case{"/out:depth=3", "unknown key 'depth'"},
                 Case{"/out:reliability=sometimes", "expected reliable or best_effort"},
                 Case{"/out", "no ':' after the topic"},
                 Case{"/out:slots=3,history=2", "must be at least history (2) + 2"},
                 Case{"/a b:slots=4", "QoS of topic '/a b'"}}) {
    setenv("ARGRAPH_QOS", c.value, 1);
    Child relay = spawn({kBin + "/relay", "--remap", "in:=/in", "--remap", "out:=/out"});
    EXPECT_EQ(wait_exit(relay.pid), 2) << c.value;
    EXPECT_NE(relay.err().find(c.says), std::string::npos) << c.value << ": " << relay.err();
  }
}

TEST_F(NodeQos, BestEffortQosPublisherDoesNotWaitForAStalledReliableSubscriber) {
  // Without the override the relay's publisher would wait 5 s (the bus default) for the
  // stalled reliable reader before each message that finds no free slot.
  setenv("ARGRAPH_QOS", "/out:reliability=best_effort,slots=4", 1);
  setenv("ARGRAPH_LOCKSTEP", "1", 1);  // acks tell when the relay handled each input
  bus::Graph g{graph_};
  auto acks = bus::Subscriber::create(g, "/argraph/lockstep", type_id<argraph::LockstepAck>());
  ASSERT_TRUE(acks);
  Child relay = start_relay();
  auto in = bus::Publisher::create(g, "/in", type_id<argraph::Clock>());
  ASSERT_TRUE(in);
  // Message 0 makes the relay create /out (with 4 slots); then a reliable reader joins and
  // never reads.
  ASSERT_TRUE(in->publish_copy(clock_bytes(0), 0));
  ASSERT_TRUE(*acks->wait(20s));
  while (true) {
    auto a = acks->take();
    ASSERT_TRUE(a);
    if (!*a) break;
  }
  auto info = topic_info("/out");
  ASSERT_TRUE(info);
  EXPECT_EQ(info->slots, 4u);
  bus::SubscriberOptions reliable;
  reliable.reliability = bus::Reliability::kReliable;
  auto stalled = bus::Subscriber::create(g, "/out", type_id<argraph::Clock>(), reliable);
  ASSERT_TRUE(stalled);
  const auto t0 = std::chrono::steady_clock::now();
  for (std::uint64_t i = 1; i <= 12; ++i)
    ASSERT_TRUE(in->publish_copy(clock_bytes(i), std::int64_t(i)));
  int handled = 0;
  while (handled < 12 && std::chrono::steady_clock::now() - t0 < 60s) {
    (void)acks->wait(100ms);
    while (true) {
      auto a = acks->take();
      ASSERT_TRUE(a);
      if (!*a) break;
      ++handled;
    }
  }
  const auto elapsed = std::chrono::steady_clock::now() - t0;
  ASSERT_EQ(handled, 12) << relay.err();
  // Waiting would take >= 5 s for each of the >= 8 messages that find every slot unread.
  EXPECT_LT(elapsed, 15s) << relay.err();
  std::vector<std::uint64_t> got;
  while (true) {
    auto s = stalled->take();
    ASSERT_TRUE(s);
    if (!*s) break;
    got.push_back(flatbuffers::GetRoot<argraph::Clock>((*s)->data().data())->stamp_ns());
  }
  ASSERT_FALSE(got.empty());
  EXPECT_LT(got.size(), 12u) << "messages without a free slot are not published";
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], i + 1);
  EXPECT_NE(relay.err().find("slots"), std::string::npos) << relay.err();
  kill(relay.pid, SIGTERM);
  EXPECT_EQ(wait_exit(relay.pid), 0);
}

}  // namespace
}  // namespace argraph::node

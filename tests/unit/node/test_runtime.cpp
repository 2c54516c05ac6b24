// The node runtime through the real bus, inside one process.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <thread>

#include <argraph/core/time.h>
#include <argraph/msgs/all.h>
#include <argraph/node/node.h>

namespace argraph::node {
namespace {

using namespace std::chrono_literals;

std::string unique_graph() {
  static int n = 0;
  return "nodeut" + std::to_string(getpid()) + "_" + std::to_string(++n);
}

NodeOptions options(const std::string& graph, const std::string& name = "n") {
  NodeOptions o;
  o.name = name;
  o.graph = graph;
  o.status_period = 0ms;
  o.handle_signals = false;
  o.log_level = "off";
  return o;
}

std::unique_ptr<Node> make(NodeOptions o, Params p = {}) {
  auto n = Node::create(std::move(o), std::move(p));
  EXPECT_TRUE(n) << (n ? "" : n.error().message);
  return n ? std::move(*n) : nullptr;
}

// Spins until pred() or the (generous) deadline.
template <class Pred>
bool spin_until(Node& node, Pred pred, std::chrono::milliseconds limit = 10s) {
  auto end = std::chrono::steady_clock::now() + limit;
  while (!pred() && std::chrono::steady_clock::now() < end) {
    auto r = node.spin_once(20ms);
    EXPECT_TRUE(r);
  }
  return pred();
}

flatbuffers::Offset<foxglove::RawImage> image(flatbuffers::FlatBufferBuilder& fbb, std::size_t n,
                                              std::uint32_t width) {
  std::vector<std::uint8_t> px(n);
  std::size_t i = 0;
  for (auto& p : px) p = std::uint8_t(i++ * 7);
  foxglove::Time t(12, 34);
  return foxglove::CreateRawImageDirect(fbb, &t, "cam", width, 1, "mono8", width, &px);
}

TEST(NodeRuntime, TypedMessagePublishedInTheSlotReachesASubscriber) {
  auto node = make(options(unique_graph()));
  ASSERT_TRUE(node);
  auto pub = node->advertise<foxglove::RawImage>("/camera/image");
  ASSERT_TRUE(pub) << pub.error().message;
  int received = 0;
  std::uint32_t width = 0;
  std::uint8_t px5 = 0;
  std::uint64_t seq = 0;
  auto sub = node->subscribe<foxglove::RawImage>(
      "camera/image", [&](const foxglove::RawImage& m, const bus::Sample& s) {
        ++received;
        width = m.width();
        px5 = m.data()->Get(5);
        seq = s.sequence();
        EXPECT_EQ(s.stamp_ns(), 77);
        EXPECT_EQ(m.frame_id()->str(), "cam");
        EXPECT_EQ(m.timestamp()->sec(), 12u);
      });
  ASSERT_TRUE(sub) << sub.error().message;
  auto r = pub->build_and_publish(77, [](auto& fbb) { return image(fbb, 640, 640); });
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(*r, 1u);
  ASSERT_TRUE(spin_until(*node, [&] { return received == 1; }));
  EXPECT_EQ(width, 640u);
  EXPECT_EQ(px5, std::uint8_t(35));
  EXPECT_EQ(seq, 1u);
  EXPECT_EQ(sub->messages(), 1u);
  EXPECT_EQ(sub->errors(), 0u);
}

TEST(NodeRuntime, SubscribingWithAnotherTypeIsAnErrorNamingBothTypes) {
  auto node = make(options(unique_graph()));
  auto pub = node->advertise<argraph::Clock>("/typed");
  ASSERT_TRUE(pub);
  auto sub = node->subscribe<foxglove::RawImage>(
      "/typed", [](const foxglove::RawImage&, const bus::Sample&) {});
  ASSERT_FALSE(sub);
  EXPECT_EQ(sub.error().code, Error::kBus);
  EXPECT_NE(sub.error().message.find("argraph.Clock"), std::string::npos) << sub.error().message;
  EXPECT_NE(sub.error().message.find("foxglove.RawImage"), std::string::npos) << sub.error().message;
}

TEST(NodeRuntime, RemappedAndNamespacedTopicsMeetOnTheBus) {
  std::string graph = unique_graph();
  NodeOptions po = options(graph, "producer");
  po.ns = "/left";
  auto producer = make(po);
  NodeOptions co = options(graph, "consumer");
  co.remaps = {{"input", "/left/image"}};
  auto consumer = make(co);
  auto pub = producer->advertise<argraph::Clock>("image");  // -> /left/image
  ASSERT_TRUE(pub);
  EXPECT_EQ(pub->topic(), "/left/image");
  int got = 0;
  auto sub = consumer->subscribe<argraph::Clock>("input", [&](const argraph::Clock&, const bus::Sample&) { ++got; });
  ASSERT_TRUE(sub);
  EXPECT_EQ(sub->topic(), "/left/image");
  ASSERT_TRUE(pub->build_and_publish(1, [](auto& fbb) { return argraph::CreateClock(fbb, 1); }));
  EXPECT_TRUE(spin_until(*consumer, [&] { return got == 1; }));
}

// Every message a node publishes starts 8-aligned in its slot, whatever its size and its
// own alignment needs (a RawImage needs only 4), so subscribers read it in place: no copy
// to an aligned buffer first.
TEST(NodeRuntime, PublishedMessagesStartEightAlignedInTheSlot) {
  auto node = make(options(unique_graph()));
  ASSERT_TRUE(node);
  auto pub = node->advertise<foxglove::RawImage>("/aligned");
  ASSERT_TRUE(pub);
  std::vector<std::uintptr_t> starts;
  node::SubscribeOptions raw;
  raw.verify = false;
  auto sub = node->subscribe_raw(
      "/aligned", bus::TypeId{},
      [&](const bus::Sample& s) {
        starts.push_back(reinterpret_cast<std::uintptr_t>(s.data().data()));
      },
      raw);
  ASSERT_TRUE(sub);
  for (std::uint32_t width = 1; width <= 8; ++width)
    ASSERT_TRUE(pub->build_and_publish(1, [&](auto& fbb) { return image(fbb, width, width); }));
  EXPECT_TRUE(spin_until(*node, [&] { return starts.size() == 8; }));
  for (std::size_t i = 0; i < starts.size(); ++i)
    EXPECT_EQ(starts[i] % 8, 0u) << "width " << i + 1;
}

// has_pending() sees the message queued behind the one a callback handles; count_dropped()
// adds what a callback skips to drops().
TEST(NodeRuntime, CallbackSeesQueuedMessagesAndCountsWhatItSkips) {
  auto node = make(options(unique_graph()));
  ASSERT_TRUE(node);
  auto pub = node->advertise<argraph::Clock>("/frames");
  ASSERT_TRUE(pub);
  Subscription handle;
  std::vector<std::uint64_t> handled;
  std::vector<bool> pending_then;
  auto sub = node->subscribe<argraph::Clock>(
      "/frames", [&](const argraph::Clock& c, const bus::Sample&) {
        const bool newer = handle.has_pending();
        pending_then.push_back(newer);
        if (newer) {
          handle.count_dropped();  // stale: a newer frame waits
          return;
        }
        handled.push_back(c.stamp_ns());
      });
  ASSERT_TRUE(sub);
  handle = *sub;
  EXPECT_FALSE(handle.has_pending());
  for (std::uint64_t t = 1; t <= 3; ++t)
    ASSERT_TRUE(pub->build_and_publish(std::int64_t(t), [t](auto& fbb) { return argraph::CreateClock(fbb, t); }));
  EXPECT_TRUE(handle.has_pending());
  EXPECT_TRUE(spin_until(*node, [&] { return pending_then.size() == 3; }));
  EXPECT_EQ(pending_then, (std::vector<bool>{true, true, false}));
  EXPECT_EQ(handled, (std::vector<std::uint64_t>{3}));
  EXPECT_EQ(handle.messages(), 3u);
  EXPECT_EQ(handle.drops(), 2u);
  EXPECT_FALSE(handle.has_pending());
  Subscription empty;
  EXPECT_FALSE(empty.has_pending());
  empty.count_dropped(5);  // no-op
  EXPECT_EQ(empty.drops(), 0u);
}

TEST(NodeRuntime, MessageLargerThanTheSlotFailsWithTooLarge) {
  auto node = make(options(unique_graph()));
  bus::TopicOptions small;
  small.slot_bytes = 1024;
  auto pub = node->advertise<foxglove::RawImage>("/small", small);
  ASSERT_TRUE(pub) << pub.error().message;
  auto r = pub->build_and_publish(1, [](auto& fbb) { return image(fbb, 4096, 4096); });
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooLarge);
  auto ok = pub->build_and_publish(1, [](auto& fbb) { return image(fbb, 100, 100); });
  EXPECT_TRUE(ok) << ok.error().message;
}

TEST(NodeRuntime, MalformedMessageIsCountedAndSkipped) {
  auto node = make(options(unique_graph()));
  const auto& ti = msgs::type_info<foxglove::RawImage>();
  auto raw = node->advertise_raw("/img", {std::string(ti.name), ti.schema_hash});
  ASSERT_TRUE(raw) << raw.error().message;
  int typed_calls = 0;
  auto typed = node->subscribe<foxglove::RawImage>(
      "/img", [&](const foxglove::RawImage&, const bus::Sample&) { ++typed_calls; });
  int untyped_calls = 0;
  auto untyped =
      node->subscribe_raw("/img", bus::TypeId{}, [&](const bus::Sample&) { ++untyped_calls; });
  ASSERT_TRUE(typed && untyped);
  std::vector<std::byte> garbage(64, std::byte{0xff});
  ASSERT_TRUE(raw->publish_bytes(garbage, 1));
  std::vector<std::byte> tiny(2, std::byte{0});
  ASSERT_TRUE(raw->publish_bytes(tiny, 2));
  flatbuffers::FlatBufferBuilder fbb;
  fbb.Finish(image(fbb, 10, 10));
  ASSERT_TRUE(raw->publish_bytes(
      std::as_bytes(std::span(fbb.GetBufferPointer(), fbb.GetSize())), 3));
  ASSERT_TRUE(spin_until(*node, [&] { return typed->messages() == 3 && untyped->messages() == 3; }));
  EXPECT_EQ(typed->errors(), 2u);
  EXPECT_EQ(typed_calls, 1);
  EXPECT_EQ(untyped->errors(), 2u);
  EXPECT_EQ(untyped_calls, 1);
}

TEST(NodeRuntime, TimerFiresPeriodicallyUntilCancelled) {
  auto node = make(options(unique_graph()));
  int fired = 0;
  Timer t = node->create_timer(20ms, [&] { ++fired; });
  ASSERT_TRUE(spin_until(*node, [&] { return fired >= 5; }));
  t.cancel();
  int at_cancel = fired;
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(node->spin_once(20ms));
  EXPECT_EQ(fired, at_cancel);
}

TEST(NodeRuntime, ReplayClockDrivesNowAndTimers) {
  std::string graph = unique_graph();
  NodeOptions o = options(graph);
  o.use_sim_time = true;
  auto node = make(o);
  auto clock_node = make(options(graph, "player"));
  auto clock = clock_node->advertise<argraph::Clock>("/clock");
  ASSERT_TRUE(clock);
  EXPECT_EQ(node->now_ns(), 0);
  int fired = 0;
  std::vector<std::int64_t> fired_at;
  node->create_timer(100ms, [&] { fired_at.push_back(node->now_ns()); ++fired; });
  const std::int64_t t0 = 1'000'000'000'000;
  for (int i = 0; i <= 10; ++i) {
    std::int64_t t = t0 + i * 50'000'000;  // 50 ms steps of replay time
    ASSERT_TRUE(clock->build_and_publish(t, [&](auto& fbb) {
      return argraph::CreateClock(fbb, std::uint64_t(t));
    }));
    ASSERT_TRUE(spin_until(*node, [&] { return node->now_ns() == t; }));
  }
  // Armed at t0, then due at t0+100ms, +200ms, ... +500ms: 5 firings, whatever the wall time.
  EXPECT_EQ(fired, 5);
  ASSERT_FALSE(fired_at.empty());
  EXPECT_EQ(fired_at.front(), t0 + 100'000'000);
}

TEST(NodeRuntime, StatusIsPublishedWithTopicCounters) {
  std::string graph = unique_graph();
  NodeOptions o = options(graph, "worker");
  o.status_period = 100ms;
  auto worker = make(o);
  auto pub = worker->advertise<argraph::Clock>("/tick");
  ASSERT_TRUE(pub);
  auto observer = make(options(graph, "observer"));
  std::string seen_node;
  std::uint64_t tick_messages = 0;
  auto sub = observer->subscribe<argraph::NodeStatus>(
      "/argraph/status", [&](const argraph::NodeStatus& s, const bus::Sample&) {
        seen_node = s.node()->str();
        EXPECT_EQ(s.pid(), getpid());
        if (!s.topics()) return;
        for (const auto* t : *s.topics())
          if (t->topic()->str() == "/tick") tick_messages = t->messages();
      });
  ASSERT_TRUE(sub) << sub.error().message;
  for (int i = 0; i < 3; ++i)
    ASSERT_TRUE(pub->build_and_publish(i, [](auto& fbb) { return argraph::CreateClock(fbb, 1); }));
  auto end = std::chrono::steady_clock::now() + 10s;
  while (tick_messages < 3 && std::chrono::steady_clock::now() < end) {
    ASSERT_TRUE(worker->spin_once(10ms));
    ASSERT_TRUE(observer->spin_once(10ms));
  }
  EXPECT_EQ(seen_node, "/worker");
  EXPECT_EQ(tick_messages, 3u);
}

TEST(NodeRuntime, LockstepAckIsPublishedAfterTheOutputsOfTheCallback) {
  std::string graph = unique_graph();
  NodeOptions o = options(graph, "stage");
  o.lockstep = true;
  auto stage = make(o);
  ASSERT_TRUE(stage);
  auto out = stage->advertise<argraph::Clock>("/out");
  ASSERT_TRUE(out);
  auto in = stage->subscribe<argraph::Clock>("/in", [&](const argraph::Clock& c, const bus::Sample& s) {
    std::this_thread::sleep_for(20ms);  // work takes time: the ack must still come after
    ASSERT_TRUE(out->build_and_publish(s.stamp_ns(), [&](auto& fbb) {
      return argraph::CreateClock(fbb, c.stamp_ns() + 1);
    }));
  });
  ASSERT_TRUE(in);

  bus::Graph g{graph};
  const auto& ack_t = msgs::type_info<argraph::LockstepAck>();
  const auto& clk_t = msgs::type_info<argraph::Clock>();
  auto acks = bus::Subscriber::create(g, "/argraph/lockstep", {std::string(ack_t.name), ack_t.schema_hash});
  auto outs = bus::Subscriber::create(g, "/out", {std::string(clk_t.name), clk_t.schema_hash});
  ASSERT_TRUE(acks && outs);
  auto feeder = bus::Publisher::create(g, "/in", {std::string(clk_t.name), clk_t.schema_hash});
  ASSERT_TRUE(feeder);

  std::thread spinner([&] { EXPECT_TRUE(stage->spin()); });
  for (std::uint64_t i = 1; i <= 5; ++i) {
    flatbuffers::FlatBufferBuilder fbb;
    fbb.Finish(argraph::CreateClock(fbb, i * 100));
    auto seq = feeder->publish_copy(std::as_bytes(std::span(fbb.GetBufferPointer(), fbb.GetSize())),
                                    std::int64_t(i * 100));
    ASSERT_TRUE(seq);
    ASSERT_TRUE(*acks->wait(10s)) << "no ack for input " << i;
    auto a = acks->take();
    ASSERT_TRUE(a && *a);
    const auto* ack = flatbuffers::GetRoot<argraph::LockstepAck>((*a)->data().data());
    EXPECT_EQ(ack->node()->str(), "/stage");
    EXPECT_EQ(ack->topic()->str(), "/in");
    EXPECT_EQ(ack->sequence(), *seq);
    EXPECT_EQ(ack->stamp_ns(), i * 100);
    // The output of that input is already there when its ack arrives.
    auto o2 = outs->take();
    ASSERT_TRUE(o2 && *o2) << "ack " << i << " arrived before the output";
    EXPECT_EQ(flatbuffers::GetRoot<argraph::Clock>((*o2)->data().data())->stamp_ns(), i * 100 + 1);
  }
  stage->request_shutdown();
  spinner.join();
}

TEST(NodeRuntime, LockstepAckOfAClockMessageComesAfterTheTimersItMadeDue) {
  std::string graph = unique_graph();
  NodeOptions o = options(graph, "ticker");
  o.lockstep = true;
  o.use_sim_time = true;
  auto node = make(o);
  ASSERT_TRUE(node);
  auto out = node->advertise<argraph::Clock>("/tick");
  ASSERT_TRUE(out);
  node->create_timer(100ms, [&] {
    std::int64_t now = node->now_ns();
    ASSERT_TRUE(out->build_and_publish(now, [&](auto& fbb) {
      return argraph::CreateClock(fbb, std::uint64_t(now));
    }));
  });
  bus::Graph g{graph};
  const auto& ack_t = msgs::type_info<argraph::LockstepAck>();
  const auto& clk_t = msgs::type_info<argraph::Clock>();
  auto acks = bus::Subscriber::create(g, "/argraph/lockstep", {std::string(ack_t.name), ack_t.schema_hash});
  auto ticks = bus::Subscriber::create(g, "/tick", {std::string(clk_t.name), clk_t.schema_hash});
  auto clock = bus::Publisher::create(g, "/clock", {std::string(clk_t.name), clk_t.schema_hash});
  ASSERT_TRUE(acks && ticks && clock);
  std::thread spinner([&] { EXPECT_TRUE(node->spin()); });
  const std::int64_t t0 = 5'000'000'000;
  int ticks_seen = 0;
  for (int i = 0; i <= 4; ++i) {
    std::int64_t t = t0 + i * 100'000'000;
    flatbuffers::FlatBufferBuilder fbb;
    fbb.Finish(argraph::CreateClock(fbb, std::uint64_t(t)));
    ASSERT_TRUE(clock->publish_copy(std::as_bytes(std::span(fbb.GetBufferPointer(), fbb.GetSize())), t));
    ASSERT_TRUE(*acks->wait(10s)) << "no ack for /clock " << i;
    auto a = acks->take();
    ASSERT_TRUE(a && *a);
    EXPECT_EQ(flatbuffers::GetRoot<argraph::LockstepAck>((*a)->data().data())->topic()->str(), "/clock");
    auto tick = ticks->take();
    ASSERT_TRUE(tick);
    if (i == 0) {
      EXPECT_FALSE(*tick) << "the first /clock only arms the timer";
    } else {
      ASSERT_TRUE(*tick) << "ack of /clock " << i << " came before the timer's output";
      EXPECT_EQ((*tick)->stamp_ns(), t);
      ++ticks_seen;
    }
  }
  node->request_shutdown();
  spinner.join();
  EXPECT_EQ(ticks_seen, 4);
}

TEST(NodeRuntime, RequestShutdownEndsSpin) {
  auto node = make(options(unique_graph()));
  auto sub = node->subscribe<argraph::Clock>("/x", [](const argraph::Clock&, const bus::Sample&) {});
  ASSERT_TRUE(sub);
  std::atomic<bool> done{false};
  std::thread t([&] {
    EXPECT_TRUE(node->spin());
    done = true;
  });
  std::this_thread::sleep_for(50ms);
  EXPECT_FALSE(done);
  node->request_shutdown();
  t.join();
  EXPECT_TRUE(done);
  EXPECT_FALSE(node->ok());
}

}  // namespace
}  // namespace argraph::node

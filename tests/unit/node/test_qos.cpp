// ARGRAPH_QOS parsing and its application to a node's publishers (in-process bus).
#include <gtest/gtest.h>
#include <unistd.h>

#include <argraph/msgs/all.h>
#include <argraph/node/node.h>
#include <argraph/node/qos.h>

namespace argraph::node {
namespace {

TEST(Qos, ParsesEveryKeyOfEveryTopic) {
  auto q = parse_qos("/a:reliability=best_effort,history=2,slots=6,slot_bytes=4096;b:history=0");
  ASSERT_TRUE(q) << q.error().message;
  ASSERT_EQ(q->size(), 2u);
  EXPECT_EQ((*q)[0].topic, "/a");
  EXPECT_EQ((*q)[0].reliability, bus::Reliability::kBestEffort);
  EXPECT_EQ((*q)[0].history_depth, 2u);
  EXPECT_EQ((*q)[0].slots, 6u);
  EXPECT_EQ((*q)[0].slot_bytes, 4096u);
  EXPECT_EQ((*q)[1].topic, "b");
  EXPECT_EQ((*q)[1].history_depth, 0u);
  EXPECT_FALSE((*q)[1].slots);
  EXPECT_FALSE((*q)[1].reliability);
  EXPECT_EQ(describe((*q)[0]), "reliability=best_effort, history=2, slots=6, slot_bytes=4096");
}

TEST(Qos, EmptyValueHasNoEntries) {
  auto q = parse_qos("");
  ASSERT_TRUE(q);
  EXPECT_TRUE(q->empty());
}

TEST(Qos, MalformedValuesAreErrorsNamingEntryAndExpectation) {
  struct Case {
    const char* value;
    const char* says;
  };
  for (Case c : {Case{"/a:history=-1", "entry 1 '/a:history=-1': history: expected an integer"},
                 Case{"/a:history=2;/b:slots=1",
                      "entry 2 '/b:slots=1': slots: expected an integer in [2, 4096]"},
                 Case{"/a:slot_bytes=0", "slot_bytes: expected an integer in [1, "},
                 Case{"/a:slot_bytes=12x", "got '12x'"}, Case{"/a:depth=3", "unknown key 'depth'"},
                 Case{"/a:history", "'history' is not key=value"},
                 Case{"/a:history=1,history=2", "key 'history' given twice"},
                 Case{"/a:history=1;/a:slots=4", "topic '/a' given twice"},
                 Case{":history=1", "empty topic"},
                 Case{"/a:reliability=maybe", "expected reliable or best_effort, got 'maybe'"},
                 Case{"/a:slots=4,history=3", "slots (4) must be at least history (3) + 2"}}) {
    auto q = parse_qos(c.value);
    ASSERT_FALSE(q) << c.value;
    EXPECT_EQ(q.error().code, Error::kInvalidArgument);
    EXPECT_NE(q.error().message.find(c.says), std::string::npos)
        << c.value << ": " << q.error().message;
    EXPECT_NE(q.error().message.find("ARGRAPH_QOS"), std::string::npos);
  }
}

NodeOptions options(const std::string& graph) {
  NodeOptions o;
  o.name = "n";
  o.ns = "/cam";
  o.graph = graph;
  o.status_period = std::chrono::milliseconds(0);
  o.handle_signals = false;
  o.log_level = "off";
  o.remaps.push_back({"out", "/renamed"});
  return o;
}

std::optional<bus::TopicInfo> info(const std::string& graph, const std::string& topic) {
  auto topics = bus::list_topics(bus::Graph{graph});
  if (!topics) return std::nullopt;
  for (const auto& t : *topics)
    if (t.topic == topic) return t;
  return std::nullopt;
}

TEST(Qos, OverrideMatchesTheResolvedTopicAndWinsOverTheCodesOptions) {
  const std::string graph = "qosut" + std::to_string(getpid());
  NodeOptions o = options(graph);
  auto q = parse_qos("out:history=2,slots=5;image:slot_bytes=2048");  // relative, remapped
  ASSERT_TRUE(q);
  o.qos = *q;
  auto n = Node::create(o);
  ASSERT_TRUE(n) << n.error().message;
  bus::TopicOptions code;
  code.slots = 32;
  code.slot_bytes = 8192;
  auto a = (*n)->advertise<argraph::Clock>("out", code);
  auto b = (*n)->advertise<argraph::Clock>("image", code);
  auto c = (*n)->advertise<argraph::Clock>("other", code);
  ASSERT_TRUE(a && b && c);
  auto ia = info(graph, "/renamed");
  auto ib = info(graph, "/cam/image");
  auto ic = info(graph, "/cam/other");
  ASSERT_TRUE(ia && ib && ic);
  EXPECT_EQ(ia->history_depth, 2u);
  EXPECT_EQ(ia->slots, 5u);
  EXPECT_EQ(ia->slot_bytes, 8192u);
  EXPECT_EQ(ib->slots, 32u);
  EXPECT_EQ(ib->slot_bytes, 2048u);
  EXPECT_EQ(ic->slots, 32u);
  EXPECT_EQ(ic->slot_bytes, 8192u);
}

TEST(Qos, OverrideThatDoesNotFitTheCodesOptionsFailsAtAdvertiseNamingIt) {
  const std::string graph = "qosut" + std::to_string(getpid()) + "b";
  NodeOptions o = options(graph);
  o.qos = *parse_qos("/cam/x:history=20");  // the code's 16 slots cannot keep 20
  auto n = Node::create(o);
  ASSERT_TRUE(n);
  auto p = (*n)->advertise<argraph::Clock>("x");
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, Error::kInvalidArgument);
  EXPECT_NE(p.error().message.find("QoS history=20"), std::string::npos) << p.error().message;
  EXPECT_NE(p.error().message.find("history_depth (20) + 2"), std::string::npos)
      << p.error().message;
}

TEST(Qos, OverrideIsNotSilentlyReplacedByAnExistingSegmentsOptions) {
  const std::string graph = "qosut" + std::to_string(getpid()) + "c";
  auto other = bus::Publisher::create(bus::Graph{graph}, "/cam/x", {"argraph.Clock", 0});
  ASSERT_TRUE(other);
  NodeOptions o = options(graph);
  o.qos = *parse_qos("x:slots=6");
  auto n = Node::create(o);
  ASSERT_TRUE(n);
  auto p = (*n)->advertise_raw("x", {"argraph.Clock", 0});
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, Error::kBus);
  EXPECT_NE(p.error().message.find("cannot publish on /cam/x with QoS slots=6"), std::string::npos)
      << p.error().message;
}

TEST(Qos, TwoEntriesForOneResolvedTopicAreAnError) {
  NodeOptions o = options("qosut" + std::to_string(getpid()) + "d");
  o.qos = *parse_qos("out:slots=4;/renamed:slots=6");
  auto n = Node::create(o);
  ASSERT_FALSE(n);
  EXPECT_NE(n.error().message.find("both resolve to /renamed"), std::string::npos)
      << n.error().message;
}

}  // namespace
}  // namespace argraph::node

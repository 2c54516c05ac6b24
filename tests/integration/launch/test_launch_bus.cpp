// Launch tests with real bus nodes (nodes/relay and launch_echo): messages flow through a
// launched graph, a node swapped by an argument speaks the same topics, and no segment is
// left behind, even when the launcher is SIGKILLed.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstring>

#include <gtest/gtest.h>

#include <argraph/bus/bus.h>

#include "launcher_process.h"

namespace argraph::launch::testing {
namespace {
using namespace std::chrono_literals;

std::string unique_graph(const char* what) {
  return std::string("launch_it_") + what + "_" + std::to_string(getpid());
}

std::vector<std::string> topics_of(const std::string& graph) {
  std::vector<std::string> names;
  auto topics = bus::list_topics(bus::Graph{graph});
  if (topics) {
    for (const auto& t : *topics) names.push_back(t.topic);
  }
  return names;
}

/// Publishes on /src until a message comes out of /dst; true when one did.
bool message_flows(const std::string& graph, double timeout_s) {
  bus::Graph g{graph};
  auto pub = bus::Publisher::create(g, "/src", bus::TypeId{"test.Bytes", 1});
  auto sub = bus::Subscriber::create(g, "/dst", bus::TypeId{});
  if (!pub || !sub) return false;
  const char payload[] = "through the graph";
  const std::int64_t deadline = steady_now_ns() + std::int64_t(timeout_s * 1e9);
  while (steady_now_ns() < deadline) {
    auto bytes = std::as_bytes(std::span(payload, sizeof payload));
    if (!pub->publish_copy(bytes, wall_now_ns())) return false;
    if (auto ready = sub->wait(100ms); ready && *ready) {
      auto s = sub->take();
      if (s && *s && (*s)->data().size() == sizeof payload &&
          std::memcmp((*s)->data().data(), payload, sizeof payload) == 0) {
        return true;
      }
    }
  }
  return false;
}

bool no_topics_within(const std::string& graph, double timeout_s) {
  const std::int64_t deadline = steady_now_ns() + std::int64_t(timeout_s * 1e9);
  while (steady_now_ns() < deadline) {
    if (topics_of(graph).empty()) return true;
    usleep(50000);
  }
  return topics_of(graph).empty();
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += x + " ";
  return s;
}

TEST(LaunchBus, LaunchedRelayChainCarriesMessagesAndLeavesNoSegments) {
  const std::string graph = unique_graph("chain");
  LauncherProcess l({graphs_dir() + "/relay_chain.yaml", "graph:=" + graph});
  ASSERT_TRUE(l.wait_for("started node 'second'", 30)) << l.output();
  EXPECT_TRUE(message_flows(graph, 30)) << l.output();
  kill(l.pid(), SIGTERM);
  ASSERT_EQ(l.wait_exit(60), 0) << l.output();
  EXPECT_TRUE(no_topics_within(graph, 10)) << join(topics_of(graph));
}

TEST(LaunchBus, SwappingRelayForAnotherExecutableKeepsTheTopicsFlowing) {
  const std::string graph = unique_graph("swap");
  LauncherProcess l(
      {graphs_dir() + "/relay_chain.yaml", "graph:=" + graph, "first_exec:=launch_echo"});
  ASSERT_TRUE(l.wait_for("^\\[first\\] echo ready", 30)) << l.output();
  EXPECT_TRUE(message_flows(graph, 30)) << l.output();
  EXPECT_TRUE(l.wait_for("^\\[first\\] echo forwarded 1$", 10)) << l.output();
  kill(l.pid(), SIGINT);
  ASSERT_EQ(l.wait_exit(60), 0) << l.output();
  EXPECT_TRUE(no_topics_within(graph, 10)) << join(topics_of(graph));
}

TEST(LaunchBus, NodeKilledAfterGraceLeavesNoSegmentsBehind) {
  const std::string graph = unique_graph("grace");
  LauncherProcess l({graphs_dir() + "/stubborn_echo.yaml", "graph:=" + graph, "--grace", "0.5"});
  ASSERT_TRUE(l.wait_for("^\\[echo\\] echo ready", 30)) << l.output();
  ASSERT_FALSE(topics_of(graph).empty()) << "the echo node owns its topics";
  kill(l.pid(), SIGTERM);
  EXPECT_EQ(l.wait_exit(60), 1) << "a node that needed SIGKILL fails the graph\n" << l.output();
  EXPECT_TRUE(topics_of(graph).empty()) << "left behind: " << join(topics_of(graph));
}

TEST(LaunchBus, SigkillOfLauncherLeavesNoOrphanAndNoSegments) {
  const std::string graph = unique_graph("kill");
  LauncherProcess l({graphs_dir() + "/stubborn_echo.yaml", "graph:=" + graph, "--grace", "0.5"});
  auto ready = l.wait_for("^\\[echo\\] echo ready pid=([0-9]+)", 30);
  ASSERT_TRUE(ready) << l.output();
  pid_t echo = static_cast<pid_t>(std::stol(ready->text.substr(ready->text.find("pid=") + 4)));
  ASSERT_FALSE(topics_of(graph).empty()) << "the echo node owns its topics";
  kill(l.pid(), SIGKILL);
  EXPECT_EQ(l.wait_exit(30), -SIGKILL);
  EXPECT_TRUE(wait_gone(echo, 20)) << "the echo node (ignores SIGTERM) survived the launcher";
  EXPECT_TRUE(no_topics_within(graph, 10)) << "left behind: " << join(topics_of(graph));
}

}  // namespace
}  // namespace argraph::launch::testing

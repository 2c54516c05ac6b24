// bag_player: `argraph bag play` as a node, so that launch files can start it (and stop the
// graph when it is done: required: true). Parameters mirror the command's flags.
#include <set>
#include <thread>

#include <argraph/msgs/NodeStatus_generated.h>

#include <argraph/bag/player.h>
#include <argraph/node/start.h>
#include <spdlog/spdlog.h>

using namespace argraph;

int main(int argc, char** argv) {
  node::Params params;
  params.declare_string("file", "", "MCAP file to play");
  params.declare_double("rate", 1.0, "speed factor", {1e-3, 1e3});
  params.declare_bool("loop", false, "start again at the end");
  params.declare_string_list("topics", {}, "only these recorded topics (empty: all)");
  params.declare_bool("clock", false, "publish log time on /clock");
  params.declare_bool("lockstep", false, "send each message when the graph is idle again");
  params.declare_double("lockstep_timeout_s", 30, "longest wait for the graph per message",
                        {0.01, 3600});
  params.declare_double("wait_for_subscribers_s", 10, "wait this long for subscribers first",
                        {0, 3600});
  params.declare_string_list(
      "wait_for_nodes", {},
      "before playing, wait until each of these nodes "
      "(full names) reports on /argraph/status, i.e. is set up and spinning");
  params.declare_double("start_s", 0, "skip this many seconds of the file", {0, 1e9});
  params.declare_double("duration_s", -1, "play at most this many seconds (<0: all)");
  params.declare_int("spin_us", bag::PlayerOptions{}.spin_before.count(),
                     "timed mode: sleep until this long before each message, then spin to it, us",
                     {0, 1000000});
  params.declare_int("realtime_priority", bag::PlayerOptions{}.realtime_priority,
                     "timed mode: wait and publish SCHED_FIFO at this priority (0: normal "
                     "scheduling; refused by the system: a warning, then normal)",
                     {0, 99});
  auto started = node::start_node(argc, argv, "bag_player", std::move(params),
                                  "Replays an MCAP file on the bus (lockstep optional)");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  const node::Params& p = n.params();
  bag::PlayerOptions o;
  o.path = p.get_string("file");
  o.rate = p.get_double("rate");
  o.loop = p.get_bool("loop");
  o.topics = p.get_string_list("topics");
  o.clock = p.get_bool("clock");
  o.lockstep = p.get_bool("lockstep");
  o.lockstep_timeout =
      std::chrono::milliseconds(std::int64_t(1000 * p.get_double("lockstep_timeout_s")));
  o.wait_for_subscribers =
      std::chrono::milliseconds(std::int64_t(1000 * p.get_double("wait_for_subscribers_s")));
  o.start_s = p.get_double("start_s");
  o.duration_s = p.get_double("duration_s");
  o.spin_before = std::chrono::microseconds(p.get_int("spin_us"));
  o.realtime_priority = int(p.get_int("realtime_priority"));
  o.graph = n.graph();
  // Nodes report on /argraph/status only once their executor spins, so every subscription
  // they make during set-up exists by then: a lockstep replay counts all of them.
  std::set<std::string> waiting(p.get_string_list("wait_for_nodes").begin(),
                                p.get_string_list("wait_for_nodes").end());
  auto status = n.subscribe<argraph::NodeStatus>(
      node::kStatusTopic, [&](const argraph::NodeStatus& st, const bus::Sample&) {
        if (st.node()) waiting.erase(st.node()->str());
      });
  if (!status) return n.log().error("{}", status.error().message), 1;
  const auto deadline = std::chrono::steady_clock::now() + o.wait_for_subscribers;
  while (!waiting.empty() && n.ok() && std::chrono::steady_clock::now() < deadline) {
    (void)n.spin_once(std::chrono::milliseconds(50));
  }
  if (!waiting.empty()) {
    std::string names;
    for (const auto& w : waiting) names += " " + w;
    return n.log().error("nodes never reported on /argraph/status:{}", names), 1;
  }
  auto player = bag::Player::create(o);
  if (!player) return n.log().error("{}", player.error().message), 1;
  std::atomic<bool> stop{false}, done{false};
  bag::BagResult<bag::PlayReport> report = bag::PlayReport{};
  std::thread t([&] {
    report = player->run(&stop, [&](const bag::PlayProgress& pr) {
      n.log().debug("{:.2f}/{:.2f} s, {} messages", pr.position_s, pr.total_s, pr.messages);
    });
    done = true;
  });
  while (!done && n.ok()) (void)n.spin_once(std::chrono::milliseconds(100));
  stop = true;
  t.join();
  if (!report) return n.log().error("{}", report.error().message), 1;
  if (!report->realtime_refused.empty()) {
    n.log().warn("{}; replayed with normal scheduling", report->realtime_refused);
  }
  n.log().info("played {} messages in {:.2f} s (lockstep wait mean {:.0f} us, max {:.0f} us)",
               report->messages, report->wall_s, report->lockstep_wait_mean_us,
               report->lockstep_wait_max_us);
  return 0;
}

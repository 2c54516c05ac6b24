// argraph node list: the nodes of a graph, from their /argraph/status messages.
#include <signal.h>
#include <time.h>

#include <cstdio>
#include <map>
#include <string>

#include <CLI/CLI.hpp>

#include <argraph/bus/bus.h>
#include <argraph/core/time.h>
#include <argraph/msgs/NodeStatus_generated.h>
#include <argraph/msgs/types.h>
#include <argraph/node/node.h>
#include <argraph/node/params.h>
#include <argraph/node/shutdown.h>

#include "command.h"

namespace {

using namespace argraph;

struct Seen {
  std::string node;
  int pid = 0;
  std::string state;
  std::string last_error;
  double mean_callback_ms = 0;
  std::vector<std::string> topics;  // "pub /a (type) 12 msgs 30.0 Hz drops 0 errors 0"
  std::string topics_json;
};

int node_list(const bus::Graph& g, double window_s, bool verbose, bool json) {
  node::install_shutdown_handlers();
  const msgs::TypeInfo& ti = msgs::type_info<argraph::NodeStatus>();
  bus::SubscriberOptions so;
  so.history = 64;
  auto sub = bus::Subscriber::create(g, node::kStatusTopic, {std::string(ti.name), ti.schema_hash}, so);
  if (!sub) {
    std::fprintf(stderr, "argraph node list: %s\n", sub.error().message.c_str());
    return 1;
  }
  std::map<std::string, Seen> nodes;
  std::int64_t end = steady_now_ns() + std::int64_t(window_s * 1e9);
  while (!node::shutdown_requested() && steady_now_ns() < end) {
    auto w = sub->wait(std::chrono::milliseconds(50));
    if (!w) break;
    for (;;) {
      auto s = sub->take();
      if (!s || !*s) break;
      auto data = (**s).data();
      flatbuffers::Verifier v(reinterpret_cast<const std::uint8_t*>(data.data()), data.size());
      if (!v.VerifyBuffer<argraph::NodeStatus>(nullptr)) continue;
      const auto* st = flatbuffers::GetRoot<argraph::NodeStatus>(data.data());
      Seen n;
      n.node = st->node() ? st->node()->str() : "?";
      n.pid = st->pid();
      n.state = argraph::EnumNameNodeState(st->state());
      n.last_error = st->last_error() ? st->last_error()->str() : "";
      n.mean_callback_ms = st->mean_callback_ms();
      if (st->topics()) {
        for (const auto* t : *st->topics()) {
          bool is_pub = t->direction() == argraph::TopicDirection::PUBLISH;
          char line[512];
          std::snprintf(line, sizeof line, "%s %s (%s) %llu msgs %.1f Hz drops %llu errors %llu",
                        is_pub ? "pub" : "sub", t->topic() ? t->topic()->c_str() : "?",
                        t->type_name() ? t->type_name()->c_str() : "",
                        static_cast<unsigned long long>(t->messages()), t->rate_hz(),
                        static_cast<unsigned long long>(t->drops()),
                        static_cast<unsigned long long>(t->errors()));
          n.topics.push_back(line);
          char js[1024];
          std::snprintf(js, sizeof js,
                        "%s{\"topic\":%s,\"type\":%s,\"direction\":\"%s\",\"messages\":%llu,"
                        "\"rate_hz\":%.3f,\"drops\":%llu,\"errors\":%llu}",
                        n.topics_json.empty() ? "" : ",",
                        node::json_quote(t->topic() ? t->topic()->str() : "").c_str(),
                        node::json_quote(t->type_name() ? t->type_name()->str() : "").c_str(),
                        is_pub ? "publish" : "subscribe",
                        static_cast<unsigned long long>(t->messages()), t->rate_hz(),
                        static_cast<unsigned long long>(t->drops()),
                        static_cast<unsigned long long>(t->errors()));
          n.topics_json += js;
        }
      }
      nodes[n.node + "#" + std::to_string(n.pid)] = std::move(n);
    }
  }
  if (!json) std::printf("%-32s %8s %-9s %10s  %s\n", "NODE", "PID", "STATE", "CB_MS", "LAST_ERROR");
  for (const auto& [key, n] : nodes) {
    bool alive = n.pid > 0 && kill(n.pid, 0) == 0;
    if (n.state == "STOPPING" || !alive) continue;  // gone
    if (json) {
      std::printf("{\"node\":%s,\"pid\":%d,\"state\":\"%s\",\"mean_callback_ms\":%.3f,"
                  "\"last_error\":%s,\"topics\":[%s]}\n",
                  node::json_quote(n.node).c_str(), n.pid, n.state.c_str(), n.mean_callback_ms,
                  node::json_quote(n.last_error).c_str(), n.topics_json.c_str());
      continue;
    }
    std::printf("%-32s %8d %-9s %10.3f  %s\n", n.node.c_str(), n.pid, n.state.c_str(),
                n.mean_callback_ms, n.last_error.c_str());
    if (verbose)
      for (const auto& t : n.topics) std::printf("    %s\n", t.c_str());
  }
  return 0;
}

int node_main(int argc, char** argv) {
  CLI::App app{"The nodes of a graph, from their /argraph/status messages.", argv[0]};
  std::string graph;
  app.add_option("--graph", graph, "graph name (default: ARGRAPH_GRAPH or 'default')");
  app.require_subcommand(1);
  auto* list = app.add_subcommand("list", "list running nodes (listens to /argraph/status)");
  double window_s = 1.5;
  bool verbose = false, json = false;
  list->add_option("--window", window_s, "seconds to listen (status comes once a second)");
  list->add_flag("--verbose,-v", verbose, "also list each node's topics");
  list->add_flag("--json", json, "one JSON object per node");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  bus::Graph g = graph.empty() ? bus::Graph::from_environment() : bus::Graph{graph};
  return node_list(g, window_s, verbose, json);
}

}  // namespace

ARGRAPH_COMMAND("node", "list the running nodes of a graph", node_main);

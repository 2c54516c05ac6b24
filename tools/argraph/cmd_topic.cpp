// argraph topic list|echo|hz|pub: look at and feed topics of a graph.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <argraph/bus/bus.h>
#include <argraph/core/time.h>
#include <argraph/msgs/types.h>
#include <argraph/node/node.h>
#include <argraph/node/reflect.h>
#include <argraph/node/shutdown.h>

#include "command.h"

namespace {

using namespace argraph;

bus::Graph graph_of(const std::string& name) {
  return name.empty() ? bus::Graph::from_environment() : bus::Graph{name};
}

void sleep_ms(int ms) {
  timespec ts{ms / 1000, long(ms % 1000) * 1000000L};
  nanosleep(&ts, nullptr);
}

// Waits until the topic's segment exists (so that subscribing does not create it with
// default options). timeout_s <= 0 waits until a signal.
std::optional<bus::TopicInfo> wait_for_topic(const bus::Graph& g, const std::string& topic,
                                             double timeout_s) {
  std::int64_t end = steady_now_ns() + std::int64_t(timeout_s * 1e9);
  while (!node::shutdown_requested()) {
    if (auto topics = bus::list_topics(g)) {
      for (const auto& t : *topics)
        if (t.topic == topic) return t;
    }
    if (timeout_s > 0 && steady_now_ns() > end) break;
    sleep_ms(50);
  }
  return std::nullopt;
}

int cli_exit(CLI::App& app, const CLI::ParseError& e) {
  int rc = app.exit(e);
  return rc == 0 ? 0 : 2;
}

// ---- list ------------------------------------------------------------------------------

int topic_list(const bus::Graph& g, double window_s, bool json) {
  auto first = bus::list_topics(g);
  if (!first) {
    std::fprintf(stderr, "argraph topic list: %s\n", first.error().message.c_str());
    return 1;
  }
  std::map<std::string, double> rate;
  if (window_s > 0) {
    std::int64_t t0 = steady_now_ns();
    sleep_ms(int(window_s * 1000));
    auto second = bus::list_topics(g);
    double dt = double(steady_now_ns() - t0) * 1e-9;
    if (second) {
      for (const auto& b : *second) {
        for (const auto& a : *first)
          if (a.topic == b.topic && b.last_sequence >= a.last_sequence)
            rate[b.topic] = double(b.last_sequence - a.last_sequence) / dt;
      }
      first = std::move(second);
    }
  }
  std::sort(first->begin(), first->end(), [](auto& a, auto& b) { return a.topic < b.topic; });
  if (!json) std::printf("%-36s %-28s %4s %4s %10s\n", "TOPIC", "TYPE", "PUBS", "SUBS", "RATE_HZ");
  for (const auto& t : *first) {
    std::string type = t.type.name.empty() ? "(bytes)" : t.type.name;
    auto r = rate.find(t.topic);
    if (json) {
      std::printf("{\"topic\":%s,\"type\":%s,\"publishers\":%u,\"subscribers\":%u,"
                  "\"slot_bytes\":%zu,\"slots\":%u,\"history_depth\":%u,\"last_sequence\":%llu,"
                  "\"rate_hz\":%s}\n",
                  node::json_quote(t.topic).c_str(), node::json_quote(t.type.name).c_str(),
                  t.publishers, t.subscribers, t.slot_bytes, t.slots, t.history_depth,
                  static_cast<unsigned long long>(t.last_sequence),
                  r == rate.end() ? "null" : std::to_string(r->second).c_str());
    } else {
      std::string rs = "-";
      if (r != rate.end()) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.1f", r->second);
        rs = buf;
      }
      std::printf("%-36s %-28s %4u %4u %10s\n", t.topic.c_str(), type.c_str(), t.publishers,
                  t.subscribers, rs.c_str());
    }
  }
  return 0;
}

// ---- echo ------------------------------------------------------------------------------

struct EchoArgs {
  std::string topic;
  std::uint64_t count = 0;
  bool json = false;
  double timeout_s = 0;
  std::uint32_t history = 1;
  std::size_t max_elements = 32;
};

int topic_echo(const bus::Graph& g, const EchoArgs& a) {
  node::install_shutdown_handlers();
  auto info = wait_for_topic(g, a.topic, a.timeout_s);
  if (!info) {
    if (node::shutdown_requested()) return 0;
    std::fprintf(stderr, "argraph topic echo: topic %s does not exist in graph '%s'\n",
                 a.topic.c_str(), g.name.c_str());
    return 1;
  }
  bus::SubscriberOptions so;
  so.history = a.history;
  auto sub = bus::Subscriber::create(g, a.topic, bus::TypeId{}, so);
  if (!sub) {
    std::fprintf(stderr, "argraph topic echo: %s\n", sub.error().message.c_str());
    return 1;
  }
  node::JsonOptions jo;
  jo.max_elements = a.max_elements;
  jo.indent = a.json ? 0 : 2;
  std::uint64_t shown = 0;
  std::int64_t end = steady_now_ns() + std::int64_t(a.timeout_s * 1e9);
  while (!node::shutdown_requested() && (a.count == 0 || shown < a.count)) {
    if (a.timeout_s > 0 && steady_now_ns() > end) {
      std::fprintf(stderr, "argraph topic echo: timed out after %llu messages\n",
                   static_cast<unsigned long long>(shown));
      return 1;
    }
    auto w = sub->wait(std::chrono::milliseconds(100));
    if (!w) {
      std::fprintf(stderr, "argraph topic echo: %s\n", w.error().message.c_str());
      return 1;
    }
    for (;;) {
      auto s = sub->take();
      if (!s || !*s) break;
      const bus::Sample& sample = **s;
      bus::TypeId type = sub->type();
      std::string body;
      if (const msgs::TypeInfo* ti = msgs::find_type(type.name)) {
        auto j = node::message_to_json(*ti, sample.data(), jo);
        if (!j) {
          std::fprintf(stderr, "argraph topic echo: %s sequence %llu: %s, skipped\n",
                       a.topic.c_str(), static_cast<unsigned long long>(sample.sequence()),
                       j.error().message.c_str());
          continue;
        }
        body = std::move(*j);
      } else {
        body = "\"<" + std::to_string(sample.data().size()) + " bytes>\"";
      }
      if (a.json) {
        std::printf("{\"topic\":%s,\"type\":%s,\"sequence\":%llu,\"stamp_ns\":%lld,"
                    "\"publish_ns\":%lld,\"msg\":%s}\n",
                    node::json_quote(a.topic).c_str(), node::json_quote(type.name).c_str(),
                    static_cast<unsigned long long>(sample.sequence()),
                    static_cast<long long>(sample.stamp_ns()),
                    static_cast<long long>(sample.publish_ns()), body.c_str());
      } else {
        std::printf("--- %s #%llu stamp_ns %lld (%s)\n%s\n", a.topic.c_str(),
                    static_cast<unsigned long long>(sample.sequence()),
                    static_cast<long long>(sample.stamp_ns()), type.name.c_str(), body.c_str());
      }
      std::fflush(stdout);
      if (a.count && ++shown >= a.count) break;
      if (!a.count) ++shown;
    }
  }
  return 0;
}

// ---- hz --------------------------------------------------------------------------------

int topic_hz(const bus::Graph& g, const std::string& topic, std::size_t window,
             std::uint64_t reports, double timeout_s) {
  node::install_shutdown_handlers();
  auto info = wait_for_topic(g, topic, timeout_s);
  if (!info) {
    if (node::shutdown_requested()) return 0;
    std::fprintf(stderr, "argraph topic hz: topic %s does not exist\n", topic.c_str());
    return 1;
  }
  auto sub = bus::Subscriber::create(g, topic, bus::TypeId{});
  if (!sub) {
    std::fprintf(stderr, "argraph topic hz: %s\n", sub.error().message.c_str());
    return 1;
  }
  std::vector<std::int64_t> stamps;  // publish_ns of the last `window` + 1 messages
  std::uint64_t printed = 0;
  std::int64_t next_report = steady_now_ns() + 1000000000;
  while (!node::shutdown_requested() && (reports == 0 || printed < reports)) {
    auto w = sub->wait(std::chrono::milliseconds(100));
    if (!w) {
      std::fprintf(stderr, "argraph topic hz: %s\n", w.error().message.c_str());
      return 1;
    }
    for (;;) {
      auto s = sub->take();
      if (!s || !*s) break;
      stamps.push_back((**s).publish_ns());
      if (stamps.size() > window + 1) stamps.erase(stamps.begin());
    }
    if (steady_now_ns() < next_report) continue;
    next_report += 1000000000;
    if (stamps.size() < 2) {
      std::printf("no new messages\n");
    } else {
      double sum = 0, sum2 = 0, mn = 1e300, mx = 0;
      for (std::size_t i = 1; i < stamps.size(); ++i) {
        double d = double(stamps[i] - stamps[i - 1]) * 1e-9;
        sum += d;
        sum2 += d * d;
        mn = std::min(mn, d);
        mx = std::max(mx, d);
      }
      double n = double(stamps.size() - 1);
      double mean = sum / n;
      double sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
      std::printf("average rate: %.3f Hz\n  min: %.6fs max: %.6fs std dev: %.6fs window: %zu\n",
                  mean > 0 ? 1.0 / mean : 0.0, mn, mx, sd, stamps.size() - 1);
    }
    std::fflush(stdout);
    ++printed;
  }
  return 0;
}

// ---- pub -------------------------------------------------------------------------------

struct PubArgs {
  std::string topic, type, json;
  double rate_hz = 0;
  std::uint64_t count = 0;  // 0: 1 without --rate, unbounded with it
  std::uint32_t wait_subscribers = 0;
  double wait_timeout_s = 10;
  std::uint32_t history = 0;
  std::size_t slot_bytes = 1 << 20;
};

int topic_pub(const bus::Graph& g, const PubArgs& a) {
  node::install_shutdown_handlers();
  const msgs::TypeInfo* ti = msgs::find_type(a.type);
  if (!ti) {
    std::string known;
    for (const auto* t : msgs::all_types()) {
      if (!known.empty()) known += ", ";
      known += t->name;
    }
    std::fprintf(stderr, "argraph topic pub: unknown type '%s' (known: %s)\n", a.type.c_str(),
                 known.c_str());
    return 2;
  }
  auto bytes = node::message_from_json(*ti, a.json);
  if (!bytes) {
    std::fprintf(stderr, "argraph topic pub: %s\n", bytes.error().message.c_str());
    return 2;
  }
  bus::TopicOptions to;
  to.history_depth = a.history;
  to.slot_bytes = std::max(a.slot_bytes, bytes->size());
  to.slots = std::max<std::uint32_t>(16, a.history + 4);
  to.adopt_existing = true;
  auto pub = node::open_publisher(g, a.topic, {std::string(ti->name), ti->schema_hash}, to, {});
  if (!pub) {
    std::fprintf(stderr, "argraph topic pub: %s\n", pub.error().message.c_str());
    return 1;
  }
  if (a.wait_subscribers > 0) {
    std::int64_t end = steady_now_ns() + std::int64_t(a.wait_timeout_s * 1e9);
    while (pub->subscriber_count() < a.wait_subscribers) {
      if (node::shutdown_requested()) return 0;
      if (steady_now_ns() > end) {
        std::fprintf(stderr, "argraph topic pub: %u subscriber(s) on %s after %.1f s, wanted %u\n",
                     pub->subscriber_count(), a.topic.c_str(), a.wait_timeout_s,
                     a.wait_subscribers);
        return 1;
      }
      sleep_ms(20);
    }
  }
  std::uint64_t count = a.count ? a.count : (a.rate_hz > 0 ? 0 : 1);
  std::int64_t period = a.rate_hz > 0 ? std::int64_t(1e9 / a.rate_hz) : 0;
  std::int64_t next = steady_now_ns();
  auto span = std::as_bytes(std::span(*bytes));
  for (std::uint64_t i = 0; (count == 0 || i < count) && !node::shutdown_requested(); ++i) {
    if (period > 0) {
      std::int64_t now = steady_now_ns();
      if (next > now) {
        timespec ts{time_t((next - now) / 1000000000), long((next - now) % 1000000000)};
        nanosleep(&ts, nullptr);
      }
      next += period;
    }
    auto seq = pub->publish_copy(span, wall_now_ns());
    if (!seq) {
      std::fprintf(stderr, "argraph topic pub: %s\n", seq.error().message.c_str());
      return 1;
    }
  }
  return 0;
}

int topic_main(int argc, char** argv) {
  CLI::App app{"Look at and feed the topics of a graph.", argv[0]};
  std::string graph;
  app.add_option("--graph", graph, "graph name (default: ARGRAPH_GRAPH or 'default')");
  app.require_subcommand(1);

  auto* list = app.add_subcommand("list", "list topics: type, publishers, subscribers, rate");
  double window_s = 1.0;
  bool list_json = false;
  list->add_option("--window", window_s, "seconds between the two samples of the rate (0: none)");
  list->add_flag("--json", list_json, "one JSON object per topic");

  auto* echo = app.add_subcommand("echo", "print messages decoded through their schema");
  EchoArgs ea;
  echo->add_option("topic", ea.topic, "topic name")->required();
  echo->add_option("--count,-n", ea.count, "exit after N messages (0: until Ctrl-C)");
  echo->add_flag("--json", ea.json, "one JSON object per line: topic, type, sequence, stamps, msg");
  echo->add_option("--timeout", ea.timeout_s, "give up after S seconds (exit 1; 0: never)");
  echo->add_option("--history", ea.history, "also show up to N messages kept for late joiners");
  echo->add_option("--max-elements", ea.max_elements, "summarise longer scalar vectors");

  auto* hz = app.add_subcommand("hz", "measure the publish rate of a topic");
  std::string hz_topic;
  std::size_t hz_window = 100;
  std::uint64_t hz_reports = 0;
  double hz_timeout = 0;
  hz->add_option("topic", hz_topic, "topic name")->required();
  hz->add_option("--window,-w", hz_window, "messages in the rate window");
  hz->add_option("--count,-n", hz_reports, "exit after N reports (0: until Ctrl-C)");
  hz->add_option("--timeout", hz_timeout, "seconds to wait for the topic to exist (0: forever)");

  auto* pub = app.add_subcommand("pub", "publish a message given as JSON");
  PubArgs pa;
  pub->add_option("topic", pa.topic, "topic name")->required();
  pub->add_option("type", pa.type, "message type, e.g. argraph.Clock")->required();
  pub->add_option("json", pa.json, "message as JSON, e.g. '{stamp_ns: 5}'")->required();
  pub->add_option("--rate,-r", pa.rate_hz, "publish repeatedly at HZ");
  pub->add_option("--count,-n", pa.count, "publish N times (default 1, or forever with --rate)");
  pub->add_option("--wait-subscribers", pa.wait_subscribers,
                  "first wait until N subscribers are attached");
  pub->add_option("--wait-timeout", pa.wait_timeout_s, "seconds for --wait-subscribers");
  pub->add_option("--history", pa.history, "history depth when this creates the topic");
  pub->add_option("--slot-bytes", pa.slot_bytes, "slot size when this creates the topic");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return cli_exit(app, e);
  }
  bus::Graph g = graph_of(graph);
  if (*list) return topic_list(g, window_s, list_json);
  if (*echo) return topic_echo(g, ea);
  if (*hz) return topic_hz(g, hz_topic, std::max<std::size_t>(hz_window, 1), hz_reports, hz_timeout);
  return topic_pub(g, pa);
}

}  // namespace

ARGRAPH_COMMAND("topic", "list, echo, hz and pub topics", topic_main);

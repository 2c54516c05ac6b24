// argraph bag: record, play, info and recover MCAP files (thin front end over libs/bag).
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cinttypes>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bag/player.h>
#include <argraph/bag/recorder.h>
#include <argraph/core/time.h>

#include "command.h"

namespace {

using namespace argraph;

std::atomic<bool> g_stop{false};

void on_signal(int) { g_stop.store(true); }

void install_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: blocking waits return early
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bus::Graph graph_of(const std::string& name) {
  return name.empty() ? bus::Graph::from_environment() : bus::Graph{name};
}

int record(const std::vector<std::string>& args_in, const std::string& prog) {
  CLI::App app{"Record bus topics to an MCAP file (reliably; Ctrl-C closes it cleanly).", prog};
  std::string out, compression = "lz4", graph;
  std::vector<std::string> topics;
  bool all = false, lockstep = false, quiet = false;
  std::uint64_t chunk = 4u << 20;
  double min_saving = bag::WriterOptions{}.lz4_min_saving;
  app.add_option("-o,--output", out, "output FILE.mcap")->required();
  app.add_option("topics", topics, "topics to record");
  app.add_flag("--all,-a", all, "record every topic, also those that appear later");
  app.add_option("--compression", compression, "zstd, lz4 or none")
      ->check(CLI::IsMember({"zstd", "lz4", "none"}));
  app.add_option("--chunk-size", chunk, "uncompressed bytes per chunk")->check(CLI::PositiveNumber);
  app.add_option("--lz4-min-saving", min_saving,
                 "lz4 early abort: a 256 KiB slice that lz4 shrinks by less than this fraction "
                 "stores the next 2 MiB raw (0: compress everything)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.99));
  app.add_flag("--lockstep", lockstep, "ack every message on /argraph/lockstep (lockstep replay)");
  app.add_option("--graph", graph, "graph name (default: ARGRAPH_GRAPH or 'default')");
  app.add_flag("--quiet,-q", quiet, "print only errors");
  std::vector<std::string> args(args_in.rbegin(), args_in.rend());
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (topics.empty() && !all) {
    std::fprintf(stderr, "argraph bag record: give TOPIC... or --all\n");
    return 2;
  }
  bag::RecorderOptions ro;
  ro.output_path = out;
  ro.topics = topics;
  ro.all = all;
  ro.writer.compression = *bag::parse_compression(compression);
  ro.writer.chunk_size_bytes = chunk;
  ro.writer.lz4_min_saving = min_saving;
  ro.lockstep = lockstep;
  ro.node_name = "/argraph_bag_record_" + std::to_string(::getpid());
  ro.graph = graph_of(graph);
  install_signals();
  auto rec = bag::Recorder::create(ro);
  if (!rec) {
    std::fprintf(stderr, "argraph bag record: %s\n", rec.error().message.c_str());
    return 1;
  }
  if (!quiet) {
    std::fprintf(stderr, "recording %s to %s (%s); Ctrl-C to stop\n",
                 all ? "all topics" : (std::to_string(topics.size()) + " topic(s)").c_str(),
                 out.c_str(), compression.c_str());
  }
  auto st = rec->run(&g_stop);
  if (!st) {
    std::fprintf(stderr, "argraph bag record: %s\n", st.error().message.c_str());
    return 1;
  }
  if (!quiet) {
    std::fprintf(stderr,
                 "recorded %" PRIu64 " messages (%" PRIu64 " bytes) in %" PRIu64
                 " chunks; dropped %" PRIu64 "\n",
                 st->messages, st->bytes, st->writer.chunks, st->dropped);
    if (st->writer.lz4_skipped_bytes > 0) {
      std::fprintf(stderr,
                   "  %" PRIu64 " of %" PRIu64
                   " chunk bytes stored raw (lz4 shrank them by less than --lz4-min-saving)\n",
                   st->writer.lz4_skipped_bytes, st->writer.uncompressed_chunk_bytes);
    }
    for (const auto& [topic, t] : st->topics) {
      std::fprintf(stderr, "  %-30s %-24s %8" PRIu64 " messages  %" PRIu64 " dropped%s\n",
                   topic.c_str(), t.type.c_str(), t.messages, t.dropped,
                   t.dropped ? " (sequence gaps: published but never received)" : "");
    }
  }
  return st->dropped ? 3 : 0;
}

int play(const std::vector<std::string>& args_in, const std::string& prog) {
  CLI::App app{"Republish an MCAP file on the bus with its recorded timing.", prog};
  bag::PlayerOptions po;
  std::string graph;
  std::vector<std::string> remaps;
  int timeout_ms = 10000, wait_ms = 0;
  long long spin_us = po.spin_before.count();
  bool quiet = false;
  app.add_option("file", po.path, "FILE.mcap")->required();
  app.add_option("--rate,-r", po.rate, "speed factor (2 = twice as fast)")
      ->check(CLI::PositiveNumber);
  app.add_flag("--loop,-l", po.loop, "start again at the end");
  app.add_option("--topics", po.topics, "only these topics");
  app.add_option("--start,-s", po.start_s, "skip the first S seconds");
  app.add_option("--duration,-d", po.duration_s, "play D seconds");
  app.add_flag("--clock", po.clock, "publish argraph.Clock (log time) on /clock");
  app.add_option("--remap", remaps, "rename a topic: FROM:=TO");
  app.add_flag("--lockstep", po.lockstep,
               "send each message only when the graph has finished with the previous one");
  app.add_option("--lockstep-timeout-ms", timeout_ms, "lockstep: longest wait for the graph");
  app.add_option("--wait-for-subscribers-ms", wait_ms,
                 "wait up to this long for a subscriber on every topic before starting");
  app.add_option("--realtime", po.realtime_priority,
                 "timed replay: wait and publish SCHED_FIFO at this priority (1-99; 0 = normal "
                 "scheduling) for steadier timing")
      ->capture_default_str();
  app.add_option("--spin-us", spin_us,
                 "timed mode: sleep until this long before each message, then spin to it, us "
                 "(0 = sleep only; longer absorbs late wake-ups but costs CPU)")
      ->capture_default_str()
      ->check(CLI::Range(0LL, 1000000LL));
  app.add_option("--graph", graph, "graph name (default: ARGRAPH_GRAPH or 'default')");
  app.add_flag("--quiet,-q", quiet, "no progress output");
  std::vector<std::string> args(args_in.rbegin(), args_in.rend());
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  po.spin_before = std::chrono::microseconds(spin_us);
  for (const auto& r : remaps) {
    const auto at = r.find(":=");
    if (at == std::string::npos) {
      std::fprintf(stderr, "argraph bag play: --remap '%s': expected FROM:=TO\n", r.c_str());
      return 2;
    }
    po.remaps.emplace_back(r.substr(0, at), r.substr(at + 2));
  }
  po.lockstep_timeout = std::chrono::milliseconds(timeout_ms);
  po.wait_for_subscribers = std::chrono::milliseconds(wait_ms);
  po.graph = graph_of(graph);
  install_signals();
  auto player = bag::Player::create(po);
  if (!player) {
    std::fprintf(stderr, "argraph bag play: %s\n", player.error().message.c_str());
    return 1;
  }
  const bool tty = ::isatty(2);
  std::int64_t last_line = 0;
  auto progress = [&](const bag::PlayProgress& p) {
    if (quiet) return;
    const double frac = p.total_s > 0 ? std::min(1.0, p.position_s / p.total_s) : 1.0;
    if (tty) {
      char bar[41];
      const int filled = int(frac * 40);
      for (int i = 0; i < 40; ++i) bar[i] = i < filled ? '#' : '.';
      bar[40] = 0;
      std::fprintf(stderr, "\r[%s] %5.1f%%  %8.2f / %.2f s  %" PRIu64 " msgs  loop %" PRIu64 " ",
                   bar, frac * 100, p.position_s, p.total_s, p.messages, p.loops);
    } else {
      const std::int64_t now = steady_now_ns();
      if (!p.done && now - last_line < 1000000000LL) return;
      last_line = now;
      std::fprintf(stderr, "play: %.2f / %.2f s (%.0f%%), %" PRIu64 " messages\n", p.position_s,
                   p.total_s, frac * 100, p.messages);
    }
  };
  auto rep = player->run(&g_stop, progress);
  if (tty && !quiet) std::fprintf(stderr, "\n");
  if (!rep) {
    std::fprintf(stderr, "argraph bag play: %s\n", rep.error().message.c_str());
    return rep.error().code == bag::Error::kTimeout ? 4 : 1;
  }
  if (!quiet) {
    std::fprintf(stderr, "played %" PRIu64 " messages in %.2f s", rep->messages, rep->wall_s);
    if (po.lockstep) {
      std::fprintf(stderr, " (lockstep wait mean %.0f us, max %.0f us)\n",
                   rep->lockstep_wait_mean_us, rep->lockstep_wait_max_us);
    } else {
      std::fprintf(stderr, " (lateness p50 %.0f us, p99 %.0f us, max %.0f us%s)\n",
                   rep->lateness_p50_us, rep->lateness_p99_us, rep->lateness_max_us,
                   rep->realtime ? ", SCHED_FIFO" : "");
    }
  }
  if (!rep->realtime_refused.empty()) {  // said even with --quiet: timing may be less steady
    std::fprintf(stderr,
                 "argraph bag play: %s; replayed with normal scheduling (--realtime 0 to not "
                 "ask)\n",
                 rep->realtime_refused.c_str());
  }
  return 0;
}

int info(const std::vector<std::string>& args_in, const std::string& prog) {
  CLI::App app{"Describe an MCAP file: duration, topics, types, counts, rates, sizes.", prog};
  std::string file;
  bool json = false;
  app.add_option("file", file, "FILE.mcap")->required();
  app.add_flag("--json", json, "one JSON object");
  std::vector<std::string> args(args_in.rbegin(), args_in.rend());
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  auto in = bag::info(file);
  if (!in) {
    std::fprintf(stderr, "argraph bag info: %s\n", in.error().message.c_str());
    return 1;
  }
  const std::string text = json ? bag::info_to_json(*in) + "\n" : bag::info_to_text(*in);
  std::fwrite(text.data(), 1, text.size(), stdout);
  return in->damage.empty() ? 0 : 3;
}

int recover_cmd(const std::vector<std::string>& args_in, const std::string& prog) {
  CLI::App app{"Rewrite a truncated or damaged MCAP file with a full summary.", prog};
  std::string in, out, compression;
  app.add_option("in", in, "damaged FILE.mcap")->required();
  app.add_option("out", out, "output FILE.mcap")->required();
  app.add_option("--compression", compression, "zstd, lz4 or none (default: as the input)")
      ->check(CLI::IsMember({"zstd", "lz4", "none"}));
  std::vector<std::string> args(args_in.rbegin(), args_in.rend());
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  std::optional<bag::WriterOptions> wo;
  if (!compression.empty()) {
    wo.emplace();
    wo->compression = *bag::parse_compression(compression);
  }
  auto rep = bag::recover(in, out, wo);
  if (!rep) {
    std::fprintf(stderr, "argraph bag recover: %s\n", rep.error().message.c_str());
    return 1;
  }
  std::printf("recovered %" PRIu64 " messages, %" PRIu64 " channels, %" PRIu64 " schemas, %" PRIu64
              " attachments, %" PRIu64 " metadata from the first %" PRIu64 " bytes\n",
              rep->messages, rep->channels, rep->schemas, rep->attachments, rep->metadata,
              rep->bytes_read);
  if (rep->chunks_skipped)
    std::printf("skipped %" PRIu64 " damaged chunk(s)\n", rep->chunks_skipped);
  if (rep->messages_dropped) {
    std::printf("dropped %" PRIu64 " message(s) whose channel was lost\n", rep->messages_dropped);
  }
  if (!rep->damage.empty()) std::printf("damage: %s\n", rep->damage.c_str());
  return 0;
}

int bag_main(int argc, char** argv) {
  const std::string usage =
      "usage: argraph bag record|play|info|recover ARGS...  (argraph bag SUB --help)\n";
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::fputs(usage.c_str(), argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string sub = argv[1];
  const std::string prog = std::string(argv[0]) + " " + sub;
  std::vector<std::string> args(argv + 2, argv + argc);
  if (sub == "record") return record(args, prog);
  if (sub == "play") return play(args, prog);
  if (sub == "info") return info(args, prog);
  if (sub == "recover") return recover_cmd(args, prog);
  std::fprintf(stderr, "argraph bag: unknown sub-command '%s'\n%s", sub.c_str(), usage.c_str());
  return 2;
}

}  // namespace

ARGRAPH_COMMAND("bag", "record, play, inspect and recover MCAP files", bag_main);

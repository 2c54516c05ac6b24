// bench_pipeline: frames/s and end-to-end latency of the stereo pipeline at 640x480, free-running
// (stereo_pipeline.yaml: synthetic:room camera -> stereo_depth -> scenario -> placement_solver
// -> scenario barrier -> occlusion_renderer), and the share of the bus and of scheduling in the
// time of a frame. Prints JSON lines (DESIGN.md "Benchmarks"); not a test.
//
// How it measures (one `argraph launch` per camera rate, after a warm-up):
// - fps: /render/composite messages per second (first to last in the window); camera_fps:
//   /camera/left/image per second. fps_own_depth: only the composites whose capture stamp had
//   a /stereo/depth map (the scenario releases an image without its depth once max_held newer
//   ones wait: those composites use an older depth map and placement).
// - depth_input_drops: images stereo_depth lost or skipped (its /argraph/status drops), since
//   it started; _in_window: during the window. fps_goal_met needs none in the window.
// - e2e latency: time a composite is taken by this process minus the publish time of the left
//   image with the same capture stamp (wall clock, CLOCK_REALTIME, both ends).
// - bus: for every topic a frame crosses, publish-to-take latency (bus::Sample::publish_ns vs
//   the wall time this process's subscriber takes it; an idle extra subscriber, SCHED_FIFO
//   where permitted (--probe-normal: not) so that it does not wait for a CPU behind the nodes
//   the same message woke: the bus and its wake-up, not a busy node's queue), times the
//   messages per frame on the topic.
// - processing: each node's mean_callback_ms x callbacks/s from /argraph/status, per frame
//   (the camera's rendering of the synthetic views is not a callback: it is in camera_fps).
// - wake-up floor: p50 of a futex wake-up of an idle thread in this process (the platform's
//   own cost of waking a sleeper), measured before each run; bus_over_floor sums each topic's
//   p50 less that floor: what the bus adds to it.
// - scheduling: e2e latency minus the bus and processing on the frame's path: waiting in
//   queues behind earlier frames, wake-ups, and CPU contention between the nodes.
//
//   bench_pipeline [--seconds S] [--warmup S] [--rates 5,15,30] [--num-disparities N]
//                  [--downscale 1|2] [--mode zbuffer] [--log-dir DIR] [--source replay|camera]
//                  [--probe-normal] [--session FILE] [--keep-session] [--matcher sgbm|census]
#include <fcntl.h>
#include <linux/futex.h>
#include <sched.h>
#include <signal.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <argraph/core/time.h>
#include <argraph/msgs/NodeStatus_generated.h>
#include <argraph/node/node.h>

namespace {

using namespace argraph;
using namespace std::chrono_literals;

struct Args {
  double seconds = 15;
  double warmup_s = 4;
  std::vector<double> rates = {5, 30};
  int num_disparities = 64;
  int downscale = 1;
  std::string mode = "zbuffer";
  std::string matcher;  // stereo_depth's raw matcher (sgbm / census); empty: the launch default
  std::string log_dir = "/tmp";
  // "replay": a synthetic:room session recorded first (launch/record.yaml at kRecordHz) is
  // replayed in real time at `rate` (bag_player rate = rate / kRecordHz), as camera hardware
  // delivers frames: no CPU spent making them. "camera": camera_grabber renders the synthetic
  // room live, on the same 2 cores as the pipeline.
  std::string source = "replay";
  std::string session;         // set by main for "replay", or --session
  bool session_given = false;  // --session: replay it, record nothing, keep it
  bool keep_session = false;   // --keep-session: leave the recorded session in log_dir
  bool probe_realtime = true;  // --probe-normal: the probe with normal scheduling (A/B)
};

constexpr double kRecordHz = 10;

std::optional<Args> parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    const char* v = i + 1 < argc ? argv[i + 1] : nullptr;
    auto need = [&]() {
      if (!v) std::fprintf(stderr, "bench_pipeline: %s needs a value\n", k.c_str());
      ++i;
      return v != nullptr;
    };
    if (k == "--seconds" && need()) {
      a.seconds = std::atof(v);
    } else if (k == "--warmup" && need()) {
      a.warmup_s = std::atof(v);
    } else if (k == "--rates" && need()) {
      a.rates.clear();
      std::stringstream ss(v);
      for (std::string r; std::getline(ss, r, ',');) a.rates.push_back(std::atof(r.c_str()));
    } else if (k == "--num-disparities" && need()) {
      a.num_disparities = std::atoi(v);
    } else if (k == "--downscale" && need()) {
      a.downscale = std::atoi(v);
    } else if (k == "--mode" && need()) {
      a.mode = v;
    } else if (k == "--matcher" && need()) {
      a.matcher = v;
    } else if (k == "--log-dir" && need()) {
      a.log_dir = v;
    } else if (k == "--probe-normal") {
      a.probe_realtime = false;
    } else if (k == "--session" && need()) {
      a.session = v;
      a.session_given = true;
    } else if (k == "--keep-session") {
      a.keep_session = true;
    } else if (k == "--source" && need()) {
      a.source = v;
      if (a.source != "replay" && a.source != "camera") {
        std::fprintf(stderr, "bench_pipeline: --source is replay or camera, not '%s'\n", v);
        return std::nullopt;
      }
    } else {
      std::fprintf(stderr,
                   "usage: bench_pipeline [--seconds S] [--warmup S] [--rates R1,R2] "
                   "[--num-disparities N] [--downscale 1|2] [--mode M] [--log-dir DIR] "
                   "[--source replay|camera] [--probe-normal] [--session FILE] "
                   "[--keep-session] [--matcher sgbm|census]\n");
      return std::nullopt;
    }
  }
  if (a.seconds <= 0 || a.rates.empty()) return std::nullopt;
  if (a.session_given && a.source != "replay") {
    std::fprintf(stderr, "bench_pipeline: --session needs --source replay\n");
    return std::nullopt;
  }
  if (a.session_given && access(a.session.c_str(), R_OK) != 0) {
    std::fprintf(stderr, "bench_pipeline: --session '%s' cannot be read: %s\n", a.session.c_str(),
                 std::strerror(errno));
    return std::nullopt;
  }
  return a;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const std::size_t lo = std::size_t(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - double(lo));
}
double mean(const std::vector<double>& v) {
  return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
}
/// JSON number (null for NaN).
std::string num(double x, int digits = 3) {
  if (!std::isfinite(x)) return "null";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, x);
  return b;
}

/// `argraph launch FILE args...` with its output into `log`; SIGTERM stops the graph.
struct Launcher {
  pid_t pid = -1;
  Launcher(const std::vector<std::string>& args, const std::string& log) {
    pid = fork();
    if (pid == 0) {
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
      }
      std::vector<char*> argv;
      std::vector<std::string> all = {std::string(ARGRAPH_BIN_DIR) + "/argraph", "launch"};
      all.insert(all.end(), args.begin(), args.end());
      for (auto& s : all) argv.push_back(s.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
  }
  bool running() { return pid > 0 && waitpid(pid, nullptr, WNOHANG) == 0; }
  int stop() {
    if (pid <= 0) return -1;
    kill(pid, SIGTERM);
    int st = 0;
    waitpid(pid, &st, 0);
    pid = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  ~Launcher() {
    if (pid > 0) stop();
  }
};

// Topics a frame crosses, in order. Messages per frame come from the counts.
const std::vector<std::string> kPathTopics = {"/camera/left/image", "/camera/right/image",
                                              "/stereo/depth",      "/placement/request",
                                              "/placement/result",  "/tf",
                                              "/scenario/image",    "/render/composite"};

struct TopicStats {
  std::vector<double> bus_us;  // publish-to-take, in the window
  std::uint64_t in_window = 0;
};

struct NodeStats {
  std::vector<double> busy_ms_per_s;  // mean_callback_ms x callbacks/s, per status in window
  std::vector<double> mean_callback_ms;
  std::uint64_t input_drops = 0;            // latest lifetime count over its subscriptions
  std::uint64_t drops_before_window = 0;    // the count in the last status before the window
  std::uint64_t drops_in_window_end = 0;    // the count in the last status in the window
  int pid = 0;                              // from its status
  double cpu_s_start = -1, cpu_s_end = -1;  // its CPU time (all threads) at the window's ends
};

/// User + system CPU time of process `pid` and all its threads, seconds (/proc/PID/stat);
/// -1 when it cannot be read.
double process_cpu_s(int pid) {
  if (pid <= 0) return -1;
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(in, line)) return -1;
  const auto close = line.rfind(')');  // the command name may hold spaces
  if (close == std::string::npos) return -1;
  std::istringstream rest(line.substr(close + 2));
  std::string field;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {  // fields 14 and 15: utime, stime
    if (i == 14) utime = std::strtoull(field.c_str(), nullptr, 10);
    if (i == 15) stime = std::strtoull(field.c_str(), nullptr, 10);
  }
  return double(utime + stime) / double(sysconf(_SC_CLK_TCK));
}

// The platform's wake-up floor, measured in this process just before a run: a thread asleep
// on a futex for ~33 ms (as an idle node waits for its next frame) is woken by another; p50
// of the time from the wake call to the sleeper running. On a VM this is mostly the idle
// vCPU's exit and re-entry; every first message of a burst pays it on the bus too.
double wakeup_floor_p50_us() {
  std::atomic<std::uint32_t> word{0};
  std::atomic<std::int64_t> woke_at{0};
  std::vector<double> us;
  std::thread sleeper([&] {
    for (std::uint32_t k = 1; k <= 60; ++k) {
      while (word.load() < k) {
        syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&word), FUTEX_WAIT_PRIVATE, k - 1,
                nullptr, nullptr, 0);
      }
      woke_at = steady_now_ns();
    }
  });
  for (std::uint32_t k = 1; k <= 60; ++k) {
    std::this_thread::sleep_for(33ms);
    woke_at = 0;
    const std::int64_t t0 = steady_now_ns();
    word.store(k);
    syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&word), FUTEX_WAKE_PRIVATE, 1, nullptr,
            nullptr, 0);
    while (woke_at.load() == 0) std::this_thread::yield();
    us.push_back(double(woke_at.load() - t0) / 1e3);
  }
  sleeper.join();
  return percentile(us, 0.5);
}

int run_rate(const Args& a, double rate, int index) {
  const double floor_us = wakeup_floor_p50_us();
  const std::string graph =
      "bench_pipeline" + std::to_string(getpid()) + "_" + std::to_string(index);
  setenv("ARGRAPH_GRAPH", graph.c_str(), 1);
  node::NodeOptions no;
  no.name = "bench_pipeline";
  no.graph = graph;
  no.status_period = 0ms;
  no.handle_signals = false;
  auto created = node::Node::create(no);
  if (!created) {
    std::fprintf(stderr, "bench_pipeline: %s\n", created.error().message.c_str());
    return 1;
  }
  node::Node& n = **created;
  // The probe (this thread's subscriptions) runs SCHED_FIFO where permitted: woken by a
  // publish, it gets a CPU at once instead of queueing behind the nodes the same message
  // woke, so publish-to-take is the bus's delivery (wake-up included), not CPU contention.
  // Its callbacks take microseconds. SCHED_RESET_ON_FORK: the graph launched below runs with
  // normal scheduling (without it every node inherited SCHED_FIFO: 12 ms camera latencies).
  sched_param probe_param{};
  probe_param.sched_priority = 5;
  const bool probe_realtime =
      a.probe_realtime &&
      sched_setscheduler(0, SCHED_FIFO | SCHED_RESET_ON_FORK, &probe_param) == 0;
  struct NormalAgain {
    ~NormalAgain() {
      sched_param p{};
      sched_setscheduler(0, SCHED_OTHER, &p);
    }
  } normal_again;

  std::int64_t window_start = 0, window_end = 0;  // wall ns; 0 until the first composite
  auto in_window = [&](std::int64_t t) {
    return window_start && t >= window_start && t < window_end;
  };
  std::map<std::string, TopicStats> topics;
  std::map<std::int64_t, std::int64_t> left_publish_ns;  // capture stamp -> publish time
  std::set<std::int64_t> depth_stamps;                   // of the last /stereo/depth maps
  std::uint64_t composites_own_depth = 0;                // in the window
  std::vector<double> e2e_ms;
  std::int64_t first_composite_ns = 0, last_composite_ns = 0;  // in the window
  std::uint64_t composites_total = 0;
  const std::int64_t warmup_ns = std::int64_t(a.warmup_s * 1e9);
  const std::int64_t window_ns = std::int64_t(a.seconds * 1e9);

  std::vector<node::Subscription> subs;
  node::SubscribeOptions raw;
  raw.verify = false;  // timing only: no reads of the payload
  for (const auto& t : kPathTopics) {
    auto sub = n.subscribe_raw(
        t, bus::TypeId{},
        [&, t](const bus::Sample& s) {
          const std::int64_t now = wall_now_ns();
          if (t == "/camera/left/image") {
            left_publish_ns[s.stamp_ns()] = s.publish_ns();
            while (left_publish_ns.size() > 256) left_publish_ns.erase(left_publish_ns.begin());
          }
          if (t == "/stereo/depth") {
            depth_stamps.insert(s.stamp_ns());
            while (depth_stamps.size() > 256) depth_stamps.erase(depth_stamps.begin());
          }
          if (t == "/render/composite") {
            if (!composites_total++) {
              window_start = now + warmup_ns;
              window_end = window_start + window_ns;
            }
            if (in_window(now)) {
              if (!first_composite_ns) first_composite_ns = now;
              last_composite_ns = now;
            }
            auto it = left_publish_ns.find(s.stamp_ns());
            if (in_window(now) && it != left_publish_ns.end())
              e2e_ms.push_back(double(now - it->second) / 1e6);
            if (in_window(now) && depth_stamps.count(s.stamp_ns())) ++composites_own_depth;
          }
          if (in_window(now)) {
            auto& st = topics[t];
            st.bus_us.push_back(double(now - s.publish_ns()) / 1e3);
            ++st.in_window;
          }
        },
        raw);
    if (!sub) {
      std::fprintf(stderr, "bench_pipeline: %s\n", sub.error().message.c_str());
      return 1;
    }
    subs.push_back(*sub);
  }
  std::map<std::string, NodeStats> nodes;
  auto status = n.subscribe<argraph::NodeStatus>(
      "/argraph/status", [&](const argraph::NodeStatus& st, const bus::Sample&) {
        if (!st.node()) return;
        auto& ns = nodes[st.node()->str()];
        ns.pid = st.pid();
        double callbacks_hz = 0;
        std::uint64_t drops = 0;
        if (st.topics()) {
          for (const auto* tp : *st.topics()) {
            if (tp->direction() != argraph::TopicDirection::SUBSCRIBE) continue;
            callbacks_hz += tp->rate_hz();
            drops += tp->drops();
          }
        }
        ns.input_drops = drops;
        const std::int64_t now = wall_now_ns();
        if (!window_start || now < window_start) ns.drops_before_window = drops;
        if (in_window(now)) ns.drops_in_window_end = drops;
        if (in_window(now)) {
          ns.busy_ms_per_s.push_back(st.mean_callback_ms() * callbacks_hz);
          ns.mean_callback_ms.push_back(st.mean_callback_ms());
        }
      });
  if (!status) {
    std::fprintf(stderr, "bench_pipeline: %s\n", status.error().message.c_str());
    return 1;
  }

  const std::string log = a.log_dir + "/bench_pipeline_" + std::to_string(int(rate)) + "hz.log";
  std::vector<std::string> launch_args = {
      std::string(ARGRAPH_SOURCE_DIR) + "/bench/pipeline/stereo_pipeline.yaml",
      "rate:=" + num(rate, 2), "num_disparities:=" + std::to_string(a.num_disparities),
      "downscale:=" + std::to_string(a.downscale), "mode:=" + a.mode};
  if (!a.matcher.empty()) launch_args.push_back("matcher:=" + a.matcher);
  if (a.source == "replay") {
    for (const std::string& x :
         {std::string("camera:=false"), std::string("replay:=true"), "session:=" + a.session,
          "rate_scale:=" + num(rate / kRecordHz, 4)}) {
      launch_args.push_back(x);
    }
  }
  Launcher l(launch_args, log);
  const std::int64_t give_up = steady_now_ns() + std::int64_t((120 + a.warmup_s + a.seconds) * 1e9);
  bool cpu_started = false;
  while (steady_now_ns() < give_up && l.running()) {
    (void)n.spin_once(20ms);
    if (!cpu_started && window_start && wall_now_ns() >= window_start) {
      cpu_started = true;
      for (auto& [name, ns] : nodes) ns.cpu_s_start = process_cpu_s(ns.pid);
    }
    if (window_end && wall_now_ns() > window_end) {
      for (auto& [name, ns] : nodes) ns.cpu_s_end = process_cpu_s(ns.pid);
      break;
    }
  }
  const bool measured = window_end && wall_now_ns() > window_end;
  const int code = l.stop();
  subs.clear();
  (void)bus::clean_dead_segments(bus::Graph{graph});
  if (!measured) {
    std::fprintf(stderr, "bench_pipeline: no measurement at %.1f Hz (launcher exit %d); see %s\n",
                 rate, code, log.c_str());
    return 1;
  }

  const double composites = double(topics["/render/composite"].in_window);
  // Rate between the first and last composite of the window (not the window's edges).
  const double span_s = double(last_composite_ns - first_composite_ns) / 1e9;
  const double fps =
      composites > 1 && span_s > 0 ? (composites - 1) / span_s : composites / a.seconds;
  const double camera_fps = double(topics["/camera/left/image"].in_window) / a.seconds;
  const double fps_own_depth = composites > 0 ? fps * double(composites_own_depth) / composites : 0;
  // Bus time of a frame: every message it causes on its path, at that topic's mean latency.
  // Over the floor: each topic's p50 less the wake-up floor (at least 0), i.e. what the bus
  // adds to the platform's own wake-up.
  double bus_ms_per_frame = 0, bus_p50_ms_per_frame = 0, bus_over_floor_ms_per_frame = 0;
  for (const auto& t : kPathTopics) {
    const auto& st = topics[t];
    if (composites <= 0 || st.bus_us.empty()) continue;
    const double per_frame = double(st.in_window) / composites;
    bus_ms_per_frame += mean(st.bus_us) / 1e3 * per_frame;
    bus_p50_ms_per_frame += percentile(st.bus_us, 0.5) / 1e3 * per_frame;
    bus_over_floor_ms_per_frame +=
        std::max(0.0, percentile(st.bus_us, 0.5) - floor_us) / 1e3 * per_frame;
    std::printf(
        "{\"bench\":\"pipeline_topic\",\"impl\":\"argraph\",\"camera_hz\":%s,\"topic\":\"%s\","
        "\"messages\":%llu,\"per_frame\":%s,\"bus_mean_us\":%s,\"bus_p50_us\":%s,\"bus_p99_us\":%s}"
        "\n",
        num(rate, 1).c_str(), t.c_str(), (unsigned long long)st.in_window,
        num(per_frame, 2).c_str(), num(mean(st.bus_us), 1).c_str(),
        num(percentile(st.bus_us, 0.5), 1).c_str(), num(percentile(st.bus_us, 0.99), 1).c_str());
  }
  double processing_ms_per_frame = 0;
  std::uint64_t depth_drops = 0, depth_drops_in_window = 0;
  const double depth_maps = double(topics["/stereo/depth"].in_window);
  double depth_cpu_ms_per_map = NAN, cpu_ms_per_frame_sum = 0;
  for (const auto& [name, ns] : nodes) {
    if (name == n.fully_qualified_name()) continue;
    const double ms_per_frame = fps > 0 ? mean(ns.busy_ms_per_s) / fps : NAN;
    // CPU time of the whole process (all threads) over the window: unlike busy_ms it counts
    // work outside callbacks and worker threads, and not the time spent waiting for a CPU.
    const double cpu_ms = ns.cpu_s_start >= 0 && ns.cpu_s_end >= ns.cpu_s_start
                              ? (ns.cpu_s_end - ns.cpu_s_start) * 1e3
                              : NAN;
    const double cpu_ms_per_s = cpu_ms / a.seconds;
    const double cpu_ms_per_frame = composites > 0 ? cpu_ms / composites : NAN;
    if (std::isfinite(cpu_ms_per_frame)) cpu_ms_per_frame_sum += cpu_ms_per_frame;
    if (name == "/depth" && depth_maps > 0) depth_cpu_ms_per_map = cpu_ms / depth_maps;
    if (std::isfinite(ms_per_frame)) processing_ms_per_frame += ms_per_frame;
    if (name == "/depth") {
      depth_drops = ns.input_drops;
      depth_drops_in_window = ns.drops_in_window_end >= ns.drops_before_window
                                  ? ns.drops_in_window_end - ns.drops_before_window
                                  : 0;
    }
    std::printf(
        "{\"bench\":\"pipeline_node\",\"impl\":\"argraph\",\"camera_hz\":%s,\"node\":\"%s\","
        "\"mean_callback_ms\":%s,\"busy_ms_per_s\":%s,\"ms_per_frame\":%s,\"cpu_ms_per_s\":%s,"
        "\"cpu_ms_per_frame\":%s,\"input_drops\":%llu}\n",
        num(rate, 1).c_str(), name.c_str(), num(mean(ns.mean_callback_ms), 2).c_str(),
        num(mean(ns.busy_ms_per_s), 1).c_str(), num(ms_per_frame, 2).c_str(),
        num(cpu_ms_per_s, 1).c_str(), num(cpu_ms_per_frame, 2).c_str(),
        (unsigned long long)ns.input_drops);
  }
  const double e2e_mean = mean(e2e_ms);
  const double period_ms = fps > 0 ? 1000.0 / fps : NAN;
  // Means throughout, so that processing + bus + scheduling = the mean latency.
  const double scheduling_ms = e2e_mean - processing_ms_per_frame - bus_ms_per_frame;
  std::printf(
      "{\"bench\":\"pipeline\",\"impl\":\"argraph\",\"source\":\"%s\",\"width\":640,\"height\":480,"
      "\"camera_hz\":%s,"
      "\"num_disparities\":%d,\"downscale\":%d,\"matcher\":\"%s\",\"mode\":\"%s\",\"seconds\":%s,"
      "\"frames\":%llu,"
      "\"fps\":%s,\"camera_fps\":%s,\"composites_own_depth\":%llu,\"fps_own_depth\":%s,"
      "\"depth_maps\":%llu,\"depth_cpu_ms_per_map\":%s,\"cpu_ms_per_frame\":%s,"
      "\"depth_input_drops\":%llu,\"depth_input_drops_in_window\":%llu,\"e2e_mean_ms\":%s,\"e2e_"
      "p50_ms\":%"
      "s,"
      "\"e2e_p99_ms\":%s,\"frame_period_ms\":%s,\"processing_ms_per_frame\":%s,\"bus_ms_per_"
      "frame\":%s,"
      "\"bus_p50_ms_per_frame\":%s,\"scheduling_ms_per_frame\":%s,\"bus_share_of_latency\":%s,"
      "\"bus_share_of_period\":%s,\"bus_p50_share_of_period\":%s,\"probe_realtime\":%s,"
      "\"wakeup_floor_p50_us\":%s,"
      "\"bus_over_floor_ms_per_frame\":%s,\"bus_over_floor_share_of_period\":%s,"
      "\"goal_fps\":15,\"goal_bus_share\":0.02,\"fps_goal_met\":%s,\"bus_goal_met\":%s,"
      "\"launcher_exit\":%d,\"cpus\":%ld}\n",
      a.source.c_str(), num(rate, 1).c_str(), a.num_disparities, a.downscale,
      a.matcher.empty() ? "default" : a.matcher.c_str(), a.mode.c_str(),
      num(a.seconds, 1).c_str(), (unsigned long long)composites, num(fps, 2).c_str(),
      num(camera_fps, 2).c_str(), (unsigned long long)composites_own_depth,
      num(fps_own_depth, 2).c_str(), (unsigned long long)depth_maps,
      num(depth_cpu_ms_per_map, 1).c_str(), num(cpu_ms_per_frame_sum, 1).c_str(),
      (unsigned long long)depth_drops, (unsigned long long)depth_drops_in_window,
      num(e2e_mean, 1).c_str(), num(percentile(e2e_ms, 0.5), 1).c_str(),
      num(percentile(e2e_ms, 0.99), 1).c_str(), num(period_ms, 1).c_str(),
      num(processing_ms_per_frame, 1).c_str(), num(bus_ms_per_frame, 3).c_str(),
      num(bus_p50_ms_per_frame, 3).c_str(), num(scheduling_ms, 1).c_str(),
      num(bus_ms_per_frame / e2e_mean, 5).c_str(), num(bus_ms_per_frame / period_ms, 5).c_str(),
      num(bus_p50_ms_per_frame / period_ms, 5).c_str(), probe_realtime ? "true" : "false",
      num(floor_us, 1).c_str(), num(bus_over_floor_ms_per_frame, 3).c_str(),
      num(bus_over_floor_ms_per_frame / period_ms, 5).c_str(),
      // Every frame through with its own depth at >= 15 Hz (1% for where the window's first
      // and last land), no image skipped.
      fps_own_depth >= 0.99 * 15 && depth_drops_in_window == 0 ? "true" : "false",
      bus_ms_per_frame < 0.02 * period_ms ? "true" : "false", code, sysconf(_SC_NPROCESSORS_ONLN));
  std::fflush(stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  auto args = parse(argc, argv);
  if (!args) return 2;
  if (args->source == "replay" && !args->session_given) {
    // One session long enough for the fastest rate's warm-up, window and start-up.
    const double fastest = *std::max_element(args->rates.begin(), args->rates.end());
    const double replay_s = args->warmup_s + args->seconds + 8;
    const int frames = int(std::ceil(replay_s * fastest));
    args->session = args->log_dir + "/bench_pipeline_session_" + std::to_string(getpid()) + ".mcap";
    const std::string log = args->log_dir + "/bench_pipeline_record.log";
    std::fprintf(stderr, "bench_pipeline: recording %d synthetic:room frames at %.0f Hz into %s\n",
                 frames, kRecordHz, args->session.c_str());
    setenv("ARGRAPH_GRAPH", ("bench_pipeline_rec" + std::to_string(getpid())).c_str(), 1);
    Launcher rec({std::string(ARGRAPH_SOURCE_DIR) + "/launch/record.yaml", "source:=synthetic:room",
                  "frames:=" + std::to_string(frames), "rate:=" + num(kRecordHz, 1),
                  "compression:=lz4", "output:=" + args->session},
                 log);
    int st = 0;
    waitpid(rec.pid, &st, 0);
    rec.pid = -1;
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
      std::fprintf(stderr, "bench_pipeline: recording the session failed; see %s\n", log.c_str());
      return 1;
    }
  }
  int rc = 0;
  for (std::size_t i = 0; i < args->rates.size(); ++i)
    rc |= run_rate(*args, args->rates[i], int(i));
  if (!args->session.empty() && !args->session_given) {
    if (args->keep_session)
      std::fprintf(stderr, "bench_pipeline: kept the session %s\n", args->session.c_str());
    else
      std::remove(args->session.c_str());
  }
  return rc;
}

// bench_bus: cross-process latency and throughput of the argraph bus and its peers (iceoryx
// 2.0.3, ZeroMQ ipc:// PUB/SUB, a Unix domain stream socket), run side by side.
//
// One JSON line per row on stdout:
//   {"bench":"bus_latency","impl":"argraph|iceoryx|zeromq|uds","mode":"futex|spin","subs":1,
//    "payload_bytes":921600,"placement":"cross_cpu|same_cpu","p50_us":..,"p99_us":..,
//    "p999_us":..,"msgs_per_s":..,"samples":..,"cpus":"pub:0 subs:1"}
// then "bus_goal" lines with the ratios the issue asks for.
//
// Method. The orchestrator starts one publisher and N subscriber processes (this executable
// with --role), pinned with sched_setaffinity: cross_cpu = publisher on CPU 0, subscribers on
// the other CPUs (round robin); same_cpu = everyone on CPU 0. Latency phase: the publisher
// writes a header (sequence, phase) and the last byte into the message, takes a
// CLOCK_MONOTONIC stamp, publishes; each subscriber wakes, reads the first bytes (the stamp)
// and the last byte, and records now - stamp; the publisher waits for every subscriber's ack
// and a gap (100 us) before the next message, so every sample starts from idle subscribers.
// Throughput phase: the publisher sends as fast as the transport's flow control allows for a
// fixed time (argraph reliable subscribers, iceoryx WAIT_FOR_CONSUMER/BLOCK_PRODUCER, ZeroMQ
// XPUB_NODROP, blocking socket writes); msgs_per_s is the slowest subscriber's rate.
// Modes: futex = blocking wait (argraph futex, iceoryx WaitSet, blocking recv/read);
// spin = busy polling for 200 us after each message, then the blocking wait (argraph
// kSpinThenFutex, iceoryx take() polling, MSG_DONTWAIT / ZMQ_DONTWAIT polling); the
// publisher's 100 us gap is shorter, so a subscriber with its own CPU is polling when the
// message comes.
//
// Flags: --quick (fewer samples), --impl a,b (subset), --payload n,m (subset),
//        --no-same-cpu (skip the same_cpu rows), --roudi PATH (default /usr/bin/iox-roudi).
#include <fcntl.h>
#include <linux/futex.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <zmq.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "argraph/bus/bus.h"
#include "iceoryx_hoofs/log/logmanager.hpp"
#include "iceoryx_posh/popo/untyped_publisher.hpp"
#include "iceoryx_posh/popo/untyped_subscriber.hpp"
#include "iceoryx_posh/popo/wait_set.hpp"
#include "iceoryx_posh/runtime/posh_runtime.hpp"

extern char** environ;

namespace {

constexpr int kMaxSubs = 8;
constexpr int kMaxSamples = 20000;
constexpr std::uint32_t kPhaseWarm = 0, kPhaseLatency = 1, kPhaseThroughput = 2, kPhaseEnd = 3;

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return std::int64_t(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

inline void relax() { __builtin_ia32_pause(); }

void futex_wait(std::atomic<std::uint32_t>* w, std::uint32_t v, std::int64_t ns) {
  timespec ts{time_t(ns / 1000000000LL), long(ns % 1000000000LL)};
  syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(w), FUTEX_WAIT, v, &ts, nullptr, 0);
}
void futex_wake(std::atomic<std::uint32_t>* w) {
  syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(w), FUTEX_WAKE, INT_MAX, nullptr, nullptr,
          0);
}

// Shared control block of one row (named shm, created by the orchestrator).
struct Ctl {
  std::atomic<std::uint32_t> pub_ready;
  std::atomic<std::uint32_t> pub_done;
  std::atomic<std::uint32_t> ready[kMaxSubs];
  std::atomic<std::uint32_t> done[kMaxSubs];
  std::atomic<std::uint64_t> ack[kMaxSubs];
  std::atomic<std::uint32_t> ack_word;
  std::atomic<std::uint32_t> pub_waiting;
  std::uint64_t tput_count[kMaxSubs];
  std::int64_t tput_ns[kMaxSubs];
  std::uint32_t nlat[kMaxSubs];
  std::int64_t lat[kMaxSubs][kMaxSamples];
  char error[512];
};

struct Header {
  std::uint64_t seq;
  std::int64_t stamp_ns;
  std::uint32_t phase;
  std::uint32_t pad;
};

struct Config {
  std::string role, impl, mode, placement, ctl_name, endpoint;
  int subs = 1, index = 0, cpu = -1, samples = 1000, warmup = 50, row = 0;
  std::size_t payload = 64;
  int tput_ms = 300;
  int gap_us = 100;
};

// Spin mode: every subscriber busy-polls this long after each message before it blocks
// (longer than the publisher's gap, so a lone subscriber is spinning when the next message
// comes; bounded, so several subscribers sharing a CPU take turns instead of starving).
std::int64_t spin_ns(const Config& cfg) { return cfg.mode == "spin" ? 200'000 : 0; }

void pin(int cpu) {
  if (cpu < 0) return;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  sched_setaffinity(0, sizeof set, &set);
}

Ctl* map_ctl(const std::string& name, bool create) {
  int fd = shm_open(name.c_str(), create ? (O_RDWR | O_CREAT | O_EXCL) : O_RDWR, 0600);
  if (fd < 0) return nullptr;
  if (create && ftruncate(fd, sizeof(Ctl)) != 0) return nullptr;
  void* p = mmap(nullptr, sizeof(Ctl), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  return p == MAP_FAILED ? nullptr : static_cast<Ctl*>(p);
}

void set_error(Ctl* c, const std::string& e) {
  std::snprintf(c->error, sizeof c->error, "%s", e.c_str());
}

// ------------------------------------------------------------------------------------------
// Generic publisher / subscriber drivers

struct PubOps {
  std::function<std::byte*()> begin;              // buffer of cfg.payload bytes to fill
  std::function<bool()> commit;                   // publish / send it
};

bool wait_acks(Ctl* c, const Config& cfg, std::uint64_t k, std::int64_t timeout_ns) {
  const std::int64_t deadline = now_ns() + timeout_ns;
  const bool sleep = cfg.placement == "same_cpu";
  for (;;) {
    bool all = true;
    for (int i = 0; i < cfg.subs; ++i)
      if (c->ack[i].load(std::memory_order_acquire) < k) all = false;
    if (all) return true;
    std::int64_t left = deadline - now_ns();
    if (left <= 0) return false;
    if (sleep) {
      std::uint32_t v = c->ack_word.load();
      c->pub_waiting.store(1);
      bool again = true;
      for (int i = 0; i < cfg.subs; ++i)
        if (c->ack[i].load() < k) again = false;
      if (!again) futex_wait(&c->ack_word, v, std::min<std::int64_t>(left, 10'000'000));
      c->pub_waiting.store(0);
    } else {
      for (int j = 0; j < 16; ++j) relax();
    }
  }
}

void gap(const Config& cfg) {
  if (cfg.placement == "same_cpu") {
    timespec ts{0, long(cfg.gap_us) * 1000};
    nanosleep(&ts, nullptr);
  } else {
    std::int64_t until = now_ns() + std::int64_t(cfg.gap_us) * 1000;
    while (now_ns() < until) relax();
  }
}

int run_pub_driver(Ctl* c, const Config& cfg, PubOps& ops) {
  c->pub_ready.store(1);
  std::int64_t deadline = now_ns() + 60'000'000'000LL;
  for (int i = 0; i < cfg.subs; ++i)
    while (c->ready[i].load() == 0) {
      if (now_ns() > deadline) {
        set_error(c, "subscribers never became ready");
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  std::uint64_t k = 0;
  auto send = [&](std::uint32_t phase) -> bool {
    std::byte* b = ops.begin();
    if (!b) return false;
    ++k;
    Header h{k, 0, phase, 0};
    b[cfg.payload - 1] = std::byte(k);
    h.stamp_ns = now_ns();
    std::memcpy(b, &h, sizeof h);
    return ops.commit();
  };
  // Warm-up: until every subscriber receives (slow joiners), then a few more.
  // Connect: send every 20 ms until every subscriber has received something (slow joiners
  // of ZeroMQ and iceoryx miss the first ones), then let them drain, then warm up.
  for (int i = 0;; ++i) {
    bool all = true;
    for (int j = 0; j < cfg.subs; ++j)
      if (c->ack[j].load() == 0) all = false;
    if (all) break;
    if (i == 1500) {
      set_error(c, "subscribers did not receive any message in 30 s");
      return 1;
    }
    if (!send(kPhaseWarm)) {
      set_error(c, "publish failed in warm-up");
      return 1;
    }
    const std::int64_t until = now_ns() + 20'000'000;
    while (now_ns() < until) {
      bool got = true;
      for (int j = 0; j < cfg.subs; ++j)
        if (c->ack[j].load() == 0) got = false;
      if (got) break;
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }
  int warm_ok = wait_acks(c, cfg, k, 30'000'000'000LL) ? 0 : -1000000;
  for (int i = 0; i < cfg.warmup && warm_ok >= 0; ++i) {
    if (!send(kPhaseWarm)) {
      set_error(c, "publish failed in warm-up");
      return 1;
    }
    if (wait_acks(c, cfg, k, 10'000'000'000LL)) ++warm_ok;
  }
  if (warm_ok < cfg.warmup) {
    set_error(c, "subscribers did not receive warm-up messages");
    return 1;
  }
  for (int s = 0; s < cfg.samples; ++s) {
    gap(cfg);
    if (!send(kPhaseLatency)) {
      set_error(c, "publish failed in latency phase");
      return 1;
    }
    wait_acks(c, cfg, k, 2'000'000'000LL);
  }
  const std::int64_t t_end = now_ns() + std::int64_t(cfg.tput_ms) * 1000000;
  while (now_ns() < t_end)
    if (!send(kPhaseThroughput)) break;
  if (!send(kPhaseEnd)) {
    // One retry loop for flow-controlled transports that refused momentarily.
    for (int i = 0; i < 100 && !send(kPhaseEnd); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  c->pub_done.store(1);
  // Keep the publisher (and its segment / socket) alive until subscribers finish.
  deadline = now_ns() + 30'000'000'000LL;
  for (int i = 0; i < cfg.subs; ++i)
    while (c->done[i].load() == 0 && now_ns() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return 0;
}

struct Received {
  const std::byte* data = nullptr;
  std::size_t size = 0;
};

struct SubOps {
  // Waits for the next message up to timeout_ns; false when none arrived.
  std::function<bool(std::int64_t timeout_ns, Received* out)> receive;
  std::function<void()> release;
};

int run_sub_driver(Ctl* c, const Config& cfg, SubOps& ops) {
  const int i = cfg.index;
  c->ready[i].store(1);
  std::uint32_t n = 0;
  std::uint64_t count = 0;
  std::int64_t first = 0, last = 0;
  std::int64_t idle_since = now_ns();
  for (;;) {
    Received m;
    if (!ops.receive(200'000'000, &m)) {
      // Give up after 30 s without any message (the orchestrator bounds the whole row).
      if (now_ns() - idle_since > 30'000'000'000LL) {
        set_error(c, "subscriber received nothing for 30 s");
        return 1;
      }
      continue;
    }
    idle_since = now_ns();
    Header h;
    std::memcpy(&h, m.data, sizeof h);
    volatile std::byte tail = m.data[m.size - 1];
    (void)tail;
    const std::int64_t t = now_ns();
    const std::uint32_t phase = h.phase;
    const std::uint64_t seq = h.seq;
    ops.release();
    if (phase == kPhaseLatency && n < kMaxSamples) c->lat[i][n++] = t - h.stamp_ns;
    if (phase == kPhaseThroughput) {
      if (count == 0) first = t;
      ++count;
      last = t;
    }
    if (phase == kPhaseEnd) break;
    if (phase <= kPhaseLatency) {
      c->ack[i].store(seq, std::memory_order_release);
      c->ack_word.fetch_add(1);
      if (c->pub_waiting.load()) futex_wake(&c->ack_word);
    }
  }
  c->nlat[i] = n;
  c->tput_count[i] = count > 1 ? count - 1 : 0;
  c->tput_ns[i] = last - first;
  c->done[i].store(1);
  return 0;
}

// ------------------------------------------------------------------------------------------
// argraph

int argraph_pub(Ctl* c, const Config& cfg) {
  using namespace argraph::bus;
  TopicOptions o;
  o.slot_bytes = std::max<std::size_t>(cfg.payload, 64);
  o.slots = 16;
  PublisherOptions po;
  po.reliable_timeout = std::chrono::seconds(10);
  auto pub = Publisher::create(Graph{cfg.endpoint}, "/bench", TypeId{}, o, po);
  if (!pub) {
    set_error(c, pub.error().message);
    return 1;
  }
  std::optional<Loan> loan;
  PubOps ops;
  ops.begin = [&]() -> std::byte* {
    auto l = pub->loan();
    if (!l) {
      set_error(c, l.error().message);
      return nullptr;
    }
    loan = std::move(*l);
    return loan->buffer().data();
  };
  ops.commit = [&]() {
    auto r = pub->publish(std::move(*loan), cfg.payload, 0);
    loan.reset();
    return bool(r);
  };
  return run_pub_driver(c, cfg, ops);
}

int argraph_sub(Ctl* c, const Config& cfg) {
  using namespace argraph::bus;
  SubscriberOptions so;
  so.reliability = Reliability::kReliable;
  if (cfg.mode == "spin") {
    so.wait_mode = WaitMode::kSpinThenFutex;
    so.spin = std::chrono::nanoseconds(spin_ns(cfg));
  }
  auto sub = Subscriber::create(Graph{cfg.endpoint}, "/bench", TypeId{}, so);
  if (!sub) {
    set_error(c, sub.error().message);
    return 1;
  }
  std::optional<Sample> held;
  SubOps ops;
  ops.receive = [&](std::int64_t timeout, Received* out) {
    for (;;) {
      auto s = sub->take();
      if (s && s->has_value()) {
        held = std::move(**s);
        out->data = held->data().data();
        out->size = held->data().size();
        return true;
      }
      auto w = sub->wait(std::chrono::nanoseconds(timeout));
      if (!w || !*w) return false;
    }
  };
  ops.release = [&] { held.reset(); };
  return run_sub_driver(c, cfg, ops);
}

// ------------------------------------------------------------------------------------------
// iceoryx

void iox_init(const std::string& name) {
  iox::log::LogManager::GetLogManager().SetDefaultLogLevel(iox::log::LogLevel::kWarn,
                                                      iox::log::LogLevelOutput::kHideLogLevel);
  iox::runtime::PoshRuntime::initRuntime(iox::RuntimeName_t(iox::cxx::TruncateToCapacity, name));
}

iox::capro::ServiceDescription iox_service(const Config& cfg) {
  std::string inst = "row" + std::to_string(cfg.row);
  return {iox::capro::IdString_t(iox::cxx::TruncateToCapacity, "argraph_bench"),
          iox::capro::IdString_t(iox::cxx::TruncateToCapacity, inst),
          iox::capro::IdString_t(iox::cxx::TruncateToCapacity, "lat")};
}

int iceoryx_pub(Ctl* c, const Config& cfg) {
  iox_init("argraph_bench_pub_" + std::to_string(getpid()));
  iox::popo::PublisherOptions po;
  po.subscriberTooSlowPolicy = iox::popo::ConsumerTooSlowPolicy::WAIT_FOR_CONSUMER;
  iox::popo::UntypedPublisher pub(iox_service(cfg), po);
  void* chunk = nullptr;
  PubOps ops;
  ops.begin = [&]() -> std::byte* {
    bool ok = false;
    pub.loan(std::uint32_t(cfg.payload), 8)
        .and_then([&](void* p) {
          chunk = p;
          ok = true;
        })
        .or_else([&](auto&) { set_error(c, "iceoryx loan failed (mempool too small?)"); });
    return ok ? static_cast<std::byte*>(chunk) : nullptr;
  };
  ops.commit = [&]() {
    pub.publish(chunk);
    return true;
  };
  return run_pub_driver(c, cfg, ops);
}

int iceoryx_sub(Ctl* c, const Config& cfg) {
  iox_init("argraph_bench_sub_" + std::to_string(getpid()));
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 16;
  so.queueFullPolicy = iox::popo::QueueFullPolicy::BLOCK_PRODUCER;
  iox::popo::UntypedSubscriber sub(iox_service(cfg), so);
  iox::popo::WaitSet<> ws;
  ws.attachState(sub, iox::popo::SubscriberState::HAS_DATA).or_else([](auto) {
    std::fprintf(stderr, "bench_bus: iceoryx attachState failed\n");
  });
  const void* held = nullptr;
  SubOps ops;
  ops.receive = [&](std::int64_t timeout, Received* out) {
    const std::int64_t deadline = now_ns() + timeout;
    const std::int64_t spin_until = now_ns() + spin_ns(cfg);
    for (;;) {
      bool got = false;
      sub.take().and_then([&](const void* p) {
        held = p;
        got = true;
      });
      if (got) {
        out->data = static_cast<const std::byte*>(held);
        out->size = cfg.payload;
        return true;
      }
      const std::int64_t t = now_ns();
      if (t > deadline) return false;
      if (t < spin_until) relax();
      else ws.timedWait(iox::units::Duration::fromMilliseconds(200));
    }
  };
  ops.release = [&] {
    if (held) sub.release(held);
    held = nullptr;
  };
  return run_sub_driver(c, cfg, ops);
}

// ------------------------------------------------------------------------------------------
// ZeroMQ PUB/SUB over ipc://

int zeromq_pub(Ctl* c, const Config& cfg) {
  void* ctx = zmq_ctx_new();
  void* s = zmq_socket(ctx, ZMQ_PUB);
  int hwm = 16, one = 1;
  zmq_setsockopt(s, ZMQ_SNDHWM, &hwm, sizeof hwm);
  zmq_setsockopt(s, ZMQ_XPUB_NODROP, &one, sizeof one);
  std::string ep = "ipc://" + cfg.endpoint;
  if (zmq_bind(s, ep.c_str()) != 0) {
    set_error(c, std::string("zmq_bind failed: ") + zmq_strerror(zmq_errno()));
    return 1;
  }
  std::vector<std::byte> buf(cfg.payload);
  PubOps ops;
  ops.begin = [&]() { return buf.data(); };
  ops.commit = [&]() {
    for (int tries = 0; tries < 31000; ++tries) {  // about 30 s
      if (zmq_send(s, buf.data(), buf.size(), ZMQ_DONTWAIT) >= 0) return true;
      if (zmq_errno() != EAGAIN) return false;
      std::this_thread::sleep_for(std::chrono::microseconds(tries < 1000 ? 20 : 1000));
    }
    return false;
  };
  int rc = run_pub_driver(c, cfg, ops);
  int zero = 0;
  zmq_setsockopt(s, ZMQ_LINGER, &zero, sizeof zero);
  zmq_close(s);
  zmq_ctx_term(ctx);
  unlink(cfg.endpoint.c_str());
  return rc;
}

int zeromq_sub(Ctl* c, const Config& cfg) {
  void* ctx = zmq_ctx_new();
  void* s = zmq_socket(ctx, ZMQ_SUB);
  int hwm = 16;
  zmq_setsockopt(s, ZMQ_RCVHWM, &hwm, sizeof hwm);
  zmq_setsockopt(s, ZMQ_SUBSCRIBE, "", 0);
  std::string ep = "ipc://" + cfg.endpoint;
  if (zmq_connect(s, ep.c_str()) != 0) {
    set_error(c, std::string("zmq_connect failed: ") + zmq_strerror(zmq_errno()));
    return 1;
  }
  zmq_msg_t msg;
  zmq_msg_init(&msg);
  SubOps ops;
  ops.receive = [&](std::int64_t timeout, Received* out) {
    const std::int64_t deadline = now_ns() + timeout;
    const std::int64_t spin_until = now_ns() + spin_ns(cfg);
    for (;;) {
      const bool spinning = now_ns() < spin_until;
      if (!spinning) {
        int ms = int(std::max<std::int64_t>(1, (deadline - now_ns()) / 1000000));
        zmq_setsockopt(s, ZMQ_RCVTIMEO, &ms, sizeof ms);
      }
      int n = zmq_msg_recv(&msg, s, spinning ? ZMQ_DONTWAIT : 0);
      if (n >= 0) {
        out->data = static_cast<const std::byte*>(zmq_msg_data(&msg));
        out->size = zmq_msg_size(&msg);
        return true;
      }
      if (now_ns() > deadline) return false;
      if (spinning) relax();
    }
  };
  ops.release = [] {};
  int rc = run_sub_driver(c, cfg, ops);
  zmq_msg_close(&msg);
  int zero = 0;
  zmq_setsockopt(s, ZMQ_LINGER, &zero, sizeof zero);
  zmq_close(s);
  zmq_ctx_term(ctx);
  return rc;
}

// ------------------------------------------------------------------------------------------
// Unix domain stream socket (default buffers)

int uds_pub(Ctl* c, const Config& cfg) {
  int ls = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", cfg.endpoint.c_str());
  unlink(cfg.endpoint.c_str());
  if (bind(ls, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || listen(ls, 16) != 0) {
    set_error(c, std::string("uds bind/listen failed: ") + std::strerror(errno));
    return 1;
  }
  c->pub_ready.store(1);
  std::vector<int> conns;
  for (int i = 0; i < cfg.subs; ++i) {
    pollfd p{ls, POLLIN, 0};
    if (poll(&p, 1, 30000) <= 0) {
      set_error(c, "uds subscribers did not connect");
      return 1;
    }
    conns.push_back(accept4(ls, nullptr, nullptr, SOCK_CLOEXEC));
  }
  std::vector<std::byte> buf(cfg.payload);
  PubOps ops;
  ops.begin = [&]() { return buf.data(); };
  ops.commit = [&]() {
    for (int fd : conns) {
      std::size_t off = 0;
      while (off < buf.size()) {
        ssize_t n = write(fd, buf.data() + off, buf.size() - off);
        if (n <= 0) {
          if (n < 0 && errno == EINTR) continue;
          return false;
        }
        off += std::size_t(n);
      }
    }
    return true;
  };
  int rc = run_pub_driver(c, cfg, ops);
  for (int fd : conns) close(fd);
  close(ls);
  unlink(cfg.endpoint.c_str());
  return rc;
}

int uds_sub(Ctl* c, const Config& cfg) {
  while (c->pub_ready.load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", cfg.endpoint.c_str());
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    set_error(c, std::string("uds connect failed: ") + std::strerror(errno));
    return 1;
  }
  std::vector<std::byte> buf(cfg.payload);
  std::size_t have = 0;
  SubOps ops;
  ops.receive = [&](std::int64_t timeout, Received* out) {
    const std::int64_t deadline = now_ns() + timeout;
    const std::int64_t spin_until = now_ns() + spin_ns(cfg);
    while (have < buf.size()) {
      if (now_ns() >= spin_until) {
        pollfd p{fd, POLLIN, 0};
        int ms = int(std::max<std::int64_t>(1, (deadline - now_ns()) / 1000000));
        if (have == 0 && poll(&p, 1, ms) <= 0) return false;
        ssize_t n = read(fd, buf.data() + have, buf.size() - have);
        if (n <= 0) return false;
        have += std::size_t(n);
      } else {
        ssize_t n = recv(fd, buf.data() + have, buf.size() - have, MSG_DONTWAIT);
        if (n > 0) {
          have += std::size_t(n);
        } else if (n == 0) {
          return false;
        } else {
          if (have == 0 && now_ns() > deadline) return false;
          relax();
        }
      }
    }
    have = 0;
    out->data = buf.data();
    out->size = buf.size();
    return true;
  };
  ops.release = [] {};
  int rc = run_sub_driver(c, cfg, ops);
  close(fd);
  return rc;
}

// ------------------------------------------------------------------------------------------
// Role entry point

int run_role(const Config& cfg) {
  pin(cfg.cpu);
  Ctl* c = map_ctl(cfg.ctl_name, false);
  if (!c) {
    std::fprintf(stderr, "bench_bus: cannot map %s\n", cfg.ctl_name.c_str());
    return 2;
  }
  bool pub = cfg.role == "pub";
  if (cfg.impl == "argraph") return pub ? argraph_pub(c, cfg) : argraph_sub(c, cfg);
  if (cfg.impl == "iceoryx") return pub ? iceoryx_pub(c, cfg) : iceoryx_sub(c, cfg);
  if (cfg.impl == "zeromq") return pub ? zeromq_pub(c, cfg) : zeromq_sub(c, cfg);
  if (cfg.impl == "uds") return pub ? uds_pub(c, cfg) : uds_sub(c, cfg);
  return 2;
}

// ------------------------------------------------------------------------------------------
// Orchestrator

// What an interrupted run must clean up (SIGINT / SIGTERM of the orchestrator).
std::vector<pid_t> g_children;
pid_t g_roudi = -1;
char g_ctl_name[128] = "";
char g_endpoint[128] = "";

void on_signal(int sig) {
  for (pid_t p : g_children) kill(p, SIGKILL);
  if (g_roudi > 0) kill(g_roudi, SIGTERM);
  if (g_ctl_name[0]) shm_unlink(g_ctl_name);
  if (g_endpoint[0] == '/') unlink(g_endpoint);
  if (g_roudi > 0) waitpid(g_roudi, nullptr, 0);
  _exit(128 + sig);
}

pid_t spawn(const std::vector<std::string>& args) {
  std::vector<std::string> a = args;
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, 2, 1);  // children never write to our JSON stdout
  pid_t pid = -1;
  if (posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, argv.data(), environ) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&fa);
  if (pid > 0) g_children.push_back(pid);
  return pid;
}

bool wait_pid(pid_t pid, std::int64_t timeout_ns) {
  std::int64_t deadline = now_ns() + timeout_ns;
  for (;;) {
    int st = 0;
    pid_t r = waitpid(pid, &st, WNOHANG);
    if (r == pid) return WIFEXITED(st) && WEXITSTATUS(st) == 0;
    if (r < 0) return false;
    if (now_ns() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

double percentile(std::vector<std::int64_t>& v, double q) {
  if (v.empty()) return NAN;
  std::size_t i = std::size_t(std::min<double>(v.size() - 1, std::floor(q * (v.size() - 1) + 0.5)));
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(i), v.end());
  return double(v[i]) / 1000.0;
}

struct Row {
  std::string impl, mode, placement;
  int subs;
  std::size_t payload;
  double p50 = NAN, p99 = NAN, p999 = NAN, rate = NAN;
  int samples = 0;
  std::string error = {};
};

std::string fmt(double v) {
  if (std::isnan(v)) return "null";
  char b[64];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

std::string json_row(const Row& r, const std::string& cpus) {
  std::string s = "{\"bench\":\"bus_latency\",\"impl\":\"" + r.impl + "\",\"mode\":\"" + r.mode +
                  "\",\"subs\":" + std::to_string(r.subs) +
                  ",\"payload_bytes\":" + std::to_string(r.payload) + ",\"placement\":\"" +
                  r.placement + "\"";
  if (!r.error.empty()) {
    std::string e = r.error;
    std::replace(e.begin(), e.end(), '"', '\'');
    return s + ",\"error\":\"" + e + "\"}";
  }
  char rate[64];
  std::snprintf(rate, sizeof rate, "%.0f", r.rate);
  return s + ",\"p50_us\":" + fmt(r.p50) + ",\"p99_us\":" + fmt(r.p99) +
         ",\"p999_us\":" + fmt(r.p999) + ",\"msgs_per_s\":" + (std::isnan(r.rate) ? "null" : rate) +
         ",\"samples\":" + std::to_string(r.samples) + ",\"cpus\":\"" + cpus + "\"}";
}

Row run_row(const std::string& self, int row_id, const std::string& impl, const std::string& mode,
            int subs, std::size_t payload, const std::string& placement, bool quick,
            std::string* cpus) {
  Row r{impl, mode, placement, subs, payload};
  const int ncpu = int(std::thread::hardware_concurrency());
  int samples = payload <= 4096 ? 2000 : payload <= 1000000 ? 500 : 200;
  if (quick) samples = payload <= 1000000 ? samples / 5 : 60;
  int tput_ms = quick ? 100 : 300;
  std::string ctl_name = "/argraph_bench_ctl_" + std::to_string(getpid()) + "_" + std::to_string(row_id);
  shm_unlink(ctl_name.c_str());
  std::snprintf(g_ctl_name, sizeof g_ctl_name, "%s", ctl_name.c_str());
  Ctl* c = map_ctl(ctl_name, true);
  if (!c) {
    r.error = "cannot create control segment";
    return r;
  }
  std::memset(static_cast<void*>(c), 0, sizeof(Ctl));
  std::string endpoint;
  if (impl == "argraph") endpoint = "bench" + std::to_string(getpid()) + "r" + std::to_string(row_id);
  else endpoint = "/tmp/argraph_bench_" + std::to_string(getpid()) + "_" + std::to_string(row_id);
  std::snprintf(g_endpoint, sizeof g_endpoint, "%s", endpoint.c_str());
  const int pub_cpu = 0;
  auto sub_cpu = [&](int i) {
    if (placement == "same_cpu" || ncpu < 2) return 0;
    return 1 + i % (ncpu - 1);
  };
  *cpus = "pub:" + std::to_string(pub_cpu) + " subs:";
  for (int i = 0; i < subs; ++i) {
    if (i) cpus->push_back(',');
    cpus->append(std::to_string(sub_cpu(i)));
  }
  auto args = [&](const std::string& role, int index, int cpu) {
    return std::vector<std::string>{self, "--role", role, "--impl", impl, "--mode", mode,
                                    "--subs", std::to_string(subs), "--index",
                                    std::to_string(index), "--cpu", std::to_string(cpu),
                                    "--payload", std::to_string(payload), "--samples",
                                    std::to_string(samples), "--tput-ms", std::to_string(tput_ms),
                                    "--ctl", ctl_name, "--endpoint", endpoint, "--placement",
                                    placement, "--row", std::to_string(row_id)};
  };
  pid_t pub = spawn(args("pub", 0, pub_cpu));
  std::int64_t deadline = now_ns() + 30'000'000'000LL;
  while (c->pub_ready.load() == 0 && now_ns() < deadline && c->error[0] == 0)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::vector<pid_t> kids;
  for (int i = 0; i < subs; ++i) kids.push_back(spawn(args("sub", i, sub_cpu(i))));
  bool ok = wait_pid(pub, 300'000'000'000LL);
  for (pid_t k : kids) ok = wait_pid(k, 10'000'000'000LL) && ok;
  std::vector<std::int64_t> lat;
  double rate = INFINITY;
  for (int i = 0; i < subs; ++i) {
    lat.insert(lat.end(), c->lat[i], c->lat[i] + c->nlat[i]);
    if (c->tput_ns[i] > 0) rate = std::min(rate, double(c->tput_count[i]) * 1e9 / double(c->tput_ns[i]));
    else rate = NAN;
  }
  if (c->error[0]) r.error = c->error;
  else if (!ok) r.error = "a benchmark process failed";
  r.samples = int(lat.size());
  r.p50 = percentile(lat, 0.50);
  r.p99 = percentile(lat, 0.99);
  r.p999 = percentile(lat, 0.999);
  r.rate = std::isinf(rate) ? NAN : rate;
  munmap(c, sizeof(Ctl));
  shm_unlink(ctl_name.c_str());
  g_ctl_name[0] = 0;
  if (impl == "iceoryx") {  // runtime sockets iceoryx leaves in /tmp when a process dies
    std::vector<std::string> names{"argraph_bench_pub_" + std::to_string(pub)};
    for (pid_t k : kids) names.push_back("argraph_bench_sub_" + std::to_string(k));
    for (const auto& n : names) {
      unlink(("/tmp/" + n).c_str());
      unlink(("/tmp/" + n + ".lock").c_str());
    }
  }
  g_children.clear();
  if (impl == "argraph") {
    auto cleaned = argraph::bus::clean_dead_segments(argraph::bus::Graph{endpoint});
    (void)cleaned;
  }
  return r;
}

pid_t start_roudi(const std::string& roudi, const std::string& cfg_path, std::string* err) {
  FILE* f = std::fopen(cfg_path.c_str(), "w");
  if (!f) {
    *err = "cannot write " + cfg_path;
    return -1;
  }
  std::fprintf(f,
               "[general]\nversion = 1\n\n[[segment]]\n\n"
               "[[segment.mempool]]\nsize = 1024\ncount = 512\n\n"
               "[[segment.mempool]]\nsize = 8192\ncount = 512\n\n"
               "[[segment.mempool]]\nsize = 1048576\ncount = 64\n\n"
               "[[segment.mempool]]\nsize = 8388608\ncount = 48\n");
  std::fclose(f);
  std::vector<std::string> a{roudi, "-c", cfg_path, "-m", "off", "-l", "warning"};
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, 2, 1);
  pid_t pid = -1;
  if (posix_spawn(&pid, roudi.c_str(), &fa, nullptr, argv.data(), environ) != 0) {
    *err = "cannot start " + roudi;
    pid = -1;
  }
  posix_spawn_file_actions_destroy(&fa);
  if (pid < 0) return -1;
  // RouDi is ready once its management segment exists.
  std::int64_t deadline = now_ns() + 20'000'000'000LL;
  for (;;) {
    struct stat st {};
    if (stat("/dev/shm/iceoryx_mgmt", &st) == 0) break;
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      *err = "iox-roudi exited at start (another RouDi running?)";
      return -1;
    }
    if (now_ns() > deadline) {
      *err = "iox-roudi did not come up";
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  return pid;
}

void stop_roudi(pid_t pid) {
  if (pid <= 0) return;
  kill(pid, SIGTERM);
  if (!wait_pid(pid, 10'000'000'000LL)) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
  }
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::size_t p = 0;
  while (p <= s.size()) {
    std::size_t q = s.find(',', p);
    if (q == std::string::npos) q = s.size();
    if (q > p) out.push_back(s.substr(p, q - p));
    p = q + 1;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  Config cfg;
  bool quick = false, same_cpu = true;
  std::string impls = "argraph,iceoryx,zeromq,uds";
  std::string payloads = "64,4096,921600,8294400";
  std::string roudi = "/usr/bin/iox-roudi";
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_bus: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--role") cfg.role = next();
    else if (a == "--impl") { cfg.impl = next(); impls = cfg.impl; }
    else if (a == "--mode") cfg.mode = next();
    else if (a == "--subs") cfg.subs = std::atoi(next().c_str());
    else if (a == "--index") cfg.index = std::atoi(next().c_str());
    else if (a == "--cpu") cfg.cpu = std::atoi(next().c_str());
    else if (a == "--payload") { payloads = next(); cfg.payload = std::strtoull(payloads.c_str(), nullptr, 10); }
    else if (a == "--samples") cfg.samples = std::atoi(next().c_str());
    else if (a == "--tput-ms") cfg.tput_ms = std::atoi(next().c_str());
    else if (a == "--ctl") cfg.ctl_name = next();
    else if (a == "--endpoint") cfg.endpoint = next();
    else if (a == "--placement") cfg.placement = next();
    else if (a == "--row") cfg.row = std::atoi(next().c_str());
    else if (a == "--quick") quick = true;
    else if (a == "--no-same-cpu") same_cpu = false;
    else if (a == "--roudi") roudi = next();
    else if (a == "--help" || a == "-h") {
      std::printf(
          "bench_bus [--quick] [--impl argraph,iceoryx,zeromq,uds] [--payload 64,4096,...]\n"
          "          [--no-same-cpu] [--roudi /usr/bin/iox-roudi]\n"
          "Cross-process latency (p50/p99/p99.9, us) and throughput of the argraph bus and its\n"
          "peers; one JSON line per row on stdout.\n");
      return 0;
    } else {
      std::fprintf(stderr, "bench_bus: unknown argument '%s' (see --help)\n", a.c_str());
      return 2;
    }
  }
  if (!cfg.role.empty()) return run_role(cfg);

  signal(SIGPIPE, SIG_IGN);
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  const std::string self = "/proc/self/exe";
  std::vector<std::size_t> sizes;
  for (auto& p : split(payloads)) {
    char* end = nullptr;
    unsigned long long v = std::strtoull(p.c_str(), &end, 10);
    if (!end || *end || v < 64) {
      std::fprintf(stderr, "bench_bus: --payload '%s': expected byte counts >= 64\n", p.c_str());
      return 2;
    }
    sizes.push_back(std::size_t(v));
  }
  std::vector<Row> rows;
  int row_id = 0;
  const std::vector<std::string> impl_list = split(impls);
  for (const std::string& impl : impl_list) {
    if (impl != "argraph" && impl != "iceoryx" && impl != "zeromq" && impl != "uds") {
      std::fprintf(stderr, "bench_bus: unknown impl '%s'\n", impl.c_str());
      return 2;
    }
  }
  // The peers run one after the other for each configuration (not one peer for all
  // configurations, then the next), so that they see the same background load: the ratios
  // are what count. RouDi lives for the whole run.
  pid_t roudi_pid = -1;
  std::string roudi_err;
  const std::string roudi_cfg = "/tmp/argraph_bench_roudi_" + std::to_string(getpid()) + ".toml";
  if (std::find(impl_list.begin(), impl_list.end(), "iceoryx") != impl_list.end())
    roudi_pid = start_roudi(roudi, roudi_cfg, &roudi_err);
  g_roudi = roudi_pid;
  for (const std::string mode : {"futex", "spin"}) {
    for (int subs : {1, 4}) {
      std::vector<std::string> placements{"cross_cpu"};
      if (same_cpu && subs == 1 && mode == std::string("futex")) placements.push_back("same_cpu");
      for (const std::string& placement : placements) {
        for (std::size_t payload : sizes) {
          for (const std::string& impl : impl_list) {
            Row r{impl, mode, placement, subs, payload};
            std::string cpus;
            if (impl == "iceoryx" && roudi_pid < 0) r.error = roudi_err;
            else r = run_row(self, row_id++, impl, mode, subs, payload, placement, quick, &cpus);
            std::printf("%s\n", json_row(r, cpus).c_str());
            std::fflush(stdout);
            rows.push_back(r);
          }
        }
      }
    }
  }
  if (roudi_pid > 0) stop_roudi(roudi_pid);
  g_roudi = -1;
  std::remove(roudi_cfg.c_str());
  // Goals of the issue, as ratios of p50s measured above.
  auto find = [&](const std::string& impl, const std::string& mode, int subs, std::size_t payload,
                  const std::string& placement) -> const Row* {
    for (const Row& r : rows)
      if (r.impl == impl && r.mode == mode && r.subs == subs && r.payload == payload &&
          r.placement == placement && r.error.empty())
        return &r;
    return nullptr;
  };
  for (const std::string mode : {"futex", "spin"}) {
    for (int subs : {1, 4}) {
      for (const std::string placement : {"cross_cpu", "same_cpu"}) {
        const Row* a64 = find("argraph", mode, subs, 64, placement);
        const Row* a8m = find("argraph", mode, subs, 8294400, placement);
        if (a64 && a8m)
          std::printf("{\"bench\":\"bus_goal\",\"goal\":\"p50_8MiB_over_p50_64B<=1.5\",\"mode\":\"%s\","
                      "\"subs\":%d,\"placement\":\"%s\",\"ratio\":%.2f}\n",
                      mode.c_str(), subs, placement.c_str(), a8m->p50 / a64->p50);
        const Row* a1m = find("argraph", mode, subs, 921600, placement);
        for (const char* peer : {"zeromq", "uds"}) {
          const Row* p = find(peer, mode, subs, 921600, placement);
          if (a1m && p)
            std::printf("{\"bench\":\"bus_goal\",\"goal\":\"p50_921600_over_%s<=0.05\",\"mode\":\"%s\","
                        "\"subs\":%d,\"placement\":\"%s\",\"ratio\":%.4f}\n",
                        peer, mode.c_str(), subs, placement.c_str(), a1m->p50 / p->p50);
        }
        for (std::size_t payload : sizes) {
          const Row* a = find("argraph", mode, subs, payload, placement);
          const Row* i = find("iceoryx", mode, subs, payload, placement);
          if (a && i)
            std::printf("{\"bench\":\"bus_goal\",\"goal\":\"p50_over_iceoryx<=1.5\",\"mode\":\"%s\","
                        "\"subs\":%d,\"placement\":\"%s\",\"payload_bytes\":%zu,\"ratio\":%.2f}\n",
                        mode.c_str(), subs, placement.c_str(), payload, a->p50 / i->p50);
        }
      }
    }
  }
  return 0;
}

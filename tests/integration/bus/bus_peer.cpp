// bus_peer: a small helper process for the bus integration tests. Each mode is one role:
//
//   bus_peer pub GRAPH TOPIC COUNT BYTES [single] [hang]
//       publish COUNT checksummed messages of BYTES (0 = forever); "hang": sleep afterwards.
//   bus_peer loan_hang GRAPH TOPIC SLOTS   create a single publisher, loan a slot, sleep.
//   bus_peer sub GRAPH TOPIC COUNT [reliable] [slow]
//       read COUNT messages, verify each checksum and the sequence order; exit 0 when all fine.
//   bus_peer hold GRAPH TOPIC       take one message, print "holding", sleep with the lease.
//   bus_peer latch GRAPH TOPIC COUNT DEPTH   publish COUNT messages with history, print "done",
//       sleep (keeps the segment alive for late joiners).
//   bus_peer many GRAPH N           create N topics (a publisher and a subscriber each), print
//       "ready", sleep (to be killed).
//   bus_peer rss GRAPH TOPIC COUNT  reliable subscriber: read COUNT messages, print
//       "rss <kB after 10%> <kB at end>".
//
// Every line printed goes to stdout, flushed. Exit codes: 0 ok, 1 verification failed, 2 usage
// or bus error.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "argraph/bus/bus.h"
#include "checksum.h"

using namespace argraph::bus;
using namespace std::chrono_literals;

namespace {

[[noreturn]] void die(const std::string& what) {
  std::fprintf(stderr, "bus_peer: %s\n", what.c_str());
  std::exit(2);
}

void say(const char* line) {
  std::printf("%s\n", line);
  std::fflush(stdout);
}

[[noreturn]] void sleep_forever() {
  for (;;) std::this_thread::sleep_for(1s);
}

bool has_flag(int argc, char** argv, int from, const char* flag) {
  for (int i = from; i < argc; ++i)
    if (std::strcmp(argv[i], flag) == 0) return true;
  return false;
}

long rss_kb() {
  FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return -1;
  char line[256];
  long kb = -1;
  while (std::fgets(line, sizeof line, f))
    if (std::strncmp(line, "VmRSS:", 6) == 0) kb = std::atol(line + 6);
  std::fclose(f);
  return kb;
}

TopicOptions topic_options(std::size_t bytes, std::uint32_t slots, bool single) {
  TopicOptions o;
  o.slot_bytes = bytes < 64 ? 64 : bytes;
  o.slots = slots;
  o.single_publisher = single;
  return o;
}

int run_pub(int argc, char** argv) {
  if (argc < 6) die("usage: pub GRAPH TOPIC COUNT BYTES [single] [hang]");
  Graph g{argv[2]};
  long count = std::atol(argv[4]);
  std::size_t bytes = std::strtoul(argv[5], nullptr, 10);
  bool single = has_flag(argc, argv, 6, "single");
  auto pub = Publisher::create(g, argv[3], TypeId{"test.Checked", 42},
                               topic_options(bytes, 8, single));
  if (!pub) die(pub.error().message);
  say("ready");
  std::uint64_t seed = std::uint64_t(getpid()) << 20;
  for (long i = 0; count == 0 || i < count; ++i) {
    auto loan = pub->loan();
    if (!loan) die(loan.error().message);
    fill_checked(loan->buffer().first(bytes), seed + std::uint64_t(i));
    auto r = pub->publish(std::move(*loan), bytes, std::int64_t(i));
    if (!r) die(r.error().message);
  }
  say("done");
  if (has_flag(argc, argv, 6, "hang")) sleep_forever();
  return 0;
}

int run_loan_hang(int argc, char** argv) {
  if (argc < 5) die("usage: loan_hang GRAPH TOPIC SLOTS");
  Graph g{argv[2]};
  auto pub = Publisher::create(g, argv[3], TypeId{"test.Checked", 42},
                               topic_options(4096, std::uint32_t(std::atoi(argv[4])), true));
  if (!pub) die(pub.error().message);
  auto loan = pub->loan();
  if (!loan) die(loan.error().message);
  std::memset(loan->buffer().data(), 0xAB, 100);  // half-written message, never published
  say("loaned");
  sleep_forever();
}

int run_sub(int argc, char** argv) {
  if (argc < 5) die("usage: sub GRAPH TOPIC COUNT [reliable] [slow]");
  Graph g{argv[2]};
  long count = std::atol(argv[4]);
  SubscriberOptions so;
  bool reliable = has_flag(argc, argv, 5, "reliable");
  bool slow = has_flag(argc, argv, 5, "slow");
  if (reliable) so.reliability = Reliability::kReliable;
  auto sub = Subscriber::create(g, argv[3], TypeId{"test.Checked", 42}, so);
  if (!sub) die(sub.error().message);
  say("ready");
  long got = 0;
  std::uint64_t last_seq = 0;
  auto deadline = std::chrono::steady_clock::now() + 120s;
  while (got < count) {
    if (std::chrono::steady_clock::now() > deadline) die("timed out after " + std::to_string(got));
    auto w = sub->wait(1s);
    if (!w) die(w.error().message);
    for (;;) {
      auto s = sub->take();
      if (!s) die(s.error().message);
      if (!s->has_value()) break;
      if (!verify_checked((*s)->data())) {
        std::printf("torn seq=%llu\n", (unsigned long long)(*s)->sequence());
        return 1;
      }
      if ((*s)->sequence() <= last_seq) {
        std::printf("out of order %llu after %llu\n", (unsigned long long)(*s)->sequence(),
                    (unsigned long long)last_seq);
        return 1;
      }
      if (reliable && (*s)->sequence() != last_seq + 1) {
        std::printf("gap %llu after %llu\n", (unsigned long long)(*s)->sequence(),
                    (unsigned long long)last_seq);
        return 1;
      }
      last_seq = (*s)->sequence();
      ++got;
      if (slow) std::this_thread::sleep_for(200us);
    }
  }
  std::printf("ok %ld drops %llu\n", got, (unsigned long long)sub->drops());
  std::fflush(stdout);
  if (reliable && sub->drops() != 0) return 1;
  return 0;
}

int run_hold(int argc, char** argv) {
  if (argc < 4) die("usage: hold GRAPH TOPIC");
  Graph g{argv[2]};
  SubscriberOptions so;
  so.history = 1;
  auto sub = Subscriber::create(g, argv[3], TypeId{}, so);
  if (!sub) die(sub.error().message);
  for (;;) {
    auto w = sub->wait(1s);
    if (!w) die(w.error().message);
    auto s = sub->take();
    if (!s) die(s.error().message);
    if (s->has_value()) {
      std::optional<Sample> held = std::move(*s);
      say("holding");
      sleep_forever();
    }
  }
}

int run_latch(int argc, char** argv) {
  if (argc < 6) die("usage: latch GRAPH TOPIC COUNT DEPTH");
  Graph g{argv[2]};
  long count = std::atol(argv[4]);
  TopicOptions o = topic_options(256, 8, false);
  o.history_depth = std::uint32_t(std::atoi(argv[5]));
  auto pub = Publisher::create(g, argv[3], TypeId{"test.Text", 7}, o);
  if (!pub) die(pub.error().message);
  for (long i = 0; i < count; ++i) {
    std::string text = std::to_string(i);
    auto r = pub->publish_copy(std::as_bytes(std::span<const char>(text.data(), text.size())), i);
    if (!r) die(r.error().message);
  }
  say("done");
  sleep_forever();
}

int run_many(int argc, char** argv) {
  if (argc < 4) die("usage: many GRAPH N");
  Graph g{argv[2]};
  int n = std::atoi(argv[3]);
  std::vector<Publisher> pubs;
  std::vector<Subscriber> subs;
  for (int i = 0; i < n; ++i) {
    std::string topic = "/many/t" + std::to_string(i);
    auto p = Publisher::create(g, topic, TypeId{"test.Many", 1}, topic_options(256, 4, false));
    if (!p) die(p.error().message);
    auto s = Subscriber::create(g, topic, TypeId{"test.Many", 1});
    if (!s) die(s.error().message);
    pubs.push_back(std::move(*p));
    subs.push_back(std::move(*s));
  }
  say("ready");
  sleep_forever();
}

int run_rss(int argc, char** argv) {
  if (argc < 5) die("usage: rss GRAPH TOPIC COUNT");
  Graph g{argv[2]};
  long count = std::atol(argv[4]);
  SubscriberOptions so;
  so.reliability = Reliability::kReliable;
  auto sub = Subscriber::create(g, argv[3], TypeId{}, so);
  if (!sub) die(sub.error().message);
  say("ready");
  long got = 0;
  long early = -1;
  std::uint64_t sum = 0;
  while (got < count) {
    auto w = sub->wait(10s);
    if (!w) die(w.error().message);
    if (!*w) die("no message for 10 s after " + std::to_string(got));
    for (;;) {
      auto s = sub->take();
      if (!s) die(s.error().message);
      if (!s->has_value()) break;
      auto d = (*s)->data();
      if (!d.empty()) sum += std::uint64_t(d[0]) + std::uint64_t(d[d.size() - 1]);
      ++got;
      if (got == count / 10) early = rss_kb();
    }
  }
  std::printf("rss %ld %ld sum %llu\n", early, rss_kb(), (unsigned long long)sum);
  std::fflush(stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) die("usage: bus_peer MODE ...");
  std::string mode = argv[1];
  if (mode == "pub") return run_pub(argc, argv);
  if (mode == "loan_hang") return run_loan_hang(argc, argv);
  if (mode == "sub") return run_sub(argc, argv);
  if (mode == "hold") return run_hold(argc, argv);
  if (mode == "latch") return run_latch(argc, argv);
  if (mode == "many") return run_many(argc, argv);
  if (mode == "rss") return run_rss(argc, argv);
  die("unknown mode " + mode);
}

// Integration tests of argraph::bus with real processes (the helper bus_peer, found through
// ARGRAPH_BIN_DIR or next to this test binary): cross-process delivery, SIGKILL of
// publishers and subscribers, restart, late joiners, reliable back-pressure, segment
// lifetime and cleaning, and the RSS of a long-running subscriber.
#include <dirent.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "argraph/bus/bus.h"
#include "checksum.h"

extern char** environ;

namespace argraph::bus {
namespace {

using namespace std::chrono_literals;

const TypeId kChecked{"test.Checked", 42};

std::string peer_path() {
  std::vector<std::string> dirs;
  if (const char* d = std::getenv("ARGRAPH_BIN_DIR")) dirs.push_back(d);
  char self[4096];
  ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n > 0) {
    self[n] = 0;
    std::string s(self);
    dirs.push_back(s.substr(0, s.rfind('/')));
    dirs.push_back(s.substr(0, s.rfind('/')) + "/../bin");
  }
  dirs.push_back(ARGRAPH_BIN_DIR);
  for (const auto& d : dirs) {
    std::string p = d + "/bus_peer";
    if (access(p.c_str(), X_OK) == 0) return p;
  }
  return "";
}

Graph unique_graph() {
  static std::atomic<int> counter{0};
  return Graph{"it" + std::to_string(getpid()) + "_" + std::to_string(counter++)};
}

std::vector<std::string> segment_files(const Graph& g) {
  std::vector<std::string> out;
  std::string prefix = "argraph." + g.name + ".";
  if (DIR* d = opendir("/dev/shm")) {
    while (dirent* e = readdir(d))
      if (std::strncmp(e->d_name, prefix.c_str(), prefix.size()) == 0) out.push_back(e->d_name);
    closedir(d);
  }
  return out;
}

void remove_segments(const Graph& g) {
  for (const auto& f : segment_files(g)) shm_unlink(("/" + f).c_str());
}

// A child process running bus_peer with its stdout on a pipe.
class Child {
 public:
  explicit Child(std::vector<std::string> args) {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) return;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    std::string exe = peer_path();
    args.insert(args.begin(), exe);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, exe.c_str(), &fa, nullptr, argv.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    fd_ = fds[0];
  }
  ~Child() {
    if (pid_ > 0 && !reaped_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (fd_ >= 0) close(fd_);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  pid_t pid() const { return pid_; }

  /// The next line of the child's stdout, or "" at EOF / timeout.
  std::string read_line(std::chrono::milliseconds timeout = 60s) {
    auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      auto nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string line = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return line;
      }
      auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return "";
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, int(left.count())) <= 0) return "";
      char tmp[512];
      ssize_t n = read(fd_, tmp, sizeof tmp);
      if (n <= 0) return "";
      buf_.append(tmp, std::size_t(n));
    }
  }

  void kill_now() {
    if (pid_ > 0 && !reaped_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status_, 0);
      reaped_ = true;
    }
  }

  /// Waits for the child to exit (up to timeout); returns its exit code, -1 on timeout/signal.
  int wait_exit(std::chrono::milliseconds timeout = 120s) {
    auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!reaped_) {
      pid_t r = waitpid(pid_, &status_, WNOHANG);
      if (r == pid_) {
        reaped_ = true;
        break;
      }
      if (std::chrono::steady_clock::now() > deadline) return -1;
      std::this_thread::sleep_for(2ms);
    }
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
  }

 private:
  pid_t pid_ = -1;
  int fd_ = -1;
  int status_ = 0;
  bool reaped_ = false;
  std::string buf_;
};

// Waits until /proc says the process is stopped (SIGSTOP is delivered asynchronously).
bool wait_stopped(pid_t pid) {
  for (int i = 0; i < 10000; ++i) {
    char path[64];
    std::snprintf(path, sizeof path, "/proc/%d/stat", int(pid));
    if (FILE* f = std::fopen(path, "r")) {
      char buf[512] = {};
      std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
      std::fclose(f);
      buf[n] = 0;
      const char* p = std::strrchr(buf, ')');
      if (p && (p[2] == 'T' || p[2] == 't')) return true;
    }
    std::this_thread::sleep_for(1ms);
  }
  return false;
}

class BusProcesses : public ::testing::Test {
 protected:
  void SetUp() override {
    if (peer_path().empty()) GTEST_FAIL() << "bus_peer not found (set ARGRAPH_BIN_DIR)";
    graph_ = unique_graph();
  }
  void TearDown() override { remove_segments(graph_); }
  Graph graph_;
};

TopicOptions checked_options(std::size_t bytes, std::uint32_t slots) {
  TopicOptions o;
  o.slot_bytes = bytes;
  o.slots = slots;
  return o;
}

TEST_F(BusProcesses, SubscriberProcessReceivesEveryVerifiedMessage) {
  PublisherOptions po;
  po.reliable_timeout = 60s;
  auto pub = Publisher::create(graph_, "/x", kChecked, checked_options(4096, 8), po);
  ASSERT_TRUE(pub) << pub.error().message;
  Child sub({"sub", graph_.name, "/x", "500", "reliable"});
  ASSERT_EQ(sub.read_line(), "ready");
  for (int i = 0; i < 500; ++i) {
    auto loan = pub->loan();
    ASSERT_TRUE(loan) << loan.error().message;
    fill_checked(loan->buffer().first(4096), std::uint64_t(i));
    ASSERT_TRUE(pub->publish(std::move(*loan), 4096, i));
  }
  EXPECT_EQ(sub.read_line(), "ok 500 drops 0");
  EXPECT_EQ(sub.wait_exit(), 0);
}

TEST_F(BusProcesses, PublisherProcessReachesSubscriberThatCameFirst) {
  // The subscriber creates the topic with default options; the publisher process, asking for
  // other options, replaces the segment and the subscriber follows it.
  auto sub = Subscriber::create(graph_, "/first", kChecked);
  ASSERT_TRUE(sub) << sub.error().message;
  Child pub({"pub", graph_.name, "/first", "200", "65536", "single", "hang"});
  ASSERT_EQ(pub.read_line(), "ready");
  int got = 0;
  auto deadline = std::chrono::steady_clock::now() + 60s;
  std::uint64_t last = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    auto w = sub->wait(100ms);
    ASSERT_TRUE(w);
    auto s = sub->take();
    ASSERT_TRUE(s) << s.error().message;
    if (!s->has_value()) {
      if (last == 200) break;
      continue;
    }
    ASSERT_TRUE(verify_checked((*s)->data()));
    EXPECT_GT((*s)->sequence(), last);
    last = (*s)->sequence();
    EXPECT_EQ((*s)->publisher_pid(), std::uint32_t(pub.pid()));
    ++got;
  }
  EXPECT_EQ(last, 200u);
  EXPECT_GT(got, 0);
  EXPECT_EQ(std::uint64_t(got) + sub->drops(), 200u);
}

TEST_F(BusProcesses, ReliableSubscriberProcessFirstLosesNothingAcrossReplacement) {
  // The reliable subscriber process creates the topic (provisional, default options) and is
  // stopped, so it notices the replacement only after the publisher (other options) has
  // started publishing: it must still get every message, in order.
  Child sub({"sub", graph_.name, "/rel_first", "300", "reliable", "slow"});
  ASSERT_EQ(sub.read_line(), "ready");
  kill(sub.pid(), SIGSTOP);
  ASSERT_TRUE(wait_stopped(sub.pid()));
  PublisherOptions po;
  po.reliable_timeout = 60s;
  auto pub = Publisher::create(graph_, "/rel_first", kChecked, checked_options(4096, 4), po);
  ASSERT_TRUE(pub) << pub.error().message;
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  EXPECT_EQ(pub->subscriber_count(), 1u);
  kill(sub.pid(), SIGCONT);
  for (int i = 0; i < 300; ++i) {
    auto loan = pub->loan();
    ASSERT_TRUE(loan) << "message " << i << ": " << loan.error().message;
    fill_checked(loan->buffer().first(1000), std::uint64_t(i));
    ASSERT_TRUE(pub->publish(std::move(*loan), 1000, i));
  }
  EXPECT_EQ(sub.read_line(), "ok 300 drops 0");
  EXPECT_EQ(sub.wait_exit(), 0);
}

TEST_F(BusProcesses, KilledSubscriberCarriedOverByReplacementDoesNotBlockPublisher) {
  Child sub({"sub", graph_.name, "/killed_first", "1000", "reliable"});
  ASSERT_EQ(sub.read_line(), "ready");
  kill(sub.pid(), SIGSTOP);
  ASSERT_TRUE(wait_stopped(sub.pid()));
  PublisherOptions po;
  po.reliable_timeout = 5s;
  auto pub = Publisher::create(graph_, "/killed_first", kChecked, checked_options(256, 3), po);
  ASSERT_TRUE(pub) << pub.error().message;
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  sub.kill_now();  // dies without ever following the replacement
  for (int i = 0; i < 20; ++i) {
    auto loan = pub->loan();
    ASSERT_TRUE(loan) << "message " << i << ": " << loan.error().message;
    fill_checked(loan->buffer().first(64), std::uint64_t(i));
    ASSERT_TRUE(pub->publish(std::move(*loan), 64, i));
  }
  EXPECT_EQ(pub->reliable_subscriber_count(), 0u);
}

TEST_F(BusProcesses, PublisherKilledMidWriteNeverExposesTornMessage) {
  constexpr int kKills = 200;
  constexpr std::size_t kBytes = 256 * 1024;
  std::atomic<bool> stop{false};
  std::atomic<long> received{0}, torn{0};
  std::unique_ptr<Child> first =
      std::make_unique<Child>(std::vector<std::string>{"pub", graph_.name, "/crash", "0",
                                                       std::to_string(kBytes), "single"});
  ASSERT_EQ(first->read_line(), "ready");
  auto sub = Subscriber::create(graph_, "/crash", kChecked);
  ASSERT_TRUE(sub) << sub.error().message;
  std::thread reader([&] {
    while (!stop.load()) {
      auto w = sub->wait(10ms);
      if (!w) break;
      for (;;) {
        auto s = sub->take();
        if (!s || !s->has_value()) break;
        if (verify_checked((*s)->data())) ++received;
        else ++torn;
      }
    }
  });
  std::mt19937 rng(12345);
  int restarts_ok = 1;
  first->kill_now();
  first.reset();
  for (int i = 1; i < kKills; ++i) {
    Child c({"pub", graph_.name, "/crash", "0", std::to_string(kBytes), "single"});
    std::string line = c.read_line();
    if (line == "ready") ++restarts_ok;
    else ADD_FAILURE() << "restart " << i << " did not take the topic back";
    std::this_thread::sleep_for(std::chrono::microseconds(rng() % 3000));
    c.kill_now();
  }
  std::this_thread::sleep_for(50ms);
  stop = true;
  reader.join();
  EXPECT_EQ(torn.load(), 0);
  EXPECT_EQ(restarts_ok, kKills);
  EXPECT_GT(received.load(), 0);
  std::printf("received %ld verified messages across %d publisher kills\n", received.load(),
              kKills);
}

TEST_F(BusProcesses, KilledSubscriberLeaseIsReclaimed) {
  auto pub = Publisher::create(graph_, "/lease", kChecked, checked_options(256, 2));
  ASSERT_TRUE(pub) << pub.error().message;
  ASSERT_TRUE(pub->publish_copy(std::as_bytes(std::span<const char>("abc", 3)), 1));
  Child holder({"hold", graph_.name, "/lease"});
  ASSERT_EQ(holder.read_line(), "holding");
  auto a = pub->loan();
  ASSERT_TRUE(a) << a.error().message;
  auto pinned = pub->loan();  // the other slot is leased by the live holder
  ASSERT_FALSE(pinned);
  EXPECT_EQ(pinned.error().code, Error::kNoSlot);
  holder.kill_now();
  auto b = pub->loan();  // the dead holder's lease is reclaimed
  EXPECT_TRUE(b) << b.error().message;
}

TEST_F(BusProcesses, RestartedPublisherTakesTopicBackAndItsLoan) {
  auto sub = Subscriber::create(graph_, "/restart", kChecked);
  ASSERT_TRUE(sub);
  Child old({"loan_hang", graph_.name, "/restart", "2"});
  ASSERT_EQ(old.read_line(), "loaned");
  TopicOptions o = checked_options(4096, 2);
  o.single_publisher = true;
  auto refused = Publisher::create(graph_, "/restart", kChecked, o);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, Error::kPublisherExists);
  old.kill_now();
  auto pub = Publisher::create(graph_, "/restart", kChecked, o);
  ASSERT_TRUE(pub) << pub.error().message;
  auto l1 = pub->loan();
  auto l2 = pub->loan();  // the dead publisher's loaned slot is free again
  ASSERT_TRUE(l1) << l1.error().message;
  ASSERT_TRUE(l2) << l2.error().message;
  auto none = sub->take();  // the half-written loan was never visible
  ASSERT_TRUE(none);
  EXPECT_FALSE(none->has_value());
  fill_checked(l1->buffer().first(64), 9);
  ASSERT_TRUE(pub->publish(std::move(*l1), 64, 9));
  auto s = sub->take();
  ASSERT_TRUE(s && s->has_value());
  EXPECT_TRUE(verify_checked((*s)->data()));
}

TEST_F(BusProcesses, LateJoinerGetsHistoryOfLivePublisherProcess) {
  Child latch({"latch", graph_.name, "/latched", "10", "3"});
  ASSERT_EQ(latch.read_line(), "done");
  SubscriberOptions so;
  so.history = 3;
  auto sub = Subscriber::create(graph_, "/latched", TypeId{"test.Text", 7}, so);
  ASSERT_TRUE(sub) << sub.error().message;
  std::vector<std::string> got;
  for (;;) {
    auto s = sub->take();
    ASSERT_TRUE(s);
    if (!s->has_value()) break;
    got.emplace_back(reinterpret_cast<const char*>((*s)->data().data()), (*s)->data().size());
  }
  EXPECT_EQ(got, (std::vector<std::string>{"7", "8", "9"}));
}

TEST_F(BusProcesses, ReliableSubscriberProcessBacksPressureWithoutLoss) {
  PublisherOptions po;
  po.reliable_timeout = 60s;
  auto pub = Publisher::create(graph_, "/rel", kChecked, checked_options(4096, 4), po);
  ASSERT_TRUE(pub);
  Child sub({"sub", graph_.name, "/rel", "1000", "reliable", "slow"});
  ASSERT_EQ(sub.read_line(), "ready");
  EXPECT_EQ(pub->reliable_subscriber_count(), 1u);
  for (int i = 0; i < 1000; ++i) {
    auto loan = pub->loan();
    ASSERT_TRUE(loan) << "message " << i << ": " << loan.error().message;
    fill_checked(loan->buffer().first(1000), std::uint64_t(i));
    ASSERT_TRUE(pub->publish(std::move(*loan), 1000, i));
  }
  EXPECT_EQ(sub.read_line(), "ok 1000 drops 0");
  EXPECT_EQ(sub.wait_exit(), 0);
}

TEST_F(BusProcesses, ReliableTimeoutAcrossProcessesWhenReaderStalls) {
  PublisherOptions po;
  po.reliable_timeout = 200ms;
  auto pub = Publisher::create(graph_, "/stall", kChecked, checked_options(256, 3), po);
  ASSERT_TRUE(pub);
  // A reliable subscriber process that is alive but stopped (SIGSTOP) reads nothing.
  Child reader({"sub", graph_.name, "/stall", "1000000", "reliable", "slow"});
  ASSERT_EQ(reader.read_line(), "ready");
  kill(reader.pid(), SIGSTOP);
  ASSERT_TRUE(wait_stopped(reader.pid()));
  int ok = 0;
  Error err = Error::kInvalidArgument;
  for (int i = 0; i < 20; ++i) {
    auto loan = pub->loan();
    if (!loan) {
      err = loan.error().code;
      break;
    }
    fill_checked(loan->buffer().first(64), std::uint64_t(i));
    ASSERT_TRUE(pub->publish(std::move(*loan), 64, i));
    ++ok;
  }
  EXPECT_LE(ok, 3);
  EXPECT_EQ(err, Error::kNoSlot);
  kill(reader.pid(), SIGCONT);
  reader.kill_now();
  // The dead reliable reader no longer holds the publisher back.
  auto loan = pub->loan();
  EXPECT_TRUE(loan) << loan.error().message;
}

TEST_F(BusProcesses, NoSegmentLeftAfterCleanExitOfAllParticipants) {
  Child sub({"sub", graph_.name, "/clean", "50", "reliable"});
  ASSERT_EQ(sub.read_line(), "ready");
  Child pub({"pub", graph_.name, "/clean", "50", "1024"});
  ASSERT_EQ(pub.read_line(), "ready");
  EXPECT_EQ(pub.wait_exit(), 0);
  EXPECT_EQ(sub.wait_exit(), 0);
  EXPECT_TRUE(segment_files(graph_).empty());
}

TEST_F(BusProcesses, CleanDeadSegmentsRemovesGraphOfKilledProcess) {
  Child many({"many", graph_.name, "3"});
  ASSERT_EQ(many.read_line(), "ready");
  EXPECT_EQ(segment_files(graph_).size(), 3u);
  auto live = clean_dead_segments(graph_);
  ASSERT_TRUE(live);
  EXPECT_TRUE(live->empty());  // everyone alive: nothing removed
  many.kill_now();
  auto topics = list_topics(graph_);
  ASSERT_TRUE(topics);
  ASSERT_EQ(topics->size(), 3u);
  for (const auto& t : *topics) {
    EXPECT_EQ(t.publishers, 0u) << t.topic;
    EXPECT_EQ(t.subscribers, 0u) << t.topic;
  }
  auto removed = clean_dead_segments(graph_);
  ASSERT_TRUE(removed);
  EXPECT_EQ(*removed, (std::vector<std::string>{"/many/t0", "/many/t1", "/many/t2"}));
  EXPECT_TRUE(segment_files(graph_).empty());
}

TEST_F(BusProcesses, RestartWithOtherOptionsOrTypeReplacesSegmentOfDeadProcesses) {
  Child many({"many", graph_.name, "2"});
  ASSERT_EQ(many.read_line(), "ready");
  // While its participants live, other options are refused...
  auto refused = Publisher::create(graph_, "/many/t0", TypeId{}, checked_options(8192, 6));
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, Error::kOptionsMismatch);
  many.kill_now();
  // ...once they are all dead, a restarted publisher with new options takes the topic over,
  auto pub = Publisher::create(graph_, "/many/t0", TypeId{}, checked_options(8192, 6));
  ASSERT_TRUE(pub) << pub.error().message;
  EXPECT_EQ(pub->slot_bytes(), 8192u);
  // and so does one with another type on a segment whose type was fixed by the dead ones.
  auto typed = Subscriber::create(graph_, "/many/t1", TypeId{"test.Other", 5});
  ASSERT_TRUE(typed) << typed.error().message;
  EXPECT_EQ(typed->type().name, "test.Other");
}

TEST_F(BusProcesses, SubscriberRssDoesNotGrowOverOneMillionMessages) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's quarantine keeps freed memory: RSS grows by design";
#endif
  constexpr long kCount = 1000000;
  PublisherOptions po;
  po.reliable_timeout = 60s;
  auto pub = Publisher::create(graph_, "/rss", TypeId{}, checked_options(64, 64), po);
  ASSERT_TRUE(pub);
  Child sub({"rss", graph_.name, "/rss", std::to_string(kCount)});
  ASSERT_EQ(sub.read_line(), "ready");
  std::byte msg[64] = {};
  for (long i = 0; i < kCount; ++i) {
    msg[0] = std::byte(i);
    auto r = pub->publish_copy(msg, i);
    ASSERT_TRUE(r) << "message " << i << ": " << r.error().message;
  }
  std::string line = sub.read_line(120s);
  long early = 0, late = 0;
  ASSERT_EQ(std::sscanf(line.c_str(), "rss %ld %ld", &early, &late), 2) << line;
  std::printf("subscriber RSS %ld kB after 100k messages, %ld kB after 1M\n", early, late);
  EXPECT_GT(early, 0);
  EXPECT_LE(late, early + 512) << "RSS grew by " << (late - early) << " kB";
  EXPECT_EQ(sub.wait_exit(), 0);
}

}  // namespace
}  // namespace argraph::bus

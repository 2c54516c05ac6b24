#pragma once
// argraph::bag::Player — the core of `argraph bag play`: republishes the messages of an MCAP
// file on the bus with their recorded timing.
//
// Timing: message i is published at the absolute deadline t0 + (log_time_i - log_time_0) /
// rate, so errors never accumulate: its slot is loaned and filled first, then the replay
// thread sleeps (clock_nanosleep TIMER_ABSTIME on CLOCK_MONOTONIC, 1 ns timer slack) until
// spin_before ahead of the deadline and spins (cpu pause) to it, then publishes.
// PlayReport::lateness_* says how far after its deadline each message went out.
// Topics: each channel is republished on its topic (after remaps) with the recorded type
// (channel metadata "type"/"schema_hash", else the schema name) and slot size (metadata
// "slot_bytes", else the largest message rounded up); the capture stamp given to publish()
// is the recorded publish_time. With `clock`, an argraph.Clock{stamp_ns = log_time} goes out
// on /clock before each message.
//
// Lockstep: after publishing a message the player waits until the graph is quiescent: for
// every topic of the graph (bus::list_topics) except /argraph/* — and except /clock unless
// the player publishes it — whose last message has sequence s, at least as many distinct
// nodes have acked (topic, s) on /argraph/lockstep (argraph.LockstepAck) as the topic has
// subscribers now. Nodes ack an input only after the outputs it caused are published, so
// quiescence covers whole chains. No sleeping to recorded time in this mode: it runs as fast
// as the graph allows. A graph that stays busy longer than lockstep_timeout fails with
// kTimeout naming the topics still waiting and their ack counts.
//
// Thread-safety: run() blocks its thread; request_stop() may be called from any thread or
// a signal handler. Failure: BagResult (kIo/kCorrupt for the file, kBus, kTimeout).

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <argraph/bag/mcap_reader.h>
#include <argraph/bus/bus.h>

namespace argraph::bag {

struct PlayerOptions {
  std::string path;
  /// Speed factor: 2 = twice as fast. > 0.
  double rate = 1.0;
  /// Start again from the beginning after the end (until stopped).
  bool loop = false;
  /// Only these topics (recorded names); empty = all.
  std::vector<std::string> topics;
  /// Skip the first start_s seconds of the file (from its first message) and play at most
  /// duration_s seconds (< 0: to the end).
  double start_s = 0;
  double duration_s = -1;
  /// Publish argraph.Clock on /clock with each message's log time.
  bool clock = false;
  /// Topic remaps, recorded name -> published name.
  std::vector<std::pair<std::string, std::string>> remaps;
  /// Lockstep replay (see above) and how long one message may keep the graph busy.
  bool lockstep = false;
  std::chrono::milliseconds lockstep_timeout{10000};
  /// Before the first message, wait up to this long for every published topic to have at
  /// least one subscriber (0 = do not wait). Useful in lockstep tests and launch files.
  std::chrono::milliseconds wait_for_subscribers{0};
  /// Timed mode: the replay thread waits for each deadline and publishes SCHED_FIFO at this
  /// priority (1..99; 0 = normal scheduling), so that busy processes do not delay its
  /// wake-ups; it reads, decompresses and copies the next message with its own policy, so as
  /// not to hold back the subscribers it just woke. Where the system refuses
  /// (no CAP_SYS_NICE and RLIMIT_RTPRIO too low), replay goes on with normal scheduling and
  /// PlayReport::realtime_refused says why. Lockstep replay always runs normally: it waits on
  /// the graph, which a real-time thread would only compete with.
  int realtime_priority = 10;
  /// Timed mode: sleep until this long before each deadline, then spin to it. Longer absorbs
  /// slower wake-ups but costs CPU (spin_before x message rate: 3 % of a core at 30 Hz with
  /// the default 1 ms). Chosen with bench_bag (900 messages at 30 Hz per row, a 2-vCPU VM
  /// whose SCHED_FIFO timer wake-ups are 0.3-1.1 ms late at p99 and stall for up to 30 ms):
  /// the player's publish lateness p99 was <= 1 ms in 16 of 18 rows with 1 ms (13 of them
  /// <= 300 us), in 8 of 10 with 200 us (4 <= 300 us); 1.5 ms did no better.
  /// 0 = sleep only. In [0, 1 s]. The spin never takes more than 5 % of a core over time (a
  /// dense stream, messages closer than this, would otherwise spin all the time): over that
  /// budget a message just sleeps to its deadline.
  std::chrono::microseconds spin_before{1000};
  /// The graph to publish into.
  bus::Graph graph = bus::Graph::from_environment();
  bool IsValid(std::string* error) const;
};

/// Progress, reported to PlayerOptions callbacks about every 100 ms and at the end.
struct PlayProgress {
  double position_s = 0;  // log time of the last message, from the first one
  double total_s = 0;     // length of the played range
  std::uint64_t messages = 0;
  std::uint64_t loops = 0;
  bool done = false;  // the last report of run()
};

struct PlayReport {
  std::uint64_t messages = 0;
  std::uint64_t loops = 0;  // completed passes
  std::map<std::string, std::uint64_t> per_topic;
  /// How late each message was published after its deadline (timed mode), microseconds.
  double lateness_p50_us = 0, lateness_p99_us = 0, lateness_max_us = 0;
  /// Lockstep: mean and max time waiting for the graph per message, microseconds.
  double lockstep_wait_mean_us = 0, lockstep_wait_max_us = 0;
  /// Whether the replay thread ran SCHED_FIFO, and if it asked and was refused, why.
  bool realtime = false;
  std::string realtime_refused;
  /// Wall time of the replay itself (after the publishers were set up), seconds.
  double wall_s = 0;
};

class Player {
 public:
  /// Opens the file (indexed when it has a summary, else streamed) and checks the options.
  static BagResult<Player> create(const PlayerOptions& options);
  Player();
  ~Player();
  Player(Player&&) noexcept;
  Player& operator=(Player&&) noexcept;

  /// Plays until the end (or forever with loop) or until request_stop() / *stop.
  BagResult<PlayReport> run(const std::atomic<bool>* stop = nullptr,
                            const std::function<void(const PlayProgress&)>& progress = {});
  void request_stop();
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::bag

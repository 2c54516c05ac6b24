#include <argraph/bag/player.h>

#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <set>

#include <flatbuffers/flatbuffers.h>

#include <argraph/bus/typed.h>
#include <argraph/core/time.h>
#include <argraph/msgs/Clock_generated.h>
#include <argraph/msgs/LockstepAck_generated.h>

#include "lockstep.h"

namespace argraph::bag {

bool PlayerOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (path.empty()) return bad("path is empty");
  if (!(rate > 0) || !std::isfinite(rate)) return bad("rate must be > 0");
  if (start_s < 0) return bad("start_s must be >= 0");
  for (const auto& [a, b] : remaps) {
    if (a.empty() || b.empty() || b[0] != '/') return bad("bad remap '" + a + ":=" + b + "'");
  }
  if (lockstep_timeout.count() <= 0) return bad("lockstep_timeout must be > 0");
  if (realtime_priority < 0 || realtime_priority > 99)
    return bad("realtime_priority must be in [0, 99]");
  if (spin_before.count() < 0 || spin_before > std::chrono::seconds(1))
    return bad("spin_before must be in [0, 1 s], got " + std::to_string(spin_before.count()) +
               " us");
  return true;
}

namespace {

std::string meta(const mcap::Channel& c, const std::string& key) {
  for (const auto& [k, v] : c.metadata) {
    if (k == key) return v;
  }
  return "";
}

std::uint64_t to_u64(const std::string& s) {
  if (s.empty()) return 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  return end && *end == 0 ? std::uint64_t(v) : 0;
}

void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

// Sleeps (clock_nanosleep, TIMER_ABSTIME on CLOCK_MONOTONIC: steady_now_ns()'s clock) until
// `spin_ns` before the deadline, then spins to it: the wake-up latency of the sleep (timer
// slack, scheduler) is absorbed by the spin instead of showing up as jitter.
// The spin's CPU budget: at most kSpinShare of one core over time (a token bucket holding at
// most kSpinBurstNs). A dense stream (messages closer than spin_before) would otherwise keep
// the replay thread spinning all the time, and as SCHED_FIFO it would take a whole core from
// the graph; over budget, a message just sleeps to its deadline.
constexpr double kSpinShare = 0.05;
constexpr std::int64_t kSpinBurstNs = 5'000'000;
struct SpinBudget {
  std::int64_t tokens_ns = kSpinBurstNs, last_ns = 0;
};

void sleep_until_ns(std::int64_t deadline_ns, std::int64_t spin_ns, SpinBudget* budget) {
  const std::int64_t now = steady_now_ns();
  if (budget->last_ns) {
    budget->tokens_ns = std::min(
        kSpinBurstNs, budget->tokens_ns + std::int64_t(kSpinShare * double(now - budget->last_ns)));
  }
  budget->last_ns = now;
  if (budget->tokens_ns < spin_ns) spin_ns = 0;
  const std::int64_t coarse = deadline_ns - spin_ns;
  if (now < coarse) {
    timespec ts{time_t(coarse / 1000000000), long(coarse % 1000000000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }
  const std::int64_t spin_from = steady_now_ns();
  while (steady_now_ns() < deadline_ns) cpu_relax();
  budget->tokens_ns -= std::max<std::int64_t>(0, steady_now_ns() - spin_from);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  std::size_t i = p <= 0 ? 0 : std::size_t(std::ceil(p * double(v.size()))) - 1;
  i = std::min(i, v.size() - 1);
  return v[i];
}

// Our options when we create the topic (or replace a subscriber's provisional segment);
// an existing publisher's options otherwise.
bus::BusResult<bus::Publisher> create_publisher(const bus::Graph& g, std::string_view topic,
                                                const bus::TypeId& type, bus::TopicOptions to) {
  auto p = bus::Publisher::create(g, topic, type, to);
  if (p || p.error().code != bus::Error::kOptionsMismatch) return p;
  to.adopt_existing = true;
  return bus::Publisher::create(g, topic, type, to);
}

struct Out {
  bus::Publisher pub;
  std::string topic;
};

}  // namespace

struct Player::Impl {
  PlayerOptions opt;
  std::optional<IndexedReader> indexed;
  std::map<std::uint16_t, mcap::Channel> channels;
  std::map<std::uint16_t, std::string> schema_names;  // schema id -> schema name
  std::map<std::uint16_t, std::uint64_t> max_bytes;
  std::uint64_t first_ns = 0, last_ns = 0;
  std::atomic<bool> stop{false};

  std::map<std::uint16_t, Out> outs;
  std::optional<bus::Publisher> clock_pub;
  std::optional<bus::Subscriber> acks;
  std::map<std::string, std::map<std::uint64_t, std::set<std::string>>> acked;
  std::map<std::string, std::uint64_t> seq_at_start;
  flatbuffers::FlatBufferBuilder fbb{64};

  bool wanted(const mcap::Channel& c) const {
    return opt.topics.empty() ||
           std::find(opt.topics.begin(), opt.topics.end(), c.topic) != opt.topics.end();
  }
  std::string published_name(const std::string& topic) const {
    for (const auto& [a, b] : opt.remaps) {
      if (a == topic) return b;
    }
    return topic;
  }

  // Scans the file once (only when the summary is missing or lacks slot sizes).
  BagResult<void> scan() {
    auto sr = StreamReader::open(opt.path);
    if (!sr) return unexpected(sr.error());
    bool any = false;
    for (;;) {
      auto r = sr->next();
      if (!r) {
        if (any) break;  // damaged tail: play what is intact
        return unexpected(r.error());
      }
      if (!*r) break;
      auto& rec = (*r)->record;
      if (auto* s = std::get_if<mcap::Schema>(&rec)) schema_names[s->id] = s->name;  // by schema id
      if (auto* c = std::get_if<mcap::Channel>(&rec)) channels.emplace(c->id, *c);
      if (auto* m = std::get_if<mcap::Message>(&rec)) {
        auto& mb = max_bytes[m->channel_id];
        mb = std::max<std::uint64_t>(mb, m->data.size());
        if (!any || m->log_time_ns < first_ns) first_ns = m->log_time_ns;
        if (!any || m->log_time_ns > last_ns) last_ns = m->log_time_ns;
        any = true;
      }
      if (std::holds_alternative<mcap::DataEnd>(rec)) break;
    }
    return {};
  }

  BagResult<Out*> out_for(const mcap::Channel& c) {
    if (auto it = outs.find(c.id); it != outs.end()) return &it->second;
    bus::TypeId type;
    type.name = meta(c, "type");
    if (type.name.empty() && c.schema_id != 0) {
      if (indexed) {
        auto it = indexed->summary().schemas.find(c.schema_id);
        if (it != indexed->summary().schemas.end()) type.name = it->second.name;
      } else if (auto it = schema_names.find(c.schema_id); it != schema_names.end()) {
        type.name = it->second;
      }
    }
    const std::string hash = meta(c, "schema_hash");
    if (!hash.empty()) type.schema_hash = std::strtoull(hash.c_str(), nullptr, 16);
    bus::TopicOptions to;
    std::uint64_t slot = to_u64(meta(c, "slot_bytes"));
    if (auto it = max_bytes.find(c.id); it != max_bytes.end()) {
      std::uint64_t need = 4096;
      while (need < it->second + 64) need *= 2;
      slot = std::max(slot, need);
    }
    if (slot > 0) to.slot_bytes = std::size_t(slot);
    if (auto n = to_u64(meta(c, "slots")); n >= 2) to.slots = std::uint32_t(n);
    to.history_depth = std::uint32_t(to_u64(meta(c, "history_depth")));
    if (to.slots < to.history_depth + 2) to.slots = to.history_depth + 2;
    const std::string name = published_name(c.topic);
    auto p = create_publisher(opt.graph, name, type, to);
    if (!p) return fail(Error::kBus, "publishing " + name + ": " + p.error().message);
    auto [it, ok] = outs.emplace(c.id, Out{std::move(*p), name});
    return &it->second;
  }

  // Per topic, the last sequence each node acked, once older acks are dropped (diagnostics).
  std::map<std::string, std::map<std::string, std::uint64_t>> last_acked;

  // What went wrong on the ack topic itself (for the timeout message): acks the bus lost
  // (sequence gaps on a reliable subscription), failed takes, acks that failed verification.
  std::uint64_t last_ack_seq = 0, acks_lost = 0, acks_malformed = 0;
  std::string ack_take_error;

  void take_acks() {
    if (!acks) return;
    for (;;) {
      auto s = acks->take();
      if (!s) {
        ack_take_error = s.error().message;
        return;
      }
      if (!*s) return;
      const std::uint64_t seq = (*s)->sequence();
      if (last_ack_seq != 0 && seq > last_ack_seq + 1) acks_lost += seq - last_ack_seq - 1;
      last_ack_seq = seq;
      const auto d = (*s)->data();
      flatbuffers::Verifier v(reinterpret_cast<const std::uint8_t*>(d.data()), d.size());
      const argraph::LockstepAck* ack = nullptr;
      if (v.VerifyBuffer<argraph::LockstepAck>(nullptr))
        ack = flatbuffers::GetRoot<argraph::LockstepAck>(d.data());
      if (!ack || !ack->topic() || !ack->node()) {
        ++acks_malformed;
        continue;
      }
      acked[ack->topic()->str()][ack->sequence()].insert(ack->node()->str());
    }
  }

  std::string ack_trouble() const {
    std::string t;
    if (acks_lost)
      t += "; " + std::to_string(acks_lost) + " acks lost on " + std::string(kLockstepTopic);
    if (acks_malformed) t += "; " + std::to_string(acks_malformed) + " malformed acks skipped";
    if (!ack_take_error.empty()) t += "; taking acks failed: " + ack_take_error;
    return t;
  }

  BagResult<void> wait_quiescent(std::vector<double>* waits) {
    const std::int64_t t0 = steady_now_ns();
    const std::int64_t deadline =
        t0 + std::chrono::duration_cast<std::chrono::nanoseconds>(opt.lockstep_timeout).count();
    for (;;) {
      take_acks();
      auto list = bus::list_topics(opt.graph);
      if (!list) return fail(Error::kBus, "lockstep: listing topics: " + list.error().message);
      std::string pending;
      for (const auto& ti : *list) {
        if (ti.topic.rfind("/argraph/", 0) == 0) continue;
        if (ti.topic == kClockTopic && !opt.clock) continue;
        if (ti.last_sequence == 0 || ti.subscribers == 0) continue;
        if (auto it = seq_at_start.find(ti.topic);
            it != seq_at_start.end() && it->second == ti.last_sequence) {
          continue;  // nothing new on it since the replay started
        }
        std::size_t n = 0;
        std::string who;  // for the timeout message: who acked it, and who acked only older
        const std::set<std::string>* acked_last = nullptr;
        if (auto a = acked.find(ti.topic); a != acked.end()) {
          if (auto s = a->second.find(ti.last_sequence); s != a->second.end()) {
            n = s->second.size();
            acked_last = &s->second;
            for (const auto& node : s->second) who += (who.empty() ? "" : " ") + node;
          }
          // Keep only what is still needed, but remember who acked what last.
          for (auto it = a->second.begin(); it != a->second.lower_bound(ti.last_sequence); ++it) {
            for (const auto& node : it->second) last_acked[ti.topic][node] = it->first;
          }
          a->second.erase(a->second.begin(), a->second.lower_bound(ti.last_sequence));
        }
        if (n < ti.subscribers) {
          std::string behind;
          if (auto l = last_acked.find(ti.topic); l != last_acked.end()) {
            for (const auto& [node, seq] : l->second) {
              if (!acked_last || !acked_last->count(node))
                behind += (behind.empty() ? "" : ", ") + node + " at " + std::to_string(seq);
            }
          }
          pending += (pending.empty() ? "" : ", ") + ti.topic + " (sequence " +
                     std::to_string(ti.last_sequence) + ": " + std::to_string(n) + " of " +
                     std::to_string(ti.subscribers) + " subscribers acked" +
                     (who.empty() ? "" : ": " + who) +
                     (behind.empty() ? "" : "; last acks of the others: " + behind) + ")";
        }
      }
      if (pending.empty()) {
        waits->push_back(double(steady_now_ns() - t0) * 1e-3);
        return {};
      }
      if (steady_now_ns() > deadline) {
        return fail(Error::kTimeout, "lockstep: the graph was not quiescent " +
                                         std::to_string(opt.lockstep_timeout.count()) +
                                         " ms after the last message; still waiting on " + pending +
                                         " (do those nodes run with ARGRAPH_LOCKSTEP=1?)" +
                                         ack_trouble());
      }
      if (acks) (void)acks->wait(std::chrono::microseconds(500));
    }
  }

  BagResult<void> publish_clock(std::uint64_t log_time_ns) {
    fbb.Clear();
    fbb.Finish(argraph::CreateClock(fbb, log_time_ns));
    auto r = clock_pub->publish_copy(
        std::span<const std::byte>(reinterpret_cast<const std::byte*>(fbb.GetBufferPointer()),
                                   fbb.GetSize()),
        std::int64_t(log_time_ns));
    if (!r) return fail(Error::kBus, "/clock: " + r.error().message);
    return {};
  }

  BagResult<void> for_each(
      const MessageFilter& f,
      const std::function<bool(const mcap::Channel&, const mcap::Message&)>& fn) {
    if (indexed) return indexed->read_messages(f, fn);
    auto sr = StreamReader::open(opt.path);
    if (!sr) return unexpected(sr.error());
    std::map<std::uint16_t, mcap::Channel> ch;
    for (;;) {
      auto r = sr->next();
      if (!r || !*r) return {};  // a damaged tail ends the replay (scan() reported it)
      auto& rec = (*r)->record;
      if (auto* c = std::get_if<mcap::Channel>(&rec)) ch.emplace(c->id, *c);
      if (auto* m = std::get_if<mcap::Message>(&rec)) {
        auto it = ch.find(m->channel_id);
        if (it == ch.end() || m->log_time_ns < f.start_ns || m->log_time_ns >= f.end_ns) continue;
        if (!f.topics.empty() &&
            std::find(f.topics.begin(), f.topics.end(), it->second.topic) == f.topics.end()) {
          continue;
        }
        if (!fn(it->second, *m)) return {};
      }
      if (std::holds_alternative<mcap::DataEnd>(rec)) return {};
    }
  }
};

Player::Player() = default;
Player::~Player() = default;
Player::Player(Player&&) noexcept = default;
Player& Player::operator=(Player&&) noexcept = default;

BagResult<Player> Player::create(const PlayerOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidArgument, "player: " + why);
  Player p;
  p.impl_ = std::make_unique<Impl>();
  Impl& s = *p.impl_;
  s.opt = options;
  auto ix = IndexedReader::open(options.path);
  bool need_scan = !ix;
  if (ix) {
    const auto& sum = ix->summary();
    s.channels = sum.channels;
    if (sum.statistics) {
      s.first_ns = sum.statistics->message_start_time_ns;
      s.last_ns = sum.statistics->message_end_time_ns;
    } else {
      need_scan = true;
    }
    for (const auto& [id, c] : s.channels) {
      if (to_u64(meta(c, "slot_bytes")) == 0) need_scan = true;
    }
    s.indexed.emplace(std::move(*ix));
  } else if (ix.error().code == Error::kIo) {
    return unexpected(ix.error());
  }
  if (need_scan) {
    auto r = s.scan();
    if (!r) return unexpected(r.error());
  }
  return p;
}

BagResult<PlayReport> Player::run(const std::atomic<bool>* stop,
                                  const std::function<void(const PlayProgress&)>& progress) {
  Impl& s = *impl_;
  PlayReport rep;
  if (s.opt.clock) {
    bus::TopicOptions to;
    to.slot_bytes = 1024;
    to.slots = 64;
    auto p = create_publisher(s.opt.graph, kClockTopic, bus::type_id<argraph::Clock>(), to);
    if (!p) return fail(Error::kBus, "/clock: " + p.error().message);
    s.clock_pub.emplace(std::move(*p));
  }
  if (s.opt.lockstep) {
    bus::SubscriberOptions so;
    so.reliability = bus::Reliability::kReliable;
    auto a = bus::Subscriber::create(s.opt.graph, kLockstepTopic,
                                     bus::type_id<argraph::LockstepAck>(), so);
    if (!a) return fail(Error::kBus, "lockstep acks: " + a.error().message);
    s.acks.emplace(std::move(*a));
  }
  // Publishers up front, so that subscribers can attach before the first message.
  for (const auto& [id, c] : s.channels) {
    if (!s.wanted(c)) continue;
    auto o = s.out_for(c);
    if (!o) return unexpected(o.error());
  }
  if (s.opt.wait_for_subscribers.count() > 0) {
    const std::int64_t until =
        steady_now_ns() +
        std::chrono::duration_cast<std::chrono::nanoseconds>(s.opt.wait_for_subscribers).count();
    while (steady_now_ns() < until) {
      bool all = true;
      for (auto& [id, o] : s.outs) all = all && o.pub.subscriber_count() > 0;
      if (all) break;
      timespec ts{0, 5000000};
      nanosleep(&ts, nullptr);
    }
  }
  if (auto list = bus::list_topics(s.opt.graph)) {
    for (const auto& ti : *list) s.seq_at_start[ti.topic] = ti.last_sequence;
  }

  MessageFilter f;
  f.topics = s.opt.topics;
  f.start_ns = s.first_ns + std::uint64_t(s.opt.start_s * 1e9);
  if (s.opt.duration_s >= 0) f.end_ns = f.start_ns + std::uint64_t(s.opt.duration_s * 1e9);
  PlayProgress prog;
  const std::uint64_t range_end = std::min<std::uint64_t>(f.end_ns, s.last_ns + 1);
  prog.total_s = range_end > f.start_ns ? double(range_end - f.start_ns) * 1e-9 : 0;
  std::vector<double> lateness, waits;
  std::int64_t last_progress = 0;
  std::optional<Failure<Error>> failed;
  auto stopped = [&] { return s.stop.load() || (stop && stop->load()); };
  // Real-time scheduling for the wait and the publish only: reading, decompressing and copying
  // the next message run with the thread's own policy, so that at SCHED_FIFO they do not hold
  // back, on their core, the subscribers the last message just woke. Restored afterwards.
  int old_policy = SCHED_OTHER;
  sched_param old_param{};
  pthread_getschedparam(pthread_self(), &old_policy, &old_param);
  if (s.opt.realtime_priority > 0 && !s.opt.lockstep) {
    sched_param sp{};
    sp.sched_priority = s.opt.realtime_priority;
    const int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    rep.realtime = e == 0;
    if (e != 0) {
      rep.realtime_refused = "SCHED_FIFO priority " + std::to_string(s.opt.realtime_priority) +
                             " refused: " + std::strerror(e);
    }
  }
  struct Restore {
    bool on;
    int policy;
    sched_param param;
    ~Restore() {
      if (on) pthread_setschedparam(pthread_self(), policy, &param);
    }
  } restore{rep.realtime, old_policy, old_param};
  sched_param rt_param{};
  rt_param.sched_priority = s.opt.realtime_priority;
  auto realtime = [&](bool on) {
    if (rep.realtime)
      pthread_setschedparam(pthread_self(), on ? SCHED_FIFO : old_policy,
                            on ? &rt_param : &old_param);
  };
  realtime(false);  // until the first wait
  // 1 ns timer slack for the replay thread (default 50 us), so the coarse sleep ends on time.
  const int old_slack = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0);
  if (!s.opt.lockstep) prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
  struct RestoreSlack {
    int slack;
    bool on;
    ~RestoreSlack() {
      if (on && slack > 0) prctl(PR_SET_TIMERSLACK, static_cast<unsigned long>(slack), 0, 0, 0);
    }
  } restore_slack{old_slack, !s.opt.lockstep};
  const std::int64_t spin_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(s.opt.spin_before).count();
  const std::int64_t wall0 = steady_now_ns();
  SpinBudget spin_budget;

  do {
    std::int64_t t0 = 0;
    std::uint64_t l0 = 0;
    bool first = true;
    auto r = s.for_each(f, [&](const mcap::Channel& c, const mcap::Message& m) {
      if (stopped()) return false;
      if (first) {
        t0 = steady_now_ns();
        l0 = m.log_time_ns;
        first = false;
      }
      auto o = s.out_for(c);
      if (!o) {
        failed = o.error();
        return false;
      }
      // Loan the slot and copy the message in before waiting for its deadline, so only
      // publish() itself is left for the deadline.
      if (m.data.size() > (*o)->pub.slot_bytes()) {
        failed = Failure<Error>{Error::kBus,
                                (*o)->topic + ": message of " + std::to_string(m.data.size()) +
                                    " bytes does not fit the topic's " +
                                    std::to_string((*o)->pub.slot_bytes()) + " B slots"};
        return false;
      }
      auto loan = (*o)->pub.loan();
      if (!loan) {
        failed = Failure<Error>{Error::kBus, (*o)->topic + ": " + loan.error().message};
        return false;
      }
      if (!m.data.empty()) std::memcpy(loan->buffer().data(), m.data.data(), m.data.size());
      if (!s.opt.lockstep) {
        const std::int64_t deadline = t0 + std::int64_t(double(m.log_time_ns - l0) / s.opt.rate);
        realtime(true);
        sleep_until_ns(deadline, spin_ns, &spin_budget);
        lateness.push_back(double(steady_now_ns() - deadline) * 1e-3);
      }
      if (s.clock_pub) {
        if (auto cr = s.publish_clock(m.log_time_ns); !cr) {
          failed = cr.error();
          return false;
        }
      }
      auto pr = (*o)->pub.publish(std::move(*loan), m.data.size(), std::int64_t(m.publish_time_ns));
      realtime(false);
      if (!pr) {
        failed = Failure<Error>{Error::kBus, (*o)->topic + ": " + pr.error().message};
        return false;
      }
      rep.messages++;
      rep.per_topic[(*o)->topic]++;
      if (s.opt.lockstep) {
        auto w = s.wait_quiescent(&waits);
        if (!w) {
          failed = w.error();
          return false;
        }
      }
      prog.messages = rep.messages;
      prog.position_s = double(m.log_time_ns - f.start_ns) * 1e-9;
      const std::int64_t now = steady_now_ns();
      if (progress && now - last_progress > 100000000) {
        last_progress = now;
        progress(prog);
      }
      return true;
    });
    if (!r) return unexpected(r.error());
    if (failed) return unexpected(*failed);
    if (!stopped()) {
      rep.loops++;
      prog.loops = rep.loops;
    }
  } while (s.opt.loop && !stopped() && rep.messages > 0);
  prog.done = true;
  if (progress) progress(prog);
  rep.lateness_p50_us = percentile(lateness, 0.5);
  rep.lateness_p99_us = percentile(lateness, 0.99);
  rep.lateness_max_us = lateness.empty() ? 0 : *std::max_element(lateness.begin(), lateness.end());
  if (!waits.empty()) {
    double sum = 0;
    for (double w : waits) sum += w;
    rep.lockstep_wait_mean_us = sum / double(waits.size());
    rep.lockstep_wait_max_us = *std::max_element(waits.begin(), waits.end());
  }
  rep.wall_s = double(steady_now_ns() - wall0) * 1e-9;
  return rep;
}

void Player::request_stop() { impl_->stop.store(true); }

}  // namespace argraph::bag

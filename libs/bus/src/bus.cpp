// argraph::bus public API over the segment protocol of layout.h / segment.h.
#include "argraph/bus/bus.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "os.h"
#include "segment.h"

namespace argraph::bus {

using namespace detail;

namespace {

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

std::int64_t to_ns(std::chrono::nanoseconds d) { return std::int64_t(d.count()); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Options and graph

bool TopicOptions::IsValid(std::string* error) const {
  std::string tmp;
  std::string& e = error ? *error : tmp;
  if (slot_bytes == 0) {
    e = "slot_bytes must be > 0";
    return false;
  }
  if (slot_bytes > (std::size_t(1) << 32)) {
    e = "slot_bytes " + std::to_string(slot_bytes) + " exceeds 4 GiB";
    return false;
  }
  if (slots < 2 || slots > kMaxSlots) {
    e = "slots must be in [2, " + std::to_string(kMaxSlots) + "], got " + std::to_string(slots);
    return false;
  }
  if (std::uint64_t(history_depth) + 2 > slots) {
    e = "slots (" + std::to_string(slots) + ") must be at least history_depth (" +
        std::to_string(history_depth) + ") + 2: one slot to loan, one to lease";
    return false;
  }
  if ((std::uint64_t(slot_bytes) + 4096) * slots > (std::uint64_t(64) << 30)) {
    e = "slot_bytes x slots exceeds 64 GiB";
    return false;
  }
  if ((mode & ~mode_t(0777)) != 0 || (mode & 0600) != 0600) {
    char b[16];
    std::snprintf(b, sizeof b, "0%o", unsigned(mode));
    e = std::string("mode ") + b + " must be permission bits (<= 0777) including 0600";
    return false;
  }
  return true;
}

Graph Graph::from_environment() {
  const char* g = std::getenv("ARGRAPH_GRAPH");
  return Graph{g && *g ? std::string(g) : std::string("default")};
}

// ---------------------------------------------------------------------------------------------
// Loan

struct Loan::Impl {
  std::shared_ptr<Attachment> att;
  std::uint32_t slot = 0;
  std::span<std::byte> buf;
  ~Impl() {
    if (!att) return;
    SlotHeader& s = att->v().slots()[slot];
    s.seq.store(0, std::memory_order_release);  // the buffer may be half written: stay empty
    s.owner.store(0, std::memory_order_release);
  }
};

Loan::Loan() = default;
Loan::~Loan() = default;
Loan::Loan(Loan&&) noexcept = default;
Loan& Loan::operator=(Loan&&) noexcept = default;
std::span<std::byte> Loan::buffer() { return impl_ ? impl_->buf : std::span<std::byte>(); }

// ---------------------------------------------------------------------------------------------
// Publisher

struct Publisher::Impl {
  std::string topic;
  PublisherOptions options;
  std::shared_ptr<Attachment> att;
  std::size_t slot_bytes = 0;
  std::uint32_t pid = 0;
  std::uint64_t loans = 0;
  std::int64_t last_reclaim_ns = 0;

  // Picks and claims a free slot; returns kMaxSlots when none is free now.
  std::uint32_t try_claim() {
    const View& v = att->v();
    SegmentHeader* h = v.header();
    SlotHeader* slots = v.slots();
    const std::uint32_t n = h->slots;
    const std::uint64_t head = h->head.load(std::memory_order_acquire);
    const std::uint64_t depth = h->history_depth;
    std::uint64_t min_read = UINT64_MAX;
    if (h->reliable_count.load(std::memory_order_seq_cst) > 0) {
      ParticipantEntry* parts = v.participants();
      for (std::uint32_t i = 0; i < kMaxParticipants; ++i) {
        if (parts[i].pid.load(std::memory_order_acquire) != 0 &&
            parts[i].kind.load(std::memory_order_acquire) == kKindReliableSubscriber)
          min_read = std::min(min_read, parts[i].read_seq.load(std::memory_order_seq_cst));
      }
    }
    for (int round = 0; round < 4; ++round) {
      std::uint32_t best = kMaxSlots;
      std::uint64_t best_seq = UINT64_MAX;
      for (std::uint32_t s = 0; s < n; ++s) {
        if (slots[s].owner.load(std::memory_order_relaxed) != 0) continue;
        if (slots[s].lease_mask.load(std::memory_order_relaxed) != 0) continue;
        std::uint64_t seq = slots[s].seq.load(std::memory_order_relaxed);
        if (seq != 0) {
          if (depth > 0 && seq + depth > head) continue;  // one of the last `depth` messages
          if (seq >= min_read) continue;                  // unread by a reliable subscriber
        }
        if (seq < best_seq) {
          best_seq = seq;
          best = s;
          if (seq == 0) break;
        }
      }
      if (best == kMaxSlots) return kMaxSlots;
      SlotHeader& s = slots[best];
      std::uint32_t zero = 0;
      if (!s.owner.compare_exchange_strong(zero, att->index + 1, std::memory_order_seq_cst))
        continue;
      // The scan may be stale: between it and the claim another publisher can have claimed
      // this slot, committed a new message into it and released it (owner is 0 again, so the
      // CAS succeeds). While we own the slot no one else writes its seq: judge that one again,
      // before hiding it. (A message committed after the snapshots above has a seq above
      // `head` and at least `min_read`, so the same tests protect it.)
      const std::uint64_t now_seq = s.seq.load(std::memory_order_seq_cst);
      if (now_seq != 0 && ((depth > 0 && now_seq + depth > head) || now_seq >= min_read)) {
        s.owner.store(0, std::memory_order_release);
        continue;
      }
      std::uint64_t old = s.seq.exchange(0, std::memory_order_seq_cst);
      if (s.lease_mask.load(std::memory_order_seq_cst) != 0) {
        // A reader leased it between our scan and the claim: give it back untouched.
        s.seq.store(old, std::memory_order_seq_cst);
        s.owner.store(0, std::memory_order_release);
        continue;
      }
      return best;
    }
    return kMaxSlots;
  }

  void maybe_reclaim(bool force) {
    std::int64_t now = mono_ns();
    if (force || now - last_reclaim_ns > 1'000'000'000LL) {
      last_reclaim_ns = now;
      reclaim_dead(att->v());
    }
  }
};

Publisher::Publisher() = default;
Publisher::~Publisher() = default;
Publisher::Publisher(Publisher&&) noexcept = default;
Publisher& Publisher::operator=(Publisher&&) noexcept = default;

BusResult<Publisher> Publisher::create(const Graph& graph, std::string_view topic,
                                       const TypeId& type, const TopicOptions& topic_options,
                                       const PublisherOptions& options) {
  std::string why;
  if (!topic_options.IsValid(&why))
    return fail(Error::kInvalidArgument, "topic '" + std::string(topic) + "': " + why);
  if (options.reliable_timeout.count() < 0)
    return fail(Error::kInvalidArgument, "topic '" + std::string(topic) +
                                             "': reliable_timeout must not be negative");
  AttachRequest r;
  r.graph = graph.name;
  r.topic = std::string(topic);
  r.type = type;
  r.kind = kKindPublisher;
  r.wanted = &topic_options;
  std::uint64_t start = 0;
  auto att = attach(r, &start);
  if (!att) return fail(att.error().code, att.error().message);
  Publisher p;
  p.impl_ = std::make_unique<Impl>();
  p.impl_->topic = r.topic;
  p.impl_->options = options;
  p.impl_->att = *att;
  p.impl_->slot_bytes = (*att)->map->h()->slot_bytes;
  p.impl_->pid = std::uint32_t(self_pid());
  p.impl_->last_reclaim_ns = mono_ns();
  return p;
}

BusResult<Loan> Publisher::loan() {
  if (!impl_) return fail(Error::kInvalidArgument, "loan() on an empty Publisher");
  Impl& p = *impl_;
  SegmentHeader* h = p.att->map->h();
  if ((++p.loans & 1023) == 0) p.maybe_reclaim(false);
  std::uint32_t slot = p.try_claim();
  if (slot == kMaxSlots) {
    p.maybe_reclaim(true);
    slot = p.try_claim();
  }
  if (slot == kMaxSlots && h->reliable_count.load() > 0) {
    // Back-pressure: wait for the reliable subscribers to read / release.
    const std::int64_t deadline = mono_ns() + to_ns(p.options.reliable_timeout);
    std::int64_t next_reclaim = mono_ns() + 100'000'000LL;
    while (slot == kMaxSlots) {
      h->progress_waiters.fetch_add(1, std::memory_order_seq_cst);
      std::uint32_t v = h->progress.load(std::memory_order_seq_cst);
      slot = p.try_claim();
      if (slot == kMaxSlots) {
        std::int64_t now = mono_ns();
        if (now >= deadline) {
          h->progress_waiters.fetch_sub(1, std::memory_order_seq_cst);
          break;
        }
        futex_wait(&h->progress, v, std::min<std::int64_t>(deadline - now, 50'000'000LL));
      }
      h->progress_waiters.fetch_sub(1, std::memory_order_seq_cst);
      if (slot == kMaxSlots && mono_ns() >= next_reclaim) {
        p.maybe_reclaim(true);
        next_reclaim = mono_ns() + 100'000'000LL;
      }
      if (slot == kMaxSlots && h->reliable_count.load() == 0) slot = p.try_claim();
      if (slot == kMaxSlots && h->reliable_count.load() == 0) break;
    }
    if (slot == kMaxSlots)
      return fail(Error::kNoSlot,
                  "topic '" + p.topic + "': reliable subscribers did not read within " +
                      std::to_string(to_ns(p.options.reliable_timeout) / 1000000) +
                      " ms (all " + std::to_string(h->slots) + " slots still unread or leased)");
  }
  if (slot == kMaxSlots)
    return fail(Error::kNoSlot, "topic '" + p.topic + "': all " + std::to_string(h->slots) +
                                    " slots are loaned, leased or kept as history (history_depth " +
                                    std::to_string(h->history_depth) + ")");
  Loan l;
  l.impl_ = std::make_unique<Loan::Impl>();
  l.impl_->att = p.att;
  l.impl_->slot = slot;
  l.impl_->buf = std::span<std::byte>(reinterpret_cast<std::byte*>(p.att->v().payload(slot)),
                                      p.slot_bytes);
  return l;
}

BusResult<std::uint64_t> Publisher::publish(Loan&& loan, std::size_t size, std::int64_t stamp_ns) {
  return publish(std::move(loan), 0, size, stamp_ns);
}

BusResult<std::uint64_t> Publisher::publish(Loan&& loan, std::size_t offset, std::size_t size,
                                            std::int64_t stamp_ns) {
  if (!impl_) return fail(Error::kInvalidArgument, "publish() on an empty Publisher");
  Impl& p = *impl_;
  if (!loan.impl_ || !loan.impl_->att)
    return fail(Error::kInvalidArgument, "topic '" + p.topic + "': publish() of an empty Loan");
  if (loan.impl_->att != p.att)
    return fail(Error::kInvalidArgument,
                "topic '" + p.topic + "': publish() of a Loan from another Publisher");
  if (offset > p.slot_bytes || size > p.slot_bytes - offset)
    return fail(Error::kTooLarge, "topic '" + p.topic + "': message bytes [" +
                                      std::to_string(offset) + ", " +
                                      std::to_string(offset + size) + ") exceed the slot size " +
                                      std::to_string(p.slot_bytes));
  const View& v = p.att->v();
  SegmentHeader* h = v.header();
  const std::uint32_t slot = loan.impl_->slot;
  SlotHeader& s = v.slots()[slot];
  const std::int64_t now = wall_ns();
  s.offset = offset;
  s.size = size;
  s.stamp_ns = stamp_ns;
  s.publish_ns = now;
  s.publisher_pid = p.pid;
  std::uint64_t seq;
  {
    RobustGuard g(&h->publish_lock);
    seq = h->head.load(std::memory_order_relaxed) + 1;
    s.seq.store(seq, std::memory_order_release);
    v.log()[seq & (h->log_len - 1)].store(pack_log(seq, slot), std::memory_order_release);
    h->last_publish_ns.store(now, std::memory_order_relaxed);
    h->head.store(seq, std::memory_order_seq_cst);
  }
  s.owner.store(0, std::memory_order_release);
  loan.impl_->att.reset();  // committed: the Loan no longer returns the slot
  loan.impl_.reset();
  h->notify.fetch_add(1, std::memory_order_seq_cst);
  if (h->sleepers.load(std::memory_order_seq_cst) > 0) futex_wake(&h->notify, INT_MAX);
  return seq;
}

BusResult<std::uint64_t> Publisher::publish_copy(std::span<const std::byte> bytes,
                                                 std::int64_t stamp_ns) {
  if (!impl_) return fail(Error::kInvalidArgument, "publish_copy() on an empty Publisher");
  if (bytes.size() > impl_->slot_bytes)
    return fail(Error::kTooLarge, "topic '" + impl_->topic + "': message of " +
                                      std::to_string(bytes.size()) +
                                      " bytes exceeds the slot size " +
                                      std::to_string(impl_->slot_bytes));
  auto l = loan();
  if (!l) return fail(l.error().code, l.error().message);
  if (!bytes.empty()) std::memcpy(l->buffer().data(), bytes.data(), bytes.size());
  return publish(std::move(*l), bytes.size(), stamp_ns);
}

const std::string& Publisher::topic() const {
  static const std::string empty;
  return impl_ ? impl_->topic : empty;
}
std::size_t Publisher::slot_bytes() const { return impl_ ? impl_->slot_bytes : 0; }

std::uint32_t Publisher::subscriber_count() const {
  if (!impl_) return 0;
  ParticipantEntry* parts = impl_->att->v().participants();
  std::uint32_t n = 0;
  for (std::uint32_t i = 0; i < kMaxParticipants; ++i) {
    if (parts[i].pid.load(std::memory_order_acquire) == 0) continue;
    std::uint32_t k = parts[i].kind.load(std::memory_order_relaxed);
    if (k == kKindSubscriber || k == kKindReliableSubscriber) ++n;
  }
  return n;
}

std::uint32_t Publisher::reliable_subscriber_count() const {
  if (!impl_) return 0;
  return impl_->att->map->h()->reliable_count.load(std::memory_order_acquire);
}

// ---------------------------------------------------------------------------------------------
// Sample

struct Sample::Impl {
  std::shared_ptr<Attachment> att;
  std::uint32_t slot = 0;
  std::uint64_t seq = 0;
  std::int64_t stamp_ns = 0;
  std::int64_t publish_ns = 0;
  std::uint32_t publisher_pid = 0;
  std::span<const std::byte> data;
  ~Impl() {
    if (!att) return;
    SegmentHeader* h = att->map->h();
    att->v().slots()[slot].lease_mask.fetch_and(~att->bit(), std::memory_order_seq_cst);
    signal_progress(h);
  }
};

Sample::Sample() = default;
Sample::~Sample() = default;
Sample::Sample(Sample&&) noexcept = default;
Sample& Sample::operator=(Sample&&) noexcept = default;
std::span<const std::byte> Sample::data() const {
  return impl_ ? impl_->data : std::span<const std::byte>();
}
std::uint64_t Sample::sequence() const { return impl_ ? impl_->seq : 0; }
std::int64_t Sample::stamp_ns() const { return impl_ ? impl_->stamp_ns : 0; }
std::int64_t Sample::publish_ns() const { return impl_ ? impl_->publish_ns : 0; }
std::uint32_t Sample::publisher_pid() const { return impl_ ? impl_->publisher_pid : 0; }

// ---------------------------------------------------------------------------------------------
// Subscriber

struct Subscriber::Impl {
  Graph graph;
  std::string topic;
  TypeId type;
  SubscriberOptions options;
  std::shared_ptr<Attachment> att;
  std::uint64_t next_seq = 1;
  std::uint64_t join_seq = 0;  // head when joining: older messages are history, not drops
  std::uint64_t drops = 0;

  ~Impl() {
    demote(att.get());
    // Closing before following a replacement: free the entry the replacing publisher carried
    // over for us, so that it neither waits for us nor counts us.
    if (att && std::uint32_t(self_pid()) == att->pid &&
        att->map->h()->superseded.load(std::memory_order_acquire))
      release_carried(graph.name, topic, att->index, att->registered_ns);
  }

  // A reliable subscriber that goes away while Samples still hold its entry must not hold the
  // publisher back any longer: it becomes a plain subscriber until its last Sample is gone.
  static void demote(Attachment* a) {
    if (!a || a->kind != kKindReliableSubscriber) return;
    if (std::uint32_t(self_pid()) != a->pid) return;  // inherited through fork()
    SegmentHeader* h = a->map->h();
    {
      RobustGuard g(&h->registry_lock);
      ParticipantEntry& e = a->v().participants()[a->index];
      if (e.kind.load() == kKindReliableSubscriber) {
        e.kind.store(kKindSubscriber, std::memory_order_seq_cst);
        h->reliable_count.fetch_sub(1, std::memory_order_seq_cst);
      }
    }
    a->kind = kKindSubscriber;
    signal_progress(h);
  }

  // Attaches (the first time, or following a replacement of `follow`'s segment).
  BusResult<bool> open(const Attachment* follow = nullptr) {
    AttachRequest r;
    if (follow) {
      r.prefer_existing_ns = 200'000'000;  // the replacing publisher creates the new segment
      r.follow_index = follow->index;
      r.follow_registered_ns = follow->registered_ns;
    }
    r.graph = graph.name;
    r.topic = topic;
    r.type = type;
    r.kind = options.reliability == Reliability::kReliable ? kKindReliableSubscriber
                                                           : kKindSubscriber;
    r.wanted = nullptr;
    r.history = options.history;
    std::uint64_t start = 1;
    auto a = attach(r, &start);
    if (!a) return fail(a.error().code, a.error().message);
    att = *a;
    next_seq = start;
    join_seq = att->map->h()->head.load(std::memory_order_acquire);
    return true;
  }

  // Follows a publisher's replacement of the provisional segment: adopts the entry it
  // carried over for us (with our reliability, protecting every message from the first).
  // On failure the old attachment stays, so a later call tries again.
  BusResult<bool> refresh() {
    if (!att->map->h()->superseded.load(std::memory_order_acquire)) return true;
    std::shared_ptr<Attachment> old = att;
    auto r = open(old.get());  // replaces att on success only
    if (!r) return r;
    demote(old.get());  // Samples of the old segment may keep its entry a while
    old.reset();
    // Every message of the replacing segment was published after we joined the old one.
    next_seq = 1;
    join_seq = 0;
    return true;
  }

  bool available() const {
    return att->map->h()->head.load(std::memory_order_acquire) >= next_seq;
  }

  void note_drop(std::uint64_t seq, std::uint64_t count = 1) {
    if (seq > join_seq) drops += count;
  }

  std::optional<Sample> take_one() {
    const View& v = att->v();
    SegmentHeader* h = v.header();
    const std::uint64_t head = h->head.load(std::memory_order_acquire);
    const std::uint64_t log_len = h->log_len;
    while (next_seq <= head) {
      if (head - next_seq >= log_len) {
        std::uint64_t skip_to = head - log_len + 1;
        if (skip_to > join_seq) drops += skip_to - std::max(next_seq, join_seq + 1);
        next_seq = skip_to;
      }
      const std::uint64_t want = next_seq;
      const std::uint64_t e = v.log()[want & (log_len - 1)].load(std::memory_order_acquire);
      if (log_seq(e) != want) {  // overwritten by a newer message
        note_drop(want);
        ++next_seq;
        continue;
      }
      const std::uint32_t slot = log_slot(e);
      if (slot >= h->slots) {  // a corrupt log entry: never index outside the ring
        note_drop(want);
        ++next_seq;
        continue;
      }
      SlotHeader& s = v.slots()[slot];
      __builtin_prefetch(v.payload(slot));  // overlap the payload's miss with the lease's
      s.lease_mask.fetch_or(att->bit(), std::memory_order_seq_cst);
      if (s.seq.load(std::memory_order_seq_cst) != want) {
        s.lease_mask.fetch_and(~att->bit(), std::memory_order_seq_cst);
        note_drop(want);
        ++next_seq;
        continue;
      }
      ++next_seq;
      if (att->kind == kKindReliableSubscriber) {
        v.participants()[att->index].read_seq.store(next_seq, std::memory_order_seq_cst);
        signal_progress(h);
      }
      Sample out;
      out.impl_ = std::make_unique<Sample::Impl>();
      Sample::Impl& si = *out.impl_;
      si.att = att;
      si.slot = slot;
      si.seq = want;
      si.stamp_ns = s.stamp_ns;
      si.publish_ns = s.publish_ns;
      si.publisher_pid = s.publisher_pid;
      std::uint64_t off = std::min<std::uint64_t>(s.offset, h->slot_bytes);
      std::uint64_t size = std::min<std::uint64_t>(s.size, h->slot_bytes - off);
      if (size > 0) {
        __builtin_prefetch(v.payload(slot) + off);
        __builtin_prefetch(v.payload(slot) + off + size - 1);  // and the far end's (TLB too)
      }
      si.data = std::span<const std::byte>(
          reinterpret_cast<const std::byte*>(v.payload(slot) + off), size);
      return out;
    }
    if (att->kind == kKindReliableSubscriber) {
      auto& rs = v.participants()[att->index].read_seq;
      if (rs.load(std::memory_order_relaxed) < next_seq) {
        rs.store(next_seq, std::memory_order_seq_cst);
        signal_progress(h);
      }
    }
    return std::nullopt;
  }
};

Subscriber::Subscriber() = default;
Subscriber::~Subscriber() = default;
Subscriber::Subscriber(Subscriber&&) noexcept = default;
Subscriber& Subscriber::operator=(Subscriber&&) noexcept = default;

BusResult<Subscriber> Subscriber::create(const Graph& graph, std::string_view topic,
                                         const TypeId& type, const SubscriberOptions& options) {
  if (options.spin.count() < 0)
    return fail(Error::kInvalidArgument,
                "topic '" + std::string(topic) + "': SubscriberOptions::spin must not be negative");
  Subscriber s;
  s.impl_ = std::make_unique<Impl>();
  s.impl_->graph = graph;
  s.impl_->topic = std::string(topic);
  s.impl_->type = type;
  s.impl_->options = options;
  auto ok = s.impl_->open();
  if (!ok) return fail(ok.error().code, ok.error().message);
  return s;
}

BusResult<std::optional<Sample>> Subscriber::take() {
  if (!impl_) return fail(Error::kInvalidArgument, "take() on an empty Subscriber");
  auto r = impl_->refresh();
  if (!r) return fail(r.error().code, r.error().message);
  return impl_->take_one();
}

BusResult<bool> Subscriber::wait(std::chrono::nanoseconds timeout) {
  if (!impl_) return fail(Error::kInvalidArgument, "wait() on an empty Subscriber");
  Impl& s = *impl_;
  const std::int64_t start = mono_ns();
  const std::int64_t deadline =
      timeout.count() < 0 ? INT64_MAX : start + std::min<std::int64_t>(to_ns(timeout), INT64_MAX / 4);
  for (;;) {
    auto r = s.refresh();
    if (!r) return fail(r.error().code, r.error().message);
    if (s.available()) return true;
    SegmentHeader* h = s.att->map->h();
    if (s.options.wait_mode == WaitMode::kSpinThenFutex) {
      const std::int64_t spin_end = std::min(deadline, mono_ns() + to_ns(s.options.spin));
      int n = 0;
      while (true) {
        if (s.available()) return true;
        cpu_relax();
        if ((++n & 63) == 0 && mono_ns() >= spin_end) break;
      }
    }
    std::uint32_t v = h->notify.load(std::memory_order_seq_cst);
    if (s.available()) return true;
    const std::int64_t now = mono_ns();
    if (now >= deadline) return false;
    sleep_enter(*s.att);
    if (h->notify.load(std::memory_order_seq_cst) == v && !s.available() &&
        !h->superseded.load(std::memory_order_acquire))
      futex_wait(&h->notify, v, deadline == INT64_MAX ? -1 : deadline - now);
    sleep_exit(*s.att);
    if (s.available()) return true;
    if (mono_ns() >= deadline) return false;
  }
}

const std::string& Subscriber::topic() const {
  static const std::string empty;
  return impl_ ? impl_->topic : empty;
}

TypeId Subscriber::type() const {
  if (!impl_) return {};
  SegmentHeader* h = impl_->att->map->h();
  RobustGuard g(&h->registry_lock);
  return TypeId{std::string(h->type_name), h->schema_hash};
}

std::uint64_t Subscriber::drops() const { return impl_ ? impl_->drops : 0; }

// ---------------------------------------------------------------------------------------------
// WaitSet

struct WaitSet::Impl {
  std::vector<Subscriber*> subs;  // nullptr where removed (indices stay stable)
  bool warned_no_waitv = false;
  bool no_waitv = false;
};

WaitSet::WaitSet() : impl_(std::make_unique<Impl>()) {}
WaitSet::~WaitSet() = default;

std::size_t WaitSet::add(Subscriber& subscriber) {
  impl_->subs.push_back(&subscriber);
  return impl_->subs.size() - 1;
}

void WaitSet::remove(Subscriber& subscriber) {
  for (auto& s : impl_->subs)
    if (s == &subscriber) s = nullptr;
}

BusResult<std::vector<std::size_t>> WaitSet::wait(std::chrono::nanoseconds timeout) {
  Impl& w = *impl_;
  const std::int64_t start = mono_ns();
  const std::int64_t deadline =
      timeout.count() < 0 ? INT64_MAX : start + std::min<std::int64_t>(to_ns(timeout), INT64_MAX / 4);
  std::vector<std::size_t> ready;
  std::vector<WaitvEntry> entries;
  // Shared: a refresh in collect() may drop a subscriber's old attachment while it is counted
  // as sleeping there.
  std::vector<std::shared_ptr<Attachment>> headers;
  auto collect = [&]() -> BusResult<bool> {
    ready.clear();
    for (std::size_t i = 0; i < w.subs.size(); ++i) {
      Subscriber* s = w.subs[i];
      if (!s || !s->impl_) continue;
      auto r = s->impl_->refresh();
      if (!r) return fail(r.error().code, r.error().message);
      if (s->impl_->available()) ready.push_back(i);
    }
    return !ready.empty();
  };
  bool spin = false;
  std::int64_t spin_ns = 0;
  for (Subscriber* s : w.subs)
    if (s && s->impl_ && s->impl_->options.wait_mode == WaitMode::kSpinThenFutex) {
      spin = true;
      spin_ns = std::max<std::int64_t>(spin_ns, to_ns(s->impl_->options.spin));
    }
  for (;;) {
    auto any = collect();
    if (!any) return fail(any.error().code, any.error().message);
    if (*any) return ready;
    if (spin) {
      const std::int64_t spin_end = std::min(deadline, mono_ns() + spin_ns);
      while (mono_ns() < spin_end) {
        for (std::size_t i = 0; i < w.subs.size(); ++i)
          if (w.subs[i] && w.subs[i]->impl_ && w.subs[i]->impl_->available()) {
            ready.push_back(i);
          }
        if (!ready.empty()) return ready;
        for (int k = 0; k < 32; ++k) cpu_relax();
      }
      spin = false;  // spin once per wait() call
    }
    entries.clear();
    headers.clear();
    for (Subscriber* s : w.subs) {
      if (!s || !s->impl_) continue;
      SegmentHeader* h = s->impl_->att->map->h();
      headers.push_back(s->impl_->att);
      entries.push_back({&h->notify, h->notify.load(std::memory_order_seq_cst)});
    }
    std::int64_t now = mono_ns();
    if (now >= deadline) return ready;  // empty: timeout
    if (entries.empty()) {
      struct timespec ts {};
      std::int64_t left = deadline == INT64_MAX ? 1'000'000'000LL : deadline - now;
      ts.tv_sec = left / 1000000000LL;
      ts.tv_nsec = left % 1000000000LL;
      nanosleep(&ts, nullptr);
      continue;
    }
    for (const auto& a : headers) sleep_enter(*a);
    bool still = true;
    for (std::size_t i = 0; i < entries.size(); ++i)
      if (entries[i].word->load(std::memory_order_seq_cst) != entries[i].expected) still = false;
    if (still) {
      auto again = collect();
      if (again && *again) still = false;
    }
    if (still) {
      std::int64_t left = deadline == INT64_MAX ? -1 : deadline - now;
      int rc = ENOSYS;
      const bool fits = entries.size() <= 128;  // futex_waitv's limit
      if (!w.no_waitv && fits) rc = futex_waitv(entries.data(), entries.size(), left);
      if (rc == ENOSYS) {
        if (!w.warned_no_waitv) {
          std::fprintf(stderr,
                       fits ? "argraph::bus: futex_waitv unavailable (kernel < 5.16?): WaitSet "
                              "falls back to sequential 1 ms waits\n"
                            : "argraph::bus: WaitSet over more than 128 subscribers: "
                              "sequential 1 ms waits\n");
          w.warned_no_waitv = true;
        }
        if (fits) w.no_waitv = true;
        std::int64_t slice = std::max<std::int64_t>(
            1, std::min<std::int64_t>(left < 0 ? 1'000'000LL : left, 1'000'000LL) /
                   std::int64_t(entries.size()));
        for (auto& e : entries) {
          if (futex_wait(e.word, e.expected, slice) == 0) break;
        }
      }
    }
    for (const auto& a : headers) sleep_exit(*a);
  }
}

// ---------------------------------------------------------------------------------------------
// Registry: list and clean

namespace {

struct RawSegment {
  std::string file;  // name under /dev/shm
  std::string topic;
  bool temp = false;  // a replacement being built (kTempMark), not a topic
};

std::vector<RawSegment> scan_graph(const Graph& graph) {
  std::vector<RawSegment> out;
  const std::string prefix = segment_prefix(graph.name);
  DIR* d = opendir("/dev/shm");
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    std::string n = e->d_name;
    if (n.size() > prefix.size() && n.compare(0, prefix.size(), prefix) == 0)
      out.push_back({n, unescape_topic(n.substr(prefix.size())), n[prefix.size()] == kTempMark});
  }
  closedir(d);
  std::sort(out.begin(), out.end(), [](auto& a, auto& b) { return a.topic < b.topic; });
  return out;
}

// Maps a whole segment for inspection; nullptr when it is not a ready segment of ours.
std::shared_ptr<Mapping> map_existing(const RawSegment& r, bool writable, bool* uninitialised,
                                      std::int64_t* age_ns) {
  *uninitialised = false;
  *age_ns = 0;
  std::string shm_name = "/" + r.file;
  int fd = shm_open(shm_name.c_str(), (writable ? O_RDWR : O_RDONLY) | O_CLOEXEC, 0);
  if (fd < 0) return nullptr;
  auto m = std::make_shared<Mapping>();
  m->fd = fd;
  m->shm_name = shm_name;
  m->topic = r.topic;
  struct stat st {};
  if (fstat(fd, &st) != 0) return nullptr;
  *age_ns = wall_ns() - (std::int64_t(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec);
  m->dev = st.st_dev;
  m->ino = st.st_ino;
  if (std::uint64_t(st.st_size) < sizeof(SegmentHeader)) {
    *uninitialised = true;
    return nullptr;
  }
  void* a = mmap(nullptr, st.st_size, PROT_READ | (writable ? PROT_WRITE : 0), MAP_SHARED, fd, 0);
  if (a == MAP_FAILED) return nullptr;
  m->addr = a;
  m->size = st.st_size;
  m->v.base = static_cast<unsigned char*>(a);
  SegmentHeader* h = m->h();
  if (h->magic.load(std::memory_order_acquire) != kMagic) {
    *uninitialised = h->magic.load() == 0;
    return nullptr;
  }
  if (h->layout_version != kLayoutVersion || h->header_bytes != sizeof(SegmentHeader) ||
      h->total_bytes > m->size || !check_layout(*h).empty())
    return nullptr;
  return m;
}

}  // namespace

BusResult<std::vector<TopicInfo>> list_topics(const Graph& graph) {
  std::string why;
  if (!check_graph(graph.name, &why)) return fail(Error::kInvalidArgument, why);
  std::vector<TopicInfo> out;
  for (const RawSegment& r : scan_graph(graph)) {
    if (r.temp) continue;
    bool uninit = false;
    std::int64_t age = 0;
    auto m = map_existing(r, false, &uninit, &age);
    if (!m) continue;
    SegmentHeader* h = m->h();
    if (h->superseded.load()) continue;
    TopicInfo t;
    t.topic = h->topic;
    t.type.name = std::string(h->type_name, strnlen(h->type_name, kTypeNameBytes));
    t.type.schema_hash = h->schema_hash;
    t.slot_bytes = h->slot_bytes;
    t.slots = h->slots;
    t.history_depth = h->history_depth;
    t.last_sequence = h->head.load(std::memory_order_acquire);
    t.last_publish_ns = h->last_publish_ns.load(std::memory_order_relaxed);
    ParticipantEntry* parts = m->v.participants();
    for (std::uint32_t i = 0; i < kMaxParticipants; ++i) {
      std::uint32_t pid = parts[i].pid.load(std::memory_order_acquire);
      if (pid == 0 || !process_alive(pid, parts[i].start_ticks.load())) continue;
      std::uint32_t k = parts[i].kind.load();
      if (k == kKindPublisher) ++t.publishers;
      else if (k == kKindSubscriber || k == kKindReliableSubscriber) ++t.subscribers;
      if (std::find(t.pids.begin(), t.pids.end(), pid) == t.pids.end()) t.pids.push_back(pid);
    }
    out.push_back(std::move(t));
  }
  return out;
}

BusResult<std::vector<std::string>> clean_dead_segments(const Graph& graph) {
  std::string why;
  if (!check_graph(graph.name, &why)) return fail(Error::kInvalidArgument, why);
  std::vector<std::string> removed;
  for (const RawSegment& r : scan_graph(graph)) {
    if (r.temp) {
      // A replacement whose publisher was killed before renaming it over the topic's name
      // (a replacement takes milliseconds; older than 10 s it is left over).
      struct stat st {};
      const std::string path = "/dev/shm/" + r.file;
      if (stat(path.c_str(), &st) == 0 &&
          wall_ns() - (std::int64_t(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec) >
              10'000'000'000LL)
        shm_unlink(("/" + r.file).c_str());
      continue;
    }
    bool uninit = false;
    std::int64_t age = 0;
    auto m = map_existing(r, true, &uninit, &age);
    if (!m) {
      // A segment whose creator died before initialising it (older than 10 s).
      if (uninit && age > 10'000'000'000LL) {
        shm_unlink(("/" + r.file).c_str());
        removed.push_back(r.topic);
      }
      continue;
    }
    SegmentHeader* h = m->h();
    RobustGuard g(&h->registry_lock);
    reclaim_dead_locked(m->v);
    std::uint32_t live = 0;
    for (std::uint32_t i = 0; i < kMaxParticipants; ++i)
      if (m->v.participants()[i].pid.load() != 0) ++live;
    if (live == 0 && m->still_linked()) {
      shm_unlink(m->shm_name.c_str());
      removed.push_back(r.topic);
    }
  }
  return removed;
}

}  // namespace argraph::bus

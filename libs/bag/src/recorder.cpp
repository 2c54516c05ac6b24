#include <argraph/bag/recorder.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <memory>
#include <thread>

#include <flatbuffers/flatbuffers.h>

#include <argraph/bus/typed.h>
#include <argraph/core/time.h>
#include <argraph/msgs/LockstepAck_generated.h>
#include <argraph/msgs/types.h>

#include "lockstep.h"

namespace argraph::bag {

bool RecorderOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (output_path.empty()) return bad("output_path is empty");
  if (topics.empty() && !all) return bad("no topics given and all is false");
  for (const auto& t : topics) {
    if (t.empty() || t[0] != '/') return bad("topic '" + t + "' does not start with '/'");
  }
  if (discovery_period.count() <= 0) return bad("discovery_period must be > 0");
  std::string why;
  if (!writer.IsValid(&why)) return bad(why);
  return true;
}

namespace {
struct TopicSub {
  std::string topic;
  bus::Subscriber sub;
  int channel_id = -1;
  std::uint64_t expected_next = 1;  // first sequence we expect to see
  TopicStats stats;
  bus::TopicInfo info;
  // Samples of this topic lent to the writer and not yet released (RecorderOptions::
  // lend_samples); shared with the releases, which run on the writer's threads.
  std::shared_ptr<std::atomic<std::uint32_t>> lent =
      std::make_shared<std::atomic<std::uint32_t>>(0);
};

// A bus sample lent to the writer: its slot stays leased until the writer has compressed it.
struct LentSample {
  bus::Sample sample;
  std::shared_ptr<std::atomic<std::uint32_t>> count;
  LentSample(bus::Sample s, std::shared_ptr<std::atomic<std::uint32_t>> c)
      : sample(std::move(s)), count(std::move(c)) {
    count->fetch_add(1);
  }
  ~LentSample() { count->fetch_sub(1); }
  LentSample(const LentSample&) = delete;
  LentSample& operator=(const LentSample&) = delete;
};


std::string hex64(std::uint64_t v) {
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}
}  // namespace

struct Recorder::Impl {
  RecorderOptions opt;
  std::vector<std::unique_ptr<TopicSub>> subs;
  // After subs: destroyed first, so that samples still lent to it go back to their topics
  // while the subscriptions exist.
  McapWriter writer;
  std::unique_ptr<bus::WaitSet> waitset = std::make_unique<bus::WaitSet>();
  std::optional<bus::Publisher> acks;
  std::int64_t last_discovery_ns = 0;
  std::atomic<bool> stop{false};
  bool finished = false;
  RecorderStats stats;
  flatbuffers::FlatBufferBuilder fbb{256};

  bool subscribed(const std::string& topic) const {
    return std::any_of(subs.begin(), subs.end(), [&](auto& s) { return s->topic == topic; });
  }

  BagResult<void> subscribe(const std::string& topic, const bus::TopicInfo* info) {
    bus::SubscriberOptions so;
    so.reliability = bus::Reliability::kReliable;
    // Listing and subscribing are two steps: messages published between them would be
    // missed (and, in lockstep, never acked: the player counts us as a subscriber from the
    // moment we join). So ask for everything still in the ring and skip, in drain(), what
    // came before the listing (the topic's latched history excepted).
    so.history = info ? std::max(info->history_depth, info->slots) : 0;
    auto s = bus::Subscriber::create(opt.graph, topic, bus::TypeId{}, so);
    if (!s) return fail(Error::kBus, "subscribing " + topic + ": " + s.error().message);
    auto t = std::make_unique<TopicSub>();
    t->topic = topic;
    t->sub = std::move(*s);
    if (info) {
      t->info = *info;
      const std::uint64_t last = info->last_sequence;
      const std::uint64_t hist = std::min<std::uint64_t>(info->history_depth, last);
      t->expected_next = last + 1 - hist;
    }
    waitset->add(t->sub);
    subs.push_back(std::move(t));
    return {};
  }

  BagResult<void> discover() {
    last_discovery_ns = steady_now_ns();
    auto list = bus::list_topics(opt.graph);
    if (!list) return fail(Error::kBus, "listing topics: " + list.error().message);
    for (const auto& ti : *list) {
      if (ti.topic == kLockstepTopic || subscribed(ti.topic)) continue;
      if (!opt.all &&
          std::find(opt.topics.begin(), opt.topics.end(), ti.topic) == opt.topics.end()) {
        continue;
      }
      auto r = subscribe(ti.topic, &ti);
      if (!r) return r;
    }
    return {};
  }

  BagResult<void> open_channel(TopicSub& t) {
    const bus::TypeId type = t.sub.type();
    std::uint16_t schema_id = 0;
    if (!type.name.empty()) {
      if (const msgs::TypeInfo* ti = msgs::find_type(type.name);
          ti && (type.schema_hash == 0 || type.schema_hash == ti->schema_hash)) {
        auto sid = writer.add_schema(ti->name, "flatbuffer", ti->bfbs);
        if (!sid) return unexpected(sid.error());
        schema_id = *sid;
      }
    }
    if (t.info.slot_bytes == 0) {
      if (auto list = bus::list_topics(opt.graph)) {
        for (const auto& ti : *list) {
          if (ti.topic == t.topic) t.info = ti;
        }
      }
    }
    mcap::KeyValues md = {{"type", type.name},
                          {"schema_hash", hex64(type.schema_hash)},
                          {"qos", "reliable"},
                          {"slot_bytes", std::to_string(t.info.slot_bytes)},
                          {"slots", std::to_string(t.info.slots)},
                          {"history_depth", std::to_string(t.info.history_depth)}};
    auto cid =
        writer.add_channel(t.topic, type.name.empty() ? "x-raw" : "flatbuffer", schema_id, md);
    if (!cid) return unexpected(cid.error());
    t.channel_id = *cid;
    t.stats.type = type.name;
    return {};
  }

  BagResult<void> ack(const std::string& topic, std::uint64_t seq, std::int64_t stamp_ns) {
    fbb.Clear();
    auto node = fbb.CreateString(opt.node_name);
    auto tp = fbb.CreateString(topic);
    fbb.Finish(argraph::CreateLockstepAck(fbb, node, tp, seq, std::uint64_t(stamp_ns)));
    auto r = acks->publish_copy(
        std::span<const std::byte>(reinterpret_cast<const std::byte*>(fbb.GetBufferPointer()),
                                   fbb.GetSize()),
        stamp_ns);
    if (!r) return fail(Error::kBus, "lockstep ack: " + r.error().message);
    return {};
  }

  BagResult<bool> drain(TopicSub& t) {
    bool any = false;
    for (;;) {
      auto s = t.sub.take();
      if (!s) return fail(Error::kBus, "take " + t.topic + ": " + s.error().message);
      if (!*s) break;
      any = true;
      const bus::Sample& sample = **s;
      const std::int64_t log_time = wall_now_ns();
      if (t.channel_id < 0) {
        auto r = open_channel(t);
        if (!r) return unexpected(r.error());
      }
      const std::uint64_t seq = sample.sequence();
      if (seq < t.expected_next) {  // older than the listing we subscribed from: not ours
        if (acks) {
          auto a = ack(t.topic, seq, sample.stamp_ns());
          if (!a) return unexpected(a.error());
        }
        continue;
      }
      if (seq > t.expected_next) {
        t.stats.dropped += seq - t.expected_next;
        stats.dropped += seq - t.expected_next;
      }
      t.expected_next = seq + 1;
      const auto d = sample.data();
      const std::int64_t stamp_ns = sample.stamp_ns();
      const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(d.data()),
                                                d.size());
      // Lend the slot while at most half the topic's free slots (beyond its history) are held.
      const std::uint32_t free_slots =
          t.info.slots > t.info.history_depth ? t.info.slots - t.info.history_depth : 0;
      const bool lend = opt.lend_samples && d.size() >= McapWriter::kMinLentBytes &&
                        t.lent->load() < free_slots / 2;
      auto w = lend ? writer.write_message_lent(
                          std::uint16_t(t.channel_id), std::uint32_t(seq), std::uint64_t(log_time),
                          std::uint64_t(stamp_ns), bytes,
                          std::make_shared<const LentSample>(std::move(**s), t.lent))
                    : writer.write_message(std::uint16_t(t.channel_id), std::uint32_t(seq),
                                           std::uint64_t(log_time), std::uint64_t(stamp_ns), bytes);
      if (!w) return unexpected(w.error());
      if (lend) stats.lent++;
      t.stats.messages++;
      t.stats.bytes += d.size();
      stats.messages++;
      stats.bytes += d.size();
      if (acks) {
        auto a = ack(t.topic, seq, stamp_ns);
        if (!a) return unexpected(a.error());
      }
    }
    return any;
  }

  BagResult<bool> drain_all() {
    bool any = false;
    for (auto& t : subs) {
      auto r = drain(*t);
      if (!r) return r;
      any = any || *r;
    }
    return any;
  }
};

Recorder::Recorder() = default;
Recorder::~Recorder() {
  if (impl_ && !impl_->finished) (void)finish();
}
Recorder::Recorder(Recorder&&) noexcept = default;
Recorder& Recorder::operator=(Recorder&&) noexcept = default;

BagResult<Recorder> Recorder::create(const RecorderOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidArgument, "recorder: " + why);
  Recorder r;
  r.impl_ = std::make_unique<Impl>();
  Impl& s = *r.impl_;
  s.opt = options;
  auto w = McapWriter::open(options.output_path, options.writer);
  if (!w) return unexpected(w.error());
  s.writer = std::move(*w);
  if (options.lockstep) {
    auto p = bus::Publisher::create(options.graph, kLockstepTopic,
                                    bus::type_id<argraph::LockstepAck>(), lockstep_topic_options());
    if (!p) return fail(Error::kBus, "lockstep topic: " + p.error().message);
    s.acks.emplace(std::move(*p));
  }
  auto list = bus::list_topics(options.graph);
  if (!list) return fail(Error::kBus, "listing topics: " + list.error().message);
  for (const auto& t : options.topics) {
    const bus::TopicInfo* info = nullptr;
    for (const auto& ti : *list) {
      if (ti.topic == t) info = &ti;
    }
    if (s.subscribed(t)) continue;
    auto sr = s.subscribe(t, info);
    if (!sr) return unexpected(sr.error());
  }
  if (options.all) {
    auto d = s.discover();
    if (!d) return unexpected(d.error());
  }
  return r;
}

BagResult<void> Recorder::spin_once(std::chrono::nanoseconds timeout) {
  Impl& s = *impl_;
  if (s.opt.all &&
      steady_now_ns() - s.last_discovery_ns >=
          std::chrono::duration_cast<std::chrono::nanoseconds>(s.opt.discovery_period).count()) {
    auto d = s.discover();
    if (!d) return d;
  }
  auto any = s.drain_all();
  if (!any) return unexpected(any.error());
  if (*any) return {};
  if (s.subs.empty()) {
    std::this_thread::sleep_for(
        std::min<std::chrono::nanoseconds>(timeout, s.opt.discovery_period));
    return {};
  }
  const auto wait =
      s.opt.all ? std::min<std::chrono::nanoseconds>(timeout, s.opt.discovery_period) : timeout;
  auto ready = s.waitset->wait(wait);
  if (!ready) return fail(Error::kBus, "wait: " + ready.error().message);
  auto r = s.drain_all();
  if (!r) return unexpected(r.error());
  return {};
}

BagResult<RecorderStats> Recorder::run(const std::atomic<bool>* stop) {
  Impl& s = *impl_;
  while (!s.stop.load() && !(stop && stop->load())) {
    auto r = spin_once(std::chrono::milliseconds(50));
    if (!r) {
      (void)finish();
      return unexpected(r.error());
    }
  }
  return finish();
}

BagResult<RecorderStats> Recorder::finish() {
  Impl& s = *impl_;
  if (s.finished) return s.stats;
  s.finished = true;
  // What is already published is still recorded.
  for (int i = 0; i < 1000; ++i) {
    auto r = s.drain_all();
    if (!r || !*r) break;
  }
  for (const auto& t : s.subs) s.stats.topics[t->topic] = t->stats;
  s.stats.writer = s.writer.stats();
  auto c = s.writer.close();
  s.stats.writer = s.writer.stats();
  if (!c) return unexpected(c.error());
  return s.stats;
}

void Recorder::request_stop() { impl_->stop.store(true); }

RecorderStats Recorder::stats() const {
  RecorderStats st = impl_->stats;
  for (const auto& t : impl_->subs) st.topics[t->topic] = t->stats;
  st.writer = impl_->writer.stats();
  return st;
}

}  // namespace argraph::bag

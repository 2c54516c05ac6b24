#include <argraph/node/node.h>

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include <flatbuffers/reflection.h>
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <argraph/core/time.h>
#include <argraph/msgs/Clock_generated.h>
#include <argraph/msgs/LockstepAck_generated.h>
#include <argraph/msgs/NodeStatus_generated.h>
#include <argraph/node/shutdown.h>

namespace argraph::node {

const char* to_string(bus::Error e) {
  switch (e) {
    case bus::Error::kInvalidArgument: return "invalid argument";
    case bus::Error::kSystem: return "system error";
    case bus::Error::kTypeMismatch: return "type mismatch";
    case bus::Error::kOptionsMismatch: return "options mismatch";
    case bus::Error::kTooLarge: return "too large";
    case bus::Error::kNoSlot: return "no slot";
    case bus::Error::kTimeout: return "timeout";
    case bus::Error::kPublisherExists: return "publisher exists";
    case bus::Error::kCorrupt: return "corrupt segment";
    case bus::Error::kNotFound: return "not found";
  }
  return "bus error";
}

namespace {

template <class T>
Unexpected<Failure<Error>> bus_fail(const bus::BusResult<T>& r, std::string_view what) {
  return fail(Error::kBus, fmt::format("{}: {} ({})", what, r.error().message,
                                       to_string(r.error().code)));
}

bool env_is_1(const char* name) {
  const char* v = std::getenv(name);
  return v && std::strcmp(v, "1") == 0;
}

bool internal_topic(std::string_view topic) { return topic.rfind("/argraph/", 0) == 0; }

std::optional<spdlog::level::level_enum> parse_level(std::string_view s) {
  using L = spdlog::level::level_enum;
  if (s == "trace") return L::trace;
  if (s == "debug") return L::debug;
  if (s == "info") return L::info;
  if (s == "warn" || s == "warning") return L::warn;
  if (s == "error") return L::err;
  if (s == "off") return L::off;
  return std::nullopt;
}

}  // namespace

bus::TopicOptions lockstep_topic_options() {
  bus::TopicOptions o;
  o.slot_bytes = 4096;
  o.slots = 256;
  return o;
}

bus::TopicOptions status_topic_options() {
  bus::TopicOptions o;
  o.slot_bytes = 64 * 1024;
  o.slots = 64;
  return o;
}

NodeResult<bus::Publisher> open_publisher(const bus::Graph& graph, std::string_view topic,
                                          const bus::TypeId& type,
                                          const bus::TopicOptions& topic_options,
                                          const bus::PublisherOptions& options) {
  auto p = bus::Publisher::create(graph, topic, type, topic_options, options);
  if (p) return std::move(*p);
  if (p.error().code == bus::Error::kOptionsMismatch) {
    bus::TopicOptions adopt = topic_options;
    adopt.adopt_existing = true;
    auto again = bus::Publisher::create(graph, topic, type, adopt, options);
    if (again) return std::move(*again);
    return bus_fail(again, fmt::format("cannot publish on {}", topic));
  }
  return bus_fail(p, fmt::format("cannot publish on {}", topic));
}

namespace detail {

struct PublisherCore {
  bus::Publisher bus;
  std::string topic;
  std::string type_name;
  std::uint64_t messages = 0;
  std::uint64_t errors = 0;
  std::uint64_t messages_at_period = 0;
  double rate_hz = 0;
};

struct SubscriptionCore {
  bus::Subscriber bus;
  std::string topic;
  VerifyFn verify;
  bool schema_verify = false;  // raw subscription: verify with the segment type's schema
  bool schema_looked_up = false;
  std::vector<std::uint64_t> schema;  // aligned copy of the binary schema
  DataCallback callback;
  SubscribeOptions options;
  bool internal = false;
  std::uint64_t messages = 0;
  std::uint64_t errors = 0;
  std::uint64_t dropped = 0;  // taken, then dropped by the node (Subscription::count_dropped)
  std::uint64_t all_drops() const { return bus.drops() + dropped; }  // lost by the bus + dropped
  std::uint64_t messages_at_period = 0;
  double rate_hz = 0;
  std::vector<std::uint64_t> scratch;  // aligned copy of a misaligned message
};

struct TimerCore {
  std::int64_t period_ns = 0;
  std::int64_t next_ns = 0;  // 0: not armed yet (replay clock before the first /clock)
  std::function<void()> callback;
  bool cancelled = false;
};

}  // namespace detail

// ---- handles -------------------------------------------------------------------------

NodeResult<MessageLoan> RawPublisher::loan() {
  if (!core_) return fail(Error::kInvalidArgument, "publisher not opened");
  auto l = core_->bus.loan();
  if (!l) {
    ++core_->errors;
    return bus_fail(l, fmt::format("cannot loan a slot on {}", core_->topic));
  }
  return MessageLoan(std::move(*l));
}

NodeResult<std::uint64_t> RawPublisher::publish(MessageLoan&& loan, flatbuffers::uoffset_t root,
                                                std::int64_t stamp_ns) {
  if (!core_) return fail(Error::kInvalidArgument, "publisher not opened");
  auto state = loan.release();
  if (!state) return fail(Error::kInvalidArgument, "publish of an empty MessageLoan");
  // The builder's end is 8-aligned in the slot; a size that is a multiple of 8 makes the
  // message start 8-aligned too, so subscribers read it in place instead of copying it to an
  // aligned buffer first (a RawImage alone needs only 4: a 1.2 MB depth map was copied by
  // every subscriber).
  state->builder.TrackMinAlign(alignof(std::uint64_t));
  state->builder.Finish(flatbuffers::Offset<void>(root));
  const std::uint8_t* p = state->builder.GetBufferPointer();
  std::size_t size = state->builder.GetSize();
  if (!state->allocator.in_slot(p, size)) {
    ++core_->errors;
    return fail(Error::kTooLarge, fmt::format("message of {} bytes does not fit the {} B slots of {}",
                                              size, state->allocator.slot_bytes(), core_->topic));
  }
  std::size_t offset = std::size_t(p - state->allocator.slot_begin());
  auto seq = core_->bus.publish(std::move(state->loan), offset, size, stamp_ns);
  if (!seq) {
    ++core_->errors;
    return bus_fail(seq, fmt::format("cannot publish on {}", core_->topic));
  }
  ++core_->messages;
  return *seq;
}

NodeResult<std::uint64_t> RawPublisher::publish_bytes(std::span<const std::byte> bytes,
                                                      std::int64_t stamp_ns) {
  if (!core_) return fail(Error::kInvalidArgument, "publisher not opened");
  if (bytes.size() > core_->bus.slot_bytes()) {
    ++core_->errors;
    return fail(Error::kTooLarge, fmt::format("message of {} bytes does not fit the {} B slots of {}",
                                              bytes.size(), core_->bus.slot_bytes(), core_->topic));
  }
  auto seq = core_->bus.publish_copy(bytes, stamp_ns);
  if (!seq) {
    ++core_->errors;
    return bus_fail(seq, fmt::format("cannot publish on {}", core_->topic));
  }
  ++core_->messages;
  return *seq;
}

NodeResult<bus::Loan> RawPublisher::loan_raw() {
  if (!core_) return fail(Error::kInvalidArgument, "publisher not opened");
  auto l = core_->bus.loan();
  if (!l) {
    ++core_->errors;
    return bus_fail(l, fmt::format("cannot loan a slot on {}", core_->topic));
  }
  return std::move(*l);
}

NodeResult<std::uint64_t> RawPublisher::publish_raw(bus::Loan&& loan, std::size_t size,
                                                    std::int64_t stamp_ns) {
  if (!core_) return fail(Error::kInvalidArgument, "publisher not opened");
  auto seq = core_->bus.publish(std::move(loan), size, stamp_ns);
  if (!seq) {
    ++core_->errors;
    return bus_fail(seq, fmt::format("cannot publish on {}", core_->topic));
  }
  ++core_->messages;
  return *seq;
}

namespace {
const std::string kNoTopic;
}

const std::string& RawPublisher::topic() const { return core_ ? core_->topic : kNoTopic; }
std::size_t RawPublisher::slot_bytes() const { return core_ ? core_->bus.slot_bytes() : 0; }
std::uint32_t RawPublisher::subscriber_count() const {
  return core_ ? core_->bus.subscriber_count() : 0;
}

const std::string& Subscription::topic() const { return core_ ? core_->topic : kNoTopic; }
std::uint64_t Subscription::messages() const { return core_ ? core_->messages : 0; }
std::uint64_t Subscription::errors() const { return core_ ? core_->errors : 0; }
std::uint64_t Subscription::drops() const { return core_ ? core_->all_drops() : 0; }
void Subscription::count_dropped(std::uint64_t n) {
  if (core_) core_->dropped += n;
}
bool Subscription::has_pending() const {
  if (!core_) return false;
  auto r = core_->bus.wait(std::chrono::nanoseconds(0));
  return r && *r;
}
bus::TypeId Subscription::type() const { return core_ ? core_->bus.type() : bus::TypeId{}; }

void Timer::cancel() {
  if (core_) core_->cancelled = true;
}

// ---- Node ----------------------------------------------------------------------------

bool NodeOptions::IsValid(std::string* error) const {
  auto set = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (auto r = check_node_name(name); !r) return set(r.error().message);
  if (auto r = normalize_namespace(ns); !r) return set(r.error().message);
  if (poll_period.count() <= 0) return set("poll_period must be positive");
  if (status_period.count() < 0) return set("status_period must not be negative");
  if (!log_level.empty() && !parse_level(log_level))
    return set("log_level '" + log_level + "' must be trace|debug|info|warn|error|off");
  return true;
}

struct Node::Impl {
  NodeOptions options;
  Params params;
  bus::Graph graph;
  std::string fqn;
  std::shared_ptr<spdlog::logger> logger;
  bool sim = false;
  bool lockstep = false;
  std::atomic<bool> shutdown{false};
  std::atomic<std::int64_t> sim_now_ns{0};
  std::vector<std::weak_ptr<detail::PublisherCore>> pubs;
  std::vector<std::shared_ptr<detail::SubscriptionCore>> subs;
  std::vector<std::shared_ptr<detail::TimerCore>> timers;
  std::shared_ptr<detail::PublisherCore> status_pub;
  std::shared_ptr<detail::PublisherCore> lockstep_pub;
  std::int64_t period_start_ns = 0;  // steady
  std::int64_t next_status_ns = 0;   // steady
  std::int64_t callback_ns = 0;      // this period
  std::uint64_t callbacks = 0;       // this period
  std::string last_error;
  std::unique_ptr<bus::WaitSet> waitset;
  std::vector<std::pair<std::string, TopicQos>> qos;  // resolved topic, override

  ~Impl() {
    if (status_pub) publish_status(argraph::NodeState::STOPPING);
    waitset.reset();  // before the subscribers it refers to
    subs.clear();
  }

  void publish_status(argraph::NodeState state);
  void maybe_status();
  void ack(const detail::SubscriptionCore& sub, const bus::Sample& sample);
  bool run_timers();
  bool drain(detail::SubscriptionCore& sub);
  bool stopping() const {
    return shutdown.load(std::memory_order_relaxed) ||
           (options.handle_signals && shutdown_requested());
  }
  void dispatch(detail::SubscriptionCore& sub, const bus::Sample& sample);
  void error(std::string message) {
    logger->error("{}", message);
    last_error = std::move(message);
  }
};

Node::Node(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Node::~Node() = default;

NodeResult<std::unique_ptr<Node>> Node::create(NodeOptions options, Params params) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidArgument, "node options: " + why);
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->options.ns = *normalize_namespace(options.ns);
  impl->fqn = fully_qualified(impl->options.ns, options.name);
  impl->graph = options.graph.empty() ? bus::Graph::from_environment() : bus::Graph{options.graph};
  impl->sim = options.use_sim_time || env_is_1("ARGRAPH_USE_SIM_TIME");
  if (const ParamSpec* s = params.spec("use_sim_time"); s && s->type == ParamType::kBool)
    impl->sim = impl->sim || params.get_bool("use_sim_time");
  impl->lockstep = options.lockstep || env_is_1("ARGRAPH_LOCKSTEP");

  std::string level = options.log_level;
  if (const ParamSpec* s = params.spec("log_level");
      level.empty() && s && s->type == ParamType::kString)
    level = params.get_string("log_level");
  if (level.empty()) {
    const char* env = std::getenv("ARGRAPH_LOG_LEVEL");
    level = env ? env : "info";
  }
  auto sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  impl->logger = std::make_shared<spdlog::logger>(impl->fqn, sink);
  impl->logger->set_pattern("[%H:%M:%S.%e] [%^%l%$] [%n] %v");
  impl->logger->set_level(parse_level(level).value_or(spdlog::level::info));
  impl->params = std::move(params);
  std::vector<TopicQos> qos = options.qos;
  if (qos.empty()) {
    if (const char* env = std::getenv(kQosEnvironment); env && *env) {
      auto parsed = parse_qos(env);
      if (!parsed) return fail(parsed.error().code, parsed.error().message);
      qos = std::move(*parsed);
    }
  }
  for (auto& q : qos) {
    auto topic = resolve_topic(q.topic, impl->options.ns, impl->options.name, impl->options.remaps);
    if (!topic)
      return fail(Error::kInvalidArgument,
                  fmt::format("QoS of topic '{}': {}", q.topic, topic.error().message));
    for (const auto& [t, other] : impl->qos)
      if (t == *topic)
        return fail(Error::kInvalidArgument,
                    fmt::format("QoS of topics '{}' and '{}': both resolve to {}", other.topic,
                                q.topic, *topic));
    impl->logger->debug("QoS of {}: {}", *topic, describe(q));
    impl->qos.emplace_back(*topic, std::move(q));
  }
  impl->waitset = std::make_unique<bus::WaitSet>();
  if (options.handle_signals) install_shutdown_handlers();

  auto node = std::unique_ptr<Node>(new Node(std::move(impl)));
  Impl& m = *node->impl_;
  if (options.status_period.count() > 0) {
    const msgs::TypeInfo& ti = msgs::type_info<argraph::NodeStatus>();
    auto p = open_publisher(m.graph, kStatusTopic, {std::string(ti.name), ti.schema_hash},
                            status_topic_options(), {});
    if (!p) return fail(p.error().code, p.error().message);
    m.status_pub = std::make_shared<detail::PublisherCore>();
    m.status_pub->bus = std::move(*p);
    m.status_pub->topic = std::string(kStatusTopic);
    m.status_pub->type_name = std::string(ti.name);
  }
  if (m.lockstep) {
    const msgs::TypeInfo& ti = msgs::type_info<argraph::LockstepAck>();
    bus::PublisherOptions po;
    auto p = open_publisher(m.graph, kLockstepTopic, {std::string(ti.name), ti.schema_hash},
                            lockstep_topic_options(), po);
    if (!p) return fail(p.error().code, p.error().message);
    m.lockstep_pub = std::make_shared<detail::PublisherCore>();
    m.lockstep_pub->bus = std::move(*p);
    m.lockstep_pub->topic = std::string(kLockstepTopic);
    m.lockstep_pub->type_name = std::string(ti.name);
  }
  if (m.sim) {
    SubscribeOptions so;
    so.bus.history = 1;  // the current replay time, when /clock is latched
    Node* self = node.get();
    auto sub = node->subscribe<argraph::Clock>(
        kClockTopic,
        [self](const argraph::Clock& c, const bus::Sample&) {
          self->impl_->sim_now_ns.store(std::int64_t(c.stamp_ns()), std::memory_order_relaxed);
        },
        so);
    if (!sub) return fail(sub.error().code, sub.error().message);
  }
  m.period_start_ns = steady_now_ns();
  // The first status goes out on the first spin, once the node made its subscriptions, so
  // that `argraph node list` and a lockstep player see the node without waiting a period.
  m.next_status_ns = m.period_start_ns;
  m.logger->debug("started in graph '{}'{}{}", m.graph.name, m.sim ? ", replay clock" : "",
                  m.lockstep ? ", lockstep acks" : "");
  return node;
}

const std::string& Node::name() const { return impl_->options.name; }
const std::string& Node::ns() const { return impl_->options.ns; }
const std::string& Node::fully_qualified_name() const { return impl_->fqn; }
const bus::Graph& Node::graph() const { return impl_->graph; }
const Params& Node::params() const { return impl_->params; }
spdlog::logger& Node::log() { return *impl_->logger; }
std::shared_ptr<spdlog::logger> Node::logger() { return impl_->logger; }
bool Node::use_sim_time() const { return impl_->sim; }
bool Node::lockstep() const { return impl_->lockstep; }

NodeResult<std::string> Node::resolve(std::string_view topic) const {
  return resolve_topic(topic, impl_->options.ns, impl_->options.name, impl_->options.remaps);
}

NodeResult<RawPublisher> Node::advertise_raw(std::string_view topic, const bus::TypeId& type,
                                             const bus::TopicOptions& topic_options,
                                             const bus::PublisherOptions& options) {
  auto resolved = resolve(topic);
  if (!resolved) return fail(resolved.error().code, resolved.error().message);
  const TopicQos* qos = nullptr;
  for (const auto& [t, q] : impl_->qos)
    if (t == *resolved) qos = &q;
  NodeResult<bus::Publisher> p = fail(Error::kBus, "");
  if (!qos) {
    p = open_publisher(impl_->graph, *resolved, type, topic_options, options);
  } else {
    // The launch file's QoS wins over the code's options, and is never silently dropped
    // for the options of an existing segment.
    bus::TopicOptions to = topic_options;
    bus::PublisherOptions po = options;
    apply_qos(*qos, &to, &po);
    const std::string what =
        fmt::format("cannot publish on {} with QoS {} ({})", *resolved, describe(*qos),
                    qos->topic == *resolved ? std::string(kQosEnvironment)
                                            : fmt::format("{} '{}'", kQosEnvironment, qos->topic));
    std::string why;
    if (!to.IsValid(&why)) return fail(Error::kInvalidArgument, fmt::format("{}: {}", what, why));
    auto b = bus::Publisher::create(impl_->graph, *resolved, type, to, po);
    if (!b) return bus_fail(b, what);
    p = std::move(*b);
    impl_->logger->debug("publishing on {} with QoS {}", *resolved, describe(*qos));
  }
  if (!p) return fail(p.error().code, p.error().message);
  auto core = std::make_shared<detail::PublisherCore>();
  core->bus = std::move(*p);
  core->topic = *resolved;
  core->type_name = type.name;
  impl_->pubs.push_back(core);
  RawPublisher out;
  out.core_ = std::move(core);
  impl_->logger->debug("publishing {} on {}", type.name.empty() ? "bytes" : type.name, *resolved);
  return out;
}

NodeResult<Subscription> Node::subscribe_raw(std::string_view topic, const bus::TypeId& type,
                                             RawCallback callback,
                                             const SubscribeOptions& options) {
  auto sub = subscribe_impl(
      topic, type, nullptr,
      [cb = std::move(callback)](const std::uint8_t*, const bus::Sample& s) { cb(s); }, options);
  if (sub && options.verify) sub->core_->schema_verify = true;
  return sub;
}

NodeResult<Subscription> Node::subscribe_impl(std::string_view topic, const bus::TypeId& type,
                                              VerifyFn verify, DataCallback callback,
                                              const SubscribeOptions& options) {
  auto resolved = resolve(topic);
  if (!resolved) return fail(resolved.error().code, resolved.error().message);
  auto s = bus::Subscriber::create(impl_->graph, *resolved, type, options.bus);
  if (!s) return bus_fail(s, fmt::format("cannot subscribe to {}", *resolved));
  auto core = std::make_shared<detail::SubscriptionCore>();
  core->bus = std::move(*s);
  core->topic = *resolved;
  core->verify = std::move(verify);
  core->callback = std::move(callback);
  core->options = options;
  core->internal = internal_topic(*resolved);
  impl_->waitset->add(core->bus);
  impl_->subs.push_back(core);
  impl_->logger->debug("subscribed to {} ({})", *resolved, type.name.empty() ? "any type" : type.name);
  Subscription out;
  out.core_ = std::move(core);
  return out;
}

Timer Node::create_timer(std::chrono::nanoseconds period, std::function<void()> callback) {
  auto core = std::make_shared<detail::TimerCore>();
  core->period_ns = std::max<std::int64_t>(period.count(), 1);
  core->callback = std::move(callback);
  if (!impl_->sim) {
    core->next_ns = steady_now_ns() + core->period_ns;
  } else if (std::int64_t now = impl_->sim_now_ns.load(); now > 0) {
    core->next_ns = now + core->period_ns;
  }
  impl_->timers.push_back(core);
  Timer t;
  t.core_ = std::move(core);
  return t;
}

std::int64_t Node::now_ns() const {
  return impl_->sim ? impl_->sim_now_ns.load(std::memory_order_relaxed) : wall_now_ns();
}

void Node::request_shutdown() { impl_->shutdown.store(true, std::memory_order_relaxed); }

bool Node::ok() const {
  if (impl_->shutdown.load(std::memory_order_relaxed)) return false;
  return !(impl_->options.handle_signals && shutdown_requested());
}

void Node::report_error(std::string_view message) { impl_->error(std::string(message)); }

NodeResult<void> Node::spin() {
  while (ok()) {
    auto r = spin_once(impl_->options.poll_period);
    if (!r) return fail(r.error().code, r.error().message);
  }
  impl_->logger->debug("shutting down");
  return {};
}

NodeResult<bool> Node::spin_once(std::chrono::nanoseconds timeout) {
  Impl& m = *impl_;
  if (!ok()) return false;
  std::int64_t now = steady_now_ns();
  std::int64_t wait_ns = std::min<std::int64_t>(
      timeout.count(), std::chrono::nanoseconds(m.options.poll_period).count());
  if (!m.sim) {
    for (const auto& t : m.timers)
      if (!t->cancelled && t->next_ns > 0) wait_ns = std::min(wait_ns, t->next_ns - now);
  }
  if (m.status_pub) wait_ns = std::min(wait_ns, m.next_status_ns - now);
  wait_ns = std::max<std::int64_t>(wait_ns, 0);

  bool worked = false;
  if (!m.subs.empty()) {
    auto ready = m.waitset->wait(std::chrono::nanoseconds(wait_ns));
    if (!ready) return bus_fail(ready, "waiting for messages");
    // take() never blocks: drain every subscription, the ready list only ends the wait.
    for (std::size_t i = 0; i < m.subs.size() && ok(); ++i) {
      auto sub = m.subs[i];  // a callback may subscribe and grow m.subs
      worked |= m.drain(*sub);
    }
  } else if (wait_ns > 0) {
    timespec ts{time_t(wait_ns / 1000000000), long(wait_ns % 1000000000)};
    nanosleep(&ts, nullptr);  // a signal ends it early
  }
  worked |= m.run_timers();
  m.maybe_status();
  return worked;
}

bool Node::Impl::drain(detail::SubscriptionCore& sub) {
  bool worked = false;
  for (int n = 0; n < 64 && !stopping(); ++n) {
    auto s = sub.bus.take();
    if (!s) {
      error(fmt::format("take on {} failed: {}", sub.topic, s.error().message));
      return worked;
    }
    if (!*s) return worked;
    dispatch(sub, **s);
    worked = true;
  }
  return worked;
}

void Node::Impl::dispatch(detail::SubscriptionCore& sub, const bus::Sample& sample) {
  ++sub.messages;
  auto data = sample.data();
  const auto* p = reinterpret_cast<const std::uint8_t*>(data.data());
  std::size_t n = data.size();
  if (reinterpret_cast<std::uintptr_t>(p) % alignof(std::uint64_t) != 0) {
    sub.scratch.resize((n + 7) / 8);
    std::memcpy(sub.scratch.data(), p, n);
    p = reinterpret_cast<const std::uint8_t*>(sub.scratch.data());
  }
  bool valid = true;
  if (sub.verify) {
    valid = n >= sizeof(flatbuffers::uoffset_t) && sub.verify(p, n, sub.options);
  } else if (sub.schema_verify) {
    if (!sub.schema_looked_up) {
      sub.schema_looked_up = true;
      if (const msgs::TypeInfo* ti = msgs::find_type(sub.bus.type().name)) {
        sub.schema.resize((ti->bfbs.size() + 7) / 8);
        std::memcpy(sub.schema.data(), ti->bfbs.data(), ti->bfbs.size());
      }
    }
    if (!sub.schema.empty()) {
      const auto* schema = reflection::GetSchema(sub.schema.data());
      valid = n >= sizeof(flatbuffers::uoffset_t) && schema->root_table() &&
              flatbuffers::Verify(*schema, *schema->root_table(), p, n, sub.options.max_depth,
                                  sub.options.max_tables);
    }
  }
  if (!valid) {
    ++sub.errors;
    error(fmt::format("malformed message on {} (sequence {}, {} bytes): failed verification, "
                      "skipped",
                      sub.topic, sample.sequence(), n));
  } else {
    std::int64_t t0 = steady_now_ns();
    try {
      sub.callback(p, sample);
    } catch (const std::exception& e) {
      ++sub.errors;
      error(fmt::format("callback on {} (sequence {}) threw: {}", sub.topic, sample.sequence(),
                        e.what()));
    } catch (...) {
      ++sub.errors;
      error(fmt::format("callback on {} (sequence {}) threw", sub.topic, sample.sequence()));
    }
    callback_ns += steady_now_ns() - t0;
    ++callbacks;
  }
  if (sim && sub.topic == kClockTopic) run_timers();
  if (lockstep && !sub.internal) ack(sub, sample);
}

void Node::Impl::ack(const detail::SubscriptionCore& sub, const bus::Sample& sample) {
  if (!lockstep_pub) return;
  auto l = lockstep_pub->bus.loan();
  if (!l) {
    error(fmt::format("lockstep ack for {} #{} not sent: {}", sub.topic, sample.sequence(),
                      l.error().message));
    return;
  }
  MessageLoan loan(std::move(*l));
  auto& fbb = loan.builder();
  auto root = argraph::CreateLockstepAck(fbb, fbb.CreateString(fqn), fbb.CreateString(sub.topic),
                                         sample.sequence(), std::uint64_t(sample.stamp_ns()));
  RawPublisher pub(lockstep_pub);
  auto r = pub.publish(std::move(loan), root.o, sample.stamp_ns());
  if (!r) error("lockstep ack not sent: " + r.error().message);
}

bool Node::Impl::run_timers() {
  std::int64_t now = sim ? sim_now_ns.load(std::memory_order_relaxed) : steady_now_ns();
  if (sim && now <= 0) return false;
  bool worked = false;
  for (std::size_t i = 0; i < timers.size(); ++i) {
    auto t = timers[i];  // a callback may add timers
    if (t->cancelled) continue;
    if (t->next_ns == 0 || (sim && now < t->next_ns - t->period_ns)) {
      t->next_ns = now + t->period_ns;  // arm, or re-arm after the replay clock went back
      continue;
    }
    if (now < t->next_ns) continue;
    t->next_ns += t->period_ns;
    if (t->next_ns <= now) t->next_ns = now + t->period_ns;
    std::int64_t t0 = steady_now_ns();
    try {
      t->callback();
    } catch (const std::exception& e) {
      error(fmt::format("timer callback threw: {}", e.what()));
    } catch (...) {
      error("timer callback threw");
    }
    callback_ns += steady_now_ns() - t0;
    ++callbacks;
    worked = true;
  }
  std::erase_if(timers, [](const auto& t) { return t->cancelled; });
  return worked;
}

void Node::Impl::maybe_status() {
  if (!status_pub) return;
  if (steady_now_ns() < next_status_ns) return;
  publish_status(argraph::NodeState::RUNNING);
}

void Node::Impl::publish_status(argraph::NodeState state) {
  std::int64_t now = steady_now_ns();
  double period_s = std::max(1e-9, double(now - period_start_ns) * 1e-9);
  auto l = status_pub->bus.loan();
  if (!l) {
    logger->debug("status not sent: {}", l.error().message);
  } else {
    MessageLoan loan(std::move(*l));
    auto& fbb = loan.builder();
    std::vector<flatbuffers::Offset<argraph::TopicStats>> topics;
    std::erase_if(pubs, [](const auto& w) { return w.expired(); });
    for (const auto& w : pubs) {
      auto p = w.lock();
      if (!p || internal_topic(p->topic)) continue;
      p->rate_hz = double(p->messages - p->messages_at_period) / period_s;
      p->messages_at_period = p->messages;
      topics.push_back(argraph::CreateTopicStats(
          fbb, fbb.CreateString(p->topic), fbb.CreateString(p->type_name),
          argraph::TopicDirection::PUBLISH, p->messages, 0, p->errors, p->rate_hz));
    }
    for (const auto& s : subs) {
      if (s->internal) continue;
      s->rate_hz = double(s->messages - s->messages_at_period) / period_s;
      s->messages_at_period = s->messages;
      topics.push_back(argraph::CreateTopicStats(
          fbb, fbb.CreateString(s->topic), fbb.CreateString(s->bus.type().name),
          argraph::TopicDirection::SUBSCRIBE, s->messages, s->all_drops(), s->errors, s->rate_hz));
    }
    double mean_ms = callbacks ? double(callback_ns) * 1e-6 / double(callbacks) : 0.0;
    auto root = argraph::CreateNodeStatus(fbb, std::uint64_t(wall_now_ns()), fbb.CreateString(fqn),
                                          std::int32_t(getpid()), state, fbb.CreateVector(topics),
                                          mean_ms, fbb.CreateString(last_error));
    RawPublisher pub(status_pub);
    auto r = pub.publish(std::move(loan), root.o, wall_now_ns());
    if (!r) logger->debug("status not sent: {}", r.error().message);
  }
  callback_ns = 0;
  callbacks = 0;
  period_start_ns = now;
  next_status_ns = now + std::chrono::nanoseconds(options.status_period).count();
}

}  // namespace argraph::node

#pragma once
// argraph::node::Node — the runtime of one node process: name and namespace, parameters,
// typed publishers and subscribers over the bus (with remapping), timers, a single-threaded
// executor over a bus::WaitSet, a wall or replay (/clock) clock, a logger prefixed with the
// node name, /argraph/status once a second, and the lockstep acks of deterministic replay.
//
// Typical main() (see start.h for start_node()):
//   Params params;  params.declare_int("delay_ms", 0, "delay before republishing", {0, 1e4});
//   auto started = start_node(argc, argv, "relay", std::move(params), "Republishes in on out");
//   if (!started.node) return started.exit_code;
//   Node& node = *started.node;
//   auto pub = node.advertise<foxglove::RawImage>("image");
//   node.subscribe<argraph::Clock>("tick", [&](const argraph::Clock& m, const bus::Sample& s) {...});
//   return node.spin() ? 0 : 1;
//
// Clock: wall time (CLOCK_REALTIME ns) unless the parameter use_sim_time is true or
// ARGRAPH_USE_SIM_TIME=1; then now_ns() is the stamp_ns of the last argraph.Clock on /clock
// (0 before the first one) and timers run on that clock.
//
// Lockstep (ARGRAPH_LOCKSTEP=1): after each subscription callback returns — so after every
// publication it made — the node publishes argraph.LockstepAck{node (fully qualified name),
// topic (resolved topic of the input), sequence (bus sequence of the input), stamp_ns (its
// capture stamp)} on /argraph/lockstep (256 slots of 4 KiB). One ack is sent for every
// message taken, also when it was malformed and skipped; messages of /clock are acked after
// the timers they made due have run. Topics under /argraph/ are never acked.
//
// Status: on the first spin and then every status_period (default 1 s, steady clock) an
// argraph.NodeStatus on
// /argraph/status with per-topic messages, rate_hz, drops and errors (topics under /argraph/
// are left out), the mean callback time over the period and the last error; a last one with
// state STOPPING when the node is destroyed.
//
// Malformed input: subscriptions verify each message with flatbuffers::Verifier (typed: T's
// Verify; untyped: the binary schema of the segment's type) unless told not to; a message
// that fails is counted in the topic's errors, logged with topic and sequence, and skipped.
//
// Thread-safety: a Node and its Publishers, Subscriptions and Timers belong to the thread
// that spins it, except request_shutdown() and ok(), which any thread or a signal handler
// may call.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <flatbuffers/flatbuffers.h>

#include <argraph/bus/bus.h>
#include <argraph/msgs/types.h>
#include <argraph/node/error.h>
#include <argraph/node/message.h>
#include <argraph/node/names.h>
#include <argraph/node/params.h>
#include <argraph/node/qos.h>

namespace spdlog {
class logger;
}

namespace argraph::node {

struct NodeOptions {
  /// Node name, one segment (see names.h).
  std::string name = "node";
  /// Namespace for relative topic names.
  std::string ns = "/";
  /// Graph name; empty takes ARGRAPH_GRAPH (or "default").
  std::string graph;
  /// Topic renames, first match wins.
  std::vector<Remap> remaps;
  /// Period of /argraph/status; zero disables it (tests that count topics).
  std::chrono::milliseconds status_period{1000};
  /// Lockstep acks; by default from ARGRAPH_LOCKSTEP=1.
  bool lockstep = false;
  /// Installs SIGINT/SIGTERM handlers and stops spin() when one arrives.
  bool handle_signals = true;
  /// Longest single wait of the executor, so that shutdown requests are seen this fast.
  std::chrono::milliseconds poll_period{100};
  /// Log level name (trace|debug|info|warn|error|off); empty: ARGRAPH_LOG_LEVEL or info.
  std::string log_level;
  /// Replay clock from /clock; by default from the use_sim_time parameter or
  /// ARGRAPH_USE_SIM_TIME=1.
  bool use_sim_time = false;
  /// QoS overrides of topics this node publishes (qos.h); empty: parsed from ARGRAPH_QOS
  /// (set by `argraph launch` from the launch file's `qos:`).
  std::vector<TopicQos> qos;
  bool IsValid(std::string* error) const;
};

/// Options of a subscription.
struct SubscribeOptions {
  bus::SubscriberOptions bus;
  /// Verify every message with flatbuffers::Verifier before the callback (cheap: bounds of
  /// tables and vectors, not every byte); off only for trusted high-rate topics.
  bool verify = true;
  /// Verifier limits.
  unsigned max_depth = 64;
  unsigned max_tables = 1000000;
};

namespace detail {
struct PublisherCore;
struct SubscriptionCore;
struct TimerCore;
/// Checks data[0, size) before a callback sees it.
using VerifyFn = std::function<bool(const std::uint8_t*, std::size_t, const SubscribeOptions&)>;
/// A callback on aligned, verified bytes.
using DataCallback = std::function<void(const std::uint8_t* data, const bus::Sample&)>;
}  // namespace detail

/// Publishes messages of any type (or raw bytes) on one topic.
class RawPublisher {
 public:
  RawPublisher() = default;
  /// For the runtime: wraps an opened publisher core.
  explicit RawPublisher(std::shared_ptr<detail::PublisherCore> core) : core_(std::move(core)) {}
  /// Loans a slot with a builder that writes into it (kBus when no slot is free).
  NodeResult<MessageLoan> loan();
  /// Finishes `loan`'s builder with root table `root` and publishes it in place. Fails with
  /// kTooLarge when the message outgrew the slot, kBus when the bus refuses.
  /// Returns the bus sequence number.
  NodeResult<std::uint64_t> publish(MessageLoan&& loan, flatbuffers::uoffset_t root,
                                    std::int64_t stamp_ns);
  /// Publishes a copy of `bytes` (a finished FlatBuffer or any payload).
  NodeResult<std::uint64_t> publish_bytes(std::span<const std::byte> bytes, std::int64_t stamp_ns);
  /// Loans a raw slot (bulk bytes) and publishes its first `size` bytes.
  NodeResult<bus::Loan> loan_raw();
  NodeResult<std::uint64_t> publish_raw(bus::Loan&& loan, std::size_t size, std::int64_t stamp_ns);

  const std::string& topic() const;
  std::size_t slot_bytes() const;
  std::uint32_t subscriber_count() const;
  bool valid() const { return core_ != nullptr; }

 protected:
  friend class Node;
  std::shared_ptr<detail::PublisherCore> core_;
};

/// A publisher of FlatBuffers table T (a generated root type of msgs/).
template <class T>
class Publisher : public RawPublisher {
 public:
  using RawPublisher::publish;
  /// Finishes and publishes a message built in `loan`.
  NodeResult<std::uint64_t> publish(MessageLoan&& loan, flatbuffers::Offset<T> root,
                                    std::int64_t stamp_ns) {
    return RawPublisher::publish(std::move(loan), root.o, stamp_ns);
  }
  /// Loans a slot, calls build(builder) -> flatbuffers::Offset<T>, publishes.
  template <class Build>
  NodeResult<std::uint64_t> build_and_publish(std::int64_t stamp_ns, Build&& build) {
    auto l = loan();
    if (!l) return fail(l.error().code, l.error().message);
    flatbuffers::Offset<T> root = build(l->builder());
    return publish(std::move(*l), root, stamp_ns);
  }
};

/// A handle to a subscription: its counters. The node keeps the subscription alive until
/// it is destroyed.
class Subscription {
 public:
  Subscription() = default;
  const std::string& topic() const;
  std::uint64_t messages() const;  // taken, including malformed ones
  std::uint64_t errors() const;    // malformed, skipped
  std::uint64_t drops() const;     // lost by the bus (too slow) + count_dropped()
  bus::TypeId type() const;        // type recorded in the segment
  /// Counts `n` messages that the node took but dropped unprocessed (e.g. stale frames a
  /// node skips because newer ones are waiting): added to drops() and to the topic's drops
  /// in /argraph/status. No-op on an empty handle.
  void count_dropped(std::uint64_t n = 1);
  /// Whether a message is waiting to be taken (the executor dispatches it on its next pass):
  /// lets a callback see that newer input is queued behind the message it is handling.
  /// Never blocks; false on an empty handle or when the bus fails.
  bool has_pending() const;

 private:
  friend class Node;
  std::shared_ptr<detail::SubscriptionCore> core_;
};

/// A handle to a periodic timer. Destroying the handle does not stop it; cancel() does.
class Timer {
 public:
  Timer() = default;
  void cancel();
  bool valid() const { return core_ != nullptr; }

 private:
  friend class Node;
  std::shared_ptr<detail::TimerCore> core_;
};

using RawCallback = std::function<void(const bus::Sample& sample)>;
template <class T>
using Callback = std::function<void(const T& message, const bus::Sample& sample)>;

class Node {
 public:
  /// Builds a node: resolves names, opens the status/lockstep topics and, with sim time,
  /// subscribes /clock. `params` is the parsed parameter set (use_sim_time and log_level are
  /// declared by start_node(); when present here they override the options). Fails with
  /// kInvalidArgument on bad options and kBus when the bus fails.
  static NodeResult<std::unique_ptr<Node>> create(NodeOptions options, Params params = {});
  ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  const std::string& name() const;
  const std::string& ns() const;
  /// "/ns/name".
  const std::string& fully_qualified_name() const;
  const bus::Graph& graph() const;
  const Params& params() const;
  /// The node's logger ("[name]" prefix); include <spdlog/spdlog.h> to use it.
  spdlog::logger& log();
  std::shared_ptr<spdlog::logger> logger();

  /// The topic a name refers to after namespace resolution and remapping.
  NodeResult<std::string> resolve(std::string_view topic) const;

  /// Opens a typed publisher. A QoS override of the resolved topic (NodeOptions::qos,
  /// ARGRAPH_QOS) replaces the fields it sets in `topic_options` / `options` (qos.h). If the
  /// topic's segment already exists with other slot options, the existing ones are used (a
  /// message too large for them fails on publish), except with a QoS override, which then
  /// fails with kBus naming what was asked and what the segment has.
  template <class T>
  NodeResult<Publisher<T>> advertise(std::string_view topic,
                                     const bus::TopicOptions& topic_options = {},
                                     const bus::PublisherOptions& options = {}) {
    const msgs::TypeInfo& ti = msgs::type_info<T>();
    auto raw = advertise_raw(topic, bus::TypeId{std::string(ti.name), ti.schema_hash},
                             topic_options, options);
    if (!raw) return fail(raw.error().code, raw.error().message);
    Publisher<T> p;
    static_cast<RawPublisher&>(p) = std::move(*raw);
    return p;
  }
  /// Opens a publisher of an explicit type (empty name: raw bytes).
  NodeResult<RawPublisher> advertise_raw(std::string_view topic, const bus::TypeId& type,
                                         const bus::TopicOptions& topic_options = {},
                                         const bus::PublisherOptions& options = {});

  /// Subscribes with a typed callback; the message reference is valid during the callback.
  template <class T>
  NodeResult<Subscription> subscribe(std::string_view topic, Callback<T> callback,
                                     const SubscribeOptions& options = {}) {
    const msgs::TypeInfo& ti = msgs::type_info<T>();
    VerifyFn verify;
    if (options.verify) {
      verify = [](const std::uint8_t* data, std::size_t size, const SubscribeOptions& o) {
        flatbuffers::Verifier::Options vo;
        vo.max_depth = o.max_depth;
        vo.max_tables = o.max_tables;
        flatbuffers::Verifier v(data, size, vo);
        return v.VerifyBuffer<T>(nullptr);
      };
    }
    return subscribe_impl(
        topic, bus::TypeId{std::string(ti.name), ti.schema_hash}, std::move(verify),
        [cb = std::move(callback)](const std::uint8_t* data, const bus::Sample& s) {
          cb(*flatbuffers::GetRoot<T>(data), s);
        },
        options);
  }
  /// Subscribes to any type (empty type name) or a given one, with raw samples. With
  /// options.verify the bytes are checked against the binary schema of the segment's type
  /// when the registry knows it.
  NodeResult<Subscription> subscribe_raw(std::string_view topic, const bus::TypeId& type,
                                         RawCallback callback,
                                         const SubscribeOptions& options = {});

  /// Calls `callback` every `period` (node clock: wall or replay) from the executor. A timer
  /// that falls behind fires once and is rescheduled one period after now.
  Timer create_timer(std::chrono::nanoseconds period, std::function<void()> callback);

  /// Current time of the node clock, ns since the Unix epoch (see "Clock" above).
  std::int64_t now_ns() const;
  bool use_sim_time() const;
  bool lockstep() const;

  /// Runs callbacks and timers until shutdown (request_shutdown() or a signal). Fails with
  /// kBus when waiting on the bus fails.
  NodeResult<void> spin();
  /// Waits up to `timeout` for work, runs what is ready, returns whether anything ran.
  NodeResult<bool> spin_once(std::chrono::nanoseconds timeout);
  /// Asks spin() to return. Thread-safe and async-signal-safe.
  void request_shutdown();
  /// False once shutdown was requested or a SIGINT/SIGTERM arrived.
  bool ok() const;
  /// Records an error for /argraph/status (last_error) and logs it.
  void report_error(std::string_view message);

  struct Impl;

 private:
  using VerifyFn = detail::VerifyFn;
  using DataCallback = detail::DataCallback;
  explicit Node(std::unique_ptr<Impl> impl);
  NodeResult<Subscription> subscribe_impl(std::string_view topic, const bus::TypeId& type,
                                          VerifyFn verify, DataCallback callback,
                                          const SubscribeOptions& options);
  std::unique_ptr<Impl> impl_;
};

/// Opens a publisher; when the topic's segment exists with other slot options, joins it with
/// those (the options of a topic are fixed by whoever creates it). Used by Node and tools.
NodeResult<bus::Publisher> open_publisher(const bus::Graph& graph, std::string_view topic,
                                          const bus::TypeId& type,
                                          const bus::TopicOptions& topic_options,
                                          const bus::PublisherOptions& options);

/// Names of the bus errors ("type mismatch", ...).
const char* to_string(bus::Error e);

/// Well-known topics and their options.
inline constexpr std::string_view kStatusTopic = "/argraph/status";
inline constexpr std::string_view kLockstepTopic = "/argraph/lockstep";
inline constexpr std::string_view kClockTopic = "/clock";
/// /argraph/lockstep: 256 slots of 4 KiB (acks are small; many nodes ack at once).
bus::TopicOptions lockstep_topic_options();
/// /argraph/status: 64 slots of 64 KiB.
bus::TopicOptions status_topic_options();

}  // namespace argraph::node

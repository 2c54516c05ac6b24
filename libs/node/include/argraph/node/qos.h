#pragma once
// QoS overrides of the topics a node owns, as a launch file sets them (`qos:` of a node,
// launch/README.md) and `argraph launch` passes them in the environment variable
// ARGRAPH_QOS:
//
//   ARGRAPH_QOS="TOPIC:key=value,key=value;TOPIC:..."
//   keys: reliability=reliable|best_effort, history=N (>= 0), slots=N (2..4096),
//         slot_bytes=N (1..4 GiB)
//
// TOPIC is resolved like any topic name the node uses (namespace, private names and the
// node's remaps), so both the name the node's code uses and the final remapped name match.
// Node::create() reads ARGRAPH_QOS when NodeOptions::qos is empty and fails with
// kInvalidArgument when it is malformed; Node::advertise*() then applies the entry of the
// resolved topic on top of the options the node's code passed:
//   history, slots, slot_bytes  -> bus::TopicOptions::{history_depth, slots, slot_bytes}
//   reliability=best_effort     -> bus::PublisherOptions::reliable_timeout = 0: the
//                                  publisher never waits for slow reliable subscribers (a
//                                  message for which no slot is free is not published:
//                                  kBus "no slot", counted in the topic's errors)
//   reliability=reliable        -> the publisher waits for reliable subscribers up to the
//                                  code's reliable_timeout (the bus default, 5 s, when the
//                                  code passed 0)
// The bus has no per-topic reliability flag: reliable back-pressure always needs reliable
// subscribers (the recorder, lockstep replay); this is the publisher's side of it.
//
// Thread-safety: value types and pure functions.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <argraph/bus/bus.h>
#include <argraph/node/error.h>

namespace argraph::node {

/// The QoS asked for one topic; unset fields keep what the node's code chose.
struct TopicQos {
  std::string topic;  // as written (resolved by the node)
  std::optional<bus::Reliability> reliability;
  std::optional<std::uint32_t> history_depth;  // messages kept for late joiners
  std::optional<std::uint32_t> slots;          // ring slots
  std::optional<std::size_t> slot_bytes;       // largest message, bytes
};

/// Name of the environment variable argraph launch sets.
inline constexpr const char* kQosEnvironment = "ARGRAPH_QOS";

/// Parses an ARGRAPH_QOS value (empty: no entries). Fails with kInvalidArgument naming the
/// entry, the key and what was expected (unknown key, bad number, out of range, duplicate
/// topic or key, missing ':' or '=').
NodeResult<std::vector<TopicQos>> parse_qos(std::string_view value);

/// "history=3, slots=8" for logs and errors; only the fields that are set.
std::string describe(const TopicQos& qos);

/// Applies `qos` to the options a node's code passed for a topic. Does not validate.
void apply_qos(const TopicQos& qos, bus::TopicOptions* topic_options,
               bus::PublisherOptions* publisher_options);

}  // namespace argraph::node

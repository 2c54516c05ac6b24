#pragma once
// Lockstep replay protocol constants (shared with libs/node, which defines the same values:
// node.h kLockstepTopic / lockstep_topic_options()). The options must match, or the second
// creator gets kOptionsMismatch.
#include <string_view>

#include <argraph/bus/bus.h>

namespace argraph::bag {

inline constexpr std::string_view kLockstepTopic = "/argraph/lockstep";
inline constexpr std::string_view kClockTopic = "/clock";

inline bus::TopicOptions lockstep_topic_options() {
  bus::TopicOptions o;
  o.slot_bytes = 4096;
  o.slots = 256;
  return o;
}

}  // namespace argraph::bag

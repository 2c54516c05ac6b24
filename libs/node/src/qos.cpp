#include <argraph/node/qos.h>

#include <charconv>
#include <set>

#include <fmt/format.h>

namespace argraph::node {

namespace {

constexpr std::uint32_t kMaxSlots = 4096;
constexpr std::uint64_t kMaxSlotBytes = std::uint64_t(1) << 32;

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    std::size_t p = s.find(sep, start);
    out.push_back(s.substr(start, p == std::string_view::npos ? p : p - start));
    if (p == std::string_view::npos) break;
    start = p + 1;
  }
  return out;
}

std::optional<std::uint64_t> parse_uint(std::string_view s) {
  std::uint64_t v = 0;
  if (s.empty()) return std::nullopt;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

}  // namespace

NodeResult<std::vector<TopicQos>> parse_qos(std::string_view value) {
  std::vector<TopicQos> out;
  if (value.empty()) return out;
  std::set<std::string> topics;
  const auto entries = split(value, ';');
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const std::string_view entry = entries[i];
    auto bad = [&](const std::string& why) {
      return fail(Error::kInvalidArgument,
                  fmt::format("{}: entry {} '{}': {} (expected "
                              "TOPIC:key=value,...;TOPIC:... with keys reliability=reliable|"
                              "best_effort, history=N, slots=N, slot_bytes=N)",
                              kQosEnvironment, i + 1, entry, why));
    };
    std::size_t colon = entry.find(':');
    if (colon == std::string_view::npos) return bad("no ':' after the topic");
    TopicQos q;
    q.topic = std::string(entry.substr(0, colon));
    if (q.topic.empty()) return bad("empty topic");
    if (!topics.insert(q.topic).second) return bad("topic '" + q.topic + "' given twice");
    std::set<std::string> keys;
    for (std::string_view field : split(entry.substr(colon + 1), ',')) {
      std::size_t eq = field.find('=');
      if (eq == std::string_view::npos) return bad(fmt::format("'{}' is not key=value", field));
      std::string key(field.substr(0, eq));
      std::string_view val = field.substr(eq + 1);
      if (!keys.insert(key).second) return bad("key '" + key + "' given twice");
      if (key == "reliability") {
        if (val == "reliable") {
          q.reliability = bus::Reliability::kReliable;
        } else if (val == "best_effort") {
          q.reliability = bus::Reliability::kBestEffort;
        } else {
          return bad(fmt::format("reliability: expected reliable or best_effort, got '{}'", val));
        }
        continue;
      }
      auto n = parse_uint(val);
      if (key == "history") {
        if (!n || *n > kMaxSlots - 2)
          return bad(
              fmt::format("history: expected an integer in [0, {}], got '{}'", kMaxSlots - 2, val));
        q.history_depth = std::uint32_t(*n);
      } else if (key == "slots") {
        if (!n || *n < 2 || *n > kMaxSlots)
          return bad(
              fmt::format("slots: expected an integer in [2, {}], got '{}'", kMaxSlots, val));
        q.slots = std::uint32_t(*n);
      } else if (key == "slot_bytes") {
        if (!n || *n < 1 || *n > kMaxSlotBytes)
          return bad(fmt::format("slot_bytes: expected an integer in [1, {}], got '{}'",
                                 kMaxSlotBytes, val));
        q.slot_bytes = std::size_t(*n);
      } else {
        return bad(fmt::format("unknown key '{}'", key));
      }
    }
    if (q.history_depth && q.slots && std::uint64_t(*q.history_depth) + 2 > *q.slots)
      return bad(
          fmt::format("slots ({}) must be at least history ({}) + 2", *q.slots, *q.history_depth));
    out.push_back(std::move(q));
  }
  return out;
}

std::string describe(const TopicQos& qos) {
  std::string s;
  auto add = [&](std::string f) { s += (s.empty() ? "" : ", ") + f; };
  if (qos.reliability)
    add(std::string("reliability=") +
        (*qos.reliability == bus::Reliability::kReliable ? "reliable" : "best_effort"));
  if (qos.history_depth) add(fmt::format("history={}", *qos.history_depth));
  if (qos.slots) add(fmt::format("slots={}", *qos.slots));
  if (qos.slot_bytes) add(fmt::format("slot_bytes={}", *qos.slot_bytes));
  return s;
}

void apply_qos(const TopicQos& qos, bus::TopicOptions* topic_options,
               bus::PublisherOptions* publisher_options) {
  if (qos.history_depth) topic_options->history_depth = *qos.history_depth;
  if (qos.slots) topic_options->slots = *qos.slots;
  if (qos.slot_bytes) topic_options->slot_bytes = *qos.slot_bytes;
  if (qos.reliability == bus::Reliability::kBestEffort) {
    publisher_options->reliable_timeout = std::chrono::nanoseconds(0);
  } else if (qos.reliability == bus::Reliability::kReliable &&
             publisher_options->reliable_timeout.count() == 0) {
    publisher_options->reliable_timeout = bus::PublisherOptions{}.reliable_timeout;
  }
}

}  // namespace argraph::node

// relay: republishes every message of topic `in` on topic `out`, any type, byte for byte
// (remap both: --remap in:=/camera/left/image --remap out:=/copy). Used by tests and launch
// files as a stand-in node. Parameters: delay_ms (wait before republishing), drop_every
// (drop every Nth message, 0 = none), slot_bytes (slot size of `out` if relay creates it).
#include <chrono>
#include <thread>

#include <spdlog/spdlog.h>

#include <argraph/node/start.h>

int main(int argc, char** argv) {
  using namespace argraph;
  node::Params params;
  params.declare_int("delay_ms", 0, "delay before each republication, ms", {0, 60000})
      .declare_int("drop_every", 0, "drop every Nth input message (0: drop none)", {0, 1e9})
      .declare_int("slot_bytes", 1 << 20, "slot size of `out` if relay creates it, bytes",
                   {64, double(1 << 30)});
  auto started = node::start_node(argc, argv, "relay", std::move(params),
                                  "Republishes topic `in` on topic `out` (any type).");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  const auto delay = std::chrono::milliseconds(n.params().get_int("delay_ms"));
  const std::int64_t drop_every = n.params().get_int("drop_every");
  bus::TopicOptions out_options;
  out_options.slot_bytes = std::size_t(n.params().get_int("slot_bytes"));

  node::Subscription in;
  node::RawPublisher out;  // opened on the first message, with the input's type
  std::uint64_t count = 0;
  auto sub = n.subscribe_raw("in", bus::TypeId{}, [&](const bus::Sample& s) {
    if (drop_every > 0 && ++count % std::uint64_t(drop_every) == 0) return;
    if (!out.valid()) {
      auto p = n.advertise_raw("out", in.type(), out_options);
      if (!p) return n.report_error(p.error().message);
      out = std::move(*p);
    }
    if (delay.count() > 0) std::this_thread::sleep_for(delay);
    if (auto r = out.publish_bytes(s.data(), s.stamp_ns()); !r) n.report_error(r.error().message);
  });
  if (!sub) {
    n.log().error("{}", sub.error().message);
    return 1;
  }
  in = *sub;
  n.log().info("relaying {} -> {}", *n.resolve("in"), *n.resolve("out"));
  return n.spin() ? 0 : 1;
}

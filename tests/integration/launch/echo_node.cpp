// launch_echo: a second implementation of what nodes/relay does (topic `in` republished on
// topic `out`, byte for byte, with the type "test.Bytes"), written with the node runtime so
// that the launch tests can swap it in for relay. Parameter ignore_term makes it ignore
// SIGTERM (to test the SIGKILL escalation and the cleanup of its segments).
#include <signal.h>
#include <unistd.h>

#include <cstdio>

#include <argraph/node/start.h>

int main(int argc, char** argv) {
  using namespace argraph;
  setvbuf(stdout, nullptr, _IOLBF, 0);
  node::Params params;
  params.declare_bool("ignore_term", false, "ignore SIGTERM");
  auto started = node::start_node(argc, argv, "echo", std::move(params),
                                  "Republishes topic `in` on topic `out` (test.Bytes).");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  if (n.params().get_bool("ignore_term")) signal(SIGTERM, SIG_IGN);
  auto out = n.advertise_raw("out", bus::TypeId{"test.Bytes", 1});
  if (!out) {
    std::fprintf(stderr, "%s\n", out.error().message.c_str());
    return 1;
  }
  unsigned long forwarded = 0;
  auto sub = n.subscribe_raw("in", bus::TypeId{}, [&](const bus::Sample& s) {
    if (out->publish_bytes(s.data(), s.stamp_ns()) && ++forwarded % 10 == 1) {
      std::printf("echo forwarded %lu\n", forwarded);
    }
  });
  if (!sub) {
    std::fprintf(stderr, "%s\n", sub.error().message.c_str());
    return 1;
  }
  std::printf("echo ready pid=%d\n", int(getpid()));
  return n.spin() ? 0 : 1;
}

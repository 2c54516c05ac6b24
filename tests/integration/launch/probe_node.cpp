// A stand-in node for the launch tests: speaks the node command line by hand
// (--params-schema, --param, --remap, --name, --ns; ARGRAPH_GRAPH), prints what it got,
// then runs, exits or crashes as its parameters say. Built twice (variants a and b) so that
// a test can swap one executable for another.
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#ifndef PROBE_VARIANT
#define PROBE_VARIANT "a"
#endif

namespace {

volatile sig_atomic_t g_term = 0;
void on_term(int) { g_term = 1; }

const char* kSchema =
    R"({"node":"launch_probe_)" PROBE_VARIANT R"(","params":[)"
    R"({"name":"message","type":"string","default":"hello","doc":"printed at start"},)"
    R"({"name":"exit_code","type":"int","default":0,"min":0,"max":255,"doc":"code to exit with"},)"
    R"({"name":"run_s","type":"double","default":-1,"min":-1,"doc":"run time; -1 = until SIGTERM"},)"
    R"({"name":"crash","type":"bool","default":false,"doc":"abort() instead of exiting"},)"
    R"({"name":"ignore_term","type":"bool","default":false,"doc":"ignore SIGTERM"},)"
    R"({"name":"rate","type":"int","default":10,"min":1,"max":100,"doc":"ticks per second"},)"
    R"({"name":"gains","type":"double_list","default":[],"min":0,"doc":"numbers"},)"
    R"({"name":"ids","type":"int_list","default":[],"doc":"integers"},)"
    R"({"name":"tags","type":"string_list","default":[],"doc":"words"},)"
    R"({"name":"stderr_line","type":"string","default":"","doc":"printed on stderr at start"}]})";

}  // namespace

int main(int argc, char** argv) {
  setvbuf(stdout, nullptr, _IOLBF, 0);
  std::string name = "probe", ns;
  int exit_code = 0;
  double run_s = -1;
  bool crash = false, ignore_term = false;
  std::string message = "hello", stderr_line;
  std::vector<std::string> params, remaps;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--params-schema") {
      std::printf("%s\n", kSchema);
      return 0;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "probe: %s needs a value\n", a.c_str());
      return 2;
    }
    std::string v = argv[++i];
    if (a == "--name") {
      name = v;
    } else if (a == "--ns") {
      ns = v;
    } else if (a == "--remap") {
      remaps.push_back(v);
    } else if (a == "--param") {
      params.push_back(v);
      auto eq = v.find('=');
      std::string k = v.substr(0, eq), val = eq == std::string::npos ? "" : v.substr(eq + 1);
      if (k == "exit_code") exit_code = std::atoi(val.c_str());
      if (k == "run_s") run_s = std::atof(val.c_str());
      if (k == "crash") crash = val == "true";
      if (k == "ignore_term") ignore_term = val == "true";
      if (k == "message") message = val;
      if (k == "stderr_line") stderr_line = val;
    } else {
      std::fprintf(stderr, "probe: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  signal(SIGTERM, ignore_term ? SIG_IGN : on_term);
  signal(SIGINT, on_term);
  const char* graph = std::getenv("ARGRAPH_GRAPH");
  std::printf("probe %s started pid=%d name=%s ns=%s graph=%s\n", PROBE_VARIANT, int(getpid()),
              name.c_str(), ns.c_str(), graph ? graph : "");
  std::printf("message %s\n", message.c_str());
  for (const auto& p : params) std::printf("param %s\n", p.c_str());
  for (const auto& r : remaps) std::printf("remap %s\n", r.c_str());
  for (const char* e : {"PROBE_ENV", "ARGRAPH_NODE", "ARGRAPH_QOS"}) {
    if (const char* v = std::getenv(e)) std::printf("env %s=%s\n", e, v);
  }
  if (!stderr_line.empty()) std::fprintf(stderr, "%s\n", stderr_line.c_str());
  std::printf("partial line without newline");
  std::fflush(stdout);
  std::printf("\n");
  timespec start{};
  clock_gettime(CLOCK_MONOTONIC, &start);
  while (!g_term) {
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    double t = double(now.tv_sec - start.tv_sec) + 1e-9 * double(now.tv_nsec - start.tv_nsec);
    if (run_s >= 0 && t >= run_s) break;
    usleep(10000);
  }
  if (g_term) {
    std::printf("stopping on signal\n");
    return 0;
  }
  if (crash) {
    std::printf("crashing\n");
    std::abort();
  }
  std::printf("exiting with %d\n", exit_code);
  return exit_code;
}

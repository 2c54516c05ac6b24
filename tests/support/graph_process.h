#pragma once
// Test helpers shared by the process tests: a node executable started as a child process on
// a given bus graph (the environment's ARGRAPH_GRAPH replaced), and an in-process test node
// on that graph. Header-only; link argraph::node.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <argraph/bus/bus.h>
#include <argraph/node/node.h>

namespace argraph::test_support {

/// A child process (args[0] looked up on PATH) on bus graph `graph`, with its stdout written
/// to `stdout_path` when one is given. Killed (SIGKILL) if the test leaves it running.
class GraphProcess {
 public:
  GraphProcess(std::vector<std::string> args, const std::string& graph, std::string stdout_path = "")
      : stdout_path_(std::move(stdout_path)) {
    std::vector<std::string> env;
    for (char** e = environ; *e; ++e)
      if (std::string(*e).rfind("ARGRAPH_GRAPH=", 0) != 0) env.emplace_back(*e);
    env.push_back("ARGRAPH_GRAPH=" + graph);
    std::vector<char*> argv, envp;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    for (auto& e : env) envp.push_back(e.data());
    envp.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    if (!stdout_path_.empty())
      posix_spawn_file_actions_addopen(&fa, 1, stdout_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (posix_spawnp(&pid_, argv[0], &fa, nullptr, argv.data(), envp.data()) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
  }
  GraphProcess(const GraphProcess&) = delete;
  GraphProcess& operator=(const GraphProcess&) = delete;
  ~GraphProcess() { stop(SIGKILL); }

  pid_t pid() const { return pid_; }
  bool alive() const { return pid_ > 0 && waitpid(pid_, nullptr, WNOHANG) == 0; }
  /// Waits for the exit: the exit code, 128 + signal when killed, -1 when not running.
  int wait_exit() {
    if (pid_ <= 0) return -1;
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  /// Sends `sig` and waits for the exit (as wait_exit()).
  int stop(int sig = SIGTERM) {
    if (pid_ <= 0) return -1;
    ::kill(pid_, sig);
    return wait_exit();
  }
  /// What the process wrote to stdout_path so far.
  std::string output() const {
    std::ifstream in(stdout_path_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  pid_t pid_ = -1;
  std::string stdout_path_;
};

/// Removes the segments of `graph` whose participants are all dead when it goes out of
/// scope. Declare it before the graph's processes and nodes, so that it runs after them: a
/// test that fails an assertion (its children SIGKILLed by ~GraphProcess) then leaves
/// nothing in /dev/shm.
struct DeadSegmentsCleaner {
  std::string graph;
  ~DeadSegmentsCleaner() { (void)bus::clean_dead_segments(bus::Graph{graph}); }
};

/// A node of the test itself on `graph`: no status messages, no signal handlers; log_level as
/// NodeOptions (empty: the environment's). Null (and the reason on stderr) when it cannot be
/// made.
inline std::unique_ptr<node::Node> make_test_node(const std::string& graph, const std::string& name,
                                                  const std::string& log_level = "") {
  node::NodeOptions o;
  o.name = name;
  o.graph = graph;
  o.status_period = std::chrono::milliseconds(0);
  o.handle_signals = false;
  o.log_level = log_level;
  auto n = node::Node::create(o);
  if (!n) std::fprintf(stderr, "test node %s on %s: %s\n", name.c_str(), graph.c_str(), n.error().message.c_str());
  return n ? std::move(*n) : nullptr;
}

}  // namespace argraph::test_support

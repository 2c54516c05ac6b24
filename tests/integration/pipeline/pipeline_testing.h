#pragma once
// Helpers of the pipeline process tests: a child process (the fake GigE camera), a bus node
// of the test that counts what a launched graph publishes, unique graph names, and the
// segment check at the end of each test.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <argraph/bus/bus.h>
#include <argraph/node/node.h>

#include <gtest/gtest.h>

#include "../../support/graph_process.h"
#include "../launch/launcher_process.h"

extern char** environ;

namespace argraph::pipeline_testing {

inline std::string source_path(const std::string& rel) {
  return std::string(ARGRAPH_SOURCE_DIR) + "/" + rel;
}

/// A graph name no other test (or earlier run) uses: what + pid.
inline std::string unique_graph(const std::string& what) {
  return "pipe_" + what + std::to_string(getpid());
}

/// A fresh temporary folder, removed by the destructor unless ARGRAPH_TEST_KEEP is set.
struct TempDir {
  std::filesystem::path path;
  explicit TempDir(const std::string& what) {
    path = std::filesystem::temp_directory_path() /
           ("argraph_pipe_" + what + "_" + std::to_string(getpid()));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    if (!std::getenv("ARGRAPH_TEST_KEEP")) std::filesystem::remove_all(path, ec);
  }
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

/// A child process with stdout+stderr into a file (or inherited), killed on destruction.
struct Child {
  pid_t pid = -1;
  Child(std::vector<std::string> args, const std::string& log_path = "") {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    if (!log_path.empty()) {
      posix_spawn_file_actions_addopen(&fa, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                       0644);
      posix_spawn_file_actions_adddup2(&fa, 1, 2);
    }
    if (posix_spawnp(&pid, argv[0], &fa, nullptr, argv.data(), environ) != 0) pid = -1;
    posix_spawn_file_actions_destroy(&fa);
  }
  ~Child() {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
    }
  }
};

/// Aravis's fake GigE Vision camera on 127.0.0.1 with serial `serial` (device id
/// "Aravis-Fake-<serial>"); waits a moment for it to answer discovery.
inline std::unique_ptr<Child> start_fake_camera(const std::string& serial) {
  auto c = std::make_unique<Child>(
      std::vector<std::string>{"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", serial});
  std::this_thread::sleep_for(std::chrono::seconds(1));
  return c;
}

/// A bus node of the test process in `graph` (no status, no signal handlers).
inline std::unique_ptr<node::Node> make_node(const std::string& graph, const std::string& name) {
  return test_support::make_test_node(graph, name);
}

/// Topics of `graph` still on /dev/shm.
inline std::vector<std::string> segments_of(const std::string& graph) {
  std::vector<std::string> names;
  if (auto topics = bus::list_topics(bus::Graph{graph})) {
    for (const auto& t : *topics) names.push_back(t.topic);
  }
  return names;
}

/// Waits until no segment of `graph` is left (cleaning dead ones meanwhile); the leftovers.
inline std::vector<std::string> leftover_segments(const std::string& graph, double timeout_s = 10) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(std::int64_t(timeout_s * 1000));
  for (;;) {
    auto left = segments_of(graph);
    if (left.empty() || std::chrono::steady_clock::now() > deadline) return left;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

inline std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += x + " ";
  return s;
}

/// The end of a graph run: no node exited with an error, and SIGTERM stops `argraph launch`
/// with exit code 0.
inline void expect_clean_stop(launch::testing::LauncherProcess& l) {
  EXPECT_TRUE(l.matching("exited with code [1-9]").empty()) << l.output();
  kill(l.pid(), SIGTERM);
  const auto code = l.wait_exit(60);
  ASSERT_TRUE(code.has_value()) << l.output();
  EXPECT_EQ(*code, 0) << l.output();
}

/// Once the test's own nodes have closed: nothing of `graph` is left in /dev/shm.
inline void expect_no_segments_left(const std::string& graph) {
  (void)bus::clean_dead_segments(bus::Graph{graph});
  EXPECT_TRUE(leftover_segments(graph).empty()) << join(segments_of(graph));
}

inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Sets ARGRAPH_GRAPH for the launcher children (launch files read $(env ARGRAPH_GRAPH ...)).
struct GraphEnv {
  explicit GraphEnv(const std::string& graph) { setenv("ARGRAPH_GRAPH", graph.c_str(), 1); }
  ~GraphEnv() { unsetenv("ARGRAPH_GRAPH"); }
};

}  // namespace argraph::pipeline_testing

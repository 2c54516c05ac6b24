#pragma once
// Test helper: runs `argraph launch ...` as a child with stdout and stderr on one pipe and
// reads its output line by line with deadlines (no threads).
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <optional>
#include <regex>
#include <string>
#include <vector>

#include <argraph/core/time.h>

namespace argraph::launch::testing {

inline std::string bin(const std::string& name) {
  return std::string(ARGRAPH_BIN_DIR) + "/" + name;
}
inline std::string graphs_dir() {
  return std::string(ARGRAPH_SOURCE_DIR) + "/tests/integration/launch/graphs";
}

/// True while `pid` exists and is not a zombie.
inline bool process_alive(pid_t pid) {
  if (kill(pid, 0) != 0) return false;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string all((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  auto close = all.rfind(')');
  if (close == std::string::npos || close + 2 >= all.size()) return false;
  char state = all[close + 2];
  return state != 'Z' && state != 'X';
}

/// Waits until `pid` is gone; true if it went within timeout_s.
inline bool wait_gone(pid_t pid, double timeout_s) {
  const std::int64_t deadline = steady_now_ns() + std::int64_t(timeout_s * 1e9);
  while (steady_now_ns() < deadline) {
    if (!process_alive(pid)) return true;
    usleep(20000);
  }
  return !process_alive(pid);
}

struct Line {
  std::string text;
  std::int64_t t_ns;  // steady time it was read
};

class LauncherProcess {
 public:
  explicit LauncherProcess(std::vector<std::string> args) {
    args.insert(args.begin(), {bin("argraph"), "launch"});
    int p[2];
    if (pipe2(p, O_CLOEXEC) != 0) std::abort();
    pid_ = fork();
    if (pid_ == 0) {
      dup2(p[1], 1);
      dup2(p[1], 2);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(p[1]);
    fd_ = p[0];
  }
  ~LauncherProcess() {
    if (!status_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (fd_ >= 0) close(fd_);
  }

  pid_t pid() const { return pid_; }
  const std::vector<Line>& lines() const { return lines_; }
  std::string output() const {
    std::string s;
    for (const auto& l : lines_) s += l.text + "\n";
    return s;
  }

  /// Reads until a line matching `re` has been seen (counting from line `from`); returns it.
  std::optional<Line> wait_for(const std::string& re, double timeout_s, std::size_t from = 0) {
    std::regex r(re);
    const std::int64_t deadline = steady_now_ns() + std::int64_t(timeout_s * 1e9);
    std::size_t checked = from;
    for (;;) {
      for (; checked < lines_.size(); ++checked) {
        if (std::regex_search(lines_[checked].text, r)) return lines_[checked];
      }
      if (!read_some(deadline)) return std::nullopt;
    }
  }

  /// Lines matching `re` so far.
  std::vector<Line> matching(const std::string& re) const {
    std::regex r(re);
    std::vector<Line> out;
    for (const auto& l : lines_) {
      if (std::regex_search(l.text, r)) out.push_back(l);
    }
    return out;
  }

  /// Waits for the launcher to exit (reading its output meanwhile); its exit code, or
  /// nullopt on timeout. -signal when killed.
  std::optional<int> wait_exit(double timeout_s) {
    const std::int64_t deadline = steady_now_ns() + std::int64_t(timeout_s * 1e9);
    while (fd_ >= 0 && read_some(deadline)) {
    }
    while (!status_ && steady_now_ns() < deadline) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        status_ = WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
        break;
      }
      usleep(10000);
    }
    return status_;
  }

  /// The pid printed by a probe node "[NAME] probe X started pid=P".
  std::optional<pid_t> node_pid(const std::string& name, double timeout_s) {
    auto l = wait_for("^\\[" + name + "\\] probe . started pid=([0-9]+)", timeout_s);
    if (!l) return std::nullopt;
    std::smatch m;
    std::regex_search(l->text, m, std::regex("pid=([0-9]+)"));
    return static_cast<pid_t>(std::stol(m[1]));
  }

 private:
  /// Reads available output until the deadline; false at EOF or when the deadline passed.
  bool read_some(std::int64_t deadline) {
    if (fd_ < 0) return false;
    std::int64_t left = (deadline - steady_now_ns()) / 1000000;
    if (left <= 0) return false;
    pollfd pfd{fd_, POLLIN, 0};
    int r = poll(&pfd, 1, static_cast<int>(left));
    if (r <= 0) return r < 0 && errno == EINTR;
    char buf[4096];
    ssize_t n = read(fd_, buf, sizeof buf);
    if (n <= 0) {
      if (!partial_.empty()) lines_.push_back({partial_, steady_now_ns()});
      partial_.clear();
      close(fd_);
      fd_ = -1;
      return false;
    }
    partial_.append(buf, static_cast<std::size_t>(n));
    std::size_t nl;
    while ((nl = partial_.find('\n')) != std::string::npos) {
      lines_.push_back({partial_.substr(0, nl), steady_now_ns()});
      partial_.erase(0, nl + 1);
    }
    return true;
  }

  pid_t pid_ = -1;
  int fd_ = -1;
  std::string partial_;
  std::vector<Line> lines_;
  std::optional<int> status_;
};

}  // namespace argraph::launch::testing

// Process supervision: spawn, prefix output, respawn, ordered stop, guardian.
#include "argraph/launch/supervisor.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <set>
#include <sstream>

#include <argraph/core/time.h>

#ifdef ARGRAPH_LAUNCH_HAVE_BUS
#include <argraph/bus/bus.h>
#endif

extern char** environ;

namespace argraph::launch {

bool SupervisorOptions::IsValid(std::string* error) const {
  if (!(grace_s > 0) || !std::isfinite(grace_s)) {
    if (error) *error = "grace_s must be a positive number of seconds";
    return false;
  }
  if (out_fd < 0 || err_fd < 0) {
    if (error) *error = "out_fd and err_fd must be open file descriptors";
    return false;
  }
  return true;
}

std::vector<std::string> clean_graph_segments(const std::string& graph) {
#ifdef ARGRAPH_LAUNCH_HAVE_BUS
  auto removed = bus::clean_dead_segments(bus::Graph{graph});
  if (removed) return *removed;
#else
  (void)graph;
#endif
  return {};
}

namespace {

void write_all(int fd, const std::string& s) {
  const char* p = s.data();
  std::size_t n = s.size();
  while (n > 0) {
    ssize_t w = write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return;  // the reader went away: drop the output
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

std::string describe_status(int status) {
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    return "was killed by signal " + std::to_string(WTERMSIG(status)) + " (" +
           strsignal(WTERMSIG(status)) + ")";
  }
  return "ended (status " + std::to_string(status) + ")";
}

/// The guardian: waits for the launcher's pipe to close; if it closes without "D", stops
/// every process group it was told about and cleans the graph's segments. Never returns.
[[noreturn]] void guardian_main(int fd, const std::string& graph, double grace_s, bool clean) {
  setpgid(0, 0);
  signal(SIGINT, SIG_IGN);
  signal(SIGHUP, SIG_IGN);
  signal(SIGPIPE, SIG_IGN);
  signal(SIGTERM, SIG_DFL);
  sigset_t none;
  sigemptyset(&none);
  sigprocmask(SIG_SETMASK, &none, nullptr);
  std::set<pid_t> groups;
  bool done = false;
  std::string buf;
  char chunk[512];
  for (;;) {
    ssize_t n = read(fd, chunk, sizeof chunk);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    buf.append(chunk, static_cast<std::size_t>(n));
    std::size_t nl;
    while ((nl = buf.find('\n')) != std::string::npos) {
      std::string line = buf.substr(0, nl);
      buf.erase(0, nl + 1);
      if (line == "D") done = true;
      if (line.size() > 2 && (line[0] == 'S' || line[0] == 'E')) {
        pid_t g = static_cast<pid_t>(std::atol(line.c_str() + 2));
        if (line[0] == 'S')
          groups.insert(g);
        else
          groups.erase(g);
      }
    }
  }
  if (!done) {
    for (pid_t g : groups) killpg(g, SIGTERM);
    const std::int64_t deadline = steady_now_ns() + std::int64_t(grace_s * 1e9);
    while (!groups.empty() && steady_now_ns() < deadline) {
      for (auto it = groups.begin(); it != groups.end();) {
        it = (killpg(*it, 0) != 0 && errno == ESRCH) ? groups.erase(it) : std::next(it);
      }
      usleep(20000);
    }
    for (pid_t g : groups) killpg(g, SIGKILL);
    if (clean) {
      usleep(50000);
      clean_graph_segments(graph);
    }
  }
  _exit(0);
}

struct Stream {
  int fd = -1;
  int out_fd = -1;
  std::string prefix;
  std::string partial;
};

struct Proc {
  const NodeSpec* spec = nullptr;
  NodeReport report;
  pid_t pid = 0;                // running process (also its process group), 0 when none
  std::int64_t restart_at = 0;  // steady ns of a pending restart, 0 when none
  double next_backoff_s = 0;
  std::int64_t started_at = 0;  // steady ns of the last start
};

class Supervisor {
 public:
  Supervisor(const LaunchGraph& graph, const SupervisorOptions& options)
      : graph_(graph), options_(options) {}

  LaunchResult<Summary> run() {
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGCHLD);
    sigaddset(&mask, SIGHUP);
    sigset_t old_mask;
    if (sigprocmask(SIG_BLOCK, &mask, &old_mask) != 0) {
      return fail(Error::kSystem, std::string("sigprocmask: ") + std::strerror(errno));
    }
    auto old_pipe = signal(SIGPIPE, SIG_IGN);
    sfd_ = signalfd(-1, &mask, SFD_CLOEXEC | SFD_NONBLOCK);
    if (sfd_ < 0) {
      sigprocmask(SIG_SETMASK, &old_mask, nullptr);
      return fail(Error::kSystem, std::string("signalfd: ") + std::strerror(errno));
    }
    if (options_.guardian) start_guardian();
    procs_.resize(graph_.nodes.size());
    for (std::size_t i = 0; i < graph_.nodes.size(); ++i) {
      procs_[i].spec = &graph_.nodes[i];
      procs_[i].report.name = graph_.nodes[i].full_name();
      procs_[i].next_backoff_s = graph_.nodes[i].respawn.backoff_s;
    }
    log("starting graph '" + graph_.graph + "' (" + std::to_string(procs_.size()) + " nodes)");
    for (auto& p : procs_) {
      if (stopping_) break;
      spawn(p);
      drain_signals();  // a node may die at once; a signal may arrive
    }
    loop();
    drain_streams(steady_now_ns() + 500000000LL);
    if (guardian_fd_ >= 0) {
      write_all(guardian_fd_, "D\n");
      close(guardian_fd_);
      guardian_fd_ = -1;
    }
    if (guardian_pid_ > 0) {
      int st = 0;
      while (waitpid(guardian_pid_, &st, 0) < 0 && errno == EINTR) {
      }
    }
    close(sfd_);
    if (options_.clean_segments) {
      for (const auto& t : clean_graph_segments(graph_.graph)) log("removed dead segment " + t);
    }
    signal(SIGPIPE, old_pipe);
    sigprocmask(SIG_SETMASK, &old_mask, nullptr);
    for (auto& p : procs_) summary_.nodes.push_back(p.report);
    if (summary_.reason.empty()) summary_.reason = "every node ended";
    log("graph '" + graph_.graph + "' stopped: " + summary_.reason +
        (summary_.ok ? "" : " (failed)"));
    return summary_;
  }

 private:
  const LaunchGraph& graph_;
  const SupervisorOptions& options_;
  std::vector<Proc> procs_;
  std::vector<Stream> streams_;
  Summary summary_;
  int sfd_ = -1;
  int guardian_fd_ = -1;
  pid_t guardian_pid_ = 0;
  bool stopping_ = false;
  std::vector<std::size_t> stop_order_;
  std::size_t stop_next_ = 0;
  long current_stop_ = -1;
  std::int64_t stop_deadline_ = 0;
  bool stop_killed_ = false;

  void log(const std::string& msg) { write_all(options_.err_fd, "[launch] " + msg + "\n"); }

  void tell_guardian(char what, pid_t pgid) {
    if (guardian_fd_ < 0) return;
    write_all(guardian_fd_, std::string(1, what) + " " + std::to_string(pgid) + "\n");
  }

  void start_guardian() {
    int p[2];
    if (pipe2(p, O_CLOEXEC) != 0) {
      log(std::string("no guardian (pipe: ") + std::strerror(errno) + ")");
      return;
    }
    pid_t g = fork();
    if (g < 0) {
      log(std::string("no guardian (fork: ") + std::strerror(errno) + ")");
      close(p[0]);
      close(p[1]);
      return;
    }
    if (g == 0) {
      close(p[1]);
      close(sfd_);
      guardian_main(p[0], graph_.graph, options_.grace_s, options_.clean_segments);
    }
    close(p[0]);
    guardian_fd_ = p[1];
    guardian_pid_ = g;
  }

  void spawn(Proc& p) {
    const NodeSpec& n = *p.spec;
    const std::string name = n.full_name();
    p.report.starts += 1;  // counts failed starts too, so respawn limits hold
    // Everything the child needs is built before fork().
    std::vector<std::string> args = n.argv();
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    auto extra = node_environment(graph_, n);
    std::vector<std::string> env_strings;
    for (char** e = environ; e && *e; ++e) {
      std::string s = *e;
      std::string key = s.substr(0, s.find('='));
      bool overridden =
          std::any_of(extra.begin(), extra.end(), [&](const auto& kv) { return kv.first == key; });
      if (!overridden) env_strings.push_back(std::move(s));
    }
    for (const auto& [k, v] : extra) {
      // A later entry of the same name wins.
      env_strings.erase(
          std::remove_if(env_strings.begin(), env_strings.end(),
                         [&](const std::string& s) { return s.rfind(k + "=", 0) == 0; }),
          env_strings.end());
      env_strings.push_back(k + "=" + v);
    }
    std::vector<char*> envp;
    for (auto& s : env_strings) envp.push_back(s.data());
    envp.push_back(nullptr);

    int out[2] = {-1, -1}, err[2] = {-1, -1}, ex[2] = {-1, -1};
    if (pipe2(out, O_CLOEXEC) != 0 || pipe2(err, O_CLOEXEC) != 0 || pipe2(ex, O_CLOEXEC) != 0) {
      log("cannot start node '" + name + "': pipe: " + std::strerror(errno));
      for (int fd : {out[0], out[1], err[0], err[1], ex[0], ex[1]}) {
        if (fd >= 0) close(fd);
      }
      node_ended(p, -1, false);
      return;
    }
    const pid_t launcher = getpid();
    pid_t pid = fork();
    if (pid < 0) {
      log("cannot start node '" + name + "': fork: " + std::strerror(errno));
      for (int fd : {out[0], out[1], err[0], err[1], ex[0], ex[1]}) close(fd);
      node_ended(p, -1, false);
      return;
    }
    if (pid == 0) {
      setpgid(0, 0);
      prctl(PR_SET_PDEATHSIG, SIGTERM);
      if (getppid() != launcher) _exit(126);
      int devnull = open("/dev/null", O_RDONLY);
      if (devnull >= 0) dup2(devnull, 0);
      dup2(out[1], 1);
      dup2(err[1], 2);
      for (int s : {SIGINT, SIGTERM, SIGCHLD, SIGHUP, SIGPIPE}) signal(s, SIG_DFL);
      sigset_t none;
      sigemptyset(&none);
      sigprocmask(SIG_SETMASK, &none, nullptr);
      execve(n.exec_path.c_str(), argv.data(), envp.data());
      int e = errno;
      ssize_t ignored = write(ex[1], &e, sizeof e);
      (void)ignored;
      _exit(127);
    }
    setpgid(pid, pid);  // also from the parent, so killpg works at once
    close(out[1]);
    close(err[1]);
    close(ex[1]);
    tell_guardian('S', pid);
    p.pid = pid;
    p.started_at = steady_now_ns();
    int exec_errno = 0;
    ssize_t got;
    while ((got = read(ex[0], &exec_errno, sizeof exec_errno)) < 0 && errno == EINTR) {
    }
    close(ex[0]);
    if (got == sizeof exec_errno) {
      log("cannot start node '" + name + "': exec " + n.exec_path + ": " +
          std::strerror(exec_errno));
    } else {
      log("started node '" + name + "' (pid " + std::to_string(pid) + ")");
    }
    for (auto [fd, to] : {std::pair{out[0], options_.out_fd}, std::pair{err[0], options_.err_fd}}) {
      fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
      streams_.push_back(Stream{fd, to, "[" + name + "] ", {}});
    }
  }

  void drain_signals() {
    signalfd_siginfo si;
    for (;;) {
      ssize_t n = read(sfd_, &si, sizeof si);
      if (n != sizeof si) break;
      if (si.ssi_signo == SIGCHLD) {
        reap();
      } else {
        on_stop_signal(static_cast<int>(si.ssi_signo));
      }
    }
    reap();  // SIGCHLDs coalesce: always look
  }

  void on_stop_signal(int sig) {
    summary_.stopped_by_signal = true;
    if (!stopping_) {
      log(std::string("received ") + strsignal(sig) + "; stopping the graph");
      begin_stop(std::string("stopped by ") + strsignal(sig));
      return;
    }
    log(std::string("received ") + strsignal(sig) + " again; killing every node");
    for (auto& p : procs_) {
      if (p.pid > 0) {
        killpg(p.pid, SIGKILL);
        p.report.killed = true;
      }
    }
  }

  void reap() {
    int status = 0;
    pid_t w;
    while ((w = waitpid(-1, &status, WNOHANG)) > 0) {
      if (w == guardian_pid_) {
        guardian_pid_ = 0;
        if (guardian_fd_ >= 0) close(guardian_fd_);
        guardian_fd_ = -1;
        continue;
      }
      for (auto& p : procs_) {
        if (p.pid != w) continue;
        killpg(w, SIGKILL);  // whatever the node left behind in its group
        tell_guardian('E', w);
        p.pid = 0;
        p.report.last_exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        p.report.last_signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
        node_ended(p, status, true);
        break;
      }
    }
  }

  void node_ended(Proc& p, int status, bool have_status) {
    const std::string name = p.spec->full_name();
    const std::string how = have_status ? describe_status(status) : "could not be started";
    const bool clean = have_status && WIFEXITED(status) && WEXITSTATUS(status) == 0;
    if (stopping_) {
      log("node '" + name + "' " + how);
      return;
    }
    const RespawnPolicy& r = p.spec->respawn;
    // A run that lasted longer than the longest back-off was healthy: start over.
    if (p.started_at > 0 && steady_now_ns() - p.started_at >= std::int64_t(r.backoff_max_s * 1e9)) {
      p.next_backoff_s = r.backoff_s;
    }
    const int restarts = std::max(0, p.report.starts - 1);
    if (r.enabled && (r.max_tries == 0 || restarts < r.max_tries)) {
      double delay = p.next_backoff_s;
      p.next_backoff_s = std::min(p.next_backoff_s * r.backoff_factor, r.backoff_max_s);
      std::ostringstream m;
      m << "node '" << name << "' " << how << "; restart " << restarts + 1;
      if (r.max_tries > 0) m << "/" << r.max_tries;
      m << " in " << delay << " s";
      log(m.str());
      p.restart_at = steady_now_ns() + static_cast<std::int64_t>(delay * 1e9);
      return;
    }
    if (!clean) {
      p.report.failed = true;
      summary_.ok = false;
    }
    log("node '" + name + "' " + how +
        (r.enabled ? " (after " + std::to_string(restarts) + " restarts; giving up)" : ""));
    if (p.spec->required) {
      begin_stop("required node '" + name + "' " + how);
    }
  }

  void begin_stop(const std::string& reason) {
    if (stopping_) return;
    stopping_ = true;
    summary_.reason = reason;
    for (auto& p : procs_) p.restart_at = 0;
    for (std::size_t i = procs_.size(); i-- > 0;) stop_order_.push_back(i);
  }

  /// Advances the ordered stop; returns the next deadline (0 when none).
  std::int64_t advance_stop(std::int64_t now) {
    for (;;) {
      if (current_stop_ >= 0) {
        Proc& p = procs_[static_cast<std::size_t>(current_stop_)];
        if (p.pid == 0) {
          current_stop_ = -1;
        } else if (now < stop_deadline_) {
          return stop_deadline_;
        } else if (!stop_killed_) {
          log("node '" + p.spec->full_name() + "' did not stop within " +
              std::to_string(options_.grace_s) + " s; sending SIGKILL");
          killpg(p.pid, SIGKILL);
          p.report.killed = true;
          summary_.ok = false;
          stop_killed_ = true;
          stop_deadline_ = now + 5000000000LL;
          return stop_deadline_;
        } else {
          current_stop_ = -1;  // not reaped 5 s after SIGKILL: move on
        }
      }
      while (stop_next_ < stop_order_.size() && procs_[stop_order_[stop_next_]].pid == 0) {
        ++stop_next_;
      }
      if (stop_next_ >= stop_order_.size()) return 0;
      std::size_t i = stop_order_[stop_next_++];
      log("stopping node '" + procs_[i].spec->full_name() + "'");
      killpg(procs_[i].pid, SIGTERM);
      current_stop_ = static_cast<long>(i);
      stop_deadline_ = now + static_cast<std::int64_t>(options_.grace_s * 1e9);
      stop_killed_ = false;
    }
  }

  void emit(Stream& s, bool flush) {
    std::size_t start = 0, nl;
    std::string out;
    while ((nl = s.partial.find('\n', start)) != std::string::npos) {
      out += s.prefix;
      out.append(s.partial, start, nl - start + 1);
      start = nl + 1;
    }
    s.partial.erase(0, start);
    if ((flush && !s.partial.empty()) || s.partial.size() > 65536) {
      out += s.prefix + s.partial + "\n";
      s.partial.clear();
    }
    if (!out.empty()) write_all(s.out_fd, out);
  }

  /// Reads what is available; closes streams at EOF.
  void read_streams(const std::vector<pollfd>& fds, std::size_t first) {
    for (std::size_t k = first; k < fds.size(); ++k) {
      if (!(fds[k].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      Stream& s = streams_[k - first];
      char buf[8192];
      for (;;) {
        ssize_t n = read(s.fd, buf, sizeof buf);
        if (n > 0) {
          s.partial.append(buf, static_cast<std::size_t>(n));
          if (n < static_cast<ssize_t>(sizeof buf)) break;
          continue;
        }
        if (n < 0 && errno == EINTR) continue;
        if (n < 0 && errno == EAGAIN) break;
        emit(s, true);
        close(s.fd);
        s.fd = -1;
        break;
      }
      if (s.fd >= 0) emit(s, false);
    }
    streams_.erase(
        std::remove_if(streams_.begin(), streams_.end(), [](const Stream& s) { return s.fd < 0; }),
        streams_.end());
  }

  bool finished() const {
    return std::all_of(procs_.begin(), procs_.end(),
                       [](const Proc& p) { return p.pid == 0 && p.restart_at == 0; });
  }

  void loop() {
    for (;;) {
      std::int64_t now = steady_now_ns();
      std::int64_t wake = now + 1000000000LL;
      if (!stopping_) {
        for (auto& p : procs_) {
          if (p.restart_at == 0) continue;
          if (p.restart_at <= now) {
            p.restart_at = 0;
            spawn(p);
          } else {
            wake = std::min(wake, p.restart_at);
          }
        }
      }
      if (stopping_) {
        std::int64_t d = advance_stop(now);
        if (d > 0) wake = std::min(wake, d);
      }
      if (finished()) return;
      std::vector<pollfd> fds;
      fds.push_back(pollfd{sfd_, POLLIN, 0});
      for (const auto& s : streams_) fds.push_back(pollfd{s.fd, POLLIN, 0});
      int timeout_ms = static_cast<int>(std::max<std::int64_t>(0, (wake - now) / 1000000 + 1));
      int r = poll(fds.data(), fds.size(), timeout_ms);
      if (r < 0) {
        if (errno == EINTR) continue;
        log(std::string("poll: ") + std::strerror(errno));
        return;
      }
      read_streams(fds, 1);
      if (fds[0].revents & POLLIN) drain_signals();
    }
  }

  void drain_streams(std::int64_t deadline) {
    while (!streams_.empty()) {
      std::int64_t left = (deadline - steady_now_ns()) / 1000000;
      if (left <= 0) break;
      std::vector<pollfd> fds;
      for (const auto& s : streams_) fds.push_back(pollfd{s.fd, POLLIN, 0});
      if (poll(fds.data(), fds.size(), static_cast<int>(left)) <= 0) break;
      read_streams(fds, 0);
    }
    for (auto& s : streams_) {
      emit(s, true);
      close(s.fd);
    }
    streams_.clear();
  }
};

}  // namespace

LaunchResult<Summary> run_graph(const LaunchGraph& graph, const SupervisorOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidArgument, "supervisor options: " + why);
  Supervisor s(graph, options);
  return s.run();
}

}  // namespace argraph::launch

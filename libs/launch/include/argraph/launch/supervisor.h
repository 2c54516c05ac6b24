#pragma once
// Process supervision of a resolved LaunchGraph: start every node as its own process,
// prefix its output lines with "[name] ", restart it per its RespawnPolicy, stop the graph
// when a required node ends, and stop every node (SIGTERM, then SIGKILL after a grace
// period) on SIGINT/SIGTERM.
//
// Processes: each node runs in a process group of its own (so a terminal's Ctrl-C reaches
// only the launcher, which then stops the nodes in reverse start order, and signals reach a
// node's own children too), with PR_SET_PDEATHSIG(SIGTERM) so it is told when the launcher
// dies. A guardian process, forked first, learns every node's process group through a pipe;
// if the launcher dies without saying goodbye (SIGKILL) the guardian stops the groups
// (SIGTERM, SIGKILL after the grace period) and removes the graph's dead bus segments, so
// no orphan survives the launcher.
//
// Thread-safety: run_graph() must be called from the main thread of a single-threaded
// process: it blocks SIGINT, SIGTERM and SIGCHLD, forks and reaps children (waitpid(-1)).
// Errors: Result<Summary, Error>; a node that fails is not an error of run_graph() but is
// reported in the Summary.

#include <functional>
#include <string>
#include <vector>

#include <argraph/launch/launch_file.h>

namespace argraph::launch {

struct SupervisorOptions {
  /// Time a node has between SIGTERM and SIGKILL when the graph stops, seconds (> 0).
  double grace_s = 5.0;
  /// Fork the guardian that cleans up if the launcher is SIGKILLed.
  bool guardian = true;
  /// Remove the graph's dead bus segments after the graph stopped (when the bus library is
  /// linked; otherwise a no-op).
  bool clean_segments = true;
  /// Where the nodes' stdout lines go, prefixed (file descriptor; not closed).
  int out_fd = 1;
  /// Where the nodes' stderr lines and the launcher's own messages go.
  int err_fd = 2;
  /// Checks the options; on failure writes the reason to *error.
  bool IsValid(std::string* error) const;
};

/// How one node fared.
struct NodeReport {
  std::string name;
  int starts = 0;           // times its process was started (1 + restarts)
  int last_exit_code = -1;  // exit code of its last run; -1 when killed by a signal
  int last_signal = 0;      // signal that ended its last run, 0 when it exited
  bool failed = false;      // ended on its own with a non-zero code or a signal
  bool killed = false;      // needed SIGKILL after the grace period
};

/// How the graph ended.
struct Summary {
  bool ok = true;                  // every node ended cleanly (or was stopped on request)
  bool stopped_by_signal = false;  // SIGINT/SIGTERM reached the launcher
  std::string reason;              // why the graph stopped, for the log
  std::vector<NodeReport> nodes;
  /// 0 when ok, 1 otherwise.
  int exit_code() const { return ok ? 0 : 1; }
};

/// Starts and supervises the graph until every node has ended or the graph was stopped.
/// Fails (kSystem) only when the supervisor itself cannot work (signalfd, pipe, fork).
LaunchResult<Summary> run_graph(const LaunchGraph& graph, const SupervisorOptions& options = {});

/// Removes the graph's dead bus segments; returns what it removed, one topic per entry
/// (empty when the bus library is not linked).
std::vector<std::string> clean_graph_segments(const std::string& graph);

}  // namespace argraph::launch

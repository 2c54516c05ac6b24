#pragma once
// argraph::launch — the launch-file model: a graph of nodes, each its own process.
//
// load_launch_file() reads a launch/*.yaml file (format: launch/README.md), expands its
// includes, resolves substitutions ($(arg NAME), $(env NAME [DEFAULT]), $(dirname)), finds
// each node's executable and checks its parameters against the schema the executable prints
// with --params-schema. Nothing is started. Every problem found is reported, not just the
// first, each as a Diagnostic "FILE:LINE:COL: message" saying what was expected.
//
// Thread-safety: the functions are reentrant; LaunchGraph and NodeSpec are plain values.
// Errors: Result<T, Error>; load failures carry every diagnostic (one per line) in the
// message and, if asked, as a list.

#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <argraph/core/expected.h>
#include <argraph/launch/schema.h>

namespace argraph::launch {

/// A place in a launch file; line and column are 1-based (0 = unknown).
struct SourceLocation {
  std::string file;
  int line = 0;
  int column = 0;
  /// "FILE:LINE:COL" (or "FILE" when the line is unknown).
  std::string to_string() const;
};

/// One problem found in a launch file.
struct Diagnostic {
  SourceLocation where;
  std::string message;
  /// "FILE:LINE:COL: message".
  std::string to_string() const;
};

/// Restart policy of a node. A node restarts after any exit (not when the graph is stopping)
/// until it has been restarted max_tries times; the wait before restart k (1-based) is
/// min(backoff_s * backoff_factor^(k-1), backoff_max_s) seconds; a run that lasted at least
/// backoff_max_s resets the wait to backoff_s (the restart count keeps growing).
struct RespawnPolicy {
  bool enabled = false;
  /// Restarts allowed; 0 = no limit.
  int max_tries = 0;
  /// Wait before the first restart, seconds (> 0).
  double backoff_s = 1.0;
  /// Upper bound of the wait, seconds (>= backoff_s).
  double backoff_max_s = 30.0;
  /// Growth of the wait per restart (>= 1).
  double backoff_factor = 2.0;
};

/// The QoS a node asks for on a topic it owns (creates/publishes). Unset fields keep the
/// bus defaults. Passed to the node in the environment variable ARGRAPH_QOS (see
/// qos_env_value()).
struct TopicQos {
  std::string topic;
  std::optional<std::string> reliability;  // "best_effort" or "reliable"
  std::optional<long long> history;        // messages kept for late joiners (>= 0)
  std::optional<long long> slots;          // ring slots (>= 1)
  std::optional<long long> slot_bytes;     // largest message, bytes (>= 1)
};

/// One parameter as it is passed to the node: `--param name=value`, lists as "[a,b,c]".
struct ParamSetting {
  std::string name;
  ParamType type = ParamType::kString;
  std::string value;
  SourceLocation where;
};

/// A fully resolved node: everything needed to start its process.
struct NodeSpec {
  std::string name;       // unique within the graph (with ns)
  std::string ns;         // "" or "/a/b"
  std::string exec;       // as written, after substitution
  std::string exec_path;  // the executable found for it
  std::vector<ParamSetting> params;
  std::vector<std::pair<std::string, std::string>> remaps;  // from, to
  std::vector<std::pair<std::string, std::string>> env;     // NAME, value
  std::vector<TopicQos> qos;
  RespawnPolicy respawn;
  bool required = false;
  SourceLocation where;

  /// ns + "/" + name, or name when ns is empty.
  std::string full_name() const;
  /// argv of the process: exec_path --name N [--ns NS] --param k=v... --remap a:=b...
  std::vector<std::string> argv() const;
};

/// A resolved launch file with its includes expanded, nodes in start order.
struct LaunchGraph {
  std::string graph;  // bus graph name (ARGRAPH_GRAPH of every node)
  std::string file;   // the top-level file
  std::vector<std::pair<std::string, std::string>> args;  // resolved top-level arguments
  std::vector<NodeSpec> nodes;
};

/// Environment entries (NAME, value) a node gets on top of the launcher's environment:
/// its env: entries, then ARGRAPH_GRAPH, ARGRAPH_NODE (full name) and ARGRAPH_QOS (when the
/// node declares qos), which win.
std::vector<std::pair<std::string, std::string>> node_environment(const LaunchGraph& graph,
                                                                  const NodeSpec& node);

/// ARGRAPH_QOS value: "TOPIC:key=value,key=value;TOPIC:..." with keys reliability, history,
/// slots, slot_bytes; empty when there is nothing to say.
std::string qos_env_value(const std::vector<TopicQos>& qos);

/// The resolved graph as text for --dry-run: per node its command line and environment.
std::string describe(const LaunchGraph& graph);

enum class Error {
  kInvalidArgument,  // bad options or command-line arguments
  kInvalidFile,      // the launch file (or an include) has errors: see the diagnostics
  kNotFound,         // file or executable not found
  kSchema,           // an executable did not print a valid parameter schema
  kSystem,           // fork/exec/pipe failed (message has errno text)
};

template <class T>
using LaunchResult = Result<T, Error>;

/// Finds an executable for `exec`: a name with a '/' is a path (relative to the working
/// directory); otherwise each of `search_dirs` is tried in order. Fails with kNotFound.
LaunchResult<std::string> find_executable(const std::string& exec,
                                          const std::vector<std::string>& search_dirs);

/// The default search path: the folder of the running executable (build/bin for argraph),
/// then each entry of PATH.
std::vector<std::string> default_search_dirs();

struct LoadOptions {
  /// Where executables named without a '/' are looked for (see find_executable).
  std::vector<std::string> search_dirs = default_search_dirs();
  /// Maps exec (after substitution) to an executable path. Empty: find_executable with
  /// search_dirs. Tests inject fakes here.
  std::function<LaunchResult<std::string>(const std::string& exec)> resolve_exec;
  /// Gives the parameter schema of an executable path; called once per path. Empty: run
  /// `PATH --params-schema` (probe_schema) with schema_timeout_s.
  std::function<LaunchResult<NodeSchema>(const std::string& exec_path)> schema_provider;
  /// Time an executable has to print its schema, seconds.
  double schema_timeout_s = 10.0;
  /// Deepest include nesting accepted (guards against runaway includes).
  int max_include_depth = 16;
  /// Checks the options; on failure writes the reason to *error.
  bool IsValid(std::string* error) const;
};

/// Parses "name:=value" (a command-line argument assignment).
LaunchResult<std::pair<std::string, std::string>> parse_arg_assignment(std::string_view text);

/// Loads, expands and validates a launch file. `args` are the top-level arguments given on
/// the command line. On failure returns kInvalidFile (or kNotFound for a missing top-level
/// file) with every diagnostic in the message, one per line, and appends them to
/// *diagnostics when it is not null.
LaunchResult<LaunchGraph> load_launch_file(
    const std::string& path, const std::vector<std::pair<std::string, std::string>>& args,
    const LoadOptions& options = {}, std::vector<Diagnostic>* diagnostics = nullptr);

}  // namespace argraph::launch

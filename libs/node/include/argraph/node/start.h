#pragma once
// start_node(): the usual first lines of a node's main().
//
// Declares the runtime parameters every node has (use_sim_time: bool, log_level: string),
// parses the command line (command_line.h), and
//   --help           prints help_text() to stdout            -> exit_code 0, no node
//   --params-schema  prints Params::schema_json() to stdout  -> exit_code 0, no node
//   bad arguments    prints the error to stderr              -> exit_code 2, no node
//   bad ARGRAPH_QOS  prints the error to stderr              -> exit_code 2, no node
//   bus failure      prints the error to stderr              -> exit_code 1, no node
// otherwise builds the Node (graph from ARGRAPH_GRAPH, lockstep from ARGRAPH_LOCKSTEP=1,
// sim time from the parameter or ARGRAPH_USE_SIM_TIME=1, log level from the parameter or
// ARGRAPH_LOG_LEVEL).
//
// Nodes with their own flags set StartOptions::allow_extra_args and read Started::rest;
// nodes that must decide before building the runtime (offline modes) call
// parse_command_line() themselves.

#include <memory>
#include <string>
#include <vector>

#include <argraph/node/command_line.h>
#include <argraph/node/node.h>

namespace argraph::node {

struct StartOptions {
  /// Leave unknown arguments in Started::rest instead of failing with exit code 2.
  bool allow_extra_args = false;
  /// Base options (name, ns, graph, remaps, lockstep and sim time are filled in).
  NodeOptions node;
};

struct Started {
  std::unique_ptr<Node> node;  // null when main() should return exit_code
  int exit_code = 0;
  std::vector<std::string> rest;  // arguments the runtime did not consume
};

/// Adds use_sim_time and log_level to `params` (if not declared yet).
void declare_runtime_params(Params& params);

Started start_node(int argc, const char* const* argv, std::string default_name, Params params,
                   std::string_view summary = {}, StartOptions options = {});

}  // namespace argraph::node

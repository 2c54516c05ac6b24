#pragma once
// The command line every node executable understands:
//   --name NAME             node name (default: the node's own)
//   --ns NAMESPACE          namespace (default "/")
//   --param name=value      set a declared parameter (repeatable; syntax in params.h)
//   --remap from:=to        rename a topic (repeatable; rules in names.h)
//   --help, -h              list the node's parameters and exit 0
//   --params-schema         print the parameters as JSON on stdout and exit 0
// Each flag also accepts the --flag=value form. Anything else is left in
// CommandLine::rest (in order) for the node's own flags; start_node() rejects it unless the
// node allows extra arguments.
//
// Thread-safety: pure functions.

#include <optional>
#include <string>
#include <vector>

#include <argraph/node/error.h>
#include <argraph/node/names.h>
#include <argraph/node/params.h>

namespace argraph::node {

struct CommandLine {
  std::string exec_name;            // basename of argv[0]
  std::optional<std::string> name;  // --name
  std::optional<std::string> ns;    // --ns
  std::vector<Remap> remaps;        // --remap, in order
  std::vector<std::string> rest;    // arguments the runtime did not consume
  bool help = false;
  bool params_schema = false;
};

/// Parses the runtime flags of `args` (args[0] is the program) and applies each --param to
/// `params` in order. Fails with kUnknownParam / kBadParam for a bad --param, and with
/// kInvalidArgument for a flag without its value, a bad remap rule or a declaration error
/// in `params`. --help and --params-schema skip --param errors so they always work.
NodeResult<CommandLine> parse_command_line(const std::vector<std::string>& args,
                                           Params& params);
/// Same, from main()'s arguments.
NodeResult<CommandLine> parse_command_line(int argc, const char* const* argv, Params& params);

/// The --help text of a node: usage, runtime flags and the parameter listing.
std::string help_text(const CommandLine& cl, const Params& params, std::string_view summary);

}  // namespace argraph::node

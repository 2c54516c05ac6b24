#include <argraph/node/command_line.h>

#include <fmt/format.h>

namespace argraph::node {

NodeResult<CommandLine> parse_command_line(const std::vector<std::string>& args,
                                           Params& params) {
  CommandLine cl;
  if (!args.empty()) {
    const std::string& a0 = args[0];
    auto slash = a0.rfind('/');
    cl.exec_name = slash == std::string::npos ? a0 : a0.substr(slash + 1);
  }
  if (!params.declaration_error().empty())
    return fail(Error::kInvalidArgument, "bad parameter declaration (a bug of the node): " +
                                             params.declaration_error());
  std::vector<std::string> param_args;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      cl.help = true;
      continue;
    }
    if (a == "--params-schema") {
      cl.params_schema = true;
      continue;
    }
    std::optional<std::string> value;
    std::string flag;
    for (const char* f : {"--name", "--ns", "--param", "--remap"}) {
      std::string fs(f);
      if (a == fs) {
        if (i + 1 >= args.size())
          return fail(Error::kInvalidArgument, fmt::format("{} needs a value", fs));
        flag = fs;
        value = args[++i];
        break;
      }
      if (a.rfind(fs + "=", 0) == 0) {
        flag = fs;
        value = a.substr(fs.size() + 1);
        break;
      }
    }
    if (!value) {
      cl.rest.push_back(a);
      continue;
    }
    if (flag == "--name") {
      cl.name = *value;
    } else if (flag == "--ns") {
      cl.ns = *value;
    } else if (flag == "--remap") {
      auto r = parse_remap(*value);
      if (!r) return fail(Error::kInvalidArgument, r.error().message);
      cl.remaps.push_back(std::move(*r));
    } else {
      param_args.push_back(*value);
    }
  }
  if (cl.help || cl.params_schema) return cl;
  for (const std::string& p : param_args) {
    auto eq = p.find('=');
    if (eq == std::string::npos || eq == 0)
      return fail(Error::kInvalidArgument,
                  fmt::format("--param '{}' must look like name=value", p));
    auto r = params.set_from_string(p.substr(0, eq), p.substr(eq + 1));
    if (!r) return fail(r.error().code, r.error().message);
  }
  if (cl.name) {
    auto r = check_node_name(*cl.name);
    if (!r) return fail(Error::kInvalidArgument, r.error().message);
  }
  if (cl.ns) {
    auto r = normalize_namespace(*cl.ns);
    if (!r) return fail(Error::kInvalidArgument, r.error().message);
    cl.ns = *r;
  }
  return cl;
}

NodeResult<CommandLine> parse_command_line(int argc, const char* const* argv, Params& params) {
  std::vector<std::string> args(argv, argv + argc);
  return parse_command_line(args, params);
}

std::string help_text(const CommandLine& cl, const Params& params, std::string_view summary) {
  std::string out = fmt::format("usage: {} [--name NAME] [--ns NS] [--param name=value]... "
                                "[--remap from:=to]...\n",
                                cl.exec_name);
  if (!summary.empty()) out += fmt::format("\n{}\n", summary);
  out +=
      "\nruntime flags:\n"
      "  --name NAME          node name\n"
      "  --ns NAMESPACE       namespace of relative topic names (default /)\n"
      "  --param name=value   set a parameter (lists: [a,b,c])\n"
      "  --remap from:=to     rename a topic\n"
      "  --params-schema      print the parameters as JSON and exit\n"
      "  --help               this text\n"
      "\nenvironment: ARGRAPH_GRAPH (graph name), ARGRAPH_USE_SIM_TIME=1, ARGRAPH_LOCKSTEP=1,\n"
      "  ARGRAPH_LOG_LEVEL (trace|debug|info|warn|error|off)\n"
      "\nparameters:\n";
  out += params.help_text();
  return out;
}

}  // namespace argraph::node

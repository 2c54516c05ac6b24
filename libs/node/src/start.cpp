#include <argraph/node/start.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace argraph::node {

void declare_runtime_params(Params& params) {
  if (!params.has("use_sim_time"))
    params.declare_bool("use_sim_time", false,
                        "run on replay time from /clock (also ARGRAPH_USE_SIM_TIME=1)");
  if (!params.has("log_level"))
    params.declare_string("log_level", "",
                          "trace|debug|info|warn|error|off; empty: ARGRAPH_LOG_LEVEL or info",
                          {"", "trace", "debug", "info", "warn", "error", "off"});
}

Started start_node(int argc, const char* const* argv, std::string default_name, Params params,
                   std::string_view summary, StartOptions options) {
  Started out;
  declare_runtime_params(params);
  auto cl = parse_command_line(argc, argv, params);
  if (!cl) {
    std::fprintf(stderr, "%s: %s\n", argc > 0 ? argv[0] : default_name.c_str(),
                 cl.error().message.c_str());
    out.exit_code = 2;
    return out;
  }
  if (cl->help) {
    std::fputs(help_text(*cl, params, summary).c_str(), stdout);
    return out;
  }
  if (cl->params_schema) {
    std::printf("%s\n", params.schema_json(cl->exec_name).c_str());
    return out;
  }
  if (!cl->rest.empty() && !options.allow_extra_args) {
    std::fprintf(stderr, "%s: unknown argument '%s' (see --help)\n", cl->exec_name.c_str(),
                 cl->rest.front().c_str());
    out.exit_code = 2;
    return out;
  }
  NodeOptions no = options.node;
  no.name = cl->name.value_or(default_name);
  if (cl->ns) no.ns = *cl->ns;
  for (auto& r : cl->remaps) no.remaps.push_back(r);
  const char* ls = std::getenv("ARGRAPH_LOCKSTEP");
  if (ls && std::strcmp(ls, "1") == 0) no.lockstep = true;
  out.rest = cl->rest;
  auto node = Node::create(std::move(no), std::move(params));
  if (!node) {
    std::fprintf(stderr, "%s: %s\n", cl->exec_name.c_str(), node.error().message.c_str());
    out.exit_code = node.error().code == Error::kBus ? 1 : 2;
    return out;
  }
  out.node = std::move(*node);
  return out;
}

}  // namespace argraph::node

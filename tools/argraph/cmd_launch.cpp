// argraph launch FILE [name:=value ...] [--dry-run] [--grace S]: validate a launch file,
// then start and supervise its graph (libs/launch).
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <argraph/launch/launch_file.h>
#include <argraph/launch/supervisor.h>

#include "command.h"

namespace {

int launch_main(int argc, char** argv) {
  CLI::App app{"Validate a launch file, then start and supervise its graph of nodes.", argv[0]};
  std::string file;
  std::vector<std::string> assignments;
  bool dry_run = false;
  bool check_only = false;
  double grace_s = 5.0;
  app.add_option("file", file, "launch file (launch/*.yaml)")->required();
  app.add_option("args", assignments, "launch arguments as name:=value");
  app.add_flag("--dry-run", dry_run,
               "validate, print each node's command line and environment, and exit");
  app.add_flag("--check", check_only, "validate only; print nothing when the file is good");
  app.add_option("--grace", grace_s, "seconds between SIGTERM and SIGKILL when stopping nodes")
      ->check(CLI::PositiveNumber);
  app.footer(
      "Exit code: 0 when every node ended cleanly or was stopped by SIGINT/SIGTERM; 1 when a\n"
      "node failed or had to be killed; 2 for usage errors and launch-file errors (each\n"
      "printed as FILE:LINE:COL: message). Format: launch/README.md.");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  std::vector<std::pair<std::string, std::string>> args;
  for (const auto& a : assignments) {
    auto kv = argraph::launch::parse_arg_assignment(a);
    if (!kv) {
      std::fprintf(stderr, "argraph launch: %s\n", kv.error().message.c_str());
      return 2;
    }
    args.push_back(*kv);
  }
  auto graph = argraph::launch::load_launch_file(file, args);
  if (!graph) {
    std::fprintf(stderr, "%s\n", graph.error().message.c_str());
    std::size_t n = 1;
    for (char c : graph.error().message) n += c == '\n';
    std::fprintf(stderr, "argraph launch: %zu error%s in %s; nothing was started\n", n,
                 n == 1 ? "" : "s", file.c_str());
    return 2;
  }
  if (check_only) return 0;
  if (dry_run) {
    std::fputs(argraph::launch::describe(*graph).c_str(), stdout);
    return 0;
  }
  std::fflush(stdout);
  argraph::launch::SupervisorOptions options;
  options.grace_s = grace_s;
  auto summary = argraph::launch::run_graph(*graph, options);
  if (!summary) {
    std::fprintf(stderr, "argraph launch: %s\n", summary.error().message.c_str());
    return 2;
  }
  return summary->exit_code();
}

}  // namespace

ARGRAPH_COMMAND("launch", "validate a launch file, start and supervise its nodes", launch_main);

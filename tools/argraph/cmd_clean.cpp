// argraph clean: remove the topic segments of a graph whose participants all died.
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include <argraph/bus/bus.h>

#include "command.h"

namespace {

int clean_main(int argc, char** argv) {
  CLI::App app{"Remove the shared-memory segments of a graph whose processes all died.", argv[0]};
  std::string graph;
  bool quiet = false;
  app.add_option("--graph", graph, "graph name (default: ARGRAPH_GRAPH or 'default')");
  app.add_flag("--quiet,-q", quiet, "print nothing on success");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  argraph::bus::Graph g =
      graph.empty() ? argraph::bus::Graph::from_environment() : argraph::bus::Graph{graph};
  auto removed = argraph::bus::clean_dead_segments(g);
  if (!removed) {
    std::fprintf(stderr, "argraph clean: %s\n", removed.error().message.c_str());
    return 1;
  }
  if (!quiet) {
    for (const auto& t : *removed) std::printf("removed %s\n", t.c_str());
    std::printf("%zu dead segment(s) removed from graph '%s'\n", removed->size(), g.name.c_str());
  }
  return 0;
}

}  // namespace

ARGRAPH_COMMAND("clean", "remove segments left by dead processes", clean_main);

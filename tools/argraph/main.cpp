// argraph: the command-line tool (launch, topic, node, bag, clean).
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "command.h"

namespace argraph::cli {
std::map<std::string, Command>& commands() {
  static std::map<std::string, Command> table;
  return table;
}
}  // namespace argraph::cli

namespace {
void usage(FILE* out) {
  std::fprintf(out, "usage: argraph COMMAND [ARGS...]\n\ncommands:\n");
  for (const auto& [name, cmd] : argraph::cli::commands()) {
    std::fprintf(out, "  %-8s %s\n", name.c_str(), cmd.summary.c_str());
  }
  std::fprintf(out, "\n`argraph COMMAND --help` describes each command.\n");
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  auto& table = argraph::cli::commands();
  auto it = table.find(argv[1]);
  if (it == table.end()) {
    std::fprintf(stderr, "argraph: unknown command '%s'\n\n", argv[1]);
    usage(stderr);
    return 2;
  }
  std::string name = std::string("argraph ") + argv[1];
  std::vector<char*> args;
  args.push_back(name.data());
  for (int i = 2; i < argc; ++i) args.push_back(argv[i]);
  args.push_back(nullptr);
  return it->second.fn(int(args.size() - 1), args.data());
}

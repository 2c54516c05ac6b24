#pragma once
// Sub-commands of the `argraph` tool. Each lives in its own file and registers itself with
// ARGRAPH_COMMAND(name, summary, function); main.cpp dispatches `argraph NAME ARGS...` to it.
// The function receives argv with argv[0] = "argraph NAME" and returns the exit code.

#include <functional>
#include <map>
#include <string>

namespace argraph::cli {

using CommandFn = int (*)(int argc, char** argv);

struct Command {
  std::string summary;
  CommandFn fn;
};

/// All registered sub-commands by name (filled during static initialisation).
std::map<std::string, Command>& commands();

struct Registrar {
  Registrar(const char* name, const char* summary, CommandFn fn) {
    commands()[name] = Command{summary, fn};
  }
};

}  // namespace argraph::cli

#define ARGRAPH_COMMAND(name, summary, fn) \
  static ::argraph::cli::Registrar argraph_command_registrar_##fn(name, summary, fn)

#pragma once
// Runs one of the build's executables (ARGRAPH_BIN_DIR) from a test through the shell, with
// its stdout and stderr captured in files, and reads them back.

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

namespace argraph::test_support {

/// The whole file as text ("" when it cannot be read).
inline std::string slurp(const std::string& path) {
  std::ifstream f(path);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

/// Runs `ARGRAPH_BIN_DIR/<exe> <args>` (args as shell words, quoted by the caller), its
/// stdout into *out and stderr into *err (through `scratch_prefix` + "out.txt" / "err.txt");
/// returns its exit status, -1 when it did not exit normally (a signal).
inline int run_binary(const std::string& exe, const std::string& args,
                      const std::string& scratch_prefix, std::string* out, std::string* err) {
  const std::string out_file = scratch_prefix + "out.txt", err_file = scratch_prefix + "err.txt";
  const std::string cmd = std::string(ARGRAPH_BIN_DIR) + "/" + exe + " " + args + " >'" + out_file +
                          "' 2>'" + err_file + "'";
  const int st = std::system(cmd.c_str());
  *out = slurp(out_file);
  *err = slurp(err_file);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace argraph::test_support

// Launch-file loading: YAML -> resolved LaunchGraph, with every error as FILE:LINE:COL.
#include "argraph/launch/launch_file.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace argraph::launch {
namespace fs = std::filesystem;

std::string SourceLocation::to_string() const {
  if (line <= 0) return file;
  return file + ":" + std::to_string(line) + ":" + std::to_string(column);
}

std::string Diagnostic::to_string() const { return where.to_string() + ": " + message; }

std::string NodeSpec::full_name() const { return ns.empty() ? name : ns + "/" + name; }

std::vector<std::string> NodeSpec::argv() const {
  std::vector<std::string> a{exec_path, "--name", name};
  if (!ns.empty()) {
    a.push_back("--ns");
    a.push_back(ns);
  }
  for (const auto& p : params) {
    a.push_back("--param");
    a.push_back(p.name + "=" + p.value);
  }
  for (const auto& [from, to] : remaps) {
    a.push_back("--remap");
    a.push_back(from + ":=" + to);
  }
  return a;
}

std::string qos_env_value(const std::vector<TopicQos>& qos) {
  std::string out;
  for (const auto& q : qos) {
    std::string fields;
    auto add = [&](const char* key, const std::string& v) {
      fields += (fields.empty() ? "" : ",") + std::string(key) + "=" + v;
    };
    if (q.reliability) add("reliability", *q.reliability);
    if (q.history) add("history", std::to_string(*q.history));
    if (q.slots) add("slots", std::to_string(*q.slots));
    if (q.slot_bytes) add("slot_bytes", std::to_string(*q.slot_bytes));
    if (fields.empty()) continue;
    out += (out.empty() ? "" : ";") + q.topic + ":" + fields;
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> node_environment(const LaunchGraph& graph,
                                                                  const NodeSpec& node) {
  auto env = node.env;
  env.emplace_back("ARGRAPH_GRAPH", graph.graph);
  env.emplace_back("ARGRAPH_NODE", node.full_name());
  std::string qos = qos_env_value(node.qos);
  if (!qos.empty()) env.emplace_back("ARGRAPH_QOS", qos);
  return env;
}

namespace {

std::string shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                        "0123456789_-+=/.,:[]@%") == std::string::npos) {
    return s;
  }
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

std::string describe(const LaunchGraph& graph) {
  std::ostringstream o;
  o << "graph: " << graph.graph << "\n";
  o << "file: " << graph.file << "\n";
  for (const auto& [k, v] : graph.args) o << "arg: " << k << " = " << shell_quote(v) << "\n";
  for (const auto& n : graph.nodes) {
    o << "node " << n.full_name() << " (" << n.where.to_string() << ")\n";
    o << "  command:";
    for (const auto& a : n.argv()) o << " " << shell_quote(a);
    o << "\n  env:";
    for (const auto& [k, v] : node_environment(graph, n)) o << " " << k << "=" << shell_quote(v);
    o << "\n";
    if (n.respawn.enabled) {
      o << "  respawn: max_tries=" << n.respawn.max_tries << " backoff_s=" << n.respawn.backoff_s
        << " backoff_max_s=" << n.respawn.backoff_max_s << "\n";
    }
    if (n.required) o << "  required: true\n";
  }
  return o.str();
}

LaunchResult<std::string> find_executable(const std::string& exec,
                                          const std::vector<std::string>& search_dirs) {
  auto usable = [](const std::string& p) {
    struct stat st {};
    return stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && access(p.c_str(), X_OK) == 0;
  };
  if (exec.empty()) return fail(Error::kNotFound, "exec is empty");
  if (exec.find('/') != std::string::npos) {
    if (usable(exec)) return fs::absolute(exec).lexically_normal().string();
    return fail(Error::kNotFound, "executable '" + exec + "' not found (no such executable file)");
  }
  for (const auto& d : search_dirs) {
    if (d.empty()) continue;
    std::string p = d + "/" + exec;
    if (usable(p)) return p;
  }
  return fail(Error::kNotFound,
              "executable '" + exec + "' not found (looked in the argraph binary folder and PATH)");
}

std::vector<std::string> default_search_dirs() {
  std::vector<std::string> dirs;
  std::error_code ec;
  auto self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) dirs.push_back(self.parent_path().string());
  if (const char* path = std::getenv("PATH")) {
    std::string p = path;
    std::size_t start = 0;
    while (start <= p.size()) {
      std::size_t end = p.find(':', start);
      if (end == std::string::npos) end = p.size();
      dirs.push_back(p.substr(start, end - start));
      start = end + 1;
    }
  }
  return dirs;
}

bool LoadOptions::IsValid(std::string* error) const {
  if (!(schema_timeout_s > 0)) {
    if (error) *error = "schema_timeout_s must be > 0";
    return false;
  }
  if (max_include_depth < 1) {
    if (error) *error = "max_include_depth must be >= 1";
    return false;
  }
  return true;
}

LaunchResult<std::pair<std::string, std::string>> parse_arg_assignment(std::string_view text) {
  auto pos = text.find(":=");
  if (pos == std::string_view::npos || pos == 0) {
    return fail(Error::kInvalidArgument,
                "argument '" + std::string(text) + "': expected NAME:=VALUE");
  }
  return std::pair<std::string, std::string>(std::string(text.substr(0, pos)),
                                             std::string(text.substr(pos + 2)));
}

namespace {

/// List elements that the node's list syntax would split or trim go in JSON quotes.
bool needs_quotes(const std::string& v) {
  return v.empty() || v.find_first_of(",[]\"\\") != std::string::npos || v.front() == ' ' ||
         v.back() == ' ';
}

std::string json_quote(const std::string& v) {
  std::string out = "\"";
  for (char c : v) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

/// A node that tests false (a default YAML::Node is a defined null).
YAML::Node absent() { return YAML::Node(YAML::NodeType::Undefined); }

bool is_identifier(const std::string& s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
}

const char* kind_name(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map:
      return "a map";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Null:
      return "nothing";
    default:
      return "a scalar";
  }
}

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

struct GivenArg {
  std::string value;
  SourceLocation where;  // where it was given (an include's args entry), or no line (CLI)
  bool used = false;
};

/// One file being loaded.
struct FileCtx {
  std::string path;  // as reported in diagnostics
  std::string dir;   // its folder, for $(dirname) and relative includes
  std::vector<std::pair<std::string, std::string>> args;  // resolved, in declaration order
  std::set<std::string> failed_args;  // declared but without a value (already reported)
  const std::string* find_arg(const std::string& name) const {
    for (const auto& [k, v] : args) {
      if (k == name) return &v;
    }
    return nullptr;
  }
  std::vector<std::string> arg_names() const {
    std::vector<std::string> n;
    for (const auto& [k, v] : args) n.push_back(k);
    return n;
  }
};

class Loader {
 public:
  explicit Loader(const LoadOptions& options) : options_(options) {}

  std::vector<Diagnostic> diags;
  LaunchGraph graph;

  void load_root(const std::string& path, std::map<std::string, GivenArg> args) {
    graph.file = path;
    load_file(path, args, SourceLocation{}, 0);
  }

 private:
  const LoadOptions& options_;
  std::vector<std::string> stack_;  // canonical paths being loaded (cycle detection)
  std::map<std::string, SourceLocation> names_;
  struct SchemaEntry {
    bool ok = false;
    NodeSchema schema;
    std::string error;
  };
  std::map<std::string, SchemaEntry> schemas_;

  SourceLocation at(const FileCtx& f, const YAML::Node& n) const {
    const auto m = n.Mark();
    if (m.line < 0) return SourceLocation{f.path, 1, 1};
    return SourceLocation{f.path, m.line + 1, m.column + 1};
  }
  void error(SourceLocation where, std::string message) {
    diags.push_back(Diagnostic{std::move(where), std::move(message)});
  }

  /// Iterates a map, reporting unknown and duplicate keys. Calls fn(key, keynode, value).
  template <class Fn>
  void for_each_key(const FileCtx& f, const YAML::Node& map, const std::vector<std::string>& known,
                    const std::string& context, Fn fn) {
    std::map<std::string, SourceLocation> seen;
    for (const auto& kv : map) {
      const YAML::Node& key = kv.first;
      if (!key.IsScalar()) {
        error(at(f, key), "expected a plain key in " + context + ", got " + kind_name(key));
        continue;
      }
      const std::string& k = key.Scalar();
      if (auto s = seen.find(k); s != seen.end()) {
        error(at(f, key), "duplicate key '" + k + "' in " + context + " (first at line " +
                              std::to_string(s->second.line) + ")");
        continue;
      }
      seen[k] = at(f, key);
      if (!known.empty() && std::find(known.begin(), known.end(), k) == known.end()) {
        error(at(f, key),
              "unknown key '" + k + "' in " + context + " (expected one of: " + join(known) + ")");
        continue;
      }
      fn(k, key, kv.second);
    }
  }

  /// Column of character `offset` of a scalar's text, when it can be computed.
  SourceLocation at_offset(const FileCtx& f, const YAML::Node& n, std::size_t offset) const {
    SourceLocation loc = at(f, n);
    const std::string& s = n.Scalar();
    if (s.find('\n') == std::string::npos && loc.line > 0) {
      loc.column += static_cast<int>(offset) + (n.Tag() == "!" ? 1 : 0);
    }
    return loc;
  }

  /// Resolves $(...) in a scalar. Returns nullopt (after reporting) on failure.
  std::optional<std::string> subst(const FileCtx& f, const YAML::Node& n) {
    const std::string& s = n.Scalar();
    std::string out;
    bool ok = true;
    std::size_t i = 0;
    while (i < s.size()) {
      if (s[i] != '$' || i + 1 >= s.size() || s[i + 1] != '(') {
        out += s[i++];
        continue;
      }
      std::size_t close = s.find(')', i + 2);
      if (close == std::string::npos) {
        error(at_offset(f, n, i),
              "unterminated substitution '" + s.substr(i) + "' (expected ')' after '$(')");
        return std::nullopt;
      }
      std::string inner = s.substr(i + 2, close - i - 2);
      std::string whole = s.substr(i, close - i + 1);
      std::istringstream words(inner);
      std::string fn, a, b, extra;
      words >> fn >> a >> b >> extra;
      if (fn == "arg" && !a.empty() && b.empty()) {
        if (const std::string* v = f.find_arg(a)) {
          out += *v;
        } else if (f.failed_args.count(a)) {
          ok = false;  // reported where the argument is declared
        } else {
          auto names = f.arg_names();
          error(at_offset(f, n, i),
                "unresolved substitution " + whole + ": no argument '" + a +
                    "' is declared (declared: " + (names.empty() ? "none" : join(names)) + ")");
          ok = false;
        }
      } else if (fn == "env" && !a.empty() && extra.empty()) {
        if (const char* v = std::getenv(a.c_str())) {
          out += v;
        } else if (!b.empty()) {
          out += b;
        } else {
          error(at_offset(f, n, i), "unresolved substitution " + whole +
                                        ": environment variable '" + a +
                                        "' is not set (give a default: $(env " + a + " DEFAULT))");
          ok = false;
        }
      } else if (fn == "dirname" && a.empty()) {
        out += f.dir;
      } else {
        error(at_offset(f, n, i), "unknown substitution " + whole +
                                      " (expected $(arg NAME), $(env NAME [DEFAULT]) or "
                                      "$(dirname))");
        ok = false;
      }
      i = close + 1;
    }
    if (!ok) return std::nullopt;
    return out;
  }

  /// A scalar value with substitutions, or an error naming what was expected.
  std::optional<std::string> scalar(const FileCtx& f, const YAML::Node& n,
                                    const std::string& what) {
    if (!n.IsScalar()) {
      error(at(f, n),
            what + ": expected " + (n.IsNull() ? "a value" : "a scalar") + ", got " + kind_name(n));
      return std::nullopt;
    }
    return subst(f, n);
  }

  std::optional<bool> boolean(const FileCtx& f, const YAML::Node& n, const std::string& what) {
    auto s = scalar(f, n, what);
    if (!s) return std::nullopt;
    if (*s == "true" || *s == "True") return true;
    if (*s == "false" || *s == "False") return false;
    error(at(f, n), what + ": expected true or false, got '" + *s + "'");
    return std::nullopt;
  }

  std::optional<double> number(const FileCtx& f, const YAML::Node& n, const std::string& what,
                               double min, bool integer, bool exclusive = false) {
    auto s = scalar(f, n, what);
    if (!s) return std::nullopt;
    ParamSpec spec;
    spec.name = what;
    spec.min = min;
    auto r = check_scalar(spec, integer ? ParamType::kInt : ParamType::kDouble, *s);
    if (!r || (exclusive && std::strtod(s->c_str(), nullptr) <= min)) {
      std::ostringstream m;
      m << what << ": expected " << (integer ? "an integer" : "a number")
        << (exclusive ? " > " : " >= ") << min << ", got '" << *s << "'";
      error(at(f, n), m.str());
      return std::nullopt;
    }
    return std::strtod(s->c_str(), nullptr);
  }

  // ---------------------------------------------------------------- files

  void load_file(const std::string& path, std::map<std::string, GivenArg>& given,
                 const SourceLocation& included_from, int depth) {
    std::error_code ec;
    std::string canonical = fs::weakly_canonical(path, ec).string();
    if (ec) canonical = path;
    SourceLocation file_start{path, 1, 1};
    const bool root = depth == 0;
    std::ifstream in(path, std::ios::binary);
    if (!in || fs::is_directory(path, ec)) {
      std::string why = fs::is_directory(path, ec) ? "is a folder" : std::strerror(errno);
      if (root) {
        error(SourceLocation{path}, "cannot open launch file '" + path + "': " + why);
      } else {
        error(included_from, "cannot open include file '" + path + "': " + why);
      }
      return;
    }
    if (std::find(stack_.begin(), stack_.end(), canonical) != stack_.end()) {
      error(included_from, "include cycle: '" + path + "' is already being loaded");
      return;
    }
    std::stringstream buf;
    buf << in.rdbuf();
    YAML::Node doc;
    try {
      doc = YAML::Load(buf.str());
    } catch (const YAML::ParserException& e) {
      error(SourceLocation{path, e.mark.line + 1, e.mark.column + 1},
            "YAML syntax error: " + e.msg);
      return;
    } catch (const YAML::Exception& e) {
      error(file_start, "YAML error: " + e.msg);
      return;
    }
    if (doc.IsNull()) {
      error(file_start, "empty launch file (expected a map with keys graph, args, include, nodes)");
      return;
    }
    FileCtx f{path, fs::absolute(path).parent_path().lexically_normal().string(), {}, {}};
    if (!doc.IsMap()) {
      error(at(f, doc), std::string("expected a map with keys graph, args, include, nodes at "
                                    "top level, got ") +
                            kind_name(doc));
      return;
    }
    stack_.push_back(canonical);
    YAML::Node args = absent(), graph_node = absent(), include = absent(), nodes = absent();
    std::vector<std::string> order;  // include / nodes in document order
    for_each_key(f, doc, {"graph", "args", "include", "nodes"}, "the launch file",
                 [&](const std::string& k, const YAML::Node&, const YAML::Node& v) {
                   if (k == "args") args = v;
                   if (k == "graph") graph_node = v;
                   if (k == "include") include = v, order.push_back(k);
                   if (k == "nodes") nodes = v, order.push_back(k);
                 });
    load_args(f, args, given, included_from, root);
    if (graph_node && root) {
      if (auto g = scalar(f, graph_node, "graph")) {
        bool good = !g->empty() && std::all_of(g->begin(), g->end(), [](char c) {
          return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
        });
        if (good) {
          graph.graph = *g;
        } else {
          error(at(f, graph_node),
                "graph: expected a name of letters, digits, '_', '-', '.', got '" + *g + "'");
        }
      }
    }
    if (root) graph.args = f.args;
    for (const auto& k : order) {
      if (k == "include") load_includes(f, include, depth);
      if (k == "nodes") load_nodes(f, nodes);
    }
    stack_.pop_back();
  }

  void load_args(FileCtx& f, const YAML::Node& args, std::map<std::string, GivenArg>& given,
                 const SourceLocation& included_from, bool root) {
    if (args && !args.IsNull() && !args.IsMap()) {
      error(at(f, args), std::string("args: expected a map of NAME: {default: .., doc: ..}, got ") +
                             kind_name(args));
    } else if (args && args.IsMap()) {
      for_each_key(
          f, args, {}, "args",
          [&](const std::string& name, const YAML::Node& key, const YAML::Node& v) {
            if (!is_identifier(name)) {
              error(at(f, key), "argument name '" + name +
                                    "' is invalid (expected letters, digits and '_', not starting "
                                    "with a digit)");
              return;
            }
            YAML::Node def = absent();
            bool has_default = false;
            if (v.IsScalar()) {
              def = v;
              has_default = true;
            } else if (v.IsMap()) {
              for_each_key(f, v, {"default", "doc"}, "argument '" + name + "'",
                           [&](const std::string& k, const YAML::Node&, const YAML::Node& val) {
                             if (k == "default") {
                               if (val.IsScalar()) {
                                 def = val;
                                 has_default = true;
                               } else if (!val.IsNull()) {
                                 error(at(f, val), "argument '" + name +
                                                       "': default: expected a scalar, got " +
                                                       kind_name(val));
                               }
                             } else if (k == "doc" && !val.IsScalar()) {
                               error(at(f, val), "argument '" + name + "': doc: expected a string");
                             }
                           });
            } else if (!v.IsNull()) {
              error(at(f, v),
                    "argument '" + name +
                        "': expected a default value or a map {default: .., doc: ..}, got " +
                        kind_name(v));
              return;
            }
            auto g = given.find(name);
            if (g != given.end()) {
              g->second.used = true;
              f.args.emplace_back(name, g->second.value);
            } else if (has_default) {
              if (auto d = subst(f, def)) {
                f.args.emplace_back(name, *d);
              } else {
                f.failed_args.insert(name);
              }
            } else if (root) {
              f.failed_args.insert(name);
              error(at(f, key), "argument '" + name +
                                    "' has no default and is not given (expected " + name +
                                    ":=VALUE on the command line)");
            } else {
              f.failed_args.insert(name);
              error(included_from, "include of '" + f.path + "' does not set argument '" + name +
                                       "', which has no default (expected it under args:)");
            }
          });
    }
    for (auto& [name, g] : given) {
      if (g.used) continue;
      auto names = f.arg_names();
      std::string declared = "declared: " + (names.empty() ? std::string("none") : join(names));
      if (root) {
        error(SourceLocation{f.path}, "argument '" + name +
                                          "' given on the command line is not declared in args (" +
                                          declared + ")");
      } else {
        error(g.where, "include passes argument '" + name + "', which '" + f.path +
                           "' does not declare (" + declared + ")");
      }
    }
  }

  void load_includes(const FileCtx& f, const YAML::Node& include, int depth) {
    if (include.IsNull()) return;
    if (!include.IsSequence()) {
      error(at(f, include),
            std::string("include: expected a list of {file: .., args: {..}}, got ") +
                kind_name(include));
      return;
    }
    for (const auto& entry : include) {
      if (!entry.IsMap()) {
        error(at(f, entry),
              std::string("include entry: expected a map {file: .., args: {..}}, got ") +
                  kind_name(entry));
        continue;
      }
      YAML::Node file_node = absent(), args_node = absent();
      for_each_key(f, entry, {"file", "args"}, "include entry",
                   [&](const std::string& k, const YAML::Node&, const YAML::Node& v) {
                     (k == "file" ? file_node : args_node) = v;
                   });
      if (!file_node) {
        error(at(f, entry), "include entry has no file (expected file: PATH)");
        continue;
      }
      auto file = scalar(f, file_node, "include file");
      if (!file) continue;
      std::map<std::string, GivenArg> given;
      bool args_ok = true;
      if (args_node && !args_node.IsNull()) {
        if (!args_node.IsMap()) {
          error(at(f, args_node), std::string("include args: expected a map NAME: VALUE, got ") +
                                      kind_name(args_node));
          args_ok = false;
        } else {
          for_each_key(f, args_node, {}, "include args",
                       [&](const std::string& k, const YAML::Node& key, const YAML::Node& v) {
                         auto val = scalar(f, v, "include argument '" + k + "'");
                         if (!val) {
                           args_ok = false;
                           return;
                         }
                         given[k] = GivenArg{*val, at(f, key), false};
                       });
        }
      }
      if (!args_ok) continue;
      std::string path = *file;
      if (!path.empty() && path[0] != '/') path = f.dir + "/" + path;
      path = fs::path(path).lexically_normal().string();
      if (depth + 1 > options_.max_include_depth) {
        error(at(f, file_node), "includes nest deeper than " +
                                    std::to_string(options_.max_include_depth) + " levels");
        continue;
      }
      load_file(path, given, at(f, file_node), depth + 1);
    }
  }

  // ---------------------------------------------------------------- nodes

  void load_nodes(const FileCtx& f, const YAML::Node& nodes) {
    if (nodes.IsNull()) return;
    if (!nodes.IsSequence()) {
      error(at(f, nodes),
            std::string("nodes: expected a list of nodes (- name: .. exec: ..), got ") +
                kind_name(nodes));
      return;
    }
    int index = 0;
    for (const auto& n : nodes) {
      ++index;
      load_node(f, n, index);
    }
  }

  const SchemaEntry& schema_for(const std::string& exec_path) {
    auto it = schemas_.find(exec_path);
    if (it != schemas_.end()) return it->second;
    SchemaEntry e;
    if (options_.schema_provider) {
      auto s = options_.schema_provider(exec_path);
      if (s) {
        e.ok = true;
        e.schema = *s;
      } else {
        e.error = s.error().message;
      }
    } else {
      auto s = probe_schema(exec_path, options_.schema_timeout_s);
      if (s) {
        e.ok = true;
        e.schema = *s;
      } else {
        e.error = s.error().message;
      }
    }
    return schemas_[exec_path] = e;
  }

  void load_node(const FileCtx& f, const YAML::Node& n, int index) {
    if (!n.IsMap()) {
      error(at(f, n), std::string("node #") + std::to_string(index) +
                          ": expected a map (name: .., exec: ..), got " + kind_name(n));
      return;
    }
    NodeSpec spec;
    spec.where = at(f, n);
    // The name first, so that other messages can use it.
    std::string label = "node #" + std::to_string(index);
    if (YAML::Node name = n["name"]) {
      if (auto s = scalar(f, name, label + ": name")) {
        if (is_identifier(*s)) {
          spec.name = *s;
          label = "node '" + *s + "'";
        } else {
          error(at(f, name), "node name '" + *s +
                                 "' is invalid (expected letters, digits and '_', not starting "
                                 "with a digit)");
        }
      }
    } else {
      error(at(f, n), label + " has no name (expected name: NAME)");
    }
    bool ok = !spec.name.empty();
    if (YAML::Node ns = n["ns"]) {
      auto s = scalar(f, ns, label + ": ns");
      if (!s) {
        ok = false;
      } else if (!s->empty() &&
                 ((*s)[0] != '/' || s->back() == '/' || s->find("//") != std::string::npos)) {
        error(at(f, ns), label + ": ns: expected '/name[/name...]', got '" + *s + "'");
        ok = false;
      } else {
        spec.ns = *s;
      }
    }
    if (!spec.name.empty()) {
      auto full = spec.full_name();
      auto [it, inserted] = names_.emplace(full, spec.where);
      if (!inserted) {
        error(at(f, n["name"]), "duplicate node name '" + full + "' (first defined at " +
                                    it->second.to_string() + ")");
        ok = false;
      }
    }
    YAML::Node params = absent(), exec_node = absent();
    bool enabled = true;
    for_each_key(
        f, n, {"name", "exec", "ns", "params", "remaps", "env", "respawn", "required", "qos", "if"},
        label, [&](const std::string& k, const YAML::Node&, const YAML::Node& v) {
          if (k == "exec") {
            exec_node = v;
          } else if (k == "params") {
            params = v;
          } else if (k == "remaps") {
            ok &= load_pairs(f, v, label + ": remaps", "FROM_TOPIC: TO_TOPIC", false, &spec.remaps);
          } else if (k == "env") {
            ok &= load_pairs(f, v, label + ": env", "NAME: VALUE", true, &spec.env);
          } else if (k == "respawn") {
            ok &= load_respawn(f, v, label, &spec.respawn);
          } else if (k == "required") {
            auto b = boolean(f, v, label + ": required");
            if (b) spec.required = *b;
            ok &= b.has_value();
          } else if (k == "qos") {
            ok &= load_qos(f, v, label, &spec.qos);
          } else if (k == "if") {
            auto b = boolean(f, v, label + ": if");
            if (b) enabled = *b;
            ok &= b.has_value();
          }
        });
    const SchemaEntry* schema = nullptr;
    if (!exec_node) {
      error(at(f, n), label + " has no exec (expected exec: NAME or PATH of an executable)");
      ok = false;
    } else if (auto e = scalar(f, exec_node, label + ": exec")) {
      spec.exec = *e;
      auto path = options_.resolve_exec ? options_.resolve_exec(*e)
                                        : find_executable(*e, options_.search_dirs);
      if (!path) {
        error(at(f, exec_node), label + ": " + path.error().message);
        ok = false;
      } else {
        spec.exec_path = *path;
        schema = &schema_for(*path);
        if (!schema->ok) {
          error(at(f, exec_node),
                label + ": exec '" + *e + "' gives no parameter schema: " + schema->error);
          ok = false;
          schema = nullptr;
        }
      }
    } else {
      ok = false;
    }
    if (params) ok &= load_params(f, params, label, spec.exec, schema, &spec.params);
    // A node with `if: false` is checked like any other but not started.
    if (ok && enabled) graph.nodes.push_back(std::move(spec));
  }

  bool load_pairs(const FileCtx& f, const YAML::Node& v, const std::string& what,
                  const std::string& form, bool identifier_keys,
                  std::vector<std::pair<std::string, std::string>>* out) {
    if (v.IsNull()) return true;
    if (!v.IsMap()) {
      error(at(f, v), what + ": expected a map " + form + ", got " + kind_name(v));
      return false;
    }
    bool ok = true;
    for_each_key(f, v, {}, what,
                 [&](const std::string& k, const YAML::Node& key, const YAML::Node& val) {
                   if (identifier_keys && !is_identifier(k)) {
                     error(at(f, key), what + ": '" + k + "' is not a valid variable name");
                     ok = false;
                     return;
                   }
                   auto s = scalar(f, val, what + ": '" + k + "'");
                   if (!s) {
                     ok = false;
                     return;
                   }
                   if (!identifier_keys && s->empty()) {
                     error(at(f, val), what + ": '" + k + "': expected a topic name, got ''");
                     ok = false;
                     return;
                   }
                   std::string from = k;
                   if (!identifier_keys) {  // topic names may use substitutions on both sides
                     auto r = subst(f, key);
                     if (!r) {
                       ok = false;
                       return;
                     }
                     from = *r;
                   }
                   out->emplace_back(from, *s);
                 });
    return ok;
  }

  bool load_respawn(const FileCtx& f, const YAML::Node& v, const std::string& label,
                    RespawnPolicy* out) {
    const std::string what = label + ": respawn";
    const std::string form = "true, false or {max_tries: N, backoff_s: S, backoff_max_s: S}";
    if (v.IsScalar()) {
      auto s = subst(f, v);
      if (!s) return false;
      if (*s == "true" || *s == "false") {
        out->enabled = *s == "true";
        return true;
      }
      error(at(f, v), what + ": expected " + form + ", got '" + *s + "'");
      return false;
    }
    if (!v.IsMap()) {
      error(at(f, v), what + ": expected " + form + ", got " + kind_name(v));
      return false;
    }
    out->enabled = true;
    bool ok = true;
    for_each_key(f, v, {"max_tries", "backoff_s", "backoff_max_s"}, what,
                 [&](const std::string& k, const YAML::Node&, const YAML::Node& val) {
                   bool integer = k == "max_tries";
                   auto d = number(f, val, what + ": " + k, 0, integer, !integer);
                   if (!d) {
                     ok = false;
                   } else if (k == "max_tries") {
                     out->max_tries = static_cast<int>(*d);
                   } else if (k == "backoff_s") {
                     out->backoff_s = *d;
                   } else {
                     out->backoff_max_s = *d;
                   }
                 });
    if (ok && out->backoff_max_s < out->backoff_s) out->backoff_max_s = out->backoff_s;
    return ok;
  }

  bool load_qos(const FileCtx& f, const YAML::Node& v, const std::string& label,
                std::vector<TopicQos>* out) {
    const std::string what = label + ": qos";
    if (v.IsNull()) return true;
    if (!v.IsMap()) {
      error(at(f, v), what +
                          ": expected a map TOPIC: {reliability: .., history: .., slots: .., "
                          "slot_bytes: ..}, got " +
                          kind_name(v));
      return false;
    }
    bool ok = true;
    for_each_key(
        f, v, {}, what, [&](const std::string& topic, const YAML::Node&, const YAML::Node& q) {
          const std::string tw = what + ": '" + topic + "'";
          if (!q.IsMap()) {
            error(at(f, q), tw +
                                ": expected a map {reliability: .., history: .., slots: .., "
                                "slot_bytes: ..}, got " +
                                kind_name(q));
            ok = false;
            return;
          }
          TopicQos t;
          t.topic = topic;
          for_each_key(f, q, {"reliability", "history", "slots", "slot_bytes"}, tw,
                       [&](const std::string& k, const YAML::Node&, const YAML::Node& val) {
                         if (k == "reliability") {
                           auto s = scalar(f, val, tw + ": reliability");
                           if (s && (*s == "reliable" || *s == "best_effort")) {
                             t.reliability = *s;
                           } else {
                             if (s) {
                               error(at(f, val), tw +
                                                     ": reliability: expected reliable or "
                                                     "best_effort, got '" +
                                                     *s + "'");
                             }
                             ok = false;
                           }
                           return;
                         }
                         double min = k == "history" ? 0 : 1;
                         auto d = number(f, val, tw + ": " + k, min, true);
                         if (!d) {
                           ok = false;
                           return;
                         }
                         auto i = static_cast<long long>(*d);
                         (k == "history" ? t.history : k == "slots" ? t.slots : t.slot_bytes) = i;
                       });
          out->push_back(std::move(t));
        });
    return ok;
  }

  bool load_params(const FileCtx& f, const YAML::Node& v, const std::string& label,
                   const std::string& exec, const SchemaEntry* schema,
                   std::vector<ParamSetting>* out) {
    if (v.IsNull()) return true;
    if (!v.IsMap()) {
      error(at(f, v), label + ": params: expected a map NAME: VALUE, got " + kind_name(v));
      return false;
    }
    bool ok = true;
    for_each_key(
        f, v, {}, label + ": params",
        [&](const std::string& name, const YAML::Node& key, const YAML::Node& val) {
          const std::string pw = "parameter '" + name + "' of " + label;
          const ParamSpec* spec = nullptr;
          if (schema) {
            spec = schema->schema.find(name);
            if (!spec) {
              error(at(f, key), label + " (exec '" + exec + "') has no parameter '" + name +
                                    "' (its parameters: " + schema->schema.names() + ")");
              ok = false;
              return;
            }
          }
          // Gather the scalar items: a YAML list, or a scalar (which may be "[a,b]" for lists).
          std::vector<std::pair<std::string, YAML::Node>> items;
          bool list_value = false;
          if (val.IsSequence()) {
            list_value = true;
            for (const auto& e : val) {
              if (!e.IsScalar()) {
                error(at(f, e),
                      pw + ": expected a list of scalars, got " + kind_name(e) + " as an element");
                ok = false;
                return;
              }
              auto s = subst(f, e);
              if (!s) {
                ok = false;
                return;
              }
              items.emplace_back(*s, e);
            }
          } else if (val.IsScalar()) {
            auto s = subst(f, val);
            if (!s) {
              ok = false;
              return;
            }
            if (spec && is_list(spec->type) && !s->empty() && (*s)[0] == '[') {
              list_value = true;
              try {
                YAML::Node parsed = YAML::Load(*s);
                if (!parsed.IsSequence()) throw YAML::Exception(YAML::Mark(), "not a list");
                for (const auto& e : parsed) {
                  if (!e.IsScalar()) throw YAML::Exception(YAML::Mark(), "nested");
                  items.emplace_back(e.Scalar(), val);
                }
              } catch (const YAML::Exception&) {
                error(at(f, val), pw + ": expected " + std::string(param_type_name(spec->type)) +
                                      " like [a, b], got '" + *s + "'");
                ok = false;
                return;
              }
            } else {
              items.emplace_back(*s, val);
            }
          } else {
            error(at(f, val), pw + ": expected " +
                                  (spec ? std::string(param_type_name(spec->type)) : "a value") +
                                  ", got " + kind_name(val));
            ok = false;
            return;
          }
          ParamSetting p;
          p.name = name;
          p.where = at(f, val);
          if (!spec) {  // no schema to check against (its absence is reported already)
            p.type = list_value ? ParamType::kStringList : ParamType::kString;
          } else {
            p.type = spec->type;
            if (is_list(spec->type) != list_value) {
              error(at(f, val), pw + ": expected " + std::string(param_type_name(spec->type)) +
                                    ", got " +
                                    (list_value ? "a list" : "'" + items[0].first + "'"));
              ok = false;
              return;
            }
          }
          std::string rendered;
          for (std::size_t index = 0; index < items.size(); ++index) {
            const auto& [text, node] = items[index];
            std::string value = text;
            if (spec) {
              auto r = check_scalar(*spec, element_type(spec->type), text);
              if (!r) {
                std::string element =
                    list_value ? "element " + std::to_string(index + 1) + ": " : std::string();
                error(at(f, node), pw + ": " + element + r.error().message);
                ok = false;
                return;
              }
              value = *r;
            }
            if (list_value && needs_quotes(value)) value = json_quote(value);
            rendered += (rendered.empty() ? "" : ",") + value;
          }
          p.value = list_value ? "[" + rendered + "]" : rendered;
          out->push_back(std::move(p));
        });
    return ok;
  }
};

}  // namespace

LaunchResult<LaunchGraph> load_launch_file(
    const std::string& path, const std::vector<std::pair<std::string, std::string>>& args,
    const LoadOptions& options, std::vector<Diagnostic>* diagnostics) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidArgument, "load options: " + why);
  std::map<std::string, GivenArg> given;
  for (const auto& [k, v] : args) {
    if (given.count(k)) {
      return fail(Error::kInvalidArgument, "argument '" + k + "' is given twice");
    }
    given[k] = GivenArg{v, SourceLocation{}, false};
  }
  Loader loader(options);
  loader.load_root(path, given);
  if (!loader.diags.empty()) {
    std::string msg;
    for (const auto& d : loader.diags) msg += (msg.empty() ? "" : "\n") + d.to_string();
    if (diagnostics) {
      diagnostics->insert(diagnostics->end(), loader.diags.begin(), loader.diags.end());
    }
    bool missing = loader.diags.size() == 1 && loader.diags[0].where.line == 0 &&
                   loader.diags[0].message.rfind("cannot open launch file", 0) == 0;
    return fail(missing ? Error::kNotFound : Error::kInvalidFile, msg);
  }
  if (loader.graph.graph.empty()) {
    const char* env = std::getenv("ARGRAPH_GRAPH");
    loader.graph.graph = env && *env ? env : "default";
  }
  return loader.graph;
}

}  // namespace argraph::launch

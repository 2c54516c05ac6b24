// Parameter schemas: parsing the --params-schema JSON and checking values against it.
#include "argraph/launch/schema.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include <argraph/core/time.h>

namespace argraph::launch {
namespace {

constexpr std::string_view kTypeNames[] = {"bool",     "int",         "double",     "string",
                                           "int_list", "double_list", "string_list"};

std::string format_number(double v) {
  std::ostringstream s;
  s.precision(15);
  s << v;
  return s.str();
}

bool parse_double(const std::string& text, double* out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) return false;
  // Reject hex floats and the like: only decimal notation.
  for (char c : text) {
    if (!(std::isdigit(static_cast<unsigned char>(c)) || c == '-' || c == '+' || c == '.' ||
          c == 'e' || c == 'E')) {
      return false;
    }
  }
  *out = v;
  return true;
}

bool parse_int(const std::string& text, long long* out) {
  const char* b = text.data();
  const char* e = b + text.size();
  if (b != e && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, *out);
  return b != e && ec == std::errc() && p == e;
}

}  // namespace

std::string_view param_type_name(ParamType type) { return kTypeNames[static_cast<int>(type)]; }

std::optional<ParamType> param_type_from_name(std::string_view name) {
  for (int i = 0; i < 7; ++i) {
    if (kTypeNames[i] == name) return static_cast<ParamType>(i);
  }
  return std::nullopt;
}

bool is_list(ParamType type) {
  return type == ParamType::kIntList || type == ParamType::kDoubleList ||
         type == ParamType::kStringList;
}

ParamType element_type(ParamType type) {
  switch (type) {
    case ParamType::kIntList:
      return ParamType::kInt;
    case ParamType::kDoubleList:
      return ParamType::kDouble;
    case ParamType::kStringList:
      return ParamType::kString;
    default:
      return type;
  }
}

const ParamSpec* NodeSchema::find(std::string_view name) const {
  for (const auto& p : params) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

std::string NodeSchema::names() const {
  std::vector<std::string> n;
  for (const auto& p : params) n.push_back(p.name);
  std::sort(n.begin(), n.end());
  std::string out;
  for (const auto& s : n) out += (out.empty() ? "" : ", ") + s;
  return out.empty() ? "none" : out;
}

Result<NodeSchema, SchemaError> parse_node_schema(std::string_view json) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(json));
  } catch (const YAML::Exception& e) {
    return fail(SchemaError::kInvalid, "schema is not valid JSON: " + e.msg);
  }
  try {
    if (!root.IsMap()) return fail(SchemaError::kInvalid, "schema: expected a JSON object");
    NodeSchema schema;
    if (root["node"] && root["node"].IsScalar()) schema.node = root["node"].Scalar();
    YAML::Node params = root["params"];
    if (!params || !params.IsSequence()) {
      return fail(SchemaError::kInvalid, "schema: expected \"params\": [...]");
    }
    for (std::size_t i = 0; i < params.size(); ++i) {
      YAML::Node p = params[i];
      std::string where = "schema: params[" + std::to_string(i) + "]";
      if (!p.IsMap()) return fail(SchemaError::kInvalid, where + ": expected an object");
      ParamSpec spec;
      if (!p["name"] || !p["name"].IsScalar() || p["name"].Scalar().empty()) {
        return fail(SchemaError::kInvalid, where + ": expected a \"name\"");
      }
      spec.name = p["name"].Scalar();
      if (!p["type"] || !p["type"].IsScalar()) {
        return fail(SchemaError::kInvalid, where + ": expected a \"type\"");
      }
      auto type = param_type_from_name(p["type"].Scalar());
      if (!type) {
        return fail(SchemaError::kInvalid,
                    where + ": unknown type '" + p["type"].Scalar() +
                        "' (expected bool, int, double, string, int_list, double_list or "
                        "string_list)");
      }
      spec.type = *type;
      if (p["default"]) {
        YAML::Node d = p["default"];
        if (d.IsScalar()) {
          spec.default_value = d.Scalar();
        } else if (d.IsSequence()) {
          std::string s = "[";
          for (std::size_t k = 0; k < d.size(); ++k) {
            s += (k ? "," : "") + (d[k].IsScalar() ? d[k].Scalar() : std::string("?"));
          }
          spec.default_value = s + "]";
        }
      }
      for (const char* bound : {"min", "max"}) {
        if (!p[bound] || p[bound].IsNull()) continue;
        double v = 0;
        if (!p[bound].IsScalar() || !parse_double(p[bound].Scalar(), &v)) {
          return fail(SchemaError::kInvalid, where + ": \"" + bound + "\" must be a number");
        }
        (std::strcmp(bound, "min") == 0 ? spec.min : spec.max) = v;
      }
      if (p["doc"] && p["doc"].IsScalar()) spec.doc = p["doc"].Scalar();
      if (p["choices"] && p["choices"].IsSequence()) {
        for (const auto& c : p["choices"]) {
          if (c.IsScalar()) spec.choices.push_back(c.Scalar());
        }
      }
      if (schema.find(spec.name)) {
        return fail(SchemaError::kInvalid, where + ": duplicate parameter '" + spec.name + "'");
      }
      schema.params.push_back(std::move(spec));
    }
    return schema;
  } catch (const YAML::Exception& e) {
    return fail(SchemaError::kInvalid, "schema: " + e.msg);
  }
}

Result<std::string, SchemaError> check_scalar(const ParamSpec& spec, ParamType scalar_type,
                                              const std::string& text) {
  auto range_check = [&](double v) -> Result<std::string, SchemaError> {
    if ((spec.min && v < *spec.min) || (spec.max && v > *spec.max)) {
      std::string expect = (spec.min ? format_number(*spec.min) + " <= " : std::string()) +
                           spec.name + (spec.max ? " <= " + format_number(*spec.max) : "");
      return fail(SchemaError::kInvalid, text + " is out of range (expected " + expect + ")");
    }
    return text;
  };
  switch (scalar_type) {
    case ParamType::kBool:
      if (text == "true" || text == "True" || text == "TRUE") return std::string("true");
      if (text == "false" || text == "False" || text == "FALSE") return std::string("false");
      return fail(SchemaError::kInvalid, "expected bool (true or false), got '" + text + "'");
    case ParamType::kInt: {
      long long v = 0;
      if (!parse_int(text, &v)) {
        return fail(SchemaError::kInvalid, "expected int, got '" + text + "'");
      }
      return range_check(static_cast<double>(v));
    }
    case ParamType::kDouble: {
      double v = 0;
      if (!parse_double(text, &v)) {
        return fail(SchemaError::kInvalid, "expected double, got '" + text + "'");
      }
      return range_check(v);
    }
    default:
      if (!spec.choices.empty() &&
          std::find(spec.choices.begin(), spec.choices.end(), text) == spec.choices.end()) {
        std::string list;
        for (const auto& c : spec.choices) list += (list.empty() ? "'" : ", '") + c + "'";
        return fail(SchemaError::kInvalid, "expected one of: " + list + ", got '" + text + "'");
      }
      return text;
  }
}

Result<NodeSchema, SchemaError> probe_schema(const std::string& exec_path, double timeout_s) {
  int out[2], err[2];
  if (pipe2(out, O_CLOEXEC) != 0) {
    return fail(SchemaError::kSystem, std::string("pipe: ") + std::strerror(errno));
  }
  if (pipe2(err, O_CLOEXEC) != 0) {
    close(out[0]);
    close(out[1]);
    return fail(SchemaError::kSystem, std::string("pipe: ") + std::strerror(errno));
  }
  pid_t pid = fork();
  if (pid < 0) {
    for (int fd : {out[0], out[1], err[0], err[1]}) close(fd);
    return fail(SchemaError::kSystem, std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    int devnull = open("/dev/null", O_RDONLY);
    if (devnull >= 0) dup2(devnull, 0);
    dup2(out[1], 1);
    dup2(err[1], 2);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    const char* argv[] = {exec_path.c_str(), "--params-schema", nullptr};
    execv(exec_path.c_str(), const_cast<char* const*>(argv));
    std::fprintf(stderr, "cannot exec: %s", std::strerror(errno));
    _exit(127);
  }
  close(out[1]);
  close(err[1]);
  std::string text[2];
  pollfd fds[2] = {{out[0], POLLIN, 0}, {err[0], POLLIN, 0}};
  int open_fds = 2;
  const std::int64_t deadline = steady_now_ns() + std::int64_t(timeout_s * 1e9);
  bool timed_out = false;
  while (open_fds > 0) {
    std::int64_t left_ms = (deadline - steady_now_ns()) / 1000000;
    if (left_ms <= 0) {
      timed_out = true;
      break;
    }
    int r = poll(fds, 2, static_cast<int>(std::min<std::int64_t>(left_ms, 1000)));
    if (r < 0 && errno != EINTR) break;
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      char buf[4096];
      ssize_t n = read(fds[i].fd, buf, sizeof buf);
      if (n > 0) {
        text[i].append(buf, static_cast<std::size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        close(fds[i].fd);
        fds[i].fd = -1;
        --open_fds;
      }
    }
  }
  for (auto& f : fds) {
    if (f.fd >= 0) close(f.fd);
  }
  if (timed_out) kill(pid, SIGKILL);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) {
    return fail(SchemaError::kTimeout, "'" + exec_path +
                                           " --params-schema' did not finish within " +
                                           format_number(timeout_s) + " s");
  }
  std::string err_text = text[1];
  while (!err_text.empty() && (err_text.back() == '\n' || err_text.back() == '\r')) {
    err_text.pop_back();
  }
  if (auto nl = err_text.rfind('\n'); nl != std::string::npos) err_text = err_text.substr(nl + 1);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string how = WIFEXITED(status)
                          ? "exited with code " + std::to_string(WEXITSTATUS(status))
                          : "was killed by signal " + std::to_string(WTERMSIG(status));
    return fail(SchemaError::kFailed, "'" + exec_path + " --params-schema' " + how +
                                          (err_text.empty() ? "" : ": " + err_text));
  }
  auto schema = parse_node_schema(text[0]);
  if (!schema) {
    return fail(
        SchemaError::kInvalid,
        "'" + exec_path + " --params-schema' printed no valid schema: " + schema.error().message);
  }
  return schema;
}

}  // namespace argraph::launch

#include <argraph/node/names.h>

#include <cctype>

namespace argraph::node {
namespace {

bool valid_segment(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

// Checks an absolute name "/a/b".
bool valid_absolute(std::string_view n) {
  if (n.size() < 2 || n.front() != '/' || n.back() == '/') return false;
  std::size_t start = 1;
  while (start <= n.size()) {
    std::size_t end = n.find('/', start);
    if (end == std::string_view::npos) end = n.size();
    if (!valid_segment(n.substr(start, end - start))) return false;
    start = end + 1;
  }
  return true;
}

}  // namespace

NodeResult<Remap> parse_remap(std::string_view rule) {
  auto pos = rule.find(":=");
  if (pos == std::string_view::npos || pos == 0 || pos + 2 >= rule.size())
    return fail(Error::kInvalidArgument,
                "remap rule '" + std::string(rule) + "' must look like from:=to");
  return Remap{std::string(rule.substr(0, pos)), std::string(rule.substr(pos + 2))};
}

NodeResult<std::string> normalize_namespace(std::string_view ns) {
  std::string s(ns);
  while (!s.empty() && s.back() == '/') s.pop_back();
  if (s.empty()) return std::string("/");
  if (s.front() != '/') s.insert(s.begin(), '/');
  if (!valid_absolute(s))
    return fail(Error::kInvalidArgument,
                "namespace '" + std::string(ns) + "' must be like /a/b with [A-Za-z0-9_] segments");
  return s;
}

NodeResult<void> check_node_name(std::string_view name) {
  if (!valid_segment(name) || std::isdigit(static_cast<unsigned char>(name[0])))
    return fail(Error::kInvalidArgument,
                "node name '" + std::string(name) +
                    "' must be one segment of [A-Za-z0-9_] not starting with a digit");
  return {};
}

std::string fully_qualified(std::string_view ns, std::string_view node_name) {
  std::string out(ns);
  if (out.empty() || out.back() != '/') out += '/';
  out += node_name;
  return out;
}

NodeResult<std::string> resolve_name(std::string_view name, std::string_view ns,
                                     std::string_view node_name) {
  std::string out;
  if (name.empty()) return fail(Error::kInvalidArgument, "empty topic name");
  if (name.front() == '/') {
    out = std::string(name);
  } else if (name.front() == '~') {
    std::string_view rest = name.substr(1);
    if (!rest.empty() && rest.front() == '/') rest.remove_prefix(1);
    out = fully_qualified(ns, node_name);
    if (!rest.empty()) {
      out += '/';
      out += rest;
    }
  } else {
    out = std::string(ns);
    if (out.back() != '/') out += '/';
    out += name;
  }
  if (!valid_absolute(out))
    return fail(Error::kInvalidArgument,
                "topic name '" + std::string(name) + "' (resolved to '" + out +
                    "') must have segments of [A-Za-z0-9_] separated by '/'");
  return out;
}

NodeResult<std::string> resolve_topic(std::string_view name, std::string_view ns,
                                      std::string_view node_name,
                                      const std::vector<Remap>& remaps) {
  auto resolved = resolve_name(name, ns, node_name);
  if (!resolved) return resolved;
  for (const Remap& r : remaps) {
    auto from = resolve_name(r.from, ns, node_name);
    if (!from) return fail(Error::kInvalidArgument, "remap rule " + r.from + ":=" + r.to + ": " +
                                                        from.error().message);
    if (*from != *resolved) continue;
    auto to = resolve_name(r.to, ns, node_name);
    if (!to) return fail(Error::kInvalidArgument,
                         "remap rule " + r.from + ":=" + r.to + ": " + to.error().message);
    return to;
  }
  return resolved;
}

}  // namespace argraph::node

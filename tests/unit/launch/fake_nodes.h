#pragma once
// Test helper: LoadOptions with fake executables ("talker", "listener", "noschema") and
// their schemas, so loader tests need no processes. Counts schema requests per path.
#include <map>
#include <string>

#include <argraph/launch/launch_file.h>

namespace argraph::launch::testing {

inline NodeSchema fake_schema(const std::string& node) {
  NodeSchema s;
  s.node = node;
  auto add = [&](const char* name, ParamType t, std::optional<double> min = {},
                 std::optional<double> max = {}) {
    s.params.push_back(ParamSpec{name, t, "", min, max, {}, ""});
  };
  add("rate", ParamType::kInt, 1, 100);
  add("gain", ParamType::kDouble, 0, 10);
  add("message", ParamType::kString);
  add("verbose", ParamType::kBool);
  add("ids", ParamType::kIntList);
  add("gains", ParamType::kDoubleList, 0);
  add("tags", ParamType::kStringList);
  add("mode", ParamType::kString);
  s.params.back().choices = {"fast", "slow"};
  return s;
}

struct FakeNodes {
  std::map<std::string, int> schema_requests;

  LoadOptions options() {
    LoadOptions o;
    o.search_dirs = {};
    o.resolve_exec = [](const std::string& exec) -> LaunchResult<std::string> {
      for (const char* known : {"talker", "listener", "noschema"}) {
        if (exec == known) return "/fake/bin/" + exec;
      }
      return find_executable(exec, {});
    };
    o.schema_provider = [this](const std::string& path) -> LaunchResult<NodeSchema> {
      ++schema_requests[path];
      if (path == "/fake/bin/noschema") {
        return fail(Error::kSchema, "'/fake/bin/noschema --params-schema' exited with code 1");
      }
      return fake_schema(path.substr(path.rfind('/') + 1));
    };
    return o;
  }
};

}  // namespace argraph::launch::testing

// Launch-file features: arguments, substitutions, includes, nodes and every node field.
#include <stdlib.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "fake_nodes.h"

namespace argraph::launch::testing {
namespace {
namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::Pair;

/// A temporary folder of launch files, removed at the end of the test.
class LaunchFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/argraph_launch_test_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) {
    std::string path = dir_ + "/" + name;
    fs::create_directories(fs::path(path).parent_path());
    std::ofstream(path) << text;
    return path;
  }

  LaunchGraph load_ok(const std::string& path,
                      const std::vector<std::pair<std::string, std::string>>& args = {}) {
    auto g = load_launch_file(path, args, fakes_.options());
    EXPECT_TRUE(g.has_value()) << (g ? "" : g.error().message);
    return g ? *g : LaunchGraph{};
  }

  const ParamSetting* param(const NodeSpec& n, const std::string& name) {
    for (const auto& p : n.params) {
      if (p.name == name) return &p;
    }
    return nullptr;
  }

  std::string dir_;
  FakeNodes fakes_;
};

TEST_F(LaunchFileTest, LoadsGraphNameAndNodesInFileOrder) {
  auto g = load_ok(write("a.yaml", R"(graph: demo
nodes:
  - name: talker
    exec: talker
  - name: listener
    exec: listener
)"));
  EXPECT_EQ(g.graph, "demo");
  ASSERT_EQ(g.nodes.size(), 2u);
  EXPECT_EQ(g.nodes[0].name, "talker");
  EXPECT_EQ(g.nodes[0].exec_path, "/fake/bin/talker");
  EXPECT_EQ(g.nodes[1].name, "listener");
  EXPECT_EQ(g.nodes[1].where.line, 5);
  EXPECT_EQ(g.nodes[1].where.column, 5);
}

TEST_F(LaunchFileTest, NodeWithIfFalseIsCheckedButNotStarted) {
  std::string path = write("a.yaml", R"(args:
  with_listener: {default: "false"}
nodes:
  - name: talker
    exec: talker
  - name: listener
    if: $(arg with_listener)
    exec: listener
)");
  auto g = load_ok(path);
  ASSERT_EQ(g.nodes.size(), 1u);
  EXPECT_EQ(g.nodes[0].name, "talker");
  EXPECT_EQ(load_ok(path, {{"with_listener", "true"}}).nodes.size(), 2u);
  // Still validated when off: a bad node is an error either way, and so is a non-boolean.
  auto bad = load_launch_file(write("b.yaml", R"(nodes:
  - name: listener
    if: false
    exec: no_such_executable
)"), {}, fakes_.options());
  ASSERT_FALSE(bad.has_value());
  EXPECT_NE(bad.error().message.find("no_such_executable"), std::string::npos) << bad.error().message;
  auto maybe = load_launch_file(write("c.yaml", R"(nodes:
  - name: listener
    if: maybe
    exec: listener
)"), {}, fakes_.options());
  ASSERT_FALSE(maybe.has_value());
  EXPECT_NE(maybe.error().message.find("c.yaml:3:9: node 'listener': if: expected true or false, got 'maybe'"),
            std::string::npos)
      << maybe.error().message;
}

TEST_F(LaunchFileTest, GraphNameDefaultsToEnvironmentThenDefault) {
  std::string path = write("a.yaml", "nodes:\n  - {name: t, exec: talker}\n");
  unsetenv("ARGRAPH_GRAPH");
  EXPECT_EQ(load_ok(path).graph, "default");
  setenv("ARGRAPH_GRAPH", "from_env", 1);
  EXPECT_EQ(load_ok(path).graph, "from_env");
  unsetenv("ARGRAPH_GRAPH");
}

TEST_F(LaunchFileTest, ArgumentDefaultsAreOverriddenFromTheCommandLine) {
  std::string path = write("a.yaml", R"(graph: g
args:
  rate: {default: 30, doc: "frames per second"}
  message: hello
nodes:
  - name: t
    exec: talker
    params: {rate: $(arg rate), message: "$(arg message) world"}
)");
  auto g = load_ok(path);
  ASSERT_EQ(g.nodes.size(), 1u);
  EXPECT_EQ(param(g.nodes[0], "rate")->value, "30");
  EXPECT_EQ(param(g.nodes[0], "message")->value, "hello world");
  EXPECT_THAT(g.args, ElementsAre(Pair("rate", "30"), Pair("message", "hello")));
  auto h = load_ok(path, {{"rate", "60"}});
  EXPECT_EQ(param(h.nodes[0], "rate")->value, "60");
}

TEST_F(LaunchFileTest, ArgumentDefaultsMayUseEarlierArguments) {
  auto g = load_ok(write("a.yaml", R"(args:
  side: left
  topic: /camera/$(arg side)/image
nodes:
  - name: t
    exec: talker
    remaps: {/in: $(arg topic), /$(arg side)/info: /info}
)"));
  EXPECT_THAT(g.nodes[0].remaps,
              ElementsAre(Pair("/in", "/camera/left/image"), Pair("/left/info", "/info")));
}

TEST_F(LaunchFileTest, CommandLineArgumentThatIsNotDeclaredIsAnError) {
  std::string path = write("a.yaml", "args: {rate: 1}\nnodes: []\n");
  std::vector<Diagnostic> d;
  auto g = load_launch_file(path, {{"speed", "3"}}, fakes_.options(), &d);
  ASSERT_FALSE(g);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].to_string(), path +
                                  ": argument 'speed' given on the command line is not "
                                  "declared in args (declared: rate)");
}

TEST_F(LaunchFileTest, EnvSubstitutionReadsTheEnvironmentOrItsDefault) {
  setenv("ARGRAPH_TEST_LAUNCH_VAR", "set_value", 1);
  auto g = load_ok(write("a.yaml", R"(nodes:
  - name: t
    exec: talker
    env:
      A: $(env ARGRAPH_TEST_LAUNCH_VAR)
      B: $(env ARGRAPH_TEST_LAUNCH_UNSET fallback)
)"));
  unsetenv("ARGRAPH_TEST_LAUNCH_VAR");
  EXPECT_THAT(g.nodes[0].env, ElementsAre(Pair("A", "set_value"), Pair("B", "fallback")));
}

TEST_F(LaunchFileTest, DirnameIsTheFolderOfTheFileThatUsesIt) {
  std::string path = write("sub/a.yaml", R"(nodes:
  - name: t
    exec: talker
    params: {message: $(dirname)/model.obj}
)");
  auto g = load_ok(path);
  EXPECT_EQ(param(g.nodes[0], "message")->value, dir_ + "/sub/model.obj");
}

TEST_F(LaunchFileTest, IncludePassesArgumentsAndExpandsNodesInPlace) {
  write("inc/camera.yaml", R"(graph: ignored_in_includes
args:
  side: {doc: "left or right"}
  rate: 30
nodes:
  - name: camera_$(arg side)
    exec: talker
    params: {rate: $(arg rate), message: $(dirname)}
)");
  auto g = load_ok(write("top.yaml", R"(graph: top
nodes:
  - name: first
    exec: listener
include:
  - file: inc/camera.yaml
    args: {side: left}
  - file: $(dirname)/inc/camera.yaml
    args: {side: right, rate: 15}
)"));
  EXPECT_EQ(g.graph, "top");
  ASSERT_EQ(g.nodes.size(), 3u);
  EXPECT_EQ(g.nodes[0].name, "first");
  EXPECT_EQ(g.nodes[1].name, "camera_left");
  EXPECT_EQ(param(g.nodes[1], "rate")->value, "30");
  EXPECT_EQ(param(g.nodes[1], "message")->value, dir_ + "/inc");
  EXPECT_EQ(g.nodes[2].name, "camera_right");
  EXPECT_EQ(param(g.nodes[2], "rate")->value, "15");
  EXPECT_EQ(g.nodes[2].where.file, dir_ + "/inc/camera.yaml");
}

TEST_F(LaunchFileTest, ScalarParamsAreCheckedAndNormalised) {
  auto g = load_ok(write("a.yaml", R"(nodes:
  - name: t
    exec: talker
    params: {rate: 100, gain: 2.5e-1, verbose: True, message: "a b"}
)"));
  const auto& n = g.nodes[0];
  EXPECT_EQ(param(n, "rate")->type, ParamType::kInt);
  EXPECT_EQ(param(n, "gain")->value, "2.5e-1");
  EXPECT_EQ(param(n, "verbose")->value, "true");
  EXPECT_EQ(param(n, "message")->value, "a b");
}

TEST_F(LaunchFileTest, ListParamsComeFromYamlListsOrFromAnArgumentString) {
  auto g = load_ok(write("a.yaml", R"(args:
  ids: "[4, 5]"
nodes:
  - name: t
    exec: talker
    params:
      gains: [0.5, 2]
      tags: [left, right]
      ids: $(arg ids)
)"));
  const auto& n = g.nodes[0];
  EXPECT_EQ(param(n, "gains")->value, "[0.5,2]");
  EXPECT_EQ(param(n, "tags")->value, "[left,right]");
  EXPECT_EQ(param(n, "ids")->value, "[4,5]");
  EXPECT_EQ(param(n, "ids")->type, ParamType::kIntList);
}

TEST_F(LaunchFileTest, StringListElementsThatWouldSplitAreJsonQuoted) {
  auto g = load_ok(write("a.yaml", R"(nodes:
  - name: t
    exec: talker
    params:
      tags: ["a,b", plain, 'say "hi"', "[x]"]
      mode: slow
)"));
  EXPECT_EQ(param(g.nodes[0], "tags")->value, R"(["a,b",plain,"say \"hi\"","[x]"])");
  EXPECT_EQ(param(g.nodes[0], "mode")->value, "slow");
}

TEST_F(LaunchFileTest, NodeFieldsAreParsed) {
  auto g = load_ok(write("a.yaml", R"(nodes:
  - name: cam
    exec: talker
    ns: /left
    remaps: {/image: /camera/left/image}
    env: {GST_DEBUG: "2"}
    respawn: {max_tries: 4, backoff_s: 0.25, backoff_max_s: 2}
    required: true
    qos:
      /camera/left/image: {reliability: reliable, history: 1, slots: 8, slot_bytes: 1048576}
  - name: plain
    exec: listener
    respawn: true
)"));
  ASSERT_EQ(g.nodes.size(), 2u);
  const auto& n = g.nodes[0];
  EXPECT_EQ(n.full_name(), "/left/cam");
  EXPECT_THAT(n.remaps, ElementsAre(Pair("/image", "/camera/left/image")));
  EXPECT_THAT(n.env, ElementsAre(Pair("GST_DEBUG", "2")));
  EXPECT_TRUE(n.respawn.enabled);
  EXPECT_EQ(n.respawn.max_tries, 4);
  EXPECT_DOUBLE_EQ(n.respawn.backoff_s, 0.25);
  EXPECT_DOUBLE_EQ(n.respawn.backoff_max_s, 2);
  EXPECT_TRUE(n.required);
  ASSERT_EQ(n.qos.size(), 1u);
  EXPECT_EQ(qos_env_value(n.qos),
            "/camera/left/image:reliability=reliable,history=1,slots=8,slot_bytes=1048576");
  const auto& p = g.nodes[1];
  EXPECT_TRUE(p.respawn.enabled);
  EXPECT_EQ(p.respawn.max_tries, 0) << "respawn: true retries without limit";
  EXPECT_DOUBLE_EQ(p.respawn.backoff_s, 1.0);
  EXPECT_FALSE(p.required);
}

TEST_F(LaunchFileTest, SameNameInDifferentNamespacesIsNoDuplicate) {
  auto g = load_ok(write("a.yaml", R"(nodes:
  - {name: cam, exec: talker, ns: /left}
  - {name: cam, exec: talker, ns: /right}
)"));
  EXPECT_EQ(g.nodes.size(), 2u);
}

TEST_F(LaunchFileTest, SchemaIsAskedOncePerExecutable) {
  load_ok(write("a.yaml", R"(nodes:
  - {name: a, exec: talker}
  - {name: b, exec: talker}
  - {name: c, exec: listener}
  - {name: d, exec: talker}
)"));
  EXPECT_EQ(fakes_.schema_requests["/fake/bin/talker"], 1);
  EXPECT_EQ(fakes_.schema_requests["/fake/bin/listener"], 1);
}

TEST_F(LaunchFileTest, ArgvCarriesNameNsParamsAndRemaps) {
  auto g = load_ok(write("a.yaml", R"(graph: g
nodes:
  - name: cam
    exec: talker
    ns: /left
    params: {rate: 5, ids: [1, 2]}
    remaps: {/a: /b}
    qos: {/b: {history: 2}}
    env: {X: "1"}
)"));
  const auto& n = g.nodes[0];
  EXPECT_THAT(n.argv(), ElementsAre("/fake/bin/talker", "--name", "cam", "--ns", "/left", "--param",
                                    "rate=5", "--param", "ids=[1,2]", "--remap", "/a:=/b"));
  EXPECT_THAT(node_environment(g, n),
              ElementsAre(Pair("X", "1"), Pair("ARGRAPH_GRAPH", "g"),
                          Pair("ARGRAPH_NODE", "/left/cam"), Pair("ARGRAPH_QOS", "/b:history=2")));
}

TEST_F(LaunchFileTest, DescribeShowsEachNodesCommandLineAndEnvironment) {
  auto g = load_ok(write("a.yaml", R"(graph: g
nodes:
  - name: cam
    exec: talker
    params: {message: "two words"}
    respawn: {max_tries: 2}
)"));
  std::string text = describe(g);
  EXPECT_NE(text.find("graph: g\n"), std::string::npos) << text;
  EXPECT_NE(text.find("  command: /fake/bin/talker --name cam --param 'message=two words'\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("  env: ARGRAPH_GRAPH=g ARGRAPH_NODE=cam\n"), std::string::npos) << text;
  EXPECT_NE(text.find("  respawn: max_tries=2"), std::string::npos) << text;
}

TEST_F(LaunchFileTest, MissingTopLevelFileIsNotFound) {
  auto g = load_launch_file(dir_ + "/nope.yaml", {}, fakes_.options());
  ASSERT_FALSE(g);
  EXPECT_EQ(g.error().code, Error::kNotFound);
  EXPECT_EQ(g.error().message, dir_ + "/nope.yaml: cannot open launch file '" + dir_ +
                                   "/nope.yaml': No such file or directory");
}

TEST(ParseArgAssignment, SplitsAtTheFirstColonEquals) {
  auto kv = parse_arg_assignment("topic:=/a:=b");
  ASSERT_TRUE(kv);
  EXPECT_EQ(kv->first, "topic");
  EXPECT_EQ(kv->second, "/a:=b");
  EXPECT_FALSE(parse_arg_assignment("topic=/a"));
  EXPECT_FALSE(parse_arg_assignment(":=x"));
}

TEST_F(LaunchFileTest, FindExecutableSearchesFoldersInOrderAndAcceptsPaths) {
  write("one/tool", "#!/bin/sh\n");
  write("two/tool", "#!/bin/sh\n");
  write("two/plain", "not executable\n");
  fs::permissions(dir_ + "/one/tool", fs::perms::owner_all);
  fs::permissions(dir_ + "/two/tool", fs::perms::owner_all);
  auto found = find_executable("tool", {dir_ + "/missing", dir_ + "/one", dir_ + "/two"});
  ASSERT_TRUE(found);
  EXPECT_EQ(*found, dir_ + "/one/tool");
  EXPECT_FALSE(find_executable("plain", {dir_ + "/two"}));
  auto by_path = find_executable(dir_ + "/two/tool", {});
  ASSERT_TRUE(by_path);
  EXPECT_EQ(*by_path, dir_ + "/two/tool");
  EXPECT_EQ(find_executable(dir_ + "/two/plain", {}).error().code, Error::kNotFound);
}

TEST(DefaultSearchDirs, StartWithTheFolderOfTheRunningExecutable) {
  auto dirs = default_search_dirs();
  ASSERT_FALSE(dirs.empty());
  EXPECT_EQ(dirs[0], fs::read_symlink("/proc/self/exe").parent_path().string());
}

}  // namespace
}  // namespace argraph::launch::testing

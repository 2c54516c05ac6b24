#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>

#include <argraph/node/command_line.h>
#include <argraph/node/params.h>
#include <argraph/node/start.h>

namespace argraph::node {
namespace {

Params sample_params() {
  Params p;
  p.declare_bool("enabled", true, "turns it on")
      .declare_int("delay_ms", 5, "delay", {0, 100})
      .declare_double("gain", 0.5, "gain", Range::at_least(0.0))
      .declare_string("mode", "fast", "mode", {"fast", "slow"})
      .declare_int_list("ids", {1, 2}, "ids", {0, 9})
      .declare_double_list("weights", {}, "weights")
      .declare_string_list("names", {"a"}, "names");
  return p;
}

CommandLine parse_ok(std::vector<std::string> args, Params& p) {
  auto cl = parse_command_line(args, p);
  EXPECT_TRUE(cl) << (cl ? "" : cl.error().message);
  return cl ? *cl : CommandLine{};
}

TEST(Params, DefaultsAreReturnedWhenNothingIsSet) {
  Params p = sample_params();
  EXPECT_TRUE(p.get_bool("enabled"));
  EXPECT_EQ(p.get_int("delay_ms"), 5);
  EXPECT_DOUBLE_EQ(p.get_double("gain"), 0.5);
  EXPECT_EQ(p.get_string("mode"), "fast");
  EXPECT_EQ(p.get_int_list("ids"), (std::vector<std::int64_t>{1, 2}));
  EXPECT_TRUE(p.get_double_list("weights").empty());
  EXPECT_FALSE(p.is_set("delay_ms"));
}

TEST(Params, EveryTypeParsesFromTheCommandLine) {
  Params p = sample_params();
  parse_ok({"node", "--param", "enabled=false", "--param=delay_ms=42", "--param", "gain=2",
            "--param", "mode=slow", "--param", "ids=[3, 4,5]", "--param", "weights=0.25,1e-3",
            "--param", "names=[\"x,y\", z]"},
           p);
  EXPECT_FALSE(p.get_bool("enabled"));
  EXPECT_EQ(p.get_int("delay_ms"), 42);
  EXPECT_DOUBLE_EQ(p.get_double("gain"), 2.0);
  EXPECT_EQ(p.get_string("mode"), "slow");
  EXPECT_EQ(p.get_int_list("ids"), (std::vector<std::int64_t>{3, 4, 5}));
  EXPECT_EQ(p.get_double_list("weights"), (std::vector<double>{0.25, 1e-3}));
  EXPECT_EQ(p.get_string_list("names"), (std::vector<std::string>{"x,y", "z"}));
  EXPECT_TRUE(p.is_set("delay_ms"));
}

TEST(Params, EmptyListParses) {
  Params p = sample_params();
  parse_ok({"node", "--param", "ids=[]"}, p);
  EXPECT_TRUE(p.get_int_list("ids").empty());
}

TEST(Params, UnknownParameterIsAnErrorNamingIt) {
  Params p = sample_params();
  auto cl = parse_command_line({"node", "--param", "dleay_ms=3"}, p);
  ASSERT_FALSE(cl);
  EXPECT_EQ(cl.error().code, Error::kUnknownParam);
  EXPECT_NE(cl.error().message.find("dleay_ms"), std::string::npos);
}

TEST(Params, IllTypedValueIsAnErrorNamingTypeAndValue) {
  Params p = sample_params();
  auto cl = parse_command_line({"node", "--param", "delay_ms=3.5"}, p);
  ASSERT_FALSE(cl);
  EXPECT_EQ(cl.error().code, Error::kBadParam);
  EXPECT_NE(cl.error().message.find("int"), std::string::npos);
  EXPECT_NE(cl.error().message.find("3.5"), std::string::npos);
  EXPECT_EQ(p.get_int("delay_ms"), 5);
}

TEST(Params, OutOfRangeValueIsRejected) {
  Params p = sample_params();
  EXPECT_EQ(p.set_from_string("delay_ms", "101").error().code, Error::kBadParam);
  EXPECT_EQ(p.set_from_string("gain", "-1").error().code, Error::kBadParam);
  EXPECT_EQ(p.set_from_string("ids", "[1,10]").error().code, Error::kBadParam);
  EXPECT_EQ(p.set_from_string("mode", "medium").error().code, Error::kBadParam);
  EXPECT_EQ(p.set_from_string("enabled", "maybe").error().code, Error::kBadParam);
  EXPECT_TRUE(p.set_from_string("delay_ms", "100"));
}

TEST(Params, BadDeclarationIsReportedByTheParser) {
  Params p;
  p.declare_int("x", 200, "out of its own range", {0, 100});
  auto cl = parse_command_line({"node"}, p);
  ASSERT_FALSE(cl);
  EXPECT_NE(cl.error().message.find("x"), std::string::npos);
  Params dup;
  dup.declare_int("x", 1, "a").declare_bool("x", true, "b");
  EXPECT_FALSE(dup.declaration_error().empty());
}

TEST(Params, SchemaJsonFollowsTheContract) {
  Params p;
  p.declare_int("delay_ms", 0, "delay \"quoted\"", {0, 10000}).declare_bool("on", false, "b");
  p.declare_double_list("k", {1.5, 2}, "list");
  EXPECT_EQ(p.schema_json("relay"),
            "{\"node\":\"relay\",\"params\":["
            "{\"name\":\"delay_ms\",\"type\":\"int\",\"default\":0,\"min\":0,\"max\":10000,"
            "\"doc\":\"delay \\\"quoted\\\"\"},"
            "{\"name\":\"on\",\"type\":\"bool\",\"default\":false,\"min\":null,\"max\":null,"
            "\"doc\":\"b\"},"
            "{\"name\":\"k\",\"type\":\"double_list\",\"default\":[1.5,2],\"min\":null,"
            "\"max\":null,\"doc\":\"list\"}]}");
}

TEST(Params, HelpListsTypesDefaultsRangesAndDocs) {
  Params p = sample_params();
  std::string h = p.help_text();
  EXPECT_NE(h.find("delay_ms (int, default 5) range [0, 100]"), std::string::npos) << h;
  EXPECT_NE(h.find("turns it on"), std::string::npos);
  EXPECT_NE(h.find("one of fast|slow"), std::string::npos);
}

TEST(CommandLine, RuntimeFlagsAreParsedAndTheRestIsKept) {
  Params p = sample_params();
  auto cl = parse_ok({"/usr/bin/mynode", "--name", "cam0", "--ns", "stereo/", "--remap",
                      "in:=/camera/left/image", "--offline", "file.mcap"},
                     p);
  EXPECT_EQ(cl.exec_name, "mynode");
  EXPECT_EQ(cl.name.value_or(""), "cam0");
  EXPECT_EQ(cl.ns.value_or(""), "/stereo");
  ASSERT_EQ(cl.remaps.size(), 1u);
  EXPECT_EQ(cl.remaps[0].from, "in");
  EXPECT_EQ(cl.remaps[0].to, "/camera/left/image");
  EXPECT_EQ(cl.rest, (std::vector<std::string>{"--offline", "file.mcap"}));
}

TEST(CommandLine, HelpAndSchemaWorkEvenWithBadParams) {
  Params p = sample_params();
  auto cl = parse_ok({"node", "--param", "nope=1", "--params-schema"}, p);
  EXPECT_TRUE(cl.params_schema);
}

TEST(CommandLine, FlagWithoutValueAndBadRemapAreErrors) {
  Params p = sample_params();
  EXPECT_FALSE(parse_command_line({"node", "--param"}, p));
  EXPECT_FALSE(parse_command_line({"node", "--remap", "a=b"}, p));
  EXPECT_FALSE(parse_command_line({"node", "--name", "a/b"}, p));
}

TEST(StartNode, HelpExitsZeroWithoutANode) {
  const char* argv[] = {"relay", "--help"};
  testing::internal::CaptureStdout();
  Started s = start_node(2, argv, "relay", Params{});
  std::string out = testing::internal::GetCapturedStdout();
  EXPECT_EQ(s.node, nullptr);
  EXPECT_EQ(s.exit_code, 0);
  EXPECT_NE(out.find("use_sim_time (bool, default false)"), std::string::npos) << out;
}

TEST(StartNode, UnknownParamExitsTwo) {
  const char* argv[] = {"relay", "--param", "x=1"};
  testing::internal::CaptureStderr();
  Started s = start_node(3, argv, "relay", Params{});
  std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(s.node, nullptr);
  EXPECT_EQ(s.exit_code, 2);
  EXPECT_NE(err.find("unknown parameter 'x'"), std::string::npos) << err;
}

TEST(StartNode, UnknownArgumentExitsTwoUnlessAllowed) {
  const char* argv[] = {"relay", "--offline"};
  testing::internal::CaptureStderr();
  Started s = start_node(2, argv, "relay", Params{});
  testing::internal::GetCapturedStderr();
  EXPECT_EQ(s.exit_code, 2);
}

TEST(StartNode, ExtraArgumentsReachTheNodeWhenAllowed) {
  setenv("ARGRAPH_GRAPH", ("nodeut_start" + std::to_string(getpid())).c_str(), 1);
  const char* argv[] = {"player", "--offline", "x.mcap", "--param", "gain=3", "--name", "p1"};
  Params p;
  p.declare_double("gain", 1.0, "gain");
  StartOptions so;
  so.allow_extra_args = true;
  so.node.status_period = std::chrono::milliseconds(0);
  so.node.handle_signals = false;
  Started s = start_node(7, argv, "player", std::move(p), {}, so);
  ASSERT_NE(s.node, nullptr);
  EXPECT_EQ(s.rest, (std::vector<std::string>{"--offline", "x.mcap"}));
  EXPECT_EQ(s.node->fully_qualified_name(), "/p1");
  EXPECT_DOUBLE_EQ(s.node->params().get_double("gain"), 3.0);
  EXPECT_FALSE(s.node->params().get_bool("use_sim_time"));
}

}  // namespace
}  // namespace argraph::node

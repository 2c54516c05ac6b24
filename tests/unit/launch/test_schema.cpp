// Parameter schemas: parsing the --params-schema JSON, probing executables, value checks.
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include <argraph/launch/schema.h>

namespace argraph::launch {
namespace {
namespace fs = std::filesystem;

TEST(ParseNodeSchema, ReadsCompactJsonWithTypesBoundsAndDefaults) {
  auto s = parse_node_schema(
      R"({"node":"relay","params":[{"name":"rate","type":"int","default":30,"min":1,"max":240,)"
      R"("doc":"frames per second"},{"name":"topics","type":"string_list","default":["/a","/b"]}]})");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->node, "relay");
  ASSERT_EQ(s->params.size(), 2u);
  EXPECT_EQ(s->params[0].type, ParamType::kInt);
  EXPECT_EQ(s->params[0].default_value, "30");
  EXPECT_EQ(s->params[0].min, 1.0);
  EXPECT_EQ(s->params[0].max, 240.0);
  EXPECT_EQ(s->params[0].doc, "frames per second");
  EXPECT_EQ(s->params[1].type, ParamType::kStringList);
  EXPECT_EQ(s->params[1].default_value, "[/a,/b]");
  EXPECT_EQ(s->names(), "rate, topics");
}

TEST(ParseNodeSchema, RejectsUnknownTypesAndMissingFields) {
  auto bad_type = parse_node_schema(R"({"node":"x","params":[{"name":"a","type":"float"}]})");
  ASSERT_FALSE(bad_type);
  EXPECT_NE(bad_type.error().message.find("unknown type 'float'"), std::string::npos);
  EXPECT_FALSE(parse_node_schema(R"({"node":"x"})"));
  EXPECT_FALSE(parse_node_schema(R"({"node":"x","params":[{"type":"int"}]})"));
  EXPECT_FALSE(parse_node_schema("not json {"));
  EXPECT_FALSE(parse_node_schema(
      R"({"node":"x","params":[{"name":"a","type":"int"},{"name":"a","type":"int"}]})"));
}

TEST(CheckScalar, AcceptsValidValuesAndNamesWhatWasExpected) {
  ParamSpec rate{"rate", ParamType::kInt, "", 1, 100, {}, ""};
  EXPECT_EQ(*check_scalar(rate, ParamType::kInt, "42"), "42");
  EXPECT_EQ(check_scalar(rate, ParamType::kInt, "4.2").error().message, "expected int, got '4.2'");
  EXPECT_EQ(check_scalar(rate, ParamType::kInt, "0").error().message,
            "0 is out of range (expected 1 <= rate <= 100)");
  ParamSpec gain{"gain", ParamType::kDouble, "", {}, 2.5, {}, ""};
  EXPECT_EQ(*check_scalar(gain, ParamType::kDouble, "-1e3"), "-1e3");
  EXPECT_EQ(check_scalar(gain, ParamType::kDouble, "3").error().message,
            "3 is out of range (expected gain <= 2.5)");
  EXPECT_FALSE(check_scalar(gain, ParamType::kDouble, "nan"));
  EXPECT_FALSE(check_scalar(gain, ParamType::kDouble, "0x10"));
  ParamSpec flag{"flag", ParamType::kBool, "", {}, {}, {}, ""};
  EXPECT_EQ(*check_scalar(flag, ParamType::kBool, "True"), "true");
  EXPECT_EQ(check_scalar(flag, ParamType::kBool, "yes").error().message,
            "expected bool (true or false), got 'yes'");
}

TEST(CheckScalar, StringWithChoicesAcceptsOnlyThose) {
  ParamSpec level{"level", ParamType::kString, "", {}, {}, {"info", "warn"}, ""};
  EXPECT_EQ(*check_scalar(level, ParamType::kString, "warn"), "warn");
  EXPECT_EQ(check_scalar(level, ParamType::kString, "loud").error().message,
            "expected one of: 'info', 'warn', got 'loud'");
}

TEST(ParseNodeSchema, ReadsChoicesAndNullBounds) {
  auto s = parse_node_schema(
      R"({"node":"n","params":[{"name":"level","type":"string","default":"","min":null,)"
      R"("max":null,"choices":["","info"]}]})");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_FALSE(s->params[0].min.has_value());
  EXPECT_EQ(s->params[0].choices, (std::vector<std::string>{"", "info"}));
}

TEST(ParamTypeNames, RoundTrip) {
  for (auto t : {ParamType::kBool, ParamType::kInt, ParamType::kDouble, ParamType::kString,
                 ParamType::kIntList, ParamType::kDoubleList, ParamType::kStringList}) {
    EXPECT_EQ(param_type_from_name(param_type_name(t)), t);
  }
  EXPECT_FALSE(param_type_from_name("float"));
  EXPECT_EQ(element_type(ParamType::kDoubleList), ParamType::kDouble);
}

class ProbeSchema : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/argraph_schema_test_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string script(const std::string& name, const std::string& body) {
    std::string p = dir_ + "/" + name;
    std::ofstream(p) << "#!/bin/sh\n" << body << "\n";
    fs::permissions(p, fs::perms::owner_all);
    return p;
  }
  std::string dir_;
};

TEST_F(ProbeSchema, RunsTheExecutableWithParamsSchemaAndParsesItsOutput) {
  auto p = script("node", R"([ "$1" = --params-schema ] || exit 9
echo '{"node":"n","params":[{"name":"k","type":"bool"}]}')");
  auto s = probe_schema(p, 10);
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->params.size(), 1u);
  EXPECT_EQ(s->params[0].type, ParamType::kBool);
}

TEST_F(ProbeSchema, NonZeroExitIsReportedWithTheLastStderrLine) {
  auto p = script("node", "echo 'unknown option --params-schema' >&2\nexit 3");
  auto s = probe_schema(p, 10);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, SchemaError::kFailed);
  EXPECT_EQ(s.error().message,
            "'" + p + " --params-schema' exited with code 3: unknown option --params-schema");
}

TEST_F(ProbeSchema, ExecutableThatHangsIsKilledAfterTheTimeout) {
  auto p = script("node", "exec sleep 30");
  auto s = probe_schema(p, 0.3);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, SchemaError::kTimeout);
}

TEST_F(ProbeSchema, GarbageOutputIsInvalid) {
  auto p = script("node", "echo hello");
  auto s = probe_schema(p, 10);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, SchemaError::kInvalid);
}

}  // namespace
}  // namespace argraph::launch

#include <gtest/gtest.h>

#include <argraph/node/names.h>

namespace argraph::node {
namespace {

std::string resolved(std::string_view name, std::string_view ns = "/",
                     const std::vector<Remap>& remaps = {}) {
  auto r = resolve_topic(name, ns, "relay", remaps);
  return r ? *r : "ERROR: " + r.error().message;
}

TEST(Names, AbsoluteNamesAreKept) { EXPECT_EQ(resolved("/camera/left/image", "/ns"), "/camera/left/image"); }

TEST(Names, RelativeNamesGoUnderTheNamespace) {
  EXPECT_EQ(resolved("image"), "/image");
  EXPECT_EQ(resolved("left/image", "/stereo"), "/stereo/left/image");
}

TEST(Names, PrivateNamesGoUnderTheNodeName) {
  EXPECT_EQ(resolved("~/debug", "/stereo"), "/stereo/relay/debug");
  EXPECT_EQ(resolved("~debug"), "/relay/debug");
}

TEST(Names, RemapReplacesAMatchingTopic) {
  std::vector<Remap> r{{"in", "/camera/left/image"}, {"/a", "b"}};
  EXPECT_EQ(resolved("in", "/", r), "/camera/left/image");
  EXPECT_EQ(resolved("/in", "/", r), "/camera/left/image");  // from is resolved too
  EXPECT_EQ(resolved("/a", "/ns", r), "/ns/b");             // to is resolved in the ns
  EXPECT_EQ(resolved("out", "/", r), "/out");
}

TEST(Names, FirstMatchingRemapWins) {
  std::vector<Remap> r{{"in", "/one"}, {"in", "/two"}};
  EXPECT_EQ(resolved("in", "/", r), "/one");
}

TEST(Names, InvalidNamesAreErrors) {
  for (const char* bad : {"", "a//b", "a/", "a b", "/", "a-b"}) {
    EXPECT_FALSE(resolve_topic(bad, "/", "relay", {})) << bad;
  }
}

TEST(Names, NamespacesAreNormalised) {
  EXPECT_EQ(*normalize_namespace(""), "/");
  EXPECT_EQ(*normalize_namespace("cam/"), "/cam");
  EXPECT_FALSE(normalize_namespace("c am"));
  EXPECT_EQ(fully_qualified("/", "relay"), "/relay");
  EXPECT_EQ(fully_qualified("/cam", "relay"), "/cam/relay");
}

TEST(Names, RemapRuleSyntax) {
  auto r = parse_remap("in:=/x");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->from, "in");
  EXPECT_EQ(r->to, "/x");
  EXPECT_FALSE(parse_remap("in=/x"));
  EXPECT_FALSE(parse_remap(":=/x"));
  EXPECT_FALSE(parse_remap("in:="));
}

}  // namespace
}  // namespace argraph::node

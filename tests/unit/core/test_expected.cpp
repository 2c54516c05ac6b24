#include <gtest/gtest.h>

#include <argraph/core/expected.h>

namespace argraph {
namespace {

enum class Code { kBad };

Result<int, Code> parse(bool ok) {
  if (!ok) return fail(Code::kBad, "input was bad");
  return 42;
}

TEST(Expected, ValueIsReturnedOnSuccess) {
  auto r = parse(true);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 42);
}

TEST(Expected, ErrorCarriesCodeAndMessage) {
  auto r = parse(false);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Code::kBad);
  EXPECT_EQ(r.error().message, "input was bad");
}

TEST(Expected, VoidResultReportsFailure) {
  Result<void, Code> ok;
  EXPECT_TRUE(ok);
  Result<void, Code> bad = fail(Code::kBad, "x");
  EXPECT_FALSE(bad);
  EXPECT_EQ(bad.error().message, "x");
}

TEST(ExpectedDeathTest, ValueOfErrorAborts) {
  auto r = parse(false);
  EXPECT_DEATH((void)r.value(), "value\\(\\) on an error");
}

}  // namespace
}  // namespace argraph

#include <gtest/gtest.h>

#include <argraph/render/egl_context.h>

namespace argraph::render {
namespace {

TEST(EglContext, CreatesHeadlessCoreContextAndReportsItsChoice) {
  auto ctx = EglContext::create();
  ASSERT_TRUE(ctx) << ctx.error().message;
  const ContextInfo& info = ctx->info();
  EXPECT_TRUE(info.platform == "device" || info.platform == "surfaceless") << info.platform;
  EXPECT_FALSE(info.gl_renderer.empty());
  EXPECT_NE(info.gl_version.find("4."), std::string::npos) << info.gl_version;
  EXPECT_NE(info.summary().find(info.gl_renderer), std::string::npos);
  std::printf("%s\n", info.summary().c_str());
}

TEST(EglContext, SurfacelessPlatformRendersOnTheCpu) {
  EglOptions options;
  options.platform = EglPlatform::kSurfaceless;
  auto ctx = EglContext::create(options);
  ASSERT_TRUE(ctx) << ctx.error().message;
  EXPECT_EQ(ctx->info().platform, "surfaceless");
  EXPECT_TRUE(ctx->make_current());
}

TEST(EglContext, TwoContextsLiveSideBySide) {
  auto a = EglContext::create();
  auto b = EglContext::create();
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(a->make_current());
  EXPECT_TRUE(b->make_current());
}

}  // namespace
}  // namespace argraph::render

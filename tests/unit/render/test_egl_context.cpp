#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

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

// llvmpipe reads LP_NUM_THREADS once per process, so each of these runs in a fresh process
// (a "threadsafe" death test re-executes the test binary for its statement).
bool check(bool ok, const std::string& what) {
  if (!ok) std::fprintf(stderr, "failed: %s\n", what.c_str());
  return ok;
}
std::string env_threads() {
  const char* v = std::getenv("LP_NUM_THREADS");
  return v ? v : "<unset>";
}

TEST(EglContextDeathTest, ExplicitLlvmpipeThreadCountIsSetAndReported) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        setenv("LP_NUM_THREADS", "5", 1);  // an explicit count overrides the environment
        EglOptions options;
        options.platform = EglPlatform::kSurfaceless;
        options.llvmpipe_threads = 1;
        auto a = EglContext::create(options);
        bool ok = check(bool(a), "create");
        ok = ok && check(env_threads() == "1", "LP_NUM_THREADS is " + env_threads());
        const std::string note = a ? a->info().llvmpipe_threads : "";
        ok = ok && check(note.find("LP_NUM_THREADS=1 set by argraph") != std::string::npos, note);
        ok = ok && check(a->info().summary().find("llvmpipe threads: " + note) != std::string::npos,
                         a->info().summary());
        // Too late for another count: kept, and said so.
        options.llvmpipe_threads = 3;
        auto b = EglContext::create(options);
        ok = ok && check(bool(b), "second create");
        const std::string later = b ? b->info().llvmpipe_threads : "";
        ok = ok && check(later.find("3 asked for now is not applied") != std::string::npos, later);
        ok = ok && check(env_threads() == "1", "LP_NUM_THREADS is " + env_threads());
        std::exit(ok ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST(EglContextDeathTest, AutoLlvmpipeThreadsKeepsTheEnvironmentsCount) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        setenv("LP_NUM_THREADS", "1", 1);
        EglOptions options;
        options.platform = EglPlatform::kSurfaceless;
        auto a = EglContext::create(options);
        bool ok = check(bool(a), "create");
        const std::string note = a ? a->info().llvmpipe_threads : "";
        ok = ok && check(note == "LP_NUM_THREADS=1 from the environment", note);
        ok = ok && check(env_threads() == "1", "LP_NUM_THREADS is " + env_threads());
        std::exit(ok ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST(EglContextDeathTest, AutoLlvmpipeThreadsIsZeroOnTwoCpusElseMesasDefault) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        unsetenv("LP_NUM_THREADS");
        EglOptions options;
        options.platform = EglPlatform::kSurfaceless;
        auto a = EglContext::create(options);
        bool ok = check(bool(a), "create");
        const std::string note = a ? a->info().llvmpipe_threads : "";
        if (std::thread::hardware_concurrency() <= 2) {
          ok = ok && check(env_threads() == "0", "LP_NUM_THREADS is " + env_threads());
          const std::string expected =
              "LP_NUM_THREADS=0 set by argraph (EglOptions::llvmpipe_threads auto";
          ok = ok && check(note.find(expected) == 0, note);
        } else {
          ok = ok && check(env_threads() == "<unset>", "LP_NUM_THREADS is " + env_threads());
          ok = ok && check(note.find("Mesa's default") == 0, note);
        }
        std::exit(ok ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST(EglContext, LlvmpipeThreadCountOutOfRangeIsRefused) {
  EglOptions options;
  options.llvmpipe_threads = 33;
  auto ctx = EglContext::create(options);
  ASSERT_FALSE(ctx);
  EXPECT_EQ(ctx.error().code, RenderError::kInvalidArgument);
  EXPECT_NE(ctx.error().message.find("llvmpipe_threads 33"), std::string::npos)
      << ctx.error().message;
  options.llvmpipe_threads = -3;
  EXPECT_FALSE(EglContext::create(options));
}

}  // namespace
}  // namespace argraph::render

// The real GigE Vision stack: Aravis's fake GV camera process on the loopback interface.
#include <gtest/gtest.h>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <thread>

#include <argraph/camera/source.h>

extern char** environ;

namespace argraph::camera {
namespace {

using namespace std::chrono_literals;

class FakeGvCamera {
 public:
  explicit FakeGvCamera(const char* serial) {
    const char* argv[] = {"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", serial, nullptr};
    if (posix_spawnp(&pid_, argv[0], nullptr, nullptr, const_cast<char**>(argv), environ) != 0) {
      pid_ = -1;
    }
    std::this_thread::sleep_for(1s);  // let it bind its GVCP port
  }
  ~FakeGvCamera() { kill(SIGKILL); }
  void kill(int sig) {
    if (pid_ > 0) {
      ::kill(pid_, sig);
      waitpid(pid_, nullptr, 0);
      pid_ = -1;
    }
  }
  bool running() const { return pid_ > 0; }

 private:
  pid_t pid_ = -1;
};

// Opens the camera, retrying while the freshly started fake camera is not answering yet
// (its GVCP port can take a moment on a loaded machine).
CameraResult<std::unique_ptr<Source>> open_when_ready(const std::string& spec,
                                                      const SourceOptions& o) {
  auto src = open_source(spec, o);
  for (int i = 0; i < 20 && !src; ++i) {
    std::this_thread::sleep_for(500ms);
    src = open_source(spec, o);
  }
  return src;
}

TEST(FakeGvCamera, HundredFramesThroughGigEVisionWithRisingTimestamps) {
  FakeGvCamera cam("GV01");
  ASSERT_TRUE(cam.running()) << "arv-fake-gv-camera-0.8 (aravis-tools) did not start";
  SourceOptions o;
  o.frame_rate_hz = 50;
  auto src = open_when_ready("aravis:Aravis-Fake-GV01", o);
  ASSERT_TRUE(src) << src.error().message;
  std::int64_t last_stamp = 0;
  std::uint64_t last_device = 0;
  int frames = 0;
  for (int i = 0; i < 400 && frames < 100; ++i) {
    auto r = (*src)->grab(2000ms, [&](std::span<const FrameView> v) {
      EXPECT_EQ(v[0].width_px, 512);
      EXPECT_EQ(v[0].height_px, 512);
      EXPECT_GE(v[0].bytes, 512u * 512);
      EXPECT_GT(v[0].stamp_ns, last_stamp);
      if (v[0].device_timestamp_ns) {
        EXPECT_GT(v[0].device_timestamp_ns, last_device);
      }
      last_stamp = v[0].stamp_ns;
      last_device = v[0].device_timestamp_ns;
      // The fake camera's test pattern is not a flat image.
      bool varies = false;
      for (int k = 1; k < 512 && !varies; ++k) varies = v[0].data[k] != v[0].data[0];
      EXPECT_TRUE(varies);
    });
    if (r) ++frames;
  }
  EXPECT_EQ(frames, 100);
}

TEST(FakeGvCamera, LossIsReportedAndStreamingResumesWithANewCamera) {
  auto cam = std::make_unique<FakeGvCamera>("GV02");
  ASSERT_TRUE(cam->running());
  SourceOptions o;
  o.frame_rate_hz = 50;
  o.max_backoff = 500ms;
  auto src = open_when_ready("aravis:Aravis-Fake-GV02", o);
  ASSERT_TRUE(src) << src.error().message;
  int before = 0;
  for (int i = 0; i < 100 && before < 10; ++i) {
    if ((*src)->grab(2000ms, [](auto) {})) ++before;
  }
  ASSERT_EQ(before, 10);

  cam->kill(SIGKILL);
  bool lost = false;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (!lost && std::chrono::steady_clock::now() < deadline) {
    auto r = (*src)->grab(500ms, [](auto) {});
    if (!r && r.error().code == CameraError::kLost) lost = true;
  }
  EXPECT_TRUE(lost) << "the source never reported the camera as lost";

  cam = std::make_unique<FakeGvCamera>("GV02");
  int after = 0;
  const auto deadline2 = std::chrono::steady_clock::now() + 60s;
  while (after < 10 && std::chrono::steady_clock::now() < deadline2) {
    if ((*src)->grab(500ms, [](auto) {})) ++after;
  }
  EXPECT_EQ(after, 10) << "streaming did not resume after the camera came back";
}

}  // namespace
}  // namespace argraph::camera

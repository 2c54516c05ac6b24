// launch/live.yaml as a user runs it: Aravis's fake GigE Vision camera -> camera_grabber ->
// tracker -> occlusion_renderer (with scenario's virtual cubes), started by `argraph launch`;
// composites reach a subscriber, SIGTERM stops the graph with exit code 0 and no segment of
// the graph is left on /dev/shm.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>

#include <argraph/convert/convert.h>

#include "../launch/launcher_process.h"
#include "pipeline_testing.h"

namespace argraph {
namespace {

using namespace std::chrono_literals;
using namespace pipeline_testing;
using launch::testing::LauncherProcess;

struct Counted {
  int composites = 0;
  int keys_with_objects = 0;
  bool sizes_ok = true;
};

TEST(LivePipeline, FakeGigECameraFramesComeOutCompositedAndSigtermStopsCleanly) {
  const std::string graph = unique_graph("live");
  const std::string serial = "PL" + std::to_string(getpid() % 100000);
  auto camera = start_fake_camera(serial);
  ASSERT_GT(camera->pid, 0);
  GraphEnv env(graph);
  Counted got;
  {
    auto n = make_node(graph, "live_probe");
    ASSERT_TRUE(n);
    auto composite = n->subscribe<foxglove::RawImage>(
        "/render/composite", [&](const foxglove::RawImage& m, const bus::Sample&) {
          got.sizes_ok = got.sizes_ok && m.width() == 512 && m.height() == 512 &&
                         m.encoding()->str() == "bgr8" && m.data()->size() == 512u * 512 * 3;
          ++got.composites;
        });
    auto key = n->subscribe<foxglove::RawImage>(
        "/render/key", [&](const foxglove::RawImage& m, const bus::Sample&) {
          const auto* d = m.data();
          if (d && std::any_of(d->begin(), d->end(), [](std::uint8_t v) { return v > 0; }))
            ++got.keys_with_objects;
        });
    ASSERT_TRUE(composite && key);

    LauncherProcess l({source_path("launch/live.yaml"), "source:=aravis:Aravis-Fake-" + serial,
                       "scene:=" + source_path("launch/live/floating_cubes.yaml")});
    const auto deadline = std::chrono::steady_clock::now() + 120s;
    while (got.composites < 20 && std::chrono::steady_clock::now() < deadline) {
      (void)n->spin_once(50ms);
      l.wait_for("$^", 0.02);  // keep reading the launcher's output (its pipe must not fill)
    }
    EXPECT_GE(got.composites, 20) << l.output();
    EXPECT_TRUE(got.sizes_ok);
    EXPECT_GE(got.keys_with_objects, 1) << "the scene's cubes were never drawn";
    expect_clean_stop(l);
  }  // the probe node closes its segments here
  expect_no_segments_left(graph);
}

// launch/live_stereo.yaml with two cameras: each camera_grabber opens Aravis's in-process
// fake camera (two fake GigE cameras on one loopback address disturb each other), the free
// running pair is matched by stamp, and composites of the rectified left image come out.
TEST(LivePipeline, StereoLaunchFileWithTwoFakeCamerasCompositesTheRectifiedLeftImage) {
  const std::string graph = unique_graph("lstereo");
  GraphEnv env(graph);
  int composites = 0, depths = 0;
  {
    auto n = make_node(graph, "live_stereo_probe");
    ASSERT_TRUE(n);
    auto composite = n->subscribe<foxglove::RawImage>(
        "/render/composite", [&](const foxglove::RawImage&, const bus::Sample&) { ++composites; });
    auto depth = n->subscribe<foxglove::RawImage>(
        "/stereo/depth", [&](const foxglove::RawImage& m, const bus::Sample&) {
          EXPECT_EQ(m.encoding()->str(), "32FC1");
          ++depths;
        });
    ASSERT_TRUE(composite && depth);
    LauncherProcess l({source_path("launch/live_stereo.yaml"), "left:=aravis:Fake_1",
                       "right:=aravis:Fake_1", "rate:=10", "stamp_tolerance_ms:=60",
                       "scene:=" + source_path("launch/live/floating_cubes.yaml")});
    const auto deadline = std::chrono::steady_clock::now() + 120s;
    while ((composites < 10 || depths < 10) && std::chrono::steady_clock::now() < deadline) {
      (void)n->spin_once(50ms);
      l.wait_for("$^", 0.02);
    }
    EXPECT_GE(depths, 10) << l.output();
    EXPECT_GE(composites, 10) << l.output();
    expect_clean_stop(l);
  }
  expect_no_segments_left(graph);
}

}  // namespace
}  // namespace argraph

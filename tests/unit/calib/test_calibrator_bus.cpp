// `calibrator node` as a process: a trigger, then synthetic ChArUco images of a known camera
// in; a latched calibration with that camera's focal length out.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <vector>

#include <argraph/calib/synthetic.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/Clock_generated.h>
#include <argraph/node/node.h>

#include "../../support/graph_process.h"

#include "synthetic_points.h"


namespace argraph::calib {
namespace {

using namespace std::chrono_literals;


TEST(CalibratorNode, TriggeredCollectionPublishesTheCalibrationLatched) {
  const std::string graph = "calibnode" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  MarkerScene scene;
  MarkerObject o;
  o.kind = MarkerObjectKind::kCharuco;
  o.squares_x = 5;
  o.squares_y = 7;
  o.square_m = 0.04;
  o.marker_m = 0.02;
  o.T_world_object = testing::make_pose(M_PI, 0, 0, -0.1, 0.14, 0);
  scene.objects.push_back(o);
  std::vector<cv::Mat> images;
  const Eigen::Vector3d eyes[] = {{0, 0, 0.5},       {0.25, 0.1, 0.45},  {-0.25, -0.1, 0.45}, {0.1, -0.25, 0.5},
                                  {-0.1, 0.25, 0.5}, {0.3, -0.2, 0.4},   {-0.3, 0.2, 0.45},   {0.0, 0.3, 0.4}};
  for (int k = 0; k < 8; ++k) {
    auto img = render_marker_scene(scene, cam, testing::look_at(eyes[k], {0, 0, 0}, 0.3 * k).inverse());
    ASSERT_TRUE(img) << img.error().message;
    images.push_back(*img);
  }
  test_support::GraphProcess calibrator(
      {std::string(ARGRAPH_BIN_DIR) + "/calibrator", "node", "--param", "board=charuco:5x7:0.04:0.02", "--param",
       "trigger=/calibrator/start", "--param", "views=8", "--param", "min_interval_ms=0"},
      graph);
  ASSERT_GT(calibrator.pid(), 0);
  auto made = test_support::make_test_node(graph, "calibrator_test", "off");
  ASSERT_TRUE(made);
  node::Node& n = *made;
  bus::TopicOptions big;
  big.slot_bytes = images[0].total() + (64 << 10);
  auto image_pub = n.advertise<foxglove::RawImage>("/camera/left/image", big);
  auto trigger_pub = n.advertise<argraph::Clock>("/calibrator/start");
  ASSERT_TRUE(image_pub && trigger_pub);
  std::optional<scene::CameraModel> got;
  node::SubscribeOptions latched;
  latched.bus.history = 1;
  auto sub = n.subscribe<foxglove::CameraCalibration>(
      "/camera/left/calibration",
      [&](const foxglove::CameraCalibration& m, const bus::Sample&) {
        auto c = convert::camera_model(m);
        if (c) got = *c;
      },
      latched);
  ASSERT_TRUE(sub);
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  auto last = std::chrono::steady_clock::now() - 1s;
  std::int64_t stamp = 1;
  size_t k = 0;
  bool triggered = false;
  while (std::chrono::steady_clock::now() < deadline && !got) {
    if (std::chrono::steady_clock::now() - last > 100ms) {
      last = std::chrono::steady_clock::now();
      if (!triggered && trigger_pub->subscriber_count() > 0 && image_pub->subscriber_count() > 0) {
        (void)trigger_pub->build_and_publish(stamp, [&](auto& b) { return argraph::CreateClock(b, stamp); });
        triggered = true;
      } else if (triggered) {
        ++stamp;
        (void)image_pub->build_and_publish(stamp, [&](auto& b) {
          return convert::build_image(b, images[k++ % images.size()], "mono8", "camera_left", stamp);
        });
      }
    }
    (void)n.spin_once(20ms);
  }
  calibrator.stop(SIGTERM);
  ASSERT_TRUE(got.has_value()) << "no calibration published";
  EXPECT_NEAR(got->fx(), 600, 6);
  EXPECT_NEAR(got->fy(), 600, 6);
  EXPECT_NEAR(got->cx(), 319.5, 5);
  EXPECT_EQ(got->width_px, 640);
}

}  // namespace
}  // namespace argraph::calib

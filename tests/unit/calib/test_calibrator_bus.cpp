// `calibrator node` as a process: a trigger, then synthetic ChArUco images of a known camera
// in; a latched calibration with that camera's focal length out.
#include <gtest/gtest.h>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <vector>

#include <argraph/calib/synthetic.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/Clock_generated.h>
#include <argraph/node/node.h>

#include "synthetic_points.h"

extern char** environ;

namespace argraph::calib {
namespace {

using namespace std::chrono_literals;

pid_t spawn_calibrator(const std::string& graph, std::vector<std::string> args) {
  std::string exe = std::string(ARGRAPH_BIN_DIR) + "/calibrator";
  args.insert(args.begin(), {exe, "node"});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e)
    if (std::string(*e).rfind("ARGRAPH_GRAPH=", 0) != 0) env_s.emplace_back(*e);
  env_s.push_back("ARGRAPH_GRAPH=" + graph);
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, exe.c_str(), nullptr, nullptr, argv.data(), envp.data()) != 0) return -1;
  return pid;
}

TEST(CalibratorNode, TriggeredCollectionPublishesTheCalibrationLatched) {
  const std::string graph = "calibnode" + std::to_string(getpid());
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
  const pid_t pid = spawn_calibrator(graph, {"--param", "board=charuco:5x7:0.04:0.02", "--param", "trigger=/calibrator/start",
                                             "--param", "views=8", "--param", "min_interval_ms=0"});
  ASSERT_GT(pid, 0);
  node::NodeOptions no;
  no.name = "calibrator_test";
  no.graph = graph;
  no.status_period = 0ms;
  no.handle_signals = false;
  no.log_level = "off";
  auto made = node::Node::create(no);
  ASSERT_TRUE(made) << made.error().message;
  node::Node& n = **made;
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
  ::kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(got.has_value()) << "no calibration published";
  EXPECT_NEAR(got->fx(), 600, 6);
  EXPECT_NEAR(got->fy(), 600, 6);
  EXPECT_NEAR(got->cx(), 319.5, 5);
  EXPECT_EQ(got->width_px, 640);
}

}  // namespace
}  // namespace argraph::calib

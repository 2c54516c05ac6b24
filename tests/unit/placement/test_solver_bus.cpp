// placement_solver in bus mode as a process: depth, calibration and a request in; a result
// and the object's pose on /tf out.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/PlacementRequest_generated.h>
#include <argraph/msgs/PlacementResult_generated.h>
#include <argraph/node/node.h>

#include "../../support/graph_process.h"

#include "scenes.h"


namespace argraph::placement {
namespace {

using namespace std::chrono_literals;
using namespace testing;

// placement_solver on `graph`, stopped with SIGTERM at the end of the test.
struct Child : test_support::GraphProcess {
  explicit Child(const std::string& graph)
      : GraphProcess({std::string(ARGRAPH_BIN_DIR) + "/placement_solver"}, graph) {}
  ~Child() { stop(SIGTERM); }
};

TEST(PlacementSolverBus, RequestOnTheBusGetsARestPoseResultAndATransform) {
  const std::string graph = "placebus" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  Child solver(graph);
  ASSERT_GT(solver.pid(), 0);
  auto made = test_support::make_test_node(graph, "placement_test", "off");
  ASSERT_TRUE(made);
  node::Node& n = *made;

  const Pinhole cam = test_camera();
  const double pitch = deg(45);
  const Plane floor = floor_plane(pitch, 1.0);
  const cv::Mat depth = render(cam, floor);
  bus::TopicOptions big;
  big.slot_bytes = depth.total() * 4 + (64 << 10);
  auto depth_pub = n.advertise<foxglove::RawImage>("/stereo/depth", big);
  ASSERT_TRUE(depth_pub) << depth_pub.error().message;
  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  auto cal_pub = n.advertise<foxglove::CameraCalibration>("/stereo/calibration", latched);
  auto req_pub = n.advertise<argraph::PlacementRequest>("/placement/request");
  ASSERT_TRUE(cal_pub && req_pub);

  int results = 0, transforms = 0;
  argraph::PlacementStatus status = argraph::PlacementStatus::INVALID_REQUEST;
  Eigen::Vector3d rest = Eigen::Vector3d::Zero();
  std::string message, child;
  auto res_sub = n.subscribe<argraph::PlacementResult>(
      "/placement/result", [&](const argraph::PlacementResult& m, const bus::Sample&) {
        ++results;
        status = m.status();
        message = m.message() ? m.message()->str() : "";
        if (m.pose()) rest = Eigen::Vector3d(m.pose()->translation().x(), m.pose()->translation().y(), m.pose()->translation().z());
      });
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>("/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample&) {
    ++transforms;
    if (m.transforms() && m.transforms()->size() == 1 && m.transforms()->Get(0)->child_frame_id()) {
      child = m.transforms()->Get(0)->child_frame_id()->str();
    }
  });
  ASSERT_TRUE(res_sub && tf_sub);

  const scene::CameraModel model = scene::CameraModel::pinhole(cam.width_px, cam.height_px, cam.fx, cam.fy, cam.cx, cam.cy);
  const Eigen::Vector3d c = Eigen::Vector3d(0, 0, 1.0 / std::sin(pitch)) + up_camera(pitch) * 0.2;
  const Eigen::Quaterniond q(R_camera_level(pitch));
  const argraph::Transform start(argraph::Vec3(c.x(), c.y(), c.z()), q.x(), q.y(), q.z(), q.w());
  const argraph::Vec3 box(0.2, 0.2, 0.2);
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  auto last_send = std::chrono::steady_clock::now() - 1s;
  // Keep sending (the solver may still be starting) until a RESTED result comes back.
  while (std::chrono::steady_clock::now() < deadline && status != argraph::PlacementStatus::RESTED) {
    if (std::chrono::steady_clock::now() - last_send > 300ms) {
      last_send = std::chrono::steady_clock::now();
      (void)cal_pub->build_and_publish(1, [&](auto& b) { return convert::build_calibration(b, model, 1); });
      (void)depth_pub->build_and_publish(2, [&](auto& b) { return convert::build_image(b, depth, "32FC1", "camera_left", 2); });
      (void)req_pub->build_and_publish(3, [&](auto& b) {
        return argraph::CreatePlacementRequest(b, 3, b.CreateString("cube"), &box, 0, &start);
      });
    }
    (void)n.spin_once(20ms);
  }
  ASSERT_EQ(status, argraph::PlacementStatus::RESTED) << results << " results, last: " << message;
  EXPECT_NEAR(floor.Distance(rest), 0.1, 0.004);
  const auto tf_deadline = std::chrono::steady_clock::now() + 5s;
  while (transforms == 0 && std::chrono::steady_clock::now() < tf_deadline) (void)n.spin_once(20ms);
  EXPECT_GT(transforms, 0);
  EXPECT_EQ(child, "cube");
}

}  // namespace
}  // namespace argraph::placement

// nodes/stereo_depth in bus mode: calibration and image pairs in, depth and mesh out.

#include <chrono>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <argraph/convert/convert.h>
#include <argraph/msgs/DepthMesh_generated.h>
#include <argraph/node/node.h>

#include "../../support/graph_process.h"

#include "synthetic.h"


namespace argraph::stereo {
namespace {

using namespace std::chrono_literals;

using Child = test_support::GraphProcess;

scene::CameraModel rectified(bool right) {
  scene::CameraModel c = scene::CameraModel::pinhole(320, 240, 500, 500, 160, 120);
  c.frame_id = right ? "camera_right" : "camera_left";
  c.P = {500, 0, 160, right ? -500 * 0.1 : 0.0, 0, 500, 120, 0, 0, 0, 1, 0};
  return c;
}

TEST(StereoDepthBus, PairsBecomeDepthAndMeshWithTheCaptureStamp) {
  const std::string graph = "stereo_bus_" + std::to_string(::getpid());
  auto made = test_support::make_test_node(graph, "stereo_depth_test");
  ASSERT_TRUE(made);
  node::Node& n = *made;

  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  bus::TopicOptions images;
  images.slot_bytes = 320 * 240 * 3 + (64 << 10);
  auto cal_l = n.advertise<foxglove::CameraCalibration>("/camera/left/calibration", latched);
  auto cal_r = n.advertise<foxglove::CameraCalibration>("/camera/right/calibration", latched);
  auto img_l = n.advertise<foxglove::RawImage>("/camera/left/image", images);
  auto img_r = n.advertise<foxglove::RawImage>("/camera/right/image", images);
  ASSERT_TRUE(cal_l && cal_r && img_l && img_r);
  for (int s = 0; s < 2; ++s) {
    auto& pub = s == 0 ? *cal_l : *cal_r;
    ASSERT_TRUE(pub.build_and_publish(1, [&](auto& b) {
      return convert::build_calibration(b, rectified(s == 1), 1);
    }));
  }

  int depths = 0, meshes = 0;
  std::int64_t depth_stamp = 0;
  // The rectified left image (here the input itself: the pair is rectified) with the stamp
  // of the depth map it belongs to.
  std::set<std::int64_t> rect_stamps;
  cv::Mat rect;
  std::string rect_encoding;
  auto sub_rect = n.subscribe<foxglove::RawImage>(
      "/stereo/left/image_rect", [&](const foxglove::RawImage& m, const bus::Sample& s) {
        auto v = convert::image_view(m);
        ASSERT_TRUE(v);
        rect = v->clone();
        rect_encoding = m.encoding()->str();
        rect_stamps.insert(s.stamp_ns());
      });
  ASSERT_TRUE(sub_rect);
  float fg_depth = 0, bg_depth = 0;
  std::string encoding, frame;
  auto sub_d = n.subscribe<foxglove::RawImage>(
      "/stereo/depth", [&](const foxglove::RawImage& m, const bus::Sample& s) {
        auto v = convert::image_view(m);
        ASSERT_TRUE(v);
        encoding = m.encoding()->str();
        frame = m.frame_id()->str();
        depth_stamp = s.stamp_ns();
        fg_depth = v->at<float>(115, 170);
        bg_depth = v->at<float>(20, 280);
        ++depths;
      });
  std::size_t triangles = 0, before = 0;
  auto sub_m = n.subscribe<argraph::DepthMesh>(
      "/stereo/mesh", [&](const argraph::DepthMesh& m, const bus::Sample&) {
        triangles = m.indices()->size() / 3;
        before = m.triangles_before();
        ++meshes;
      });
  ASSERT_TRUE(sub_d && sub_m);

  Child child({std::string(ARGRAPH_BIN_DIR) + "/stereo_depth", "--param", "num_disparities=32",
               "--param", "mesh_triangles=500"},
              graph);
  ASSERT_GT(child.pid(), 0);

  const auto p = testing::layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  auto publish_pair = [&](std::int64_t stamp, const cv::Mat& l, const cv::Mat& r) {
    EXPECT_TRUE(img_l->build_and_publish(stamp, [&](auto& b) {
      return convert::build_image(b, l, "bgr8", "camera_left", stamp);
    }));
    EXPECT_TRUE(img_r->build_and_publish(stamp, [&](auto& b) {
      return convert::build_image(b, r, "bgr8", "camera_right", stamp);
    }));
  };
  std::int64_t stamp = 1000;
  auto deadline = std::chrono::steady_clock::now() + 30s;
  while (depths == 0 && std::chrono::steady_clock::now() < deadline) {
    publish_pair(++stamp, p.left, p.right);
    for (int i = 0; i < 4 && depths == 0; ++i) (void)n.spin_once(50ms);
  }
  ASSERT_GT(depths, 0) << "no /stereo/depth within 30 s";
  EXPECT_EQ(encoding, "32FC1");
  EXPECT_EQ(frame, "camera_left");
  EXPECT_GT(depth_stamp, 1000);
  EXPECT_LE(depth_stamp, stamp);
  EXPECT_TRUE(rect_stamps.count(depth_stamp)) << "no /stereo/left/image_rect of the depth's stamp";
  EXPECT_EQ(rect_encoding, "bgr8");
  ASSERT_EQ(rect.size(), p.left.size());
  EXPECT_EQ(cv::norm(rect, p.left, cv::NORM_INF), 0.0);
  EXPECT_NEAR(fg_depth, 500 * 0.1 / 18, 0.1);
  EXPECT_NEAR(bg_depth, 500 * 0.1 / 6, 0.3);
  deadline = std::chrono::steady_clock::now() + 5s;
  while (meshes == 0 && std::chrono::steady_clock::now() < deadline) (void)n.spin_once(50ms);
  ASSERT_GT(meshes, 0);
  EXPECT_GT(triangles, 0u);
  EXPECT_LE(triangles, 500u);
  EXPECT_GT(before, triangles);

  // A right image of the wrong size is reported and skipped; the node keeps going and
  // turns the next good pairs into depth (stamps after the bad one: it was taken).
  const cv::Mat small = p.right(cv::Rect(0, 0, 300, 240)).clone();
  const std::int64_t bad_stamp = ++stamp;
  publish_pair(bad_stamp, p.left, small);
  deadline = std::chrono::steady_clock::now() + 15s;
  while (depth_stamp <= bad_stamp && std::chrono::steady_clock::now() < deadline) {
    publish_pair(++stamp, p.left, p.right);
    for (int i = 0; i < 4 && depth_stamp <= bad_stamp; ++i) (void)n.spin_once(50ms);
  }
  EXPECT_GT(depth_stamp, bad_stamp);
  EXPECT_TRUE(child.alive());
  EXPECT_EQ(child.stop(), 0);
}

}  // namespace
}  // namespace argraph::stereo

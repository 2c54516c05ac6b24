// nodes/stereo_depth in bus mode: calibration and image pairs in, depth and mesh out.

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <argraph/convert/convert.h>
#include <argraph/msgs/DepthMesh_generated.h>
#include <argraph/msgs/NodeStatus_generated.h>
#include <argraph/node/node.h>

#include "../../support/graph_process.h"

#include "synthetic.h"

namespace argraph::stereo {
namespace {

using namespace std::chrono_literals;

using Child = test_support::GraphProcess;

// A rectified pair's camera (f 500 px, baseline 0.1 m) of width x height.
scene::CameraModel rectified(bool right, int width = 320, int height = 240) {
  const double cx = width / 2.0, cy = height / 2.0;
  scene::CameraModel c = scene::CameraModel::pinhole(width, height, 500, 500, cx, cy);
  c.frame_id = right ? "camera_right" : "camera_left";
  c.P = {500, 0, cx, right ? -500 * 0.1 : 0.0, 0, 500, cy, 0, 0, 0, 1, 0};
  return c;
}

// stereo_depth's inputs, advertised by the test's node: both calibrations (latched, already
// published, of a rectified width x height pair) and both image topics.
struct StereoInputs {
  std::optional<node::Publisher<foxglove::CameraCalibration>> cal_l, cal_r;
  std::optional<node::Publisher<foxglove::RawImage>> img_l, img_r;
  bool ok() const { return cal_l && cal_r && img_l && img_r; }
};

StereoInputs advertise_inputs(node::Node& n, int width, int height, std::uint32_t image_slots) {
  StereoInputs in;
  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  bus::TopicOptions images;
  images.slot_bytes = std::size_t(width) * height * 3 + (64 << 10);
  if (image_slots) images.slots = image_slots;
  using Cal = foxglove::CameraCalibration;
  if (auto p = n.advertise<Cal>("/camera/left/calibration", latched))
    in.cal_l.emplace(std::move(*p));
  if (auto p = n.advertise<Cal>("/camera/right/calibration", latched))
    in.cal_r.emplace(std::move(*p));
  if (auto p = n.advertise<foxglove::RawImage>("/camera/left/image", images))
    in.img_l.emplace(std::move(*p));
  if (auto p = n.advertise<foxglove::RawImage>("/camera/right/image", images))
    in.img_r.emplace(std::move(*p));
  if (!in.ok()) return in;
  for (int s = 0; s < 2; ++s) {
    const scene::CameraModel c = rectified(s == 1, width, height);
    if (!(s == 0 ? *in.cal_l : *in.cal_r).build_and_publish(1, [&](auto& b) {
          return convert::build_calibration(b, c, 1);
        }))
      in.cal_l.reset();  // not ok()
  }
  return in;
}

TEST(StereoDepthBus, PairsBecomeDepthAndMeshWithTheCaptureStamp) {
  const std::string graph = "stereo_bus_" + std::to_string(::getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  auto made = test_support::make_test_node(graph, "stereo_depth_test");
  ASSERT_TRUE(made);
  node::Node& n = *made;

  StereoInputs in = advertise_inputs(n, 320, 240, 0);
  ASSERT_TRUE(in.ok());
  auto& img_l = in.img_l;
  auto& img_r = in.img_r;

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
    EXPECT_TRUE(img_l->build_and_publish(
        stamp, [&](auto& b) { return convert::build_image(b, l, "bgr8", "camera_left", stamp); }));
    EXPECT_TRUE(img_r->build_and_publish(
        stamp, [&](auto& b) { return convert::build_image(b, r, "bgr8", "camera_right", stamp); }));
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

// What a burst of pairs published faster than stereo_depth matches them became.
struct Burst {
  std::vector<std::int64_t> stamps;        // of the pairs, in publishing order
  std::vector<std::int64_t> depth_stamps;  // of the /stereo/depth maps, in arrival order
  std::uint64_t left_taken = 0, right_taken = 0;
  std::uint64_t left_drops = 0, right_drops = 0;  // from the node's /argraph/status
  bool settled = false;  // every pair taken, and each one either matched or dropped
};

// Starts stereo_depth (lockstep: with ARGRAPH_LOCKSTEP=1, as under `bag play --lockstep`),
// waits until it has its calibration and subscribes to the images, publishes `pairs`
// 640x480 pairs back to back (each takes it tens of ms to match; publishing all takes a few),
// and collects the depth maps and the node's status until every pair is accounted for.
Burst publish_burst(const std::string& graph, bool lockstep, int pairs) {
  Burst out;
  auto made = test_support::make_test_node(graph, "stereo_depth_test");
  if (!made) return out;
  node::Node& n = *made;
  // 16 image slots: the whole burst fits, the bus itself drops nothing.
  StereoInputs in = advertise_inputs(n, 640, 480, 16);
  EXPECT_TRUE(in.ok());
  if (!in.ok()) return out;
  auto& img_l = in.img_l;
  auto& img_r = in.img_r;
  bool calibrated = false;
  auto sub_cal = n.subscribe<foxglove::CameraCalibration>(
      "/stereo/calibration",
      [&](const foxglove::CameraCalibration&, const bus::Sample&) { calibrated = true; },
      [] {
        node::SubscribeOptions o;
        o.bus.history = 1;
        return o;
      }());
  auto sub_d = n.subscribe<foxglove::RawImage>(
      "/stereo/depth", [&](const foxglove::RawImage&, const bus::Sample& s) {
        out.depth_stamps.push_back(s.stamp_ns());
      });
  auto sub_status = n.subscribe<argraph::NodeStatus>(
      "/argraph/status", [&](const argraph::NodeStatus& st, const bus::Sample&) {
        if (!st.node() || st.node()->str() != "/stereo_depth" || !st.topics()) return;
        for (const auto* t : *st.topics()) {
          if (t->direction() != argraph::TopicDirection::SUBSCRIBE || !t->topic()) continue;
          if (t->topic()->str() == "/camera/left/image") {
            out.left_taken = t->messages();
            out.left_drops = t->drops();
          } else if (t->topic()->str() == "/camera/right/image") {
            out.right_taken = t->messages();
            out.right_drops = t->drops();
          }
        }
      });
  EXPECT_TRUE(sub_cal && sub_d && sub_status);
  if (!sub_cal || !sub_d || !sub_status) return out;

  if (lockstep) setenv("ARGRAPH_LOCKSTEP", "1", 1);
  Child child({std::string(ARGRAPH_BIN_DIR) + "/stereo_depth", "--param", "num_disparities=128",
               "--param", "publish_mesh=false"},
              graph);
  if (lockstep) unsetenv("ARGRAPH_LOCKSTEP");
  EXPECT_GT(child.pid(), 0);
  auto deadline = std::chrono::steady_clock::now() + 30s;
  while (!(calibrated && img_l->subscriber_count() > 0 && img_r->subscriber_count() > 0) &&
         std::chrono::steady_clock::now() < deadline)
    (void)n.spin_once(20ms);
  EXPECT_TRUE(calibrated) << "no /stereo/calibration within 30 s";
  if (!calibrated) return out;

  const auto p = testing::layered_pair({640, 480}, cv::Rect(240, 140, 200, 180), 6, 18);
  for (int i = 0; i < pairs; ++i) {
    const std::int64_t stamp = 1'000'000'000 + i * 100'000'000;  // 10 Hz capture stamps
    out.stamps.push_back(stamp);
    EXPECT_TRUE(img_l->build_and_publish(stamp, [&](auto& b) {
      return convert::build_image(b, p.left, "bgr8", "camera_left", stamp);
    }));
    EXPECT_TRUE(img_r->build_and_publish(stamp, [&](auto& b) {
      return convert::build_image(b, p.right, "bgr8", "camera_right", stamp);
    }));
  }
  const std::uint64_t all = std::uint64_t(pairs);
  deadline = std::chrono::steady_clock::now() + 60s;
  while (!out.settled && std::chrono::steady_clock::now() < deadline) {
    (void)n.spin_once(20ms);
    out.settled = out.left_taken == all && out.right_taken == all &&
                  out.depth_stamps.size() + out.left_drops == all &&
                  out.depth_stamps.size() + out.right_drops == all;
  }
  EXPECT_TRUE(child.alive());
  EXPECT_EQ(child.stop(), 0);
  return out;
}

TEST(StereoDepthBus, BusyNodeMatchesTheNewestPairAndCountsTheStaleOnesAsDrops) {
  const Burst b = publish_burst("stereo_busy_" + std::to_string(::getpid()), false, 6);
  ASSERT_EQ(b.stamps.size(), 6u);
  EXPECT_TRUE(b.settled) << "taken " << b.left_taken << "/" << b.right_taken << ", depth maps "
                         << b.depth_stamps.size() << ", drops " << b.left_drops << "/"
                         << b.right_drops;
  // Behind by several pairs, it skips to the newest: fewer maps than pairs, the last pair
  // always matched, each skipped pair counted once per image topic.
  ASSERT_FALSE(b.depth_stamps.empty());
  EXPECT_LT(b.depth_stamps.size(), b.stamps.size()) << "every stale pair was matched";
  EXPECT_EQ(b.depth_stamps.back(), b.stamps.back());
  EXPECT_EQ(b.left_drops, b.stamps.size() - b.depth_stamps.size());
  EXPECT_EQ(b.right_drops, b.left_drops);
  for (std::size_t i = 1; i < b.depth_stamps.size(); ++i)
    EXPECT_LT(b.depth_stamps[i - 1], b.depth_stamps[i]);
}

TEST(StereoDepthBus, LockstepNodeMatchesEveryPairEvenWithABacklog) {
  const Burst b = publish_burst("stereo_lockstep_" + std::to_string(::getpid()), true, 6);
  ASSERT_EQ(b.stamps.size(), 6u);
  EXPECT_TRUE(b.settled);
  EXPECT_EQ(b.depth_stamps, b.stamps);
  EXPECT_EQ(b.left_drops, 0u);
  EXPECT_EQ(b.right_drops, 0u);
}

}  // namespace
}  // namespace argraph::stereo

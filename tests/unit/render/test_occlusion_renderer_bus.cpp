// occlusion_renderer in bus mode: calibration, scene, depth, /tf and images in; composite,
// key and mask out.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/SceneObjects_generated.h>
#include <argraph/node/node.h>

#include "../../support/graph_process.h"

namespace {

using namespace std::chrono_literals;
using namespace argraph;

using NodeProcess = test_support::GraphProcess;

flatbuffers::Offset<argraph::SceneObject> scene_object(flatbuffers::FlatBufferBuilder& b,
                                                       const char* id, argraph::ObjectRole role,
                                                       argraph::Vec3 size, argraph::Vec3 t,
                                                       const std::vector<float>& color,
                                                       const std::string& model_uri = "") {
  const argraph::Transform pose(t, 0, 0, 0, 1);
  return argraph::CreateSceneObjectDirect(b, id, role, model_uri.c_str(), &size, &pose,
                                          "camera_left", &color, argraph::OcclusionMode::DEFAULT);
}

TEST(OcclusionRendererBus, RendersSceneObjectsHiddenByTheDepthMapAndFollowsTf) {
  const std::string graph = "render_bus_" + std::to_string(::getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  auto made = test_support::make_test_node(graph, "render_bus_test");
  ASSERT_TRUE(made);
  node::Node& n = *made;

  // A 160x120 camera; the wall at 2 m with a 0.6 m face at 1 m in the middle.
  scene::CameraModel cam = scene::CameraModel::pinhole(160, 120, 150, 150, 79.5, 59.5);
  cam.frame_id = "camera_left";
  cv::Mat depth(120, 160, CV_32FC1);
  for (int v = 0; v < 120; ++v)
    for (int u = 0; u < 160; ++u) {
      const double x = (u - 79.5) / 150, y = (v - 59.5) / 150;
      depth.at<float>(v, u) = (std::abs(x) <= 0.3 && std::abs(y) <= 0.3) ? 1.0f : 2.0f;
    }
  const cv::Mat image(120, 160, CV_8UC3, cv::Scalar(40, 90, 140));

  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  bus::TopicOptions big;
  big.slot_bytes = 160 * 120 * 4 + (64 << 10);
  auto cal = n.advertise<foxglove::CameraCalibration>("/camera/left/calibration", latched);
  auto objects = n.advertise<argraph::SceneObjects>("/scene/objects", latched);
  auto img = n.advertise<foxglove::RawImage>("/camera/left/image", big);
  auto dep = n.advertise<foxglove::RawImage>("/stereo/depth", big);
  auto tf = n.advertise<foxglove::FrameTransforms>("/tf");
  ASSERT_TRUE(cal && objects && img && dep && tf);
  ASSERT_TRUE(
      cal->build_and_publish(1, [&](auto& b) { return convert::build_calibration(b, cam, 1); }));
  ASSERT_TRUE(objects->build_and_publish(1, [&](auto& b) {
    std::vector<flatbuffers::Offset<argraph::SceneObject>> v{scene_object(
        b, "cube", argraph::ObjectRole::VIRTUAL, {0.4, 0.4, 0.4}, {0.3, 0, 1.5}, {1, 0, 0, 1})};
    return argraph::CreateSceneObjectsDirect(b, 1, &v);
  }));

  int masks = 0;
  std::int64_t mask_stamp = 0;
  cv::Mat mask, composite;
  auto sub_mask = n.subscribe<foxglove::RawImage>(
      "/render/mask", [&](const foxglove::RawImage& m, const bus::Sample& s) {
        auto v = convert::image_view(m);
        ASSERT_TRUE(v);
        EXPECT_EQ(m.encoding()->str(), "mono8");
        v->copyTo(mask);
        mask_stamp = s.stamp_ns();
        ++masks;
      });
  auto sub_comp = n.subscribe<foxglove::RawImage>(
      "/render/composite", [&](const foxglove::RawImage& m, const bus::Sample&) {
        auto v = convert::image_view(m);
        ASSERT_TRUE(v);
        EXPECT_EQ(m.encoding()->str(), "bgr8");
        v->copyTo(composite);
      });
  ASSERT_TRUE(sub_mask && sub_comp);

  NodeProcess child({std::string(ARGRAPH_BIN_DIR) + "/occlusion_renderer", "--param",
                     "mode=zbuffer", "--param", "publish_mask=true"},
                    graph);
  ASSERT_GT(child.pid(), 0);

  std::int64_t stamp = 1000;
  // Publishes depth and an image until a mask with a stamp after `after` arrives.
  auto render_until = [&](std::int64_t after) {
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (mask_stamp <= after && std::chrono::steady_clock::now() < deadline) {
      ++stamp;
      EXPECT_TRUE(dep->build_and_publish(stamp, [&](auto& b) {
        return convert::build_image(b, depth, "32FC1", "camera_left", stamp);
      }));
      EXPECT_TRUE(img->build_and_publish(stamp, [&](auto& b) {
        return convert::build_image(b, image, "bgr8", "camera_left", stamp);
      }));
      for (int i = 0; i < 4 && mask_stamp <= after; ++i) (void)n.spin_once(50ms);
    }
    return mask_stamp > after;
  };
  ASSERT_TRUE(render_until(1000)) << "no /render/mask within 30 s";
  ASSERT_EQ(mask.size(), cv::Size(160, 120));
  // The first images may be rendered before the latched scene and the depth arrived.
  auto render_while = [&](auto&& pending) {
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (pending() && std::chrono::steady_clock::now() < deadline) {
      if (!render_until(stamp)) return false;
    }
    return !pending();
  };
  ASSERT_TRUE(
      render_while([&] { return mask.at<uchar>(60, 135) == 0 || mask.at<uchar>(60, 118) != 0; }));
  // The cube spans x 0.1..0.5 at z 1.3..1.7: hidden behind the 1 m face, visible right of it.
  EXPECT_EQ(mask.at<uchar>(60, 118), 0);
  EXPECT_EQ(mask.at<uchar>(60, 135), 255);
  for (int i = 0; i < 5 && composite.empty(); ++i) (void)n.spin_once(50ms);
  ASSERT_FALSE(composite.empty());
  EXPECT_EQ(composite.at<cv::Vec3b>(60, 118), cv::Vec3b(40, 90, 140));

  // /tf moves the cube to the mirror position (x = -0.3).
  ASSERT_TRUE(tf->build_and_publish(stamp, [&](auto& b) {
    scene::Pose T = scene::Pose::Identity();
    T.translation() = Eigen::Vector3d(-0.3, 0, 1.5);
    std::vector<flatbuffers::Offset<foxglove::FrameTransform>> v{
        convert::build_transform(b, T, "camera_left", "cube", stamp)};
    return foxglove::CreateFrameTransformsDirect(b, &v);
  }));
  // The node may render an image taken before the transform: render until the cube moved.
  ASSERT_TRUE(render_while([&] { return mask.at<uchar>(60, 24) == 0; }));
  EXPECT_EQ(mask.at<uchar>(60, 135), 0);
  EXPECT_EQ(mask.at<uchar>(60, 41), 0);    // mirror of the hidden part
  EXPECT_EQ(mask.at<uchar>(60, 24), 255);  // mirror of the visible part
  EXPECT_TRUE(child.alive());
  EXPECT_EQ(child.stop(), 0);
}

// A virtual cube of the rig's scene: edge length and centre in the camera frame, metres;
// with model_uri, that model file at the centre instead.
struct Cube {
  double size_m = 0.4;
  std::array<double, 3> centre_m{0.3, 0, 1.5};
  std::string model_uri;
};

// The bus side of the renderer tests: a 160x120 camera (latched; distortion D), a latched
// scene with one virtual cube (by default 0.4 m at x = 0.3, z = 1.5: visible at pixel
// (135, 60)), image, depth and /tf publishers, /render/mask and /render/composite kept by
// stamp, and an occlusion_renderer child with `params`.
struct CubeRig {
  node::Node& n;
  scene::CameraModel cam;
  const cv::Mat near_wall{120, 160, CV_32FC1, cv::Scalar(1.0)};  // hides the cube (z 1.3..1.7)
  const cv::Mat far_wall{120, 160, CV_32FC1, cv::Scalar(3.0)};   // behind it
  const cv::Mat image{120, 160, CV_8UC3, cv::Scalar(40, 90, 140)};
  std::map<std::int64_t, cv::Mat> masks, composites;
  std::optional<node::Publisher<foxglove::RawImage>> img, dep;
  std::optional<node::Publisher<foxglove::FrameTransforms>> tf;
  std::optional<node::Publisher<foxglove::CameraCalibration>> cal;
  std::optional<node::Publisher<argraph::SceneObjects>> objects;
  std::optional<node::Subscription> sub_mask, sub_composite;
  std::optional<NodeProcess> child;

  CubeRig(node::Node& node, const std::string& graph, std::vector<std::string> params,
          Cube cube = {}, std::vector<double> D = {})
      : n(node), cam(scene::CameraModel::pinhole(160, 120, 150, 150, 79.5, 59.5)) {
    cam.frame_id = "camera_left";
    cam.D = std::move(D);
    bus::TopicOptions latched;
    latched.history_depth = 1;
    latched.slot_bytes = 64 << 10;
    bus::TopicOptions big;
    big.slot_bytes = 160 * 120 * 4 + (64 << 10);
    auto c = n.advertise<foxglove::CameraCalibration>("/camera/left/calibration", latched);
    auto o = n.advertise<argraph::SceneObjects>("/scene/objects", latched);
    auto i = n.advertise<foxglove::RawImage>("/camera/left/image", big);
    auto d = n.advertise<foxglove::RawImage>("/stereo/depth", big);
    auto t = n.advertise<foxglove::FrameTransforms>("/tf");
    if (!c || !o || !i || !d || !t) return;
    cal.emplace(std::move(*c)), objects.emplace(std::move(*o)), img.emplace(std::move(*i));
    dep.emplace(std::move(*d)), tf.emplace(std::move(*t));
    if (!cal->build_and_publish(1, [&](auto& b) { return convert::build_calibration(b, cam, 1); }))
      return;
    if (!objects->build_and_publish(1, [&](auto& b) {
          const double e = cube.size_m;
          const auto& c = cube.centre_m;
          std::vector<flatbuffers::Offset<argraph::SceneObject>> v{
              scene_object(b, "cube", argraph::ObjectRole::VIRTUAL, {e, e, e}, {c[0], c[1], c[2]},
                           {1, 0, 0, 1}, cube.model_uri)};
          return argraph::CreateSceneObjectsDirect(b, 1, &v);
        })) {
      return;
    }
    // Reliable: on a loaded machine the renderer can publish a burst of frames, and a
    // best-effort reader could then find a mask whose composite was overwritten.
    node::SubscribeOptions reliable;
    reliable.bus.reliability = bus::Reliability::kReliable;
    auto m = n.subscribe<foxglove::RawImage>(
        "/render/mask", [this](const foxglove::RawImage& msg, const bus::Sample& smp) {
          auto v = convert::image_view(msg);
          ASSERT_TRUE(v);
          v->copyTo(masks[smp.stamp_ns()]);
        },
        reliable);
    auto k = n.subscribe<foxglove::RawImage>(
        "/render/composite", [this](const foxglove::RawImage& msg, const bus::Sample& smp) {
          auto v = convert::image_view(msg);
          ASSERT_TRUE(v);
          v->copyTo(composites[smp.stamp_ns()]);
        },
        reliable);
    if (!m || !k) return;
    sub_mask.emplace(std::move(*m));
    sub_composite.emplace(std::move(*k));
    std::vector<std::string> argv = {std::string(ARGRAPH_BIN_DIR) + "/occlusion_renderer"};
    for (const auto& p : params) argv.insert(argv.end(), {"--param", p});
    child.emplace(argv, graph);
  }
  bool ready() const { return sub_mask && sub_composite && child && child->pid() > 0; }
  bool publish_image(std::int64_t stamp) {
    return bool(img->build_and_publish(stamp, [&](auto& b) {
      return convert::build_image(b, image, "bgr8", "camera_left", stamp);
    }));
  }
  bool publish_depth(std::int64_t stamp, const cv::Mat& d) {
    return bool(dep->build_and_publish(
        stamp, [&](auto& b) { return convert::build_image(b, d, "32FC1", "camera_left", stamp); }));
  }
  bool publish_tf(std::int64_t stamp, double x) {
    return bool(tf->build_and_publish(stamp, [&](auto& b) {
      scene::Pose T = scene::Pose::Identity();
      T.translation() = Eigen::Vector3d(x, 0, 1.5);
      std::vector<flatbuffers::Offset<foxglove::FrameTransform>> v{
          convert::build_transform(b, T, "camera_left", "cube", stamp)};
      return foxglove::CreateFrameTransformsDirect(b, &v);
    }));
  }
  // The mask of `stamp` once it comes (empty after `wait`).
  cv::Mat wait_mask(std::int64_t stamp, std::chrono::milliseconds wait) {
    const auto deadline = std::chrono::steady_clock::now() + wait;
    while (!masks.count(stamp) && std::chrono::steady_clock::now() < deadline)
      (void)n.spin_once(10ms);
    return masks.count(stamp) ? masks[stamp] : cv::Mat();
  }
};

// Depth maps and /tf published out of order: each image is drawn with the depth map and the
// poses of its own capture stamp, not with whatever arrived last; without one of its own it
// takes the latest older one within max_input_age_ms, and no depth map beyond that age.
TEST(OcclusionRendererBus, MatchesDepthAndTfToTheImageStampWhateverTheirArrivalOrder) {
  const std::string graph = "render_stamp_" + std::to_string(::getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  auto made = test_support::make_test_node(graph, "render_stamp_test");
  ASSERT_TRUE(made);
  CubeRig rig(*made, graph, {"mode=zbuffer", "publish_mask=true", "max_input_age_ms=10"});
  ASSERT_TRUE(rig.ready());
  // Renders the image of `stamp` and returns its mask (empty after `wait`).
  auto render = [&](std::int64_t stamp, std::chrono::milliseconds wait = 20s) {
    EXPECT_TRUE(rig.publish_image(stamp));
    return rig.wait_mask(stamp, wait);
  };
  const std::int64_t s1 = 1'000'000'000, s2 = s1 + 40'000'000;
  // Warm-up until the node has the calibration and the scene (the cube at x = 0.3, visible).
  std::int64_t warm = s1 - 900'000'000;
  for (const auto deadline = std::chrono::steady_clock::now() + 30s;
       std::chrono::steady_clock::now() < deadline; ++warm) {
    const cv::Mat m = render(warm, 200ms);
    if (!m.empty() && m.at<uchar>(60, 135) == 255) break;
  }
  ASSERT_LT(warm, s1 - 800'000'000) << "the node never drew the scene";

  // The later frame's inputs first: s2 hides the cube behind a near wall and moves it left.
  ASSERT_TRUE(rig.publish_depth(s2, rig.near_wall));
  ASSERT_TRUE(rig.publish_tf(s2, -0.3));
  ASSERT_TRUE(rig.publish_depth(s1, rig.far_wall));
  ASSERT_TRUE(rig.publish_tf(s1, 0.3));
  for (int i = 0; i < 10; ++i) (void)rig.n.spin_once(20ms);
  const cv::Mat m1 = render(s1);
  ASSERT_FALSE(m1.empty());
  EXPECT_EQ(m1.at<uchar>(60, 135), 255) << "image s1 must use depth s1 (far) and the pose of s1";
  EXPECT_EQ(m1.at<uchar>(60, 24), 0);
  const cv::Mat m2 = render(s2);
  ASSERT_FALSE(m2.empty());
  EXPECT_EQ(cv::countNonZero(m2), 0) << "image s2 must use depth s2 (near wall)";
  const cv::Mat m3 = render(s1 + 5'000'000);  // between: the latest older inputs are s1's
  ASSERT_FALSE(m3.empty());
  EXPECT_EQ(m3.at<uchar>(60, 135), 255);
  EXPECT_EQ(m3.at<uchar>(60, 24), 0);
  const cv::Mat m4 = render(s2 + 5'000'000);  // 5 ms after s2: depth s2 still applies
  ASSERT_FALSE(m4.empty());
  EXPECT_EQ(cv::countNonZero(m4), 0);
  const cv::Mat m5 = render(s2 + 50'000'000);  // 50 ms after: too old, no depth; pose of s2
  ASSERT_FALSE(m5.empty());
  EXPECT_EQ(m5.at<uchar>(60, 24), 255);
  EXPECT_EQ(m5.at<uchar>(60, 135), 0);
  EXPECT_TRUE(rig.child->alive());
  EXPECT_EQ(rig.child->stop(), 0);
}

// input_wait_ms: an image that arrives before its depth map is held until the depth map of
// its stamp comes, and drawn with it (without the wait it would take the older one).
TEST(OcclusionRendererBus, HoldsAnImageUntilTheDepthMapOfItsStampArrives) {
  const std::string graph = "render_wait_" + std::to_string(::getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  auto made = test_support::make_test_node(graph, "render_wait_test");
  ASSERT_TRUE(made);
  CubeRig rig(*made, graph, {"mode=zbuffer", "publish_mask=true", "input_wait_ms=3000"});
  ASSERT_TRUE(rig.ready());
  // Warm-up with image + depth pairs until the node draws the (visible) cube.
  std::int64_t stamp = 1'000'000'000;
  bool drawn = false;
  for (const auto deadline = std::chrono::steady_clock::now() + 30s;
       !drawn && std::chrono::steady_clock::now() < deadline;) {
    stamp += 1'000'000;
    ASSERT_TRUE(rig.publish_depth(stamp, rig.far_wall));
    ASSERT_TRUE(rig.publish_image(stamp));
    const cv::Mat m = rig.wait_mask(stamp, 300ms);
    drawn = !m.empty() && m.at<uchar>(60, 135) == 255;
  }
  ASSERT_TRUE(drawn) << "the node never drew the scene";
  // The next image comes first; its depth map (a near wall) 200 ms later.
  const std::int64_t next = stamp + 40'000'000;
  ASSERT_TRUE(rig.publish_image(next));
  EXPECT_TRUE(rig.wait_mask(next, 200ms).empty()) << "the image must be held for its depth map";
  ASSERT_TRUE(rig.publish_depth(next, rig.near_wall));
  const cv::Mat m = rig.wait_mask(next, 2500ms);
  ASSERT_FALSE(m.empty()) << "the image was not drawn once its depth map came";
  EXPECT_EQ(cv::countNonZero(m), 0) << "drawn with an older depth map";
  EXPECT_TRUE(rig.child->alive());
  EXPECT_EQ(rig.child->stop(), 0);
}

// A calibration with lens distortion on /camera/left/calibration: by default (intrinsics =
// distorted) the node draws in the camera's own geometry, where cv::projectPoints puts the
// object.
TEST(OcclusionRendererBus, DrawsInTheGeometryOfADistortedCalibration) {
  const std::string graph = "render_dist_" + std::to_string(::getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  auto made = test_support::make_test_node(graph, "render_dist_test");
  ASSERT_TRUE(made);
  CubeRig rig(*made, graph, {"mode=none", "publish_mask=true"}, {0.04, {0.4, 0.3, 1.0}, {}},
              {-0.27, 0.05, 0, 0, 0});
  ASSERT_TRUE(rig.ready());
  const scene::CameraModel& cam = rig.cam;
  std::int64_t stamp = 1000;
  cv::Mat mask;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while ((mask.empty() || cv::countNonZero(mask) == 0) &&
         std::chrono::steady_clock::now() < deadline) {
    ++stamp;
    ASSERT_TRUE(rig.publish_image(stamp));
    mask = rig.wait_mask(stamp, 100ms);
  }
  ASSERT_FALSE(mask.empty());
  ASSERT_GT(cv::countNonZero(mask), 10) << "the cube was never drawn";
  const cv::Moments mo = cv::moments(mask, true);
  const cv::Point2d drawn(mo.m10 / mo.m00, mo.m01 / mo.m00);
  const cv::Matx33d K(150, 0, 79.5, 0, 150, 59.5, 0, 0, 1);
  std::vector<cv::Point2d> with, without;
  const std::vector<cv::Point3d> centre{{0.4, 0.3, 1.0}};
  cv::projectPoints(centre, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, cam.D, with);
  cv::projectPoints(centre, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, std::vector<double>(5, 0.0),
                    without);
  EXPECT_LT(cv::norm(drawn - with[0]), 1.0)
      << "drawn at " << drawn << ", projectPoints " << with[0];
  EXPECT_GT(cv::norm(without[0] - with[0]), 3.0);
  EXPECT_TRUE(rig.child->alive());
  EXPECT_EQ(rig.child->stop(), 0);
}

// A UV sphere of `stacks` x `slices` quads with vertex normals, as an ASCII PLY at `path`.
void write_sphere_ply(const std::string& path, double radius_m, int stacks, int slices) {
  std::ofstream f(path);
  const int verts = (stacks + 1) * (slices + 1);
  f << "ply\nformat ascii 1.0\nelement vertex " << verts
    << "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\n"
       "property float ny\nproperty float nz\nelement face "
    << 2 * stacks * slices << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i <= stacks; ++i)
    for (int j = 0; j <= slices; ++j) {
      const double th = M_PI * i / stacks, ph = 2 * M_PI * j / slices;
      const double x = std::sin(th) * std::cos(ph), y = std::cos(th), z = std::sin(th) * std::sin(ph);
      f << radius_m * x << ' ' << radius_m * y << ' ' << radius_m * z << ' ' << x << ' ' << y << ' '
        << z << '\n';
    }
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      const int a = i * (slices + 1) + j, b = a + slices + 1;
      f << "3 " << a << ' ' << a + 1 << ' ' << b << "\n3 " << a + 1 << ' ' << b + 1 << ' ' << b
        << '\n';
    }
}

// A lockstep replay draws a model's levels of detail from the model's first frame on: the node
// waits for the worker thread that builds them (they take ~1 s here, the first frame a few
// ms), so that every replay draws the same pixels. Live, it would draw full detail until then.
TEST(OcclusionRendererBus, LockstepDrawsLevelsOfDetailFromTheModelsFirstFrame) {
  const std::string model = "/tmp/argraph_lod_sphere_" + std::to_string(::getpid()) + ".ply";
  write_sphere_ply(model, 0.15, 100, 200);  // 40k triangles, ~30 px wide at 1.5 m
  struct Frame {
    cv::Mat composite, mask;
  };
  int run = 0;
  // The first frame with the sphere in it, from a fresh node with `params`.
  auto first_frame = [&](std::vector<std::string> params, bool lockstep) -> Frame {
    const std::string graph =
        "render_lod_" + std::to_string(::getpid()) + "_" + std::to_string(run++);
    auto made = test_support::make_test_node(graph, "render_lod_test");
    EXPECT_TRUE(made);
    if (!made) return {};
    params.insert(params.end(), {"mode=zbuffer", "publish_mask=true"});
    if (lockstep) ::setenv("ARGRAPH_LOCKSTEP", "1", 1);
    CubeRig rig(*made, graph, params, {0.3, {0.1, 0, 1.5}, model});
    ::unsetenv("ARGRAPH_LOCKSTEP");
    EXPECT_TRUE(rig.ready());
    if (!rig.ready()) return {};
    // Frames until one shows the sphere (the first ones may come before the scene did).
    std::int64_t stamp = 1000;
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < deadline) {
      ++stamp;
      EXPECT_TRUE(rig.publish_depth(stamp, rig.far_wall));
      EXPECT_TRUE(rig.publish_image(stamp));
      (void)rig.wait_mask(stamp, 200ms);
      const auto drawn = std::find_if(rig.masks.begin(), rig.masks.end(),
                                      [](const auto& m) { return cv::countNonZero(m.second) > 0; });
      if (drawn == rig.masks.end()) continue;
      for (int i = 0; i < 50 && !rig.composites.count(drawn->first); ++i)
        (void)rig.n.spin_once(10ms);
      EXPECT_TRUE(rig.composites.count(drawn->first)) << "a mask without its composite";
      EXPECT_EQ(rig.child->stop(), 0);
      return {rig.composites[drawn->first], drawn->second};
    }
    ADD_FAILURE() << "the sphere was never drawn";
    return {};
  };
  const Frame full = first_frame({"lod_max_error_px=0"}, false);
  const Frame built_first = first_frame({"lod_in_background=false"}, false);
  const Frame replay = first_frame({}, true);
  std::remove(model.c_str());
  ASSERT_FALSE(full.composite.empty() || built_first.composite.empty() || replay.composite.empty());
  ASSERT_GT(cv::countNonZero(built_first.mask), 300);
  // The levels give other pixels than full detail (else this test could not tell them apart).
  ASSERT_GT(cv::norm(full.composite, built_first.composite, cv::NORM_INF), 0)
      << "levels of detail and full detail draw the same pixels";
  EXPECT_EQ(cv::norm(replay.composite, built_first.composite, cv::NORM_INF), 0)
      << "the lockstep node's first frame is not drawn with the levels of detail";
  EXPECT_EQ(cv::norm(replay.mask, built_first.mask, cv::NORM_INF), 0);
}

}  // namespace

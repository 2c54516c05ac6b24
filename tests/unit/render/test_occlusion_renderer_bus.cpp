// occlusion_renderer in bus mode: calibration, scene, depth, /tf and images in; composite,
// key and mask out.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/SceneObjects_generated.h>
#include <argraph/node/node.h>

extern char** environ;

namespace {

using namespace std::chrono_literals;
using namespace argraph;

// The node as a child process on `graph`; killed if the test leaves it running.
class NodeProcess {
 public:
  NodeProcess(std::vector<std::string> args, const std::string& graph) {
    std::vector<std::string> env;
    for (char** e = environ; *e; ++e)
      if (std::string(*e).rfind("ARGRAPH_GRAPH=", 0) != 0) env.emplace_back(*e);
    env.push_back("ARGRAPH_GRAPH=" + graph);
    std::vector<char*> argv, envp;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    for (auto& e : env) envp.push_back(e.data());
    envp.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0], nullptr, nullptr, argv.data(), envp.data()) != 0) pid_ = -1;
  }
  ~NodeProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  pid_t pid() const { return pid_; }
  bool alive() const { return pid_ > 0 && waitpid(pid_, nullptr, WNOHANG) == 0; }
  int stop() {
    ::kill(pid_, SIGTERM);
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }

 private:
  pid_t pid_ = -1;
};

flatbuffers::Offset<argraph::SceneObject> scene_object(flatbuffers::FlatBufferBuilder& b, const char* id,
                                                       argraph::ObjectRole role, argraph::Vec3 size,
                                                       argraph::Vec3 t, const std::vector<float>& color) {
  const argraph::Transform pose(t, 0, 0, 0, 1);
  return argraph::CreateSceneObjectDirect(b, id, role, "", &size, &pose, "camera_left", &color,
                                          argraph::OcclusionMode::DEFAULT);
}

TEST(OcclusionRendererBus, RendersSceneObjectsHiddenByTheDepthMapAndFollowsTf) {
  const std::string graph = "render_bus_" + std::to_string(::getpid());
  node::NodeOptions o;
  o.name = "render_bus_test";
  o.graph = graph;
  o.status_period = 0ms;
  o.handle_signals = false;
  auto made = node::Node::create(o);
  ASSERT_TRUE(made) << made.error().message;
  node::Node& n = **made;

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
  ASSERT_TRUE(cal->build_and_publish(1, [&](auto& b) { return convert::build_calibration(b, cam, 1); }));
  ASSERT_TRUE(objects->build_and_publish(1, [&](auto& b) {
    std::vector<flatbuffers::Offset<argraph::SceneObject>> v{
        scene_object(b, "cube", argraph::ObjectRole::VIRTUAL, {0.4, 0.4, 0.4}, {0.3, 0, 1.5}, {1, 0, 0, 1})};
    return argraph::CreateSceneObjectsDirect(b, 1, &v);
  }));

  int masks = 0;
  std::int64_t mask_stamp = 0;
  cv::Mat mask, composite;
  auto sub_mask = n.subscribe<foxglove::RawImage>("/render/mask", [&](const foxglove::RawImage& m, const bus::Sample& s) {
    auto v = convert::image_view(m);
    ASSERT_TRUE(v);
    EXPECT_EQ(m.encoding()->str(), "mono8");
    v->copyTo(mask);
    mask_stamp = s.stamp_ns();
    ++masks;
  });
  auto sub_comp = n.subscribe<foxglove::RawImage>("/render/composite", [&](const foxglove::RawImage& m, const bus::Sample&) {
    auto v = convert::image_view(m);
    ASSERT_TRUE(v);
    EXPECT_EQ(m.encoding()->str(), "bgr8");
    v->copyTo(composite);
  });
  ASSERT_TRUE(sub_mask && sub_comp);

  NodeProcess child({std::string(ARGRAPH_BIN_DIR) + "/occlusion_renderer", "--param", "mode=zbuffer",
                     "--param", "publish_mask=true"},
                    graph);
  ASSERT_GT(child.pid(), 0);

  std::int64_t stamp = 1000;
  // Publishes depth and an image until a mask with a stamp after `after` arrives.
  auto render_until = [&](std::int64_t after) {
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (mask_stamp <= after && std::chrono::steady_clock::now() < deadline) {
      ++stamp;
      EXPECT_TRUE(dep->build_and_publish(stamp, [&](auto& b) { return convert::build_image(b, depth, "32FC1", "camera_left", stamp); }));
      EXPECT_TRUE(img->build_and_publish(stamp, [&](auto& b) { return convert::build_image(b, image, "bgr8", "camera_left", stamp); }));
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
  ASSERT_TRUE(render_while([&] { return mask.at<uchar>(60, 135) == 0 || mask.at<uchar>(60, 118) != 0; }));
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
  EXPECT_EQ(mask.at<uchar>(60, 41), 0);   // mirror of the hidden part
  EXPECT_EQ(mask.at<uchar>(60, 24), 255);  // mirror of the visible part
  EXPECT_TRUE(child.alive());
  EXPECT_EQ(child.stop(), 0);
}

}  // namespace

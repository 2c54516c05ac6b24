// The tracker node as a process: a latched calibration and synthetic images of a grid board
// in; marker detections on /markers and world <- camera on /tf out, matching the ground truth.
#include <gtest/gtest.h>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <argraph/bag/mcap_writer.h>
#include <argraph/calib/synthetic.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/MarkerDetections_generated.h>
#include <argraph/msgs/types.h>
#include <argraph/node/node.h>

#include "synthetic_points.h"

extern char** environ;

namespace argraph::calib {
namespace {

using namespace std::chrono_literals;

struct Child {
  pid_t pid = -1;
  Child(const std::string& graph, std::vector<std::string> args) {
    std::string exe = std::string(ARGRAPH_BIN_DIR) + "/tracker";
    args.insert(args.begin(), exe);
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
    if (posix_spawn(&pid, exe.c_str(), nullptr, nullptr, argv.data(), envp.data()) != 0) pid = -1;
  }
  ~Child() {
    if (pid > 0) {
      ::kill(pid, SIGTERM);
      int status = 0;
      waitpid(pid, &status, 0);
    }
  }
};

TEST(TrackerNode, ImagesOfAKnownBoardGiveItsPoseOnTf) {
  const std::string graph = "calibtrk" + std::to_string(getpid());
  const auto scene_path = std::filesystem::temp_directory_path() / ("argraph_tracker_" + std::to_string(getpid()) + ".yaml");
  {
    std::ofstream f(scene_path);
    f << "dictionary: DICT_6X6_250\nobjects:\n"
         "  - {name: board, type: grid_board, markers_x: 4, markers_y: 3, marker_m: 0.05, separation_m: 0.015,\n"
         "     T_world_object: \"-0.12,0.09,0,1,0,0,0\"}\n";
  }
  auto scene = load_marker_scene(scene_path.string());
  ASSERT_TRUE(scene) << scene.error().message;
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  const scene::Pose T_world_camera = testing::look_at({0.1, 0.15, 0.55}, {0, 0, 0}, 0.2);
  auto img = render_marker_scene(*scene, cam, T_world_camera.inverse());
  ASSERT_TRUE(img) << img.error().message;

  Child tracker(graph, {"--param", "markers=" + scene_path.string(), "--param", "camera_frame=cam"});
  ASSERT_GT(tracker.pid, 0);
  node::NodeOptions no;
  no.name = "tracker_test";
  no.graph = graph;
  no.status_period = 0ms;
  no.handle_signals = false;
  no.log_level = "off";
  auto made = node::Node::create(no);
  ASSERT_TRUE(made) << made.error().message;
  node::Node& n = **made;
  bus::TopicOptions big;
  big.slot_bytes = img->total() + (64 << 10);
  auto image_pub = n.advertise<foxglove::RawImage>("/camera/left/image", big);
  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  auto cal_pub = n.advertise<foxglove::CameraCalibration>("/camera/left/calibration", latched);
  ASSERT_TRUE(image_pub && cal_pub);

  int tf_count = 0, marker_msgs = 0, markers = 0;
  float quality = 0;
  scene::Pose got = scene::Pose::Identity();
  std::string parent, child;
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>("/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample&) {
    if (!m.transforms() || m.transforms()->size() != 1) return;
    auto p = convert::pose(*m.transforms()->Get(0));
    if (!p) return;
    got = *p;
    parent = m.transforms()->Get(0)->parent_frame_id()->str();
    child = m.transforms()->Get(0)->child_frame_id()->str();
    ++tf_count;
  });
  auto mk_sub = n.subscribe<argraph::MarkerDetections>("/markers", [&](const argraph::MarkerDetections& m, const bus::Sample&) {
    ++marker_msgs;
    markers = m.markers() ? int(m.markers()->size()) : 0;
    quality = m.pose_quality();
  });
  ASSERT_TRUE(tf_sub && mk_sub);
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  auto last = std::chrono::steady_clock::now() - 1s;
  std::int64_t stamp = 1;
  while (std::chrono::steady_clock::now() < deadline && tf_count < 3) {
    if (std::chrono::steady_clock::now() - last > 200ms) {
      last = std::chrono::steady_clock::now();
      (void)cal_pub->build_and_publish(1, [&](auto& b) { return convert::build_calibration(b, cam, 1); });
      ++stamp;
      (void)image_pub->build_and_publish(stamp, [&](auto& b) { return convert::build_image(b, *img, "mono8", "camera_left", stamp); });
    }
    (void)n.spin_once(20ms);
  }
  std::filesystem::remove(scene_path);
  ASSERT_GE(tf_count, 1) << "no /tf from the tracker";
  EXPECT_EQ(parent, "world");
  EXPECT_EQ(child, "cam");
  EXPECT_GE(marker_msgs, 1);
  EXPECT_EQ(markers, 12);
  EXPECT_GT(quality, 0.5f);
  EXPECT_LT(rotation_error_deg(got, T_world_camera), 0.3);
  EXPECT_LT(translation_error_m(got, T_world_camera), 0.005 * T_world_camera.translation().norm());
}

TEST(TrackerNode, ReplaysAnExternalTrackerRecordingOnTf) {
  const std::string graph = "calibext" + std::to_string(getpid());
  const auto csv = std::filesystem::temp_directory_path() / ("argraph_external_" + std::to_string(getpid()) + ".csv");
  {
    std::ofstream f(csv);
    f << "stamp_ns,child_frame,x,y,z,qx,qy,qz,qw\n";
    for (int i = 0; i < 10; ++i) f << 1000000000LL + i * 50000000LL << ",pointer," << 0.01 * i << ",0,0.5,0,0,0,1\n";
  }
  node::NodeOptions no;
  no.name = "tracker_ext_test";
  no.graph = graph;
  no.status_period = 0ms;
  no.handle_signals = false;
  no.log_level = "off";
  auto made = node::Node::create(no);
  ASSERT_TRUE(made) << made.error().message;
  node::Node& n = **made;
  std::vector<double> xs;
  std::vector<std::int64_t> stamps;
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>("/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample& s) {
    if (!m.transforms() || m.transforms()->size() != 1) return;
    if (m.transforms()->Get(0)->child_frame_id()->str() != "pointer") return;
    auto p = convert::pose(*m.transforms()->Get(0));
    if (p) xs.push_back(p->translation().x());
    stamps.push_back(s.stamp_ns());
  });
  ASSERT_TRUE(tf_sub);
  Child tracker(graph, {"--param", "external_poses=" + csv.string()});
  ASSERT_GT(tracker.pid, 0);
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline && xs.size() < 10) (void)n.spin_once(20ms);
  std::filesystem::remove(csv);
  // Readings published before this subscriber connected may be missed; those seen are in
  // order, 50 ms apart in stamp, with their recorded poses.
  ASSERT_GE(xs.size(), 3u);
  for (size_t i = 1; i < xs.size(); ++i) {
    EXPECT_NEAR(xs[i] - xs[i - 1], 0.01, 1e-9);
    EXPECT_EQ(stamps[i] - stamps[i - 1], 50000000);
  }
  EXPECT_NEAR(xs.back(), 0.09, 1e-9);
}

TEST(TrackerNode, ReplaysAnMcapRecordingOfAnExternalTrackerOnTf) {
  // An external tracker's poses recorded as MCAP (foxglove.FrameTransforms, written with our
  // bag writer): the tracker republishes them on /tf with their frames and 40 ms spacing.
  const std::string graph = "calibmcap" + std::to_string(getpid());
  const auto path = std::filesystem::temp_directory_path() /
                    ("argraph_external_" + std::to_string(getpid()) + ".mcap");
  {
    auto w = bag::McapWriter::open(path.string());
    ASSERT_TRUE(w) << w.error().message;
    const auto& ti = msgs::type_info<foxglove::FrameTransforms>();
    auto sid = w->add_schema(ti.name, "flatbuffer", ti.bfbs);
    ASSERT_TRUE(sid);
    auto cid = w->add_channel("/magnetic/tf", "flatbuffer", *sid, {});
    ASSERT_TRUE(cid);
    for (int i = 0; i < 12; ++i) {
      const std::int64_t stamp = 5000000000LL + i * 40000000LL;
      scene::Pose T = scene::Pose::Identity();
      T.translation() = Eigen::Vector3d(0.02 * i, -0.1, 0.6);
      flatbuffers::FlatBufferBuilder b;
      std::vector<flatbuffers::Offset<foxglove::FrameTransform>> tfs = {
          convert::build_transform(b, T, "transmitter", "stylus", stamp)};
      b.Finish(foxglove::CreateFrameTransformsDirect(b, &tfs));
      ASSERT_TRUE(w->write_message(*cid, i, stamp, stamp, {b.GetBufferPointer(), b.GetSize()}));
    }
    ASSERT_TRUE(w->close());
  }
  node::NodeOptions no;
  no.name = "tracker_mcap_test";
  no.graph = graph;
  no.status_period = 0ms;
  no.handle_signals = false;
  no.log_level = "off";
  auto made = node::Node::create(no);
  ASSERT_TRUE(made) << made.error().message;
  node::Node& n = **made;
  std::vector<double> xs;
  std::vector<std::int64_t> stamps;
  std::string parent;
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>(
      "/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample& s) {
        if (!m.transforms() || m.transforms()->size() != 1) return;
        if (m.transforms()->Get(0)->child_frame_id()->str() != "stylus") return;
        parent = m.transforms()->Get(0)->parent_frame_id()->str();
        auto p = convert::pose(*m.transforms()->Get(0));
        if (p) xs.push_back(p->translation().x());
        stamps.push_back(s.stamp_ns());
      });
  ASSERT_TRUE(tf_sub);
  Child tracker(graph, {"--param", "external_poses=" + path.string(), "--param",
                        "external_topic=/magnetic/tf"});
  ASSERT_GT(tracker.pid, 0);
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline && xs.size() < 12) (void)n.spin_once(20ms);
  std::filesystem::remove(path);
  ASSERT_GE(xs.size(), 3u);
  EXPECT_EQ(parent, "transmitter");
  for (size_t i = 1; i < xs.size(); ++i) {
    EXPECT_NEAR(xs[i] - xs[i - 1], 0.02, 1e-9);
    EXPECT_EQ(stamps[i] - stamps[i - 1], 40000000);
  }
  EXPECT_NEAR(xs.back(), 0.22, 1e-9);
}

}  // namespace
}  // namespace argraph::calib

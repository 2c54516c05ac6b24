// The tracker node as a process: a latched calibration and synthetic images of a grid board
// in; marker detections on /markers and world <- camera on /tf out, matching the ground truth.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>
#include <vector>

#include <argraph/bag/mcap_writer.h>
#include <argraph/calib/intrinsics.h>
#include <argraph/calib/synthetic.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/MarkerDetections_generated.h>
#include <argraph/msgs/SceneObjects_generated.h>
#include <argraph/msgs/types.h>
#include <argraph/node/node.h>

#include "../../support/graph_process.h"

#include "../track/hybrid_sequence.h"
#include "synthetic_points.h"
#include "test_data.h"

namespace argraph::calib {
namespace {

using namespace std::chrono_literals;

// The tracker node on `graph`, stopped with SIGTERM at the end of the test.
struct Child : test_support::GraphProcess {
  Child(const std::string& graph, std::vector<std::string> args)
      : GraphProcess(with_exe(std::move(args)), graph) {}
  ~Child() { stop(SIGTERM); }
  static std::vector<std::string> with_exe(std::vector<std::string> args) {
    args.insert(args.begin(), std::string(ARGRAPH_BIN_DIR) + "/tracker");
    return args;
  }
};

TEST(TrackerNode, ImagesOfAKnownBoardGiveItsPoseOnTf) {
  const std::string graph = "calibtrk" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  const auto scene_path = std::filesystem::temp_directory_path() /
                          ("argraph_tracker_" + std::to_string(getpid()) + ".yaml");
  {
    std::ofstream f(scene_path);
    f << "dictionary: DICT_6X6_250\nobjects:\n"
         "  - {name: board, type: grid_board, markers_x: 4, markers_y: 3, marker_m: 0.05, "
         "separation_m: 0.015,\n"
         "     T_world_object: \"-0.12,0.09,0,1,0,0,0\"}\n";
  }
  auto scene = load_marker_scene(scene_path.string());
  ASSERT_TRUE(scene) << scene.error().message;
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  const scene::Pose T_world_camera = testing::look_at({0.1, 0.15, 0.55}, {0, 0, 0}, 0.2);
  auto img = render_marker_scene(*scene, cam, T_world_camera.inverse());
  ASSERT_TRUE(img) << img.error().message;

  Child tracker(graph,
                {"--param", "markers=" + scene_path.string(), "--param", "camera_frame=cam"});
  ASSERT_GT(tracker.pid(), 0);
  auto made = test_support::make_test_node(graph, "tracker_test", "off");
  ASSERT_TRUE(made);
  node::Node& n = *made;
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
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>(
      "/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample&) {
        if (!m.transforms() || m.transforms()->size() != 1) return;
        auto p = convert::pose(*m.transforms()->Get(0));
        if (!p) return;
        got = *p;
        parent = m.transforms()->Get(0)->parent_frame_id()->str();
        child = m.transforms()->Get(0)->child_frame_id()->str();
        ++tf_count;
      });
  auto mk_sub = n.subscribe<argraph::MarkerDetections>(
      "/markers", [&](const argraph::MarkerDetections& m, const bus::Sample&) {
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
      (void)cal_pub->build_and_publish(
          1, [&](auto& b) { return convert::build_calibration(b, cam, 1); });
      ++stamp;
      (void)image_pub->build_and_publish(stamp, [&](auto& b) {
        return convert::build_image(b, *img, "mono8", "camera_left", stamp);
      });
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

// SIGTERM: the tracker closes its publishers and subscriptions before it exits, so the bus
// segments it was the last user of go with it (its state used to outlive the node, and every
// run left /markers, /tf and its input topics behind in /dev/shm).
TEST(TrackerNode, LeavesNoSegmentsBehindWhenStopped) {
  const std::string graph = "calibtrkclean" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  const auto scene_path = std::filesystem::temp_directory_path() /
                          ("argraph_tracker_clean_" + std::to_string(getpid()) + ".yaml");
  {
    std::ofstream f(scene_path);
    f << "dictionary: DICT_6X6_250\nobjects:\n  - {name: m, type: marker, id: 3, size_m: 0.05, "
         "T_world_object: \"0,0,0,0,0,0,1\"}\n";
  }
  Child tracker(graph, {"--param", "markers=" + scene_path.string()});
  ASSERT_GT(tracker.pid(), 0);
  std::size_t seen = 0;
  for (int i = 0; i < 300 && seen < 4; ++i) {  // /markers, /tf, the image and calibration
    auto l = bus::list_topics(bus::Graph{graph});
    ASSERT_TRUE(l);
    seen = l->size();
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_GE(seen, 4u) << "the tracker did not open its topics";
  EXPECT_EQ(tracker.stop(SIGTERM), 0);
  std::filesystem::remove(scene_path);
  auto left = bus::list_topics(bus::Graph{graph});
  ASSERT_TRUE(left);
  std::string names;
  for (const auto& t : *left) names += " " + t.topic;
  EXPECT_TRUE(left->empty()) << "left behind:" << names;
  (void)bus::clean_dead_segments(bus::Graph{graph});
}

TEST(TrackerNode, ReplaysAnExternalTrackerRecordingOnTf) {
  const std::string graph = "calibext" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  const auto csv = std::filesystem::temp_directory_path() /
                   ("argraph_external_" + std::to_string(getpid()) + ".csv");
  {
    std::ofstream f(csv);
    f << "stamp_ns,child_frame,x,y,z,qx,qy,qz,qw\n";
    for (int i = 0; i < 10; ++i)
      f << 1000000000LL + i * 50000000LL << ",pointer," << 0.01 * i << ",0,0.5,0,0,0,1\n";
  }
  auto made = test_support::make_test_node(graph, "tracker_ext_test", "off");
  ASSERT_TRUE(made);
  node::Node& n = *made;
  std::vector<double> xs;
  std::vector<std::int64_t> stamps;
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>(
      "/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample& s) {
        if (!m.transforms() || m.transforms()->size() != 1) return;
        if (m.transforms()->Get(0)->child_frame_id()->str() != "pointer") return;
        auto p = convert::pose(*m.transforms()->Get(0));
        if (p) xs.push_back(p->translation().x());
        stamps.push_back(s.stamp_ns());
      });
  ASSERT_TRUE(tf_sub);
  Child tracker(graph, {"--param", "external_poses=" + csv.string()});
  ASSERT_GT(tracker.pid(), 0);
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
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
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
  auto made = test_support::make_test_node(graph, "tracker_mcap_test", "off");
  ASSERT_TRUE(made);
  node::Node& n = *made;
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
  ASSERT_GT(tracker.pid(), 0);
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

TEST(TrackerNode, SwitchesFromMarkersToFeaturesWithoutAJump) {
  // features=true on the hand-over sequence (tests/unit/track/hybrid_sequence.h): images and
  // exact depth maps in, one frame at a time; /markers says which source each pose came from.
  namespace seq = track::testing;
  const cv::Mat key = seq::texture();
  if (key.empty()) GTEST_SKIP() << "python3-skimage data not installed";
  const std::string graph = "calibfeat" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  const auto scene_path = std::filesystem::temp_directory_path() /
                          ("argraph_feat_" + std::to_string(getpid()) + ".yaml");
  {
    std::ofstream f(scene_path);
    f << "dictionary: DICT_6X6_250\nobjects:\n";
    for (const auto& o : seq::marker_scene().objects)
      f << "  - {name: " << o.name << ", type: marker, id: " << o.id << ", size_m: " << o.size_m
        << ", T_world_object: \"" << scene::format_pose(o.T_world_object) << "\"}\n";
  }
  Child tracker(graph, {"--param", "markers=" + scene_path.string(), "--param", "features=true",
                        "--param", "camera_frame=cam"});
  ASSERT_GT(tracker.pid(), 0);
  auto made = test_support::make_test_node(graph, "tracker_feat_test", "off");
  ASSERT_TRUE(made);
  node::Node& n = *made;
  bus::TopicOptions big;
  big.slot_bytes = 640 * 480 * 4 + (64 << 10);
  auto image_pub = n.advertise<foxglove::RawImage>("/camera/left/image", big);
  auto depth_pub = n.advertise<foxglove::RawImage>("/stereo/depth", big);
  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  auto cal_pub = n.advertise<foxglove::CameraCalibration>("/camera/left/calibration", latched);
  ASSERT_TRUE(image_pub && depth_pub && cal_pub);
  struct Frame {
    bool found = false;
    argraph::PoseSource source = argraph::PoseSource::NONE;
    std::optional<scene::Pose> T_world_camera;
  };
  std::map<std::int64_t, Frame> frames;
  auto mk_sub = n.subscribe<argraph::MarkerDetections>(
      "/markers", [&](const argraph::MarkerDetections& m, const bus::Sample& s) {
        frames[s.stamp_ns()].found = m.pose_found();
        frames[s.stamp_ns()].source = m.pose_source();
      });
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>(
      "/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample& s) {
        if (!m.transforms() || m.transforms()->size() < 1) return;
        if (auto p = convert::pose(*m.transforms()->Get(0)))
          frames[s.stamp_ns()].T_world_camera = *p;
      });
  ASSERT_TRUE(mk_sub && tf_sub);
  const auto cam = seq::camera();
  const int last = 60;
  for (int i = 0; i <= last; ++i) {
    const std::int64_t stamp = 1000 + i;
    const cv::Mat img = seq::view(key, i), depth = seq::depth(i);
    // Each frame waits for its answer; the first is repeated until the tracker is up.
    const auto deadline = std::chrono::steady_clock::now() + (i == 0 ? 30s : 10s);
    auto sent = std::chrono::steady_clock::now() - 1h;
    while (!frames.count(stamp) && std::chrono::steady_clock::now() < deadline) {
      if (std::chrono::steady_clock::now() - sent > (i == 0 ? 500ms : 5s)) {
        sent = std::chrono::steady_clock::now();
        (void)cal_pub->build_and_publish(
            1, [&](auto& b) { return convert::build_calibration(b, cam, 1); });
        (void)depth_pub->build_and_publish(
            stamp, [&](auto& b) { return convert::build_image(b, depth, "32FC1", "cam", stamp); });
        (void)image_pub->build_and_publish(
            stamp, [&](auto& b) { return convert::build_image(b, img, "mono8", "cam", stamp); });
      }
      (void)n.spin_once(10ms);
    }
    ASSERT_TRUE(frames.count(stamp)) << "no /markers for frame " << i;
    (void)n.spin_once(20ms);  // its /tf
  }
  std::filesystem::remove(scene_path);
  int k = -1;
  for (int i = 0; i <= last; ++i) {
    const Frame& f = frames[1000 + i];
    EXPECT_TRUE(f.found) << "frame " << i;
    ASSERT_TRUE(f.T_world_camera) << "no /tf for frame " << i;
    if (k < 0 && f.source == argraph::PoseSource::FEATURES) k = i;
    EXPECT_EQ(f.source, k < 0 ? argraph::PoseSource::MARKERS : argraph::PoseSource::FEATURES)
        << "frame " << i;
  }
  ASSERT_GT(k, 5) << "markers first";
  ASSERT_LT(k, 40) << "features once the markers are gone";
  // No jump at the switch: the published step matches the true one within the scatter of the
  // marker poses (a few mm at 2 m), and the poses stay on the true trajectory.
  double travelled = 0;
  for (int i = 1; i <= last; ++i) {
    const auto& P = *frames[1000 + i].T_world_camera;
    const auto& Q = *frames[1000 + i - 1].T_world_camera;
    travelled +=
        (seq::T_world_camera(i).translation() - seq::T_world_camera(i - 1).translation()).norm();
    const Eigen::Vector3d step = P.translation() - Q.translation();
    const Eigen::Vector3d truth =
        seq::T_world_camera(i).translation() - seq::T_world_camera(i - 1).translation();
    if (i == k)
      std::printf("switch at frame %d: step error %.2f mm\n", k, 1e3 * (step - truth).norm());
    if (i >= k && i < k + 3) {
      EXPECT_LT((step - truth).norm(), 0.005) << "frame " << i;
    }
    if (i >= k) {
      EXPECT_LT(translation_error_m(P, seq::T_world_camera(i)), 0.02 * travelled) << "frame " << i;
      EXPECT_LT(rotation_error_deg(P, seq::T_world_camera(i)), 1.0) << "frame " << i;
    }
  }
}

TEST(TrackerNode, FeatureKeypointsOutOfRangeIsANamedError) {
  // feature_keypoints sets the ORB keypoints of the natural-feature tracker; below 10 the
  // node must refuse to start and name the parameter and its range.
  const std::string cmd = "ARGRAPH_GRAPH=test_kp_" + std::to_string(::getpid()) + " " +
                          std::string(ARGRAPH_BIN_DIR) +
                          "/tracker --param features=true --param markers=unused.yaml "
                          "--param feature_keypoints=5 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[256];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int status = ::pclose(p);
  ASSERT_TRUE(WIFEXITED(status)) << out;
  EXPECT_NE(WEXITSTATUS(status), 0) << out;
  EXPECT_NE(out.find("feature_keypoints"), std::string::npos) << out;
  EXPECT_NE(out.find("[10, 100000]"), std::string::npos) << out;
}

TEST(TrackerNode, ChessboardImagesGiveThePoseOnTfAndTheBoardAsARealObject) {
  // The opencv-doc left images (9x6 chessboard) through the tracker process: the camera from
  // a calibration file, the board as the world; /tf matches the library's pose of each image.
  if (!testing::have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const std::string graph = "calibcb" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  const std::string tag = std::to_string(getpid());
  const auto dir = std::filesystem::temp_directory_path();
  const auto scene_path = dir / ("argraph_cb_" + tag + ".yaml"),
             cal_path = dir / ("argraph_cb_cam_" + tag + ".yaml");
  {
    std::ofstream f(scene_path);
    f << "objects:\n  - {name: board, type: chessboard, cols: 9, rows: 6, square_m: 0.025}\n";
  }
  auto cal = calibrate_intrinsics(testing::doc_views("left"));
  ASSERT_TRUE(cal) << cal.error().message;
  ASSERT_TRUE(scene::write_camera_model(cal_path.string(), cal->camera));
  auto scene = load_marker_scene(scene_path.string());
  ASSERT_TRUE(scene) << scene.error().message;
  auto lib = MarkerTracker::create(*scene, cal->camera);
  ASSERT_TRUE(lib) << lib.error().message;
  Child tracker(graph, {"--param", "markers=" + scene_path.string(), "--param",
                        "calibration=" + cal_path.string(), "--param", "publish_objects=true",
                        "--param", "camera_frame=cam"});
  ASSERT_GT(tracker.pid(), 0);
  auto made = test_support::make_test_node(graph, "tracker_cb_test", "off");
  ASSERT_TRUE(made);
  node::Node& n = *made;
  bus::TopicOptions big;
  big.slot_bytes = 640 * 480 + (64 << 10);
  auto image_pub = n.advertise<foxglove::RawImage>("/camera/left/image", big);
  ASSERT_TRUE(image_pub);
  std::map<std::int64_t, scene::Pose> tf;
  std::map<std::int64_t, argraph::PoseSource> source;
  std::string object;
  auto tf_sub = n.subscribe<foxglove::FrameTransforms>(
      "/tf", [&](const foxglove::FrameTransforms& m, const bus::Sample& s) {
        if (m.transforms() && m.transforms()->size() >= 1)
          if (auto p = convert::pose(*m.transforms()->Get(0))) tf[s.stamp_ns()] = *p;
      });
  auto mk_sub = n.subscribe<argraph::MarkerDetections>(
      "/markers", [&](const argraph::MarkerDetections& m, const bus::Sample& s) {
        source[s.stamp_ns()] = m.pose_source();
      });
  node::SubscribeOptions latched;
  latched.bus.history = 1;
  auto obj_sub = n.subscribe<argraph::SceneObjects>(
      "/scene/objects",
      [&](const argraph::SceneObjects& m, const bus::Sample&) {
        if (m.objects() && m.objects()->size() == 1 && m.objects()->Get(0)->id())
          object = m.objects()->Get(0)->id()->str();
      },
      latched);
  ASSERT_TRUE(tf_sub && mk_sub && obj_sub);
  const auto paths = testing::doc_images("left");
  int checked = 0;
  for (size_t i = 0; i < paths.size(); ++i) {
    const cv::Mat img = cv::imread(paths[i], cv::IMREAD_GRAYSCALE);
    if (img.empty()) continue;  // no left10
    const std::int64_t stamp = 100 + std::int64_t(i);
    const auto deadline = std::chrono::steady_clock::now() + (checked == 0 ? 20s : 10s);
    auto sent = std::chrono::steady_clock::now() - 1h;
    while (!tf.count(stamp) && std::chrono::steady_clock::now() < deadline) {
      if (std::chrono::steady_clock::now() - sent > 500ms) {  // until the tracker is up
        sent = std::chrono::steady_clock::now();
        (void)image_pub->build_and_publish(
            stamp, [&](auto& b) { return convert::build_image(b, img, "mono8", "cam", stamp); });
      }
      (void)n.spin_once(10ms);
    }
    ASSERT_TRUE(tf.count(stamp)) << "no /tf for " << paths[i];
    (void)n.spin_once(20ms);
    lib->reset();
    auto e = lib->estimate(img);
    ASSERT_TRUE(e) << e.error().message;
    // The node refines from the previous image's pose; both end at the least-squares optimum.
    EXPECT_LT(rotation_error_deg(tf[stamp], e->T_camera_world.inverse()), 1e-3) << paths[i];
    EXPECT_LT(translation_error_m(tf[stamp], e->T_camera_world.inverse()), 1e-5) << paths[i];
    EXPECT_EQ(source[stamp], argraph::PoseSource::MARKERS) << paths[i];
    ++checked;
  }
  for (int k = 0; k < 20 && object.empty(); ++k) (void)n.spin_once(20ms);
  std::filesystem::remove(scene_path);
  std::filesystem::remove(cal_path);
  EXPECT_EQ(checked, 13);
  EXPECT_EQ(object, "board");
}

}  // namespace
}  // namespace argraph::calib

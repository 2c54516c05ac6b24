// camera_grabber as a process: frames from the fake GigE Vision camera reach a subscriber on
// the bus; the node survives the camera's death and resumes with a new one.
#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <argraph/convert/convert.h>
#include <argraph/node/node.h>
#include <argraph/scene/camera_model.h>

#include "../../support/graph_process.h"

namespace {

using namespace std::chrono_literals;
using namespace argraph;

using Process = test_support::GraphProcess;

std::string grabber() { return std::string(ARGRAPH_BIN_DIR) + "/camera_grabber"; }

std::unique_ptr<node::Node> make_node(const std::string& graph) {
  return test_support::make_test_node(graph, "test_subscriber");
}

TEST(CameraGrabber, HundredFakeGigEFramesReachASubscriber) {
  const std::string graph = "camgrab" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  Process cam({"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", "GV03"}, graph);
  ASSERT_GT(cam.pid(), 0);
  std::this_thread::sleep_for(1s);
  auto n = make_node(graph);
  ASSERT_TRUE(n);
  int frames = 0;
  std::int64_t last = 0;
  node::SubscribeOptions so;
  so.bus.reliability = bus::Reliability::kReliable;
  auto sub = n->subscribe<foxglove::RawImage>(
      "/camera/left/image",
      [&](const foxglove::RawImage& m, const bus::Sample&) {
        EXPECT_EQ(m.width(), 512u);
        EXPECT_EQ(m.height(), 512u);
        EXPECT_EQ(m.encoding()->str(), "rgb8");
        EXPECT_EQ(m.data()->size(), 512u * 512 * 3);
        const std::int64_t stamp = convert::from_time(m.timestamp());
        EXPECT_GT(stamp, last);
        last = stamp;
        ++frames;
      },
      so);
  ASSERT_TRUE(sub) << sub.error().message;
  const std::string out = "/tmp/argraph_camgrab_" + std::to_string(getpid()) + ".json";
  Process g({grabber(), "--param", "source=aravis:Aravis-Fake-GV03", "--param",
             "frame_rate_hz=50", "--frames", "100"},
            graph, out);
  ASSERT_GT(g.pid(), 0);
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (frames < 100 && std::chrono::steady_clock::now() < deadline) {
    (void)n->spin_once(50ms);
  }
  EXPECT_EQ(g.wait_exit(), 0);
  EXPECT_EQ(frames, 100);
  const std::string json = g.output();
  std::remove(out.c_str());
  EXPECT_NE(json.find("\"frames\":100"), std::string::npos) << json;
  EXPECT_NE(json.find("\"first_stamp_ns\""), std::string::npos) << json;
}

TEST(CameraGrabber, KeepsRunningWhenTheCameraDiesAndResumesWithANewOne) {
  const std::string graph = "camgrab2" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  auto cam = std::make_unique<Process>(
      std::vector<std::string>{"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", "GV04"}, graph);
  std::this_thread::sleep_for(1s);
  auto n = make_node(graph);
  ASSERT_TRUE(n);
  int frames = 0;
  auto sub = n->subscribe<foxglove::RawImage>(
      "/camera/left/image", [&](const foxglove::RawImage&, const bus::Sample&) { ++frames; });
  ASSERT_TRUE(sub);
  Process g({grabber(), "--param", "source=aravis:Aravis-Fake-GV04", "--param",
             "frame_rate_hz=30"},
            graph);
  auto spin_until = [&](int want, std::chrono::seconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    while (frames < want && std::chrono::steady_clock::now() < deadline) (void)n->spin_once(50ms);
  };
  spin_until(10, 30s);
  ASSERT_GE(frames, 10);
  cam->stop(SIGKILL);
  std::this_thread::sleep_for(8s);  // past the grabber's 5 s loss detection
  ASSERT_TRUE(g.alive()) << "camera_grabber died with its camera";
  (void)n->spin_once(10ms);
  const int before = frames;
  cam = std::make_unique<Process>(
      std::vector<std::string>{"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", "GV04"}, graph);
  spin_until(before + 10, 60s);
  EXPECT_GE(frames, before + 10) << "publishing did not resume";
  EXPECT_TRUE(g.alive());
  g.stop(SIGTERM);
}

// Resident memory in kB and open descriptors of a process, from /proc.
std::pair<long, int> rss_kb_and_fds(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  long rss = -1;
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("VmRSS:", 0) == 0) rss = std::stol(line.substr(6));
  }
  int fds = 0;
  const std::string dir = "/proc/" + std::to_string(pid) + "/fd";
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++fds;
  return {rss, fds};
}

// Ten losses and reconnections: the grabber's memory and descriptors stay where they were
// after the first ones (a leaked stream, buffer pool or socket per reconnection shows here:
// one pool of 8 buffers of 512x512 RGB alone is 6 MiB).
TEST(CameraGrabber, ReconnectionsLeakNeitherMemoryNorDescriptors) {
  const std::string graph = "camgrab3" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  auto n = make_node(graph);
  ASSERT_TRUE(n);
  int frames = 0;
  auto sub = n->subscribe<foxglove::RawImage>(
      "/camera/left/image", [&](const foxglove::RawImage&, const bus::Sample&) { ++frames; });
  ASSERT_TRUE(sub);
  auto start_camera = [&] {
    return std::make_unique<Process>(
        std::vector<std::string>{"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", "GV05"},
        graph);
  };
  auto cam = start_camera();
  std::this_thread::sleep_for(1s);
  Process g({grabber(), "--param", "source=aravis:Aravis-Fake-GV05", "--param",
             "frame_rate_hz=30", "--param", "loss_timeout_s=1", "--param", "max_backoff_s=0.2"},
            graph);
  auto spin_until = [&](int want, std::chrono::seconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    while (frames < want && std::chrono::steady_clock::now() < deadline) (void)n->spin_once(50ms);
    return frames >= want;
  };
  std::pair<long, int> after_warmup{0, 0};
  constexpr int kCycles = 12, kWarmup = 2;
  for (int cycle = 0; cycle < kCycles; ++cycle) {
    ASSERT_TRUE(spin_until(frames + 10, 60s)) << "no frames in cycle " << cycle;
    if (cycle == kWarmup) after_warmup = rss_kb_and_fds(g.pid());
    cam->stop(SIGKILL);
    std::this_thread::sleep_for(1500ms);  // past the 1 s loss timeout: the grabber reconnects
    ASSERT_TRUE(g.alive()) << "camera_grabber died in cycle " << cycle;
    (void)n->spin_once(10ms);
    cam = start_camera();
  }
  ASSERT_TRUE(spin_until(frames + 10, 60s));
  const auto end = rss_kb_and_fds(g.pid());
  g.stop(SIGTERM);
  ASSERT_GT(after_warmup.first, 0);
  std::printf("grabber RSS %ld kB -> %ld kB, fds %d -> %d over %d reconnections\n",
              after_warmup.first, end.first, after_warmup.second, end.second,
              kCycles - kWarmup);
  EXPECT_LE(end.first - after_warmup.first, 2048) << "RSS grew over the reconnections";
  EXPECT_LE(end.second, after_warmup.second) << "descriptors leaked over the reconnections";
}

// A stereo file (what `calibrator stereo` writes) as `calibration` gives both cameras their
// own latched calibration.
TEST(CameraGrabber, StereoCalibrationFileCalibratesBothCameras) {
  const std::string graph = "camgrab4" + std::to_string(getpid());
  test_support::DeadSegmentsCleaner clean_segments{graph};  // runs last
  const std::string file = "/tmp/argraph_camgrab_stereo_" + std::to_string(getpid()) + ".yaml";
  scene::StereoModel st;
  st.left = scene::CameraModel::pinhole(640, 480, 534, 534, 342, 234);
  st.left.frame_id = "camera_left";
  st.right = scene::CameraModel::pinhole(640, 480, 541, 540, 329, 246);
  st.right.frame_id = "camera_right";
  st.t_right_left_m = {-0.0835, 0, 0};
  ASSERT_TRUE(scene::write_stereo_model(file, st));
  auto n = make_node(graph);
  ASSERT_TRUE(n);
  double fx[2] = {0, 0};
  node::SubscribeOptions latched;
  latched.bus.history = 1;
  std::vector<node::Subscription> subs;
  for (int side = 0; side < 2; ++side) {
    auto sub = n->subscribe<foxglove::CameraCalibration>(
        side == 0 ? "/camera/left/calibration" : "/camera/right/calibration",
        [&fx, side](const foxglove::CameraCalibration& m, const bus::Sample&) { fx[side] = m.K()->Get(0); },
        latched);
    ASSERT_TRUE(sub) << sub.error().message;
    subs.push_back(std::move(*sub));
  }
  const std::string data = "/usr/share/doc/opencv-doc/examples/data/";
  Process g({grabber(), "--param", "source=stereo:" + data + "left0[1-3].jpg," + data + "right0[1-3].jpg",
             "--param", "calibration=" + file, "--param", "frame_rate_hz=20", "--frames", "3"},
            graph);
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while ((fx[0] == 0 || fx[1] == 0) && std::chrono::steady_clock::now() < deadline) (void)n->spin_once(50ms);
  EXPECT_EQ(g.wait_exit(), 0);
  std::remove(file.c_str());
  EXPECT_DOUBLE_EQ(fx[0], 534);
  EXPECT_DOUBLE_EQ(fx[1], 541);
}

TEST(CameraGrabber, MissingLibcameraCameraExitsNonZeroWithAPlainMessage) {
  const std::string out = "/tmp/argraph_camgrab_lc_" + std::to_string(getpid()) + ".txt";
  Process g({"/bin/sh", "-c", grabber() + " --param source=libcamera:0 2>&1"}, "lc" + std::to_string(getpid()), out);
  EXPECT_NE(g.wait_exit(), 0);
  const std::string text = g.output();
  std::remove(out.c_str());
  EXPECT_NE(text.find("found 0 camera"), std::string::npos) << text;
}

}  // namespace

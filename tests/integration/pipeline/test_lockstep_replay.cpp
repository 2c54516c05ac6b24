// Deterministic replay: a short synthetic session recorded with launch/record.yaml, replayed
// twice in lockstep through the demo's graph (stereo_depth -> scenario -> placement_solver ->
// occlusion_renderer -> image_writer, ARGRAPH_LOCKSTEP=1), writes byte-identical composites;
// the same with the true depth swapped in for stereo_depth (truth_depth, as in
// launch/experiments/gt_depth.yaml) the depth maps are complete (no unknown pixel), and
// gt_depth.yaml itself runs the demo's graph on them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include <opencv2/core.hpp>

#include <argraph/bag/mcap_reader.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/NodeStatus_generated.h>
#include <argraph/msgs/PlacementResult_generated.h>
#include <argraph/scene/pfm.h>

#include "../launch/launcher_process.h"
#include "pipeline_testing.h"

namespace argraph {
namespace {

using namespace std::chrono_literals;
using namespace pipeline_testing;
using launch::testing::LauncherProcess;
namespace fs = std::filesystem;

constexpr int kFrames = 3;

/// Records kFrames frames of synthetic:room into `path` with launch/record.yaml.
::testing::AssertionResult record_session(const std::string& path) {
  const std::string graph = unique_graph("rec");
  GraphEnv env(graph);
  LauncherProcess l({source_path("launch/record.yaml"), "source:=synthetic:room",
                     "frames:=" + std::to_string(kFrames), "output:=" + path});
  const auto code = l.wait_exit(240);
  if (!code || *code != 0) return ::testing::AssertionFailure() << "record.yaml: " << l.output();
  (void)bus::clean_dead_segments(bus::Graph{graph});
  return ::testing::AssertionSuccess();
}

/// Files of `dir` whose names start with `prefix`, sorted.
std::vector<fs::path> files_of(const std::string& dir, const std::string& prefix) {
  std::vector<fs::path> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().rfind(prefix, 0) == 0) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

/// One lockstep replay: launches graphs/lockstep_pipeline.yaml, waits until every node spins
/// (reports on /argraph/status), plays `session` with `argraph bag play --lockstep`, stops the
/// graph with SIGTERM. Expects clean exits and no leftover segments.
void replay(const std::string& session, const std::string& out_dir, const std::string& depth_exec,
            const std::string& tag, bool delay_images = true, const std::string& mode = "zbuffer") {
  const std::string graph = unique_graph("ls" + tag);
  GraphEnv env(graph);
  {
    auto probe = make_node(graph, "replay_probe");
    ASSERT_TRUE(probe);
    std::set<std::string> waiting = {"/depth",    "/scenario", "/placement",
                                     "/renderer", "/writer",   "/image_delay"};
    auto status = probe->subscribe<argraph::NodeStatus>(
        "/argraph/status", [&](const argraph::NodeStatus& s, const bus::Sample&) {
          if (s.node()) waiting.erase(s.node()->str());
        });
    ASSERT_TRUE(status);
    LauncherProcess l(
        {source_path("tests/integration/pipeline/graphs/lockstep_pipeline.yaml"),
         "scene:=" + source_path("launch/scenes/synthetic_room.yaml"), "out:=" + out_dir,
         "depth_exec:=" + depth_exec, "mode:=" + mode,
         // truth_depth publishes no mesh for the frame barrier to wait for
         std::string("wait_for:=") + (depth_exec == "truth_depth" ? "[]" : "[/stereo/mesh]"),
         std::string("renderer_image:=") +
             (delay_images ? "/scenario/image_delayed" : "/scenario/image")});
    const auto deadline = std::chrono::steady_clock::now() + 90s;
    while (!waiting.empty() && std::chrono::steady_clock::now() < deadline) {
      (void)probe->spin_once(50ms);
      l.wait_for("$^", 0.02);
    }
    ASSERT_TRUE(waiting.empty()) << join({waiting.begin(), waiting.end()}) << "never spun\n"
                                 << l.output();
    {
      Child play({std::string(ARGRAPH_BIN_DIR) + "/argraph", "bag", "play", session, "--lockstep",
                  "--lockstep-timeout-ms", "120000", "--quiet"},
                 out_dir + ".play.log");
      ASSERT_GT(play.pid, 0);
      int st = 0;
      const auto play_deadline = std::chrono::steady_clock::now() + 300s;
      while (waitpid(play.pid, &st, WNOHANG) == 0 &&
             std::chrono::steady_clock::now() < play_deadline) {
        (void)probe->spin_once(50ms);
        l.wait_for("$^", 0.02);
      }
      const bool exited = WIFEXITED(st) && std::chrono::steady_clock::now() < play_deadline;
      if (exited) play.pid = -1;
      ASSERT_TRUE(exited && WEXITSTATUS(st) == 0)
          << "argraph bag play: " << read_file(out_dir + ".play.log") << "\n"
          << l.output();
    }
    expect_clean_stop(l);
  }
  expect_no_segments_left(graph);
}

class LockstepReplay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("lockstep");
    session_ = *dir_ / "room.mcap";
    recorded_ = record_session(session_);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static TempDir* dir_;
  static std::string session_;
  static ::testing::AssertionResult recorded_;
};
TempDir* LockstepReplay::dir_ = nullptr;
std::string LockstepReplay::session_;
::testing::AssertionResult LockstepReplay::recorded_ = ::testing::AssertionFailure();

/// Replays twice and expects the same composites and masks, file by file.
void expect_identical_replays(const std::string& session, const std::string& a,
                              const std::string& b, bool delay_images,
                              const std::string& mode = "zbuffer") {
  replay(session, a, "stereo_depth", (delay_images ? "a" : "na") + mode, delay_images, mode);
  replay(session, b, "stereo_depth", (delay_images ? "b" : "nb") + mode, delay_images, mode);
  for (const std::string prefix : {"render_composite_", "render_mask_", "stereo_depth_"}) {
    const auto fa = files_of(a, prefix), fb = files_of(b, prefix);
    ASSERT_EQ(fa.size(), std::size_t(kFrames)) << prefix << " in " << a;
    ASSERT_EQ(fb.size(), fa.size()) << prefix;
    for (std::size_t i = 0; i < fa.size(); ++i) {
      EXPECT_EQ(fa[i].filename(), fb[i].filename());
      const std::string x = read_file(fa[i]), y = read_file(fb[i]);
      EXPECT_FALSE(x.empty()) << fa[i];
      EXPECT_TRUE(x == y) << fa[i] << " differs from " << fb[i];
    }
  }
}

TEST_F(LockstepReplay, TwoReplaysOfTheStereoPipelineWriteByteIdenticalComposites) {
  ASSERT_TRUE(recorded_);
  expect_identical_replays(session_, *dir_ / "stereo_a", *dir_ / "stereo_b", true);
}

// Without any image delay: occlusion_renderer subscribes its image topic after /tf and the
// depth, so the executor applies a frame's poses before it draws the frame.
TEST_F(LockstepReplay, TwoReplaysAreIdenticalWithoutTheImageDelay) {
  ASSERT_TRUE(recorded_);
  expect_identical_replays(session_, *dir_ / "nodelay_a", *dir_ / "nodelay_b", false);
}

// Mesh occlusion: the renderer draws each frame with the depth mesh of that frame, because
// the scenario's frame barrier also waits for /stereo/mesh (stereo_depth publishes it after
// the depth map that triggers the placements).
TEST_F(LockstepReplay, TwoMeshModeReplaysAreIdentical) {
  ASSERT_TRUE(recorded_);
  expect_identical_replays(session_, *dir_ / "mesh_a", *dir_ / "mesh_b", false, "mesh");
}

TEST_F(LockstepReplay, TrueDepthNodeReplacesStereoDepthWithCompleteMaps) {
  ASSERT_TRUE(recorded_);
  const std::string out = *dir_ / "truth";
  replay(session_, out, "truth_depth", "t");
  const auto depth = files_of(out, "stereo_depth_");
  ASSERT_EQ(depth.size(), std::size_t(kFrames)) << out;
  for (const auto& f : depth) {
    auto z = scene::read_pfm(f.string());
    ASSERT_TRUE(z) << f;
    EXPECT_EQ(z->cols, 640);
    EXPECT_EQ(z->rows, 480);
    // The synthetic room's true depth hits a surface at every pixel (stereo leaves holes).
    int unknown = 0;
    float near_m = 1e9f;
    for (int r = 0; r < z->rows; ++r) {
      for (int c = 0; c < z->cols; ++c) {
        const float v = z->at<float>(r, c);
        if (!std::isfinite(v))
          ++unknown;
        else
          near_m = std::min(near_m, v);
      }
    }
    EXPECT_EQ(unknown, 0) << f;
    EXPECT_GT(near_m, 0.1f) << f;
  }
  EXPECT_EQ(files_of(out, "render_composite_").size(), std::size_t(kFrames));
}

TEST_F(LockstepReplay, GtDepthLaunchFileDropsTheCubesOnTheTrueDepth) {
  ASSERT_TRUE(recorded_);
  const std::string out = *dir_ / "gt_depth";
  fs::create_directories(out);  // bag_recorder writes out/session.mcap into an existing folder
  const std::string graph = unique_graph("gt");
  {
    GraphEnv env(graph);
    LauncherProcess l({source_path("launch/experiments/gt_depth.yaml"), "session:=" + session_,
                       "scene:=" + source_path("launch/scenes/synthetic_room.yaml"),
                       "out:=" + out});
    const auto code = l.wait_exit(300);
    ASSERT_TRUE(code.has_value()) << l.output();
    EXPECT_EQ(*code, 0) << l.output();
  }
  EXPECT_EQ(files_of(out, "render_composite_").size(), std::size_t(kFrames)) << out;
  EXPECT_EQ(files_of(out, "stereo_depth_").size(), std::size_t(kFrames)) << out;
  EXPECT_TRUE(fs::exists(out + "/session.mcap"));
  expect_no_segments_left(graph);
}

// The paper's model-based placement through launch/demo.yaml: the tracker registers the room
// from its ArUco markers, placement_solver (collision:=model) drops the cubes onto the
// registered boxes of synthetic_room_models.yaml with FCL, the renderer draws those boxes as
// phantoms (mode:=model). Judged against the recorded truth: the tracked camera is within a
// centimetre of the true one, and with the true camera poses every cube rests with its lowest
// corner on the table top or the book.
TEST_F(LockstepReplay, DemoGraphDropsTheCubesOntoTheRegisteredModels) {
  ASSERT_TRUE(recorded_);
  const std::string out = *dir_ / "model";
  const std::string graph = unique_graph("mb");
  {
    GraphEnv env(graph);
    LauncherProcess l({source_path("launch/demo.yaml"), "session:=" + session_,
                       "scene:=" + source_path("launch/scenes/synthetic_room_models.yaml"),
                       "out:=" + out, "mode:=model", "collision:=model",
                       "markers:=" + source_path("launch/scenes/synthetic_markers.yaml")});
    const auto code = l.wait_exit(300);
    ASSERT_TRUE(code.has_value()) << l.output();
    ASSERT_EQ(*code, 0) << l.output();
  }
  EXPECT_EQ(files_of(out, "render_composite_").size(), std::size_t(kFrames)) << out;
  auto reader = bag::IndexedReader::open(out + "/session.mcap");
  ASSERT_TRUE(reader) << reader.error().message;
  std::map<std::int64_t, scene::Pose> truth;    // T_world_camera_left by stamp
  std::map<std::int64_t, scene::Pose> tracked;  // the tracker's estimate of it
  struct Rest {
    std::string id;
    std::int64_t stamp;
    argraph::PlacementStatus status;
    scene::Pose T_camera_object;
  };
  std::vector<Rest> rests;
  auto read = reader->read_messages({}, [&](const bag::mcap::Channel& c,
                                            const bag::mcap::Message& m) {
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(m.data.data());
    if (c.topic == "/truth/tf" || c.topic == "/tf") {
      for (const auto* t : *flatbuffers::GetRoot<foxglove::FrameTransforms>(bytes)->transforms()) {
        if (t->child_frame_id()->str() != "camera_left" || t->parent_frame_id()->str() != "world")
          continue;
        if (auto T = convert::pose(*t))
          (c.topic == "/tf" ? tracked : truth)[convert::from_time(t->timestamp())] = *T;
      }
    } else if (c.topic == "/placement/result") {
      const auto* r = flatbuffers::GetRoot<argraph::PlacementResult>(bytes);
      Rest x{r->object_id()->str(), std::int64_t(r->stamp_ns()), r->status(),
             scene::Pose::Identity()};
      if (const auto* p = r->pose()) {
        x.T_camera_object.translation() =
            Eigen::Vector3d(p->translation().x(), p->translation().y(), p->translation().z());
        x.T_camera_object.linear() =
            Eigen::Quaterniond(p->qw(), p->qx(), p->qy(), p->qz()).normalized().toRotationMatrix();
      }
      rests.push_back(x);
    }
    return true;
  });
  ASSERT_TRUE(read) << read.error().message;
  ASSERT_EQ(rests.size(), std::size_t(3 * kFrames));
  const std::map<std::string, double> size_m = {
      {"cube_center", 0.1}, {"cube_right", 0.08}, {"cube_near", 0.07}};
  for (const Rest& r : rests) {
    EXPECT_EQ(r.status, argraph::PlacementStatus::RESTED) << r.id << " @" << r.stamp;
    ASSERT_TRUE(truth.count(r.stamp)) << "no true camera pose for stamp " << r.stamp;
    ASSERT_TRUE(tracked.count(r.stamp)) << "no tracked camera pose for stamp " << r.stamp;
    // The tracker's registration from the room's markers is good to millimetres (1.6 m away).
    EXPECT_LT((tracked[r.stamp].translation() - truth[r.stamp].translation()).norm(), 0.01)
        << "stamp " << r.stamp << ": tracked camera at "
        << tracked[r.stamp].translation().transpose() << ", true "
        << truth[r.stamp].translation().transpose();
    const double h = size_m.at(r.id) / 2;
    double lowest = 1e9;
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d corner(k & 1 ? h : -h, k & 2 ? h : -h, k & 4 ? h : -h);
      lowest = std::min(lowest, (truth[r.stamp] * r.T_camera_object * corner).z());
    }
    // Table top at 0.76 m, the book's top at 0.80 m; one paper step is a few millimetres.
    const double gap = std::min(std::abs(lowest - 0.76), std::abs(lowest - 0.80));
    EXPECT_LT(gap, 0.012) << r.id << " @" << r.stamp << ": lowest corner at z " << lowest << " m";
  }
  expect_no_segments_left(graph);
}

}  // namespace
}  // namespace argraph

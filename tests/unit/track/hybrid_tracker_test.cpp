// HybridTracker on the ground-truth sequence of hybrid_sequence.h: the markers leave the
// view on frame ~27, the features carry on for 134 frames. Marker poses come from
// calib::MarkerTracker on the images themselves.
#include <argraph/track/hybrid_tracker.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "hybrid_sequence.h"

namespace argraph::track {
namespace {

using namespace testing;

struct SequenceRun {
  std::vector<HybridPose> poses;
  int first_features = -1;  // first frame whose pose came from the features
};

// Runs the frames `order` (default: 0..kFrames) through a HybridTracker.
SequenceRun run_sequence(const HybridOptions& options, std::vector<int> order = {}) {
  if (order.empty())
    for (int i = 0; i <= kFrames; ++i) order.push_back(i);
  SequenceRun run;
  const cv::Mat key = texture();
  auto markers = calib::MarkerTracker::create(marker_scene(), camera());
  EXPECT_TRUE(markers) << markers.error().message;
  auto tracker = HybridTracker::create(camera(), options);
  EXPECT_TRUE(tracker) << tracker.error().message;
  if (!markers || !tracker) return run;
  for (const int i : order) {
    const cv::Mat img = view(key, i);
    std::optional<MarkerPose> mp;
    auto e = markers->estimate(img);
    if (e) mp = MarkerPose{e->T_camera_world.inverse(), e->quality, e->rms_px, e->num_points};
    if (i == 0) {
      EXPECT_TRUE(e) << "frame 0: " << e.error().message;
    }
    auto r = tracker->update(img, mp, mp ? depth(i) : cv::Mat());
    EXPECT_TRUE(r) << "frame " << i << ": " << r.error().message;
    if (!r) return run;
    if (run.first_features < 0 && r->source == PoseSource::kFeatures)
      run.first_features = int(run.poses.size());
    run.poses.push_back(*r);
  }
  return run;
}

double rot_deg(const scene::Pose& a, const scene::Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180 / M_PI;
}

TEST(HybridTracker, CarriesOnFromMarkersToFeaturesWithoutAJump) {
  if (texture().empty()) GTEST_SKIP() << "python3-skimage data not installed";
  // The hierarchical index: the same figures on every run.
  HybridOptions options;
  options.features.index = FeatureIndex::kHierarchical;
  const SequenceRun run = run_sequence(options);
  ASSERT_EQ(run.poses.size(), size_t(kFrames + 1));
  const int k = run.first_features;
  ASSERT_GT(k, 5) << "markers seen in the first frames";
  // Markers first, then features to the end: at least 100 frames after the markers leave.
  for (int i = 0; i < k; ++i) EXPECT_EQ(run.poses[i].source, PoseSource::kMarker) << i;
  for (int i = k; i <= kFrames; ++i) EXPECT_EQ(run.poses[i].source, PoseSource::kFeatures) << i;
  EXPECT_GE(kFrames - k, 100);
  int keyframes = 0;
  for (const auto& p : run.poses) keyframes += p.keyframe_added;
  EXPECT_GE(keyframes, 3);
  // No jump: around the switch each published step matches the true step within the noise
  // of the marker poses (their frame-to-frame scatter before the switch).
  double noise_m = 0;
  for (int i = 2; i < k; ++i) {
    const double step =
        (run.poses[i].T_world_camera.translation() - run.poses[i - 1].T_world_camera.translation())
            .norm();
    const double truth =
        (T_world_camera(i).translation() - T_world_camera(i - 1).translation()).norm();
    noise_m = std::max(noise_m, std::abs(step - truth));
  }
  for (int i = k; i < k + 3; ++i) {
    const Eigen::Vector3d step =
        run.poses[i].T_world_camera.translation() - run.poses[i - 1].T_world_camera.translation();
    const Eigen::Vector3d truth =
        T_world_camera(i).translation() - T_world_camera(i - 1).translation();
    std::printf(
        "frame %d (%s): step error %.2f mm (marker step noise %.2f mm), blend %.2f mm %.3f deg\n",
        i, i == k ? "switch" : "after", 1e3 * (step - truth).norm(), 1e3 * noise_m,
        1e3 * run.poses[i].blend_m, run.poses[i].blend_angle_deg);
    EXPECT_LE((step - truth).norm(), std::max(noise_m, 1e-3)) << "frame " << i;
    EXPECT_LT(rot_deg(run.poses[i].T_world_camera * run.poses[i - 1].T_world_camera.inverse(),
                      T_world_camera(i) * T_world_camera(i - 1).inverse()),
              0.2)
        << "frame " << i;
  }
  // Trajectory error after the markers left, against the distance travelled since frame 0.
  double travelled = 0, worst_rot = 0, sum_sq = 0, worst_ratio = 0;
  for (int i = 1; i <= kFrames; ++i) {
    travelled += (T_world_camera(i).translation() - T_world_camera(i - 1).translation()).norm();
    if (i < k) continue;
    const double pos =
        (run.poses[i].T_world_camera.translation() - T_world_camera(i).translation()).norm();
    sum_sq += pos * pos;
    worst_ratio = std::max(worst_ratio, pos / travelled);
    worst_rot = std::max(worst_rot, rot_deg(run.poses[i].T_world_camera, T_world_camera(i)));
  }
  const double rms = std::sqrt(sum_sq / (kFrames - k + 1));
  std::printf(
      "markers until frame %d, %d keyframes; %d frames on features: position RMS %.2f mm, worst "
      "%.2f %% of "
      "the %.3f m travelled, worst rotation %.3f deg\n",
      k - 1, keyframes, kFrames - k + 1, 1e3 * rms, 100 * worst_ratio, travelled, worst_rot);
  // The bar, per frame: within 1 % of the distance travelled and 1 degree. The
  // features inherit the error of the marker poses their keyframes came from (4 markers of
  // 84 px at 2 m: a few mm), so the margin is small (worst 0.76 %); with the LSH index, whose
  // matches vary run to run, single frames reached 1.4 %.
  EXPECT_LT(rms, 0.01 * travelled);
  EXPECT_LT(worst_ratio, 0.01);
  EXPECT_LT(worst_rot, 1.0);
}

TEST(HybridTracker, GoesBackToMarkersWithoutAJumpWhenTheyReturn) {
  // Frames 0..36 and back to 0: the markers leave on frame 27 and come back on the way back.
  if (texture().empty()) GTEST_SKIP() << "python3-skimage data not installed";
  std::vector<int> order;
  for (int i = 0; i <= 36; ++i) order.push_back(i);
  for (int i = 35; i >= 0; --i) order.push_back(i);
  HybridOptions options;
  options.features.index = FeatureIndex::kHierarchical;
  const SequenceRun run = run_sequence(options, order);
  ASSERT_EQ(run.poses.size(), order.size());
  int back = -1;  // index in `order` of the first marker pose after the features
  for (size_t j = size_t(std::max(run.first_features, 0)); j < order.size(); ++j)
    if (run.poses[j].source == PoseSource::kMarker) {
      back = int(j);
      break;
    }
  ASSERT_GT(run.first_features, 0);
  ASSERT_GT(back, run.first_features) << "the markers come back";
  for (int j = back; j < back + 3; ++j) {
    const Eigen::Vector3d step =
        run.poses[j].T_world_camera.translation() - run.poses[j - 1].T_world_camera.translation();
    const Eigen::Vector3d truth =
        T_world_camera(order[j]).translation() - T_world_camera(order[j - 1]).translation();
    std::printf("frame %d (%s): step error %.2f mm, blend %.2f mm\n", order[j],
                j == back ? "markers back" : "after", 1e3 * (step - truth).norm(),
                1e3 * run.poses[j].blend_m);
    EXPECT_LT((step - truth).norm(), 0.003) << "frame " << order[j];
    EXPECT_EQ(run.poses[j].source, PoseSource::kMarker);
  }
  // The blend has decayed: the last pose is the markers' own.
  EXPECT_EQ(run.poses.back().blend_m, 0.0);
}

TEST(HybridTracker, WithoutMarkersOrKeyframesThereIsNoPose) {
  auto tracker = HybridTracker::create(camera());
  ASSERT_TRUE(tracker);
  auto r = tracker->update(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), std::nullopt);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, TrackError::kTooFewMatches);
  EXPECT_NE(r.error().message.find("no keyframe"), std::string::npos) << r.error().message;
}

TEST(HybridTracker, LowQualityMarkerPoseIsNotUsed) {
  auto tracker = HybridTracker::create(camera());
  ASSERT_TRUE(tracker);
  MarkerPose weak;
  weak.quality = 0.1;
  auto r = tracker->update(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), weak);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("min_marker_quality"), std::string::npos) << r.error().message;
}

TEST(HybridTracker, BadOptionsAreNamed) {
  HybridOptions o;
  o.blend_frames = -1;
  auto t = HybridTracker::create(camera(), o);
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().code, TrackError::kInvalidOptions);
  EXPECT_NE(t.error().message.find("blend_frames"), std::string::npos);
}

}  // namespace
}  // namespace argraph::track

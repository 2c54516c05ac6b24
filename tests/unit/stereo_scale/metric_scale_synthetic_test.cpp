// The metric scale from ArUco markers in rendered images with ground truth: the synthetic
// room (libs/camera synthetic.h, rendered by libs/render on EGL: Mesa's llvmpipe on CPU
// machines, as every GL test here) seen from several frames of the rig's arc; its markers
// found by libs/calib's detector with the room's scene file (launch/scenes/
// synthetic_markers.yaml: DICT_6X6_250 ids 0-2, 0.18 m, AprilTag corner refinement), each
// marker in each pair a TargetView, as stereo_depth --self-calibrate --marker builds them.
// With the rig's true pose at unit baseline the scale is the true baseline; a small turn of
// the pose about the camera's y axis (the error self-calibration leaves) shows in the scale.
#include <argraph/stereo/metric_scale.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include <argraph/calib/markers.h>
#include <argraph/camera/source.h>
#include <argraph/camera/synthetic.h>

#include "../../support/pose_angles.h"

namespace argraph::stereo {
namespace {

constexpr int kFrames[] = {0, 20, 40, 60, 80, 100};

class SyntheticRoomMarkers : public ::testing::Test {
 protected:
  // Renders the pairs and detects the markers once for the suite.
  static void SetUpTestSuite() {
    views_ = new std::vector<TargetView>();
    auto src = camera::open_source("synthetic:room");
    ASSERT_TRUE(src) << src.error().message;
    auto scene = calib::load_marker_scene(std::string(ARGRAPH_SOURCE_DIR) +
                                          "/launch/scenes/synthetic_markers.yaml");
    ASSERT_TRUE(scene) << scene.error().message;
    const auto cams = (*src)->cameras();
    ASSERT_EQ(cams.size(), 2u);
    auto left = calib::MarkerTracker::create(*scene, cams[0]);
    ASSERT_TRUE(left) << left.error().message;
    auto right = calib::MarkerTracker::create(*scene, cams[1]);
    ASSERT_TRUE(right) << right.error().message;
    const int last = *std::max_element(std::begin(kFrames), std::end(kFrames));
    for (int f = 0; f <= last; ++f) {
      const bool keep = std::find(std::begin(kFrames), std::end(kFrames), f) != std::end(kFrames);
      std::vector<calib::MarkerDetection> dl, dr;
      auto r =
          (*src)->grab(std::chrono::milliseconds(100), [&](std::span<const camera::FrameView> v) {
            if (!keep) return;
            auto image = [&](int s) {
              return cv::Mat(v[s].height_px, v[s].width_px, CV_8UC3,
                             const_cast<std::uint8_t*>(v[s].data), v[s].step_bytes);
            };
            auto l = left->detect(image(0));
            ASSERT_TRUE(l) << l.error().message;
            auto rr = right->detect(image(1));
            ASSERT_TRUE(rr) << rr.error().message;
            dl = *l;
            dr = *rr;
          });
      ASSERT_TRUE(r) << r.error().message;
      for (const calib::MarkerObject& o : scene->objects) {
        auto find = [&](const std::vector<calib::MarkerDetection>& d) {
          return std::find_if(d.begin(), d.end(), [&](const auto& m) { return m.id == o.id; });
        };
        const auto l = find(dl), r = find(dr);
        if (l == dl.end() || r == dr.end()) continue;
        TargetView v;
        const double h = 0.5 * o.size_m;
        v.points_target_m = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
        for (int k = 0; k < 4; ++k) {
          v.left_px.emplace_back(l->corners_px[k].x(), l->corners_px[k].y());
          v.right_px.emplace_back(r->corners_px[k].x(), r->corners_px[k].y());
        }
        v.source = "frame " + std::to_string(f) + " marker " + o.name;
        views_->push_back(v);
      }
    }
  }
  static void TearDownTestSuite() {
    delete views_;
    views_ = nullptr;
  }
  void SetUp() override { ASSERT_NE(views_, nullptr); }

  // The rig's true pose at unit baseline, its rotation turned by `yaw_rad` about the left
  // camera's y axis (down).
  static scene::StereoModel unit_model(double yaw_rad = 0) {
    const auto room = camera::SyntheticRoom::make_default();
    const scene::Pose T_right_left = room.T_world_right(0).inverse() * room.T_world_left(0);
    scene::StereoModel m;
    m.left = room.left;
    m.right = room.right;
    m.right.P = {};
    const Eigen::Matrix3d R =
        T_right_left.rotation() * Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitY()).matrix();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) m.R_right_left[3 * r + c] = R(r, c);
    const Eigen::Vector3d t = T_right_left.translation().normalized();
    m.t_right_left_m = {t.x(), t.y(), t.z()};
    return m;
  }
  static double true_baseline_m() { return camera::SyntheticRoom::make_default().baseline_m; }

  static std::vector<TargetView>* views_;
};
std::vector<TargetView>* SyntheticRoomMarkers::views_ = nullptr;

TEST_F(SyntheticRoomMarkers, TheTruePoseGivesTheRigsTrueBaseline) {
  // Two or three of the room's markers in both images of every pair.
  ASSERT_GE(views_->size(), 2 * std::size(kFrames));
  MetricScaleSummary s;
  auto r = estimate_metric_scale(unit_model(), *views_, {}, &s);
  ASSERT_TRUE(r) << r.error().message;
  std::printf(
      "%zu marker views: scale %.5f m vs true %.5f m (%+.2f%%), reprojection RMS "
      "%.3f px, view spread %.2f%%, %s\n",
      views_->size(), r->scale, true_baseline_m(), 100 * (r->scale / true_baseline_m() - 1),
      s.reprojection_rms_px, 100 * s.view_scale_spread, s.termination.c_str());
  EXPECT_NEAR(r->scale / true_baseline_m(), 1.0, 0.01);
  EXPECT_NEAR(r->model.baseline_m(), true_baseline_m(), 0.01 * true_baseline_m());
  EXPECT_LT(s.reprojection_rms_px, 0.5);
}

// A turn of the right camera about y by a shifts every disparity by about fx * a (the pose
// error self-calibration leaves: 0.11 deg on these pairs, ~1 px of ~35 px), so the depths and
// the scale change by about that fraction, with the sign of the shift.
TEST_F(SyntheticRoomMarkers, AYawErrorOfThePoseShowsInTheScale) {
  auto exact = estimate_metric_scale(unit_model(), *views_);
  ASSERT_TRUE(exact) << exact.error().message;
  const double a = 0.1 * CV_PI / 180;
  auto plus = estimate_metric_scale(unit_model(a), *views_);
  ASSERT_TRUE(plus) << plus.error().message;
  auto minus = estimate_metric_scale(unit_model(-a), *views_);
  ASSERT_TRUE(minus) << minus.error().message;
  const double dp = plus->scale / exact->scale - 1, dm = minus->scale / exact->scale - 1;
  std::printf("yaw +0.1 deg: scale %+.2f%%, -0.1 deg: %+.2f%%\n", 100 * dp, 100 * dm);
  EXPECT_GT(std::abs(dp), 0.01);
  EXPECT_GT(std::abs(dm), 0.01);
  EXPECT_LT(dp * dm, 0) << "opposite turns change the scale the opposite ways";
}

// refine_rig_pose: the markers of known size also hold the pose, so the same 0.1 deg yaw
// error is taken out of it (and of the scale) instead of going into the scale.
TEST_F(SyntheticRoomMarkers, RefiningTheRigPoseTakesTheYawErrorOutOfTheScale) {
  MetricScaleOptions o;
  o.refine_rig_pose = true;
  for (const double deg : {0.1, -0.1, 0.5}) {
    MetricScaleSummary s;
    auto r = estimate_metric_scale(unit_model(deg * CV_PI / 180), *views_, o, &s);
    ASSERT_TRUE(r) << r.error().message;
    const scene::StereoModel truth = unit_model();
    const double rot_deg =
        test_support::rotation_diff_deg(r->model.R_right_left, truth.R_right_left);
    std::printf(
        "yaw %+.1f deg, rig pose refined: scale %+.2f%%, rotation %.3f deg off the "
        "truth (moved %.3f deg), %s\n",
        deg, 100 * (r->scale / true_baseline_m() - 1), rot_deg, s.rig_rotation_change_deg,
        s.termination.c_str());
    EXPECT_TRUE(s.rig_pose_refined);
    EXPECT_NEAR(r->scale / true_baseline_m(), 1.0, 0.01) << deg;
    EXPECT_NEAR(r->model.baseline_m(), r->scale, 1e-12) << "unit baseline in, metric out";
    EXPECT_LT(rot_deg, 0.05) << deg;
    EXPECT_NEAR(s.rig_rotation_change_deg, std::abs(deg), 0.05) << deg;
    // The 3-D residual against the points triangulated with the refined pose: as small as
    // with the true pose (~6.5% of the marker's radius, mostly depth noise).
    EXPECT_LT(s.relative_rms, 0.1) << deg;
  }
}

}  // namespace
}  // namespace argraph::stereo

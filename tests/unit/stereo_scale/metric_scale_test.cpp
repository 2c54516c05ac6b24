// The metric scale of a stereo model from a known target: exact on synthetic views, the
// chessboard stereo calibration's baseline on the opencv-doc pairs (self-calibrated pose,
// unit baseline), proportional to the square size, and clear refusals of bad input.
#include <argraph/stereo/metric_scale.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <argraph/calib/stereo.h>
#include <argraph/stereo/self_calibration.h>

#include "../../support/opencv_doc_pairs.h"
#include "../../support/pose_angles.h"

namespace argraph::stereo {
namespace {

using test_support::direction_diff_deg;
using test_support::doc_image;
using test_support::rotation_diff_deg;

scene::StereoModel unit_model(const scene::StereoModel& m) {
  scene::StereoModel u = m;
  const double b = m.baseline_m();
  for (double& x : u.t_right_left_m) x /= b;
  return u;
}

// A 640x480 rig (f = 500, no distortion), right camera 0.12 m to the right, slightly turned.
scene::StereoModel synthetic_rig() {
  scene::StereoModel m;
  m.left = scene::CameraModel::pinhole(640, 480, 500, 500, 320, 240);
  m.right = scene::CameraModel::pinhole(640, 480, 505, 505, 318, 244);
  cv::Matx33d R;
  cv::Rodrigues(cv::Vec3d(0.01, -0.03, 0.005), R);
  for (int i = 0; i < 9; ++i) m.R_right_left[i] = R.val[i];
  m.t_right_left_m = {-0.12, 0.002, 0.004};
  return m;
}

cv::Point2d project(const scene::CameraModel& c, const cv::Vec3d& X) {
  return {c.fx() * X[0] / X[2] + c.cx(), c.fy() * X[1] / X[2] + c.cy()};
}

// The 9x6 chessboard (25 mm) at rotation `w`, origin `p` (left frame), seen by `m`.
TargetView synthetic_view(const scene::StereoModel& m, const cv::Vec3d& w, const cv::Vec3d& p) {
  TargetView v;
  v.points_target_m = chessboard_points_m(9, 6, 0.025);
  cv::Matx33d Rb;
  cv::Rodrigues(w, Rb);
  const cv::Matx33d R(m.R_right_left.data());
  const cv::Vec3d t(m.t_right_left_m.data());
  for (const auto& q : v.points_target_m) {
    const cv::Vec3d X = Rb * cv::Vec3d(q) + p;
    v.left_px.push_back(project(m.left, X));
    v.right_px.push_back(project(m.right, R * X + t));
  }
  return v;
}

std::vector<TargetView> synthetic_views(const scene::StereoModel& m) {
  return {synthetic_view(m, {0.2, -0.3, 0.1}, {-0.1, -0.05, 0.6}),
          synthetic_view(m, {-0.4, 0.1, 0.3}, {-0.05, -0.08, 0.9})};
}

TEST(MetricScale, SyntheticViewsOfAUnitBaselineModelGiveTheTrueBaseline) {
  const auto rig = synthetic_rig();
  const auto views = synthetic_views(rig);
  MetricScaleSummary s;
  auto r = estimate_metric_scale(unit_model(rig), views, {}, &s);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->scale, rig.baseline_m(), 1e-9);
  EXPECT_NEAR(r->model.baseline_m(), rig.baseline_m(), 1e-9);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r->model.t_right_left_m[i], rig.t_right_left_m[i], 1e-9);
  EXPECT_LT(s.rms_m, 1e-9);
  EXPECT_EQ(s.points, 108);
  ASSERT_EQ(s.views.size(), 2u);
  EXPECT_NEAR(s.views[1].scale, rig.baseline_m(), 1e-9);
  EXPECT_NEAR(s.views[0].mean_depth_m, 0.6, 0.1);
}

TEST(MetricScale, AModelOfAnyBaselineLengthIsRescaledToTheSameMetricBaseline) {
  const auto rig = synthetic_rig();
  const auto views = synthetic_views(rig);
  scene::StereoModel m = unit_model(rig);
  for (double& x : m.t_right_left_m) x *= 7.5;
  m.right.P = {505, 0, 318, -505 * 7.5, 0, 505, 244, 0, 0, 0, 1, 0};
  auto r = estimate_metric_scale(m, views);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->scale, rig.baseline_m() / 7.5, 1e-9);
  EXPECT_NEAR(r->model.baseline_m(), rig.baseline_m(), 1e-9);
  EXPECT_NEAR(r->model.right.P[3], -505 * rig.baseline_m(), 1e-6);  // Tx follows the scale
  EXPECT_EQ(r->model.right.P[0], 505);
}

TEST(MetricScale, PixelNoiseLeavesTheScaleUnbiased) {
  const auto rig = synthetic_rig();
  auto views = synthetic_views(rig);
  cv::RNG rng(7);
  for (auto& v : views)
    for (std::size_t i = 0; i < v.left_px.size(); ++i) {
      v.left_px[i] += cv::Point2d(rng.gaussian(0.2), rng.gaussian(0.2));
      v.right_px[i] += cv::Point2d(rng.gaussian(0.2), rng.gaussian(0.2));
    }
  MetricScaleSummary s;
  auto r = estimate_metric_scale(unit_model(rig), views, {}, &s);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->scale / rig.baseline_m(), 1.0, 0.01);
  EXPECT_GT(s.rms_m, 0);
  // The image residual stays at the pixel noise (0.2 px) though the 3-D one is depth noise.
  EXPECT_GT(s.reprojection_rms_px, 0.05);
  EXPECT_LT(s.reprojection_rms_px, 0.3);
}

TEST(MetricScale, AnArucoMarkersFourCornersGiveTheScale) {
  const auto rig = synthetic_rig();
  const double side = 0.1;  // OpenCV's corner order: top-left, top-right, bottom-right, bottom-left
  const std::vector<cv::Point3d> corners{{-side / 2, side / 2, 0},
                                         {side / 2, side / 2, 0},
                                         {side / 2, -side / 2, 0},
                                         {-side / 2, -side / 2, 0}};
  const cv::Matx33d R(rig.R_right_left.data());
  const cv::Vec3d t(rig.t_right_left_m.data());
  cv::RNG rng(3);
  for (double noise_px : {0.0, 0.1}) {
    TargetView v;
    v.points_target_m = corners;
    cv::Matx33d Rm;
    cv::Rodrigues(cv::Vec3d(CV_PI + 0.3, 0.2, 0.1), Rm);  // facing the camera, tilted
    for (const auto& q : corners) {
      const cv::Vec3d X = Rm * cv::Vec3d(q) + cv::Vec3d(0.05, 0.02, 0.5);
      v.left_px.push_back(project(rig.left, X) +
                          cv::Point2d(rng.gaussian(noise_px), rng.gaussian(noise_px)));
      v.right_px.push_back(project(rig.right, R * X + t) +
                           cv::Point2d(rng.gaussian(noise_px), rng.gaussian(noise_px)));
    }
    MetricScaleSummary s;
    auto r = estimate_metric_scale(unit_model(rig), {v}, {}, &s);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_NEAR(r->model.baseline_m() / rig.baseline_m(), 1.0, noise_px == 0 ? 1e-9 : 0.01)
        << "noise " << noise_px << " px";
    EXPECT_EQ(s.points, 4);
  }
}

TEST(MetricScale, AWrongDetectionIsAPoorFitWithItsResidualReported) {
  const auto rig = synthetic_rig();
  auto views = synthetic_views(rig);
  // The second view's right corners shifted as if two rows were swapped in the detection.
  auto& v = views[1];
  for (int c = 0; c < 9; ++c) std::swap(v.right_px[c], v.right_px[9 + c]);
  v.source = "swapped";
  MetricScaleSummary s;
  auto r = estimate_metric_scale(unit_model(rig), views, {}, &s);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, MetricScaleError::kPoorFit) << r.error().message;
  EXPECT_NE(r.error().message.find("swapped"), std::string::npos) << r.error().message;
  std::printf("swapped rows: %.2f px (the other view %.3f px)\n", s.views[1].reprojection_rms_px,
              s.views[0].reprojection_rms_px);
  EXPECT_EQ(s.worst_view, 1);
  EXPECT_GT(s.views[1].reprojection_rms_px, 2.0);
  EXPECT_LT(s.views[0].reprojection_rms_px, s.views[1].reprojection_rms_px);
  EXPECT_GT(s.rms_m, 0);
}

TEST(MetricScale, DegenerateInputsAreRefusedWithTheirReason) {
  const auto rig = synthetic_rig();
  const auto unit = unit_model(rig);
  const auto good = synthetic_views(rig);
  auto code = [&](const scene::StereoModel& m, const std::vector<TargetView>& v,
                  const MetricScaleOptions& o = {}) {
    auto r = estimate_metric_scale(m, v, o);
    EXPECT_FALSE(r);
    return r ? std::make_pair(MetricScaleError::kInvalidInput, std::string("succeeded"))
             : std::make_pair(r.error().code, r.error().message);
  };
  auto [c0, m0] = code(unit, {});
  EXPECT_EQ(c0, MetricScaleError::kInvalidInput);
  EXPECT_NE(m0.find("no target views"), std::string::npos) << m0;

  auto mismatched = good;
  mismatched[0].right_px.pop_back();
  auto [c1, m1] = code(unit, mismatched);
  EXPECT_EQ(c1, MetricScaleError::kInvalidInput);
  EXPECT_NE(m1.find("53 right pixels"), std::string::npos) << m1;

  auto two = good;
  two[1].left_px.resize(2);
  two[1].right_px.resize(2);
  two[1].points_target_m.resize(2);
  auto [c2, m2] = code(unit, two);
  EXPECT_EQ(c2, MetricScaleError::kDegenerate);
  EXPECT_NE(m2.find("view 1: 2 points"), std::string::npos) << m2;

  auto line = good;  // the first row of corners only: collinear
  line[0].left_px.resize(9);
  line[0].right_px.resize(9);
  line[0].points_target_m.resize(9);
  auto [c3, m3] = code(unit, line);
  EXPECT_EQ(c3, MetricScaleError::kDegenerate);
  EXPECT_NE(m3.find("collinear"), std::string::npos) << m3;

  auto zero = unit;
  zero.t_right_left_m = {0, 0, 0};
  auto [c4, m4] = code(zero, good);
  EXPECT_EQ(c4, MetricScaleError::kInvalidInput);
  EXPECT_NE(m4.find("baseline"), std::string::npos) << m4;

  auto behind = good;  // left and right swapped: negative disparity, rays meet behind
  std::swap(behind[0].left_px, behind[0].right_px);
  auto [c5, m5] = code(unit, behind);
  EXPECT_EQ(c5, MetricScaleError::kDegenerate);
  EXPECT_NE(m5.find("behind"), std::string::npos) << m5;

  auto nan = good;
  nan[1].left_px[4].x = std::nan("");
  auto [c6, m6] = code(unit, nan);
  EXPECT_EQ(c6, MetricScaleError::kInvalidInput);
  EXPECT_NE(m6.find("point 4 is not finite"), std::string::npos) << m6;

  auto no_focal = unit;
  no_focal.right.K[0] = 0;
  EXPECT_EQ(code(no_focal, good).first, MetricScaleError::kInvalidInput);

  auto not_rotation = unit;
  not_rotation.R_right_left[0] = 2;
  EXPECT_EQ(code(not_rotation, good).first, MetricScaleError::kInvalidInput);

  MetricScaleOptions bad;
  bad.max_reprojection_rms_px = 0;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("max_reprojection_rms_px"), std::string::npos) << why;
  EXPECT_EQ(code(unit, good, bad).first, MetricScaleError::kInvalidOptions);
  MetricScaleOptions rig_without_refine;
  rig_without_refine.refine = false;
  rig_without_refine.refine_rig_pose = true;
  EXPECT_FALSE(rig_without_refine.IsValid(&why));
  EXPECT_NE(why.find("refine_rig_pose needs refine"), std::string::npos) << why;
}

TEST(MetricScale, ChessboardPointsFollowOpenCvCornerOrder) {
  const auto p = chessboard_points_m(9, 6, 0.03);
  ASSERT_EQ(p.size(), 54u);
  EXPECT_EQ(p[1], cv::Point3d(0.03, 0, 0));
  EXPECT_EQ(p[9], cv::Point3d(0, 0.03, 0));
  EXPECT_NEAR(p[53].x, 0.24, 1e-12);
  EXPECT_NEAR(p[53].y, 0.15, 1e-12);
  EXPECT_TRUE(chessboard_points_m(1, 6, 0.03).empty());
  EXPECT_TRUE(chessboard_points_m(9, 6, 0).empty());
}

// The opencv-doc pairs: the reference is argraph::calib's chessboard stereo calibration
// (each camera's intrinsics, then cv::stereoCalibrate).
class ChessboardPairs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!cv::haveImageReader(doc_image("left", 1))) return;
    auto [lp, rp] = test_support::doc_pairs();
    auto obs = calib::detect_stereo_pairs(lp, rp, calib::BoardSpec{}, {}, nullptr);
    ASSERT_TRUE(obs) << obs.error().message;
    auto ref = calib::calibrate_stereo(obs->first, obs->second);
    ASSERT_TRUE(ref) << ref.error().message;
    ref_ = new scene::StereoModel(ref->model);
    views_ = new std::vector<TargetView>();
    for (std::size_t v = 0; v < obs->first.size(); ++v) {
      const auto& l = obs->first[v];
      const auto& r = obs->second[v];
      ASSERT_EQ(l.ids, r.ids);
      TargetView tv;
      tv.source = l.source;
      for (std::size_t i = 0; i < l.ids.size(); ++i) {
        tv.left_px.emplace_back(l.pixels_px[i].x(), l.pixels_px[i].y());
        tv.right_px.emplace_back(r.pixels_px[i].x(), r.pixels_px[i].y());
        const auto& q = l.points_board_m[i];
        tv.points_target_m.emplace_back(q.x(), q.y(), q.z());
      }
      views_->push_back(tv);
    }
    std::vector<cv::Mat> left, right;
    for (std::size_t i = 0; i < lp.size(); ++i) {
      left.push_back(cv::imread(lp[i], cv::IMREAD_GRAYSCALE));
      right.push_back(cv::imread(rp[i], cv::IMREAD_GRAYSCALE));
    }
    auto self = self_calibrate(left, right, ref->model, 1.0);
    ASSERT_TRUE(self) << self.error().message;
    self_ = new scene::StereoModel(*self);
  }
  static void TearDownTestSuite() {
    delete ref_;
    delete views_;
    delete self_;
    ref_ = self_ = nullptr;
    views_ = nullptr;
  }
  void SetUp() override {
    if (!cv::haveImageReader(doc_image("left", 1)))
      GTEST_SKIP() << "opencv-doc images not installed";
    ASSERT_NE(self_, nullptr);
  }
  static scene::StereoModel* ref_;
  static scene::StereoModel* self_;
  static std::vector<TargetView>* views_;
};
scene::StereoModel* ChessboardPairs::ref_ = nullptr;
scene::StereoModel* ChessboardPairs::self_ = nullptr;
std::vector<TargetView>* ChessboardPairs::views_ = nullptr;

TEST_F(ChessboardPairs, TheCalibratedPoseGivesTheStereoCalibrationBaseline) {
  MetricScaleSummary s;
  auto r = estimate_metric_scale(unit_model(*ref_), *views_, {}, &s);
  ASSERT_TRUE(r) << r.error().message;
  const double ratio = r->model.baseline_m() / ref_->baseline_m();
  std::printf(
      "chessboard, calibrated pose: baseline %.5f m vs %.5f m (ratio %.5f), rms %.3f px, "
      "%.3f mm (%.3f%%), view scale spread %.3f%%\n",
      r->model.baseline_m(), ref_->baseline_m(), ratio, s.reprojection_rms_px, s.rms_m * 1e3,
      100 * s.relative_rms, 100 * s.view_scale_spread);
  EXPECT_NEAR(ratio, 1.0, 0.005);
  EXPECT_EQ(s.views.size(), views_->size());
}

TEST_F(ChessboardPairs, TheSelfCalibratedPoseGivesTheStereoCalibrationBaseline) {
  MetricScaleSummary s;
  auto r = estimate_metric_scale(*self_, *views_, {}, &s);
  ASSERT_TRUE(r) << r.error().message;
  const double ratio = r->model.baseline_m() / ref_->baseline_m();
  std::printf(
      "chessboard, self-calibrated pose: baseline %.5f m vs %.5f m (ratio %.5f), rms "
      "%.3f px, %.3f mm (%.3f%%), view scale spread %.3f%%, worst view %.3f px\n",
      r->model.baseline_m(), ref_->baseline_m(), ratio, s.reprojection_rms_px, s.rms_m * 1e3,
      100 * s.relative_rms, 100 * s.view_scale_spread, s.views[s.worst_view].reprojection_rms_px);
  EXPECT_NEAR(ratio, 1.0, 0.03);
  // The direction is the self-calibrated one, only the length changed.
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(r->model.t_right_left_m[i] / r->scale, self_->t_right_left_m[i], 1e-12);
}

// refine_rig_pose: the boards also refine the self-calibrated rotation and direction (a
// stereo calibration with the intrinsics fixed), so its error leaves the baseline.
TEST_F(ChessboardPairs, RefiningTheRigPoseBringsTheSelfCalibratedBaselineToTheCalibrations) {
  MetricScaleOptions o;
  o.refine_rig_pose = true;
  MetricScaleSummary s;
  auto r = estimate_metric_scale(*self_, *views_, o, &s);
  ASSERT_TRUE(r) << r.error().message;
  const double ratio = r->model.baseline_m() / ref_->baseline_m();
  const double rot_deg = rotation_diff_deg(r->model.R_right_left, ref_->R_right_left);
  const double dir_deg = direction_diff_deg(r->model.t_right_left_m, ref_->t_right_left_m);
  std::printf(
      "chessboard, self-calibrated pose refined on the boards: baseline %.5f m vs %.5f m "
      "(ratio %.5f), rotation %.3f deg and direction %.3f deg off stereoCalibrate's; %s\n",
      r->model.baseline_m(), ref_->baseline_m(), ratio, rot_deg, dir_deg, s.termination.c_str());
  EXPECT_TRUE(s.rig_pose_refined);
  EXPECT_NEAR(ratio, 1.0, 0.005);
  EXPECT_LT(rot_deg, 0.1);
  EXPECT_LT(dir_deg, 0.2);
  EXPECT_EQ(r->model.left.P, (std::array<double, 12>{})) << "the input's rectification is reset";
}

TEST_F(ChessboardPairs, TheRefinementLowersTheImageResidualOfTheClosedForm) {
  MetricScaleOptions closed;
  closed.refine = false;
  MetricScaleSummary sc, sr;
  auto c = estimate_metric_scale(unit_model(*ref_), *views_, closed, &sc);
  auto r = estimate_metric_scale(unit_model(*ref_), *views_, {}, &sr);
  ASSERT_TRUE(c) << c.error().message;
  ASSERT_TRUE(r) << r.error().message;
  std::printf("closed form: %.3f px, ratio %.5f; refined: %.3f px, ratio %.5f (%s)\n",
              sc.reprojection_rms_px, c->model.baseline_m() / ref_->baseline_m(),
              sr.reprojection_rms_px, r->model.baseline_m() / ref_->baseline_m(),
              sr.termination.c_str());
  EXPECT_FALSE(sc.refined);
  EXPECT_TRUE(sr.refined);
  EXPECT_LT(sr.reprojection_rms_px, sc.reprojection_rms_px);
  EXPECT_NE(sr.termination.find("refined in"), std::string::npos) << sr.termination;
}

TEST_F(ChessboardPairs, TheBaselineIsProportionalToTheSquareSize) {
  auto base = estimate_metric_scale(*self_, *views_);
  ASSERT_TRUE(base) << base.error().message;
  auto doubled = *views_;
  for (auto& v : doubled)
    for (auto& p : v.points_target_m) p *= 2.0;
  auto r = estimate_metric_scale(*self_, doubled);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->model.baseline_m() / base->model.baseline_m(), 2.0, 1e-9);
}

TEST_F(ChessboardPairs, OneViewAloneGivesTheBaselineToo) {
  auto r = estimate_metric_scale(*self_, {views_->front()});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->model.baseline_m() / ref_->baseline_m(), 1.0, 0.05);
}

TEST_F(ChessboardPairs, AReversedCornerOrderInOneImageIsRefused) {
  auto views = *views_;
  std::reverse(views[2].right_px.begin(), views[2].right_px.end());
  MetricScaleSummary s;
  auto r = estimate_metric_scale(*self_, views, {}, &s);
  ASSERT_FALSE(r);
  std::printf("reversed corners: %s\n", r.error().message.c_str());
  EXPECT_TRUE(r.error().code == MetricScaleError::kPoorFit ||
              r.error().code == MetricScaleError::kDegenerate)
      << r.error().message;
  EXPECT_NE(r.error().message.find(views[2].source), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace argraph::stereo

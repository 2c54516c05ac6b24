// Self-calibrating stereo: relative pose from images against the chessboard calibration,
// recovery of a perturbed Middlebury rectification, and the clear failures.
#include <argraph/stereo/self_calibration.h>

#include <cstdio>
#include <cstdlib>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/calib/stereo.h>
#include <argraph/stereo/pipeline.h>

#include "../../../bench/stereo/datasets.h"
#include "../../../bench/stereo/perturbed_pair.h"
#include "test_util.h"

#include "../../support/opencv_doc_pairs.h"

namespace argraph::stereo {
namespace {

using testing::direction_diff_deg;
using testing::rodrigues;
using testing::rotation_diff_deg;
using testing::to_matx;
using testing::to_vec;

constexpr const char* kSk = "/usr/lib/python3/dist-packages/skimage/data/";

using test_support::doc_image;

// Synthetic correspondences: random points 2..6 m in front of the left camera, seen by a
// right camera at X_right = R * X_left + t, with Gaussian pixel noise.
Correspondences synthetic(const cv::Matx33d& R, const cv::Vec3d& t, const scene::CameraModel& cam,
                          int n, double noise_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-1.5, 1.5), uz(2.0, 6.0);
  std::normal_distribution<double> nz(0.0, noise_px);
  Correspondences c;
  while (int(c.left_px.size()) < n) {
    cv::Vec3d X(ux(rng), ux(rng), uz(rng));
    cv::Vec3d Y = R * X + t;
    if (Y[2] <= 0.1) continue;
    cv::Point2d l(cam.fx() * X[0] / X[2] + cam.cx(), cam.fy() * X[1] / X[2] + cam.cy());
    cv::Point2d r(cam.fx() * Y[0] / Y[2] + cam.cx(), cam.fy() * Y[1] / Y[2] + cam.cy());
    if (l.x < 0 || l.y < 0 || l.x > cam.width_px || l.y > cam.height_px) continue;
    if (r.x < 0 || r.y < 0 || r.x > cam.width_px || r.y > cam.height_px) continue;
    c.left_px.push_back(l + cv::Point2d(nz(rng), nz(rng)));
    c.right_px.push_back(r + cv::Point2d(nz(rng), nz(rng)));
  }
  return c;
}

TEST(SelfCalibration, SyntheticCorrespondencesGiveTheTruePose) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 500, 500, 320, 240);
  const cv::Matx33d R = rodrigues({0.02, -0.05, 0.01});
  const cv::Vec3d t = cv::normalize(cv::Vec3d(-0.2, 0.01, 0.02));
  auto c = synthetic(R, t, cam, 300, 0.5, 1);
  RelativePoseSummary s;
  auto pose = estimate_relative_pose(c, cam, cam, {}, &s);
  ASSERT_TRUE(pose) << pose.error().message;
  EXPECT_LT(rotation_diff_deg(to_matx(pose->R_right_left), R), 0.25);
  EXPECT_LT(direction_diff_deg(to_vec(pose->t_right_left_unit), t), 1.0);
  EXPECT_TRUE(s.refined);
  EXPECT_GT(s.ransac_inliers, 200);
  EXPECT_LE(s.rms_after_px, s.rms_before_px + 1e-9);
}

// A narrow-angle rig (450 px at f = 1000, as the Middlebury pairs): the yaw is seen only
// through the second-order vertical parallax, so RANSAC's five-point model is 3-25 mrad off
// and its inlier set is biased towards it; refinement with inlier re-selection must still
// find the yaw to a fraction of a mrad (1 mrad = 1 px of disparity here).
TEST(SelfCalibration, NarrowAngleRigYawIsRecovered) {
  const auto cam = scene::CameraModel::pinhole(450, 375, 1000, 1000, 225, 187);
  for (double noise : {0.3, 1.0}) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> ux(-0.25, 0.25), uy(-0.2, 0.2), uz(2.0, 6.0);
    std::normal_distribution<double> nz(0.0, noise);
    Correspondences c;
    while (c.left_px.size() < 10000) {
      const double z = uz(rng);
      const cv::Vec3d X(ux(rng) * z, uy(rng) * z, z);
      const cv::Vec3d Y = X + cv::Vec3d(-0.16, 0, 0);
      c.left_px.emplace_back(1000 * X[0] / X[2] + 225 + nz(rng),
                             1000 * X[1] / X[2] + 187 + nz(rng));
      c.right_px.emplace_back(1000 * Y[0] / Y[2] + 225 + nz(rng),
                              1000 * Y[1] / Y[2] + 187 + nz(rng));
    }
    RelativePoseSummary s;
    auto p = estimate_relative_pose(c, cam, cam, {}, &s);
    ASSERT_TRUE(p) << p.error().message;
    cv::Vec3d w;
    cv::Rodrigues(cv::Mat(to_matx(p->R_right_left)), w);
    EXPECT_LT(cv::norm(w), 0.7e-3)
        << "noise " << noise << ": rotation error " << cv::norm(w) * 1e3 << " mrad";
    EXPECT_LT(direction_diff_deg(to_vec(p->t_right_left_unit), cv::Vec3d(-1, 0, 0)), 0.5)
        << "noise " << noise;
    EXPECT_GE(s.refine_rounds, 1);
    EXPECT_GT(s.final_inliers, 8000);
  }
}

// The exact pair both rendered tests use: three textured planes, the right camera rotated by
// (0.004, -0.008, 0.006) rad with a 0.12 m baseline, f = 700 at 640x480.
struct RenderedPair {
  cv::Size size{640, 480};
  double f = 700, B = 0.12;
  cv::Matx33d K{f, 0, 319.5, 0, f, 239.5, 0, 0, 1};
  cv::Matx33d R = rodrigues({0.004, -0.008, 0.006});
  cv::Vec3d t = R * cv::Vec3d(-B, 0, 0);
  cv::Mat left, right;
  scene::StereoModel intr;
  RenderedPair() {
    const testing::PlaneScene scene;
    left = testing::render(scene, K, cv::Matx33d::eye(), cv::Vec3d(0, 0, 0), size);
    right = testing::render(scene, K, R, t, size);
    intr.left = intr.right =
        scene::CameraModel::pinhole(size.width, size.height, f, f, 319.5, 239.5);
  }
};

// An exact pair rendered by the test (three textured planes, a known rotation and baseline
// of the right camera): the images carry no calibration error of their own, so what is
// left is the estimator's. Both the feature-based and the dense estimate must find the yaw
// to a small fraction of a mrad (0.1 mrad = 0.07 px of disparity at f = 700).
TEST(SelfCalibration, RenderedPairGivesTheTruePose) {
  const RenderedPair pair;
  const double B = pair.B;
  const cv::Matx33d R = pair.R;
  const cv::Vec3d t = pair.t;
  const cv::Mat &left = pair.left, &right = pair.right;
  const scene::StereoModel& intr = pair.intr;
  for (int dense : {0, 1}) {
    SelfCalibrationOptions so;
    so.dense.iterations = dense;
    SelfCalibrationSummary s;
    auto m = self_calibrate({left}, {right}, intr, B, so, &s);
    ASSERT_TRUE(m) << m.error().message;
    cv::Vec3d w;
    cv::Rodrigues(cv::Mat(to_matx(m->R_right_left) * R.t()), w);
    const double dir = direction_diff_deg(to_vec(m->t_right_left_m), t);
    std::printf(
        "rendered, dense rounds %d: %d matches, %d dense blocks, %d inliers, rms %.3f px, "
        "rotation error (%.3f, %.3f, %.3f) mrad, baseline direction %.3f deg\n",
        dense, s.matching.matches, s.dense_correspondences, s.pose.final_inliers,
        s.pose.rms_after_px, w[0] * 1e3, w[1] * 1e3, w[2] * 1e3, dir);
    EXPECT_LT(cv::norm(w), 0.2e-3) << "dense rounds " << dense;
    EXPECT_LT(dir, 0.1) << "dense rounds " << dense;
    if (dense) {
      EXPECT_GT(s.dense_correspondences, 5000);
    }
  }
}

// Dense matches of a pair rectified by a pose `yaw_off` away in yaw from the truth, and the
// yaw error (rad) of the pose estimated from them.
double dense_yaw_error(const cv::Mat& left, const cv::Mat& right, const scene::StereoModel& intr,
                       const cv::Matx33d& R, const cv::Vec3d& t, double yaw_off,
                       const DenseRefineOptions& o, RelativePoseSummary* s) {
  scene::StereoModel start = intr;
  const cv::Matx33d R_start = rodrigues({0, yaw_off, 0}) * R;
  for (int i = 0; i < 9; ++i) start.R_right_left[i] = R_start.val[i];
  for (int i = 0; i < 3; ++i) start.t_right_left_m[i] = t[i];
  auto dense = match_dense({left}, {right}, start, o);
  EXPECT_TRUE(dense) << dense.error().message;
  if (!dense) return 1.0;
  EXPECT_GT(dense->left_px.size(), 2000u);
  auto p = estimate_relative_pose(*dense, intr.left, intr.right, {}, s);
  EXPECT_TRUE(p) << p.error().message;
  if (!p) return 1.0;
  cv::Vec3d w;
  cv::Rodrigues(cv::Mat(to_matx(p->R_right_left) * R.t()), w);
  return w[1];
}

// On exact renders the dense matches give the true yaw whatever pose rectified the pair,
// and the covariance-based standard deviation is reported.
TEST(SelfCalibration, RenderedPairDenseMatchesGiveTheTrueYawFromAnOffStart) {
  const RenderedPair pair;
  const cv::Matx33d R = pair.R;
  const cv::Vec3d t = pair.t;
  const cv::Mat &left = pair.left, &right = pair.right;
  const scene::StereoModel& intr = pair.intr;
  for (double yaw_off : {-3e-3, 3e-3}) {
    RelativePoseSummary s;
    const double yaw = dense_yaw_error(left, right, intr, R, t, yaw_off, DenseRefineOptions{}, &s);
    std::printf("rendered, dense from %+.0f mrad off: yaw error %.3f mrad (std %.4f)\n",
                yaw_off * 1e3, yaw * 1e3, s.rotation_std_rad[1] * 1e3);
    EXPECT_LT(std::abs(yaw), 0.25e-3) << "start off by " << yaw_off * 1e3 << " mrad";
    EXPECT_GT(s.rotation_std_rad[1], 0.0);
    EXPECT_LT(s.rotation_std_rad[1], 0.05e-3);
  }
}

// The dense stage must measure the vertical parallax the pair has, not echo the pose that
// rectified it. Blocks matched between two resampled (rectified) images were pulled towards
// the whole pixels the rectification put there: on perturbed teddy the dense yaw moved 0.42
// mrad per mrad of starting yaw error (2.5 mrad between starts 3 mrad either side of the
// truth), and two rounds drifted to -3.5 mrad. Blocks cut from the raw left image, the raw
// right one sampled bicubically: 1.1 mrad between those starts.
TEST(SelfCalibration, DenseYawDoesNotFollowTheStartingPoseOnARealPair) {
  const char* dir = std::getenv("ARGRAPH_DATA_DIR");
  if (dir == nullptr || *dir == '\0') GTEST_SKIP() << "ARGRAPH_DATA_DIR unset (Middlebury teddy)";
  const std::string p = std::string(dir) + "/middlebury-2003/teddy/";
  const cv::Mat left_full = cv::imread(p + "im2.png", cv::IMREAD_COLOR);
  const cv::Mat right_full = cv::imread(p + "im6.png", cv::IMREAD_COLOR);
  if (left_full.empty() || right_full.empty()) GTEST_SKIP() << "no Middlebury teddy in " << p;
  // bench_selfcal's perturbation: the right camera turned, the pair cropped to where the
  // warped right image is defined.
  const double f = 1000, cx = 0.5 * (left_full.cols - 1), cy = 0.5 * (left_full.rows - 1);
  const cv::Matx33d K(f, 0, cx, 0, f, cy, 0, 0, 1);
  const cv::Matx33d R = rodrigues({0.006, -0.010, 0.008});
  cv::Mat warped;
  cv::warpPerspective(right_full, warped, cv::Mat(K * R * K.inv()), right_full.size(),
                      cv::INTER_LANCZOS4, cv::BORDER_CONSTANT);
  const int m = 14;
  const cv::Rect roi(m, m, left_full.cols - 2 * m, left_full.rows - 2 * m);
  const cv::Mat left = left_full(roi).clone(), right = warped(roi).clone();
  scene::StereoModel intr;
  intr.left = intr.right = scene::CameraModel::pinhole(left.cols, left.rows, f, f, cx - m, cy - m);
  const cv::Vec3d t = R * cv::Vec3d(-0.16, 0, 0);
  DenseRefineOptions o;
  o.matcher.num_disparities = 80;
  const double lo = dense_yaw_error(left, right, intr, R, t, -3e-3, o, nullptr);
  const double hi = dense_yaw_error(left, right, intr, R, t, 3e-3, o, nullptr);
  std::printf("teddy, dense from -3 / +3 mrad off: yaw error %.3f / %.3f mrad\n", lo * 1e3,
              hi * 1e3);
  EXPECT_LT(std::abs(hi - lo), 2.0e-3);
}

TEST(SelfCalibration, PureRotationIsReportedAsDegenerate) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 500, 500, 320, 240);
  auto c = synthetic(rodrigues({0.01, 0.08, 0.0}), cv::Vec3d(0, 0, 0), cam, 200, 0.3, 2);
  auto pose = estimate_relative_pose(c, cam, cam);
  ASSERT_FALSE(pose);
  EXPECT_EQ(pose.error().code, SelfCalibError::kDegenerate) << pose.error().message;
}

TEST(SelfCalibration, TexturelessImagesFailWithTooFewMatches) {
  cv::Mat flat(480, 640, CV_8UC1, cv::Scalar(128));
  scene::StereoModel m;
  m.left = m.right = scene::CameraModel::pinhole(640, 480, 500, 500, 320, 240);
  SelfCalibrationSummary s;
  auto r = self_calibrate({flat}, {flat}, m, 0.1, {}, &s);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, SelfCalibError::kTooFewMatches) << r.error().message;
  EXPECT_EQ(s.matching.matches, 0);
}

TEST(SelfCalibration, BadInputsAndOptionsAreNamed) {
  scene::StereoModel m;
  m.left = m.right = scene::CameraModel::pinhole(640, 480, 500, 500, 320, 240);
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(0));
  auto no_pairs = self_calibrate({}, {}, m, 0.1);
  ASSERT_FALSE(no_pairs);
  EXPECT_EQ(no_pairs.error().code, SelfCalibError::kInvalidInput);
  auto no_baseline = self_calibrate({img}, {img}, m, 0.0);
  ASSERT_FALSE(no_baseline);
  EXPECT_NE(no_baseline.error().message.find("baseline_m"), std::string::npos);
  SelfCalibrationOptions o;
  o.features.ratio = 1.5;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("ratio"), std::string::npos);
  auto bad = self_calibrate({img}, {img}, m, 0.1, o);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, SelfCalibError::kInvalidOptions);
  SelfCalibrationOptions od;
  od.dense.block_px = 10;
  EXPECT_FALSE(od.IsValid(&why));
  EXPECT_NE(why.find("dense.block_px"), std::string::npos) << why;
  od = {};
  od.dense.matcher.num_disparities = 20;  // SGBM needs a multiple of 16
  EXPECT_FALSE(od.IsValid(&why));
  EXPECT_NE(why.find("dense.matcher"), std::string::npos) << why;
  auto bad_dense = self_calibrate({img}, {img}, m, 0.1, od);
  ASSERT_FALSE(bad_dense);
  EXPECT_EQ(bad_dense.error().code, SelfCalibError::kInvalidOptions);
  auto no_dense = match_dense({}, {}, m);
  ASSERT_FALSE(no_dense);
  EXPECT_EQ(no_dense.error().code, SelfCalibError::kInvalidInput);
  m.R_right_left = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.t_right_left_m = {-0.1, 0, 0};
  const cv::Mat small(240, 320, CV_8UC1, cv::Scalar(0));
  auto uneven_dense = match_dense({img}, {small}, m);
  ASSERT_FALSE(uneven_dense);
  EXPECT_EQ(uneven_dense.error().code, SelfCalibError::kInvalidInput);
  EXPECT_NE(uneven_dense.error().message.find("320x240"), std::string::npos)
      << uneven_dense.error().message;
  auto two_maps = match_dense({img}, {img}, m, {}, {cv::Mat(480, 640, CV_32FC1), cv::Mat()});
  ASSERT_FALSE(two_maps);
  EXPECT_EQ(two_maps.error().code, SelfCalibError::kInvalidInput);
  auto int_map = match_dense({img}, {img}, m, {}, {cv::Mat(480, 640, CV_16SC1)});
  ASSERT_FALSE(int_map);
  EXPECT_NE(int_map.error().message.find("CV_32FC1"), std::string::npos) << int_map.error().message;
  DenseRefineOptions bad_block;
  bad_block.block_px = 4;
  auto bad_block_dense = match_dense({img}, {img}, m, bad_block);
  ASSERT_FALSE(bad_block_dense);
  EXPECT_EQ(bad_block_dense.error().code, SelfCalibError::kInvalidOptions);
  Correspondences uneven;
  uneven.left_px.resize(3);
  auto un = estimate_relative_pose(uneven, m.left, m.right);
  ASSERT_FALSE(un);
  EXPECT_EQ(un.error().code, SelfCalibError::kInvalidInput);
}

TEST(SelfCalibration, ChessboardPairsAgreeWithTheBoardCalibration) {
  if (!cv::haveImageReader(doc_image("left", 1))) GTEST_SKIP() << "opencv-doc images not installed";
  auto [lp, rp] = test_support::doc_pairs();
  auto views = calib::detect_stereo_pairs(lp, rp, calib::BoardSpec{}, {}, nullptr);
  ASSERT_TRUE(views) << views.error().message;
  auto ref = calib::calibrate_stereo(views->first, views->second);
  ASSERT_TRUE(ref) << ref.error().message;
  std::vector<cv::Mat> left, right;
  for (std::size_t i = 0; i < lp.size(); ++i) {
    left.push_back(cv::imread(lp[i], cv::IMREAD_GRAYSCALE));
    right.push_back(cv::imread(rp[i], cv::IMREAD_GRAYSCALE));
  }
  SelfCalibrationSummary s;
  const double baseline = ref->model.baseline_m();
  auto m = self_calibrate(left, right, ref->model, baseline, {}, &s);
  ASSERT_TRUE(m) << m.error().message;
  const double rot = rotation_diff_deg(to_matx(m->R_right_left), to_matx(ref->model.R_right_left));
  const double dir =
      direction_diff_deg(to_vec(m->t_right_left_m), to_vec(ref->model.t_right_left_m));
  std::printf(
      "chessboard: %d matches, %d inliers, rms %.3f -> %.3f px, rotation %.3f deg, "
      "baseline direction %.3f deg\n",
      s.matching.matches, s.pose.ransac_inliers, s.pose.rms_before_px, s.pose.rms_after_px, rot,
      dir);
  EXPECT_LT(rot, 1.0);
  EXPECT_LT(dir, 2.0);
  EXPECT_NEAR(m->baseline_m(), baseline, 1e-9);
}

// Median |y_left - y_right| (pixels) of the matches after rectifying with `cams`.
double median_vertical_disparity(const Correspondences& c, const scene::StereoModel& model,
                                 const std::array<scene::CameraModel, 2>& cams) {
  std::vector<cv::Point2d> ul, ur;
  for (int side = 0; side < 2; ++side) {
    const scene::CameraModel& raw = side == 0 ? model.left : model.right;
    const scene::CameraModel& rc = cams[side];
    cv::Mat K(3, 3, CV_64F, const_cast<double*>(raw.K.data()));
    cv::Mat R(3, 3, CV_64F, const_cast<double*>(rc.R.data()));
    cv::Mat P(3, 4, CV_64F, const_cast<double*>(rc.P.data()));
    cv::undistortPoints(side == 0 ? c.left_px : c.right_px, side == 0 ? ul : ur, K, raw.D, R, P);
  }
  std::vector<double> dy;
  for (std::size_t i = 0; i < ul.size(); ++i) dy.push_back(std::abs(ul[i].y - ur[i].y));
  if (dy.empty()) return 1e9;
  std::nth_element(dy.begin(), dy.begin() + dy.size() / 2, dy.end());
  return dy[dy.size() / 2];
}

TEST(SelfCalibration, LeftReferenceRectificationKeepsTheLeftCamera) {
  scene::StereoModel m;
  m.left = scene::CameraModel::pinhole(640, 480, 500, 505, 320, 240);
  m.right = scene::CameraModel::pinhole(640, 480, 510, 510, 330, 236);
  const cv::Matx33d R = rodrigues({0.01, -0.02, 0.015});
  const cv::Vec3d t = R * cv::Vec3d(-0.12, 0, 0);  // right centre on the left x axis
  for (int i = 0; i < 9; ++i) m.R_right_left[i] = R.val[i];
  for (int i = 0; i < 3; ++i) m.t_right_left_m[i] = t[i];
  auto cams = left_reference_rectification(m);
  ASSERT_TRUE(cams) << cams.error().message;
  EXPECT_LT(rotation_diff_deg(to_matx((*cams)[0].R), cv::Matx33d::eye()), 1e-9);
  const auto& P1 = (*cams)[0].P;
  const auto& P2 = (*cams)[1].P;
  EXPECT_DOUBLE_EQ(P1[0], 500);
  EXPECT_DOUBLE_EQ(P1[2], 320);
  EXPECT_DOUBLE_EQ(P1[6], 240);
  EXPECT_DOUBLE_EQ(P2[2], 330);  // the right keeps its principal column (doffs)
  EXPECT_NEAR(P2[3], -500 * 0.12, 1e-9);
  // A point seen by both rectified cameras lands on the same row. (Each camera's R turns
  // its own frame into its rectified one; Tx of P is for points in the rectified left frame.)
  const cv::Vec3d X(0.3, -0.2, 2.5);
  auto project = [](const scene::CameraModel& c, const cv::Vec3d& Xc) {
    const cv::Vec3d r = to_matx(c.R) * Xc;
    return cv::Point2d(c.P[0] * r[0] / r[2] + c.P[2], c.P[5] * r[1] / r[2] + c.P[6]);
  };
  const cv::Point2d pl = project((*cams)[0], X);
  const cv::Point2d pr = project((*cams)[1], R * X + t);
  EXPECT_NEAR(pl.y, pr.y, 1e-9);
  EXPECT_NEAR(pl.x - pr.x, 500 * 0.12 / 2.5 - 10, 1e-9);  // f B / Z - doffs
  // zero_disparity: the right principal column the left's, so the disparity is f B / Z.
  LeftReferenceOptions zero;
  zero.zero_disparity = true;
  auto zcams = left_reference_rectification(m, zero);
  ASSERT_TRUE(zcams) << zcams.error().message;
  EXPECT_DOUBLE_EQ((*zcams)[1].P[2], 320);
  EXPECT_EQ((*zcams)[0].P, P1);
  EXPECT_EQ((*zcams)[1].R, (*cams)[1].R);
  const cv::Point2d zl = project((*zcams)[0], X), zr = project((*zcams)[1], R * X + t);
  EXPECT_NEAR(zl.y, zr.y, 1e-9);
  EXPECT_NEAR(zl.x - zr.x, 500 * 0.12 / 2.5, 1e-9);

  // Off-axis baseline: the left camera turns by the least rotation that puts it on x.
  const cv::Vec3d t_off = R * cv::Vec3d(-0.12, 0.004, -0.006);
  for (int i = 0; i < 3; ++i) m.t_right_left_m[i] = t_off[i];
  cams = left_reference_rectification(m);
  ASSERT_TRUE(cams) << cams.error().message;
  const cv::Vec3d c = to_matx((*cams)[0].R) * (-(R.t() * t_off));
  EXPECT_NEAR(c[1], 0, 1e-12);
  EXPECT_NEAR(c[2], 0, 1e-12);
  EXPECT_GT(c[0], 0);
  EXPECT_NEAR(rotation_diff_deg(to_matx((*cams)[0].R), cv::Matx33d::eye()),
              direction_diff_deg(-(R.t() * t_off), cv::Vec3d(1, 0, 0)), 1e-6);
  // ... and its view stays where it was: the left optical axis lands on the raw principal
  // point (not f * 0.06 rad = 30 px beside it), and both principal columns move alike.
  const cv::Point2d axis = project((*cams)[0], cv::Vec3d(0, 0, 1));
  EXPECT_NEAR(axis.x, 320, 1e-9);
  EXPECT_NEAR(axis.y, 240, 1e-9);
  EXPECT_GT(std::abs((*cams)[0].P[2] - 320), 20.0);  // the shift was needed
  EXPECT_NEAR((*cams)[1].P[2] - (*cams)[0].P[2], 10, 1e-9);
  EXPECT_DOUBLE_EQ((*cams)[1].P[6], (*cams)[0].P[6]);

  // Swapped cameras and no baseline are named.
  for (int i = 0; i < 3; ++i) m.t_right_left_m[i] = -t[i];
  auto swapped = left_reference_rectification(m);
  ASSERT_FALSE(swapped);
  EXPECT_EQ(swapped.error().code, SelfCalibError::kInvalidInput);
  EXPECT_NE(swapped.error().message.find("swap"), std::string::npos) << swapped.error().message;
  m.t_right_left_m = {0, 0, 0};
  auto none = left_reference_rectification(m);
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message.find("baseline"), std::string::npos) << none.error().message;
}

// LeftReferenceOptions::keep_left_max_error_px: with the right centre off the left x axis
// (mostly forward, the component the images tell least), the left camera is kept as it is
// when that moves no point with disparity up to max_disparity_px by more than the bound,
// and the bound it reports holds for points all over the image (and is not slack); a bound
// it does not meet turns the left camera exactly as without options.
TEST(SelfCalibration, LeftReferenceRectificationKeepsTheLeftCameraWithinTheErrorBound) {
  scene::StereoModel m;
  m.left = scene::CameraModel::pinhole(640, 480, 500, 505, 320, 240);
  m.right = scene::CameraModel::pinhole(640, 480, 510, 510, 330, 236);
  const cv::Matx33d R = rodrigues({0.01, -0.02, 0.015});
  const double B = 0.12;
  const cv::Vec3d c = cv::normalize(cv::Vec3d(1, 0.002, 0.012));  // right centre, left frame
  const cv::Vec3d t = -(R * (B * c));
  for (int i = 0; i < 9; ++i) m.R_right_left[i] = R.val[i];
  for (int i = 0; i < 3; ++i) m.t_right_left_m[i] = t[i];
  LeftReferenceOptions o;
  o.keep_left_max_error_px = 1.0;
  o.max_disparity_px = 64;
  LeftReferenceSummary s;
  auto cams = left_reference_rectification(m, o, &s);
  ASSERT_TRUE(cams) << cams.error().message;
  ASSERT_TRUE(s.left_kept) << "bound " << s.error_bound_px;
  // At d = 64, the corner (-320, -240): rows 64 * (0.002 * 505 / 500 + 240 * 0.012 / 500).
  EXPECT_GT(s.error_bound_px, 0.4);
  EXPECT_LT(s.error_bound_px, 1.0);
  EXPECT_LT(rotation_diff_deg(to_matx((*cams)[0].R), cv::Matx33d::eye()), 1e-12);
  EXPECT_DOUBLE_EQ((*cams)[0].P[2], 320);
  EXPECT_DOUBLE_EQ((*cams)[0].P[6], 240);
  EXPECT_DOUBLE_EQ((*cams)[1].P[2], 330);
  EXPECT_DOUBLE_EQ((*cams)[1].P[6], 240);
  // The right camera is turned parallel to the left one.
  EXPECT_LT(rotation_diff_deg(to_matx((*cams)[1].R) * R, cv::Matx33d::eye()), 1e-9);
  auto project = [](const scene::CameraModel& cam, const cv::Vec3d& Xc) {
    const cv::Vec3d r = to_matx(cam.R) * Xc;
    return cv::Point2d(cam.P[0] * r[0] / r[2] + cam.P[2], cam.P[5] * r[1] / r[2] + cam.P[6]);
  };
  double worst = 0;
  const double Tx = -(*cams)[1].P[3] / 500;  // the pair's baseline along x, metres
  for (double v = 0; v <= 479; v += 479.0 / 8)
    for (double u = 0; u <= 639; u += 639.0 / 8)
      for (double d : {8.0, 32.0, 64.0}) {
        const double Z = 500 * B / d;
        const cv::Vec3d X((u - 320) / 500 * Z, (v - 240) / 505 * Z, Z);
        const cv::Point2d pl = project((*cams)[0], X);
        const cv::Point2d pr = project((*cams)[1], R * X + t);
        const double row_err = std::abs(pl.y - pr.y);
        const double disp_err = std::abs((pl.x - pr.x) - (500 * Tx / Z - 10));
        EXPECT_LE(row_err, s.error_bound_px + 1e-9) << u << "," << v << " d " << d;
        EXPECT_LE(disp_err, s.error_bound_px + 1e-9) << u << "," << v << " d " << d;
        worst = std::max({worst, row_err, disp_err});
      }
  EXPECT_GT(worst, 0.99 * s.error_bound_px);  // reached at a corner: the bound is tight

  // A bound the pair does not meet: the exact rectification, as without options.
  o.keep_left_max_error_px = 0.5 * s.error_bound_px;
  auto turned = left_reference_rectification(m, o, &s);
  auto exact = left_reference_rectification(m);
  ASSERT_TRUE(turned && exact);
  EXPECT_FALSE(s.left_kept);
  EXPECT_GT(rotation_diff_deg(to_matx((*turned)[0].R), cv::Matx33d::eye()), 0.5);
  for (int side = 0; side < 2; ++side) {
    EXPECT_EQ((*turned)[side].R, (*exact)[side].R);
    EXPECT_EQ((*turned)[side].P, (*exact)[side].P);
  }

  // Bad options and a camera without an image size are named.
  o.max_disparity_px = 0;
  auto no_range = left_reference_rectification(m, o);
  ASSERT_FALSE(no_range);
  EXPECT_EQ(no_range.error().code, SelfCalibError::kInvalidOptions);
  EXPECT_NE(no_range.error().message.find("max_disparity_px"), std::string::npos);
  o.max_disparity_px = 64;
  o.keep_left_max_error_px = -1;
  auto negative = left_reference_rectification(m, o);
  ASSERT_FALSE(negative);
  EXPECT_EQ(negative.error().code, SelfCalibError::kInvalidOptions);
  o.keep_left_max_error_px = 1.0;
  m.left.width_px = 0;
  auto no_size = left_reference_rectification(m, o);
  ASSERT_FALSE(no_size);
  EXPECT_EQ(no_size.error().code, SelfCalibError::kInvalidInput);
  EXPECT_NE(no_size.error().message.find("width_px"), std::string::npos);
}

// left_reference_rectification corrects on the right image only, so the rectified right
// image has edges its raw camera does not see: RectifierOptions::replicate_border fills them
// with the nearest seen pixel instead of black (black edges look like texture to census).
TEST(SelfCalibration, ReplicatedBorderLeavesNoBlackEdgeInTheRectifiedRightImage) {
  scene::StereoModel m;
  m.left = m.right = scene::CameraModel::pinhole(320, 240, 400, 400, 159.5, 119.5);
  const cv::Matx33d R = rodrigues({0.006, -0.010, 0.008});
  const cv::Vec3d t = R * cv::Vec3d(-0.1, 0, 0);
  for (int i = 0; i < 9; ++i) m.R_right_left[i] = R.val[i];
  for (int i = 0; i < 3; ++i) m.t_right_left_m[i] = t[i];
  auto cams = left_reference_rectification(m);
  ASSERT_TRUE(cams) << cams.error().message;
  const cv::Mat grey(240, 320, CV_8UC1, cv::Scalar(128));
  for (bool replicate : {false, true}) {
    RectifierOptions o;
    o.replicate_border = replicate;
    auto rect = Rectifier::create_from_cameras((*cams)[0], (*cams)[1], o);
    ASSERT_TRUE(rect) << rect.error().message;
    cv::Mat l, r;
    ASSERT_TRUE(rect->rectify(grey, grey, &l, &r));
    EXPECT_EQ(cv::countNonZero(l != 128), 0);  // the left camera is kept: nothing unseen
    const int off = cv::countNonZero(r != 128);
    if (replicate)
      EXPECT_EQ(off, 0);
    else
      EXPECT_GT(off, 240 * 3) << "the turned right camera leaves black edges";  // >= 4 px yaw
  }
}

// Issue #10: a rectified pair with ground truth, its right camera turned by a known rotation
// (~0.8 deg, 10 mrad of it yaw: a 10 px disparity offset at f = 1000; bench_selfcal's
// make_perturbed_pair: Lanczos warp, both images cropped to where the warp is defined), is
// self-calibrated from the images alone (known K and baseline length, no prior on the
// baseline direction), rectified with the estimate and matched; bad-2.0 is scored as
// bench_selfcal scores it: the disparity as correspondences in the original images, over
// the pixels the turned right camera still sees, against the calibrated pipeline on the
// unperturbed pair over the same pixels.
struct PerturbedRun {
  double calibrated = -1, selfcal = -1, known = -1, uncorrected = -1;  // seen-mask disparity
  double selfcal_all = -1, calibrated_all = -1;  // every scored pixel (unseen ones bad)
  double yaw_err_mrad = 0, rot_err_deg = 0, dir_err_deg = 0, median_dy_px = 0;
  bool left_kept = false;  // LeftReferenceSummary::left_kept of the estimate's rectification
};

// prior_sigma_rad > 0: RelativePoseOptions' baseline-direction prior, the right centre on the
// left x axis (a rig whose right camera turned on its mount, as the perturbation does).
// keep_left_px: LeftReferenceOptions::keep_left_max_error_px of the estimate's
// rectification, up to the pipeline's largest disparity + doffs (bench_selfcal's default
// 0.25 px; 0 = always turn the left camera onto the estimated baseline).
// rotation: the perturbation (bench_selfcal's default unless given).
PerturbedRun run_perturbed(const bench::StereoDataset& full, MatcherAlgorithm algorithm,
                           double prior_sigma_rad = 0, double keep_left_px = 0.25,
                           cv::Vec3d rotation = {0.006, -0.010, 0.008}) {
  PerturbedRun r;
  bench::PerturbedPair pp;
  std::string err;
  EXPECT_TRUE(bench::make_perturbed_pair(full, rotation, &pp, &err)) << err;
  if (!err.empty()) return r;
  SelfCalibrationOptions so;
  so.dense.iterations = 2;
  so.dense.matcher.algorithm = algorithm;
  so.dense.matcher.num_disparities = pp.ds.num_disparities + 16;
  so.pose.baseline_prior_left = {1, 0, 0};
  so.pose.baseline_prior_sigma_rad = prior_sigma_rad;
  SelfCalibrationSummary s;
  auto m = self_calibrate({pp.ds.left}, {pp.right_p}, pp.intrinsics, pp.baseline_m, so, &s);
  EXPECT_TRUE(m) << full.name << ": " << m.error().message;
  if (!m) return r;
  cv::Vec3d w;
  cv::Rodrigues(cv::Mat(to_matx(m->R_right_left) * pp.R_p.t()), w);
  r.yaw_err_mrad = w[1] * 1e3;
  r.rot_err_deg = rotation_diff_deg(to_matx(m->R_right_left), pp.R_p);
  r.dir_err_deg = direction_diff_deg(to_vec(m->t_right_left_m), to_vec(pp.truth.t_right_left_m));
  LeftReferenceOptions lro;
  lro.keep_left_max_error_px = keep_left_px;
  lro.max_disparity_px =
      MatcherOptions{}.min_disparity_px + pp.ds.num_disparities - 1 + pp.doffs_px;
  LeftReferenceSummary lrs;
  auto cams = left_reference_rectification(*m, lro, &lrs);
  EXPECT_TRUE(cams) << cams.error().message;
  if (!cams) return r;
  r.left_kept = lrs.left_kept;
  auto feats = match_features(pp.ds.left, pp.right_p);
  if (feats) r.median_dy_px = median_vertical_disparity(*feats, *m, *cams);

  PipelineOptions po;
  po.matcher.algorithm = algorithm;
  po.matcher.num_disparities = pp.ds.num_disparities;
  // The right image is resampled twice (perturbation, rectification): bicubic, as
  // bench_selfcal.
  po.rectifier.interpolation = RectifierOptions::Interpolation::kCubic;
  // Unseen edges of the rectified right image: replicated for census, black for SGBM (as
  // bench_selfcal, whose README has the figures).
  po.rectifier.replicate_border = algorithm == MatcherAlgorithm::kCensusSgm;
  const auto ref = bench::score_calibrated(pp, po, &err);
  EXPECT_GE(ref.disparity_pct, 0) << err;
  const auto self = bench::score_rectified(pp, *cams, po, &err);
  EXPECT_GE(self.disparity_pct, 0) << err;
  const auto known = bench::score_rectified(pp, *left_reference_rectification(pp.truth), po, &err);
  scene::StereoModel plain = pp.intrinsics;
  plain.t_right_left_m = {-pp.baseline_m, 0, 0};
  const auto uncorrected =
      bench::score_rectified(pp, *left_reference_rectification(plain), po, &err);
  r.calibrated = ref.disparity_seen_pct, r.calibrated_all = ref.disparity_pct;
  r.selfcal = self.disparity_seen_pct, r.selfcal_all = self.disparity_pct;
  r.known = known.disparity_seen_pct, r.uncorrected = uncorrected.disparity_seen_pct;
  std::printf(
      "%s (%s): %d sparse matches, %d dense blocks; error vs the perturbation: rotation %.4f deg "
      "(yaw %.3f mrad), baseline direction %.4f deg; median |dy| %.3f px; bad-2.0 over the %ld "
      "px less unseen: calibrated %.2f %%, self-calibrated %.2f %% (ratio %.3f), perturbation "
      "known %.2f %%, uncorrected %.2f %%; over all: calibrated %.2f %%, self-calibrated %.2f %%; "
      "self-calibrated depth %.2f %%\n",
      full.name.c_str(), to_string(algorithm), s.matching.matches, s.dense_correspondences,
      r.rot_err_deg, r.yaw_err_mrad, r.dir_err_deg, r.median_dy_px, pp.unseen_px, r.calibrated,
      r.selfcal, r.selfcal / r.calibrated, r.known, r.uncorrected, r.calibrated_all, r.selfcal_all,
      self.depth_pct);
  EXPECT_GT(r.uncorrected, 5 * r.calibrated) << full.name << ": the perturbation matters";
  return r;
}

const bench::StereoDataset* dataset_named(const std::vector<bench::StereoDataset>& all,
                                          const std::string& name) {
  for (const auto& d : all)
    if (d.name == name) return &d;
  return nullptr;
}

// Calls fn(dataset, name) for each Middlebury 2001 / 2003 pair of ARGRAPH_DATA_DIR
// (tsukuba, cones, teddy) that is there; returns how many, or -1 without ARGRAPH_DATA_DIR.
template <typename Fn>
int for_each_data_dir_pair(Fn&& fn) {
  const char* dir = std::getenv("ARGRAPH_DATA_DIR");
  if (dir == nullptr || *dir == '\0') return -1;
  const auto all = bench::load_datasets();
  int run = 0;
  for (const char* name : {"tsukuba", "cones", "teddy"}) {
    if (const auto* ds = dataset_named(all, name)) {
      ++run;
      fn(*ds, name);
    }
  }
  return run;
}

// The disparity score maps matches back to the dataset's images: the ground truth carried
// forward into the frame of the true-pose rectification (right partner (x - d_gt, y) ->
// perturbed image -> rectified right image) scores 0 % bad there, and the same shifted by
// 3 px scores (nearly) 100 %. (The pixels the turned camera does not see, left out of the
// seen mask, are scored like any other here: they are bad only when a matcher fails there.)
TEST(SelfCalibration, DisparityScoreOfTheGroundTruthCarriedThroughTheRectificationIsZero) {
  const auto all = bench::load_datasets();
  const auto* ds = dataset_named(all, "motorcycle");
  if (!ds) GTEST_SKIP() << "skimage Motorcycle data not installed";
  bench::PerturbedPair pp;
  std::string err;
  ASSERT_TRUE(bench::make_perturbed_pair(*ds, {0.006, -0.010, 0.008}, &pp, &err)) << err;
  auto cams = left_reference_rectification(pp.truth);
  ASSERT_TRUE(cams) << cams.error().message;
  const cv::Matx33d H_left = bench::rect_to_raw((*cams)[0]);
  const cv::Matx33d H_right = pp.H_pert.inv() * bench::rect_to_raw((*cams)[1]);
  // The true pose keeps the left camera: the rectified left frame is the left image's.
  EXPECT_LT(cv::norm(H_left - cv::Matx33d::eye()), 1e-9);
  const cv::Matx33d raw_to_rect_right = H_right.inv();
  cv::Mat d(pp.ds.gt_px.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) {
      const float g = pp.ds.gt_px.at<float>(v, u);
      if (!std::isfinite(g)) continue;
      const cv::Vec3d q = raw_to_rect_right * cv::Vec3d(u - g, v, 1.0);
      d.at<float>(v, u) = float(u - q[0] / q[2]);
      EXPECT_NEAR(q[1] / q[2], v, 1e-6);  // rows aligned by the true rectification
    }
  bench::StereoDataset seen = pp.ds;
  seen.eval_mask = pp.seen_mask;
  EXPECT_NEAR(bench::bad2_disparity_pct(d, H_left, H_right, seen), 0.0, 1e-9);
  EXPECT_NEAR(bench::bad2_disparity_pct(d, H_left, H_right, pp.ds), 0.0, 1e-9);
  const cv::Mat shifted = d + 3.0;
  EXPECT_GT(bench::bad2_disparity_pct(shifted, H_left, H_right, seen), 99.0);
  ASSERT_GT(pp.unseen_px, 0);
}

// Motorcycle (python3-skimage: always there): with the default matcher (census) ...
TEST(SelfCalibration, PerturbedMotorcycleDisparityIsWithinTenPercentOfTheCalibratedOne) {
  const auto all = bench::load_datasets();
  const auto* ds = dataset_named(all, "motorcycle");
  if (!ds) GTEST_SKIP() << "skimage Motorcycle data not installed";
  ASSERT_EQ(MatcherOptions{}.algorithm, MatcherAlgorithm::kCensusSgm);
  const PerturbedRun r = run_perturbed(*ds, MatcherOptions{}.algorithm);
  // The yaw error is what shifts every disparity (f * yaw: ~1 px per mrad here).
  EXPECT_LT(std::abs(r.yaw_err_mrad), 1.5) << "yaw error " << r.yaw_err_mrad << " mrad";
  EXPECT_LT(r.rot_err_deg, 0.1);
  EXPECT_LT(r.dir_err_deg, 0.6);
  EXPECT_LT(r.median_dy_px, 0.3);
  EXPECT_LE(r.selfcal, 1.1 * r.calibrated);  // issue #10: within 10 % of the calibrated
}

// ... and with SGBM on both sides (as the test was first written).
TEST(SelfCalibration, PerturbedMotorcycleDisparityIsWithinTenPercentOfTheCalibratedOneWithSgbm) {
  const auto all = bench::load_datasets();
  const auto* ds = dataset_named(all, "motorcycle");
  if (!ds) GTEST_SKIP() << "skimage Motorcycle data not installed";
  const PerturbedRun r = run_perturbed(*ds, MatcherAlgorithm::kSgbm);
  EXPECT_LT(std::abs(r.yaw_err_mrad), 1.5) << "yaw error " << r.yaw_err_mrad << " mrad";
  EXPECT_LT(r.median_dy_px, 0.3);
  EXPECT_LE(r.selfcal, 1.1 * r.calibrated);
}

// The Middlebury 2001 / 2003 pairs of ARGRAPH_DATA_DIR (tsukuba, cones, teddy) with SGBM,
// from the images alone (census, the default: the two tests after it).
TEST(SelfCalibration,
     PerturbedMiddleburyPairsDisparityIsWithinTenPercentOfTheCalibratedOneWithSgbm) {
  const int run = for_each_data_dir_pair([](const bench::StereoDataset& ds, const char* name) {
    const PerturbedRun r = run_perturbed(ds, MatcherAlgorithm::kSgbm);
    EXPECT_LT(r.median_dy_px, 0.3) << name;
    EXPECT_LE(r.selfcal, 1.1 * r.calibrated) << name;
  });
  if (run < 0) GTEST_SKIP() << "ARGRAPH_DATA_DIR unset (Middlebury pairs)";
  if (run == 0) GTEST_SKIP() << "no Middlebury 2001 / 2003 pair in ARGRAPH_DATA_DIR";
}

// With census (the default) at bench_selfcal's rotation: cones and teddy. Cones meets the
// goal because its estimate's rectification keeps the left camera (bound 0.19 px): turning it
// by the estimate's 0.37 deg baseline-direction error, the forward component the images tell
// least, resamples the whole left image (1.11x, bench_selfcal --keep-left 0, 2026-12-15;
// bench/stereo/README.md). Teddy's bound is over 0.25 px: turned, 0.95x. Tsukuba is kept
// (0.11 px) and scores 1.19x at this one rotation, where the figure swings with the
// sub-pixel phase of the resampling; the sweep test below asserts it over 8 rotations.
TEST(SelfCalibration, PerturbedConesAndTeddyDisparityIsWithinTenPercentOfTheCalibratedOne) {
  const int run = for_each_data_dir_pair([](const bench::StereoDataset& ds, const char* name) {
    if (std::string(name) == "tsukuba") return;
    const PerturbedRun r = run_perturbed(ds, MatcherOptions{}.algorithm);
    EXPECT_LT(r.median_dy_px, 0.3) << name;
    EXPECT_LE(r.selfcal, 1.1 * r.calibrated) << name;
    EXPECT_EQ(r.left_kept, std::string(name) == "cones") << name;
  });
  if (run < 0) GTEST_SKIP() << "ARGRAPH_DATA_DIR unset (Middlebury pairs)";
  if (run == 0) GTEST_SKIP() << "no Middlebury 2001 / 2003 pair in ARGRAPH_DATA_DIR";
}

// Census over 8 perturbations of the same size (0.81 deg) about axes drawn with a fixed seed
// (bench_selfcal --sweep 8): on each Middlebury pair the self-calibrated figure is within
// 10 % of the calibrated one on average and in at least as many of the 8 as with the
// perturbation known exactly (what resampling the right image alone costs census: tsukuba's
// figure moves 0.72-1.25x with the pose known). bench_selfcal 2026-12-15: tsukuba 7 of 8
// (mean 0.96x; known 5 of 8), cones 8 (1.03x; known 7), teddy 8 (1.01x; known 7).
TEST(SelfCalibration, PerturbedMiddleburyPairsOverEightRotationsAreWithinTenPercent) {
  const auto rotations = bench::sweep_rotations(8, cv::norm(cv::Vec3d(0.006, -0.010, 0.008)));
  const int run = for_each_data_dir_pair([&](const bench::StereoDataset& ds, const char* name) {
    int within = 0, known_within = 0;
    double sum = 0;
    for (const auto& rot : rotations) {
      const PerturbedRun r = run_perturbed(ds, MatcherOptions{}.algorithm, 0, 0.25, rot);
      ASSERT_GT(r.calibrated, 0) << name;
      const double ratio = r.selfcal / r.calibrated;
      sum += ratio;
      within += ratio <= 1.1;
      known_within += r.known <= 1.1 * r.calibrated;
    }
    std::printf("%s: within 10 %% in %d of %zu rotations (known pose %d), mean ratio %.3f\n", name,
                within, rotations.size(), known_within, sum / double(rotations.size()));
    EXPECT_LE(sum / double(rotations.size()), 1.1) << name;
    EXPECT_GE(within, known_within) << name;
    EXPECT_GE(within, 6) << name;
  });
  if (run < 0) GTEST_SKIP() << "ARGRAPH_DATA_DIR unset (Middlebury pairs)";
  if (run == 0) GTEST_SKIP() << "no Middlebury 2001 / 2003 pair in ARGRAPH_DATA_DIR";
}

// With the rig's mounting known (the right camera on the left x axis to 2 mrad: 0.3 mm of a
// 0.16 m bar) and the left camera always turned onto the estimated baseline, census meets the
// goal too: the prior takes out the baseline-direction error that turned the left camera.
TEST(SelfCalibration, PerturbedMiddleburyPairsWithTheMountingPriorAreWithinTenPercent) {
  const int run = for_each_data_dir_pair([](const bench::StereoDataset& ds, const char* name) {
    const PerturbedRun r = run_perturbed(ds, MatcherOptions{}.algorithm, 2e-3, 0);
    EXPECT_LT(r.dir_err_deg, 0.3) << name;
    EXPECT_FALSE(r.left_kept) << name;
    EXPECT_LE(r.selfcal, 1.1 * r.calibrated) << name;
  });
  if (run < 0) GTEST_SKIP() << "ARGRAPH_DATA_DIR unset (Middlebury pairs)";
  if (run == 0) GTEST_SKIP() << "no Middlebury 2001 / 2003 pair in ARGRAPH_DATA_DIR";
}

// Aloe (opencv-doc), full size and the 640x480 crop of the half size, default matcher.
TEST(SelfCalibration, PerturbedAloeDisparityIsWithinTenPercentOfTheCalibratedOne) {
  const auto all = bench::load_datasets();
  for (const char* name : {"aloe", "aloe-640x480"}) {
    const auto* ds = dataset_named(all, name);
    if (!ds) GTEST_SKIP() << "opencv-doc aloe pair not installed";
    const PerturbedRun r = run_perturbed(*ds, MatcherOptions{}.algorithm);
    EXPECT_LE(r.selfcal, 1.1 * r.calibrated) << name;
  }
}

}  // namespace
}  // namespace argraph::stereo

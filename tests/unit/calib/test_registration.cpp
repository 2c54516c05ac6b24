#include <argraph/calib/registration.h>

#include <cmath>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "synthetic_points.h"

namespace argraph::calib {
namespace {

using testing::distorted_camera;
using testing::make_landmarks;
using testing::make_pose;

const scene::Pose kTruth = make_pose(0.3, -0.4, 0.2, 0.05, -0.03, 1.2);

TEST(Registration, RecoversThePoseExactlyFromNoiselessLandmarks) {
  const auto cam = distorted_camera();
  const auto s = make_landmarks(10, kTruth, cam, 0.0, 0.0, 1);
  auto r = register_landmarks(s.points_object_m, s.pixels_px, cam);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(rotation_error_deg(r->T_camera_object, kTruth), 1e-6);
  EXPECT_LT(translation_error_m(r->T_camera_object, kTruth), 1e-8);
  EXPECT_LT(r->summary.rms_px, 1e-6);
  EXPECT_EQ(r->summary.num_inliers, 10);
  EXPECT_EQ(r->residuals_px.size(), 10u);
  EXPECT_FALSE(r->summary.termination.empty());
}

TEST(Registration, FindsAndFlagsThirtyPercentOutliers) {
  const auto cam = distorted_camera();
  const auto s = make_landmarks(60, kTruth, cam, 0.5, 0.3, 2);
  auto r = register_landmarks(s.points_object_m, s.pixels_px, cam);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(rotation_error_deg(r->T_camera_object, kTruth), 0.3);
  EXPECT_LT(translation_error_m(r->T_camera_object, kTruth), 0.005 * 1.2);
  for (size_t i = 0; i < s.is_outlier.size(); ++i)
    if (s.is_outlier[i]) {
      EXPECT_FALSE(r->inliers[i]) << "outlier " << i << " kept";
    }
  EXPECT_GE(r->summary.num_inliers, 38);
  EXPECT_LT(r->summary.rms_px, 1.0);
}

TEST(Registration, EpnpSolverRegistersToo) {
  const auto cam = distorted_camera();
  const auto s = make_landmarks(40, kTruth, cam, 0.5, 0.2, 3);
  RegistrationOptions o;
  o.solver = MinimalSolver::kEpnp;
  auto r = register_landmarks(s.points_object_m, s.pixels_px, cam, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(rotation_error_deg(r->T_camera_object, kTruth), 0.3);
}

TEST(Registration, FourCoplanarPointsAreEnough) {
  const auto cam = distorted_camera();
  std::vector<Eigen::Vector3d> pts = {{-0.05, 0.05, 0}, {0.05, 0.05, 0}, {0.05, -0.05, 0}, {-0.05, -0.05, 0}};
  const scene::Pose T = make_pose(0.4, 0.2, 0.1, 0.02, 0.01, 0.6);
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : pts) px.push_back(project_px(cam, T * p));
  auto r = register_landmarks(pts, px, cam);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(rotation_error_deg(r->T_camera_object, T), 1e-4);
}

TEST(Registration, CovarianceGrowsWithPixelNoise) {
  const auto cam = distorted_camera();
  auto low = register_landmarks(make_landmarks(30, kTruth, cam, 0.1, 0, 4).points_object_m,
                                make_landmarks(30, kTruth, cam, 0.1, 0, 4).pixels_px, cam);
  auto high = register_landmarks(make_landmarks(30, kTruth, cam, 1.0, 0, 4).points_object_m,
                                 make_landmarks(30, kTruth, cam, 1.0, 0, 4).pixels_px, cam);
  ASSERT_TRUE(low && high);
  ASSERT_TRUE(low->summary.covariance_ok && high->summary.covariance_ok);
  EXPECT_GT(high->covariance.trace(), 10 * low->covariance.trace());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(high->covariance);
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  // One-sigma rotation uncertainty at 1 px over 30 points: a fraction of a degree.
  EXPECT_LT(std::sqrt(high->covariance(0, 0)) * 180 / M_PI, 0.5);
}

TEST(Registration, CovarianceMatchesTheScatterOfRepeatedRegistrations) {
  const auto cam = distorted_camera();
  double sum_sq = 0, predicted = 0;
  const int runs = 40;
  for (int k = 0; k < runs; ++k) {
    const auto s = make_landmarks(20, kTruth, cam, 1.0, 0, 100 + k);
    auto r = register_landmarks(s.points_object_m, s.pixels_px, cam);
    ASSERT_TRUE(r);
    sum_sq += std::pow((r->T_camera_object.translation() - kTruth.translation()).z(), 2);
    predicted += r->covariance(5, 5);
  }
  // The predicted and the observed depth variance agree within a factor of 2.
  const double ratio = sum_sq / predicted;
  EXPECT_GT(ratio, 0.5);
  EXPECT_LT(ratio, 2.0);
}

TEST(Registration, FewerThanFourPointsIsAnError) {
  const auto cam = distorted_camera();
  const auto s = make_landmarks(3, kTruth, cam, 0, 0, 5);
  auto r = register_landmarks(s.points_object_m, s.pixels_px, cam);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooFewPoints);
}

TEST(Registration, CollinearPointsAreAnError) {
  const auto cam = distorted_camera();
  std::vector<Eigen::Vector3d> pts;
  std::vector<Eigen::Vector2d> px;
  for (int i = 0; i < 6; ++i) {
    pts.emplace_back(0.05 * i, 0.02 * i, 0.01 * i);
    px.push_back(project_px(cam, kTruth * pts.back()));
  }
  auto r = register_landmarks(pts, px, cam);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kDegenerate);
  EXPECT_NE(r.error().message.find("collinear"), std::string::npos);
}

TEST(Registration, MismatchedCountsAreAnError) {
  const auto cam = distorted_camera();
  auto s = make_landmarks(8, kTruth, cam, 0, 0, 6);
  s.pixels_px.pop_back();
  auto r = register_landmarks(s.points_object_m, s.pixels_px, cam);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
}

TEST(Registration, NanPixelIsAnError) {
  const auto cam = distorted_camera();
  auto s = make_landmarks(8, kTruth, cam, 0, 0, 7);
  s.pixels_px[3].x() = std::nan("");
  auto r = register_landmarks(s.points_object_m, s.pixels_px, cam);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
  EXPECT_NE(r.error().message.find("pixel 3"), std::string::npos);
}

TEST(Registration, PointsBehindTheCameraAreAnError) {
  const auto cam = distorted_camera();
  const auto s = make_landmarks(8, kTruth, cam, 0, 0, 8);
  // A guess that puts the object 1.2 m behind the camera.
  scene::Pose behind = kTruth;
  behind.translation().z() = -1.2;
  auto r = refine_registration(s.points_object_m, s.pixels_px, cam, behind);
  ASSERT_FALSE(r);
  EXPECT_TRUE(r.error().code == Error::kDegenerate || r.error().code == Error::kSolverFailed) << r.error().message;
  EXPECT_NE(r.error().message.find("behind"), std::string::npos) << r.error().message;
}

TEST(Registration, RefinesFromAPoseGuess) {
  const auto cam = distorted_camera();
  const auto s = make_landmarks(12, kTruth, cam, 0.0, 0, 9);
  scene::Pose guess = make_pose(0.32, -0.38, 0.21, 0.06, -0.02, 1.25);
  auto r = refine_registration(s.points_object_m, s.pixels_px, cam, guess);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(rotation_error_deg(r->T_camera_object, kTruth), 1e-5);
}

TEST(Registration, InvalidCameraIsAnError) {
  const auto s = make_landmarks(8, kTruth, distorted_camera(), 0, 0, 10);
  scene::CameraModel bad;
  auto r = register_landmarks(s.points_object_m, s.pixels_px, bad);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
}

}  // namespace
}  // namespace argraph::calib

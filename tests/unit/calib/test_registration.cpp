#include <argraph/calib/registration.h>

#include <array>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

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

// The least-squares pose of exactly the true inliers (OpenCV's Levenberg-Marquardt started at
// the true pose): what an estimator that finds every inlier and fits them by maximum
// likelihood returns.
scene::Pose least_squares_on_true_inliers(const testing::LandmarkSet& s, const scene::CameraModel& cam,
                                          const scene::Pose& truth) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t i = 0; i < s.is_outlier.size(); ++i)
    if (!s.is_outlier[i]) {
      obj.emplace_back(s.points_object_m[i].x(), s.points_object_m[i].y(), s.points_object_m[i].z());
      img.emplace_back(s.pixels_px[i].x(), s.pixels_px[i].y());
    }
  std::array<double, 9> K = cam.K;
  std::vector<double> D(cam.D.begin(), cam.D.end());
  cv::Mat Km(3, 3, CV_64F, K.data()), Dm(1, static_cast<int>(D.size()), CV_64F, D.data());
  cv::Mat R(3, 3, CV_64F), rvec, tvec(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R.at<double>(i, j) = truth.linear()(i, j);
    tvec.at<double>(i) = truth.translation()(i);
  }
  cv::Rodrigues(R, rvec);
  cv::solvePnPRefineLM(obj, img, Km, Dm, rvec, tvec,
                       cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-14));
  cv::Rodrigues(rvec, R);
  scene::Pose T = scene::Pose::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) T.linear()(i, j) = R.at<double>(i, j);
    T.translation()(i) = tvec.at<double>(i);
  }
  return T;
}

TEST(Registration, KeepsEveryGaussianInlierAndEndsAtTheirLeastSquaresPose) {
  // 2 px noise: the RANSAC threshold (2 px) cuts off ~40% of the true inliers and a 3-sigma
  // cut still ~1%, whose large residuals carry the most information; the noise-adapted
  // labelling must find all of them (and none of the outliers, >= 20 px off) and the final
  // least-squares fit must land on their maximum-likelihood pose.
  const auto cam = distorted_camera();
  for (unsigned seed = 1; seed <= 8; ++seed) {
    const auto s = make_landmarks(50, kTruth, cam, 2.0, 0.3, 100 + seed);
    RegistrationOptions o;
    o.ransac_threshold_px = 2.0;
    auto r = register_landmarks(s.points_object_m, s.pixels_px, cam, o);
    ASSERT_TRUE(r) << r.error().message;
    int wrong = 0;
    for (size_t i = 0; i < s.is_outlier.size(); ++i) wrong += r->inliers[i] == s.is_outlier[i];
    EXPECT_EQ(wrong, 0) << "seed " << seed << ": " << r->summary.termination;
    EXPECT_TRUE(r->summary.least_squares_inliers);
    const scene::Pose ml = least_squares_on_true_inliers(s, cam, kTruth);
    EXPECT_LT(rotation_error_deg(r->T_camera_object, ml), 1e-5) << "seed " << seed;
    EXPECT_LT(translation_error_m(r->T_camera_object, ml), 1e-7) << "seed " << seed;
    // The reported RMS is the final fit's over the reported inliers.
    double ss = 0;
    for (size_t i = 0; i < s.is_outlier.size(); ++i)
      if (r->inliers[i]) ss += r->residuals_px[i] * r->residuals_px[i];
    EXPECT_NEAR(r->summary.rms_px, std::sqrt(ss / r->summary.num_inliers), 1e-9);
  }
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

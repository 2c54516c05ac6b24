#include <argraph/stereo/depth.h>

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace argraph::stereo {
namespace {

StereoGeometry geometry() {
  StereoGeometry g;
  g.width_px = 4;
  g.height_px = 1;
  g.focal_px = 500;
  g.baseline_m = 0.12;
  g.doffs_px = 10;
  return g;
}

TEST(DisparityToDepth, IsFocalTimesBaselineOverDisparityPlusDoffs) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat d = (cv::Mat_<float>(1, 4) << 20.f, 50.f, -10.f, nan);
  auto z = disparity_to_depth(d, geometry());
  ASSERT_TRUE(z) << z.error().message;
  EXPECT_FLOAT_EQ(z->at<float>(0, 0), 500 * 0.12 / 30);
  EXPECT_FLOAT_EQ(z->at<float>(0, 1), 500 * 0.12 / 60);
  EXPECT_TRUE(std::isnan(z->at<float>(0, 2)));  // d + doffs = 0: at infinity, unknown
  EXPECT_TRUE(std::isnan(z->at<float>(0, 3)));
}

TEST(DisparityToDepth, RoundTripsThroughDepthToDisparity) {
  cv::Mat d = (cv::Mat_<float>(1, 4) << 1.5f, 20.f, 63.25f, 100.f);
  auto z = disparity_to_depth(d, geometry());
  ASSERT_TRUE(z);
  auto back = depth_to_disparity(*z, geometry());
  ASSERT_TRUE(back);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(back->at<float>(0, i), d.at<float>(0, i), 1e-4);
}

TEST(DisparityToDepth, MissingCalibrationIsAnError) {
  StereoGeometry g = geometry();
  g.baseline_m = 0;
  auto z = disparity_to_depth(cv::Mat(1, 4, CV_32FC1, cv::Scalar(3)), g);
  ASSERT_FALSE(z);
  EXPECT_EQ(z.error().code, StereoError::kMissingCalibration);
  EXPECT_NE(z.error().message.find("baseline"), std::string::npos);
}

TEST(DisparityToDepth, WrongTypeIsAnError) {
  auto z = disparity_to_depth(cv::Mat(1, 4, CV_16SC1, cv::Scalar(3)), geometry());
  ASSERT_FALSE(z);
  EXPECT_EQ(z.error().code, StereoError::kInvalidInput);
}

}  // namespace
}  // namespace argraph::stereo

#include <argraph/stereo/disparity.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "synthetic.h"

namespace argraph::stereo {
namespace {

using testing::bad_fraction;
using testing::layered_pair;

MatcherOptions options_for(int num_disparities,
                           MatcherAlgorithm algorithm = MatcherAlgorithm::kSgbm) {
  MatcherOptions o;
  o.num_disparities = num_disparities;
  o.algorithm = algorithm;
  return o;
}

// The behaviour every raw matcher under the refinement shares, run with each of them.
class EveryMatcher : public ::testing::TestWithParam<MatcherAlgorithm> {};

INSTANTIATE_TEST_SUITE_P(Algorithms, EveryMatcher,
                         ::testing::Values(MatcherAlgorithm::kSgbm, MatcherAlgorithm::kCensusSgm),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST_P(EveryMatcher, LayeredPairGivesItsDisparityDensely) {
  const auto p = layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  auto m = StereoMatcher::create(options_for(32, GetParam()));
  ASSERT_TRUE(m) << m.error().message;
  auto r = m->compute(p.left, p.right);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->summary.all_unknown);
  EXPECT_DOUBLE_EQ(r->summary.density, 1.0);
  cv::Mat visible = p.occluded == 0;
  visible(cv::Rect(0, 0, 32, 240)) = 0;  // left border: no match exists
  EXPECT_LT(bad_fraction(r->disparity_px, p.gt_px, 1.0, visible), 0.02);
}

TEST(StereoMatcher, DisparityEdgesSitOnImageEdges) {
  const cv::Rect fg(120, 70, 100, 90);
  const auto p = layered_pair({320, 240}, fg, 6, 18);
  auto m = StereoMatcher::create(options_for(32));
  ASSERT_TRUE(m);
  auto r = m->compute(p.left, p.right);
  ASSERT_TRUE(r);
  // A 3-pixel band each side of the top, bottom and right edges of the foreground (the left
  // edge borders the occlusion), where SGBM's window fattens the foreground.
  cv::Mat band = cv::Mat::zeros(p.gt_px.size(), CV_8U);
  cv::rectangle(band, cv::Rect(fg.x - 3, fg.y - 3, fg.width + 6, fg.height + 6), 255, cv::FILLED);
  cv::rectangle(band, cv::Rect(fg.x + 3, fg.y + 3, fg.width - 6, fg.height - 6), 0, cv::FILLED);
  band(cv::Rect(fg.x - 3, 0, 10, 240)) = 0;
  band &= (p.occluded == 0);
  EXPECT_LT(bad_fraction(r->disparity_px, p.gt_px, 1.0, band), 0.05);
}

TEST(StereoMatcher, ConfidenceIsOneWhereMatchedAndLowerInFilledHoles) {
  const auto p = layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  auto m = StereoMatcher::create(options_for(32));
  ASSERT_TRUE(m);
  auto r = m->compute(p.left, p.right);
  ASSERT_TRUE(r);
  double lo = 0, hi = 0;
  cv::minMaxLoc(r->confidence, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
  // The left border cannot be matched: SGBM leaves it unknown, the refinement fills it with
  // a lower confidence.
  const cv::Rect border(0, 0, 20, 240);
  EXPECT_EQ(cv::countNonZero(r->raw_disparity_px(border) == r->raw_disparity_px(border)), 0);
  EXPECT_LT(cv::mean(r->confidence(border))[0], 0.5);
  EXPECT_GT(cv::mean(r->confidence(cv::Rect(250, 10, 60, 50)))[0], 0.9);
}

TEST(StereoMatcher, RefineOffKeepsSgbmHolesAsNaN) {
  const auto p = layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  MatcherOptions o = options_for(32);
  o.refine = false;
  auto m = StereoMatcher::create(o);
  ASSERT_TRUE(m);
  auto r = m->compute(p.left, p.right);
  ASSERT_TRUE(r);
  EXPECT_LT(r->summary.density, 0.95);
  EXPECT_TRUE(std::isnan(r->disparity_px.at<float>(100, 5)));
}

TEST_P(EveryMatcher, DownscaleTwoStaysCloseAtFullResolution) {
  const auto p = layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  MatcherOptions o = options_for(32, GetParam());
  o.downscale = 2;
  auto m = StereoMatcher::create(o);
  ASSERT_TRUE(m);
  auto r = m->compute(p.left, p.right);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->disparity_px.size(), p.left.size());
  cv::Mat visible = p.occluded == 0;
  visible(cv::Rect(0, 0, 32, 240)) = 0;
  EXPECT_LT(bad_fraction(r->disparity_px, p.gt_px, 1.0, visible), 0.05);
}

TEST(StereoMatcher, GrayInputWorks) {
  const auto p = layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  cv::Mat gl, gr;
  cv::cvtColor(p.left, gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(p.right, gr, cv::COLOR_BGR2GRAY);
  auto m = StereoMatcher::create(options_for(32));
  ASSERT_TRUE(m);
  auto r = m->compute(gl, gr);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(
      bad_fraction(r->disparity_px(cv::Rect(40, 0, 280, 240)), p.gt_px(cv::Rect(40, 0, 280, 240)),
                   1.0, (p.occluded == 0)(cv::Rect(40, 0, 280, 240))),
      0.05);
}

TEST_P(EveryMatcher, TexturelessPairIsAllUnknownAndFlagged) {
  const cv::Mat gray(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  auto m = StereoMatcher::create(options_for(32, GetParam()));
  ASSERT_TRUE(m);
  auto r = m->compute(gray, gray);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->summary.all_unknown);
  EXPECT_FALSE(r->summary.reason.empty());
  EXPECT_EQ(cv::countNonZero(r->disparity_px == r->disparity_px), 0);  // all NaN
  EXPECT_EQ(r->summary.density, 0.0);
}

TEST(StereoMatcher, BlackPairIsAllUnknownAndFlagged) {
  const cv::Mat black = cv::Mat::zeros(240, 320, CV_8UC1);
  auto m = StereoMatcher::create(options_for(32));
  ASSERT_TRUE(m);
  auto r = m->compute(black, black);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->summary.all_unknown);
  EXPECT_EQ(cv::countNonZero(r->disparity_px == r->disparity_px), 0);
}

TEST(StereoMatcher, UnrelatedImagesAreMostlyRejectedNotCrashed) {
  const cv::Mat a = testing::texture({320, 240}, 7), b = testing::texture({320, 240}, 8);
  auto m = StereoMatcher::create(options_for(32));
  ASSERT_TRUE(m);
  auto r = m->compute(a, b);
  ASSERT_TRUE(r);
  EXPECT_LT(r->summary.valid_fraction, 0.5);
}

TEST(StereoMatcher, MismatchedSizesAreAnError) {
  auto m = StereoMatcher::create(options_for(32));
  ASSERT_TRUE(m);
  auto r = m->compute(testing::texture({320, 240}, 1), testing::texture({320, 200}, 1));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, StereoError::kSizeMismatch);
  EXPECT_NE(r.error().message.find("320x200"), std::string::npos) << r.error().message;
}

TEST(StereoMatcher, EmptyOrWrongTypeImagesAreAnError) {
  auto m = StereoMatcher::create(options_for(32));
  ASSERT_TRUE(m);
  auto r = m->compute(cv::Mat(), cv::Mat());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, StereoError::kInvalidInput);
  const cv::Mat f(240, 320, CV_32FC1, cv::Scalar(0));
  auto r2 = m->compute(f, f);
  ASSERT_FALSE(r2);
  EXPECT_EQ(r2.error().code, StereoError::kInvalidInput);
  const cv::Mat tiny(10, 20, CV_8UC1, cv::Scalar(0));
  EXPECT_FALSE(m->compute(tiny, tiny));
}

TEST(StereoMatcher, InvalidOptionsAreRejectedWithTheField) {
  MatcherOptions o;
  o.num_disparities = 40;
  auto m = StereoMatcher::create(o);
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().code, StereoError::kInvalidOptions);
  EXPECT_NE(m.error().message.find("num_disparities"), std::string::npos);
  o = MatcherOptions{};
  o.block_size_px = 4;
  EXPECT_FALSE(StereoMatcher::create(o));
  std::string why;
  EXPECT_TRUE(MatcherOptions{}.IsValid(&why)) << why;
}

// Real data: the opencv-doc Aloe pair at 640x480 (half size, cropped), 128 disparities.
TEST(StereoMatcher, AloeBeatsPlainSgbmByAQuarter) {
  const std::string d = "/usr/share/doc/opencv-doc/examples/data/";
  cv::Mat L = cv::imread(d + "aloeL.jpg"), R = cv::imread(d + "aloeR.jpg");
  cv::Mat G = cv::imread(d + "aloeGT.png", cv::IMREAD_UNCHANGED);
  if (L.empty() || R.empty() || G.empty()) GTEST_SKIP() << "opencv-doc not installed";
  cv::resize(L, L, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(R, R, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(G, G, cv::Size(), 0.5, 0.5, cv::INTER_NEAREST);
  const cv::Rect roi(0, 35, 640, 480);
  L = L(roi).clone();
  R = R(roi).clone();
  cv::Mat gt;
  G(roi).convertTo(gt, CV_32F, 0.5);
  const cv::Mat known = G(roi) > 0;
  auto m = StereoMatcher::create(options_for(128));
  ASSERT_TRUE(m);
  auto r = m->compute(L, R);
  ASSERT_TRUE(r);
  auto sg = cv::StereoSGBM::create(0, 128, 5, 600, 2400, 1, 63, 10, 100, 2,
                                   cv::StereoSGBM::MODE_SGBM_3WAY);
  cv::Mat d16, ds;
  sg->compute(L, R, d16);
  d16.convertTo(ds, CV_32F, 1.0 / 16);
  ds.setTo(std::numeric_limits<float>::quiet_NaN(), d16 < 0);
  const double ours = bad_fraction(r->disparity_px, gt, 2.0, known);
  const double plain = bad_fraction(ds, gt, 2.0, known);
  EXPECT_LT(ours, 0.75 * plain) << "ours " << ours << " plain SGBM " << plain;
}

// Real data through $ARGRAPH_DATA_DIR: Middlebury 2003 cones, non-occluded pixels.
TEST(StereoMatcher, ConesBadTwoBelowThreeQuartersOfPlainSgbm) {
  const char* env = std::getenv("ARGRAPH_DATA_DIR");
  if (!env || !*env) GTEST_SKIP() << "ARGRAPH_DATA_DIR unset";
  const std::string p = std::string(env) + "/middlebury-2003/cones/";
  cv::Mat L = cv::imread(p + "im2.png"), R = cv::imread(p + "im6.png");
  cv::Mat G = cv::imread(p + "disp2.pgm", cv::IMREAD_UNCHANGED);
  cv::Mat nonocc = cv::imread(p + "nonocc.png", cv::IMREAD_GRAYSCALE);
  if (L.empty() || R.empty() || G.empty() || nonocc.empty()) GTEST_SKIP() << "cones missing";
  cv::Mat gt;
  G.convertTo(gt, CV_32F, 0.25);
  const cv::Mat mask = (nonocc == 255) & (G > 0);
  auto m = StereoMatcher::create(options_for(64));
  ASSERT_TRUE(m);
  auto r = m->compute(L, R);
  ASSERT_TRUE(r);
  // Plain SGBM 3-way scores 12.42 % here (MEASURED.md).
  EXPECT_LT(100.0 * bad_fraction(r->disparity_px, gt, 2.0, mask), 0.75 * 12.42);
}

}  // namespace
}  // namespace argraph::stereo

#include <argraph/calib/stereo.h>

#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "test_data.h"

namespace argraph::calib {
namespace {

using testing::doc_images;
using testing::have_doc_images;

const std::pair<std::vector<BoardObservation>, std::vector<BoardObservation>>& doc_pairs() {
  static std::pair<std::vector<BoardObservation>, std::vector<BoardObservation>> pairs;
  if (pairs.first.empty()) {
    auto p = detect_stereo_pairs(doc_images("left"), doc_images("right"), BoardSpec{}, {}, nullptr);
    if (p) pairs = std::move(p.value());
  }
  return pairs;
}

TEST(Stereo, OpencvDocPairsCalibrateWithSmallVerticalDisparity) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& [left, right] = doc_pairs();
  ASSERT_GE(left.size(), 10u);
  auto r = calibrate_stereo(left, right);
  ASSERT_TRUE(r) << r.error().message;
  std::printf("%s\n", r->summary.termination.c_str());
  EXPECT_LT(r->summary.rms_px, 1.0);
  EXPECT_LT(r->summary.mean_vertical_disparity_px, 0.5);
  EXPECT_TRUE(r->summary.meets_quality);
  // The opencv-doc rig: cameras side by side, right camera to the right (t_x < 0), about
  // 3.3 squares apart.
  EXPECT_LT(r->model.t_right_left_m[0], 0.0);
  EXPECT_GT(std::abs(r->model.t_right_left_m[0]), 2.0 * std::abs(r->model.t_right_left_m[1]));
  EXPECT_EQ(r->map_left_x.size(), cv::Size(640, 480));
  EXPECT_EQ(r->map_right_y.type(), CV_32FC1);
  EXPECT_EQ(r->Q.size(), cv::Size(4, 4));
}

TEST(Stereo, RectifiedImagesShowCornersOnTheSameRow) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& [left, right] = doc_pairs();
  auto r = calibrate_stereo(left, right);
  ASSERT_TRUE(r) << r.error().message;
  // Remap one pair with the maps and detect the board again in the rectified images.
  cv::Mat l = cv::imread(left[0].source, cv::IMREAD_GRAYSCALE), rr = cv::imread(right[0].source, cv::IMREAD_GRAYSCALE);
  cv::Mat lr, rr2;
  cv::remap(l, lr, r->map_left_x, r->map_left_y, cv::INTER_LINEAR);
  cv::remap(rr, rr2, r->map_right_x, r->map_right_y, cv::INTER_LINEAR);
  auto a = detect_board(lr, BoardSpec{}, {}, "left rectified");
  auto b = detect_board(rr2, BoardSpec{}, {}, "right rectified");
  ASSERT_TRUE(a) << a.error().message;
  ASSERT_TRUE(b) << b.error().message;
  double sum = 0;
  for (size_t k = 0; k < a->pixels_px.size(); ++k) sum += std::abs(a->pixels_px[k].y() - b->pixels_px[k].y());
  EXPECT_LT(sum / static_cast<double>(a->pixels_px.size()), 0.5);
}

TEST(Stereo, MismatchedPairCountsAreAnError) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto [left, right] = doc_pairs();
  right.pop_back();
  auto r = calibrate_stereo(left, right);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
  EXPECT_NE(r.error().message.find("right views"), std::string::npos) << r.error().message;
}

TEST(Stereo, MismatchedImageListsAreAnError) {
  auto r = detect_stereo_pairs({"a.png", "b.png"}, {"c.png"}, BoardSpec{}, {}, nullptr);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
}

TEST(Stereo, TooFewPairsIsAnError) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& [left, right] = doc_pairs();
  auto r = calibrate_stereo({left[0], left[1]}, {right[0], right[1]});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooFewViews);
}

TEST(Stereo, CalibrationMissingItsThresholdIsNotWritten) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& [left, right] = doc_pairs();
  StereoOptions o;
  o.max_vertical_disparity_px = 0.001;
  auto r = calibrate_stereo(left, right, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->summary.meets_quality);
  const auto path = std::filesystem::temp_directory_path() / "argraph_stereo_unwritten.yaml";
  std::filesystem::remove(path);
  auto w = save_stereo(path.string(), *r);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Error::kQualityThreshold);
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(Stereo, SavedStereoReadsBackThroughScene) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& [left, right] = doc_pairs();
  auto r = calibrate_stereo(left, right);
  ASSERT_TRUE(r) << r.error().message;
  const auto path = std::filesystem::temp_directory_path() / "argraph_stereo.yaml";
  auto w = save_stereo(path.string(), *r);
  ASSERT_TRUE(w) << w.error().message;
  auto back = scene::read_stereo_model(path.string());
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_NEAR(back->baseline_m(), r->model.baseline_m(), 1e-9);
  EXPECT_NEAR(back->right.P[3], r->model.right.P[3], 1e-6);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace argraph::calib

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

TEST(Stereo, MismatchedPairIsRejectedAndReported) {
  // Left image 4 paired with the right image of pair 8: both views show the board well (each
  // camera's own calibration keeps them), but not at one rig pose.
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& [left, right] = doc_pairs();
  ASSERT_GE(left.size(), 10u);
  auto good = calibrate_stereo(left, right);
  ASSERT_TRUE(good) << good.error().message;
  // On the clean pairs only views that their camera's calibration rejects are left out
  // (left02 has a view RMS of 1.2 px), no pair as such.
  for (const auto& p : good->summary.pairs) {
    if (p.rejected) {
      EXPECT_NE(p.reason.find("view rejected"), std::string::npos) << p.reason;
    }
  }
  ASSERT_EQ(good->summary.pairs[4].rejected, false);
  auto bad_right = right;
  bad_right[4] = right[8];
  auto r = calibrate_stereo(left, bad_right);
  ASSERT_TRUE(r) << r.error().message;
  std::printf("%s\n", r->summary.termination.c_str());
  ASSERT_EQ(r->summary.pairs.size(), left.size());
  for (size_t i = 0; i < left.size(); ++i) {
    const auto& p = r->summary.pairs[i];
    std::printf("  pair %zu %s + %s: RMS %.3f px%s%s\n", i, p.left_source.c_str(),
                p.right_source.c_str(), p.rms_px, p.rejected ? " REJECTED: " : "",
                p.reason.c_str());
    EXPECT_EQ(p.rejected, i == 4 || good->summary.pairs[i].rejected) << i << ": " << p.reason;
  }
  const auto& p4 = r->summary.pairs[4];
  EXPECT_EQ(p4.right_source, right[8].source);
  EXPECT_NE(p4.reason.find("pair RMS"), std::string::npos) << p4.reason;
  EXPECT_GT(p4.rms_px, 3 * r->summary.rms_px);
  EXPECT_EQ(r->summary.pairs_rejected, good->summary.pairs_rejected + 1);
  EXPECT_EQ(r->summary.pairs_used, good->summary.pairs_used - 1);
  EXPECT_TRUE(r->summary.meets_quality);
  EXPECT_LT(r->summary.rms_px, 1.0);
  // The rig found without the bad pair is the rig of the clean data.
  EXPECT_NEAR(r->model.baseline_m(), good->model.baseline_m(), 0.01 * good->model.baseline_m());
}

TEST(Stereo, OutlierRejectionCanBeTurnedOff) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& [left, right] = doc_pairs();
  auto bad_right = right;
  bad_right[4] = right[8];
  StereoOptions o;
  o.intrinsics.max_rejection_rounds = 0;
  auto r = calibrate_stereo(left, bad_right, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->summary.pairs_rejected, 0);
  EXPECT_GT(r->summary.rms_px, 1.0);  // the wrong pair spoils the fit
  EXPECT_FALSE(r->summary.meets_quality);
}

}  // namespace
}  // namespace argraph::calib

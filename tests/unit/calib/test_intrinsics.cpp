#include <argraph/calib/intrinsics.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

#include "test_data.h"

namespace argraph::calib {
namespace {

using testing::doc_views;
using testing::have_doc_images;

TEST(Intrinsics, OpencvDocLeftImagesMatchOpenCvWithoutRejection) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  const auto& views = doc_views("left");
  ASSERT_EQ(views.size(), 13u) << "the opencv-doc data has no left10.jpg";
  IntrinsicsOptions o;
  o.max_rejection_rounds = 0;  // what plain cv::calibrateCamera does
  auto r = calibrate_intrinsics(views, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->summary.rms_px, 0.4087, 0.01 * 0.4087);
  EXPECT_NEAR(r->camera.fx(), 536.07, 0.01 * 536.07);
  EXPECT_NEAR(r->camera.fy(), 536.02, 0.01 * 536.02);
  EXPECT_NEAR(r->camera.cx(), 342.37, 0.01 * 342.37);
  EXPECT_NEAR(r->camera.cy(), 235.54, 0.01 * 235.54);
  EXPECT_EQ(r->camera.width_px, 640);
  EXPECT_EQ(r->camera.D.size(), 5u);
}

TEST(Intrinsics, OpencvDocLeftImagesAgreeWithOpenCvWithinOnePercentAfterRejection) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto r = calibrate_intrinsics(doc_views("left"));
  ASSERT_TRUE(r) << r.error().message;
  std::printf("rms %.4f fx %.2f fy %.2f cx %.2f cy %.2f | %s\n", r->summary.rms_px, r->camera.fx(),
              r->camera.fy(), r->camera.cx(), r->camera.cy(), r->summary.termination.c_str());
  for (const auto& v : r->summary.views)
    if (v.rejected) std::printf("rejected %s: %s\n", v.source.c_str(), v.reason.c_str());
  EXPECT_NEAR(r->camera.fx(), 536.07, 0.01 * 536.07);
  EXPECT_NEAR(r->camera.fy(), 536.02, 0.01 * 536.02);
  EXPECT_NEAR(r->camera.cx(), 342.37, 0.01 * 342.37);
  EXPECT_NEAR(r->camera.cy(), 235.54, 0.01 * 235.54);
  // Dropping the view whose corners cornerSubPix spoils can only lower the RMS.
  EXPECT_LE(r->summary.rms_px, 0.4087 * 1.01);
  EXPECT_TRUE(r->summary.meets_quality);
  for (const auto& v : r->summary.views) EXPECT_GT(v.rms_px, 0.0) << v.source;
}

TEST(Intrinsics, RejectsAndReportsAnOutlierView) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto views = doc_views("left");
  // Corrupt one view: shift half its corners by 4 px.
  for (size_t k = 0; k < views[3].pixels_px.size(); k += 2) views[3].pixels_px[k].x() += 4.0;
  auto r = calibrate_intrinsics(views);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_TRUE(r->summary.views[3].rejected);
  EXPECT_FALSE(r->summary.views[3].reason.empty());
  EXPECT_GE(r->summary.rejected_views, 1);
  EXPECT_EQ(r->summary.used_views + r->summary.rejected_views, static_cast<int>(views.size()));
  EXPECT_NEAR(r->camera.fx(), 536.07, 0.01 * 536.07);
  EXPECT_LT(r->summary.rms_px, 0.5);
}

TEST(Intrinsics, TooFewViewsIsAnError) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  std::vector<BoardObservation> views(doc_views("left").begin(), doc_views("left").begin() + 2);
  auto r = calibrate_intrinsics(views);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooFewViews);
  EXPECT_NE(r.error().message.find("at least 5"), std::string::npos) << r.error().message;
}

TEST(Intrinsics, NoViewsIsTooFewViews) {
  auto r = calibrate_intrinsics({});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooFewViews);
}

TEST(Intrinsics, NanPointIsAnError) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto views = doc_views("left");
  views[2].pixels_px[7].y() = std::nan("");
  auto r = calibrate_intrinsics(views);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
  EXPECT_NE(r.error().message.find("point 7"), std::string::npos) << r.error().message;
}

TEST(Intrinsics, MismatchedCountsAreAnError) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto views = doc_views("left");
  views[1].points_board_m.pop_back();
  auto r = calibrate_intrinsics(views);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
}

TEST(Intrinsics, MismatchedImageSizesAreAnError) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto views = doc_views("left");
  views[4].image_size = cv::Size(320, 240);
  auto r = calibrate_intrinsics(views);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
}

TEST(Intrinsics, CalibrationMissingItsThresholdIsNotWritten) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  IntrinsicsOptions o;
  o.max_rms_px = 0.1;
  auto r = calibrate_intrinsics(doc_views("left"), o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_FALSE(r->summary.meets_quality);
  const auto path = std::filesystem::temp_directory_path() / "argraph_calib_unwritten.yaml";
  std::filesystem::remove(path);
  auto w = save_intrinsics(path.string(), *r);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Error::kQualityThreshold);
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(Intrinsics, SavedCalibrationReadsBackThroughScene) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto r = calibrate_intrinsics(doc_views("left"));
  ASSERT_TRUE(r) << r.error().message;
  const auto path = std::filesystem::temp_directory_path() / "argraph_calib_left.yaml";
  auto w = save_intrinsics(path.string(), *r);
  ASSERT_TRUE(w) << w.error().message;
  auto back = scene::read_camera_model(path.string());
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_NEAR(back->fx(), r->camera.fx(), 1e-6);
  EXPECT_NEAR(back->D[0], r->camera.D[0], 1e-9);
  std::filesystem::remove(path);
}

TEST(Intrinsics, ReprojectionRmsOfAViewMatchesTheReport) {
  if (!have_doc_images()) GTEST_SKIP() << "opencv-doc images not installed";
  auto r = calibrate_intrinsics(doc_views("left"));
  ASSERT_TRUE(r) << r.error().message;
  const auto& v = r->summary.views[0];
  EXPECT_NEAR(reprojection_rms_px(doc_views("left")[0], r->camera, v.T_camera_board), v.rms_px, 1e-3);
}

}  // namespace
}  // namespace argraph::calib

#include <argraph/stereo/pipeline.h>

#include <cmath>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "synthetic.h"

namespace argraph::stereo {
namespace {

StereoGeometry geometry(int w, int h) {
  StereoGeometry g;
  g.width_px = w;
  g.height_px = h;
  g.focal_px = 500;
  g.cx_px = w / 2.0;
  g.cy_px = h / 2.0;
  g.baseline_m = 0.1;
  return g;
}

TEST(StereoPipeline, RectifiedPairGivesMetricDepthAndAMesh) {
  const auto p = testing::layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  PipelineOptions o;
  o.matcher.num_disparities = 32;
  o.build_mesh = true;
  o.mesh.target_triangles = 500;
  auto pl = StereoPipeline::create(geometry(320, 240), o);
  ASSERT_TRUE(pl) << pl.error().message;
  auto f = pl->process(p.left, p.right);
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_NEAR(f->depth_m.at<float>(115, 170), 500 * 0.1 / 18, 0.05 * 500 * 0.1 / 18);
  EXPECT_NEAR(f->depth_m.at<float>(20, 280), 500 * 0.1 / 6, 0.05 * 500 * 0.1 / 6);
  ASSERT_TRUE(f->mesh.has_value());
  EXPECT_GT(f->summary.mesh.triangles_before, f->summary.mesh.triangles_after);
  EXPECT_LE(f->mesh->triangle_count(), 500u);
  EXPECT_GT(f->mesh->triangle_count(), 0u);
  EXPECT_EQ(pl->camera().width_px, 320);
}

TEST(StereoPipeline, OutputsLandInTheCallersBuffersWhenTheyFit) {
  const auto p = testing::layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  PipelineOptions o;
  o.matcher.num_disparities = 32;
  auto reference = StereoPipeline::create(geometry(320, 240), o);
  auto pl = StereoPipeline::create(geometry(320, 240), o);
  ASSERT_TRUE(reference && pl);
  auto want = reference->process(p.left, p.right);
  ASSERT_TRUE(want) << want.error().message;

  std::vector<std::uint8_t> rect_mem(320 * 240 * 3, 0);
  std::vector<float> depth_mem(320 * 240, 0.f);
  const PipelineOutputs into{cv::Mat(240, 320, CV_8UC3, rect_mem.data()),
                             cv::Mat(240, 320, CV_32FC1, depth_mem.data())};
  for (int frame = 0; frame < 2; ++frame) {  // the second call reuses the pipeline's buffers
    auto f = pl->process(p.left, p.right, into);
    ASSERT_TRUE(f) << f.error().message;
    EXPECT_EQ(f->left_rect.data, rect_mem.data());
    EXPECT_EQ(f->depth_m.data, reinterpret_cast<std::uint8_t*>(depth_mem.data()));
    EXPECT_EQ(cv::norm(into.left_rect, p.left, cv::NORM_INF), 0.0);
    ASSERT_TRUE(want->depth_m.isContinuous());
    EXPECT_EQ(std::memcmp(depth_mem.data(), want->depth_m.data, depth_mem.size() * sizeof(float)),
              0);
  }

  // A buffer of another size or type is not used: the output is allocated as usual.
  std::vector<float> small(10 * 10, 0.f);
  auto f = pl->process(p.left, p.right,
                       PipelineOutputs{cv::Mat(240, 320, CV_8UC1, rect_mem.data()),
                                       cv::Mat(10, 10, CV_32FC1, small.data())});
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_NE(f->left_rect.data, rect_mem.data());
  EXPECT_NE(f->depth_m.data, reinterpret_cast<std::uint8_t*>(small.data()));
  EXPECT_EQ(f->depth_m.size(), cv::Size(320, 240));
}

TEST(StereoPipeline, RectifiedLeftImageIsRemappedStraightIntoTheCallersBuffer) {
  const auto p = testing::layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  scene::CameraModel l = scene::CameraModel::pinhole(320, 240, 500, 500, 160, 120);
  scene::CameraModel r = l;
  l.P = {500, 0, 160, 0, 0, 500, 120, 0, 0, 0, 1, 0};
  r.P = {500, 0, 160, -500 * 0.1, 0, 500, 120, 0, 0, 0, 1, 0};
  PipelineOptions o;
  o.matcher.num_disparities = 32;
  auto reference = StereoPipeline::create(l, r, o);
  auto pl = StereoPipeline::create(l, r, o);
  ASSERT_TRUE(reference && pl) << (reference ? pl.error().message : reference.error().message);
  auto want = reference->process(p.left, p.right);
  ASSERT_TRUE(want) << want.error().message;

  std::vector<std::uint8_t> rect_mem(320 * 240 * 3, 0);
  const PipelineOutputs into{cv::Mat(240, 320, CV_8UC3, rect_mem.data()), cv::Mat()};
  auto f = pl->process(p.left, p.right, into);
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(f->left_rect.data, rect_mem.data());
  EXPECT_EQ(cv::norm(into.left_rect, want->left_rect, cv::NORM_INF), 0.0);
  EXPECT_NE(f->depth_m.data, nullptr);  // no buffer given: allocated as usual
  EXPECT_EQ(f->depth_m.size(), cv::Size(320, 240));
}

TEST(StereoPipeline, PairOfAnotherSizeThanTheCalibrationIsAnError) {
  const auto p = testing::layered_pair({320, 240}, cv::Rect(120, 70, 100, 90), 6, 18);
  PipelineOptions o;
  o.matcher.num_disparities = 32;
  auto pl = StereoPipeline::create(geometry(640, 480), o);
  ASSERT_TRUE(pl);
  auto f = pl->process(p.left, p.right);
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().code, StereoError::kSizeMismatch);
}

TEST(StereoPipeline, TexturelessPairGivesAllUnknownDepth) {
  PipelineOptions o;
  o.matcher.num_disparities = 32;
  o.build_mesh = true;
  auto pl = StereoPipeline::create(geometry(320, 240), o);
  ASSERT_TRUE(pl);
  const cv::Mat flat(240, 320, CV_8UC3, cv::Scalar(40, 40, 40));
  auto f = pl->process(flat, flat);
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->summary.matcher.all_unknown);
  EXPECT_EQ(cv::countNonZero(f->depth_m == f->depth_m), 0);
  ASSERT_TRUE(f->mesh.has_value());
  EXPECT_EQ(f->mesh->triangle_count(), 0u);
}

TEST(StereoPipeline, MissingCalibrationIsAnError) {
  auto pl = StereoPipeline::create(StereoGeometry{});
  ASSERT_FALSE(pl);
  EXPECT_EQ(pl.error().code, StereoError::kMissingCalibration);
  auto pm = StereoPipeline::create(scene::StereoModel{});
  ASSERT_FALSE(pm);
  EXPECT_EQ(pm.error().code, StereoError::kMissingCalibration);
}

}  // namespace
}  // namespace argraph::stereo

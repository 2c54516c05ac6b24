// Virtual and real line up: rendered silhouettes against cv::projectPoints.
#include <gtest/gtest.h>

#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "render_test_util.h"

namespace argraph::render {
namespace {

using testing::pose;

std::vector<cv::Point2f> project(const scene::CameraModel& cam, const std::vector<cv::Point3f>& pts) {
  cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1);
  std::vector<cv::Point2f> uv;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, cv::noArray(), uv);
  return uv;
}

std::vector<cv::Point3f> box_corners_camera(const Eigen::Isometry3d& T, const Eigen::Vector3d& size) {
  std::vector<cv::Point3f> out;
  for (int i = 0; i < 8; ++i) {
    Eigen::Vector3d p((i & 1 ? 0.5 : -0.5) * size.x(), (i & 2 ? 0.5 : -0.5) * size.y(),
                      (i & 4 ? 0.5 : -0.5) * size.z());
    p = T * p;
    out.emplace_back(float(p.x()), float(p.y()), float(p.z()));
  }
  return out;
}

cv::Mat render_mask(OcclusionRenderer& r, ModelId id, const Eigen::Isometry3d& T) {
  VirtualObject o;
  o.model = id;
  o.T_parent_object = T;
  FrameInput in;
  in.objects = std::span<const VirtualObject>(&o, 1);
  FrameOutputs out;
  OutputSelection sel;
  sel.composite = false;
  sel.mask = true;
  auto ok = r.render(in, sel, &out);
  EXPECT_TRUE(ok) << (ok ? "" : ok.error().message);
  return out.mask;
}

// Every pixel whose centre lies more than 0.02 px inside (outside) the convex hull of the
// box corners projected by OpenCV is covered (not covered).
void expect_silhouettes_match_opencv(const scene::CameraModel& cam) {
  RendererOptions options;
  options.mode = OcclusionMode::kNone;
  auto r = OcclusionRenderer::create(cam, options);
  ASSERT_TRUE(r) << r.error().message;
  const Eigen::Vector3d size(0.31, 0.17, 0.23);
  auto id = r->add_model(make_box(size.x(), size.y(), size.z()));
  ASSERT_TRUE(id);
  const Eigen::Isometry3d poses[] = {pose(0.013, -0.021, 1.37), pose(-0.31, 0.12, 2.1, 0.3, 0.5, 0.1),
                                     pose(0.27, 0.19, 1.6, -0.7, 0.2, 1.1)};
  for (const auto& T : poses) {
    cv::Mat mask = render_mask(*r, *id, T);
    std::vector<cv::Point2f> hull;
    cv::convexHull(project(cam, box_corners_camera(T, size)), hull);
    int checked = 0, wrong = 0;
    for (int v = 0; v < mask.rows; ++v)
      for (int u = 0; u < mask.cols; ++u) {
        const double d = cv::pointPolygonTest(hull, cv::Point2f(float(u), float(v)), true);
        if (std::abs(d) < 0.02) continue;
        ++checked;
        if ((d > 0) != (mask.at<uchar>(v, u) != 0)) ++wrong;
      }
    EXPECT_GT(checked, 1000);
    EXPECT_EQ(wrong, 0) << "pixels on the wrong side of the OpenCV silhouette";
  }
}

TEST(Projection, SilhouettesMatchOpenCvProjectionOnSquarePixels) {
  expect_silhouettes_match_opencv(scene::CameraModel::pinhole(320, 240, 300.0, 300.0, 159.5, 119.5));
}

TEST(Projection, SilhouettesMatchWithNonSquarePixelsAndOffCentrePrincipalPoint) {
  expect_silhouettes_match_opencv(scene::CameraModel::pinhole(200, 100, 180.7, 143.2, 91.3, 57.8));
}

TEST(Projection, SilhouettesMatchOnTallImages) {
  expect_silhouettes_match_opencv(scene::CameraModel::pinhole(90, 260, 250.0, 260.0, 44.0, 131.0));
}

TEST(Projection, SmallSquareCentresLandOnProjectedPointsWithinHalfAPixel) {
  const auto cam = scene::CameraModel::pinhole(320, 240, 410.0, 395.0, 161.2, 118.7);
  RendererOptions options;
  options.mode = OcclusionMode::kNone;
  auto r = OcclusionRenderer::create(cam, options);
  ASSERT_TRUE(r) << r.error().message;
  auto id = r->add_model(make_box(0.02, 0.02, 0.001));
  ASSERT_TRUE(id);
  const cv::Point3f points[] = {{0.f, 0.f, 1.f}, {0.2f, -0.1f, 1.3f}, {-0.3f, 0.25f, 1.7f},
                                {0.123f, 0.077f, 0.9f}};
  for (const auto& p : points) {
    cv::Mat mask = render_mask(*r, *id, pose(p.x, p.y, p.z));
    const cv::Moments m = cv::moments(mask, true);
    ASSERT_GT(m.m00, 4);
    const cv::Point2f expected = project(cam, {p})[0];
    EXPECT_NEAR(m.m10 / m.m00, expected.x, 0.5);
    EXPECT_NEAR(m.m01 / m.m00, expected.y, 0.5);
  }
}

TEST(Projection, ClipMatrixMapsNearAndFarToZeroAndOne) {
  PinholeProjection p;
  p.fx = p.fy = 100;
  p.cx = 10;
  p.cy = 20;
  p.width_px = 40;
  p.height_px = 30;
  p.near_m = 0.1;
  p.far_m = 10;
  EXPECT_NEAR(p.window_depth(0.1), 0.0, 1e-12);
  EXPECT_NEAR(p.window_depth(10), 1.0, 1e-12);
  const auto m = p.clip_from_camera();
  // Point (0.3, -0.2, 2): column-major product.
  const float x = 0.3f, y = -0.2f, z = 2.f;
  const float xc = m[0] * x + m[8] * z, yc = m[5] * y + m[9] * z, w = m[11] * z;
  const float u_win = (xc / w + 1) / 2 * 40 - 0.5f, v_win = (yc / w + 1) / 2 * 30 - 0.5f;
  EXPECT_NEAR(u_win, 100 * x / z + 10, 1e-4);
  EXPECT_NEAR(v_win, 100 * y / z + 20, 1e-4);
}

TEST(Projection, RejectsDistortedCameraUnlessRectifiedIntrinsicsAreAsked) {
  auto cam = scene::CameraModel::pinhole(64, 48, 50, 50, 32, 24);
  cam.D = {0.1, 0, 0, 0, 0};
  auto p = projection_from_camera(cam, 0.1, 10, Intrinsics::kK);
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, RenderError::kInvalidArgument);
  EXPECT_NE(p.error().message.find("distortion"), std::string::npos);
  cam.P = {60, 0, 30, 0, 0, 60, 20, 0, 0, 0, 1, 0};
  auto q = projection_from_camera(cam, 0.1, 10, Intrinsics::kP);
  ASSERT_TRUE(q);
  EXPECT_DOUBLE_EQ(q->fx, 60);
  EXPECT_DOUBLE_EQ(q->cy, 20);
}

TEST(Projection, RejectsBadNearFar) {
  const auto cam = scene::CameraModel::pinhole(64, 48, 50, 50, 32, 24);
  EXPECT_FALSE(projection_from_camera(cam, 0.0, 10));
  EXPECT_FALSE(projection_from_camera(cam, 1.0, 1.0));
  EXPECT_FALSE(projection_from_camera(cam, 2.0, 1.0));
}

}  // namespace
}  // namespace argraph::render

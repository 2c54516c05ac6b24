// Lens distortion (Intrinsics::kDistorted): the virtual layer is drawn in the camera's own,
// distorted image geometry, so that virtual points land where cv::projectPoints (with the
// distortion coefficients) puts them, and depth maps given in that geometry occlude.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "render_test_util.h"

namespace argraph::render {
namespace {

using testing::pose;

// A strong barrel distortion of the size the opencv-doc chessboard images (left01..14.jpg)
// calibrate to: fx ~ 536, k1 ~ -0.27; the corners of the image move by ~30 px.
scene::CameraModel distorted_camera() {
  auto cam = scene::CameraModel::pinhole(640, 480, 536.07, 536.02, 342.37, 235.54);
  cam.name = "chessboard";
  cam.D = {-0.2654, -0.0467, 0.00183, -0.00031, 0.2521};
  return cam;
}

cv::Matx33d K_of(const scene::CameraModel& c) {
  return {c.fx(), 0, c.cx(), 0, c.fy(), c.cy(), 0, 0, 1};
}

cv::Point2d project(const scene::CameraModel& c, const Eigen::Vector3d& p, bool with_distortion) {
  std::vector<cv::Point2d> out;
  const std::vector<double> none(5, 0.0);
  cv::projectPoints(std::vector<cv::Point3d>{{p.x(), p.y(), p.z()}}, cv::Vec3d(0, 0, 0),
                    cv::Vec3d(0, 0, 0), K_of(c), with_distortion ? c.D : none, out);
  return out[0];
}

// Centroid of the image area covered by the square face (side side_m, centre at the origin
// of its plane z = 0) posed by T_camera_face, by cv::projectPoints with the distortion: the
// face is cut into a fine grid whose projected cells are summed by area.
cv::Point2d projected_face_centroid(const scene::CameraModel& c,
                                    const Eigen::Isometry3d& T_camera_face, double side_m) {
  const int n = 120;
  std::vector<cv::Point3d> grid;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector3d p = T_camera_face * Eigen::Vector3d(side_m * (double(i) / n - 0.5),
                                                                side_m * (double(j) / n - 0.5), 0);
      grid.push_back({p.x(), p.y(), p.z()});
    }
  std::vector<cv::Point2d> q;
  cv::projectPoints(grid, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K_of(c), c.D, q);
  double area = 0, sx = 0, sy = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const cv::Point2d a = q[j * (n + 1) + i], b = q[j * (n + 1) + i + 1],
                        d = q[(j + 1) * (n + 1) + i], e = q[(j + 1) * (n + 1) + i + 1];
      const double cell = 0.5 * std::abs((e - a).cross(d - b));  // quad area by its diagonals
      const cv::Point2d mid = (a + b + d + e) * 0.25;
      area += cell;
      sx += cell * mid.x;
      sy += cell * mid.y;
    }
  return {sx / area, sy / area};
}

// The camera ray (z = 1) of distorted pixel (u, v), by OpenCV's undistortion.
Eigen::Vector3d distorted_ray(const scene::CameraModel& c, double u, double v) {
  std::vector<cv::Point2d> n;
  cv::undistortPoints(std::vector<cv::Point2d>{{u, v}}, n, K_of(c), c.D, cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-9));
  return {n[0].x, n[0].y, 1.0};
}

RendererOptions distorted_options() {
  RendererOptions o;
  o.intrinsics = Intrinsics::kDistorted;
  return o;
}

TEST(Distortion, VirtualPointsLandWhereProjectPointsPutsThem) {
  const auto cam = distorted_camera();
  auto r = OcclusionRenderer::create(cam, distorted_options());
  ASSERT_TRUE(r) << r.error().message;
  // Thin 6 cm square plates facing the camera at 1.2 m, centred on the rays of pixels across
  // the image, corners included (where the distortion is strongest). They are turned by
  // 0.5 rad about their normal so that no edge runs along a pixel row or column (an
  // axis-aligned edge would quantise the mask's centroid to half a pixel). The centroid of
  // the drawn mask must lie within 0.5 px of the centroid of the face as cv::projectPoints
  // (with the distortion) maps it.
  const auto plate = *r->add_model(make_box(0.06, 0.06, 0.002));
  const std::vector<cv::Point2d> targets{{30, 30},   {610, 30},  {30, 450},  {610, 450},
                                         {320, 240}, {150, 330}, {500, 120}, {330, 25}};
  double worst_px = 0, worst_ignored_px = 1e9;  // drawn vs projectPoints; pinhole vs distorted
  for (const auto& t : targets) {
    const Eigen::Vector3d centre = distorted_ray(cam, t.x, t.y) * 1.2;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), centre.normalized())
                     .toRotationMatrix() *
                 Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = centre;
    const std::vector<VirtualObject> objects{
        {plate, T, ParentFrame::kCamera, OcclusionMode::kNone, {}}};
    FrameInput in;
    in.objects = objects;
    FrameOutputs out;
    ASSERT_TRUE(r->render(in, {false, false, true}, &out));
    ASSERT_EQ(out.mask.size(), cv::Size(640, 480));
    const cv::Moments m = cv::moments(out.mask, true);
    ASSERT_GT(m.m00, 50) << "plate at " << t << " not drawn";
    const cv::Point2d drawn(m.m10 / m.m00, m.m01 / m.m00);
    const cv::Point2d expected =
        projected_face_centroid(cam, T * Eigen::Translation3d(0, 0, -0.001), 0.06);
    const cv::Point2d pinhole = project(cam, centre, false);
    EXPECT_LT(cv::norm(drawn - expected), 0.5)
        << "target " << t << ": drawn at " << drawn << ", cv::projectPoints says " << expected;
    worst_px = std::max(worst_px, cv::norm(drawn - expected));
    if (cv::norm(t - cv::Point2d(320, 240)) > 250)
      worst_ignored_px = std::min(worst_ignored_px, cv::norm(pinhole - expected));
  }
  std::printf(
      "worst centroid offset %.3f px; ignoring the distortion would put corner plates "
      ">= %.1f px off\n",
      worst_px, worst_ignored_px);
  EXPECT_GT(worst_ignored_px, 10.0);  // the test would catch a renderer ignoring distortion
}

// A rotated virtual cube behind a real box (depth map in the distorted image geometry),
// crossing the wall: the mask and composite match per-pixel ray casting through OpenCV's
// undistorted rays outside a 1 px boundary band, in zbuffer and model mode alike.
TEST(Distortion, DepthMapInTheDistortedImageOccludesLikeTheRayCast) {
  const auto cam = distorted_camera();
  const Eigen::Vector3d cube_size(0.5, 0.5, 0.5);
  const Eigen::Isometry3d T_camera_cube = pose(0.55, -0.3, 1.9, 0.35, 0.5, 0.2);
  const double wall_z = 2.0, box_half = 0.3, box_z = 1.0;
  cv::Mat depth(480, 640, CV_32FC1), expected(480, 640, CV_8UC1);
  cv::Mat image(480, 640, CV_8UC3);
  cv::randu(image, 0, 255);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const Eigen::Vector3d dir = distorted_ray(cam, u, v);
      const bool on_box =
          std::abs(dir.x() * box_z) <= box_half && std::abs(dir.y() * box_z) <= box_half;
      const double real_z = on_box ? box_z : wall_z;
      depth.at<float>(v, u) = float(real_z);
      const auto z = testing::ray_box_depth(dir, T_camera_cube, cube_size);
      expected.at<uchar>(v, u) = (z && *z < real_z) ? 255 : 0;
    }
  const cv::Mat band = testing::boundary_band(expected);
  auto r = OcclusionRenderer::create(cam, distorted_options());
  ASSERT_TRUE(r) << r.error().message;
  const auto cube = *r->add_model(make_box(cube_size.x(), cube_size.y(), cube_size.z()));
  const auto wall = *r->add_model(make_box(20, 20, 0.01));
  const auto real_box = *r->add_model(make_box(2 * box_half, 2 * box_half, 0.4));
  const std::vector<VirtualObject> objects{{cube,
                                            T_camera_cube,
                                            ParentFrame::kCamera,
                                            {},
                                            std::array<float, 4>{0.1f, 0.9f, 0.2f, 1.0f}}};
  const std::vector<PhantomObject> phantoms{
      {wall, pose(0, 0, wall_z + 0.005), ParentFrame::kCamera},
      {real_box, pose(0, 0, box_z + 0.2), ParentFrame::kCamera}};
  for (auto mode : {OcclusionMode::kZBuffer, OcclusionMode::kModel}) {
    r->set_mode(mode);
    FrameInput in;
    in.image = image;
    in.objects = objects;
    if (mode == OcclusionMode::kZBuffer) in.depth_m = depth;
    if (mode == OcclusionMode::kModel) in.phantoms = phantoms;
    FrameOutputs out;
    auto ok = r->render(in, {true, true, true}, &out);
    ASSERT_TRUE(ok) << ok.error().message;
    EXPECT_GT(cv::countNonZero(expected), 3000);
    EXPECT_EQ(testing::mismatches_outside(out.mask, expected, band), 0) << to_string(mode);
    // Outside the mask the composite is the camera image, untouched; inside it is the cube.
    int image_kept = 0, image_changed = 0;
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) {
        if (out.mask.at<uchar>(v, u) != 0 || band.at<uchar>(v, u) != 0) continue;
        (out.composite.at<cv::Vec3b>(v, u) == image.at<cv::Vec3b>(v, u) ? image_kept
                                                                        : image_changed)++;
      }
    EXPECT_EQ(image_changed, 0) << to_string(mode);
    EXPECT_GT(image_kept, 200000);
  }
}

TEST(Distortion, RefusesDistortionThatFoldsTheImage) {
  auto cam = distorted_camera();
  cam.D = {-1.5, 0, 0, 0, 0};  // r (1 - 1.5 r^2) peaks at r = 0.47, inside the image corners
  auto r = OcclusionRenderer::create(cam, distorted_options());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, RenderError::kInvalidArgument);
  EXPECT_NE(r.error().message.find("cannot be inverted"), std::string::npos) << r.error().message;
}

TEST(Distortion, RefusesUnknownDistortionModel) {
  auto cam = distorted_camera();
  cam.distortion_model = "equidistant";
  cam.D = {0.1, 0.01, 0, 0};
  auto r = OcclusionRenderer::create(cam, distorted_options());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("equidistant"), std::string::npos) << r.error().message;
}

TEST(Distortion, RefusesACoefficientCountOpenCvDoesNotTake) {
  auto cam = distorted_camera();
  cam.D = {-0.27, 0.05, 0.001};
  auto r = OcclusionRenderer::create(cam, distorted_options());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, RenderError::kInvalidArgument);
  EXPECT_NE(r.error().message.find("3 distortion coefficients"), std::string::npos)
      << r.error().message;
}

TEST(Distortion, DistortionFreeCameraDrawsAsWithK) {
  const auto cam = scene::CameraModel::pinhole(160, 120, 150, 150, 79.5, 59.5);
  auto a = OcclusionRenderer::create(cam, distorted_options());
  ASSERT_TRUE(a);
  const auto box = *a->add_model(make_box(0.3, 0.2, 0.2));
  const std::vector<VirtualObject> objects{
      {box, pose(0.1, 0, 1.5, 0.3, 0.4, 0), ParentFrame::kCamera, {}, {}}};
  FrameInput in;
  in.objects = objects;
  FrameOutputs out_a;
  ASSERT_TRUE(a->render(in, {false, false, true}, &out_a));
  auto b = OcclusionRenderer::create(cam);
  ASSERT_TRUE(b);
  (void)*b->add_model(make_box(0.3, 0.2, 0.2));
  FrameOutputs out_b;
  ASSERT_TRUE(b->render(in, {false, false, true}, &out_b));
  EXPECT_EQ(cv::countNonZero(out_a.mask != out_b.mask), 0);
}

}  // namespace
}  // namespace argraph::render

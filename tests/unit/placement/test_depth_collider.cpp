#include <gtest/gtest.h>

#include <random>

#include <argraph/placement/depth_collider.h>
#include <argraph/placement/mesh.h>

#include "scenes.h"

namespace argraph::placement {
namespace {

using namespace testing;
using Eigen::Vector3d;

TEST(DepthCollider, PointBehindSurfaceCollidesAndInFrontIsFree) {
  const Pinhole cam = test_camera();
  cv::Mat depth(cam.height_px, cam.width_px, CV_32FC1, cv::Scalar(2.0f));
  auto c = DepthCollider::create(depth, cam);
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_FALSE(c->point_collides(Vector3d(0.1, 0.1, 1.99)));
  EXPECT_TRUE(c->point_collides(Vector3d(0.1, 0.1, 2.0)));  // at the surface counts
  EXPECT_TRUE(c->point_collides(Vector3d(0.1, 0.1, 5.0)));
  EXPECT_EQ(c->point_queries(), 3u);
}

TEST(DepthCollider, UnknownAndOffImageAreFreeByDefaultAndSolidOnRequest) {
  const Pinhole cam = test_camera();
  cv::Mat depth(cam.height_px, cam.width_px, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  auto free_c = DepthCollider::create(depth, cam);
  ASSERT_TRUE(free_c);
  EXPECT_FALSE(free_c->point_collides(Vector3d(0, 0, 3)));
  EXPECT_FALSE(free_c->point_collides(Vector3d(10, 0, 1)));   // off-image
  EXPECT_FALSE(free_c->point_collides(Vector3d(0, 0, -1)));   // behind the camera
  DepthColliderOptions solid;
  solid.unknown_is_solid = true;
  solid.off_image_is_solid = true;
  auto solid_c = DepthCollider::create(depth, cam, solid);
  ASSERT_TRUE(solid_c);
  EXPECT_TRUE(solid_c->point_collides(Vector3d(0, 0, 3)));
  EXPECT_TRUE(solid_c->point_collides(Vector3d(10, 0, 1)));
}

TEST(DepthCollider, RejectsDepthOfWrongTypeOrSize) {
  const Pinhole cam = test_camera();
  EXPECT_FALSE(DepthCollider::create(cv::Mat(10, 10, CV_32FC1, cv::Scalar(1.0f)), cam));
  EXPECT_FALSE(DepthCollider::create(cv::Mat(cam.height_px, cam.width_px, CV_64FC1), cam));
}

TEST(DepthCollider, RegionFreeNeverClaimsFreeWhenAPixelInsideCollides) {
  const Pinhole cam = test_camera();
  const Plane floor = floor_plane(deg(45), 1.0);
  cv::Mat depth = render(cam, floor);
  depth.at<float>(500, 300) = 0.5f;  // a one-pixel spike
  auto c = DepthCollider::create(depth, cam);
  ASSERT_TRUE(c);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-20, 1020), V(-20, 820), S(0, 60), Z(0.3, 3);
  int checked_free = 0;
  for (int it = 0; it < 300; ++it) {
    const double u0 = U(rng), v0 = V(rng), u1 = u0 + S(rng), v1 = v0 + S(rng), z = Z(rng);
    if (!c->region_free(u0, u1, v0, v1, z)) continue;
    ++checked_free;
    for (int v = static_cast<int>(std::floor(v0 + 0.5)); v <= static_cast<int>(std::floor(v1 + 0.5)); ++v) {
      for (int u = static_cast<int>(std::floor(u0 + 0.5)); u <= static_cast<int>(std::floor(u1 + 0.5)); ++u) {
        if (u < 0 || v < 0 || u >= cam.width_px || v >= cam.height_px) continue;
        const float d = depth.at<float>(v, u);
        if (std::isfinite(d)) {
          ASSERT_LT(z, d) << "pixel " << u << "," << v;
        }
      }
    }
  }
  EXPECT_GT(checked_free, 10);
  EXPECT_FALSE(c->region_free(290, 310, 490, 510, 0.6));  // the spike is found
}

TEST(TestedPoints, BoundingBoxHullAndAllOfASubdividedBox) {
  const Mesh box = make_box_mesh(Vector3d(0.2, 0.4, 0.6), 10);
  EXPECT_EQ(box.vertices_m.size(), 11u * 11 * 11 - 9 * 9 * 9);
  auto bbox = tested_points(box, TestedPoints::kBoundingBox);
  ASSERT_TRUE(bbox);
  EXPECT_EQ(bbox->size(), 8u);
  auto hull = tested_points(box, TestedPoints::kConvexHull);
  ASSERT_TRUE(hull) << hull.error().message;
  EXPECT_EQ(hull->size(), 8u);  // points on the faces are not hull vertices
  for (const Vector3d& p : *hull) EXPECT_NEAR(p.cwiseAbs().x(), 0.1, 1e-12);
  auto all = tested_points(box, TestedPoints::kAllVertices);
  ASSERT_TRUE(all);
  EXPECT_EQ(all->size(), box.vertices_m.size());
}

}  // namespace
}  // namespace argraph::placement

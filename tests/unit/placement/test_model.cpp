// Model-based collision (FCL) and what it can do that depth-based collision cannot.
#include <gtest/gtest.h>

#include <argraph/placement/model_collider.h>

#include "scenes.h"

namespace argraph::placement {
namespace {

using namespace testing;
using Eigen::Vector3d;
using scene::Pose;

constexpr double kPitch = 0.7853981633974483;

Pose level_pose(const Vector3d& centre) {
  Pose T = Pose::Identity();
  T.linear() = R_camera_level(kPitch);
  T.translation() = centre;
  return T;
}

// The floor point seen at the image centre, camera 1 m above the floor.
Vector3d floor_centre() { return Vector3d(0, 0, 1.0 / std::sin(kPitch)); }

// A 4 x 0.1 x 4 m slab whose top face is the floor.
Pose slab_pose() { return level_pose(floor_centre() - up_camera(kPitch) * 0.05); }
const Vector3d kSlab(4, 0.1, 4);

TEST(ModelCollider, OverlapGivesContactsWithPenetrationAndSeparationGivesNone) {
  auto c = ModelCollider::create(make_box_mesh(Vector3d(0.2, 0.2, 0.2)));
  ASSERT_TRUE(c) << c.error().message;
  ASSERT_TRUE(c->add_real_object("floor", make_box_mesh(kSlab), slab_pose()));
  std::vector<ModelContact> contacts;
  EXPECT_TRUE(c->collides(level_pose(floor_centre() + up_camera(kPitch) * 0.09), &contacts));
  ASSERT_FALSE(contacts.empty());
  double deepest = 0;
  for (const ModelContact& k : contacts) {
    EXPECT_EQ(k.real_id, "floor");
    const double height = up_camera(kPitch).dot(k.position_camera_m - floor_centre());
    EXPECT_NEAR(height, 0.0, 0.011) << "contact away from the overlap";
    deepest = std::max(deepest, k.penetration_m);
  }
  EXPECT_GT(deepest, 0.0);
  EXPECT_LE(deepest, 0.011);
  EXPECT_FALSE(c->collides(level_pose(floor_centre() + up_camera(kPitch) * 0.11)));
  EXPECT_EQ(c->queries(), 2u);
}

TEST(ModelCollider, MeshWithoutTrianglesIsRejected) { EXPECT_FALSE(ModelCollider::create(Mesh{})); }

// Depth of the floor plus an axis-aligned (level) crate, by ray casting.
cv::Mat render_floor_and_crate(const Pinhole& cam, const Pose& T_camera_crate, const Vector3d& crate) {
  cv::Mat depth = render(cam, floor_plane(kPitch, 1.0));
  const Pose inv = T_camera_crate.inverse();
  for (int v = 0; v < cam.height_px; ++v) {
    for (int u = 0; u < cam.width_px; ++u) {
      const Vector3d r((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1);  // z = t along r
      const Vector3d o = inv.translation(), d = inv.linear() * r;
      double t0 = 0, t1 = 1e9;
      for (int a = 0; a < 3; ++a) {
        const double lo = -crate[a] / 2, hi = crate[a] / 2;
        if (std::abs(d[a]) < 1e-12) {
          if (o[a] < lo || o[a] > hi) t0 = 1e10;
          continue;
        }
        double ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
      }
      if (t0 <= t1 && t0 > 0) {
        float& z = depth.at<float>(v, u);
        if (!(z < t0)) z = static_cast<float>(t0);
      }
    }
  }
  return depth;
}

TEST(ModelPlacement, PlacesAnObjectBehindARealOneWhereDepthBasedCollisionCannot) {
  const Pinhole cam = test_camera();
  const Vector3d up = up_camera(kPitch), fwd = R_camera_level(kPitch) * Vector3d::UnitZ();
  const Vector3d crate(0.4, 0.5, 0.2);
  const Pose T_crate = level_pose(floor_centre() + up * 0.25);
  const Mesh object = make_box_mesh(Vector3d(0.15, 0.15, 0.15));
  const auto points = *tested_points(object, TestedPoints::kBoundingBox);
  // Behind the crate (hidden from the camera), 0.1 m above the floor.
  const Pose T0 = level_pose(floor_centre() + fwd * 0.3 + up * (0.075 + 0.1));
  PlacementOptions o;
  o.gravity.frame = GravityFrame::kCamera;
  o.gravity.direction = -up;

  auto depth = DepthCollider::create(render_floor_and_crate(cam, T_crate, crate), cam);
  ASSERT_TRUE(depth);
  auto by_depth = drop_on_depth(*depth, points, T0, o);
  ASSERT_TRUE(by_depth);
  EXPECT_EQ(by_depth->status, PlacementStatus::kStartedInCollision)
      << "behind a visible surface is solid for depth-based collision";

  auto models = ModelCollider::create(object);
  ASSERT_TRUE(models);
  ASSERT_TRUE(models->add_real_object("floor", make_box_mesh(kSlab), slab_pose()));
  ASSERT_TRUE(models->add_real_object("crate", make_box_mesh(crate), T_crate));
  auto by_model = drop_on_models(*models, cam, points, T0, o);
  ASSERT_TRUE(by_model) << by_model.error().message;
  EXPECT_EQ(by_model->status, PlacementStatus::kRested) << by_model->message;
  const Vector3d end = by_model->T_camera_object.translation();
  EXPECT_NEAR(up.dot(end - floor_centre()), 0.075, 0.004) << "rests on the floor";
  EXPECT_NEAR(fwd.dot(end - floor_centre()), 0.3, 1e-6) << "still behind the crate";
  EXPECT_FALSE(models->collides(by_model->T_camera_object)) << "the rest pose does not penetrate";
  ASSERT_FALSE(by_model->contacts_camera_m.empty());
  for (const Vector3d& c : by_model->contacts_camera_m) EXPECT_NEAR(up.dot(c - floor_centre()), 0, 0.004);
}

TEST(MixedPlacement, ATrackedRealModelMissingFromTheDepthMapStillSupportsTheObject) {
  // The depth map shows only the floor (the static background); a crate registered as a
  // model (a moving real object, tracked) stands where the box falls.
  const Pinhole cam = test_camera();
  const Vector3d up = up_camera(kPitch);
  const Vector3d crate(0.4, 0.3, 0.4);
  const Pose T_crate = level_pose(floor_centre() + up * 0.15);
  const Mesh object = make_box_mesh(Vector3d(0.1, 0.1, 0.1));
  const auto points = *tested_points(object, TestedPoints::kBoundingBox);
  const Pose T0 = level_pose(floor_centre() + up * (0.3 + 0.05 + 0.1));  // 0.1 m above the crate
  PlacementOptions o;
  o.gravity.frame = GravityFrame::kCamera;
  o.gravity.direction = -up;
  auto depth = DepthCollider::create(render(cam, floor_plane(kPitch, 1.0)), cam);
  ASSERT_TRUE(depth);
  auto models = ModelCollider::create(object);
  ASSERT_TRUE(models);
  ASSERT_TRUE(models->add_real_object("crate", make_box_mesh(crate), T_crate));
  auto only_depth = drop_on_depth(*depth, points, T0, o);
  auto mixed = drop_on_depth_and_models(*depth, *models, points, T0, o);
  ASSERT_TRUE(only_depth && mixed) << (mixed ? "" : mixed.error().message);
  EXPECT_EQ(mixed->status, PlacementStatus::kRested) << mixed->message;
  EXPECT_NEAR(up.dot(mixed->T_camera_object.translation() - floor_centre()), 0.35, 0.004) << "on the crate";
  EXPECT_NEAR(up.dot(only_depth->T_camera_object.translation() - floor_centre()), 0.05, 0.004) << "on the floor";
}

}  // namespace
}  // namespace argraph::placement

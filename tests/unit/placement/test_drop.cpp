#include <gtest/gtest.h>

#include <optional>

#include <argraph/placement/mesh.h>
#include <argraph/placement/placement.h>

#include "scenes.h"

namespace argraph::placement {
namespace {

using namespace testing;
using Eigen::Vector2d;
using Eigen::Vector3d;
using scene::Pose;

constexpr double kPitch = 0.7853981633974483;  // 45 degrees down
constexpr double kHeight = 1.0;                 // camera height above the floor, metres
const Vector3d kBoxSize(0.3, 0.2, 0.3);         // object y (height) is world down

const std::vector<Vector3d>& box_points() {
  static const std::vector<Vector3d> points = *tested_points(make_box_mesh(kBoxSize), TestedPoints::kBoundingBox);
  return points;
}

// The floor point seen at the image centre.
Vector3d floor_centre() { return Vector3d(0, 0, kHeight / std::sin(kPitch)); }

// A level box whose bottom face is `lift_m` above the floor point at the image centre.
Pose level_box_above(const Vector3d& p, double lift_m) {
  Pose T = Pose::Identity();
  T.linear() = R_camera_level(kPitch);
  T.translation() = p + up_camera(kPitch) * (kBoxSize.y() / 2 + lift_m);
  return T;
}

DepthCollider make_collider(const cv::Mat& depth, DepthColliderOptions o = {}) {
  auto c = DepthCollider::create(depth, test_camera(), o);
  EXPECT_TRUE(c) << c.error().message;
  return *c;
}

// Observer that records the largest image motion of any tested point over all steps.
struct PixelStepCheck {
  std::vector<Vector3d> points;
  Pinhole cam = test_camera();
  double worst_px = 0;
  int steps = 0;
  StepObserver observer() {
    return [this](const StepEvent& e) {
      ++steps;
      for (const Vector3d& p : points) {
        Vector2d a, b;
        if (!cam.project(e.T_before * p, &a) || !cam.project(e.T_after * p, &b)) continue;
        worst_px = std::max(worst_px, (b - a).norm());
      }
    };
  }
};

double angle_between_deg(const Vector3d& a, const Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / kPi;
}

double rotation_difference_deg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / kPi;
}

class DropOnFloor : public ::testing::TestWithParam<PlacementMode> {};

TEST_P(DropOnFloor, LevelBoxEndsWithItsFourBottomVerticesOnTheFloor) {
  const Plane floor = floor_plane(kPitch, kHeight);
  const DepthCollider collider = make_collider(render(test_camera(), floor));
  const auto pts = box_points();
  PlacementOptions o;
  o.mode = GetParam();
  PixelStepCheck check{pts};
  auto s = drop_on_depth(collider, pts, level_box_above(floor_centre(), 0.1), o, check.observer());
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->status, PlacementStatus::kRested) << s->message;
  EXPECT_GT(s->translation_steps, 50);
  EXPECT_EQ(check.steps, s->steps());
  EXPECT_LE(check.worst_px, 1.0 + 1e-9);
  for (const Vector3d& p : pts) {
    if (p.y() < 0) continue;  // top face
    const Vector3d X = s->T_camera_object * p;
    const double gap = depth_gap(test_camera(), floor, X), pw = pixel_worth(test_camera(), floor, X);
    EXPECT_GT(gap, -0.5 * pw) << "bottom vertex penetrates: gap " << gap << " m, pixel " << pw;
    EXPECT_LT(gap, 1.0 * pw) << "bottom vertex floats: gap " << gap << " m, pixel " << pw;
  }
  for (const Vector3d& c : s->contacts_camera_m) {
    EXPECT_LT(std::abs(floor.Distance(c)), 0.005);
  }
  for (const Vector3d& p : pts) EXPECT_FALSE(collider.point_collides(s->T_camera_object * p)) << "rest pose penetrates";
}

TEST_P(DropOnFloor, OnAPlaneTiltedTwentyDegreesTheBottomFaceEndsParallelWithThreeContacts) {
  const Vector3d fwd = R_camera_level(kPitch) * Vector3d::UnitZ();
  const Vector3d n = Eigen::AngleAxisd(deg(20), fwd) * up_camera(kPitch);
  const Plane tilted{n, n.dot(floor_centre())};
  const DepthCollider collider = make_collider(render(test_camera(), tilted));
  const auto pts = box_points();
  PlacementOptions o;
  o.mode = GetParam();
  PixelStepCheck check{pts};
  auto s = drop_on_depth(collider, pts, level_box_above(floor_centre(), 0.17), o, check.observer());
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->status, PlacementStatus::kRested) << s->message;
  EXPECT_EQ(s->contacts_camera_m.size(), 3u);
  EXPECT_GT(s->rotation_steps, 0);
  EXPECT_LE(check.worst_px, 1.0 + 1e-9);
  const Vector3d bottom_normal = s->T_camera_object.linear() * Vector3d(0, -1, 0);
  EXPECT_LT(angle_between_deg(bottom_normal, n), 1.0);
  for (const Vector3d& c : s->contacts_camera_m) EXPECT_LT(std::abs(tilted.Distance(c)), 0.005);
  for (const Vector3d& p : pts) EXPECT_FALSE(collider.point_collides(s->T_camera_object * p)) << "rest pose penetrates";
}

TEST_P(DropOnFloor, BoxAboveAHoleFallsThroughToTheSurfaceBelow) {
  const Pinhole cam = test_camera();
  const Plane upper = floor_plane(kPitch, kHeight), lower = floor_plane(kPitch, kHeight + 0.15);
  const auto pts = box_points();
  const Vector3d top_floor_point = cam.back_project(499.5, 200, upper.depth_at(cam, 499.5, 200));
  const Pose T0 = level_box_above(top_floor_point, 0.1);
  // The hole: the image region the box sweeps on its way down to the lower floor, plus margin.
  const double t_end = (0.1 + 0.15) / std::cos(kPitch) + 0.03;
  double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
  for (double t : {0.0, t_end}) {
    for (const Vector3d& p : pts) {
      Vector2d uv;
      cam.project(T0 * p + Vector3d(0, t, 0), &uv);
      u0 = std::min(u0, uv.x()), u1 = std::max(u1, uv.x()), v0 = std::min(v0, uv.y()), v1 = std::max(v1, uv.y());
    }
  }
  cv::Mat depth = render(cam, upper);
  const cv::Mat below = render(cam, lower);
  for (int v = std::max(0, int(v0) - 10); v <= std::min(cam.height_px - 1, int(v1) + 10); ++v) {
    for (int u = std::max(0, int(u0) - 10); u <= std::min(cam.width_px - 1, int(u1) + 10); ++u) {
      depth.at<float>(v, u) = below.at<float>(v, u);
    }
  }
  PlacementOptions o;
  o.mode = GetParam();
  auto s = drop_on_depth(make_collider(depth), pts, T0, o);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->status, PlacementStatus::kRested) << s->message;
  ASSERT_FALSE(s->contacts_camera_m.empty());
  for (const Vector3d& c : s->contacts_camera_m) {
    Vector2d uv;
    cam.project(c, &uv);
    EXPECT_LT(std::abs(lower.Distance(c)), 0.005) << "contact not on the lower surface: pixel " << uv.transpose()
        << " hole " << u0 << ".." << u1 << " x " << v0 << ".." << v1 << " " << s->message;
    EXPECT_LT(upper.Distance(c), -0.14) << "contact not below the upper surface";
  }
}

TEST_P(DropOnFloor, BoxOverUnknownDepthFallsOutOfTheImage) {
  const Pinhole cam = test_camera();
  cv::Mat depth = render(cam, floor_plane(kPitch, kHeight));
  depth.colRange(400, 1000).setTo(std::numeric_limits<float>::quiet_NaN());
  const Vector3d p = floor_centre() + Vector3d(0.3, 0, 0);  // over the unknown half
  PlacementOptions o;
  o.mode = GetParam();
  auto s = drop_on_depth(make_collider(depth), box_points(), level_box_above(p, 0.1), o);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->status, PlacementStatus::kLeftImage) << s->message;
  EXPECT_TRUE(s->contacts_camera_m.empty());
  o.max_steps = 50;
  auto short_budget = drop_on_depth(make_collider(depth), box_points(), level_box_above(p, 0.1), o);
  ASSERT_TRUE(short_budget);
  EXPECT_EQ(short_budget->status, PlacementStatus::kNoSupport) << short_budget->message;
  EXPECT_EQ(short_budget->steps(), 50);
}

TEST_P(DropOnFloor, BoxStartingBelowTheFloorIsReportedAndNotMoved) {
  PlacementOptions o;
  o.mode = GetParam();
  const Pose T0 = level_box_above(floor_centre(), -0.05);
  auto s = drop_on_depth(make_collider(render(test_camera(), floor_plane(kPitch, kHeight))), box_points(), T0, o);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->status, PlacementStatus::kStartedInCollision);
  EXPECT_TRUE(s->T_camera_object.isApprox(T0));
  EXPECT_EQ(s->steps(), 0);
  EXPECT_FALSE(s->contacts_camera_m.empty());
}

INSTANTIATE_TEST_SUITE_P(Modes, DropOnFloor, ::testing::Values(PlacementMode::kPaper, PlacementMode::kFast),
                         [](const auto& info) { return info.param == PlacementMode::kPaper ? "Paper" : "Fast"; });

TEST(FastMode, ReachesThePaperRestPoseWithFarFewerQueries) {
  const Vector3d fwd = R_camera_level(kPitch) * Vector3d::UnitZ();
  const auto all = *tested_points(make_box_mesh(kBoxSize, 10), TestedPoints::kAllVertices);  // 602
  for (double tilt_deg : {0.0, 20.0}) {
    for (bool world_gravity : {false, true}) {
      for (const auto* pts : {&box_points(), &all}) {
        SCOPED_TRACE("tilt " + std::to_string(tilt_deg) + (world_gravity ? " world gravity " : " screen gravity ") +
                     std::to_string(pts->size()) + " points");
        const Vector3d n = Eigen::AngleAxisd(deg(tilt_deg), fwd) * up_camera(kPitch);
        const DepthCollider collider = make_collider(render(test_camera(), Plane{n, n.dot(floor_centre())}));
        const Pose T0 = level_box_above(floor_centre(), 0.17);
        PlacementOptions paper, fast;
        if (world_gravity) {
          paper.gravity.frame = GravityFrame::kCamera;
          paper.gravity.direction = -up_camera(kPitch);
        }
        fast = paper;
        fast.mode = PlacementMode::kFast;
        auto a = drop_on_depth(collider, *pts, T0, paper);
        auto b = drop_on_depth(collider, *pts, T0, fast);
        ASSERT_TRUE(a && b);
        EXPECT_EQ(a->status, PlacementStatus::kRested) << a->message;
        EXPECT_EQ(a->status, b->status);
        Vector2d ua, ub;
        test_camera().project(a->T_camera_object.translation(), &ua);
        test_camera().project(b->T_camera_object.translation(), &ub);
        EXPECT_LE((ua - ub).norm(), 1.0);
        EXPECT_LE(rotation_difference_deg(a->T_camera_object, b->T_camera_object), 0.5);
        EXPECT_LT(b->queries() * 5, a->queries()) << "paper " << a->queries() << " fast " << b->queries();
      }
    }
  }
}

TEST(FastMode, NeverSkipsASurfaceOnePixelThin) {
  // A wall 5 m away with a one-pixel-thin wire 1 m away along image row 500: both modes must
  // stop on the wire, at the same step.
  const Pinhole cam = test_camera();
  cv::Mat depth(cam.height_px, cam.width_px, CV_32FC1, cv::Scalar(5.0f));
  depth.row(500).setTo(1.0f);
  const DepthCollider collider = make_collider(depth);
  const auto pts = box_points();
  Pose T0 = Pose::Identity();
  T0.translation() = cam.back_project(499.5, 250, 1.5);
  PlacementOptions paper, fast;
  fast.mode = PlacementMode::kFast;
  auto a = drop_on_depth(collider, pts, T0, paper);
  auto b = drop_on_depth(collider, pts, T0, fast);
  ASSERT_TRUE(a && b);
  for (const PlacementSummary* s : {&*a, &*b}) {
    EXPECT_EQ(s->status, PlacementStatus::kRested) << s->message;
    ASSERT_FALSE(s->contacts_camera_m.empty());
    for (const Vector3d& c : s->contacts_camera_m) {
      Vector2d uv;
      cam.project(c, &uv);
      EXPECT_NEAR(uv.y(), 499.5, 1.0) << "contact not on the wire";
    }
  }
  EXPECT_EQ(a->translation_steps, b->translation_steps);
  EXPECT_TRUE(a->T_camera_object.isApprox(b->T_camera_object, 1e-12));
  EXPECT_LT(b->queries() * 10, a->queries());
}

TEST(Gravity, WorldDownOnATiltedPlaneAlsoSettlesFlat) {
  const Vector3d fwd = R_camera_level(kPitch) * Vector3d::UnitZ();
  const Vector3d n = Eigen::AngleAxisd(deg(20), fwd) * up_camera(kPitch);
  const DepthCollider collider = make_collider(render(test_camera(), Plane{n, n.dot(floor_centre())}));
  const auto pts = box_points();
  PlacementOptions o;
  o.gravity.frame = GravityFrame::kCamera;
  o.gravity.direction = -up_camera(kPitch);
  PixelStepCheck check{pts};
  auto s = drop_on_depth(collider, pts, level_box_above(floor_centre(), 0.17), o, check.observer());
  ASSERT_TRUE(s);
  EXPECT_EQ(s->status, PlacementStatus::kRested) << s->message;
  EXPECT_LE(check.worst_px, 1.0 + 1e-9);
  EXPECT_LT(angle_between_deg(s->T_camera_object.linear() * Vector3d(0, -1, 0), n), 1.0);
}

TEST(Support, ATallBoxOnASlopeStandsInPaperModeAndTopplesWhenSupportIsChecked) {
  // A 0.1 x 0.5 x 0.1 m box on a 20 degree slope under world gravity: flush with the slope its
  // centroid overhangs the downhill edge (0.25 tan 20 = 0.09 m > 0.05 m).
  const Vector3d fwd = R_camera_level(kPitch) * Vector3d::UnitZ();
  const Vector3d n = Eigen::AngleAxisd(deg(20), fwd) * up_camera(kPitch);
  const DepthCollider collider = make_collider(render(test_camera(), Plane{n, n.dot(floor_centre())}));
  const auto pts = *tested_points(make_box_mesh(Vector3d(0.1, 0.5, 0.1)), TestedPoints::kBoundingBox);
  Pose T0 = Pose::Identity();
  T0.linear() = R_camera_level(kPitch);
  T0.translation() = floor_centre() + up_camera(kPitch) * (0.25 + 0.1);
  PlacementOptions o;
  o.gravity.frame = GravityFrame::kCamera;
  o.gravity.direction = -up_camera(kPitch);
  auto standing = drop_on_depth(collider, pts, T0, o);
  o.check_support = true;
  PixelStepCheck check{pts};
  auto toppled = drop_on_depth(collider, pts, T0, o, check.observer());
  ASSERT_TRUE(standing && toppled);
  EXPECT_EQ(standing->status, PlacementStatus::kRested) << standing->message;
  EXPECT_EQ(toppled->status, PlacementStatus::kRested) << toppled->message;
  const Vector3d long_axis_standing = standing->T_camera_object.linear() * Vector3d::UnitY();
  const Vector3d long_axis_toppled = toppled->T_camera_object.linear() * Vector3d::UnitY();
  EXPECT_LT(angle_between_deg(-long_axis_standing, n), 1.0) << "paper: stands flush on the slope";
  EXPECT_NEAR(angle_between_deg(long_axis_toppled, n), 90.0, 2.0) << "checked: lies on its side";
  EXPECT_LE(check.worst_px, 1.0 + 1e-9);
  for (const Vector3d& p : pts) EXPECT_FALSE(collider.point_collides(toppled->T_camera_object * p));
}

TEST(Move, ARequestedTranslationIntoTheFloorStopsAtTheFirstContact) {
  const Plane floor = floor_plane(kPitch, kHeight);
  const DepthCollider collider = make_collider(render(test_camera(), floor));
  const auto pts = box_points();
  const Pose T0 = level_box_above(floor_centre(), 0.1);
  PixelStepCheck check{pts};
  auto s = move_on_depth(collider, pts, T0, -0.5 * up_camera(kPitch), Eigen::Quaterniond::Identity(), {},
                         check.observer());
  ASSERT_TRUE(s);
  EXPECT_EQ(s->status, PlacementStatus::kStoppedAtContact);
  EXPECT_LE(check.worst_px, 1.0 + 1e-9);
  const double lowered = (s->T_camera_object.translation() - T0.translation()).dot(-up_camera(kPitch));
  EXPECT_NEAR(lowered, 0.1, 0.01);
  for (const Vector3d& c : s->contacts_camera_m) EXPECT_LT(std::abs(floor.Distance(c)), 0.01);
}

TEST(Move, ARotationThatWouldPenetrateStopsAtContactAndAFreeMoveCompletes) {
  const DepthCollider collider = make_collider(render(test_camera(), floor_plane(kPitch, kHeight)));
  const auto pts = box_points();
  const Pose T0 = level_box_above(floor_centre(), 0.02);
  const Eigen::Quaterniond tilt(Eigen::AngleAxisd(deg(40), R_camera_level(kPitch) * Vector3d::UnitZ()));
  auto s = move_on_depth(collider, pts, T0, Vector3d::Zero(), tilt);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->status, PlacementStatus::kStoppedAtContact);
  const double turned = rotation_difference_deg(T0, s->T_camera_object);
  EXPECT_GT(turned, 1.0);
  EXPECT_LT(turned, 40.0);
  auto free = move_on_depth(collider, pts, T0, Vector3d(0.05, 0, 0), Eigen::Quaterniond::Identity());
  ASSERT_TRUE(free);
  EXPECT_EQ(free->status, PlacementStatus::kMoveCompleted);
  EXPECT_TRUE(free->T_camera_object.translation().isApprox(T0.translation() + Vector3d(0.05, 0, 0), 1e-9));
}

TEST(Options, InvalidOptionsAreRejectedWithAReason) {
  const DepthCollider collider = make_collider(render(test_camera(), floor_plane(kPitch, kHeight)));
  PlacementOptions o;
  o.max_steps = 0;
  auto s = drop_on_depth(collider, box_points(), level_box_above(floor_centre(), 0.1), o);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("max_steps"), std::string::npos);
  EXPECT_FALSE(drop_on_depth(collider, {}, Pose::Identity()));
}

}  // namespace
}  // namespace argraph::placement

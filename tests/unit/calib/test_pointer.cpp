#include <argraph/calib/pointer.h>

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "synthetic_points.h"

namespace argraph::calib {
namespace {

using testing::make_pose;

// Poses of a pointer rotated about its tip resting on `pivot`, with tracker noise.
std::vector<scene::Pose> pivot_poses(const Eigen::Vector3d& tip, const Eigen::Vector3d& pivot, int n, double noise_m,
                                     double max_angle_rad, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ang(-max_angle_rad, max_angle_rad);
  std::normal_distribution<double> noise(0, noise_m > 0 ? noise_m : 1);
  std::vector<scene::Pose> poses;
  for (int i = 0; i < n; ++i) {
    scene::Pose T = make_pose(ang(rng), ang(rng), 3 * ang(rng), 0, 0, 0);
    T.translation() = pivot - T.linear() * tip;
    if (noise_m > 0) T.translation() += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    poses.push_back(T);
  }
  return poses;
}

const Eigen::Vector3d kTip(0.01, -0.02, 0.15), kPivot(0.3, 0.1, -0.05);

TEST(Pivot, RecoversTipAndPivotFromNoiselessPoses) {
  auto r = calibrate_pivot(pivot_poses(kTip, kPivot, 12, 0, 0.5, 1));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT((r->p_pointer_tip_m - kTip).norm(), 1e-9);
  EXPECT_LT((r->p_world_pivot_m - kPivot).norm(), 1e-9);
  EXPECT_LT(r->rms_m, 1e-9);
  EXPECT_TRUE(r->meets_quality);
  EXPECT_EQ(r->residuals_m.size(), 12u);
}

TEST(Pivot, HalfMillimetreTrackerNoiseGivesMillimetreTip) {
  PivotOptions linear_only;
  linear_only.refine_nonlinear = false;
  auto a = calibrate_pivot(pivot_poses(kTip, kPivot, 30, 0.0005, 0.5, 2), linear_only);
  auto b = calibrate_pivot(pivot_poses(kTip, kPivot, 30, 0.0005, 0.5, 2));
  ASSERT_TRUE(a && b);
  EXPECT_LT((a->p_pointer_tip_m - kTip).norm(), 0.001);
  EXPECT_LT((b->p_pointer_tip_m - kTip).norm(), 0.001);
  EXPECT_NEAR(b->rms_m, 0.0005 * std::sqrt(3.0), 0.0005);
}

TEST(Pivot, FewerThanTenPosesIsAnError) {
  auto r = calibrate_pivot(pivot_poses(kTip, kPivot, 9, 0, 0.5, 3));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooFewViews);
}

TEST(Pivot, APointerThatDoesNotRotateIsDegenerate) {
  auto r = calibrate_pivot(pivot_poses(kTip, kPivot, 12, 0.0001, 0.01, 4));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kDegenerate);
}

TEST(Pivot, NonFinitePoseIsAnError) {
  auto poses = pivot_poses(kTip, kPivot, 12, 0, 0.5, 5);
  poses[4].translation().y() = std::nan("");
  auto r = calibrate_pivot(poses);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
  EXPECT_NE(r.error().message.find("pose 4"), std::string::npos);
}

std::vector<Eigen::Vector3d> landmarks() {
  return {{0, 0, 0}, {0.2, 0, 0}, {0, 0.15, 0}, {0.05, 0.05, 0.1}, {0.2, 0.15, 0.05}};
}

TEST(PointRegistration, ArunAndUmeyamaRecoverTheObjectPose) {
  const scene::Pose T = make_pose(0.3, -0.2, 1.1, 0.4, -0.1, 0.8);
  std::vector<Eigen::Vector3d> world;
  for (const auto& p : landmarks()) world.push_back(T * p);
  for (auto method : {PointRegistrationMethod::kArun, PointRegistrationMethod::kUmeyama}) {
    PointRegistrationOptions o;
    o.method = method;
    auto r = register_points(landmarks(), world, o);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_LT(rotation_error_deg(r->T_world_object, T), 1e-6);
    EXPECT_LT(translation_error_m(r->T_world_object, T), 1e-9);
    EXPECT_LT(r->rms_m, 1e-9);
    EXPECT_EQ(r->residuals_m.size(), 5u);
  }
}

TEST(PointRegistration, NoisyTouchesGiveRms) {
  const scene::Pose T = make_pose(0.1, 0.2, -0.4, 0.0, 0.3, 0.2);
  std::mt19937 rng(6);
  std::normal_distribution<double> n(0, 0.001);
  std::vector<Eigen::Vector3d> world;
  for (const auto& p : landmarks()) world.push_back(T * p + Eigen::Vector3d(n(rng), n(rng), n(rng)));
  auto r = register_points(landmarks(), world);
  ASSERT_TRUE(r);
  EXPECT_GT(r->rms_m, 0.0001);
  EXPECT_LT(r->rms_m, 0.003);
  EXPECT_LT(rotation_error_deg(r->T_world_object, T), 1.5);
}

TEST(PointRegistration, FewerThanFourLandmarksIsAnError) {
  auto pts = landmarks();
  pts.resize(3);
  auto r = register_points(pts, pts);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kTooFewPoints);
}

TEST(PointRegistration, CollinearLandmarksAreDegenerate) {
  std::vector<Eigen::Vector3d> pts = {{0, 0, 0}, {0.1, 0.1, 0}, {0.2, 0.2, 0}, {0.3, 0.3, 0}};
  auto r = register_points(pts, pts);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kDegenerate);
  EXPECT_NE(r.error().message.find("collinear"), std::string::npos);
}

TEST(PointRegistration, MismatchedCountsAreAnError) {
  auto w = landmarks();
  w.pop_back();
  auto r = register_points(landmarks(), w);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Error::kInvalidInput);
}

}  // namespace
}  // namespace argraph::calib

#include <argraph/calib/point_files.h>

#include <filesystem>
#include <fstream>

namespace argraph::calib {
namespace {

TEST(PoseStream, ReadsATrackerRecording) {
  const auto path = std::filesystem::temp_directory_path() / "argraph_pose_stream.csv";
  {
    std::ofstream f(path);
    f << "stamp_ns,child_frame,x,y,z,qx,qy,qz,qw\n# magnetic tracker\n100,pointer,0.1,0.2,0.3,0,0,0,1\n"
         "200, pointer , 0.1,0.2,0.4, 0,0,0.7071068,0.7071068\n";
  }
  auto s = read_pose_stream(path.string());
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_EQ(s->size(), 2u);
  EXPECT_EQ((*s)[1].stamp_ns, 200);
  EXPECT_EQ((*s)[1].child_frame, "pointer");
  EXPECT_NEAR((*s)[1].T_world_child.translation().z(), 0.4, 1e-12);
  EXPECT_NEAR((*s)[1].T_world_child.linear()(1, 0), 1.0, 1e-6);
  {
    std::ofstream f(path);
    f << "100,pointer,0.1,0.2,0.3,0,0,0,1\n50,pointer,0.1,0.2,0.3,0,0,0,1\n";
  }
  auto back = read_pose_stream(path.string());
  ASSERT_FALSE(back);
  EXPECT_NE(back.error().message.find(":2:"), std::string::npos) << back.error().message;
  {
    std::ofstream f(path);
    f << "100,pointer,0.1,nan,0.3,0,0,0,1\n";
  }
  EXPECT_FALSE(read_pose_stream(path.string()));
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace argraph::calib

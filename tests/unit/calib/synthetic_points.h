#pragma once
// Synthetic landmark sets with ground truth for registration tests.

#include <random>
#include <vector>

#include <Eigen/Geometry>

#include <argraph/calib/registration.h>

namespace argraph::calib::testing {

inline scene::CameraModel distorted_camera() {
  auto c = scene::CameraModel::pinhole(640, 480, 600, 605, 322, 241);
  c.D = {-0.21, 0.06, 0.0008, -0.0005, 0.0};
  return c;
}

inline scene::Pose make_pose(double rx, double ry, double rz, double tx, double ty, double tz) {
  scene::Pose T = scene::Pose::Identity();
  T.linear() = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(tx, ty, tz);
  return T;
}

/// T_world_camera of a camera at `eye` looking at `target`, image "up" towards world +y, rolled
/// by roll_rad about its optical axis.
inline scene::Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, double roll_rad) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, -1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  scene::Pose T = scene::Pose::Identity();
  T.linear() << x, y, z;
  T.linear() = T.linear() * Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = eye;
  return T;
}

struct LandmarkSet {
  std::vector<Eigen::Vector3d> points_object_m;
  std::vector<Eigen::Vector2d> pixels_px;
  std::vector<bool> is_outlier;
};

/// n points in a 0.4 m box around the object origin, seen from T_camera_object, with Gaussian
/// pixel noise and a fraction of outliers (uniform pixels in the image).
inline LandmarkSet make_landmarks(int n, const scene::Pose& T_camera_object, const scene::CameraModel& cam,
                                  double noise_px, double outlier_fraction, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> box(-0.2, 0.2), uu(0, cam.width_px - 1), vv(0, cam.height_px - 1);
  std::normal_distribution<double> noise(0, noise_px > 0 ? noise_px : 1.0);
  LandmarkSet s;
  const int n_out = static_cast<int>(outlier_fraction * n + 0.5);
  while (static_cast<int>(s.points_object_m.size()) < n) {
    Eigen::Vector3d p(box(rng), box(rng), box(rng));
    Eigen::Vector2d px = project_px(cam, T_camera_object * p);
    if (!(px.x() >= 0 && px.x() < cam.width_px && px.y() >= 0 && px.y() < cam.height_px)) continue;
    if (noise_px > 0) px += Eigen::Vector2d(noise(rng), noise(rng));
    const bool out = static_cast<int>(s.points_object_m.size()) < n_out;
    if (out) {
      Eigen::Vector2d q;
      do q = Eigen::Vector2d(uu(rng), vv(rng));
      while ((q - px).norm() < 20);
      px = q;
    }
    s.points_object_m.push_back(p);
    s.pixels_px.push_back(px);
    s.is_outlier.push_back(out);
  }
  return s;
}

}  // namespace argraph::calib::testing

#pragma once
// Analytic scenes for the placement tests: a camera looking forward and down at planes.

#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <argraph/placement/depth_collider.h>
#include <argraph/scene/pose.h>

namespace argraph::placement::testing {

constexpr double kPi = 3.14159265358979323846;
inline double deg(double d) { return d * kPi / 180.0; }

/// 1000 x 800 pixels, f = 1000 px.
inline Pinhole test_camera() {
  Pinhole c;
  c.fx = c.fy = 1000;
  c.cx = 499.5;
  c.cy = 399.5;
  c.width_px = 1000;
  c.height_px = 800;
  return c;
}

/// A plane {X : n . X = d} in the camera frame (n unit, pointing towards the camera side).
struct Plane {
  Eigen::Vector3d n;
  double d;
  /// Depth (z) where the ray of pixel (u, v) meets the plane; NaN when it does not (in front).
  double depth_at(const Pinhole& c, double u, double v) const {
    const Eigen::Vector3d r((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1);
    const double den = n.dot(r);
    if (std::abs(den) < 1e-12) return std::numeric_limits<double>::quiet_NaN();
    const double z = d / den;
    return z > 0 ? z : std::numeric_limits<double>::quiet_NaN();
  }
  /// Signed distance of a point to the plane (positive on the camera side).
  double Distance(const Eigen::Vector3d& p) const { return n.dot(p) - d; }
};

/// The camera is pitched down by pitch_rad, height_m above a horizontal floor. Up (world) in
/// the camera frame.
inline Eigen::Vector3d up_camera(double pitch_rad) {
  return Eigen::Vector3d(0, -std::cos(pitch_rad), -std::sin(pitch_rad));
}
/// The floor: up . X = -height.
inline Plane floor_plane(double pitch_rad, double height_m) { return {up_camera(pitch_rad), -height_m}; }

/// Renders a plane into a depth map (NaN where the plane is not seen).
inline cv::Mat render(const Pinhole& c, const Plane& p) {
  cv::Mat depth(c.height_px, c.width_px, CV_32FC1);
  for (int v = 0; v < c.height_px; ++v) {
    for (int u = 0; u < c.width_px; ++u) depth.at<float>(v, u) = static_cast<float>(p.depth_at(c, u, v));
  }
  return depth;
}

/// The rotation of an object whose axes are world-aligned: object y = world down, object z =
/// world forward (horizontal), object x = camera x.
inline Eigen::Matrix3d R_camera_level(double pitch_rad) {
  return Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitX()).toRotationMatrix();
}

/// One pixel's worth of depth of plane p at the pixel of X, along the image direction dir.
inline double pixel_worth(const Pinhole& c, const Plane& p, const Eigen::Vector3d& X,
                          const Eigen::Vector2d& dir = Eigen::Vector2d(0, 1)) {
  Eigen::Vector2d uv;
  c.project(X, &uv);
  return std::abs(p.depth_at(c, uv.x() + dir.x(), uv.y() + dir.y()) - p.depth_at(c, uv.x(), uv.y()));
}

/// Depth gap (plane depth along X's ray minus X's z): > 0 in front of the plane.
inline double depth_gap(const Pinhole& c, const Plane& p, const Eigen::Vector3d& X) {
  Eigen::Vector2d uv;
  c.project(X, &uv);
  return p.depth_at(c, uv.x(), uv.y()) - X.z();
}

}  // namespace argraph::placement::testing

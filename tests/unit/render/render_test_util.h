#pragma once
// Helpers of the render tests: analytic ray casting and pixel comparisons with a boundary band.

#include <cmath>
#include <optional>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <argraph/render/occlusion_renderer.h>
#include <argraph/scene/camera_model.h>

namespace argraph::render::testing {

/// Ray through the centre of pixel (u, v), camera frame, with dir.z = 1 (t = depth z).
inline Eigen::Vector3d pixel_ray(const scene::CameraModel& cam, int u, int v) {
  return {(u - cam.cx()) / cam.fx(), (v - cam.cy()) / cam.fy(), 1.0};
}

/// Depth z of the first hit of the ray (origin 0, direction dir with dir.z = 1) on an
/// axis-aligned box of `size` posed by T_camera_box; empty when it misses.
inline std::optional<double> ray_box_depth(const Eigen::Vector3d& dir, const Eigen::Isometry3d& T_camera_box,
                                           const Eigen::Vector3d& size) {
  const Eigen::Isometry3d T_box_camera = T_camera_box.inverse();
  const Eigen::Vector3d o = T_box_camera.translation();
  const Eigen::Vector3d d = T_box_camera.linear() * dir;
  double t0 = 0, t1 = 1e30;
  for (int i = 0; i < 3; ++i) {
    const double h = size[i] / 2;
    if (std::abs(d[i]) < 1e-15) {
      if (o[i] < -h || o[i] > h) return std::nullopt;
      continue;
    }
    double a = (-h - o[i]) / d[i], b = (h - o[i]) / d[i];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return std::nullopt;
  }
  return t0;  // dir.z = 1: t is the depth
}

/// Pixels whose 3x3 neighbourhood in `expected` (CV_8UC1) is not uniform: the 1 px band
/// along every boundary, where rasterisation may go either way.
inline cv::Mat boundary_band(const cv::Mat& expected) {
  cv::Mat band(expected.size(), CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < expected.rows; ++v)
    for (int u = 0; u < expected.cols; ++u) {
      const uchar c = expected.at<uchar>(v, u);
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int vv = v + dv, uu = u + du;
          if (vv < 0 || uu < 0 || vv >= expected.rows || uu >= expected.cols) continue;
          if (expected.at<uchar>(vv, uu) != c) band.at<uchar>(v, u) = 255;
        }
    }
  return band;
}

/// Number of pixels outside `band` where masks a and b (CV_8UC1) differ.
inline int mismatches_outside(const cv::Mat& a, const cv::Mat& b, const cv::Mat& band) {
  int n = 0;
  for (int v = 0; v < a.rows; ++v)
    for (int u = 0; u < a.cols; ++u)
      if (!band.at<uchar>(v, u) && (a.at<uchar>(v, u) != 0) != (b.at<uchar>(v, u) != 0)) ++n;
  return n;
}

inline Eigen::Isometry3d pose(double x, double y, double z, double rx_rad = 0, double ry_rad = 0,
                              double rz_rad = 0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(rz_rad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(ry_rad, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rx_rad, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

}  // namespace argraph::render::testing

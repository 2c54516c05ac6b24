#pragma once
// Angles between two poses' parts, for the tests that compare a rig's estimate with a
// reference: the rotation a * b^T and the angle between two directions (baselines).
#include <algorithm>
#include <array>
#include <cmath>

#include <opencv2/core.hpp>

namespace argraph::test_support {

/// Angle of the rotation a * b^T, degrees.
inline double rotation_diff_deg(const cv::Matx33d& a, const cv::Matx33d& b) {
  const cv::Matx33d d = a * b.t();
  return std::acos(std::clamp((cv::trace(d) - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / CV_PI;
}
/// The same for row-major 3x3 arrays (scene::StereoModel::R_right_left).
inline double rotation_diff_deg(const std::array<double, 9>& a, const std::array<double, 9>& b) {
  return rotation_diff_deg(cv::Matx33d(a.data()), cv::Matx33d(b.data()));
}
/// Angle between two directions, degrees.
inline double direction_diff_deg(const cv::Vec3d& a, const cv::Vec3d& b) {
  return std::acos(std::clamp(a.dot(b) / (cv::norm(a) * cv::norm(b)), -1.0, 1.0)) * 180.0 / CV_PI;
}
/// The same for scene::StereoModel::t_right_left_m.
inline double direction_diff_deg(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return direction_diff_deg(cv::Vec3d(a.data()), cv::Vec3d(b.data()));
}

}  // namespace argraph::test_support

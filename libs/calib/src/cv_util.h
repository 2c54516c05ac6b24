#pragma once
// Internal helpers: conversions between Eigen, scene and OpenCV types; dictionary names.

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>

#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::calib::detail {

inline cv::Mat camera_matrix(const scene::CameraModel& c) {
  cv::Mat K(3, 3, CV_64F);
  for (int i = 0; i < 9; ++i) K.at<double>(i / 3, i % 3) = c.K[i];
  return K;
}

inline cv::Mat dist_coeffs(const scene::CameraModel& c) {
  cv::Mat D(1, static_cast<int>(c.D.size()), CV_64F);
  for (size_t i = 0; i < c.D.size(); ++i) D.at<double>(0, static_cast<int>(i)) = c.D[i];
  return D;
}

inline scene::Pose pose_from_rvec_tvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r64, t64;
  rvec.convertTo(r64, CV_64F);
  tvec.convertTo(t64, CV_64F);
  Eigen::Vector3d r(r64.at<double>(0), r64.at<double>(1), r64.at<double>(2));
  Eigen::Vector3d t(t64.at<double>(0), t64.at<double>(1), t64.at<double>(2));
  scene::Pose T = scene::Pose::Identity();
  const double angle = r.norm();
  if (angle > 0) T.linear() = Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
  T.translation() = t;
  return T;
}

inline bool finite(const Eigen::Vector2d& v) { return std::isfinite(v.x()) && std::isfinite(v.y()); }
inline bool finite(const Eigen::Vector3d& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

/// OpenCV predefined dictionary by name ("DICT_6X6_250"); false when unknown.
bool dictionary_by_name(const std::string& name, int* id);

/// Standard deviations of the point cloud along its principal axes, largest first (metres).
inline Eigen::Vector3d spread(const std::vector<Eigen::Vector3d>& pts) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) C += (p - mean) * (p - mean).transpose();
  C /= static_cast<double>(pts.size());
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(C);
  return svd.singularValues().cwiseSqrt();
}

}  // namespace argraph::calib::detail

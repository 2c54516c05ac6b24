#pragma once
// Synthetic views of marker scenes with ground truth, for tests and benchmarks: every object
// of a MarkerScene is drawn as a planar texture (cv::aruco markers, ChArUco and chessboard
// squares) and warped into a pinhole camera at a known T_camera_world, supersampled for
// anti-aliasing, with optional Gaussian image noise. Distortion is not rendered (use a pinhole camera).
//
// Thread-safety: free functions; deterministic for a given seed.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include <opencv2/core.hpp>

#include <argraph/calib/errors.h>
#include <argraph/calib/markers.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::calib {

struct SyntheticViewOptions {
  /// Supersampling factor per axis (anti-aliased edges, sub-pixel-exact corners).
  int supersample = 4;
  /// Texture resolution of the objects, pixels per metre.
  double texture_px_per_m = 8000;
  /// Gray levels: background, white, black.
  int background = 128, white = 230, black = 25;
  /// Standard deviation of additive Gaussian noise, gray levels.
  double noise_sigma = 0.0;
  std::uint64_t seed = 1;
};

/// Renders an 8-bit gray image of camera.width_px x camera.height_px. kInvalidInput when the
/// camera or scene is invalid.
CalibResult<cv::Mat> render_marker_scene(const MarkerScene& scene, const scene::CameraModel& camera,
                                         const scene::Pose& T_camera_world,
                                         const SyntheticViewOptions& options = {});

/// Landmarks with ground truth for registration tests and benchmarks: `count` model points
/// uniform in a cube of side box_m around the object origin whose projections through
/// T_camera_object fall inside the image, their pixels with Gaussian noise (noise_px sigma,
/// per axis), and the first round(outlier_fraction * count) of them replaced by outliers
/// (uniform pixels at least 20 px from the true one).
struct SyntheticLandmarks {
  std::vector<Eigen::Vector3d> points_object_m;
  std::vector<Eigen::Vector2d> pixels_px;
  std::vector<bool> is_outlier;
};
SyntheticLandmarks make_synthetic_landmarks(int count, const scene::Pose& T_camera_object,
                                            const scene::CameraModel& camera, double noise_px,
                                            double outlier_fraction, std::uint64_t seed,
                                            double box_m = 0.4);

}  // namespace argraph::calib

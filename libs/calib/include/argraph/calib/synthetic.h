#pragma once
// Synthetic views of marker scenes with ground truth, for tests and benchmarks: every object
// of a MarkerScene is drawn as a planar texture (cv::aruco markers, ChArUco squares) and
// warped into a pinhole camera at a known T_camera_world, supersampled for anti-aliasing,
// with optional Gaussian image noise. Distortion is not rendered (use a pinhole camera).
//
// Thread-safety: free functions; deterministic for a given seed.

#include <cstdint>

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

}  // namespace argraph::calib

#pragma once
// Rectification of a calibrated stereo pair with precomputed maps (cv::stereoRectify, or the
// cameras' own R and P when they carry them, + cv::initUndistortRectifyMap, computed once in
// create() and reused for every frame).
//
// Input frames are the raw (distorted) left and right images at the calibrated size. Output
// is a row-aligned pair in the rectified left frame; geometry() gives its focal length,
// principal point and baseline for depth. Thread-safety: rectify() is const and may run
// from several threads at once; create() builds an independent object.

#include <string>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/scene/camera_model.h>
#include <argraph/stereo/depth.h>
#include <argraph/stereo/stereo_error.h>

namespace argraph::stereo {

struct RectifierOptions {
  // Free scaling of stereoRectify: 0 keeps only valid pixels (no black borders, which would
  // match as spurious texture-less regions); 1 keeps every source pixel.
  double alpha = 0.0;
  // Remap interpolation. Bilinear is the live pipeline's trade-off: cubic costs ~3x (7.7
  // against 2.4 ms per 640x480 pair) for no SGBM gain on calibrated rigs, but on a
  // self-calibrated rig, whose right image is resampled at fractional positions, census
  // gains from it (census words flip with blur: bench_selfcal's Motorcycle sweep 0/8 -> 8/8
  // within 10 %). Lanczos (8x8, ~10x bilinear) blurs least, and gained nothing over cubic on
  // that sweep (bench/stereo/README.md). At whole-pixel positions (an identity map) all three
  // copy the pixels exactly.
  enum class Interpolation { kLinear, kCubic, kLanczos4 };
  Interpolation interpolation = Interpolation::kLinear;
  // Pixels of a rectified image that its raw camera does not see: black (false) or the
  // nearest seen pixel repeated (true). Black edges look like texture to the matchers (the
  // census words beside them flip): with left_reference_rectification, whose right image
  // has such edges, replicating them cut bench_selfcal's census bad-2.0 on perturbed teddy
  // from 8.60 to 4.33 % (calibrated 2.97 %). alpha = 0 leaves no unseen pixels.
  bool replicate_border = false;
  bool IsValid(std::string* error) const;
};

/// "linear", "cubic", "lanczos" (the names the CLIs and node parameters take).
const char* to_string(RectifierOptions::Interpolation interpolation);
/// Parses to_string()'s names; false (and *interpolation untouched) for anything else.
bool parse_interpolation(const std::string& name, RectifierOptions::Interpolation* interpolation);

class Rectifier {
 public:
  /// Builds the maps for `model` (image size from model.left; both cameras must have it).
  /// When both cameras carry their rectification (R, and P with the right Tx non-zero: the
  /// calibrator's stereoRectify output, or a self-calibrated file's
  /// left_reference_rectification), the maps come from those, as create_from_cameras and
  /// the /camera/<side>/calibration path take them (options.alpha is then not used);
  /// otherwise cv::stereoRectify rectifies the pose (R_right_left, t_right_left_m).
  /// Fails with kMissingCalibration when K or the baseline are zero, kUnsupported for a
  /// vertical rig, kInvalidInput when the cameras' R and P do not belong to the pose (a
  /// stale rectification: the message says what differs), kInvalidOptions / kOpenCv
  /// otherwise.
  static Result<Rectifier, StereoError> create(const scene::StereoModel& model,
                                               const RectifierOptions& options = {});

  /// Builds the maps from two cameras that already carry their rectification, as ROS
  /// camera_info / foxglove.CameraCalibration do: each camera's R (rectifying rotation) and
  /// P (rectified projection; the right one with Tx = -fx' * baseline_m). Fails with
  /// kMissingCalibration when K, P or Tx are zero, kUnsupported for a vertical or swapped
  /// rig, kSizeMismatch when the two sizes differ.
  static Result<Rectifier, StereoError> create_from_cameras(const scene::CameraModel& left,
                                                            const scene::CameraModel& right,
                                                            const RectifierOptions& options = {});

  /// Rectifies one pair (any pixel type OpenCV's remap takes). Fails with kSizeMismatch
  /// when an image is not the calibrated size and kInvalidInput when one is empty.
  /// Outputs are newly allocated unless they already have the right size and type.
  Result<void, StereoError> rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat* left_rect,
                                    cv::Mat* right_rect) const;

  /// Geometry of the rectified pair (doffs_px = 0: zero-disparity rectification).
  const StereoGeometry& geometry() const { return geometry_; }
  /// The rectified left camera as a CameraModel (distortion-free, R and P filled in).
  const scene::CameraModel& rectified_left() const { return rectified_left_; }

 private:
  Rectifier() = default;
  StereoGeometry geometry_;
  scene::CameraModel rectified_left_;
  cv::Mat map_left_1_, map_left_2_, map_right_1_, map_right_2_;
  RectifierOptions::Interpolation interpolation_ = RectifierOptions::Interpolation::kLinear;
  bool replicate_border_ = false;
};

/// The geometry of an already rectified Middlebury pair (calib.txt).
Result<StereoGeometry, StereoError> geometry_from_middlebury(const scene::MiddleburyCalib& calib);

}  // namespace argraph::stereo

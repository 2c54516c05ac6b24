#pragma once
// Stereo calibration: each camera's intrinsics, then R, T between them (cv::stereoCalibrate),
// rectification (cv::stereoRectify) and the rectification maps (cv::initUndistortRectifyMap).
// Quality: the stereo RMS and, after rectification, the mean vertical disparity of matching
// board corners.
//
// Thread-safety: free functions without shared state.

#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/calib/board.h>
#include <argraph/calib/intrinsics.h>
#include <argraph/scene/camera_model.h>

namespace argraph::calib {

struct StereoOptions {
  /// Options of each camera's own calibration (run first). Its outlier_factor,
  /// outlier_floor_px and max_rejection_rounds also reject outlier pairs in the stereo fit:
  /// a pair whose RMS exceeds max(outlier_factor x the median pair RMS, outlier_floor_px),
  /// e.g. a left image paired with the wrong right image, is dropped and the fit repeated.
  IntrinsicsOptions intrinsics;
  /// Keep the per-camera intrinsics fixed in the stereo fit (CALIB_FIX_INTRINSIC); false
  /// refines them jointly starting from the per-camera results.
  bool fix_intrinsics = true;
  /// Rectification free scaling (stereoRectify alpha): 0 = only valid pixels, 1 = all
  /// source pixels, -1 = OpenCV's default.
  double rectify_alpha = 0.0;
  /// Quality thresholds: stereo RMS and mean |vertical disparity| after rectification, px.
  double max_rms_px = 1.0;
  double max_vertical_disparity_px = 0.5;
  bool IsValid(std::string* error) const;
};

/// How one input pair fared.
struct StereoPairReport {
  std::string left_source, right_source;
  int num_points = 0;     // corners seen in both views
  double rms_px = -1;     // sqrt((left RMS^2 + right RMS^2) / 2) in the last fit it took part in
  bool rejected = false;  // left out of the final fit
  std::string reason;     // why (an outlier RMS, a view rejected by its camera's calibration)
};

struct StereoSummary {
  std::vector<StereoPairReport> pairs;  // one per input pair, in input order
  int pairs_used = 0;
  int pairs_rejected = 0;
  double rms_px = -1;                      // cv::stereoCalibrate RMS
  double mean_vertical_disparity_px = -1;  // mean |y_left - y_right| of rectified corners
  double max_vertical_disparity_px = -1;
  bool meets_quality = false;
  std::string termination;
  IntrinsicsSummary left;
  IntrinsicsSummary right;
};

struct StereoResult {
  /// left/right with K, D, rectification R and projection P filled (ROS convention: right
  /// P has Tx = -fx * baseline); R_right_left, t_right_left_m.
  scene::StereoModel model;
  /// Rectification maps for cv::remap (CV_32FC1), left and right, image size of the input.
  cv::Mat map_left_x, map_left_y, map_right_x, map_right_y;
  /// Disparity-to-depth matrix (cv::reprojectImageTo3D), 4x4 CV_64F.
  cv::Mat Q;
  StereoSummary summary;
};

/// left[i] and right[i] are the same board seen at once. Corners are matched by id (for
/// ChArUco only ids seen in both are used). Outlier pairs are rejected (see StereoOptions)
/// and listed in summary.pairs with the reason. Errors: kInvalidInput (mismatched counts or
/// image sizes, bad options, NaN), kTooFewViews, kSolverFailed. A result that misses the
/// thresholds is returned with summary.meets_quality = false.
CalibResult<StereoResult> calibrate_stereo(const std::vector<BoardObservation>& left,
                                           const std::vector<BoardObservation>& right,
                                           const StereoOptions& options = {});

/// Detects the board in left_paths[i] and right_paths[i]; a pair is kept only when both
/// views show it (otherwise "left: reason" / "right: reason" goes to *failures). kInvalidInput
/// when the two lists differ in length.
CalibResult<std::pair<std::vector<BoardObservation>, std::vector<BoardObservation>>> detect_stereo_pairs(
    const std::vector<std::string>& left_paths, const std::vector<std::string>& right_paths,
    const BoardSpec& board, const BoardDetectionOptions& options, std::vector<std::string>* failures);

/// Writes result.model (scene::write_stereo_model) unless it missed its thresholds
/// (kQualityThreshold, nothing written).
CalibResult<void> save_stereo(const std::string& path, const StereoResult& result);

}  // namespace argraph::calib

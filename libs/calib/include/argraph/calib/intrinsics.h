#pragma once
// Intrinsic camera calibration (pinhole + k1 k2 p1 p2 k3, optionally the rational model) from
// board observations, with per-view RMS and rejection of outlier views (cv::calibrateCamera
// inside). The result is a scene::CameraModel, written with scene::write_camera_model; a
// calibration that misses its quality threshold is refused by save_intrinsics().
//
// Thread-safety: free functions without shared state.

#include <string>
#include <vector>

#include <argraph/calib/board.h>
#include <argraph/calib/errors.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::calib {

struct IntrinsicsOptions {
  /// Fewest usable views; below it the focal length and distortion are poorly constrained.
  int min_views = 5;
  /// Fit k4 k5 k6 as well (distortion_model "rational_polynomial"); wide-angle lenses.
  bool rational_model = false;
  /// A view is an outlier when its RMS exceeds outlier_factor x the median view RMS ...
  double outlier_factor = 3.0;
  /// ... and also exceeds this floor, pixels (so a set of good views rejects nothing).
  double outlier_floor_px = 1.0;
  /// Rounds of reject-and-recalibrate; 0 disables rejection.
  int max_rejection_rounds = 3;
  /// Quality threshold: overall RMS above this fails the calibration, pixels.
  double max_rms_px = 1.0;
  /// Camera name and optical frame written into the CameraModel.
  std::string camera_name = "camera";
  std::string frame_id = "camera_optical";
  bool IsValid(std::string* error) const;
};

/// How one view fared.
struct ViewReport {
  std::string source;
  int num_points = 0;
  double rms_px = 0;        // RMS reprojection error of this view with the final model
  bool rejected = false;    // true when the view was dropped as an outlier
  std::string reason;       // why it was rejected (empty otherwise)
  scene::Pose T_camera_board;  // board pose in this view (metres)
};

struct IntrinsicsSummary {
  std::vector<ViewReport> views;  // one per input view, in input order
  int used_views = 0;
  int rejected_views = 0;
  int rounds = 0;                 // calibrations run (1 + rejection rounds used)
  double rms_px = -1;             // overall RMS over the used views
  bool meets_quality = false;     // rms_px <= options.max_rms_px
  std::string termination;        // how and why the run ended, one line
};

struct IntrinsicsResult {
  scene::CameraModel camera;      // K, D, size, rms_px
  IntrinsicsSummary summary;
};

/// Calibrates from >= options.min_views observations, all of one image size. Errors:
/// kInvalidInput (bad options, NaN points, mismatched sizes or counts), kTooFewViews,
/// kSolverFailed (OpenCV failed). A result that misses max_rms_px is still returned, with
/// summary.meets_quality = false.
CalibResult<IntrinsicsResult> calibrate_intrinsics(const std::vector<BoardObservation>& views,
                                                   const IntrinsicsOptions& options = {});

/// Writes result.camera (scene::write_camera_model: our YAML, ROS camera_info YAML or OpenCV
/// FileStorage) unless the calibration missed its quality threshold: then kQualityThreshold
/// and nothing is written. kIo on write errors.
CalibResult<void> save_intrinsics(const std::string& path, const IntrinsicsResult& result,
                                  scene::CameraFileFormat format = scene::CameraFileFormat::kArgraph);

/// Projects board points of a view with a camera and pose: the RMS (pixels) of the
/// differences to the observed pixels. Used by tests and reports.
double reprojection_rms_px(const BoardObservation& view, const scene::CameraModel& camera,
                           const scene::Pose& T_camera_board);

}  // namespace argraph::calib

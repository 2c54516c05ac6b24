#pragma once
// Pointer calibration and registration with the pointer (Breen et al. 1996, section 3):
//  - pivot calibration: a tracked pointer rotated about its tip on one fixed point gives the
//    tip offset in the pointer frame and the pivot point in the world (linear least squares
//    on T_world_pointer_i * p_tip = p_pivot, then an optional Ceres refinement with a robust
//    loss);
//  - point registration: >= 4 landmarks touched with the pointer (world frame) versus the
//    same landmarks in the object frame give T_world_object (OpenGV Arun, or Umeyama).
//
// Units: metres. Thread-safety: free functions without shared state.

#include <string>
#include <vector>

#include <Eigen/Core>

#include <argraph/calib/errors.h>
#include <argraph/scene/pose.h>

namespace argraph::calib {

struct PivotOptions {
  /// Fewest poses; the tip is poorly constrained with less rotation diversity.
  int min_poses = 10;
  /// The poses' rotations must span at least this angle from their mean, degrees; below it
  /// the problem is degenerate (a pointer that did not rotate).
  double min_rotation_spread_deg = 10.0;
  /// Refine the linear solution with Ceres (Huber loss, scale below).
  bool refine_nonlinear = true;
  double loss_scale_m = 0.001;
  /// Quality threshold: the RMS distance of T_world_pointer_i * p_tip to p_pivot, metres.
  double max_rms_m = 0.005;
  bool IsValid(std::string* error) const;
};

struct PivotResult {
  Eigen::Vector3d p_pointer_tip_m = Eigen::Vector3d::Zero();  // tip in the pointer frame
  Eigen::Vector3d p_world_pivot_m = Eigen::Vector3d::Zero();  // pivot point in the world
  double rms_m = -1;
  std::vector<double> residuals_m;   // per pose |T_world_pointer_i * tip - pivot|
  double rotation_spread_deg = 0;    // largest rotation of a pose from the first one
  bool meets_quality = false;        // rms_m <= max_rms_m
  std::string termination;
};

/// Errors: kInvalidInput (bad options, non-finite poses), kTooFewViews (< min_poses),
/// kDegenerate (rotation spread below min_rotation_spread_deg), kSolverFailed.
CalibResult<PivotResult> calibrate_pivot(const std::vector<scene::Pose>& T_world_pointer,
                                         const PivotOptions& options = {});

enum class PointRegistrationMethod { kArun, kUmeyama };

struct PointRegistrationOptions {
  PointRegistrationMethod method = PointRegistrationMethod::kArun;
  /// The paper asks for at least four landmarks (three fix a pose, the fourth checks it).
  int min_points = 4;
  /// Points whose spread (second singular value of the centred cloud) is below this are
  /// collinear, metres.
  double min_spread_m = 1e-4;
  bool IsValid(std::string* error) const;
};

struct PointRegistration {
  scene::Pose T_world_object = scene::Pose::Identity();
  double rms_m = -1;
  std::vector<double> residuals_m;   // per point |T_world_object * object_i - world_i|
};

/// points_world_m[i] is where the pointer touched landmark points_object_m[i]. Errors:
/// kInvalidInput (mismatched counts, NaN), kTooFewPoints, kDegenerate (collinear or
/// coincident points).
CalibResult<PointRegistration> register_points(const std::vector<Eigen::Vector3d>& points_object_m,
                                               const std::vector<Eigen::Vector3d>& points_world_m,
                                               const PointRegistrationOptions& options = {});

}  // namespace argraph::calib

#pragma once
// Registration of a real object from image landmarks (Breen et al. 1996, section 3): model
// points (object frame, metres) and their pixels in a calibrated camera give T_camera_object.
// A minimal solver (OpenGV P3P Kneip or EPnP) inside RANSAC finds the inliers; a Ceres
// refinement with a robust loss, through the full distortion model, re-labels them with a
// noise-adapted threshold; a last plain least-squares fit over those inliers gives the final
// pose, per-point residuals and the pose covariance.
//
// Frames: T_camera_object maps object points into the camera optical frame (x right, y down,
// z forward). Pixels: (0,0) is the centre of the top-left pixel.
// Thread-safety: free functions without shared state; deterministic (fixed RANSAC seed).

#include <string>
#include <vector>

#include <Eigen/Core>

#include <argraph/calib/errors.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::calib {

enum class MinimalSolver {
  kP3pKneip,  // Kneip 2011 P3P (3 points + 1 to disambiguate): fewest samples, best for outliers
  kEpnp,      // EPnP on 6-point samples
};

struct RegistrationOptions {
  MinimalSolver solver = MinimalSolver::kP3pKneip;
  /// RANSAC inlier threshold on the reprojection error, pixels.
  double ransac_threshold_px = 2.0;
  /// RANSAC iteration cap and the confidence that ends it earlier.
  int ransac_max_iterations = 500;
  double ransac_probability = 0.999;
  /// false: skip RANSAC and fit all points with EPnP (clean data only; with fewer than 6
  /// points RANSAC-P3P runs anyway, as EPnP needs 6).
  bool use_ransac = true;
  /// Ceres refinement after RANSAC (false: the RANSAC pose, re-fitted on inliers by OpenGV).
  bool refine = true;
  /// Robust (Huber) loss scale, pixels; <= 0 means plain least squares. During re-labelling
  /// it grows to 1.345 x the estimated noise sigma when that is larger.
  double loss_scale_px = 1.0;
  int max_refine_iterations = 50;
  /// Finish with plain least squares over the final inliers (maximum likelihood for Gaussian
  /// pixel noise; the robust loss only serves to separate the outliers). The least-squares
  /// fit is re-labelled and repeated until its inlier set is stable (at most
  /// max_relabel_rounds + 1 fits), so the reported inliers, RMS and covariance are its own.
  bool final_least_squares = true;
  /// After refinement points are re-labelled: inliers are those with a residual below
  /// max(final_inlier_threshold_px, adaptive_inlier_sigmas x sigma), sigma a robust noise
  /// estimate from the median inlier residual; then refined again, up to max_relabel_rounds
  /// times. The adaptive part keeps the inliers of noisy data that a fixed RANSAC threshold
  /// cuts off: at 5 sigma a Gaussian inlier is dropped with probability exp(-12.5) ~ 4e-6,
  /// at 3 sigma with 1.1% -- and dropping the few large true residuals biases the fit.
  double final_inlier_threshold_px = 3.0;
  double adaptive_inlier_sigmas = 5.0;  // 0 = fixed threshold only
  int max_relabel_rounds = 10;
  /// Estimate the 6x6 pose covariance (ceres::Covariance).
  bool compute_covariance = true;
  /// Fewest inliers for a valid registration.
  int min_inliers = 4;
  bool IsValid(std::string* error) const;
};

struct RegistrationSummary {
  int num_points = 0;
  int num_inliers = 0;
  int ransac_iterations = 0;
  int refine_iterations = 0;
  double initial_rms_px = -1;  // inlier RMS before refinement
  double rms_px = -1;          // inlier RMS after refinement
  bool covariance_ok = false;
  /// Residual threshold of the final inlier labelling, pixels.
  double inlier_threshold_px = -1;
  /// true when the last fit was plain least squares over exactly the reported inliers.
  bool least_squares_inliers = false;
  std::string termination;     // how and why the run ended
};

struct Registration {
  scene::Pose T_camera_object = scene::Pose::Identity();
  /// Reprojection error of every input point, pixels (outliers included).
  std::vector<double> residuals_px;
  std::vector<bool> inliers;
  /// Covariance of [rotation (rad, angle-axis perturbation applied on the left of
  /// R_camera_object), translation t_camera_object (m)], residual variance estimated from the
  /// inlier residuals. Zero when not computed.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  RegistrationSummary summary;
};

/// Registers from >= 4 correspondences (points_object_m[i] seen at pixels_px[i]). Errors:
/// kInvalidInput (mismatched counts, NaN, invalid camera or options), kTooFewPoints (< 4),
/// kDegenerate (collinear / coincident model points, or inliers behind the camera),
/// kSolverFailed (no consensus with >= min_inliers).
CalibResult<Registration> register_landmarks(const std::vector<Eigen::Vector3d>& points_object_m,
                                             const std::vector<Eigen::Vector2d>& pixels_px,
                                             const scene::CameraModel& camera,
                                             const RegistrationOptions& options = {});

/// Refines a known pose guess (e.g. the previous frame's) over all points with the robust
/// loss; no RANSAC. Same errors as register_landmarks.
CalibResult<Registration> refine_registration(
    const std::vector<Eigen::Vector3d>& points_object_m,
    const std::vector<Eigen::Vector2d>& pixels_px, const scene::CameraModel& camera,
    const scene::Pose& T_camera_object_guess, const RegistrationOptions& options = {});

/// Projects a point of the camera frame to pixels with the camera's distortion model.
Eigen::Vector2d project_px(const scene::CameraModel& camera, const Eigen::Vector3d& p_camera_m);

/// Rotation angle (degrees) of T_a^-1 * T_b and the translation difference |t_a - t_b| (m).
double rotation_error_deg(const scene::Pose& a, const scene::Pose& b);
double translation_error_m(const scene::Pose& a, const scene::Pose& b);

}  // namespace argraph::calib

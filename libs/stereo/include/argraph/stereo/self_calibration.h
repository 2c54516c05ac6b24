#pragma once
// Self-calibrating stereo: the relative pose of two cameras with known intrinsics from the
// images alone (Weng, Huang, Ahuja 1989: motion and structure from two views).
//
// Steps: ORB keypoints + binary descriptors (OpenCV), FLANN LSH matching with Lowe's ratio
// test and a left-right cross check, OpenGV's five-point solver (Stewenius) in RANSAC on
// bearing vectors, Ceres refinement of R and the unit baseline direction on the inliers
// (angular epipolar residual, robust Cauchy loss), then a pure-rotation test. The scale
// (baseline length) is not observable from images: the caller gives it (a known baseline
// or a marker: see metric_scale.h), and self_calibrate() returns a StereoModel that Rectifier /
// StereoPipeline take as is.
//
// Frames: X_right = R_right_left * X_left + t_right_left (optical frames: x right, y down,
// z forward). Pixels: (0, 0) is the centre of the top-left pixel.
// Thread-safety: free functions without shared state; safe to call from several threads.
// Ceres and OpenGV stay inside src/.
#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/scene/camera_model.h>
#include <argraph/stereo/disparity.h>

namespace argraph::stereo {

enum class SelfCalibError {
  kInvalidOptions,  // an Options struct failed IsValid() (message names the field)
  kInvalidInput,    // empty image, bad intrinsics, mismatched correspondence lists
  kTooFewMatches,   // fewer matches / RANSAC inliers than the options ask for
  kDegenerate,      // no baseline: a pure rotation (or no parallax) explains the matches
  kSolverFailed,    // RANSAC found no model, or the refinement diverged
};
const char* to_string(SelfCalibError code);

struct FeatureOptions {
  // ORB keypoints per image: 4000 gives ~1000 good matches on a 640x480 indoor pair;
  // more costs linearly in detection and matching for little accuracy.
  int max_keypoints = 4000;
  // Lowe's ratio between the best and second-best Hamming distance: 0.8 is his value for
  // SIFT; binary descriptors spread less, and 0.8 still removes most false matches.
  double ratio = 0.8;
  // Keep a match only if it is also the best match from the right image (cross check):
  // removes many-to-one matches on repeated texture (chessboards) at ~2x matching cost.
  bool cross_check = true;
  // FLANN index for the Hamming search. kLinear: FLANN's exhaustive search, exact and
  // repeatable. kLsh: FLANN's LSH, approximate; Debian's libflann (1.9.2) shuffles the hash
  // bits with std::random_device, so its matches (and every pose from them) change from run
  // to run whatever the seed (measured on Motorcycle: 1436-1472 matches, yaw spread 0.6
  // mrad); flann::seed_random does not reach it.
  enum class Index { kLinear, kLsh };
  Index index = Index::kLinear;
  // LSH index: tables, key bits, multi-probe level. Measured on Motorcycle (4000 ORB):
  // 6/12/1 gave 1478 matches in ~120 ms; probe level 2 adds ~15% matches at 3-4x the
  // time, 12 tables ~10% at 2x. Fewer key bits = larger buckets = more recall, slower.
  int lsh_tables = 6;
  int lsh_key_bits = 12;
  int lsh_probe_level = 1;
  // Refine each match to sub-pixel accuracy with pyramidal Lucas-Kanade (the right point
  // is searched around its ORB position for the left point's patch). ORB keypoints from
  // coarse pyramid levels are off by ~1 px, and the yaw / forward-baseline coupling turns
  // that into a constant disparity offset after rectification; LK cut the Motorcycle
  // rotation error about 3x. Matches that LK loses or moves by more than
  // subpixel_max_shift_px are dropped. Caveat: LK's unwarped square patch is sheared on
  // slanted surfaces; on the (perfectly rectified) Motorcycle pair it leaves a 2-3 mrad yaw
  // bias (2-3 px of disparity), which the dense stage (DenseRefineOptions) removes.
  bool subpixel_refine = true;
  int subpixel_window_px = 15;
  double subpixel_max_shift_px = 2.0;
  // Seed for FLANN's std::rand-based helpers (flann::seed_random); see `index` for why the
  // LSH tables do not repeat anyway.
  unsigned int seed = 1;
  bool IsValid(std::string* error) const;
};

struct RelativePoseOptions {
  // RANSAC inlier threshold, pixels of the (undistorted) image at the mean focal length.
  // 1 px fits ORB keypoints at level 0; the threshold is converted to an angle.
  double ransac_threshold_px = 1.0;
  int ransac_max_iterations = 2000;
  // Fewer RANSAC inliers than this is kTooFewMatches: the five-point solver needs 5, and a
  // trustworthy pose needs many more.
  int min_inliers = 30;
  // Ceres refinement on the inliers (robust Cauchy loss of this scale, pixels).
  bool refine = true;
  double refine_loss_px = 1.0;
  // Pure-rotation test: when a rotation alone explains at least this fraction of the
  // essential-matrix inliers (within the RANSAC threshold), the pair has no usable
  // baseline and the call fails with kDegenerate.
  double max_rotation_only_fraction = 0.9;
  // Optional prior on where the right camera's optical centre lies, as a direction in the
  // left camera frame (e.g. {1, 0, 0} for cameras on a horizontal bar), with a standard
  // deviation in radians; 0 = no prior (the default). Why: with a narrow field of view the
  // yaw and the forward component of the baseline are nearly interchangeable (bas-relief
  // ambiguity); on Motorcycle a 1.6 mrad yaw error (1.6 px of disparity bias) is left
  // without it. Use it only when the rig's mounting tells the direction.
  std::array<double, 3> baseline_prior_left{1, 0, 0};
  double baseline_prior_sigma_rad = 0.0;
  bool IsValid(std::string* error) const;
};

// Dense refinement after the feature-based pose: the pair is rectified with the current
// estimate (left_reference_rectification), SGBM gives a disparity map of the rectified
// pair, and blocks on a grid of the raw left image are aligned by Lucas-Kanade in the raw
// right image (sampled bicubically through the rectification maps), each pixel pre-shifted
// by its disparity (so slanted surfaces do not shear the block) plus a free 2-D correction;
// every block gives one correspondence and the pose is estimated again from these (RANSAC +
// refinement as above). Neither image is resampled for the search: matching between
// rectified images tied each round to the pose that rectified them (match_dense).
// Why: the yaw of the right camera (its convergence) is seen only through the vertical
// parallax x*y/f, ~0.03 px per mrad on a 640-px-wide pair, and shifts every disparity by
// f * yaw (1 px per mrad at f = 1000): a few hundred sparse ORB matches leave 1-5 mrad,
// and LK on unwarped ORB patches was biased by ~3 mrad on Motorcycle.
struct DenseRefineOptions {
  // Rectify / match / re-estimate rounds; 0 = off (the default): it needs a disparity range
  // that fits the scene, and on scenes with little texture beside a chessboard (opencv-doc
  // left/right01..14) it made the baseline direction worse (0.4 -> 0.8-1.4 deg). Measured
  // (bench_selfcal, 2 rounds): yaw error Motorcycle 3.8 (sparse) -> 0.7 mrad, cones 0.8 ->
  // 0.7, tsukuba / teddy / aloe 2-3 mrad, where the pairs' own vertical parallax is not
  // that of one rigid pose (bench/stereo/README.md); the sparse yaw's std is 1-2 mrad there,
  // the dense one's 0.1-0.3 (RelativePoseSummary::rotation_std_rad).
  int iterations = 0;
  // Disparity for the pre-shift: its range must hold the scene (num_disparities, and
  // min_disparity_px for a pair whose right principal point is shifted, as Middlebury's).
  MatcherOptions matcher;
  // Blocks: 21 px on a 4 px grid with a texture floor of 3, the settings bench_selfcal's
  // figures (bench/stereo/README.md) and the stereo_depth CLI's were measured with (3.5k-35k
  // blocks on the Middlebury pairs; the first settings, 11 px / 6 px / 100, left too few
  // blocks in low-texture scenes to hold the yaw).
  int block_px = 21;      // odd block side
  int step_px = 4;        // grid step between block centres
  int lk_iterations = 6;  // Gauss-Newton steps per block
  // Minimum smaller eigenvalue of the block's mean structure tensor (grey levels^2 per
  // pixel): blocks without 2-D texture cannot tell a vertical shift.
  double min_texture = 3.0;
  double max_correction_px = 1.5;  // blocks whose 2-D correction grows beyond this are dropped
  bool IsValid(std::string* error) const;
};

struct SelfCalibrationOptions {
  FeatureOptions features;
  RelativePoseOptions pose;
  DenseRefineOptions dense;
  bool IsValid(std::string* error) const;
};

/// Point correspondences (pixels, undistorted unless camera distortion is given).
struct Correspondences {
  std::vector<cv::Point2d> left_px;
  std::vector<cv::Point2d> right_px;
};

struct MatchSummary {
  int keypoints_left = 0;
  int keypoints_right = 0;
  int matches = 0;  // after ratio test and cross check
  double detect_ms = 0;
  double match_ms = 0;
};

/// Detects ORB features in both images (CV_8UC1 or CV_8UC3) and matches them with FLANN
/// LSH. Pixels are raw image pixels. Fails with kInvalidInput (empty image) or
/// kInvalidOptions. Few or no matches are not an error here (see estimate_relative_pose).
Result<Correspondences, SelfCalibError> match_features(const cv::Mat& left, const cv::Mat& right,
                                                       const FeatureOptions& options = {},
                                                       MatchSummary* summary = nullptr);

struct RelativePose {
  std::array<double, 9> R_right_left{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major
  std::array<double, 3> t_right_left_unit{-1, 0, 0};              // unit length
  std::vector<int> inliers;  // indices into the correspondences
};

struct RelativePoseSummary {
  int correspondences = 0;
  int ransac_inliers = 0;
  int ransac_iterations = 0;
  int rotation_only_inliers = 0;  // inliers a pure rotation also explains
  double rms_before_px = -1;      // epipolar (angular, in px) RMS of inliers before refinement
  double rms_after_px = -1;       // ... of the final inliers after refinement
  bool refined = false;
  int refine_rounds = 0;  // refine / re-select-inliers rounds run
  int final_inliers = 0;  // inliers of the final pose (what `inliers` lists)
  // Standard deviation (radians) of the components of R_right_left's rotation vector (x:
  // pitch, y: yaw, z: roll of the right camera) from the Ceres covariance of the last
  // refinement, scaled by the residuals' variance; -1 when not refined or not computable.
  // It measures the matches' noise only, not a bias they share (see bench/stereo/README).
  std::array<double, 3> rotation_std_rad{-1, -1, -1};
  std::string termination;  // how the run ended, in words
};

/// Relative pose from correspondences between two cameras with known intrinsics (each
/// camera's K and D are used to undistort; D may be empty). Fails with kInvalidInput
/// (lists differ, K not valid), kTooFewMatches (< 5 points or < min_inliers inliers),
/// kDegenerate (pure rotation), kSolverFailed.
Result<RelativePose, SelfCalibError> estimate_relative_pose(const Correspondences& matches,
                                                            const scene::CameraModel& left,
                                                            const scene::CameraModel& right,
                                                            const RelativePoseOptions& options = {},
                                                            RelativePoseSummary* summary = nullptr);

/// The dense stage alone: one correspondence (raw pixels of left[i] / right[i], pooled over
/// the pairs) per textured block of the raw left images, found as DenseRefineOptions
/// describes with the pair rectified by `model` (its R_right_left and t_right_left_m are
/// the pose to refine; left_reference_rectification). `options.iterations` is not used.
/// Fails with kInvalidOptions (options or matcher options), kInvalidInput (no pose the
/// rectification takes, images of different sizes), kSolverFailed (the matcher failed).
/// `known_disparity_px` (diagnostics): one CV_32FC1 disparity map per pair in the rectified
/// left frame of `model` (NaN = unknown), used instead of SGBM's for the pre-shift and the
/// choice of blocks, e.g. a ground truth, to tell the disparity's share of a yaw error from
/// the images'; empty = SGBM. Wrong count, type or size is kInvalidInput.
Result<Correspondences, SelfCalibError> match_dense(
    const std::vector<cv::Mat>& left, const std::vector<cv::Mat>& right,
    const scene::StereoModel& model, const DenseRefineOptions& options = {},
    const std::vector<cv::Mat>& known_disparity_px = {});

struct SelfCalibrationSummary {
  MatchSummary matching;            // summed over the pairs
  RelativePoseSummary pose;         // the final estimate (dense when dense.iterations > 0)
  RelativePoseSummary sparse_pose;  // the feature-based estimate
  int dense_correspondences = 0;    // blocks kept in the last dense round
  double dense_ms = 0;
};

/// Self-calibrates a rig from one or more synchronised pairs (left[i], right[i]; all
/// pairs' matches are pooled). `intrinsics` carries both cameras' K, D and sizes (its
/// R_right_left / t are ignored); `baseline_m` (> 0) sets the scale. Returns the model with
/// R_right_left and t_right_left_m = baseline_m * unit direction, ready for
/// StereoPipeline::create(model). Errors as match_features / estimate_relative_pose, and
/// kInvalidInput for no pairs, mismatched lists or baseline_m <= 0.
Result<scene::StereoModel, SelfCalibError> self_calibrate(
    const std::vector<cv::Mat>& left, const std::vector<cv::Mat>& right,
    const scene::StereoModel& intrinsics, double baseline_m,
    const SelfCalibrationOptions& options = {}, SelfCalibrationSummary* summary = nullptr);

/// Rectifying cameras for `model` that leave the left camera as it is (R = I, P = [K | 0])
/// when the right camera's centre lies on the left camera's x axis, and otherwise turn it
/// by the smallest rotation that puts it there, with the principal point moved to where the
/// left optical axis then lands (the rectified left image frames what the left image
/// shows; by both cameras' same shift). The right camera gets the left's focal lengths and
/// principal row, its own principal column plus that shift (so a Middlebury pair keeps its
/// doffs) and Tx = -fx * baseline. Why: cv::stereoRectify splits the rotation between both
/// cameras and rescales them, so the rectified left image is resampled and no longer the
/// frame a left-image ground truth (or a marker pose) lives in; here the correction goes
/// to the right image only. Use with StereoPipeline::create(left, right). Fails with
/// kInvalidInput when a K has no focal length, the baseline is zero, or the right centre
/// is not right of the left one (more than 45 deg off the left x axis).
Result<std::array<scene::CameraModel, 2>, SelfCalibError> left_reference_rectification(
    const scene::StereoModel& model);

struct LeftReferenceOptions {
  // Keep the left camera exactly as it is (R = I, P = [K | 0]: the rectified left image is
  // the raw one, not resampled) when keeping it moves no point of the pair off its row, or
  // off the disparity the rectified geometry gives its depth, by more than this many
  // pixels; 0 (the default) = always turn it (the exact rectification above). Kept, the
  // right camera is turned parallel to the left (Tx = -fx * B * c_x) and the right centre's
  // offset from the left x axis, c = (c_x, c_y, c_z) (unit, left frame), stays in the
  // pair: at geometric disparity d = f B / Z (pixels) a point's rows differ by about
  // d (c_y - y c_z / f) and its disparity by about -x d c_z / f (x, y: pixels from the
  // principal point); the bound is their exact worst over the image's corners at
  // d = max_disparity_px.
  // Why: the forward component c_z is what the images tell least (it shows only as a
  // vertical scale change y d c_z / f: on Middlebury tsukuba 16 mrad of it is a 0.05 px
  // effect), yet turning the left camera by it resamples the whole left image, which costs
  // census more than the rows' error (bench/stereo/README.md, bench_selfcal).
  double keep_left_max_error_px = 0.0;
  // Largest geometric disparity of the scene, pixels (the matcher's largest disparity plus
  // the principal columns' difference doffs); needed (> 0) when keep_left_max_error_px > 0.
  double max_disparity_px = 0.0;
  // The right camera's rectified principal column: the left one's (true: disparity 0 at
  // infinity, as cv::stereoRectify's CALIB_ZERO_DISPARITY) or its own plus the shift (false,
  // the default: a Middlebury pair keeps its doffs, which its ground truth is stated in).
  // A raw rig's principal columns differ by chance (tens of pixels): with its doffs kept, far
  // points' disparities fall below 0 by that much, out of the matcher's range. With true,
  // max_disparity_px is the matcher's largest disparity (no doffs).
  bool zero_disparity = false;
  bool IsValid(std::string* error) const;
};

/// What left_reference_rectification chose (with LeftReferenceOptions).
struct LeftReferenceSummary {
  bool left_kept = false;      // the left camera was kept (not turned onto the baseline)
  double error_bound_px = -1;  // the bound on rows / disparities of keeping it (pixels);
                               // -1 when keep_left_max_error_px is 0 (not computed)
};

/// left_reference_rectification with options: as above, or, when options allow and the
/// bound holds, the left camera kept (see LeftReferenceOptions). Fails as above, with
/// kInvalidOptions when !options.IsValid(), and with kInvalidInput when keeping is asked for
/// and the left camera has no image size (width_px / height_px 0).
Result<std::array<scene::CameraModel, 2>, SelfCalibError> left_reference_rectification(
    const scene::StereoModel& model, const LeftReferenceOptions& options,
    LeftReferenceSummary* summary = nullptr);

}  // namespace argraph::stereo

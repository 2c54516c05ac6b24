#pragma once
// MarkerlessTracker: camera pose from natural features when no marker is in view.
//
// A keyframe is an image with a depth map and its pose (from markers, or the ground truth
// in tests): its ORB keypoints with a valid depth become 3D points in the world frame. A new
// image is matched to the keyframe whose pose is nearest the last tracked pose (FLANN LSH or
// hierarchical clustering, see FeatureIndex;
// ratio test), and the pose comes from the 2D-3D matches with OpenGV's P3P (Kneip) in
// RANSAC, refined on the inliers with Ceres (libs/calib's refine_registration: Huber loss,
// re-labelled, plain least squares over the final inliers; pinhole model, distortion
// ignored as in the bearings).
//
// Frames: world as the keyframe poses give it; camera optical (x right, y down, z forward);
// T_world_camera maps camera points into the world; depth in metres along the optical axis
// (CV_32FC1, NaN or <= 0 = unknown). Images CV_8UC1/3 at the camera's size.
// Thread-safety: one object per thread (track() updates the last pose); distinct objects
// are independent. OpenGV, FLANN and Ceres stay inside src/.
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::track {

enum class TrackError {
  kInvalidOptions,  // Options failed IsValid() (message names the field)
  kInvalidInput,    // empty / wrongly sized image or depth, bad camera model
  kNoKeyframe,      // track() before any add_keyframe()
  kTooFewMatches,   // too few 2D-3D matches or RANSAC inliers: tracking lost
};

/// FLANN index over a keyframe's ORB descriptors (Hamming distance).
enum class FeatureIndex {
  // Multi-probe LSH: the fastest; Debian's FLANN 1.9.2 draws the hash masks from
  // std::random_device, so the matches (and poses) differ slightly from run to run.
  kLsh,
  // Hierarchical clustering with Gonzales centres from std::rand (seeded before each build):
  // the same matches, and poses, on every run (what lockstep replays need).
  kHierarchical,
};

/// Which estimator produced a pose (published with it).
enum class PoseSource { kMarker, kFeatures };

struct TrackerOptions {
  // ORB keypoints per image (the tracker node's feature_keypoints). bench_hybrid at 640x480
  // on one core (CPU time, best of 3 on a shared machine): 1000 keypoints 37.9 fps, worst
  // 0.99 % of the distance travelled; 1100: 35.0, 0.84 %; 1200: 32.2 fps, 0.71 %; 1500:
  // 26.6 fps, 0.76 % (the hand-over test's bar is 1 %). 1100 keeps a margin on both speed
  // (1200 is close to 30 fps) and accuracy (1000 is within 1.4 % of the test's bar).
  int max_keypoints = 1100;
  // Lowe's ratio test on Hamming distances (see stereo::FeatureOptions).
  double ratio = 0.8;
  // RANSAC reprojection threshold, pixels (converted to an angle at the mean focal length).
  double ransac_threshold_px = 2.0;
  int ransac_max_iterations = 500;
  // Fewer inliers than this is kTooFewMatches (tracking lost).
  int min_inliers = 20;
  // Refine each matched pixel with Lucas-Kanade from the keyframe pixel its 3D point came
  // from (ORB keypoints from coarse pyramid levels are ~1 px off, which cost ~2 cm of
  // position at 2 m on the plane test); matches moved more than subpixel_max_shift_px
  // are dropped.
  bool subpixel_refine = true;
  int subpixel_window_px = 15;
  double subpixel_max_shift_px = 3.0;
  // Hierarchical by default: the same poses on every run (with LSH the plane test's RMS
  // landed above its 1 % bar in 7 of 30 runs at 1100 keypoints; hierarchical: 0.83 %).
  FeatureIndex index = FeatureIndex::kHierarchical;
  // FLANN LSH: tables, key bits, multi-probe level (as stereo::FeatureOptions).
  int lsh_tables = 6;
  int lsh_key_bits = 12;
  int lsh_probe_level = 1;
  // FLANN hierarchical clustering: branching, trees, leaf size, and the leaves checked per
  // query (more: closer to exact matching, slower).
  int hc_branching = 32;
  int hc_trees = 4;
  int hc_leaf_size = 100;
  int hc_checks = 256;
  bool IsValid(std::string* error) const;
};

struct TrackResult {
  scene::Pose T_world_camera = scene::Pose::Identity();
  PoseSource source = PoseSource::kFeatures;
  // Quality in [0, 1]: inlier fraction of the matches times min(1, inliers / 100).
  double quality = 0;
  int keyframe = -1;  // index of the keyframe matched
  int matches = 0;
  int inliers = 0;
  double rms_px = -1;  // reprojection RMS of the inliers after refinement
};

class MarkerlessTracker {
 public:
  /// Fails with kInvalidOptions or kInvalidInput (camera without size or focal length).
  static Result<MarkerlessTracker, TrackError> create(const scene::CameraModel& camera,
                                                      const TrackerOptions& options = {});
  MarkerlessTracker(MarkerlessTracker&&) noexcept;
  MarkerlessTracker& operator=(MarkerlessTracker&&) noexcept;
  ~MarkerlessTracker();

  /// Adds a keyframe; returns how many 3D points it holds. Also resets the last pose to
  /// T_world_camera (so a marker pose handed in as a keyframe continues without a jump).
  /// Fails with kInvalidInput (sizes, types) or kTooFewMatches (fewer than min_inliers
  /// keypoints with depth).
  Result<int, TrackError> add_keyframe(const cv::Mat& image, const cv::Mat& depth_m,
                                       const scene::Pose& T_world_camera);

  /// Pose of a new image. kNoKeyframe, kInvalidInput or kTooFewMatches (the last pose is
  /// then kept, and the caller should fall back to markers).
  Result<TrackResult, TrackError> track(const cv::Mat& image);

  /// A pose from elsewhere (markers): becomes the last pose, which selects the keyframe
  /// of the next track(); keeps the sequence continuous when switching sources.
  void set_pose(const scene::Pose& T_world_camera);

  int keyframes() const;

 private:
  struct Impl;
  explicit MarkerlessTracker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::track

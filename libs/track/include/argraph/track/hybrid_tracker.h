#pragma once
// HybridTracker: one camera pose per image from markers when they are seen, from natural
// features (MarkerlessTracker) when they are not, without a jump when the source changes.
//
// Per image the caller hands in the marker pose of that image (or none) and, when it has
// one, a depth map aligned to the image. A marker pose of sufficient quality with a depth
// map becomes a keyframe when no keyframe is near it yet, so the features can carry on
// from where the markers were last seen. While keyframes exist the features are tracked
// on every image, also when markers are seen: the offset between the two estimates of the
// same image is what makes a switch seamless. The published pose is D * T_raw, T_raw the
// current source's estimate; at a switch D is set so that the published pose continues the
// previous source's (D_new = D_old * T_old * T_new^-1, with T_old the previous source's
// estimate of this image, or of the last image both had), then D decays to the identity
// over blend_frames images (the published pose glides onto the new source).
//
// Frames: T_world_camera maps camera optical points (x right, y down, z forward) into the
// world of the marker poses. Depth in metres along the optical axis (CV_32FC1; NaN or <= 0
// unknown). Thread-safety: one object per camera thread; not thread-safe.
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>
#include <argraph/track/markerless_tracker.h>

namespace argraph::track {

struct HybridOptions {
  TrackerOptions features;
  // Marker poses below this quality (CameraPoseEstimate::quality, [0, 1]) are ignored; they
  // neither give the pose nor make keyframes.
  double min_marker_quality = 0.3;
  // A marker pose with depth becomes a keyframe when every keyframe is farther than this in
  // position or in viewing direction (the features then always have one nearby).
  double keyframe_distance_m = 0.05;
  double keyframe_angle_deg = 5.0;
  // At most this many keyframes (each holds an image and ~1000 descriptors); later marker
  // poses make none.
  int max_keyframes = 50;
  // Images over which the offset at a source switch decays to zero; 0 = switch at once.
  int blend_frames = 10;
  bool IsValid(std::string* error) const;
};

/// The marker-based pose of one image (from calib::MarkerTracker or any other).
struct MarkerPose {
  scene::Pose T_world_camera = scene::Pose::Identity();
  double quality = 0;  // [0, 1]
  double rms_px = -1;
  int points = 0;
};

struct HybridPose {
  scene::Pose T_world_camera = scene::Pose::Identity();  // the published pose
  PoseSource source = PoseSource::kMarker;
  double quality = 0;  // of the source's estimate
  double rms_px = -1;
  int points = 0;  // marker corners, or feature inliers
  bool keyframe_added = false;
  // Rotation (deg) and translation (m) of the blend offset D still applied (0 when none).
  double blend_angle_deg = 0;
  double blend_m = 0;
};

class HybridTracker {
 public:
  /// kInvalidOptions or kInvalidInput (camera without size or focal length).
  static Result<HybridTracker, TrackError> create(const scene::CameraModel& camera,
                                                  const HybridOptions& options = {});
  HybridTracker(HybridTracker&&) noexcept;
  HybridTracker& operator=(HybridTracker&&) noexcept;
  ~HybridTracker();

  /// The pose of `image` (8-bit, camera size). `marker`: its marker pose, if any. `depth_m`:
  /// its depth map or empty. Fails with kTooFewMatches when neither source gives a pose
  /// (no usable marker pose and no keyframe, or tracking lost), kInvalidInput on bad images.
  Result<HybridPose, TrackError> update(const cv::Mat& image,
                                        const std::optional<MarkerPose>& marker,
                                        const cv::Mat& depth_m = cv::Mat());

  /// Adds a keyframe from an earlier image whose depth arrived late (same rules as
  /// update()'s keyframes: kept only when no keyframe is near). Returns whether it was added.
  Result<bool, TrackError> add_keyframe(const cv::Mat& image, const cv::Mat& depth_m,
                                        const scene::Pose& T_world_camera);

  int keyframes() const;

 private:
  struct Impl;
  explicit HybridTracker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::track

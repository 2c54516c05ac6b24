// HybridTracker: markers when seen, natural features otherwise, blended at a switch. See
// hybrid_tracker.h.
#include <argraph/track/hybrid_tracker.h>

#include <cmath>
#include <vector>

namespace argraph::track {

namespace {

bool set_error(std::string* error, const char* what) {
  if (error) *error = what;
  return false;
}

double angle_deg(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle() * 180.0 / M_PI; }

// The pose "s of the way" from the identity to T (s in [0, 1]): rotation angle and
// translation scaled by s.
scene::Pose scaled(const scene::Pose& T, double s) {
  const Eigen::AngleAxisd aa(T.linear());
  scene::Pose out = scene::Pose::Identity();
  out.linear() = Eigen::AngleAxisd(s * aa.angle(), aa.axis()).toRotationMatrix();
  out.translation() = s * T.translation();
  return out;
}

}  // namespace

bool HybridOptions::IsValid(std::string* error) const {
  if (!features.IsValid(error)) return false;
  if (!(min_marker_quality >= 0 && min_marker_quality <= 1))
    return set_error(error, "min_marker_quality must be in [0, 1]");
  if (!(keyframe_distance_m > 0) || !(keyframe_angle_deg > 0))
    return set_error(error, "keyframe_distance_m and keyframe_angle_deg must be > 0");
  if (max_keyframes < 1) return set_error(error, "max_keyframes must be >= 1");
  if (blend_frames < 0) return set_error(error, "blend_frames must be >= 0");
  return true;
}

struct HybridTracker::Impl {
  HybridOptions options;
  MarkerlessTracker features;
  std::vector<scene::Pose> keyframe_poses;
  std::optional<PoseSource> last_source;
  // Blend offset: D = scaled(D0, 1 - step / blend_frames), applied on the left.
  scene::Pose D0 = scene::Pose::Identity();
  int step = 0;
  // T_marker * T_features^-1 of the last image on which both gave a pose.
  std::optional<scene::Pose> offset;

  bool near_keyframe(const scene::Pose& T) const {
    for (const auto& K : keyframe_poses) {
      if ((K.translation() - T.translation()).norm() < options.keyframe_distance_m &&
          angle_deg(K.linear().transpose() * T.linear()) < options.keyframe_angle_deg)
        return true;
    }
    return false;
  }
  scene::Pose blend() const {
    if (options.blend_frames == 0 || step >= options.blend_frames) return scene::Pose::Identity();
    return scaled(D0, 1.0 - double(step) / options.blend_frames);
  }
  Result<bool, TrackError> maybe_add_keyframe(const cv::Mat& image, const cv::Mat& depth_m,
                                              const scene::Pose& T) {
    if (int(keyframe_poses.size()) >= options.max_keyframes || near_keyframe(T)) return false;
    auto n = features.add_keyframe(image, depth_m, T);
    if (!n) {
      if (n.error().code == TrackError::kTooFewMatches) return false;  // a view without texture
      return fail(n.error().code, n.error().message);
    }
    keyframe_poses.push_back(T);
    return true;
  }
};

HybridTracker::HybridTracker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
HybridTracker::HybridTracker(HybridTracker&&) noexcept = default;
HybridTracker& HybridTracker::operator=(HybridTracker&&) noexcept = default;
HybridTracker::~HybridTracker() = default;

int HybridTracker::keyframes() const { return int(impl_->keyframe_poses.size()); }

Result<HybridTracker, TrackError> HybridTracker::create(const scene::CameraModel& camera,
                                                        const HybridOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(TrackError::kInvalidOptions, "HybridOptions: " + why);
  auto features = MarkerlessTracker::create(camera, options.features);
  if (!features) return fail(features.error().code, features.error().message);
  auto impl = std::unique_ptr<Impl>(
      new Impl{options, std::move(*features), {}, {}, scene::Pose::Identity(), 0, {}});
  return HybridTracker(std::move(impl));
}

Result<bool, TrackError> HybridTracker::add_keyframe(const cv::Mat& image, const cv::Mat& depth_m,
                                                     const scene::Pose& T_world_camera) {
  return impl_->maybe_add_keyframe(image, depth_m, T_world_camera);
}

Result<HybridPose, TrackError> HybridTracker::update(const cv::Mat& image,
                                                     const std::optional<MarkerPose>& marker,
                                                     const cv::Mat& depth_m) {
  auto& s = *impl_;
  const bool use_marker = marker && marker->quality >= s.options.min_marker_quality &&
                          marker->T_world_camera.matrix().allFinite();
  std::optional<TrackResult> feat;
  std::string lost = "no keyframe yet";
  if (!s.keyframe_poses.empty()) {
    if (use_marker) s.features.set_pose(marker->T_world_camera);
    auto r = s.features.track(image);
    if (r) {
      feat = *r;
    } else if (r.error().code == TrackError::kInvalidInput) {
      return fail(r.error().code, r.error().message);
    } else {
      lost = r.error().message;
    }
  }
  HybridPose out;
  scene::Pose raw;
  if (use_marker) {
    out.source = PoseSource::kMarker;
    raw = marker->T_world_camera;
    out.quality = marker->quality;
    out.rms_px = marker->rms_px;
    out.points = marker->points;
  } else if (feat) {
    out.source = PoseSource::kFeatures;
    raw = feat->T_world_camera;
    out.quality = feat->quality;
    out.rms_px = feat->rms_px;
    out.points = feat->inliers;
  } else {
    return fail(TrackError::kTooFewMatches,
                std::string(marker ? "marker pose below min_marker_quality" : "no marker pose") +
                    " and " + lost);
  }
  std::optional<scene::Pose> offset_now;
  if (use_marker && feat) offset_now = marker->T_world_camera * feat->T_world_camera.inverse();
  if (s.last_source && *s.last_source != out.source && s.options.blend_frames > 0) {
    // D_new = D_old * T_old * T_new^-1 (T_old: the previous source's estimate of this image;
    // for markers lost now, the offset of the last image that had both).
    const std::optional<scene::Pose> O = offset_now ? offset_now : s.offset;
    if (O) {
      const scene::Pose step = out.source == PoseSource::kFeatures ? *O : O->inverse();
      s.D0 = s.blend() * step;
      s.step = 0;
    }
  }
  if (offset_now) s.offset = offset_now;
  const scene::Pose D = s.blend();
  out.T_world_camera = D * raw;
  out.blend_angle_deg = angle_deg(D.linear());
  out.blend_m = D.translation().norm();
  ++s.step;
  s.last_source = out.source;
  if (use_marker && !depth_m.empty()) {
    auto k = s.maybe_add_keyframe(image, depth_m, marker->T_world_camera);
    if (!k) return fail(k.error().code, k.error().message);
    out.keyframe_added = *k;
  }
  return out;
}

}  // namespace argraph::track

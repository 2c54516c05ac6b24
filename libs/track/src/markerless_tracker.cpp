// MarkerlessTracker: ORB keyframes with world points, FLANN matching, OpenGV P3P RANSAC,
// then Ceres refinement over the inliers (libs/calib's refine_registration). See
// markerless_tracker.h.
#include <argraph/track/markerless_tracker.h>

#include <climits>
#include <cmath>
#include <cstdint>

#include <argraph/calib/registration.h>
#include <flann/flann.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/absolute_pose/AbsolutePoseSacProblem.hpp>

namespace argraph::track {

namespace {
using HammingIndex = flann::Index<flann::Hamming<unsigned char>>;

cv::Mat to_gray(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat g;
  cv::cvtColor(image, g, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return g;
}

bool set_error(std::string* error, const char* what) {
  if (error) *error = what;
  return false;
}
}  // namespace

bool TrackerOptions::IsValid(std::string* error) const {
  if (max_keypoints < 10) return set_error(error, "max_keypoints must be >= 10");
  if (!(ratio > 0 && ratio <= 1)) return set_error(error, "ratio must be in (0, 1]");
  if (!(ransac_threshold_px > 0)) return set_error(error, "ransac_threshold_px must be > 0");
  if (ransac_max_iterations < 1) return set_error(error, "ransac_max_iterations must be >= 1");
  if (min_inliers < 4) return set_error(error, "min_inliers must be >= 4 (P3P needs 3 + 1 to check)");
  if (lsh_tables < 1 || lsh_key_bits < 1 || lsh_key_bits > 32 || lsh_probe_level < 0)
    return set_error(error, "lsh_*: tables >= 1, key bits 1..32, probe level >= 0");
  if (hc_branching < 2 || hc_trees < 1 || hc_leaf_size < 1 || hc_checks < 1)
    return set_error(error, "hc_*: branching >= 2, trees >= 1, leaf size >= 1, checks >= 1");
  if (subpixel_window_px < 3 || !(subpixel_max_shift_px > 0))
    return set_error(error, "subpixel_window_px must be >= 3 and subpixel_max_shift_px > 0");
  return true;
}

struct Keyframe {
  cv::Mat descriptors;                  // rows = points, CV_8U (owned: the index points into it)
  std::vector<Eigen::Vector3d> points_world_m;
  std::vector<cv::Point2f> pixels_px;  // where each point was seen in the keyframe
  cv::Mat gray;                        // the keyframe image, for sub-pixel refinement
  scene::Pose T_world_camera;
  std::unique_ptr<HammingIndex> index;
};

struct MarkerlessTracker::Impl {
  scene::CameraModel camera;
  scene::CameraModel pinhole;  // camera without distortion: the model track() fits
  TrackerOptions options;
  cv::Ptr<cv::ORB> orb;
  std::vector<std::unique_ptr<Keyframe>> keyframes;
  scene::Pose last = scene::Pose::Identity();
};

MarkerlessTracker::MarkerlessTracker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MarkerlessTracker::MarkerlessTracker(MarkerlessTracker&&) noexcept = default;
MarkerlessTracker& MarkerlessTracker::operator=(MarkerlessTracker&&) noexcept = default;
MarkerlessTracker::~MarkerlessTracker() = default;

Result<MarkerlessTracker, TrackError> MarkerlessTracker::create(const scene::CameraModel& camera,
                                                                const TrackerOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(TrackError::kInvalidOptions, "TrackerOptions: " + why);
  if (camera.width_px <= 0 || camera.height_px <= 0 || !(camera.fx() > 0 && camera.fy() > 0))
    return fail(TrackError::kInvalidInput, "MarkerlessTracker: camera '" + camera.name +
                                               "' needs a size and fx, fy > 0");
  auto impl = std::make_unique<Impl>();
  impl->camera = camera;
  impl->pinhole = camera;
  impl->pinhole.D.clear();
  impl->options = options;
  impl->orb = cv::ORB::create(options.max_keypoints);
  return MarkerlessTracker(std::move(impl));
}

int MarkerlessTracker::keyframes() const { return int(impl_->keyframes.size()); }

void MarkerlessTracker::set_pose(const scene::Pose& T_world_camera) { impl_->last = T_world_camera; }

Result<int, TrackError> MarkerlessTracker::add_keyframe(const cv::Mat& image, const cv::Mat& depth_m,
                                                        const scene::Pose& T_world_camera) {
  const auto& cam = impl_->camera;
  const cv::Size size(cam.width_px, cam.height_px);
  if (image.empty() || image.size() != size || image.depth() != CV_8U)
    return fail(TrackError::kInvalidInput, "add_keyframe: image must be 8-bit " + std::to_string(size.width) + "x" +
                                               std::to_string(size.height));
  if (depth_m.size() != size || depth_m.type() != CV_32FC1)
    return fail(TrackError::kInvalidInput, "add_keyframe: depth_m must be CV_32FC1 at the image size");
  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  impl_->orb->detectAndCompute(to_gray(image), cv::noArray(), kps, desc);
  auto kf = std::make_unique<Keyframe>();
  kf->gray = to_gray(image).clone();
  kf->T_world_camera = T_world_camera;
  std::vector<int> keep;
  for (int i = 0; i < int(kps.size()); ++i) {
    const int u = int(std::lround(kps[i].pt.x)), v = int(std::lround(kps[i].pt.y));
    if (u < 0 || v < 0 || u >= size.width || v >= size.height) continue;
    const float z = depth_m.at<float>(v, u);
    if (!std::isfinite(z) || z <= 0) continue;
    Eigen::Vector3d X((kps[i].pt.x - cam.cx()) / cam.fx() * z, (kps[i].pt.y - cam.cy()) / cam.fy() * z, z);
    kf->points_world_m.push_back(T_world_camera * X);
    kf->pixels_px.push_back(kps[i].pt);
    keep.push_back(i);
  }
  if (int(keep.size()) < impl_->options.min_inliers)
    return fail(TrackError::kTooFewMatches, "add_keyframe: " + std::to_string(keep.size()) +
                                                " keypoints with depth, at least " +
                                                std::to_string(impl_->options.min_inliers) + " needed");
  kf->descriptors.create(int(keep.size()), desc.cols, CV_8U);
  for (int r = 0; r < int(keep.size()); ++r) desc.row(keep[r]).copyTo(kf->descriptors.row(r));
  const auto& o = impl_->options;
  const flann::Matrix<unsigned char> data(kf->descriptors.ptr<unsigned char>(),
                                          kf->descriptors.rows, kf->descriptors.cols);
  if (o.index == FeatureIndex::kLsh) {
    // (LSH masks come from std::random_device in Debian's FLANN 1.9.2: not repeatable.)
    kf->index = std::make_unique<HammingIndex>(
        data, flann::LshIndexParams(o.lsh_tables, o.lsh_key_bits, o.lsh_probe_level));
  } else {
    flann::seed_random(1);  // Gonzales centres use std::rand: the same tree on every run
    kf->index = std::make_unique<HammingIndex>(
        data, flann::HierarchicalClusteringIndexParams(
                  o.hc_branching, flann::FLANN_CENTERS_GONZALES, o.hc_trees, o.hc_leaf_size));
  }
  kf->index->buildIndex();
  const int n = int(keep.size());
  impl_->keyframes.push_back(std::move(kf));
  impl_->last = T_world_camera;
  return n;
}

Result<TrackResult, TrackError> MarkerlessTracker::track(const cv::Mat& image) {
  auto& s = *impl_;
  if (s.keyframes.empty()) return fail(TrackError::kNoKeyframe, "track: no keyframe added yet");
  const cv::Size size(s.camera.width_px, s.camera.height_px);
  if (image.empty() || image.size() != size || image.depth() != CV_8U)
    return fail(TrackError::kInvalidInput, "track: image must be 8-bit " + std::to_string(size.width) + "x" +
                                               std::to_string(size.height));
  // The keyframe nearest the last pose (0.5 m per radian of viewing-direction change).
  int best = 0;
  double best_cost = 1e300;
  for (int k = 0; k < int(s.keyframes.size()); ++k) {
    const scene::Pose& T = s.keyframes[k]->T_world_camera;
    const double dp = (T.translation() - s.last.translation()).norm();
    const double da = Eigen::AngleAxisd(T.linear().transpose() * s.last.linear()).angle();
    if (dp + 0.5 * da < best_cost) best_cost = dp + 0.5 * da, best = k;
  }
  const Keyframe& kf = *s.keyframes[best];

  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  const cv::Mat gray = to_gray(image);
  s.orb->detectAndCompute(gray, cv::noArray(), kps, desc);
  TrackResult out;
  std::vector<cv::Point2f> key_px, cur_px;
  out.keyframe = best;
  opengv::bearingVectors_t bearings;
  opengv::points_t points;
  std::vector<cv::Point2d> pixels;
  if (!kps.empty()) {
    flann::Matrix<unsigned char> q(desc.ptr<unsigned char>(), desc.rows, desc.cols);
    std::vector<std::vector<size_t>> idx;
    std::vector<std::vector<unsigned int>> dist;
    kf.index->knnSearch(
        q, idx, dist, 2,
        flann::SearchParams(s.options.index == FeatureIndex::kLsh ? -1 : s.options.hc_checks));
    for (int i = 0; i < desc.rows; ++i) {
      // LSH results are not sorted by distance: take the two best here.
      std::size_t a = SIZE_MAX;
      unsigned int da = UINT_MAX, db = UINT_MAX;
      for (std::size_t k = 0; k < idx[i].size(); ++k) {
        if (dist[i][k] < da) {
          db = da;
          a = idx[i][k], da = dist[i][k];
        } else if (dist[i][k] < db && idx[i][k] != a) {
          db = dist[i][k];
        }
      }
      if (a == SIZE_MAX || (db != UINT_MAX && double(da) >= s.options.ratio * double(db))) continue;
      key_px.push_back(kf.pixels_px[a]);
      cur_px.push_back(kps[i].pt);
      points.push_back(kf.points_world_m[a]);
    }
  }
  if (s.options.subpixel_refine && !cur_px.empty()) {
    // Find each keyframe pixel in the new image to sub-pixel accuracy (LK from the ORB
    // match): the 2D point then belongs to exactly the 3D point made from that pixel.
    std::vector<cv::Point2f> init = cur_px;
    std::vector<unsigned char> ok;
    std::vector<float> err;
    const int w = s.options.subpixel_window_px;
    cv::calcOpticalFlowPyrLK(kf.gray, gray, key_px, cur_px, ok, err, cv::Size(w, w), 1,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01),
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    const double max2 = s.options.subpixel_max_shift_px * s.options.subpixel_max_shift_px;
    std::size_t n = 0;
    for (std::size_t i = 0; i < cur_px.size(); ++i) {
      const cv::Point2f d = cur_px[i] - init[i];
      if (!ok[i] || double(d.dot(d)) > max2) continue;
      cur_px[n] = cur_px[i];
      points[n] = points[i];
      ++n;
    }
    cur_px.resize(n);
    points.resize(n);
  }
  for (const cv::Point2f& p : cur_px) {
    bearings.push_back(
        Eigen::Vector3d((p.x - s.camera.cx()) / s.camera.fx(), (p.y - s.camera.cy()) / s.camera.fy(), 1.0).normalized());
    pixels.emplace_back(p.x, p.y);
  }
  out.matches = int(points.size());
  if (out.matches < s.options.min_inliers)
    return fail(TrackError::kTooFewMatches, "track: " + std::to_string(out.matches) + " matches to keyframe " +
                                                std::to_string(best) + ", at least " +
                                                std::to_string(s.options.min_inliers) + " needed");
  using Problem = opengv::sac_problems::absolute_pose::AbsolutePoseSacProblem;
  opengv::absolute_pose::CentralAbsoluteAdapter adapter(bearings, points);
  opengv::sac::Ransac<Problem> ransac;
  ransac.sac_model_ = std::make_shared<Problem>(adapter, Problem::KNEIP, false);
  const double f = 0.5 * (s.camera.fx() + s.camera.fy());
  ransac.threshold_ = 1.0 - std::cos(std::atan(s.options.ransac_threshold_px / f));
  ransac.max_iterations_ = s.options.ransac_max_iterations;
  if (!ransac.computeModel() || int(ransac.inliers_.size()) < s.options.min_inliers)
    return fail(TrackError::kTooFewMatches, "track: " + std::to_string(ransac.inliers_.size()) +
                                                " P3P RANSAC inliers of " + std::to_string(out.matches) +
                                                ", at least " + std::to_string(s.options.min_inliers) + " needed");
  // OpenGV: R = camera-to-world rotation, t = camera centre in the world: T_world_camera.
  scene::Pose T_world_camera_ransac = scene::Pose::Identity();
  T_world_camera_ransac.linear() = ransac.model_coefficients_.block<3, 3>(0, 0);
  T_world_camera_ransac.translation() = ransac.model_coefficients_.col(3);
  // Ceres over the RANSAC inliers (Huber loss, re-labelled, plain least squares over the
  // final inliers), in the pinhole model the bearings above use.
  std::vector<Eigen::Vector3d> in_points;
  std::vector<Eigen::Vector2d> in_pixels;
  in_points.reserve(ransac.inliers_.size());
  in_pixels.reserve(ransac.inliers_.size());
  for (const int i : ransac.inliers_) {
    in_points.push_back(points[std::size_t(i)]);
    in_pixels.emplace_back(pixels[std::size_t(i)].x, pixels[std::size_t(i)].y);
  }
  calib::RegistrationOptions ro;
  ro.final_inlier_threshold_px = 2.0 * s.options.ransac_threshold_px;
  ro.compute_covariance = false;
  ro.min_inliers = s.options.min_inliers;
  auto refined = calib::refine_registration(in_points, in_pixels, s.pinhole,
                                            T_world_camera_ransac.inverse(), ro);
  if (!refined)
    return fail(TrackError::kTooFewMatches, "track: refining the P3P RANSAC pose over its " +
                                                std::to_string(in_points.size()) +
                                                " inliers failed: " + refined.error().message);
  out.T_world_camera = refined->T_camera_object.inverse();
  // Inliers and RMS under the refined pose.
  const scene::Pose T_camera_world = out.T_world_camera.inverse();
  double sum = 0;
  int inl = 0;
  const double thr2 = 4.0 * s.options.ransac_threshold_px * s.options.ransac_threshold_px;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d X = T_camera_world * points[i];
    if (X.z() <= 0) continue;
    const double du = s.camera.fx() * X.x() / X.z() + s.camera.cx() - pixels[i].x;
    const double dv = s.camera.fy() * X.y() / X.z() + s.camera.cy() - pixels[i].y;
    if (du * du + dv * dv > thr2) continue;
    sum += du * du + dv * dv;
    ++inl;
  }
  out.inliers = inl;
  out.rms_px = inl ? std::sqrt(sum / inl) : -1;
  out.quality = double(inl) / double(out.matches) * std::min(1.0, inl / 100.0);
  out.source = PoseSource::kFeatures;
  s.last = out.T_world_camera;
  return out;
}

}  // namespace argraph::track

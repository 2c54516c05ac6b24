// Self-calibrating stereo: ORB + FLANN LSH matching, OpenGV five-point RANSAC, Ceres
// refinement, pure-rotation test. See self_calibration.h.
#include <argraph/stereo/self_calibration.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numbers>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <ceres/sphere_manifold.h>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <flann/flann.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <opengv/relative_pose/CentralRelativeAdapter.hpp>
#include <opengv/relative_pose/methods.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/relative_pose/CentralRelativePoseSacProblem.hpp>

#include <argraph/stereo/rectifier.h>

namespace argraph::stereo {

const char* to_string(SelfCalibError code) {
  switch (code) {
    case SelfCalibError::kInvalidOptions:
      return "invalid_options";
    case SelfCalibError::kInvalidInput:
      return "invalid_input";
    case SelfCalibError::kTooFewMatches:
      return "too_few_matches";
    case SelfCalibError::kDegenerate:
      return "degenerate";
    case SelfCalibError::kSolverFailed:
      return "solver_failed";
  }
  return "unknown";
}

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool set_error(std::string* error, const char* what) {
  if (error) *error = what;
  return false;
}

cv::Mat to_gray(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat g;
  cv::cvtColor(image, g, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return g;
}

using HammingIndex = flann::Index<flann::Hamming<unsigned char>>;

// For each query row, the best train row passing the ratio test, or -1.
std::vector<int> ratio_matches(const HammingIndex& index, const cv::Mat& query, double ratio) {
  std::vector<int> best(query.rows, -1);
  if (query.rows == 0) return best;
  flann::Matrix<unsigned char> q(const_cast<unsigned char*>(query.ptr<unsigned char>()), query.rows,
                                 query.cols);
  std::vector<std::vector<size_t>> idx;
  std::vector<std::vector<unsigned int>> dist;
  index.knnSearch(q, idx, dist, 2, flann::SearchParams(-1));
  for (int i = 0; i < query.rows; ++i) {
    // FLANN's LSH result set is not always sorted by distance: take the two best here.
    std::size_t a = SIZE_MAX, b = SIZE_MAX;
    unsigned int da = UINT_MAX, db = UINT_MAX;
    for (std::size_t k = 0; k < idx[i].size(); ++k) {
      if (dist[i][k] < da) {
        b = a, db = da;
        a = idx[i][k], da = dist[i][k];
      } else if (dist[i][k] < db && idx[i][k] != a) {
        b = idx[i][k], db = dist[i][k];
      }
    }
    if (a == SIZE_MAX) continue;
    // A lone neighbour (LSH found no second candidate) passes: nothing competes with it.
    if (b != SIZE_MAX && double(da) >= ratio * double(db)) continue;
    best[i] = int(a);
  }
  return best;
}

opengv::bearingVectors_t bearings(const std::vector<cv::Point2d>& px,
                                  const scene::CameraModel& cam) {
  cv::Mat K(3, 3, CV_64F, const_cast<double*>(cam.K.data()));
  cv::Mat D = cam.D.empty()
                  ? cv::Mat()
                  : cv::Mat(1, int(cam.D.size()), CV_64F, const_cast<double*>(cam.D.data()));
  std::vector<cv::Point2d> n;
  cv::undistortPoints(px, n, K, D);
  opengv::bearingVectors_t b(n.size());
  for (std::size_t i = 0; i < n.size(); ++i)
    b[i] = Eigen::Vector3d(n[i].x, n[i].y, 1.0).normalized();
  return b;
}

// Angular distance of each bearing to the other's epipolar plane (both ways), radians.
struct EpipolarResidual {
  EpipolarResidual(const Eigen::Vector3d& l, const Eigen::Vector3d& r, double scale)
      : l_(l), r_(r), scale_(scale) {}
  template <class T>
  bool operator()(const T* aa_right_left, const T* t_right_left, T* res) const {
    T l[3] = {T(l_.x()), T(l_.y()), T(l_.z())};
    T Rl[3];
    ceres::AngleAxisRotatePoint(aa_right_left, l, Rl);
    // Epipolar plane normal in the right frame: n = t x (R l); e = r . n.
    const T* t = t_right_left;
    T n[3] = {t[1] * Rl[2] - t[2] * Rl[1], t[2] * Rl[0] - t[0] * Rl[2],
              t[0] * Rl[1] - t[1] * Rl[0]};
    T e = T(r_.x()) * n[0] + T(r_.y()) * n[1] + T(r_.z()) * n[2];
    // Left-frame normal: R^T (r x t) ... = R^T n' with n' = r x t; its norm equals |r x t|.
    T rt[3] = {T(r_.y()) * t[2] - T(r_.z()) * t[1], T(r_.z()) * t[0] - T(r_.x()) * t[2],
               T(r_.x()) * t[1] - T(r_.y()) * t[0]};
    const T eps(1e-12);
    T nn = ceres::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + eps);
    T nl = ceres::sqrt(rt[0] * rt[0] + rt[1] * rt[1] + rt[2] * rt[2] + eps);
    res[0] = T(scale_) * e / nn;
    res[1] = T(scale_) * e / nl;
    return true;
  }
  Eigen::Vector3d l_, r_;
  double scale_;
};

// Prior on the right camera centre in the left frame, C = -R^T t (unit), in sigmas.
struct BaselinePrior {
  BaselinePrior(const Eigen::Vector3d& d, double sigma)
      : d_(d.normalized()), inv_sigma_(1.0 / sigma) {}
  template <class T>
  bool operator()(const T* aa_right_left, const T* t_right_left, T* res) const {
    T minus_aa[3] = {-aa_right_left[0], -aa_right_left[1], -aa_right_left[2]};
    T c[3];
    ceres::AngleAxisRotatePoint(minus_aa, t_right_left, c);  // R^T t
    for (int k = 0; k < 3; ++k) res[k] = T(inv_sigma_) * (-c[k] - T(d_[k]));
    return true;
  }
  Eigen::Vector3d d_;
  double inv_sigma_;
};

double epipolar_rms_px(const opengv::bearingVectors_t& bl, const opengv::bearingVectors_t& br,
                       const std::vector<int>& idx, const Eigen::Matrix3d& R_rl,
                       const Eigen::Vector3d& t_rl, double focal_px) {
  if (idx.empty()) return -1;
  double sum = 0;
  for (int i : idx) {
    Eigen::Vector3d n = t_rl.cross(R_rl * bl[i]);
    double nn = n.norm();
    double e = nn > 0 ? br[i].dot(n) / nn : 0;
    sum += (focal_px * e) * (focal_px * e);
  }
  return std::sqrt(sum / double(idx.size()));
}

// Bilinear sample of a CV_32FC1 image; false outside [0, w-1] x [0, h-1].
inline bool sample(const cv::Mat& img, double x, double y, float* v) {
  if (!(x >= 0 && y >= 0 && x <= img.cols - 1 && y <= img.rows - 1)) return false;
  const int x0 = std::min(int(x), img.cols - 2), y0 = std::min(int(y), img.rows - 2);
  const float ax = float(x - x0), ay = float(y - y0);
  const float* r0 = img.ptr<float>(y0) + x0;
  const float* r1 = img.ptr<float>(y0 + 1) + x0;
  *v = (1 - ay) * ((1 - ax) * r0[0] + ax * r0[1]) + ay * ((1 - ax) * r1[0] + ax * r1[1]);
  return true;
}

// Keys cubic convolution weights (a = -0.5) of the four taps around a fraction t in [0, 1).
inline void cubic_weights(double t, double w[4]) {
  const double a = -0.5, t2 = t * t, t3 = t2 * t;
  w[0] = a * (t3 - 2 * t2 + t);
  w[1] = (a + 2) * t3 - (a + 3) * t2 + 1;
  w[2] = -(a + 2) * t3 + (2 * a + 3) * t2 - a * t;
  w[3] = -a * (t3 - t2);
}

// Bicubic sample of a CV_32FC1 image; false where the 4x4 support leaves the image.
inline bool sample_cubic(const cv::Mat& img, double x, double y, double* v) {
  if (!(x >= 1 && y >= 1 && x < img.cols - 2 && y < img.rows - 2)) return false;
  const int x0 = int(x), y0 = int(y);
  double wx[4], wy[4];
  cubic_weights(x - x0, wx);
  cubic_weights(y - y0, wy);
  double acc = 0;
  for (int j = 0; j < 4; ++j) {
    const float* row = img.ptr<float>(y0 - 1 + j) + x0 - 1;
    acc += wy[j] * (wx[0] * row[0] + wx[1] * row[1] + wx[2] * row[2] + wx[3] * row[3]);
  }
  *v = acc;
  return true;
}

cv::Mat gray_f32(const cv::Mat& image) {
  cv::Mat g;
  to_gray(image).convertTo(g, CV_32F);
  return g;
}

// Pixel of `cam` (with its distortion) that sees the direction `ray` (camera frame).
cv::Point2d project_ray(const scene::CameraModel& cam, const Eigen::Vector3d& ray) {
  if (cam.D.empty())
    return {cam.fx() * ray.x() / ray.z() + cam.cx(), cam.fy() * ray.y() / ray.z() + cam.cy()};
  std::vector<cv::Point3d> p{{ray.x(), ray.y(), ray.z()}};
  std::vector<cv::Point2d> out;
  cv::Mat K(3, 3, CV_64F, const_cast<double*>(cam.K.data()));
  cv::projectPoints(p, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, cam.D, out);
  return out[0];
}

// One correspondence (raw pixels) per textured block of the rectified left image; see
// DenseRefineOptions.
Result<Correspondences, SelfCalibError> dense_correspondences(const std::vector<cv::Mat>& left,
                                                              const std::vector<cv::Mat>& right,
                                                              const scene::StereoModel& model,
                                                              const DenseRefineOptions& o,
                                                              const std::vector<cv::Mat>& known) {
  auto cams = left_reference_rectification(model);
  if (!cams) return fail(cams.error().code, "dense refinement: " + cams.error().message);
  auto rect = Rectifier::create_from_cameras((*cams)[0], (*cams)[1]);
  if (!rect)
    return fail(SelfCalibError::kSolverFailed, "dense refinement: " + rect.error().message);
  auto matcher = StereoMatcher::create(o.matcher);
  if (!matcher)
    return fail(SelfCalibError::kInvalidOptions, "dense refinement: " + matcher.error().message);
  const auto& c1 = (*cams)[0];
  const auto& c2 = (*cams)[1];
  Eigen::Matrix3d R2t;
  for (int k = 0; k < 9; ++k) R2t(k % 3, k / 3) = c2.R[k];
  const double fx = c1.P[0], fy = c1.P[5], cy = c1.P[6], cx2 = c2.P[2];
  const int r = o.block_px / 2, n_px = o.block_px * o.block_px;
  Correspondences out;
  std::vector<double> rms;
  if (left.empty() || left[0].empty()) return out;
  const cv::Size size = left[0].size();
  // The blocks are cut from the raw left image and compared with the raw right image
  // sampled bicubically at where the rectified pair says it lies: interpolation pulls a
  // sub-pixel estimate towards whole pixels of the image it samples, and a rectified image's
  // pixels are where the current estimate put them, so blocks matched between two resampled
  // (rectified) images tied each round's vertical parallax to the last round's pose
  // (measured on perturbed teddy: the dense yaw moved 0.42 mrad per mrad of yaw error in the
  // pose it started from, and two rounds drifted to -3.5 mrad; now 0.19 per mrad). The
  // rectified pair is still what SGBM sees: it gives the disparity that pre-shifts each pixel.
  // fwd_l*: where each raw left pixel lies in the rectified left image; map_r*: where each
  // rectified right pixel lies in the raw right image (distortion included both ways).
  cv::Mat fwd_lx(size, CV_32FC1), fwd_ly(size, CV_32FC1), map_rx, map_ry;
  {
    auto mat_of = [](const scene::CameraModel& c, cv::Mat* K, cv::Mat* D, cv::Mat* R, cv::Mat* P) {
      *K = cv::Mat(3, 3, CV_64F, const_cast<double*>(c.K.data()));
      *R = cv::Mat(3, 3, CV_64F, const_cast<double*>(c.R.data()));
      *P = (cv::Mat_<double>(3, 3) << c.P[0], c.P[1], c.P[2], c.P[4], c.P[5], c.P[6], c.P[8],
            c.P[9], c.P[10]);
      *D = c.D.empty() ? cv::Mat()
                       : cv::Mat(1, int(c.D.size()), CV_64F, const_cast<double*>(c.D.data()));
    };
    cv::Mat K, D, R, P;
    mat_of(c1, &K, &D, &R, &P);
    std::vector<cv::Point2f> px, q;
    px.reserve(std::size_t(size.area()));
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) px.emplace_back(float(x), float(y));
    cv::undistortPoints(px, q, K, D, R, P);
    for (int y = 0, k = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x, ++k)
        fwd_lx.at<float>(y, x) = q[k].x, fwd_ly.at<float>(y, x) = q[k].y;
    mat_of(c2, &K, &D, &R, &P);
    cv::initUndistortRectifyMap(K, D, R, P, size, CV_32FC1, map_rx, map_ry);
  }
  std::vector<double> base_x(n_px), base_y(n_px);
  for (std::size_t i = 0; i < left.size(); ++i) {
    if (left[i].size() != size || right[i].size() != size)
      return fail(SelfCalibError::kInvalidInput,
                  "dense refinement, pair " + std::to_string(i) + ": images of " +
                      std::to_string(left[i].cols) + "x" + std::to_string(left[i].rows) + " and " +
                      std::to_string(right[i].cols) + "x" + std::to_string(right[i].rows) +
                      ", the first left image is " + std::to_string(size.width) + "x" +
                      std::to_string(size.height));
    cv::Mat lr, rr;
    auto ok = rect->rectify(left[i], right[i], &lr, &rr);
    if (!ok)
      return fail(SelfCalibError::kInvalidInput,
                  "dense refinement, pair " + std::to_string(i) + ": " + ok.error().message);
    cv::Mat d, matched;  // disparity for the pre-shift; where it was matched (not filled in)
    if (!known.empty()) {
      d = matched = known[i];
    } else {
      auto disp = matcher->compute(lr, rr);
      if (!disp)
        return fail(SelfCalibError::kSolverFailed,
                    "dense refinement, pair " + std::to_string(i) + ": " + disp.error().message);
      if (disp->summary.all_unknown) continue;
      d = disp->disparity_px, matched = disp->raw_disparity_px;
    }
    const cv::Mat L = gray_f32(left[i]), R_raw = gray_f32(right[i]);
    cv::Mat gx, gy;
    cv::Sobel(L, gx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(L, gy, CV_32F, 0, 1, 3, 1.0 / 8);
    for (int yc = r + 1; yc < L.rows - r - 1; yc += o.step_px)
      for (int xc = r + 1; xc < L.cols - r - 1; xc += o.step_px) {
        // Only blocks whose centre SGBM matched (not filled in by the refinement).
        const float qcx = fwd_lx.at<float>(yc, xc), qcy = fwd_ly.at<float>(yc, xc);
        const int mx = int(std::lround(qcx)), my = int(std::lround(qcy));
        if (mx < 0 || my < 0 || mx >= matched.cols || my >= matched.rows ||
            !std::isfinite(matched.at<float>(my, mx)))
          continue;
        // Structure tensor of the left block (the template), and where each of its pixels
        // lands in the rectified right image by the disparity.
        double hxx = 0, hxy = 0, hyy = 0;
        bool finite = true;
        for (int y = yc - r, k = 0; y <= yc + r && finite; ++y)
          for (int x = xc - r; x <= xc + r; ++x, ++k) {
            const float qx = fwd_lx.at<float>(y, x), qy = fwd_ly.at<float>(y, x);
            float dq;
            if (!sample(d, qx, qy, &dq) || !std::isfinite(dq)) {
              finite = false;
              break;
            }
            base_x[k] = qx - dq, base_y[k] = qy;
            const double a = gx.at<float>(y, x), b = gy.at<float>(y, x);
            hxx += a * a, hxy += a * b, hyy += b * b;
          }
        if (!finite) continue;
        const double tr = 0.5 * (hxx + hyy), det = hxx * hyy - hxy * hxy;
        const double min_eig = tr - std::sqrt(std::max(0.0, tr * tr - det));
        if (min_eig / n_px < o.min_texture) continue;
        double u = 0, v = 0, sse = 0;
        bool inside = true;
        for (int it = 0; it < o.lk_iterations && inside; ++it) {
          double bx = 0, by = 0;
          sse = 0;
          for (int y = yc - r, k = 0; y <= yc + r && inside; ++y)
            for (int x = xc - r; x <= xc + r; ++x, ++k) {
              float rx, ry;
              double w;
              if (!sample(map_rx, base_x[k] + u, base_y[k] + v, &rx) ||
                  !sample(map_ry, base_x[k] + u, base_y[k] + v, &ry) ||
                  !sample_cubic(R_raw, rx, ry, &w)) {
                inside = false;
                break;
              }
              const double err = w - L.at<float>(y, x);
              bx += gx.at<float>(y, x) * err, by += gy.at<float>(y, x) * err;
              sse += err * err;
            }
          // [hxx hxy; hxy hyy] [du dv] = -[bx by]
          u -= (hyy * bx - hxy * by) / det;
          v -= (hxx * by - hxy * bx) / det;
        }
        if (!inside || !(std::hypot(u, v) <= o.max_correction_px)) continue;
        const int kc = r * o.block_px + r;  // the centre pixel
        const double xr = base_x[kc] + u, yr = base_y[kc] + v;
        const Eigen::Vector3d ray_r = R2t * Eigen::Vector3d((xr - cx2) / fx, (yr - cy) / fy, 1.0);
        if (ray_r.z() <= 0) continue;
        out.left_px.emplace_back(xc, yc);
        out.right_px.push_back(project_ray(model.right, ray_r));
        rms.push_back(std::sqrt(sse / n_px));
      }
  }
  // Drop blocks whose photometric residual is far above the typical one (occlusions,
  // black borders, specularities).
  if (!rms.empty()) {
    std::vector<double> sorted = rms;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = 3.0 * sorted[sorted.size() / 2];
    Correspondences kept;
    for (std::size_t k = 0; k < rms.size(); ++k)
      if (rms[k] <= limit)
        kept.left_px.push_back(out.left_px[k]), kept.right_px.push_back(out.right_px[k]);
    out = std::move(kept);
  }
  return out;
}

constexpr int kMaxRefineRounds = 5;

// Indices whose epipolar distance (the larger of the two images', pixels) is within thr_px.
std::vector<int> epipolar_inliers(const opengv::bearingVectors_t& bl,
                                  const opengv::bearingVectors_t& br, const Eigen::Matrix3d& R_rl,
                                  const Eigen::Vector3d& t_rl, double focal_px, double thr_px) {
  std::vector<int> out;
  for (int i = 0; i < int(bl.size()); ++i) {
    const Eigen::Vector3d n_r = t_rl.cross(R_rl * bl[i]);  // epipolar plane normal, right frame
    const Eigen::Vector3d n_l = br[i].cross(t_rl);         // ... its norm seen from the left
    const double e = br[i].dot(n_r);
    const double nr = n_r.norm(), nl = n_l.norm();
    if (!(nr > 0 && nl > 0)) continue;
    if (focal_px * std::max(std::abs(e) / nr, std::abs(e) / nl) <= thr_px) out.push_back(i);
  }
  return out;
}

// How many of `idx` triangulate in front of both cameras (X_right = R X_left + t).
int count_in_front(const opengv::bearingVectors_t& bl, const opengv::bearingVectors_t& br,
                   const std::vector<int>& idx, const Eigen::Matrix3d& R_rl,
                   const Eigen::Vector3d& t_rl) {
  int n = 0;
  for (int i : idx) {
    // lambda_r * r - lambda_l * (R l) = t, solved by crossing with r and with R l.
    const Eigen::Vector3d Rl = R_rl * bl[i];
    const Eigen::Vector3d rxRl = br[i].cross(Rl);
    const double q = rxRl.squaredNorm();
    if (!(q > 0)) continue;
    const double lambda_l = -br[i].cross(t_rl).dot(rxRl) / q;
    const double lambda_r = Rl.cross(t_rl).dot(-rxRl) / q;
    n += lambda_l > 0 && lambda_r > 0;
  }
  return n;
}
}  // namespace

bool FeatureOptions::IsValid(std::string* error) const {
  if (max_keypoints < 5) return set_error(error, "features.max_keypoints must be >= 5");
  if (!(ratio > 0 && ratio <= 1)) return set_error(error, "features.ratio must be in (0, 1]");
  if (lsh_tables < 1 || lsh_key_bits < 1 || lsh_key_bits > 32 || lsh_probe_level < 0)
    return set_error(error, "features.lsh_*: tables >= 1, key bits 1..32, probe level >= 0");
  if (subpixel_window_px < 3 || !(subpixel_max_shift_px > 0))
    return set_error(error,
                     "features.subpixel_window_px must be >= 3 and subpixel_max_shift_px > 0");
  return true;
}

bool RelativePoseOptions::IsValid(std::string* error) const {
  if (!(ransac_threshold_px > 0)) return set_error(error, "pose.ransac_threshold_px must be > 0");
  if (ransac_max_iterations < 1) return set_error(error, "pose.ransac_max_iterations must be >= 1");
  if (min_inliers < 5) return set_error(error, "pose.min_inliers must be >= 5 (five-point solver)");
  if (!(refine_loss_px > 0)) return set_error(error, "pose.refine_loss_px must be > 0");
  if (!(max_rotation_only_fraction > 0 && max_rotation_only_fraction <= 1))
    return set_error(error, "pose.max_rotation_only_fraction must be in (0, 1]");
  const auto& d = baseline_prior_left;
  if (!(baseline_prior_sigma_rad >= 0) || !(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > 0))
    return set_error(error,
                     "pose.baseline_prior_sigma_rad must be >= 0 and baseline_prior_left non-zero");
  return true;
}

bool DenseRefineOptions::IsValid(std::string* error) const {
  if (iterations < 0) return set_error(error, "dense.iterations must be >= 0");
  if (block_px < 3 || block_px % 2 == 0)
    return set_error(error, "dense.block_px must be odd and >= 3");
  if (step_px < 1) return set_error(error, "dense.step_px must be >= 1");
  if (lk_iterations < 1) return set_error(error, "dense.lk_iterations must be >= 1");
  if (!(min_texture >= 0)) return set_error(error, "dense.min_texture must be >= 0");
  if (!(max_correction_px > 0)) return set_error(error, "dense.max_correction_px must be > 0");
  std::string why;
  if (!matcher.IsValid(&why)) {
    if (error) *error = "dense.matcher: " + why;
    return false;
  }
  return true;
}

bool SelfCalibrationOptions::IsValid(std::string* error) const {
  return features.IsValid(error) && pose.IsValid(error) && dense.IsValid(error);
}

Result<Correspondences, SelfCalibError> match_features(const cv::Mat& left, const cv::Mat& right,
                                                       const FeatureOptions& options,
                                                       MatchSummary* summary) {
  std::string why;
  if (!options.IsValid(&why)) return fail(SelfCalibError::kInvalidOptions, why);
  if (left.empty() || right.empty())
    return fail(SelfCalibError::kInvalidInput, std::string("match_features: the ") +
                                                   (left.empty() ? "left" : "right") +
                                                   " image is empty");
  if (left.depth() != CV_8U || right.depth() != CV_8U)
    return fail(SelfCalibError::kInvalidInput,
                "match_features: images must be 8-bit (CV_8UC1/3/4)");
  MatchSummary s;
  auto t0 = std::chrono::steady_clock::now();
  auto orb = cv::ORB::create(options.max_keypoints);
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  const cv::Mat gl = to_gray(left), gr = to_gray(right);
  orb->detectAndCompute(gl, cv::noArray(), kl, dl);
  orb->detectAndCompute(gr, cv::noArray(), kr, dr);
  s.keypoints_left = int(kl.size());
  s.keypoints_right = int(kr.size());
  s.detect_ms = ms_since(t0);
  Correspondences out;
  if (kl.size() < 2 || kr.size() < 2) {
    if (summary) *summary = s;
    return out;
  }
  t0 = std::chrono::steady_clock::now();
  flann::seed_random(options.seed);
  const flann::IndexParams params =
      options.index == FeatureOptions::Index::kLsh
          ? flann::IndexParams(flann::LshIndexParams(options.lsh_tables, options.lsh_key_bits,
                                                     options.lsh_probe_level))
          : flann::IndexParams(flann::LinearIndexParams());
  HammingIndex index_right(flann::Matrix<unsigned char>(dr.ptr<unsigned char>(), dr.rows, dr.cols),
                           params);
  index_right.buildIndex();
  std::vector<int> l2r = ratio_matches(index_right, dl, options.ratio);
  std::vector<int> r2l;
  if (options.cross_check) {
    HammingIndex index_left(flann::Matrix<unsigned char>(dl.ptr<unsigned char>(), dl.rows, dl.cols),
                            params);
    index_left.buildIndex();
    r2l = ratio_matches(index_left, dr, 1.0);
  }
  for (int i = 0; i < int(l2r.size()); ++i) {
    const int j = l2r[i];
    if (j < 0) continue;
    if (options.cross_check && r2l[j] != i) continue;
    out.left_px.emplace_back(kl[i].pt.x, kl[i].pt.y);
    out.right_px.emplace_back(kr[j].pt.x, kr[j].pt.y);
  }
  if (options.subpixel_refine && !out.left_px.empty()) {
    std::vector<cv::Point2f> pl(out.left_px.begin(), out.left_px.end());
    std::vector<cv::Point2f> pr(out.right_px.begin(), out.right_px.end());
    std::vector<cv::Point2f> init = pr;
    std::vector<unsigned char> ok;
    std::vector<float> err;
    const int w = options.subpixel_window_px;
    cv::calcOpticalFlowPyrLK(
        gl, gr, pl, pr, ok, err, cv::Size(w, w), 1,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01),
        cv::OPTFLOW_USE_INITIAL_FLOW);
    Correspondences kept;
    const double max2 = options.subpixel_max_shift_px * options.subpixel_max_shift_px;
    for (std::size_t i = 0; i < pl.size(); ++i) {
      const cv::Point2f d = pr[i] - init[i];
      if (!ok[i] || double(d.dot(d)) > max2) continue;
      kept.left_px.push_back(out.left_px[i]);
      kept.right_px.emplace_back(pr[i].x, pr[i].y);
    }
    out = std::move(kept);
  }
  s.matches = int(out.left_px.size());
  s.match_ms = ms_since(t0);
  if (summary) *summary = s;
  return out;
}

Result<RelativePose, SelfCalibError> estimate_relative_pose(const Correspondences& matches,
                                                            const scene::CameraModel& left,
                                                            const scene::CameraModel& right,
                                                            const RelativePoseOptions& options,
                                                            RelativePoseSummary* summary) {
  std::string why;
  if (!options.IsValid(&why)) return fail(SelfCalibError::kInvalidOptions, why);
  if (matches.left_px.size() != matches.right_px.size())
    return fail(SelfCalibError::kInvalidInput,
                "estimate_relative_pose: " + std::to_string(matches.left_px.size()) +
                    " left points but " + std::to_string(matches.right_px.size()) +
                    " right points");
  for (const auto* cam : {&left, &right})
    if (!(cam->fx() > 0 && cam->fy() > 0 && std::isfinite(cam->cx()) && std::isfinite(cam->cy())))
      return fail(SelfCalibError::kInvalidInput, "estimate_relative_pose: camera '" + cam->name +
                                                     "' has no valid K (fx, fy > 0 expected)");
  RelativePoseSummary s;
  s.correspondences = int(matches.left_px.size());
  auto done = [&](auto&& r) {
    if (summary) *summary = s;
    return std::forward<decltype(r)>(r);
  };
  if (s.correspondences < std::max(5, options.min_inliers)) {
    s.termination = "too few correspondences";
    return done(fail(SelfCalibError::kTooFewMatches,
                     "estimate_relative_pose: " + std::to_string(s.correspondences) +
                         " correspondences, at least " + std::to_string(options.min_inliers) +
                         " needed"));
  }
  const double focal_px = 0.25 * (left.fx() + left.fy() + right.fx() + right.fy());
  const double thr_rad = std::atan(options.ransac_threshold_px / focal_px);

  opengv::bearingVectors_t bl = bearings(matches.left_px, left);
  opengv::bearingVectors_t br = bearings(matches.right_px, right);
  using Problem = opengv::sac_problems::relative_pose::CentralRelativePoseSacProblem;
  opengv::relative_pose::CentralRelativeAdapter adapter(bl, br);
  opengv::sac::Ransac<Problem> ransac;
  ransac.sac_model_ = std::make_shared<Problem>(adapter, Problem::STEWENIUS, false);
  ransac.threshold_ = 1.0 - std::cos(thr_rad);
  ransac.max_iterations_ = options.ransac_max_iterations;
  if (!ransac.computeModel()) {
    s.termination = "RANSAC found no model";
    return done(fail(SelfCalibError::kSolverFailed,
                     "estimate_relative_pose: five-point RANSAC found no model"));
  }
  s.ransac_iterations = ransac.iterations_;
  s.ransac_inliers = int(ransac.inliers_.size());
  if (s.ransac_inliers < options.min_inliers) {
    s.termination = "too few RANSAC inliers";
    return done(fail(SelfCalibError::kTooFewMatches,
                     "estimate_relative_pose: " + std::to_string(s.ransac_inliers) +
                         " RANSAC inliers of " + std::to_string(s.correspondences) + ", at least " +
                         std::to_string(options.min_inliers) + " needed"));
  }
  // OpenGV: X_left = R * X_right + t (viewpoint 2 in viewpoint 1).
  const Eigen::Matrix3d R_lr = ransac.model_coefficients_.block<3, 3>(0, 0);
  const Eigen::Vector3d t_lr = ransac.model_coefficients_.col(3);
  Eigen::Matrix3d R_rl = R_lr.transpose();
  Eigen::Vector3d t_rl = (-R_lr.transpose() * t_lr).normalized();

  // Pure-rotation test on the inliers: rotation-only fit, then count who it explains.
  {
    opengv::rotation_t R_rot_lr = opengv::relative_pose::rotationOnly(adapter, ransac.inliers_);
    int explained = 0;
    for (int i : ransac.inliers_) {
      double c = std::clamp(bl[i].dot(R_rot_lr * br[i]), -1.0, 1.0);
      if (std::acos(c) < thr_rad) ++explained;
    }
    s.rotation_only_inliers = explained;
    if (explained >= options.max_rotation_only_fraction * s.ransac_inliers) {
      s.termination = "degenerate: a pure rotation explains the matches";
      return done(fail(SelfCalibError::kDegenerate,
                       "estimate_relative_pose: a rotation alone explains " +
                           std::to_string(explained) + " of " + std::to_string(s.ransac_inliers) +
                           " inliers: no baseline (pure rotation or no parallax)"));
    }
  }

  s.rms_before_px = epipolar_rms_px(bl, br, ransac.inliers_, R_rl, t_rl, focal_px);
  RelativePose pose;
  std::vector<int> inliers = ransac.inliers_;
  if (options.refine) {
    // Refine on the inliers, then choose the inliers again with the refined pose and repeat
    // until the set settles: RANSAC's model is only as good as its 5-point sample (on a
    // narrow-angle pair its yaw can be off by 10 mrad), and inliers picked by it are biased
    // towards it, which one refinement on that set keeps (measured: 1.3 mrad of yaw left on
    // 10000 synthetic 0.3 px matches, 0.1 after re-selection).
    for (int round = 0; round < kMaxRefineRounds; ++round) {
      double aa[3];
      Eigen::AngleAxisd a(R_rl);
      Eigen::Vector3d v = a.axis() * a.angle();
      aa[0] = v.x(), aa[1] = v.y(), aa[2] = v.z();
      double t[3] = {t_rl.x(), t_rl.y(), t_rl.z()};
      ceres::Problem problem;
      for (int i : inliers) {
        auto* cost = new ceres::AutoDiffCostFunction<EpipolarResidual, 2, 3, 3>(
            new EpipolarResidual(bl[i], br[i], focal_px));
        problem.AddResidualBlock(cost, new ceres::CauchyLoss(options.refine_loss_px), aa, t);
      }
      if (options.baseline_prior_sigma_rad > 0) {
        const auto& d = options.baseline_prior_left;
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<BaselinePrior, 3, 3, 3>(new BaselinePrior(
                Eigen::Vector3d(d[0], d[1], d[2]), options.baseline_prior_sigma_rad)),
            nullptr, aa, t);
      }
      problem.SetManifold(t, new ceres::SphereManifold<3>());
      ceres::Solver::Options so;
      so.linear_solver_type = ceres::DENSE_QR;
      so.max_num_iterations = 100;
      // The yaw valley is flat (its vertical parallax is second order): Ceres' default
      // tolerances stop in it early.
      so.function_tolerance = 1e-12;
      so.parameter_tolerance = 1e-12;
      so.gradient_tolerance = 1e-14;
      so.num_threads = 1;
      ceres::Solver::Summary cs;
      ceres::Solve(so, &problem, &cs);
      if (!cs.IsSolutionUsable()) {
        s.termination = "refinement failed: " + cs.message;
        return done(fail(SelfCalibError::kSolverFailed,
                         "estimate_relative_pose: Ceres refinement: " + cs.message));
      }
      // Standard deviation of the rotation vector from the curvature of the (robust) cost:
      // Ceres' covariance is for unit-variance residuals, so it is scaled by the residuals'
      // variance, and doubled because each match gives two almost equal residuals (its
      // distance in either image) that the solver counts as independent. It is the noise of
      // the matches only: a bias they share (a scene whose vertical parallax no rigid pose
      // explains) is not in it.
      {
        ceres::Covariance::Options co;
        co.num_threads = 1;
        ceres::Covariance cov(co);
        double c[9];
        const std::vector<std::pair<const double*, const double*>> blocks{{aa, aa}};
        if (cov.Compute(blocks, &problem) && cov.GetCovarianceBlock(aa, aa, c)) {
          double sq = 0;
          int n = 0;
          {
            std::vector<double> res;
            ceres::Problem::EvaluateOptions eo;
            eo.apply_loss_function = false;
            problem.Evaluate(eo, nullptr, &res, nullptr, nullptr);
            for (double e : res) sq += e * e, ++n;
          }
          const double var = n > 6 ? sq / double(n - 6) : 0.0;
          for (int k = 0; k < 3; ++k) s.rotation_std_rad[k] = std::sqrt(2.0 * var * c[4 * k]);
        }
      }
      Eigen::Vector3d w(aa[0], aa[1], aa[2]);
      const double ang = w.norm();
      R_rl = ang > 0 ? Eigen::AngleAxisd(ang, w / ang).toRotationMatrix()
                     : Eigen::Matrix3d::Identity();
      t_rl = Eigen::Vector3d(t[0], t[1], t[2]).normalized();
      s.refined = true;
      s.refine_rounds = round + 1;
      std::vector<int> again =
          epipolar_inliers(bl, br, R_rl, t_rl, focal_px, 2.0 * options.ransac_threshold_px);
      if (int(again.size()) < options.min_inliers) {
        s.termination = "too few inliers after refinement";
        return done(fail(SelfCalibError::kTooFewMatches,
                         "estimate_relative_pose: " + std::to_string(again.size()) +
                             " inliers of the refined pose, at least " +
                             std::to_string(options.min_inliers) + " needed"));
      }
      const bool settled = again == inliers;
      inliers = std::move(again);
      if (settled) break;
    }
  }
  // Cheirality: the epipolar residual does not change when t flips, and on a narrow-angle
  // pair RANSAC's pick among the essential matrix's decompositions was seen to flip it (dense
  // matches on aloe); keep the sign that puts more inliers in front of both cameras.
  if (count_in_front(bl, br, inliers, R_rl, -t_rl) > count_in_front(bl, br, inliers, R_rl, t_rl))
    t_rl = -t_rl;
  s.final_inliers = int(inliers.size());
  s.rms_after_px = epipolar_rms_px(bl, br, inliers, R_rl, t_rl, focal_px);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) pose.R_right_left[3 * r + c] = R_rl(r, c);
    pose.t_right_left_unit[r] = t_rl(r);
  }
  pose.inliers = inliers;
  s.termination =
      s.refined ? "converged: RANSAC + Ceres refinement" : "converged: RANSAC (no refinement)";
  return done(Result<RelativePose, SelfCalibError>(std::move(pose)));
}

Result<Correspondences, SelfCalibError> match_dense(
    const std::vector<cv::Mat>& left, const std::vector<cv::Mat>& right,
    const scene::StereoModel& model, const DenseRefineOptions& options,
    const std::vector<cv::Mat>& known_disparity_px) {
  std::string why;
  if (!options.IsValid(&why)) return fail(SelfCalibError::kInvalidOptions, why);
  if (!known_disparity_px.empty() && known_disparity_px.size() != left.size())
    return fail(SelfCalibError::kInvalidInput,
                "match_dense: " + std::to_string(known_disparity_px.size()) +
                    " known disparity maps for " + std::to_string(left.size()) +
                    " pairs (one per pair, or none)");
  if (left.empty() || left.size() != right.size())
    return fail(SelfCalibError::kInvalidInput, "match_dense: " + std::to_string(left.size()) +
                                                   " left and " + std::to_string(right.size()) +
                                                   " right images; one or more pairs expected");
  for (std::size_t i = 0; i < left.size(); ++i)
    if (left[i].empty() || right[i].empty())
      return fail(SelfCalibError::kInvalidInput,
                  "match_dense: pair " + std::to_string(i) + " has an empty image");
  for (std::size_t i = 0; i < known_disparity_px.size(); ++i)
    if (known_disparity_px[i].type() != CV_32FC1 || known_disparity_px[i].size() != left[i].size())
      return fail(SelfCalibError::kInvalidInput,
                  "match_dense: known disparity " + std::to_string(i) +
                      " must be CV_32FC1 of the image size (" + std::to_string(left[i].cols) + "x" +
                      std::to_string(left[i].rows) + ")");
  return dense_correspondences(left, right, model, options, known_disparity_px);
}

Result<scene::StereoModel, SelfCalibError> self_calibrate(const std::vector<cv::Mat>& left,
                                                          const std::vector<cv::Mat>& right,
                                                          const scene::StereoModel& intrinsics,
                                                          double baseline_m,
                                                          const SelfCalibrationOptions& options,
                                                          SelfCalibrationSummary* summary) {
  std::string why;
  if (!options.IsValid(&why)) return fail(SelfCalibError::kInvalidOptions, why);
  if (left.empty() || left.size() != right.size())
    return fail(SelfCalibError::kInvalidInput, "self_calibrate: " + std::to_string(left.size()) +
                                                   " left and " + std::to_string(right.size()) +
                                                   " right images; one or more pairs expected");
  if (!(baseline_m > 0) || !std::isfinite(baseline_m))
    return fail(SelfCalibError::kInvalidInput, "self_calibrate: baseline_m must be > 0 (metres)");
  SelfCalibrationSummary s;
  Correspondences all;
  for (std::size_t i = 0; i < left.size(); ++i) {
    MatchSummary ms;
    auto m = match_features(left[i], right[i], options.features, &ms);
    if (!m) return fail(m.error().code, "pair " + std::to_string(i) + ": " + m.error().message);
    all.left_px.insert(all.left_px.end(), m->left_px.begin(), m->left_px.end());
    all.right_px.insert(all.right_px.end(), m->right_px.begin(), m->right_px.end());
    s.matching.keypoints_left += ms.keypoints_left;
    s.matching.keypoints_right += ms.keypoints_right;
    s.matching.matches += ms.matches;
    s.matching.detect_ms += ms.detect_ms;
    s.matching.match_ms += ms.match_ms;
  }
  auto pose = estimate_relative_pose(all, intrinsics.left, intrinsics.right, options.pose, &s.pose);
  s.sparse_pose = s.pose;
  if (summary) *summary = s;
  if (!pose) return fail(pose.error().code, pose.error().message);
  scene::StereoModel model = intrinsics;
  auto set_pose = [&](const RelativePose& p) {
    model.R_right_left = p.R_right_left;
    for (int k = 0; k < 3; ++k) model.t_right_left_m[k] = baseline_m * p.t_right_left_unit[k];
    model.rms_px = s.pose.rms_after_px;
  };
  set_pose(*pose);
  const auto t0 = std::chrono::steady_clock::now();
  for (int it = 0; it < options.dense.iterations; ++it) {
    auto dense = dense_correspondences(left, right, model, options.dense, {});
    if (!dense) return fail(dense.error().code, dense.error().message);
    s.dense_correspondences = int(dense->left_px.size());
    auto p =
        estimate_relative_pose(*dense, intrinsics.left, intrinsics.right, options.pose, &s.pose);
    s.dense_ms = ms_since(t0);
    if (summary) *summary = s;
    if (!p)
      return fail(p.error().code,
                  "dense refinement round " + std::to_string(it + 1) + ": " + p.error().message);
    set_pose(*p);
  }
  if (summary) *summary = s;
  return model;
}

bool LeftReferenceOptions::IsValid(std::string* error) const {
  if (!(keep_left_max_error_px >= 0) || !std::isfinite(keep_left_max_error_px))
    return set_error(error, "keep_left_max_error_px must be >= 0 (pixels; 0 = always turn)");
  if (!(max_disparity_px >= 0) || !std::isfinite(max_disparity_px))
    return set_error(error, "max_disparity_px must be >= 0 (pixels)");
  if (keep_left_max_error_px > 0 && !(max_disparity_px > 0))
    return set_error(error,
                     "max_disparity_px must be > 0 (the scene's largest disparity plus doffs) "
                     "when keep_left_max_error_px > 0");
  return true;
}

Result<std::array<scene::CameraModel, 2>, SelfCalibError> left_reference_rectification(
    const scene::StereoModel& model) {
  return left_reference_rectification(model, LeftReferenceOptions{});
}

Result<std::array<scene::CameraModel, 2>, SelfCalibError> left_reference_rectification(
    const scene::StereoModel& model, const LeftReferenceOptions& options,
    LeftReferenceSummary* summary) {
  std::string why;
  if (!options.IsValid(&why))
    return fail(SelfCalibError::kInvalidOptions, "left_reference_rectification: " + why);
  if (summary) *summary = {};
  const auto& L = model.left;
  const auto& Rc = model.right;
  for (const auto* cam : {&L, &Rc})
    if (!(cam->fx() > 0 && cam->fy() > 0))
      return fail(SelfCalibError::kInvalidInput, "left_reference_rectification: camera '" +
                                                     cam->name + "' has no focal length in K");
  Eigen::Matrix3d R_rl;
  for (int k = 0; k < 9; ++k) R_rl(k / 3, k % 3) = model.R_right_left[k];
  const Eigen::Vector3d t(model.t_right_left_m[0], model.t_right_left_m[1],
                          model.t_right_left_m[2]);
  const double baseline = t.norm();
  if (!(baseline > 0) || !std::isfinite(baseline) || !R_rl.allFinite())
    return fail(SelfCalibError::kInvalidInput,
                "left_reference_rectification: the model needs a finite R and a non-zero baseline");
  // Right centre in the left frame and the smallest rotation that takes it onto +x.
  const Eigen::Vector3d c = (-R_rl.transpose() * t) / baseline;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  if (c.dot(x) < std::cos(std::numbers::pi / 4))
    return fail(
        SelfCalibError::kInvalidInput,
        "left_reference_rectification: the right camera centre is not right of the left one "
        "(more than 45 deg off the left x axis); swap left and right or use Rectifier");
  const double fx = L.fx(), fy = L.fy();
  // Keeping the left camera: the worst row and disparity error over the image's corners at
  // the largest disparity (both grow with |x|, |y| and d; zero at d = 0). With the right
  // camera parallel to the left and its centre at B c, a point at rectified left pixel
  // (x, y) (from the principal point) and disparity d = fx B / Z lands in the right image at
  // ((x - d c_x) / s, (y - (fy / fx) d c_y) / s), s = 1 - d c_z / fx.
  bool keep = false;
  if (options.keep_left_max_error_px > 0) {
    if (L.width_px <= 0 || L.height_px <= 0)
      return fail(SelfCalibError::kInvalidInput,
                  "left_reference_rectification: keeping the left camera needs its image size "
                  "(camera '" +
                      L.name + "' has width_px / height_px 0)");
    const double d = options.max_disparity_px, s = 1.0 - d * c.z() / fx;
    double bound = s > 0 ? 0.0 : INFINITY;
    const double xs[2] = {-L.cx(), L.width_px - 1 - L.cx()};
    const double ys[2] = {-L.cy(), L.height_px - 1 - L.cy()};
    for (int i = 0; i < 2 && s > 0; ++i)
      for (int j = 0; j < 2; ++j) {
        const double dy = ys[j] - (ys[j] - fy / fx * d * c.y()) / s;
        const double dd = xs[i] - (xs[i] - d * c.x()) / s - d * c.x();
        bound = std::max({bound, std::abs(dy), std::abs(dd)});
      }
    keep = bound <= options.keep_left_max_error_px;
    if (summary) *summary = {keep, bound};
  }
  const Eigen::Matrix3d R1 = keep ? Eigen::Matrix3d(Eigen::Matrix3d::Identity())
                                  : Eigen::Quaterniond::FromTwoVectors(c, x).toRotationMatrix();
  const Eigen::Matrix3d R2 = R1 * R_rl.transpose();
  std::array<scene::CameraModel, 2> out{L, Rc};
  // Principal point of the rectified pair: where the left camera's optical axis lands, so
  // that a turned left camera still frames what the left image shows (with the raw
  // principal point, a turn of the left camera by theta moved its view by f * theta: on
  // bench_selfcal's pairs 0.5-1 deg of baseline-direction error lost 5-18 px columns of the
  // left image). Both cameras move by the same amount: the disparity offset stays the
  // raw principal columns' difference, unless options.zero_disparity makes it 0.
  const Eigen::Vector3d axis = R1.col(2);
  const double shift_x = -fx * axis.x() / axis.z(), shift_y = -fy * axis.y() / axis.z();
  const double cx = L.cx() + shift_x, cy = L.cy() + shift_y;
  for (int side = 0; side < 2; ++side) {
    scene::CameraModel& cam = out[side];
    const Eigen::Matrix3d& Rr = side == 0 ? R1 : R2;
    for (int k = 0; k < 9; ++k) cam.R[k] = Rr(k / 3, k % 3);
    const double pcx = side == 0 || options.zero_disparity ? cx : Rc.cx() + shift_x;
    // Kept, the pair's baseline along x is the x component of the centre's offset.
    const double tx = keep ? -fx * baseline * c.x() : -fx * baseline;
    cam.P = {fx, 0, pcx, side == 0 ? 0.0 : tx, 0, fy, cy, 0, 0, 0, 1, 0};
  }
  return out;
}

}  // namespace argraph::stereo

#include <argraph/stereo/rectifier.h>

#include <cmath>
#include <cstdio>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace argraph::stereo {

bool RectifierOptions::IsValid(std::string* error) const {
  if (!(alpha == -1 || (alpha >= 0 && alpha <= 1))) {
    if (error) *error = "alpha must be -1 (OpenCV default) or in [0, 1]";
    return false;
  }
  if (interpolation != Interpolation::kLinear && interpolation != Interpolation::kCubic &&
      interpolation != Interpolation::kLanczos4) {
    if (error) *error = "interpolation must be kLinear, kCubic or kLanczos4";
    return false;
  }
  return true;
}

const char* to_string(RectifierOptions::Interpolation interpolation) {
  switch (interpolation) {
    case RectifierOptions::Interpolation::kLinear:
      return "linear";
    case RectifierOptions::Interpolation::kCubic:
      return "cubic";
    case RectifierOptions::Interpolation::kLanczos4:
      return "lanczos";
  }
  return "?";
}

bool parse_interpolation(const std::string& name, RectifierOptions::Interpolation* interpolation) {
  for (auto i : {RectifierOptions::Interpolation::kLinear, RectifierOptions::Interpolation::kCubic,
                 RectifierOptions::Interpolation::kLanczos4})
    if (name == to_string(i)) {
      *interpolation = i;
      return true;
    }
  return false;
}

namespace {
cv::Mat k_of(const scene::CameraModel& c) {
  return cv::Mat(3, 3, CV_64F, const_cast<double*>(c.K.data())).clone();
}
std::string size_str(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }
int cv_interpolation(RectifierOptions::Interpolation i) {
  switch (i) {
    case RectifierOptions::Interpolation::kCubic:
      return cv::INTER_CUBIC;
    case RectifierOptions::Interpolation::kLanczos4:
      return cv::INTER_LANCZOS4;
    case RectifierOptions::Interpolation::kLinear:
      break;
  }
  return cv::INTER_LINEAR;
}

// Both cameras carry a rectified projection and the right one a baseline (Tx): the
// calibrator's stereoRectify output or a self-calibrated file's left-reference
// rectification. A pinhole() camera's P = [K | 0] has no Tx, so a model of two such
// cameras does not.
bool carries_rectification(const scene::CameraModel& L, const scene::CameraModel& R) {
  return L.P[0] > 0 && R.P[0] > 0 && R.P[3] != 0;
}

// Empty when the cameras' R and P rectify the pose (R_right_left, t): both rectified frames
// the same up to a translation (R_r R_right_left R_l^T = I), and the right P's Tx = fx' times
// that translation's x; else what differs, in words. The translation's y and z may be
// non-zero within 3 degrees (left_reference_rectification's kept left camera leaves its
// small offset from the x axis in the pair).
std::string rectification_mismatch(const scene::StereoModel& m, double baseline) {
  const cv::Matx33d Rl(m.left.R.data()), Rr(m.right.R.data()), Rm(m.R_right_left.data());
  cv::Vec3d w;
  cv::Rodrigues(cv::Mat(Rr * Rm * Rl.t()), w);
  char buf[160];
  if (cv::norm(w) > 1e-6) {
    std::snprintf(buf, sizeof buf, "the rectified frames differ by %.3g mrad", 1e3 * cv::norm(w));
    return buf;
  }
  const cv::Vec3d t_rect = Rr * cv::Vec3d(m.t_right_left_m.data());
  const double tx = m.right.P[3] / m.right.P[0];
  if (std::abs(tx - t_rect[0]) > 1e-6 * baseline) {
    std::snprintf(buf, sizeof buf, "the right P's Tx / fx is %.9g m, the pose gives %.9g m", tx,
                  t_rect[0]);
    return buf;
  }
  if (std::hypot(t_rect[1], t_rect[2]) > std::tan(3.0 * CV_PI / 180.0) * std::abs(t_rect[0])) {
    std::snprintf(buf, sizeof buf,
                  "the baseline is %.2f deg off the rectified x axis (at most 3 expected)",
                  std::atan2(std::hypot(t_rect[1], t_rect[2]), std::abs(t_rect[0])) * 180 / CV_PI);
    return buf;
  }
  return {};
}
}  // namespace

Result<Rectifier, StereoError> Rectifier::create(const scene::StereoModel& model,
                                                 const RectifierOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(StereoError::kInvalidOptions, "RectifierOptions: " + why);
  const auto& L = model.left;
  const auto& R = model.right;
  if (!(L.fx() > 0 && L.fy() > 0 && R.fx() > 0 && R.fy() > 0))
    return fail(StereoError::kMissingCalibration,
                "stereo model: left/right camera matrix K has no focal length");
  if (L.width_px <= 0 || L.height_px <= 0)
    return fail(StereoError::kMissingCalibration, "stereo model: left image size is unset");
  if (L.width_px != R.width_px || L.height_px != R.height_px)
    return fail(StereoError::kSizeMismatch,
                "stereo model: left is " + size_str(L.width_px, L.height_px) + " but right is " +
                    size_str(R.width_px, R.height_px));
  const auto& t = model.t_right_left_m;
  const double baseline = std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
  if (!(baseline > 0) || !std::isfinite(baseline))
    return fail(StereoError::kMissingCalibration, "stereo model: baseline |t_right_left_m| is 0");
  for (double v : model.R_right_left)
    if (!std::isfinite(v)) return fail(StereoError::kInvalidInput, "stereo model: R is not finite");
  if (carries_rectification(L, R)) {
    if (const std::string bad = rectification_mismatch(model, baseline); !bad.empty())
      return fail(StereoError::kInvalidInput,
                  "stereo model: the cameras' rectification (R, P) does not belong to "
                  "R_right_left / t_right_left_m: " +
                      bad +
                      "; drop both cameras' R and P to rectify from the pose, or calibrate again");
    return create_from_cameras(L, R, options);
  }

  Rectifier r;
  r.interpolation_ = options.interpolation;
  r.replicate_border_ = options.replicate_border;
  try {
    const cv::Size size(L.width_px, L.height_px);
    cv::Mat K1 = k_of(L), K2 = k_of(R);
    cv::Mat D1(L.D, true), D2(R.D, true);
    cv::Mat Rm = cv::Mat(3, 3, CV_64F, const_cast<double*>(model.R_right_left.data())).clone();
    cv::Mat T = (cv::Mat_<double>(3, 1) << t[0], t[1], t[2]);
    cv::Mat R1, R2, P1, P2, Q;
    cv::stereoRectify(K1, D1.reshape(1, 1), K2, D2.reshape(1, 1), size, Rm, T, R1, R2, P1, P2, Q,
                      cv::CALIB_ZERO_DISPARITY, options.alpha, size);
    if (std::abs(P2.at<double>(1, 3)) > std::abs(P2.at<double>(0, 3)))
      return fail(StereoError::kUnsupported,
                  "stereo model: vertical rig (baseline mostly along y); only left/right pairs "
                  "are supported");
    if (P2.at<double>(0, 3) > 0)
      return fail(StereoError::kUnsupported,
                  "stereo model: the right camera is left of the left camera (t_right_left_m.x "
                  "> 0); swap left and right");
    cv::initUndistortRectifyMap(K1, D1.reshape(1, 1), R1, P1, size, CV_16SC2, r.map_left_1_,
                                r.map_left_2_);
    cv::initUndistortRectifyMap(K2, D2.reshape(1, 1), R2, P2, size, CV_16SC2, r.map_right_1_,
                                r.map_right_2_);
    StereoGeometry& g = r.geometry_;
    g.width_px = size.width;
    g.height_px = size.height;
    g.focal_px = P1.at<double>(0, 0);
    g.cx_px = P1.at<double>(0, 2);
    g.cy_px = P1.at<double>(1, 2);
    g.baseline_m = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
    g.doffs_px = P2.at<double>(0, 2) - P1.at<double>(0, 2);
    scene::CameraModel& c = r.rectified_left_;
    c = L;
    c.D.clear();
    for (int i = 0; i < 9; ++i) c.R[i] = R1.at<double>(i / 3, i % 3);
    for (int i = 0; i < 12; ++i) c.P[i] = P1.at<double>(i / 4, i % 4);
    c.K = {g.focal_px, 0, g.cx_px, 0, P1.at<double>(1, 1), g.cy_px, 0, 0, 1};
  } catch (const cv::Exception& e) {
    return fail(StereoError::kOpenCv, std::string("Rectifier::create: ") + e.what());
  }
  return r;
}

Result<Rectifier, StereoError> Rectifier::create_from_cameras(const scene::CameraModel& L,
                                                              const scene::CameraModel& R,
                                                              const RectifierOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(StereoError::kInvalidOptions, "RectifierOptions: " + why);
  if (!(L.fx() > 0 && L.fy() > 0 && R.fx() > 0 && R.fy() > 0))
    return fail(StereoError::kMissingCalibration,
                "camera calibration: left/right K has no focal length");
  if (!(L.P[0] > 0 && R.P[0] > 0))
    return fail(StereoError::kMissingCalibration,
                "camera calibration: no rectified projection P (a stereo calibration is needed)");
  if (L.width_px <= 0 || L.height_px <= 0 || L.width_px != R.width_px || L.height_px != R.height_px)
    return fail(StereoError::kSizeMismatch, "camera calibration: left is " +
                                                size_str(L.width_px, L.height_px) + ", right is " +
                                                size_str(R.width_px, R.height_px));
  if (std::abs(R.P[7]) > std::abs(R.P[3]))
    return fail(StereoError::kUnsupported,
                "camera calibration: vertical rig (P of the right camera has Ty); only "
                "left/right pairs are supported");
  if (R.P[3] == 0)
    return fail(StereoError::kMissingCalibration,
                "camera calibration: right P has Tx = 0 (no baseline)");
  if (R.P[3] > 0)
    return fail(StereoError::kUnsupported,
                "camera calibration: right P has Tx > 0 (cameras swapped?)");
  Rectifier r;
  r.interpolation_ = options.interpolation;
  r.replicate_border_ = options.replicate_border;
  try {
    const cv::Size size(L.width_px, L.height_px);
    for (int side = 0; side < 2; ++side) {
      const scene::CameraModel& c = side == 0 ? L : R;
      cv::Mat K = k_of(c);
      cv::Mat D(c.D, true);
      cv::Mat Rm = cv::Mat(3, 3, CV_64F, const_cast<double*>(c.R.data())).clone();
      cv::Mat P = (cv::Mat_<double>(3, 3) << c.P[0], c.P[1], c.P[2], c.P[4], c.P[5], c.P[6], c.P[8],
                   c.P[9], c.P[10]);
      cv::initUndistortRectifyMap(K, D.reshape(1, 1), Rm, P, size, CV_16SC2,
                                  side == 0 ? r.map_left_1_ : r.map_right_1_,
                                  side == 0 ? r.map_left_2_ : r.map_right_2_);
    }
  } catch (const cv::Exception& e) {
    return fail(StereoError::kOpenCv, std::string("Rectifier::create_from_cameras: ") + e.what());
  }
  StereoGeometry& g = r.geometry_;
  g.width_px = L.width_px;
  g.height_px = L.height_px;
  g.focal_px = L.P[0];
  g.cx_px = L.P[2];
  g.cy_px = L.P[6];
  g.baseline_m = -R.P[3] / R.P[0];
  g.doffs_px = R.P[2] - L.P[2];
  scene::CameraModel& c = r.rectified_left_;
  c = L;
  c.D.clear();
  c.K = {L.P[0], 0, L.P[2], 0, L.P[5], L.P[6], 0, 0, 1};
  return r;
}

Result<void, StereoError> Rectifier::rectify(const cv::Mat& left, const cv::Mat& right,
                                             cv::Mat* left_rect, cv::Mat* right_rect) const {
  if (left.empty() || right.empty())
    return fail(StereoError::kInvalidInput, "rectify: left or right image is empty");
  const int w = geometry_.width_px, h = geometry_.height_px;
  if (left.cols != w || left.rows != h || right.cols != w || right.rows != h)
    return fail(StereoError::kSizeMismatch, "rectify: calibrated for " + size_str(w, h) +
                                                " but got left " + size_str(left.cols, left.rows) +
                                                " and right " + size_str(right.cols, right.rows));
  try {
    const int border = replicate_border_ ? cv::BORDER_REPLICATE : cv::BORDER_CONSTANT;
    cv::remap(left, *left_rect, map_left_1_, map_left_2_, cv_interpolation(interpolation_), border);
    cv::remap(right, *right_rect, map_right_1_, map_right_2_, cv_interpolation(interpolation_),
              border);
  } catch (const cv::Exception& e) {
    return fail(StereoError::kOpenCv, std::string("rectify: ") + e.what());
  }
  return {};
}

Result<StereoGeometry, StereoError> geometry_from_middlebury(const scene::MiddleburyCalib& calib) {
  StereoGeometry g;
  g.width_px = calib.cam0.width_px;
  g.height_px = calib.cam0.height_px;
  g.focal_px = calib.cam0.fx();
  g.cx_px = calib.cam0.cx();
  g.cy_px = calib.cam0.cy();
  g.baseline_m = calib.baseline_m;
  g.doffs_px = calib.doffs_px;
  std::string why;
  if (!g.IsValid(&why)) return fail(StereoError::kMissingCalibration, "Middlebury calib: " + why);
  return g;
}

}  // namespace argraph::stereo

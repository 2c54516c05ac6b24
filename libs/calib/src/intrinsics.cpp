#include <argraph/calib/intrinsics.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/calib3d.hpp>

#include "cv_util.h"

namespace argraph::calib {

bool IntrinsicsOptions::IsValid(std::string* error) const {
  auto bad = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (min_views < 3) return bad("min_views must be >= 3");
  if (!(outlier_factor > 1)) return bad("outlier_factor must be > 1");
  if (!(outlier_floor_px >= 0)) return bad("outlier_floor_px must be >= 0");
  if (max_rejection_rounds < 0) return bad("max_rejection_rounds must be >= 0");
  if (!(max_rms_px > 0)) return bad("max_rms_px must be > 0");
  return true;
}

namespace {

struct CvViews {
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
};

CvViews to_cv(const std::vector<BoardObservation>& views, const std::vector<int>& used) {
  CvViews out;
  for (int i : used) {
    const auto& v = views[static_cast<size_t>(i)];
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> p;
    for (size_t k = 0; k < v.pixels_px.size(); ++k) {
      o.emplace_back(static_cast<float>(v.points_board_m[k].x()),
                     static_cast<float>(v.points_board_m[k].y()),
                     static_cast<float>(v.points_board_m[k].z()));
      p.emplace_back(static_cast<float>(v.pixels_px[k].x()), static_cast<float>(v.pixels_px[k].y()));
    }
    out.object.push_back(std::move(o));
    out.image.push_back(std::move(p));
  }
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

double reprojection_rms_px(const BoardObservation& view, const scene::CameraModel& camera,
                           const scene::Pose& T_camera_board) {
  std::vector<cv::Point3f> obj;
  for (const auto& p : view.points_board_m) {
    Eigen::Vector3d q = T_camera_board * p;
    obj.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()));
  }
  if (obj.empty()) return 0;
  std::vector<cv::Point2f> proj;
  cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), detail::camera_matrix(camera),
                    detail::dist_coeffs(camera), proj);
  double ss = 0;
  for (size_t i = 0; i < proj.size(); ++i) {
    const double dx = proj[i].x - view.pixels_px[i].x(), dy = proj[i].y - view.pixels_px[i].y();
    ss += dx * dx + dy * dy;
  }
  return std::sqrt(ss / static_cast<double>(proj.size()));
}

CalibResult<IntrinsicsResult> calibrate_intrinsics(const std::vector<BoardObservation>& views,
                                                   const IntrinsicsOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidInput, "intrinsics options: " + why);
  if (static_cast<int>(views.size()) < options.min_views)
    return fail(Error::kTooFewViews, "intrinsic calibration needs at least " +
                                         std::to_string(options.min_views) + " views with a board, got " +
                                         std::to_string(views.size()));
  const cv::Size size = views.front().image_size;
  for (size_t i = 0; i < views.size(); ++i) {
    const auto& v = views[i];
    const std::string name = "view " + std::to_string(i) + " (" + v.source + ")";
    if (v.image_size != size)
      return fail(Error::kInvalidInput, name + ": image size " + std::to_string(v.image_size.width) +
                                            "x" + std::to_string(v.image_size.height) +
                                            " differs from the first view's " +
                                            std::to_string(size.width) + "x" +
                                            std::to_string(size.height));
    if (size.width <= 0 || size.height <= 0)
      return fail(Error::kInvalidInput, name + ": image size is zero");
    if (v.pixels_px.size() != v.points_board_m.size())
      return fail(Error::kInvalidInput, name + ": " + std::to_string(v.pixels_px.size()) +
                                            " pixels but " + std::to_string(v.points_board_m.size()) +
                                            " board points");
    if (v.pixels_px.size() < 4)
      return fail(Error::kInvalidInput, name + ": fewer than 4 corners");
    for (size_t k = 0; k < v.pixels_px.size(); ++k)
      if (!detail::finite(v.pixels_px[k]) || !detail::finite(v.points_board_m[k]))
        return fail(Error::kInvalidInput, name + ": point " + std::to_string(k) + " is not finite");
  }

  std::vector<int> used(views.size());
  for (size_t i = 0; i < views.size(); ++i) used[i] = static_cast<int>(i);
  IntrinsicsResult result;
  result.summary.views.resize(views.size());
  for (size_t i = 0; i < views.size(); ++i) {
    result.summary.views[i].source = views[i].source;
    result.summary.views[i].num_points = static_cast<int>(views[i].pixels_px.size());
  }

  int flags = 0;
  if (options.rational_model) flags |= cv::CALIB_RATIONAL_MODEL;
  cv::Mat K, D;
  std::vector<cv::Mat> rvecs, tvecs;
  double rms = -1;
  std::string termination;
  try {
    for (int round = 0;; ++round) {
      if (static_cast<int>(used.size()) < options.min_views)
        return fail(Error::kTooFewViews, "only " + std::to_string(used.size()) +
                                             " views left after rejecting outliers, need " +
                                             std::to_string(options.min_views));
      CvViews cvv = to_cv(views, used);
      K = cv::Mat();
      D = cv::Mat();
      rvecs.clear();
      tvecs.clear();
      rms = cv::calibrateCamera(cvv.object, cvv.image, size, K, D, rvecs, tvecs, flags);
      result.summary.rounds = round + 1;
      if (!std::isfinite(rms)) return fail(Error::kSolverFailed, "calibrateCamera returned a non-finite RMS");
      // Per-view RMS with this model.
      std::vector<double> view_rms(used.size());
      for (size_t j = 0; j < used.size(); ++j) {
        std::vector<cv::Point2f> proj;
        cv::projectPoints(cvv.object[j], rvecs[j], tvecs[j], K, D, proj);
        double ss = 0;
        for (size_t k = 0; k < proj.size(); ++k) {
          const cv::Point2f d = proj[k] - cvv.image[j][k];
          ss += d.x * d.x + d.y * d.y;
        }
        view_rms[j] = std::sqrt(ss / static_cast<double>(proj.size()));
        auto& rep = result.summary.views[static_cast<size_t>(used[j])];
        rep.rms_px = view_rms[j];
        rep.T_camera_board = detail::pose_from_rvec_tvec(rvecs[j], tvecs[j]);
      }
      if (round >= options.max_rejection_rounds) {
        termination = "stopped after " + std::to_string(round + 1) + " calibration rounds (limit)";
        break;
      }
      const double med = median(view_rms);
      const double limit = std::max(options.outlier_factor * med, options.outlier_floor_px);
      std::vector<int> keep;
      for (size_t j = 0; j < used.size(); ++j) {
        if (view_rms[j] > limit) {
          auto& rep = result.summary.views[static_cast<size_t>(used[j])];
          rep.rejected = true;
          std::ostringstream os;
          os << "view RMS " << view_rms[j] << " px > " << limit << " px (max of "
             << options.outlier_factor << " x median " << med << " px and floor "
             << options.outlier_floor_px << " px)";
          rep.reason = os.str();
        } else {
          keep.push_back(used[j]);
        }
      }
      if (keep.size() == used.size()) {
        termination = "converged: no outlier view after " + std::to_string(round + 1) + " round(s)";
        break;
      }
      used = std::move(keep);
    }
  } catch (const cv::Exception& e) {
    return fail(Error::kSolverFailed, std::string("calibrateCamera failed: ") + e.what());
  }

  auto& cam = result.camera;
  cam.name = options.camera_name;
  cam.frame_id = options.frame_id;
  cam.width_px = size.width;
  cam.height_px = size.height;
  cam.distortion_model = options.rational_model ? "rational_polynomial" : "plumb_bob";
  for (int i = 0; i < 9; ++i) cam.K[static_cast<size_t>(i)] = K.at<double>(i / 3, i % 3);
  cam.D.assign(D.ptr<double>(), D.ptr<double>() + D.total());
  cam.D.resize(options.rational_model ? 8 : 5, 0.0);
  cam.P = {cam.K[0], cam.K[1], cam.K[2], 0, cam.K[3], cam.K[4], cam.K[5], 0, 0, 0, 1, 0};
  cam.rms_px = rms;
  auto& s = result.summary;
  s.used_views = static_cast<int>(used.size());
  s.rejected_views = static_cast<int>(views.size() - used.size());
  s.rms_px = rms;
  s.meets_quality = rms <= options.max_rms_px;
  std::ostringstream os;
  os << termination << "; " << s.used_views << " views used, " << s.rejected_views << " rejected; RMS "
     << rms << " px " << (s.meets_quality ? "<=" : ">") << " threshold " << options.max_rms_px << " px";
  s.termination = os.str();
  return result;
}

CalibResult<void> save_intrinsics(const std::string& path, const IntrinsicsResult& result,
                                  scene::CameraFileFormat format) {
  if (!result.summary.meets_quality)
    return fail(Error::kQualityThreshold, "not writing " + path + ": calibration misses its quality threshold (" +
                                              result.summary.termination + ")");
  auto w = scene::write_camera_model(path, result.camera, format);
  if (!w) return fail(Error::kIo, w.error().message);
  return {};
}

}  // namespace argraph::calib

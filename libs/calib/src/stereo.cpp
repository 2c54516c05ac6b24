#include <argraph/calib/stereo.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "cv_util.h"

namespace argraph::calib {

bool StereoOptions::IsValid(std::string* error) const {
  if (!intrinsics.IsValid(error)) return false;
  auto bad = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (!(rectify_alpha == -1.0 || (rectify_alpha >= 0 && rectify_alpha <= 1)))
    return bad("rectify_alpha must be -1 or in [0, 1]");
  if (!(max_rms_px > 0)) return bad("max_rms_px must be > 0");
  if (!(max_vertical_disparity_px > 0)) return bad("max_vertical_disparity_px must be > 0");
  return true;
}

namespace {

void to_array(const cv::Mat& m, double* out, int n) {
  cv::Mat d;
  m.convertTo(d, CV_64F);
  for (int i = 0; i < n; ++i) out[i] = d.at<double>(i / d.cols, i % d.cols);
}

}  // namespace

CalibResult<StereoResult> calibrate_stereo(const std::vector<BoardObservation>& left,
                                           const std::vector<BoardObservation>& right,
                                           const StereoOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(Error::kInvalidInput, "stereo options: " + why);
  if (left.size() != right.size())
    return fail(Error::kInvalidInput, "stereo calibration needs matching pairs: " +
                                          std::to_string(left.size()) + " left views but " +
                                          std::to_string(right.size()) + " right views");
  if (static_cast<int>(left.size()) < options.intrinsics.min_views)
    return fail(Error::kTooFewViews, "stereo calibration needs at least " +
                                         std::to_string(options.intrinsics.min_views) + " pairs, got " +
                                         std::to_string(left.size()));
  if (left.front().image_size != right.front().image_size)
    return fail(Error::kInvalidInput, "left and right images differ in size");

  IntrinsicsOptions lo = options.intrinsics, ro = options.intrinsics;
  lo.camera_name = "left";
  lo.frame_id = options.intrinsics.frame_id + "_left";
  ro.camera_name = "right";
  ro.frame_id = options.intrinsics.frame_id + "_right";
  auto L = calibrate_intrinsics(left, lo);
  if (!L) return fail(L.error().code, "left camera: " + L.error().message);
  auto R = calibrate_intrinsics(right, ro);
  if (!R) return fail(R.error().code, "right camera: " + R.error().message);

  // Pairs: corners seen in both views, by id; skip pairs with a rejected view.
  StereoResult result;
  auto& reports = result.summary.pairs;
  reports.resize(left.size());
  std::vector<std::vector<cv::Point3f>> all_obj;
  std::vector<std::vector<cv::Point2f>> all_l, all_r;
  std::vector<size_t> input_of;  // all_* index -> input pair
  for (size_t i = 0; i < left.size(); ++i) {
    auto& rep = reports[i];
    rep.left_source = left[i].source;
    rep.right_source = right[i].source;
    if (L->summary.views[i].rejected || R->summary.views[i].rejected) {
      rep.rejected = true;
      rep.reason = L->summary.views[i].rejected
                       ? "left view rejected: " + L->summary.views[i].reason
                       : "right view rejected: " + R->summary.views[i].reason;
      continue;
    }
    std::map<int, size_t> right_by_id;
    for (size_t k = 0; k < right[i].ids.size(); ++k) right_by_id[right[i].ids[k]] = k;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> a, b;
    for (size_t k = 0; k < left[i].ids.size(); ++k) {
      auto it = right_by_id.find(left[i].ids[k]);
      if (it == right_by_id.end()) continue;
      const auto& p = left[i].points_board_m[k];
      o.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      a.emplace_back(static_cast<float>(left[i].pixels_px[k].x()), static_cast<float>(left[i].pixels_px[k].y()));
      b.emplace_back(static_cast<float>(right[i].pixels_px[it->second].x()),
                     static_cast<float>(right[i].pixels_px[it->second].y()));
    }
    rep.num_points = static_cast<int>(o.size());
    if (o.size() < 4) {
      rep.rejected = true;
      rep.reason = "fewer than 4 corners seen in both views";
      continue;
    }
    all_obj.push_back(std::move(o));
    all_l.push_back(std::move(a));
    all_r.push_back(std::move(b));
    input_of.push_back(i);
  }

  const cv::Size size = left.front().image_size;
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> pl, pr;
  try {
    cv::Mat K1 = detail::camera_matrix(L->camera), D1 = detail::dist_coeffs(L->camera);
    cv::Mat K2 = detail::camera_matrix(R->camera), D2 = detail::dist_coeffs(R->camera);
    cv::Mat Rm, T, E, F;
    int flags = options.fix_intrinsics ? cv::CALIB_FIX_INTRINSIC : cv::CALIB_USE_INTRINSIC_GUESS;
    if (options.intrinsics.rational_model) flags |= cv::CALIB_RATIONAL_MODEL;
    const cv::Mat K1_0 = K1.clone(), D1_0 = D1.clone(), K2_0 = K2.clone(), D2_0 = D2.clone();
    std::vector<size_t> used(all_obj.size());
    for (size_t j = 0; j < used.size(); ++j) used[j] = j;
    double rms = -1;
    const auto& io = options.intrinsics;
    for (int round = 0;; ++round) {
      if (static_cast<int>(used.size()) < io.min_views)
        return fail(Error::kTooFewViews,
                    "only " + std::to_string(used.size()) +
                        " usable stereo pairs (both views valid, >= 4 common corners, not "
                        "outliers), need " +
                        std::to_string(io.min_views));
      obj.clear(), pl.clear(), pr.clear();
      for (size_t j : used) {
        obj.push_back(all_obj[j]);
        pl.push_back(all_l[j]);
        pr.push_back(all_r[j]);
      }
      // Each round starts from the per-camera intrinsics (a refining fit changes them).
      K1 = K1_0.clone(), D1 = D1_0.clone(), K2 = K2_0.clone(), D2 = D2_0.clone();
      cv::Mat per_view;  // N x 2: RMS of each pair in the left and the right image
      rms = cv::stereoCalibrate(
          obj, pl, pr, K1, D1, K2, D2, size, Rm, T, E, F, per_view, flags,
          cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-6));
      if (!std::isfinite(rms))
        return fail(Error::kSolverFailed, "stereoCalibrate returned a non-finite RMS");
      std::vector<double> pair_rms(used.size());
      for (size_t j = 0; j < used.size(); ++j) {
        const double el = per_view.at<double>(static_cast<int>(j), 0),
                     er = per_view.at<double>(static_cast<int>(j), 1);
        pair_rms[j] = std::sqrt(0.5 * (el * el + er * er));
        reports[input_of[used[j]]].rms_px = pair_rms[j];
      }
      if (round >= io.max_rejection_rounds) break;
      std::vector<double> sorted = pair_rms;
      std::nth_element(sorted.begin(),
                       sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                       sorted.end());
      const double med = sorted[sorted.size() / 2];
      const double limit = std::max(io.outlier_factor * med, io.outlier_floor_px);
      std::vector<size_t> keep;
      for (size_t j = 0; j < used.size(); ++j) {
        if (pair_rms[j] > limit) {
          auto& rep = reports[input_of[used[j]]];
          rep.rejected = true;
          std::ostringstream os;
          os << "pair RMS " << pair_rms[j] << " px > " << limit << " px (max of "
             << io.outlier_factor << " x median " << med << " px and floor " << io.outlier_floor_px
             << " px): the two views do not show the board at one rig pose";
          rep.reason = os.str();
        } else {
          keep.push_back(used[j]);
        }
      }
      if (keep.size() == used.size()) break;
      used = std::move(keep);
    }
    cv::Mat R1, R2, P1, P2;
    cv::stereoRectify(K1, D1, K2, D2, size, Rm, T, R1, R2, P1, P2, result.Q, cv::CALIB_ZERO_DISPARITY,
                      options.rectify_alpha, size);
    cv::initUndistortRectifyMap(K1, D1, R1, P1, size, CV_32FC1, result.map_left_x, result.map_left_y);
    cv::initUndistortRectifyMap(K2, D2, R2, P2, size, CV_32FC1, result.map_right_x, result.map_right_y);

    // Vertical disparity of the matching corners after rectification.
    double sum = 0, worst = 0;
    size_t n = 0;
    for (size_t i = 0; i < obj.size(); ++i) {
      std::vector<cv::Point2f> ul, ur;
      cv::undistortPoints(pl[i], ul, K1, D1, R1, P1);
      cv::undistortPoints(pr[i], ur, K2, D2, R2, P2);
      for (size_t k = 0; k < ul.size(); ++k) {
        const double d = std::abs(static_cast<double>(ul[k].y) - ur[k].y);
        sum += d;
        worst = std::max(worst, d);
        ++n;
      }
    }

    auto& m = result.model;
    m.left = L->camera;
    m.right = R->camera;
    // stereoCalibrate with USE_INTRINSIC_GUESS may have refined K, D.
    to_array(K1, m.left.K.data(), 9);
    to_array(K2, m.right.K.data(), 9);
    m.left.D.assign(D1.ptr<double>(), D1.ptr<double>() + D1.total());
    m.right.D.assign(D2.ptr<double>(), D2.ptr<double>() + D2.total());
    to_array(R1, m.left.R.data(), 9);
    to_array(R2, m.right.R.data(), 9);
    to_array(P1, m.left.P.data(), 12);
    to_array(P2, m.right.P.data(), 12);
    to_array(Rm, m.R_right_left.data(), 9);
    to_array(T, m.t_right_left_m.data(), 3);
    m.rms_px = rms;

    auto& s = result.summary;
    s.pairs_used = static_cast<int>(obj.size());
    s.pairs_rejected = static_cast<int>(std::count_if(
        s.pairs.begin(), s.pairs.end(), [](const StereoPairReport& p) { return p.rejected; }));
    s.rms_px = rms;
    s.mean_vertical_disparity_px = n ? sum / static_cast<double>(n) : -1;
    s.max_vertical_disparity_px = worst;
    s.left = L->summary;
    s.right = R->summary;
    s.meets_quality = rms <= options.max_rms_px &&
                      s.mean_vertical_disparity_px <= options.max_vertical_disparity_px &&
                      L->summary.meets_quality && R->summary.meets_quality;
    std::ostringstream os;
    os << "stereo fit on " << s.pairs_used << " pairs (" << s.pairs_rejected << " rejected): RMS "
       << rms << " px (max " << options.max_rms_px << "), mean vertical disparity "
       << s.mean_vertical_disparity_px << " px (max " << options.max_vertical_disparity_px
       << "), baseline " << m.baseline_m() << " m; " << (s.meets_quality ? "meets" : "misses")
       << " quality";
    s.termination = os.str();
  } catch (const cv::Exception& e) {
    return fail(Error::kSolverFailed, std::string("stereo calibration failed: ") + e.what());
  }
  return result;
}

CalibResult<std::pair<std::vector<BoardObservation>, std::vector<BoardObservation>>> detect_stereo_pairs(
    const std::vector<std::string>& left_paths, const std::vector<std::string>& right_paths,
    const BoardSpec& board, const BoardDetectionOptions& options, std::vector<std::string>* failures) {
  if (left_paths.size() != right_paths.size())
    return fail(Error::kInvalidInput, "stereo: " + std::to_string(left_paths.size()) + " left images but " +
                                          std::to_string(right_paths.size()) + " right images");
  std::pair<std::vector<BoardObservation>, std::vector<BoardObservation>> out;
  for (size_t i = 0; i < left_paths.size(); ++i) {
    std::vector<std::string> f;
    auto l = detect_board_in_files({left_paths[i]}, board, options, &f);
    auto r = detect_board_in_files({right_paths[i]}, board, options, &f);
    if (l.size() == 1 && r.size() == 1) {
      out.first.push_back(std::move(l[0]));
      out.second.push_back(std::move(r[0]));
    } else if (failures) {
      for (auto& m : f) failures->push_back("pair " + std::to_string(i) + ": " + m);
    }
  }
  return out;
}

CalibResult<void> save_stereo(const std::string& path, const StereoResult& result) {
  if (!result.summary.meets_quality)
    return fail(Error::kQualityThreshold, "not writing " + path + ": stereo calibration misses its quality threshold (" +
                                              result.summary.termination + ")");
  auto w = scene::write_stereo_model(path, result.model);
  if (!w) return fail(Error::kIo, w.error().message);
  return {};
}

}  // namespace argraph::calib

// bench_calib: registration accuracy and time against pixel noise and outliers (ours: OpenGV
// P3P-RANSAC + Ceres; peers in the same run: OpenCV solvePnPRansac with EPnP and SQPnP, each
// followed by solvePnPRefineLM on its inliers; reference: ml_true_inliers, solvePnPRefineLM
// started at the true pose on exactly the true inliers -- the maximum-likelihood pose an
// estimator that finds every inlier reaches, not a method), and marker-tracker frames/s at 640x480
// on one core (ours with and without the previous-pose prior, and with one adaptive-threshold pass
// instead of OpenCV's three; peer: cv::aruco detectMarkers +
// estimatePoseBoard). One JSON object per line on stdout.
//   bench_calib [--trials N] [--points N] [--frames N] [--only registration|tracker|chessboard]
// The registration rows are medians over the trials (the same poses and seeds for every
// impl): with 30 trials the median of two estimators near the maximum-likelihood pose differs
// by chance by ~10%, hence the default of 200. Each cell then prints one registration_paired
// line per OpenCV peer: the gap between the medians with a 95% bootstrap interval over the
// same trials, and whether ours is not worse (the interval reaches 0 on both metrics).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/calib/intrinsics.h>
#include <argraph/calib/markers.h>
#include <argraph/calib/registration.h>
#include <argraph/calib/synthetic.h>

using namespace argraph;
using Clock = std::chrono::steady_clock;

namespace {

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

scene::Pose pose_of(double rx, double ry, double rz, const Eigen::Vector3d& t) {
  scene::Pose T = scene::Pose::Identity();
  T.linear() = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

struct Stats {
  std::vector<double> rot, tr, ms;
  int failures = 0;
  // Per trial, in trial order (+inf where the method failed: worse than any estimate).
  std::vector<double> rot_t, tr_t;
  void add(double r, double t, double m) {
    rot.push_back(r), tr.push_back(t), ms.push_back(m), rot_t.push_back(r), tr_t.push_back(t);
  }
  void fail() {
    ++failures;
    rot_t.push_back(INFINITY), tr_t.push_back(INFINITY);
  }
};

// Paired comparison of two methods over the same trials: the difference of their medians
// (ours - peer) with a 95% bootstrap interval (trials resampled jointly, 2000 times, fixed
// seed), and the share of trials where ours is at least as close. Ours counts as "not worse"
// on a metric when the interval reaches 0 or below: the data then give no evidence that it
// is less accurate (a median gap smaller than the trials can resolve is a tie, not a loss).
struct Paired {
  double diff = 0, lo = 0, hi = 0, ours_not_farther = 0;
};
Paired compare(const std::vector<double>& ours, const std::vector<double>& peer) {
  Paired p;
  const std::size_t n = std::min(ours.size(), peer.size());
  if (n == 0) return p;
  auto med = [](std::vector<double>& v) {
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  std::vector<double> a(ours.begin(), ours.begin() + std::ptrdiff_t(n)),
      b(peer.begin(), peer.begin() + std::ptrdiff_t(n));
  p.diff = med(a) - med(b);
  for (std::size_t i = 0; i < n; ++i) p.ours_not_farther += ours[i] <= peer[i] ? 1.0 : 0.0;
  p.ours_not_farther /= double(n);
  std::mt19937 rng(1);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  std::vector<double> diffs;
  for (int r = 0; r < 2000; ++r) {
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t k = pick(rng);
      a[i] = ours[k], b[i] = peer[k];
    }
    diffs.push_back(med(a) - med(b));
  }
  std::sort(diffs.begin(), diffs.end());
  p.lo = diffs[std::size_t(0.025 * double(diffs.size()))];
  p.hi = diffs[std::size_t(0.975 * double(diffs.size())) - 1];
  return p;
}

void print_paired(const char* peer, double noise, double outliers, const Stats& ours,
                  const Stats& other) {
  const Paired r = compare(ours.rot_t, other.rot_t), t = compare(ours.tr_t, other.tr_t);
  auto fin = [](double x) { return std::isfinite(x) ? x : 1e9; };
  std::printf(
      "{\"bench\":\"registration_paired\",\"ours\":\"argraph\",\"peer\":\"%s\",\"noise_px\":%.2f,"
      "\"outliers\":%.2f,\"trials\":%zu,\"rot_median_diff_deg\":%.5f,\"rot_diff_ci95\":[%.5f,%.5f],"
      "\"rot_ours_not_farther\":%.3f,\"trans_median_diff_pct\":%.5f,\"trans_diff_ci95\":[%.5f,%.5f]"
      ","
      "\"trans_ours_not_farther\":%.3f,\"ours_not_worse\":%s}\n",
      peer, noise, outliers, ours.rot_t.size(), fin(r.diff), fin(r.lo), fin(r.hi),
      r.ours_not_farther, fin(t.diff), fin(t.lo), fin(t.hi), t.ours_not_farther,
      r.lo <= 0 && t.lo <= 0 ? "true" : "false");
  std::fflush(stdout);
}

void print(const char* impl, double noise, double outliers, int points, const Stats& s) {
  std::printf(
      "{\"bench\":\"registration\",\"impl\":\"%s\",\"noise_px\":%.2f,\"outliers\":%.2f,\"points\":%"
      "d,"
      "\"trials\":%zu,\"failures\":%d,\"rot_err_deg\":%.5f,\"trans_err_pct\":%.5f,\"rot_err_deg_"
      "p90\":%.5f,"
      "\"ms\":%.4f}\n",
      impl, noise, outliers, points, s.rot.size() + s.failures, s.failures, median(s.rot),
      median(s.tr),
      [&]() -> double {
        auto v = s.rot;
        if (v.empty()) return NAN;
        std::sort(v.begin(), v.end());
        return v[std::min(v.size() - 1, v.size() * 9 / 10)];
      }(),
      median(s.ms));
  std::fflush(stdout);
}

scene::Pose from_cv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  scene::Pose T = scene::Pose::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) T.linear()(i, j) = R.at<double>(i, j);
    T.translation()(i) = tvec.at<double>(i);
  }
  return T;
}

void bench_registration(int trials, int points) {
  auto cam = scene::CameraModel::pinhole(640, 480, 600, 605, 322, 241);
  cam.D = {-0.21, 0.06, 0.0008, -0.0005, 0.0};
  cv::Mat K(3, 3, CV_64F, cam.K.data()), D(1, 5, CV_64F, cam.D.data());
  const double threshold_px = 2.0;
  for (double noise : {0.0, 0.5, 1.0, 2.0}) {
    for (double outliers : {0.0, 0.1, 0.3, 0.5}) {
      Stats ours, epnp, sqpnp, ml;
      for (int t = 0; t < trials; ++t) {
        const scene::Pose truth =
            pose_of(0.4 * std::sin(t), 0.5 * std::cos(1.7 * t), 0.3 * t,
                    Eigen::Vector3d(0.05 * std::sin(3.0 * t), 0.03, 1.0 + 0.02 * t));
        const auto s =
            calib::make_synthetic_landmarks(points, truth, cam, noise, outliers, 1000 + t);
        const double dist = truth.translation().norm();
        {
          calib::RegistrationOptions o;
          o.ransac_threshold_px = threshold_px;
          o.compute_covariance = false;
          const auto t0 = Clock::now();
          auto r = calib::register_landmarks(s.points_object_m, s.pixels_px, cam, o);
          const double ms = ms_since(t0);
          if (r) {
            ours.add(calib::rotation_error_deg(r->T_camera_object, truth),
                     100 * calib::translation_error_m(r->T_camera_object, truth) / dist, ms);
          } else {
            ours.fail();
          }
        }
        std::vector<cv::Point3d> obj;
        std::vector<cv::Point2d> img;
        for (size_t i = 0; i < s.pixels_px.size(); ++i) {
          obj.emplace_back(s.points_object_m[i].x(), s.points_object_m[i].y(),
                           s.points_object_m[i].z());
          img.emplace_back(s.pixels_px[i].x(), s.pixels_px[i].y());
        }
        {
          // Reference: least squares on the true inliers from the true pose (not timed).
          std::vector<cv::Point3d> oi;
          std::vector<cv::Point2d> ii;
          for (size_t i = 0; i < s.pixels_px.size(); ++i)
            if (!s.is_outlier[i]) oi.push_back(obj[i]), ii.push_back(img[i]);
          cv::Mat R(3, 3, CV_64F), rvec, tvec(3, 1, CV_64F);
          for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) R.at<double>(i, j) = truth.linear()(i, j);
            tvec.at<double>(i) = truth.translation()(i);
          }
          cv::Rodrigues(R, rvec);
          cv::solvePnPRefineLM(
              oi, ii, K, D, rvec, tvec,
              cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-12));
          const scene::Pose T = from_cv(rvec, tvec);
          ml.add(calib::rotation_error_deg(T, truth),
                 100 * calib::translation_error_m(T, truth) / dist, 0);
        }
        for (int flag : {cv::SOLVEPNP_EPNP, cv::SOLVEPNP_SQPNP}) {
          Stats& st = flag == cv::SOLVEPNP_EPNP ? epnp : sqpnp;
          cv::Mat rvec, tvec, inl;
          const auto t0 = Clock::now();
          bool ok = false;
          try {
            ok = cv::solvePnPRansac(obj, img, K, D, rvec, tvec, false, 500,
                                    static_cast<float>(threshold_px), 0.999, inl, flag);
            if (ok && inl.rows >= 4) {
              std::vector<cv::Point3d> o2;
              std::vector<cv::Point2d> i2;
              for (int k = 0; k < inl.rows; ++k) {
                o2.push_back(obj[static_cast<size_t>(inl.at<int>(k))]);
                i2.push_back(img[static_cast<size_t>(inl.at<int>(k))]);
              }
              cv::solvePnPRefineLM(o2, i2, K, D, rvec, tvec);
            }
          } catch (const cv::Exception&) {
            ok = false;
          }
          const double ms = ms_since(t0);
          if (ok) {
            const scene::Pose T = from_cv(rvec, tvec);
            st.add(calib::rotation_error_deg(T, truth),
                   100 * calib::translation_error_m(T, truth) / dist, ms);
          } else {
            st.fail();
          }
        }
      }
      print("argraph", noise, outliers, points, ours);
      print("opencv_epnp", noise, outliers, points, epnp);
      print("opencv_sqpnp", noise, outliers, points, sqpnp);
      print("ml_true_inliers", noise, outliers, points, ml);
      print_paired("opencv_epnp", noise, outliers, ours, epnp);
      print_paired("opencv_sqpnp", noise, outliers, ours, sqpnp);
    }
  }
}

void bench_tracker(int frames) {
  cv::setNumThreads(1);
  const auto cam = scene::CameraModel::pinhole(640, 480, 600, 600, 319.5, 239.5);
  calib::MarkerScene scene;
  calib::MarkerObject o;
  o.kind = calib::MarkerObjectKind::kGridBoard;
  o.markers_x = 5;
  o.markers_y = 7;
  o.marker_m = 0.04;
  o.separation_m = 0.01;
  // cv::aruco 4.6 boards: y down, z into the board; flip so the face looks along world +z.
  o.T_world_object.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  o.T_world_object.translation() = Eigen::Vector3d(-0.12, 0.17, 0);
  scene.objects.push_back(o);
  // A slowly moving camera 0.6 m above the board.
  std::vector<cv::Mat> images;
  std::vector<scene::Pose> truths;
  for (int k = 0; k < 8; ++k) {
    scene::Pose T_world_camera =
        pose_of(M_PI + 0.02 * k, 0.015 * k, 0.01 * k, Eigen::Vector3d(0.005 * k, 0, 0.6));
    truths.push_back(T_world_camera.inverse());
    calib::SyntheticViewOptions so;
    so.noise_sigma = 2.0;
    so.seed = 10 + k;
    auto img = calib::render_marker_scene(scene, cam, truths.back(), so);
    if (!img) {
      std::fprintf(stderr, "bench_calib: %s\n", img.error().message.c_str());
      return;
    }
    images.push_back(*img);
  }
  for (const char* impl :
       {"argraph", "argraph_no_prior", "argraph_one_threshold", "opencv_aruco"}) {
    calib::MarkerTrackerOptions to;
    if (std::strcmp(impl, "argraph_one_threshold") == 0)
      to.threshold_window_min_px = to.threshold_window_max_px = 13;  // one thresholding pass
    auto tracker = calib::MarkerTracker::create(scene, cam, to);
    if (!tracker) return;
    auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
    auto board = cv::aruco::GridBoard::create(5, 7, 0.04f, 0.01f, dict);
    auto params = cv::aruco::DetectorParameters::create();
    params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
    cv::Mat K(3, 3, CV_64F, const_cast<double*>(cam.K.data())), D = cv::Mat::zeros(1, 5, CV_64F);
    std::vector<double> rot;
    int ok = 0;
    const auto t0 = Clock::now();
    for (int f = 0; f < frames; ++f) {
      const size_t k = static_cast<size_t>(f) % images.size();
      if (std::strcmp(impl, "opencv_aruco") == 0) {
        std::vector<std::vector<cv::Point2f>> c;
        std::vector<int> ids;
        cv::aruco::detectMarkers(images[k], dict, c, ids, params);
        cv::Vec3d rvec, tvec;
        if (cv::aruco::estimatePoseBoard(c, ids, board, K, D, rvec, tvec) > 0) {
          ++ok;
          cv::Mat T_board = (cv::Mat_<double>(3, 1) << tvec[0], tvec[1], tvec[2]);
          cv::Mat R_board = (cv::Mat_<double>(3, 1) << rvec[0], rvec[1], rvec[2]);
          rot.push_back(calib::rotation_error_deg(
              from_cv(R_board, T_board) * o.T_world_object.inverse(), truths[k]));
        }
      } else {
        if (std::strcmp(impl, "argraph_no_prior") == 0) tracker->reset();
        auto e = tracker->estimate(images[k]);
        if (e) {
          ++ok;
          rot.push_back(calib::rotation_error_deg(e->T_camera_world, truths[k]));
        }
      }
    }
    const double ms = ms_since(t0);
    std::printf(
        "{\"bench\":\"tracker\",\"impl\":\"%s\",\"width\":640,\"height\":480,\"markers\":35,"
        "\"threads\":1,"
        "\"frames\":%d,\"ok\":%d,\"fps\":%.1f,\"ms_per_frame\":%.3f,\"rot_err_deg\":%.4f}\n",
        impl, frames, ok, 1000.0 * frames / ms, ms / frames, median(rot));
    std::fflush(stdout);
  }
}

// Chessboard targets through the tracker on the opencv-doc left images (9x6, the camera
// calibrated from the same images), against OpenCV's own findChessboardCorners + cornerSubPix
// + solvePnP on the same images, and on a board-less image (the cost of looking).
void bench_chessboard_tracker(int frames) {
  cv::setNumThreads(1);
  const std::string dir = "/usr/share/doc/opencv-doc/examples/data";
  std::vector<std::string> paths;
  std::vector<cv::Mat> images;
  for (int i = 1; i <= 14; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/left%02d.jpg", i);
    cv::Mat img = cv::imread(dir + name, cv::IMREAD_GRAYSCALE);
    if (img.empty()) continue;
    paths.push_back(dir + name);
    images.push_back(img);
  }
  if (images.empty()) {
    std::fprintf(stderr, "bench_calib: opencv-doc images not installed; chessboard rows skipped\n");
    return;
  }
  calib::BoardSpec spec;  // chessboard 9x6, 25 mm
  auto cal = calib::calibrate_intrinsics(calib::detect_board_in_files(paths, spec, {}, nullptr));
  if (!cal) {
    std::fprintf(stderr, "bench_calib: %s\n", cal.error().message.c_str());
    return;
  }
  const auto& cam = cal->camera;
  calib::MarkerScene scene;
  calib::MarkerObject cb;
  cb.name = "board";
  cb.kind = calib::MarkerObjectKind::kChessboard;
  cb.cols = 9;
  cb.rows = 6;
  cb.square_m = 0.025;
  scene.objects.push_back(cb);
  cv::Mat K(3, 3, CV_64F, const_cast<double*>(cam.K.data())), D(cam.D, true);
  const std::vector<cv::Point3f> board = [] {
    std::vector<cv::Point3f> b;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 9; ++c) b.emplace_back(c * 0.025f, r * 0.025f, 0.f);
    return b;
  }();
  const cv::Mat blank(images[0].size(), CV_8U, cv::Scalar(128));
  for (const bool with_board : {true, false}) {
    for (const char* impl :
         {"argraph", "argraph_no_prior", "opencv_findChessboardCorners_solvePnP"}) {
      auto tracker = calib::MarkerTracker::create(scene, cam);
      if (!tracker) return;
      int ok = 0;
      std::vector<double> rms;
      const auto t0 = Clock::now();
      for (int f = 0; f < frames; ++f) {
        const cv::Mat& img = with_board ? images[static_cast<size_t>(f) % images.size()] : blank;
        if (std::strncmp(impl, "argraph", 7) == 0) {
          // argraph: as in a video (the previous pose and board are tried first, with a
          // fallback to RANSAC and the fast check when they do not fit these unrelated views);
          // argraph_no_prior: each image on its own.
          if (std::strcmp(impl, "argraph_no_prior") == 0) tracker->reset();
          auto e = tracker->estimate(img);
          if (e) ++ok, rms.push_back(e->rms_px);
        } else {
          std::vector<cv::Point2f> pts;
          if (!cv::findChessboardCorners(img, cv::Size(9, 6), pts,
                                         cv::CALIB_CB_ADAPTIVE_THRESH |
                                             cv::CALIB_CB_NORMALIZE_IMAGE |
                                             cv::CALIB_CB_FAST_CHECK))
            continue;
          cv::cornerSubPix(
              img, pts, cv::Size(11, 11), cv::Size(-1, -1),
              cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.001));
          cv::Mat rvec, tvec;
          if (!cv::solvePnP(board, pts, K, D, rvec, tvec)) continue;
          std::vector<cv::Point2f> proj;
          cv::projectPoints(board, rvec, tvec, K, D, proj);
          double ss = 0;
          for (size_t k = 0; k < pts.size(); ++k) ss += std::pow(cv::norm(proj[k] - pts[k]), 2);
          ++ok, rms.push_back(std::sqrt(ss / pts.size()));
        }
      }
      const double ms = ms_since(t0);
      std::printf(
          "{\"bench\":\"tracker_chessboard\",\"impl\":\"%s\",\"images\":\"%s\",\"width\":%d,"
          "\"height\":%d,"
          "\"threads\":1,\"frames\":%d,\"ok\":%d,\"fps\":%.1f,\"ms_per_frame\":%.3f,\"median_rms_"
          "px\":%.4f}\n",
          impl, with_board ? "opencv-doc left01..14" : "board-less gray", blank.cols, blank.rows,
          frames, ok, 1000.0 * frames / ms, ms / frames, rms.empty() ? -1.0 : median(rms));
      std::fflush(stdout);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  int trials = 200, points = 50, frames = 100;
  std::string only;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--trials"))
      trials = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--points"))
      points = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--frames"))
      frames = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--only"))
      only = argv[i + 1];
    else {
      std::fprintf(
          stderr,
          "bench_calib: unknown option %s (expected --trials, --points, --frames, --only)\n",
          argv[i]);
      return 2;
    }
  }
  if (trials < 1 || points < 6 || frames < 1) {
    std::fprintf(stderr, "bench_calib: need --trials >= 1, --points >= 6, --frames >= 1\n");
    return 2;
  }
  if (!only.empty() && only != "registration" && only != "tracker" && only != "chessboard") {
    std::fprintf(stderr, "bench_calib: --only %s: expected registration, tracker or chessboard\n",
                 only.c_str());
    return 2;
  }
  if (only.empty() || only == "registration") bench_registration(trials, points);
  if (only.empty() || only == "tracker") bench_tracker(frames);
  if (only.empty() || only == "chessboard") bench_chessboard_tracker(frames);
  return 0;
}

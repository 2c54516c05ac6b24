// bench_track: see CMakeLists.txt. Usage: bench_track [--trials N] (default 20).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <opencv2/imgproc.hpp>

#include <argraph/stereo/self_calibration.h>
#include <argraph/track/markerless_tracker.h>

namespace {

using argraph::stereo::Correspondences;

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double rot_err_deg(const cv::Matx33d& a, const cv::Matx33d& b) {
  const double c = std::max(-1.0, std::min(1.0, (cv::trace(a * b.t()) - 1.0) / 2.0));
  return std::acos(c) * 180.0 / CV_PI;
}
double dir_err_deg(const cv::Vec3d& a, const cv::Vec3d& b) {
  const double c = std::max(-1.0, std::min(1.0, a.dot(b) / (cv::norm(a) * cv::norm(b))));
  return std::acos(c) * 180.0 / CV_PI;
}

// One trial: 500 points 2..8 m in front of a 640x480 f=500 camera, right camera 0.2 m to the
// right (unit-normalised), rotated by a few degrees; noise_px Gaussian on both images; a
// fraction of the right points replaced by uniform random pixels.
Correspondences make_trial(std::mt19937& rng, double noise_px, double outliers, cv::Matx33d* R, cv::Vec3d* t) {
  std::uniform_real_distribution<double> ua(-0.05, 0.05), ux(-3, 3), uz(2, 8), uu(0, 640), uv(0, 480), u01(0, 1);
  std::normal_distribution<double> nz(0, noise_px > 0 ? noise_px : 1e-12);
  cv::Rodrigues(cv::Vec3d(ua(rng), ua(rng), ua(rng)), *R);
  *t = cv::normalize(cv::Vec3d(-1, 0.1 * ua(rng), 0.1 * ua(rng)));
  Correspondences c;
  while (c.left_px.size() < 500) {
    cv::Vec3d X(ux(rng), ux(rng), uz(rng));
    cv::Vec3d Y = (*R) * X + 0.2 * (*t);
    cv::Point2d l(500 * X[0] / X[2] + 320, 500 * X[1] / X[2] + 240);
    cv::Point2d r(500 * Y[0] / Y[2] + 320, 500 * Y[1] / Y[2] + 240);
    if (l.x < 0 || l.x >= 640 || l.y < 0 || l.y >= 480 || r.x < 0 || r.x >= 640 || r.y < 0 || r.y >= 480) continue;
    if (u01(rng) < outliers) r = cv::Point2d(uu(rng), uv(rng));
    c.left_px.push_back(l + cv::Point2d(nz(rng), nz(rng)));
    c.right_px.push_back(r + cv::Point2d(nz(rng), nz(rng)));
  }
  return c;
}

struct Stats {
  std::vector<double> rot, dir, ms;
  int failures = 0;
};

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

void print(const char* impl, double noise, double outliers, const Stats& s, int trials) {
  std::printf("{\"bench\":\"relative_pose\",\"impl\":\"%s\",\"points\":500,\"noise_px\":%.2f,\"outlier_ratio\":%.2f,"
              "\"trials\":%d,\"failures\":%d,\"rot_err_deg_median\":%.4f,\"dir_err_deg_median\":%.4f,"
              "\"ms_median\":%.3f}\n",
              impl, noise, outliers, trials, s.failures, median(s.rot), median(s.dir), median(s.ms));
}

void bench_relative_pose(int trials) {
  const auto cam = argraph::scene::CameraModel::pinhole(640, 480, 500, 500, 320, 240);
  const cv::Matx33d K(500, 0, 320, 0, 500, 240, 0, 0, 1);
  for (double noise : {0.0, 0.5, 1.0, 2.0})
    for (double outliers : {0.0, 0.25, 0.5}) {
      std::mt19937 rng(7);
      Stats ours, ocv;
      argraph::stereo::RelativePoseOptions o;
      o.ransac_threshold_px = std::max(1.0, 2.0 * noise);  // both impls get the same threshold
      for (int k = 0; k < trials; ++k) {
        cv::Matx33d R;
        cv::Vec3d t;
        Correspondences c = make_trial(rng, noise, outliers, &R, &t);
        double t0 = now_ms();
        auto p = argraph::stereo::estimate_relative_pose(c, cam, cam, o);
        ours.ms.push_back(now_ms() - t0);
        if (p) {
          const auto& a = p->R_right_left;
          ours.rot.push_back(rot_err_deg(cv::Matx33d(a.data()), R));
          ours.dir.push_back(dir_err_deg(cv::Vec3d(p->t_right_left_unit.data()), t));
        } else {
          ++ours.failures;
        }
        std::vector<cv::Point2d> l(c.left_px), r(c.right_px);
        t0 = now_ms();
        cv::Mat mask, Rc, tc;
        cv::Mat E = cv::findEssentialMat(l, r, cv::Mat(K), cv::RANSAC, 0.999, o.ransac_threshold_px, mask);
        bool ok = E.rows == 3 && E.cols == 3;
        if (ok) ok = cv::recoverPose(E, l, r, cv::Mat(K), Rc, tc, mask) > 0;
        ocv.ms.push_back(now_ms() - t0);
        if (ok) {
          ocv.rot.push_back(rot_err_deg(cv::Matx33d(Rc), R));
          ocv.dir.push_back(dir_err_deg(cv::Vec3d(tc), t));
        } else {
          ++ocv.failures;
        }
      }
      print("argraph_opengv5pt_ceres", noise, outliers, ours, trials);
      print("opencv_findEssentialMat_recoverPose", noise, outliers, ocv, trials);
    }
}

void bench_matching(int trials) {
  const std::string dir = "/usr/share/doc/opencv-doc/examples/data/";
  cv::Mat l = cv::imread(dir + "left01.jpg", cv::IMREAD_GRAYSCALE), r = cv::imread(dir + "right01.jpg", cv::IMREAD_GRAYSCALE);
  if (l.empty() || r.empty()) {
    std::fprintf(stderr, "bench_track: opencv-doc left01/right01 missing, matching skipped\n");
    return;
  }
  using Index = argraph::stereo::FeatureOptions::Index;
  for (Index index : {Index::kLsh, Index::kLinear})
  for (int kp : {1000, 2000, 4000})
    for (bool subpix : {false, true}) {
      argraph::stereo::FeatureOptions o;
      o.index = index;  // kLinear: exact and repeatable (the library default); kLsh: approximate
      o.max_keypoints = kp;
      o.subpixel_refine = subpix;
      std::vector<double> det, match;
      int matches = 0, kps = 0;
      for (int k = 0; k < trials; ++k) {
        argraph::stereo::MatchSummary s;
        auto m = argraph::stereo::match_features(l, r, o, &s);
        if (!m) continue;
        det.push_back(s.detect_ms);
        match.push_back(s.match_ms);
        matches = s.matches;
        kps = s.keypoints_left;
      }
      const double md = median(match);
      std::printf("{\"bench\":\"matching\",\"impl\":\"%s\",\"image\":\"%dx%d\",\"max_keypoints\":%d,"
                  "\"keypoints\":%d,\"subpixel\":%s,\"matches\":%d,\"detect_ms_median\":%.2f,"
                  "\"match_ms_median\":%.2f,\"matches_per_s\":%.0f,\"pairs_per_s\":%.1f}\n",
                  index == Index::kLsh ? "orb_flann_lsh" : "orb_flann_linear", l.cols, l.rows, kp, kps,
                  subpix ? "true" : "false", matches, median(det), md,
                  md > 0 ? 1000.0 * matches / md : 0.0, 1000.0 / (median(det) + md));
    }
}

// Tracking frames/s at 640x480: a textured plane (skimage Motorcycle) 2 m away as the
// keyframe, 60 views from known poses made by plane-induced homographies.
void bench_tracking(int trials) {
  cv::Mat img = cv::imread("/usr/lib/python3/dist-packages/skimage/data/motorcycle_left.png", cv::IMREAD_GRAYSCALE);
  if (img.empty()) {
    std::fprintf(stderr, "bench_track: skimage motorcycle missing, tracking skipped\n");
    return;
  }
  cv::Mat key;
  cv::resize(img, key, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  const cv::Matx33d K(500, 0, 320, 0, 500, 240, 0, 0, 1);
  auto pose = [](int i) {
    argraph::scene::Pose T = argraph::scene::Pose::Identity();
    T.linear() = Eigen::AngleAxisd(0.2 * i * CV_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(0.006 * i, 0.002 * i, 0.003 * i);
    return T;
  };
  const int frames = 60;
  std::vector<cv::Mat> views;
  for (int i = 1; i <= frames; ++i) {
    const argraph::scene::Pose T = pose(i).inverse();
    cv::Matx33d R, H;
    cv::Vec3d t(T.translation().x(), T.translation().y(), T.translation().z());
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = T.linear()(r, c);
    H = K * (R + cv::Matx33d(0, 0, t[0], 0, 0, t[1], 0, 0, t[2]) * (1.0 / 2.0)) * K.inv();
    cv::Mat v;
    cv::warpPerspective(key, v, cv::Mat(H), key.size());
    views.push_back(v);
  }
  for (int kp : {1000, 1500})
    for (bool subpix : {false, true}) {
      argraph::track::TrackerOptions o;
      o.max_keypoints = kp;
      o.subpixel_refine = subpix;
      auto tracker = argraph::track::MarkerlessTracker::create(argraph::scene::CameraModel::pinhole(640, 480, 500, 500, 320, 240), o);
      if (!tracker) continue;
      if (!tracker->add_keyframe(key, cv::Mat(480, 640, CV_32FC1, cv::Scalar(2.0)), pose(0))) continue;
      std::vector<double> ms;
      double sum_sq = 0;
      int lost = 0, n = 0;
      for (int rep = 0; rep < std::max(1, trials / 10); ++rep)
        for (int i = 0; i < frames; ++i) {
          const double t0 = now_ms();
          auto r = tracker->track(views[i]);
          ms.push_back(now_ms() - t0);
          if (!r) {
            ++lost;
            continue;
          }
          const double e = (r->T_world_camera.translation() - pose(i + 1).translation()).norm();
          sum_sq += e * e;
          ++n;
        }
      const double med = median(ms);
      std::printf("{\"bench\":\"tracking\",\"impl\":\"argraph_orb_lsh_p3p\",\"image\":\"640x480\",\"max_keypoints\":%d,"
                  "\"subpixel\":%s,\"frames\":%zu,\"lost\":%d,\"ms_median\":%.2f,\"fps\":%.1f,"
                  "\"position_rms_mm\":%.2f}\n",
                  kp, subpix ? "true" : "false", ms.size(), lost, med, med > 0 ? 1000.0 / med : 0.0,
                  n ? 1e3 * std::sqrt(sum_sq / n) : -1.0);
    }
}

}  // namespace

int main(int argc, char** argv) {
  int trials = 20;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], "--trials") == 0) trials = std::max(1, std::atoi(argv[i + 1]));
  cv::setNumThreads(1);  // one core, as the issue asks; both impls alike
  bench_relative_pose(trials);
  bench_matching(std::max(1, trials / 4));
  bench_tracking(trials);
  return 0;
}

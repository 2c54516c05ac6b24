// bench_selfcal: the self-calibrating stereo pipeline against the calibrated one (issue
// #10). For each rectified pair with ground truth (bench_stereo's datasets), the right
// image is warped by a known rotation of the right camera (K R K^-1), the rig is
// self-calibrated from the perturbed pair alone (known intrinsics and baseline length), the
// pair is rectified with the estimate (left_reference_rectification: the left camera is the
// reference; it is kept unresampled where that moves no point by more than --keep-left px,
// else turned onto the estimated baseline; bicubic resampling) and the disparity pipeline
// runs on it. bad-2.0 (non-occluded pixels with known ground truth,
// unmatched = bad, |d - d_gt| > 2 px = bad) is scored in the original images
// (perturbed_pair.h): the disparity as correspondences over the pixels the turned right
// camera sees (the 10 % goal's figure), over every scored pixel, and the depth through the
// calibrated baseline; next to the calibrated pipeline on the unperturbed pair, the
// perturbation known exactly, the perturbed pair left uncorrected and the sparse
// (feature-only) estimate. Then the
// relative pose on the opencv-doc chessboard pairs against their chessboard stereo
// calibration. One JSON object per line on stdout.
//
// Usage: bench_selfcal [--dataset NAME] [--dense-iterations N] [--rotation x,y,z (rad)]
//                      [--no-chessboard] [--matcher sgbm|census] [--set key=value ...]
//                      [--range-slack PX] [--baseline-prior SIGMA_RAD] [--keep-left PX]
//                      [--sweep N] [--interpolation linear|cubic|lanczos]
// --keep-left PX: LeftReferenceOptions::keep_left_max_error_px of the estimates'
// rectification (default 0.25; 0 = always turn the left camera onto the estimated baseline).
// --sweep N: N rotations of the --rotation's size about axes drawn with a fixed seed instead
// of the one rotation, and per dataset a stereo_selfcal_sweep summary line.
// --interpolation: the perturbed pair's rectification (RectifierOptions; default cubic).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/stereo/pipeline.h>
#include <argraph/stereo/self_calibration.h>
#ifdef ARGRAPH_HAVE_CALIB
#include <argraph/calib/stereo.h>
#endif

#include "datasets.h"
#include "perturbed_pair.h"

namespace {

namespace st = argraph::stereo;
namespace sc = argraph::scene;
using argraph::bench::Bad2Scores;
using argraph::bench::PerturbedPair;
using argraph::bench::score_rectified;
using argraph::bench::StereoDataset;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

cv::Matx33d to_matx(const std::array<double, 9>& a) {
  return cv::Matx33d(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]);
}
cv::Vec3d to_vec(const std::array<double, 3>& a) { return cv::Vec3d(a[0], a[1], a[2]); }
double rotation_diff_deg(const cv::Matx33d& a, const cv::Matx33d& b) {
  const cv::Matx33d d = a * b.t();
  return std::acos(std::clamp((cv::trace(d) - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / CV_PI;
}
double direction_diff_deg(const cv::Vec3d& a, const cv::Vec3d& b) {
  return std::acos(std::clamp(a.dot(b) / (cv::norm(a) * cv::norm(b)), -1.0, 1.0)) * 180.0 / CV_PI;
}

// A JSON number with 3 decimals, or null when not finite (not computed).
// A standard deviation in rad (-1: not available) as mrad, NaN when not available.
double std_mrad(double rad) { return rad >= 0 ? rad * 1e3 : NAN; }

std::string json_num(double v) {
  if (!std::isfinite(v)) return "null";
  char b[32];
  std::snprintf(b, sizeof b, "%.3f", v);
  return b;
}

double median_dy_px(const cv::Mat& left, const cv::Mat& right, const sc::StereoModel& model,
                    const std::array<sc::CameraModel, 2>& cams) {
  auto c = st::match_features(left, right);
  if (!c || c->left_px.empty()) return -1;
  std::vector<cv::Point2d> ul, ur;
  for (int side = 0; side < 2; ++side) {
    const sc::CameraModel& raw = side == 0 ? model.left : model.right;
    cv::Mat K(3, 3, CV_64F, const_cast<double*>(raw.K.data()));
    cv::Mat R(3, 3, CV_64F, const_cast<double*>(cams[side].R.data()));
    cv::Mat P(3, 4, CV_64F, const_cast<double*>(cams[side].P.data()));
    cv::undistortPoints(side == 0 ? c->left_px : c->right_px, side == 0 ? ul : ur, K, raw.D, R, P);
  }
  std::vector<double> dy;
  for (std::size_t i = 0; i < ul.size(); ++i) dy.push_back(std::abs(ul[i].y - ur[i].y));
  std::nth_element(dy.begin(), dy.begin() + dy.size() / 2, dy.end());
  return dy[dy.size() / 2];
}

sc::StereoModel model_with(const sc::StereoModel& intr, const cv::Matx33d& R, const cv::Vec3d& t) {
  sc::StereoModel m = intr;
  for (int i = 0; i < 9; ++i) m.R_right_left[i] = R.val[i];
  for (int i = 0; i < 3; ++i) m.t_right_left_m[i] = t[i];
  return m;
}

// The 10 % goal's figures of one run (-1: not computed).
struct RunRatios {
  double ratio = -1;        // self-calibrated / calibrated, seen pixels
  double known_ratio = -1;  // the perturbation known exactly / calibrated, seen pixels
};

// One dataset at one perturbation `rvec`: prints its stereo_selfcal line.
// `matcher`: the matcher of both the pipeline and the dense stage (num_disparities is set
// per dataset).
// `keep_left_px` > 0: LeftReferenceOptions::keep_left_max_error_px of the estimates'
// rectifications (the left camera kept when that moves no point by more than this).
// `interpolation`: the perturbed pair's rectification.
RunRatios bench_dataset(const StereoDataset& full, int dense_iterations, const cv::Vec3d& rvec,
                        const st::MatcherOptions& matcher, int range_slack_px,
                        double prior_sigma_rad, double keep_left_px,
                        st::RectifierOptions::Interpolation interpolation) {
  PerturbedPair pp;
  std::string err;
  if (!argraph::bench::make_perturbed_pair(full, rvec, &pp, &err)) {
    std::fprintf(stderr, "bench_selfcal: %s\n", err.c_str());
    return {};
  }
  const StereoDataset& ds = pp.ds;
  const cv::Mat& right_p = pp.right_p;
  const cv::Matx33d& R_p = pp.R_p;
  const sc::StereoModel& intr = pp.intrinsics;
  const sc::StereoModel& truth = pp.truth;
  const int w = ds.left.cols, h = ds.left.rows;
  const double B = pp.baseline_m;

  st::PipelineOptions po;
  po.matcher = matcher;
  po.matcher.num_disparities = ds.num_disparities;
  // The right image is resampled twice (perturbation, rectification): cubic by default
  // (--interpolation; Lanczos gained nothing over the --sweep rotations, see README.md).
  po.rectifier.interpolation = interpolation;
  // The rectified right image has edges its camera does not see: replicated for census
  // (black edges flip its census words: teddy 8.60 -> 4.33 % over all pixels, 3.91 -> 3.11
  // over the seen ones), black for SGBM (replicated stripes cost it: tsukuba 2.53 -> 2.97,
  // teddy 4.18 -> 4.41 % over the seen pixels).
  po.rectifier.replicate_border = po.matcher.algorithm == st::MatcherAlgorithm::kCensusSgm;
  // The perturbed pair's pipelines search range_slack_px more disparities on each side: an
  // estimate's yaw error shifts every disparity by f * yaw, which the calibrated range
  // (fitted to the ground truth) does not allow for (0: the calibrated range).
  st::PipelineOptions po_p = po;
  po_p.matcher.min_disparity_px -= range_slack_px;
  po_p.matcher.num_disparities += 2 * range_slack_px;
  auto report = [&](const Bad2Scores& sc) {
    if (!err.empty()) std::fprintf(stderr, "bench_selfcal: %s\n", err.c_str());
    err.clear();
    return sc;
  };

  // Calibrated pipeline on the unperturbed, already rectified pair.
  const Bad2Scores ref = report(argraph::bench::score_calibrated(pp, po, &err));
  if (ref.disparity_pct < 0) return {};
  const auto identity_cams =
      st::left_reference_rectification(model_with(intr, cv::Matx33d::eye(), {-B, 0, 0}));
  const Bad2Scores bad_plain = report(score_rectified(pp, *identity_cams, po_p, &err));
  const Bad2Scores bad_truth =
      report(score_rectified(pp, *st::left_reference_rectification(truth), po_p, &err));
  // How much the figure moves with the matching alone: the true pose's rectification with the
  // rectified right image shifted by a fraction of a pixel (its principal column moved: the
  // same geometry, every disparity offset by the shift, which the score maps back), i.e. the
  // sub-pixel phase at which the right image is resampled. An estimate's yaw error offsets
  // the disparities in the same way (f * yaw).
  double known_shifted_seen[3] = {-1, -1, -1};
  for (int k = 0; k < 3; ++k) {
    auto c = *st::left_reference_rectification(truth);
    c[1].P[2] += 0.25 * (k + 1);
    known_shifted_seen[k] = report(score_rectified(pp, c, po_p, &err)).disparity_seen_pct;
  }

  st::SelfCalibrationOptions so;
  so.dense.iterations = dense_iterations;  // the blocks: DenseRefineOptions' defaults
  so.dense.matcher = matcher;
  // --baseline-prior: the right centre on the left x axis (a rig whose right camera turned on
  // its mount: true here, the perturbation turns it about its centre), this std; 0 = none.
  so.pose.baseline_prior_left = {1, 0, 0};
  so.pose.baseline_prior_sigma_rad = prior_sigma_rad;
  // Room for the disparity offset the sparse estimate leaves (its yaw error * f).
  so.dense.matcher.num_disparities = ds.num_disparities + 16;
  st::SelfCalibrationSummary s;
  const auto t0 = std::chrono::steady_clock::now();
  auto m = st::self_calibrate({ds.left}, {right_p}, intr, B, so, &s);
  const double ms = ms_since(t0);
  if (!m) {
    std::printf("{\"bench\":\"stereo_selfcal\",\"dataset\":\"%s\",\"error\":\"%s: %s\"}\n",
                ds.name.c_str(), st::to_string(m.error().code), m.error().message.c_str());
    return {};
  }
  cv::Vec3d werr;
  cv::Rodrigues(cv::Mat(to_matx(m->R_right_left) * R_p.t()), werr);
  const double rot = rotation_diff_deg(to_matx(m->R_right_left), R_p);
  const double dir = direction_diff_deg(to_vec(m->t_right_left_m), R_p * cv::Vec3d(-B, 0, 0));
  // The estimates' rectification: exact (the left camera turned onto the estimated baseline)
  // or, with --keep-left, the left camera kept where that moves no point by more than
  // keep_left_px up to the largest disparity the pipeline searches (plus doffs).
  st::LeftReferenceOptions lro;
  lro.keep_left_max_error_px = keep_left_px;
  lro.max_disparity_px =
      po_p.matcher.min_disparity_px + po_p.matcher.num_disparities - 1 + pp.doffs_px;
  st::LeftReferenceSummary lrs;
  auto cams = st::left_reference_rectification(*m, lro, &lrs);
  const Bad2Scores bad_self = cams ? report(score_rectified(pp, *cams, po_p, &err)) : Bad2Scores{};
  const double dy = cams ? median_dy_px(ds.left, right_p, *m, *cams) : -1;

  // The sparse (feature-only) estimate, for the record.
  st::SelfCalibrationOptions sparse = so;
  sparse.dense.iterations = 0;
  auto ms_sparse = st::self_calibrate({ds.left}, {right_p}, intr, B, sparse);
  Bad2Scores bad_sparse;
  double yaw_sparse = 0;
  if (ms_sparse) {
    cv::Vec3d w2;
    cv::Rodrigues(cv::Mat(to_matx(ms_sparse->R_right_left) * R_p.t()), w2);
    yaw_sparse = w2[1];
    auto c2 = st::left_reference_rectification(*ms_sparse, lro);
    if (c2) bad_sparse = report(score_rectified(pp, *c2, po_p, &err));
  }
  // What limits the yaw (see README): the dense stage's answer when it starts at the true
  // pose (its start does not matter much: 0.19 mrad per mrad), the same from each half of
  // the image (a rigid scene gives the same yaw from every part, within yaw_std), and the
  // yaw the unperturbed pair's own vertical parallax gives (calibrated pose: R = I).
  double yaw_at_truth = NAN, yaw_at_truth_std = NAN, yaw_unperturbed = NAN, yaw_gt_disp = NAN;
  double yaw_half[4] = {NAN, NAN, NAN, NAN}, yaw_half_std[4] = {NAN, NAN, NAN, NAN};
  auto yaw_of = [&](const st::RelativePose& p, const cv::Matx33d& R_true) {
    cv::Vec3d e;
    cv::Rodrigues(cv::Mat(to_matx(p.R_right_left) * R_true.t()), e);
    return e[1] * 1e3;
  };
  if (dense_iterations > 0) {
    auto dt = st::match_dense({ds.left}, {right_p}, truth, so.dense);
    if (dt) {
      st::RelativePoseSummary ts;
      auto p = st::estimate_relative_pose(*dt, intr.left, intr.right, so.pose, &ts);
      if (p) yaw_at_truth = yaw_of(*p, R_p), yaw_at_truth_std = std_mrad(ts.rotation_std_rad[1]);
      for (int half = 0; half < 4; ++half) {  // top, bottom, left, right
        st::Correspondences sub;
        for (std::size_t k = 0; k < dt->left_px.size(); ++k) {
          const cv::Point2d& q = dt->left_px[k];
          const bool in = half == 0   ? q.y < 0.5 * h
                          : half == 1 ? q.y >= 0.5 * h
                          : half == 2 ? q.x < 0.5 * w
                                      : q.x >= 0.5 * w;
          if (in) sub.left_px.push_back(q), sub.right_px.push_back(dt->right_px[k]);
        }
        st::RelativePoseSummary hs;
        auto ph = st::estimate_relative_pose(sub, intr.left, intr.right, so.pose, &hs);
        if (ph)
          yaw_half[half] = yaw_of(*ph, R_p), yaw_half_std[half] = std_mrad(hs.rotation_std_rad[1]);
      }
    }
    // The same with the ground-truth disparity (non-occluded pixels) as the pre-shift
    // instead of SGBM's: the true pose keeps the left camera, so the rectified left frame is
    // the left image's. What is left is what the images' vertical parallax says.
    cv::Mat gt_disp = ds.gt_px.clone();
    gt_disp.setTo(NAN, ds.eval_mask == 0);
    auto dg = st::match_dense({ds.left}, {right_p}, truth, so.dense, {gt_disp});
    if (dg) {
      auto p = st::estimate_relative_pose(*dg, intr.left, intr.right, so.pose);
      if (p) yaw_gt_disp = yaw_of(*p, R_p);
    }
    auto mu = st::self_calibrate({ds.left}, {ds.right}, intr, B, so);
    if (mu) {
      cv::Vec3d e;
      cv::Rodrigues(cv::Mat(to_matx(mu->R_right_left)), e);
      yaw_unperturbed = e[1] * 1e3;
    }
  }
  // The 10 % goal's figure: the disparity as correspondences over the pixels the turned
  // right camera sees (`ratio`, `within_10pct`); over every scored pixel (`ratio_all`: the
  // pixels it looks past count as bad), and the depth through the calibrated baseline
  // (`ratio_depth`: the estimate's yaw error shifts it by f * yaw) next to it.
  auto ratio_of = [](double self, double ref) { return ref > 0 && self >= 0 ? self / ref : -1; };
  const double ratio = ratio_of(bad_self.disparity_seen_pct, ref.disparity_seen_pct);
  const double ratio_all = ratio_of(bad_self.disparity_pct, ref.disparity_pct);
  const double ratio_depth = ratio_of(bad_self.depth_pct, ref.depth_pct);
  std::printf(
      "{\"bench\":\"stereo_selfcal\",\"dataset\":\"%s\",\"width\":%d,\"height\":%d,\"crop_px\":%d,"
      "\"focal_px\":%.3f,\"perturbation_rad\":[%.3f,%.3f,%.3f],\"dense_iterations\":%d,"
      "\"matcher\":\"%s\",\"interpolation\":\"%s\",\"range_slack_px\":%d,\"baseline_prior_sigma_"
      "rad\":%.4f,\"sparse_"
      "matches\":%d,\"dense_blocks\":%d,"
      "\"inliers\":%d,\"rot_err_deg\":%.4f,\"yaw_err_mrad\":%.3f,\"baseline_dir_err_deg\":%.4f,"
      "\"median_dy_px\":%.3f,\"unseen_px\":%ld,\"keep_left_max_error_px\":%.2f,"
      "\"left_kept\":%s,\"left_error_bound_px\":%s,",
      ds.name.c_str(), w, h, pp.crop_px, pp.f_px, rvec[0], rvec[1], rvec[2], dense_iterations,
      st::to_string(po.matcher.algorithm), st::to_string(interpolation), range_slack_px,
      prior_sigma_rad, s.matching.matches, s.dense_correspondences, s.pose.ransac_inliers, rot,
      werr[1] * 1e3, dir, dy, pp.unseen_px, keep_left_px, lrs.left_kept ? "true" : "false",
      json_num(lrs.error_bound_px).c_str());
  std::printf(
      "\"bad2_calibrated_seen_pct\":%.2f,\"bad2_selfcal_seen_pct\":%.2f,\"ratio\":%.3f,"
      "\"within_10pct\":%s,\"bad2_perturbation_known_seen_pct\":%.2f,"
      "\"bad2_uncorrected_seen_pct\":%.2f,\"bad2_sparse_only_seen_pct\":%.2f,"
      "\"bad2_known_right_shifted_seen_pct\":[%.2f,%.2f,%.2f],",
      ref.disparity_seen_pct, bad_self.disparity_seen_pct, ratio,
      ratio >= 0 && ratio <= 1.1 ? "true" : "false", bad_truth.disparity_seen_pct,
      bad_plain.disparity_seen_pct, bad_sparse.disparity_seen_pct, known_shifted_seen[0],
      known_shifted_seen[1], known_shifted_seen[2]);
  std::printf(
      "\"bad2_calibrated_pct\":%.2f,\"bad2_selfcal_pct\":%.2f,\"ratio_all\":%.3f,"
      "\"bad2_perturbation_known_pct\":%.2f,\"bad2_uncorrected_pct\":%.2f,"
      "\"bad2_sparse_only_pct\":%.2f,\"bad2_calibrated_depth_pct\":%.2f,"
      "\"bad2_selfcal_depth_pct\":%.2f,\"ratio_depth\":%.3f,"
      "\"bad2_perturbation_known_depth_pct\":%.2f,\"bad2_uncorrected_depth_pct\":%.2f,"
      "\"bad2_sparse_only_depth_pct\":%.2f,",
      ref.disparity_pct, bad_self.disparity_pct, ratio_all, bad_truth.disparity_pct,
      bad_plain.disparity_pct, bad_sparse.disparity_pct, ref.depth_pct, bad_self.depth_pct,
      ratio_depth, bad_truth.depth_pct, bad_plain.depth_pct, bad_sparse.depth_pct);
  std::printf(
      "\"yaw_err_sparse_mrad\":%.3f,\"yaw_std_mrad\":%s,\"yaw_std_sparse_mrad\":%s,"
      "\"yaw_err_dense_at_truth_mrad\":%s,\"yaw_std_dense_at_truth_mrad\":%s,"
      "\"yaw_err_gt_disparity_at_truth_mrad\":%s,\"yaw_err_halves_tblr_mrad\":[%s,%s,%s,%s],"
      "\"yaw_std_halves_tblr_mrad\":[%s,%s,%s,%s],\"yaw_unperturbed_mrad\":%s,"
      "\"selfcal_ms\":%.0f}\n",
      yaw_sparse * 1e3, json_num(std_mrad(s.pose.rotation_std_rad[1])).c_str(),
      json_num(std_mrad(s.sparse_pose.rotation_std_rad[1])).c_str(), json_num(yaw_at_truth).c_str(),
      json_num(yaw_at_truth_std).c_str(), json_num(yaw_gt_disp).c_str(),
      json_num(yaw_half[0]).c_str(), json_num(yaw_half[1]).c_str(), json_num(yaw_half[2]).c_str(),
      json_num(yaw_half[3]).c_str(), json_num(yaw_half_std[0]).c_str(),
      json_num(yaw_half_std[1]).c_str(), json_num(yaw_half_std[2]).c_str(),
      json_num(yaw_half_std[3]).c_str(), json_num(yaw_unperturbed).c_str(), ms);
  std::fflush(stdout);
  return {ratio, ratio_of(bad_truth.disparity_seen_pct, ref.disparity_seen_pct)};
}

// --sweep N: N perturbations of the default's size (14.1 mrad, 0.81 deg) about axes drawn
// with a fixed seed, the same for every dataset; one line per run as above, then one
// stereo_selfcal_sweep line per dataset: how often the goal holds, and the same figure with
// the perturbation known exactly (what the resampling alone costs, no estimate involved).
void print_sweep(const std::string& dataset, const std::string& matcher, double keep_left_px,
                 const char* interpolation, const std::vector<RunRatios>& runs) {
  std::vector<double> r, k;
  for (const auto& x : runs)
    if (x.ratio >= 0 && x.known_ratio >= 0) r.push_back(x.ratio), k.push_back(x.known_ratio);
  if (r.empty()) return;
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / double(v.size());
  };
  auto within = [](const std::vector<double>& v) {
    return int(std::count_if(v.begin(), v.end(), [](double x) { return x <= 1.1; }));
  };
  auto list = [](const std::vector<double>& v) {
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i > 0) s += ',';
      s += json_num(v[i]);
    }
    s += ']';
    return s;
  };
  std::printf(
      "{\"bench\":\"stereo_selfcal_sweep\",\"dataset\":\"%s\",\"matcher\":\"%s\","
      "\"keep_left_max_error_px\":%.2f,\"interpolation\":\"%s\",\"runs\":%zu,"
      "\"within_10pct\":%d,\"ratio_mean\":%.3f,\"ratio_max\":%.3f,\"ratios\":%s,"
      "\"known_within_10pct\":%d,\"known_ratio_mean\":%.3f,\"known_ratio_max\":%.3f,"
      "\"known_ratios\":%s}\n",
      dataset.c_str(), matcher.c_str(), keep_left_px, interpolation, r.size(), within(r), mean(r),
      *std::max_element(r.begin(), r.end()), list(r).c_str(), within(k), mean(k),
      *std::max_element(k.begin(), k.end()), list(k).c_str());
  std::fflush(stdout);
}

#ifdef ARGRAPH_HAVE_CALIB
void bench_chessboard() {
  const std::string dir = "/usr/share/doc/opencv-doc/examples/data/";
  std::vector<std::string> lp, rp;
  for (int i = 1; i <= 14; ++i) {
    char l[32], r[32];
    std::snprintf(l, sizeof l, "left%02d.jpg", i);
    std::snprintf(r, sizeof r, "right%02d.jpg", i);
    if (!cv::haveImageReader(dir + l) || !cv::haveImageReader(dir + r)) continue;
    lp.push_back(dir + l);
    rp.push_back(dir + r);
  }
  if (lp.empty()) {
    std::fprintf(stderr, "bench_selfcal: opencv-doc chessboard pairs not installed, skipped\n");
    return;
  }
  auto views =
      argraph::calib::detect_stereo_pairs(lp, rp, argraph::calib::BoardSpec{}, {}, nullptr);
  if (!views) {
    std::fprintf(stderr, "bench_selfcal: chessboard: %s\n", views.error().message.c_str());
    return;
  }
  auto ref = argraph::calib::calibrate_stereo(views->first, views->second);
  if (!ref) {
    std::fprintf(stderr, "bench_selfcal: chessboard: %s\n", ref.error().message.c_str());
    return;
  }
  std::vector<cv::Mat> left, right;
  for (std::size_t i = 0; i < lp.size(); ++i) {
    left.push_back(cv::imread(lp[i], cv::IMREAD_GRAYSCALE));
    right.push_back(cv::imread(rp[i], cv::IMREAD_GRAYSCALE));
  }
  st::SelfCalibrationSummary s;
  const auto t0 = std::chrono::steady_clock::now();
  auto m = st::self_calibrate(left, right, ref->model, ref->model.baseline_m(), {}, &s);
  const double ms = ms_since(t0);
  if (!m) {
    std::printf("{\"bench\":\"stereo_selfcal_chessboard\",\"error\":\"%s\"}\n",
                m.error().message.c_str());
    return;
  }
  const double rot = rotation_diff_deg(to_matx(m->R_right_left), to_matx(ref->model.R_right_left));
  const double dir_err =
      direction_diff_deg(to_vec(m->t_right_left_m), to_vec(ref->model.t_right_left_m));
  std::printf(
      "{\"bench\":\"stereo_selfcal_chessboard\",\"pairs\":%zu,\"matches\":%d,\"inliers\":%d,"
      "\"rms_px\":%.3f,\"rot_err_deg\":%.3f,\"baseline_dir_err_deg\":%.3f,\"goal_rot_deg\":1.0,"
      "\"goal_dir_deg\":2.0,\"ms\":%.0f}\n",
      lp.size(), s.matching.matches, s.pose.ransac_inliers, s.pose.rms_after_px, rot, dir_err, ms);
}
#endif

}  // namespace

int main(int argc, char** argv) {
  std::string only;
  int dense_iterations = 2;
  bool chessboard = true;
  st::MatcherOptions matcher;
  int range_slack_px = 0;
  double prior_sigma_rad = 0;
  // The estimate's rectification keeps the left camera where that moves no point by more
  // than 0.25 px (LeftReferenceOptions; 0 = always turn it onto the estimated baseline).
  double keep_left_px = 0.25;
  int sweep = 0;
  auto interpolation = st::RectifierOptions::Interpolation::kCubic;
  // Perturbation of the right camera, rad: 10 mrad of yaw = f/100 px of disparity.
  cv::Vec3d rvec(0.006, -0.010, 0.008);
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--dataset") && i + 1 < argc) {
      only = argv[++i];
    } else if (!std::strcmp(argv[i], "--dense-iterations") && i + 1 < argc) {
      dense_iterations = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--rotation") && i + 1 < argc) {
      if (std::sscanf(argv[++i], "%lf,%lf,%lf", &rvec[0], &rvec[1], &rvec[2]) != 3) {
        std::fprintf(stderr, "bench_selfcal: --rotation wants x,y,z (rad), got '%s'\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--sweep") && i + 1 < argc) {
      sweep = std::atoi(argv[++i]);
      if (sweep < 1) {
        std::fprintf(stderr, "bench_selfcal: --sweep wants a number of rotations >= 1, got '%s'\n",
                     argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--interpolation") && i + 1 < argc) {
      if (!st::parse_interpolation(argv[++i], &interpolation)) {
        std::fprintf(stderr,
                     "bench_selfcal: --interpolation wants linear, cubic or lanczos, got '%s'\n",
                     argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--no-chessboard")) {
      chessboard = false;
    } else if (!std::strcmp(argv[i], "--range-slack") && i + 1 < argc) {
      range_slack_px = std::atoi(argv[++i]);
      if (range_slack_px < 0 || range_slack_px % 8 != 0) {
        std::fprintf(stderr, "bench_selfcal: --range-slack wants a multiple of 8 >= 0, got '%s'\n",
                     argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--baseline-prior") && i + 1 < argc) {
      prior_sigma_rad = std::atof(argv[++i]);
      if (!(prior_sigma_rad >= 0)) {
        std::fprintf(stderr, "bench_selfcal: --baseline-prior wants a std >= 0 (rad), got '%s'\n",
                     argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--keep-left") && i + 1 < argc) {
      keep_left_px = std::atof(argv[++i]);
      if (!(keep_left_px >= 0)) {
        std::fprintf(stderr, "bench_selfcal: --keep-left wants a bound >= 0 (px), got '%s'\n",
                     argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--matcher") && i + 1 < argc) {
      if (!st::parse_matcher_algorithm(argv[++i], &matcher.algorithm)) {
        std::fprintf(stderr, "bench_selfcal: --matcher wants sgbm or census, got '%s'\n", argv[i]);
        return 2;
      }
    } else if (!std::strcmp(argv[i], "--set") && i + 1 < argc) {
      if (!argraph::bench::apply_matcher_setting(&matcher, argv[++i])) {
        std::fprintf(stderr, "bench_selfcal: --set: unknown key or bad value in '%s'\n", argv[i]);
        return 2;
      }
    } else {
      std::fprintf(stderr,
                   "bench_selfcal: unknown argument '%s'\nusage: bench_selfcal [--dataset NAME] "
                   "[--dense-iterations N] [--rotation x,y,z] [--no-chessboard] "
                   "[--matcher sgbm|census] [--set key=value ...] [--range-slack PX] "
                   "[--baseline-prior SIGMA_RAD] [--keep-left PX] [--sweep N] "
                   "[--interpolation linear|cubic|lanczos]\n",
                   argv[i]);
      return 2;
    }
  }
  if (dense_iterations < 0) {
    std::fprintf(stderr, "bench_selfcal: --dense-iterations must be >= 0\n");
    return 2;
  }
  const std::vector<cv::Vec3d> rotations =
      sweep > 0 ? argraph::bench::sweep_rotations(sweep, cv::norm(rvec))
                : std::vector<cv::Vec3d>{rvec};
  for (const auto& ds : argraph::bench::load_datasets()) {
    if (!only.empty() && ds.name != only) continue;
    std::vector<RunRatios> runs;
    for (const auto& r : rotations)
      runs.push_back(bench_dataset(ds, dense_iterations, r, matcher, range_slack_px,
                                   prior_sigma_rad, keep_left_px, interpolation));
    if (sweep > 0)
      print_sweep(ds.name, st::to_string(matcher.algorithm), keep_left_px,
                  st::to_string(interpolation), runs);
  }
#ifdef ARGRAPH_HAVE_CALIB
  if (chessboard && only.empty()) bench_chessboard();
#else
  if (chessboard)
    std::fprintf(stderr, "bench_selfcal: built without argraph::calib, no chessboard line\n");
#endif
  return 0;
}

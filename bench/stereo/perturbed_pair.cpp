#include "perturbed_pair.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace argraph::bench {
namespace {

cv::Matx33d to_matx(const std::array<double, 9>& a) {
  return cv::Matx33d(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]);
}

cv::Point2d apply(const cv::Matx33d& H, double x, double y) {
  const cv::Vec3d p = H * cv::Vec3d(x, y, 1.0);
  return {p[0] / p[2], p[1] / p[2]};
}

// The smallest margin m such that the frame inset by m of the image warped by H shows only
// source pixels (no black border: a rotated real camera has none).
int valid_margin(const cv::Matx33d& H, cv::Size size) {
  const cv::Matx33d Hi = H.inv();
  auto inside = [&](double x, double y) {
    const cv::Point2d p = apply(Hi, x, y);
    return p.x >= 0 && p.y >= 0 && p.x <= size.width - 1 && p.y <= size.height - 1;
  };
  for (int m = 0; m < std::min(size.width, size.height) / 4; ++m) {
    bool ok = true;
    for (int x = m; x < size.width - m && ok; x += 2)
      ok = inside(x, m) && inside(x, size.height - 1 - m);
    for (int y = m; y < size.height - m && ok; y += 2)
      ok = inside(m, y) && inside(size.width - 1 - m, y);
    if (ok) return m + 1;
  }
  return -1;
}

long scored_total(const StereoDataset& ds) {
  long total = 0;
  for (int v = 0; v < ds.gt_px.rows; ++v)
    for (int u = 0; u < ds.gt_px.cols; ++u)
      total += ds.eval_mask.at<uchar>(v, u) && std::isfinite(ds.gt_px.at<float>(v, u));
  return total;
}

// Visits each rectified-left pixel whose original-left position (H_left) lands on a scored
// ground-truth pixel not visited before; returns the bad-2.0 % with `is_bad(u, v, pl, g)`
// deciding each visited pixel and every unvisited scored pixel counted bad.
template <typename IsBad>
double score_each_gt_pixel_once(cv::Size rect_size, const cv::Matx33d& H_left,
                                const StereoDataset& ds, IsBad&& is_bad) {
  long n = 0, bad = 0;
  std::vector<char> seen(ds.gt_px.total(), 0);
  for (int v = 0; v < rect_size.height; ++v)
    for (int u = 0; u < rect_size.width; ++u) {
      const cv::Point2d pl = apply(H_left, u, v);
      if (!std::isfinite(pl.x) || !std::isfinite(pl.y)) continue;
      const int uo = int(std::lround(pl.x)), vo = int(std::lround(pl.y));
      if (uo < 0 || vo < 0 || uo >= ds.gt_px.cols || vo >= ds.gt_px.rows) continue;
      const float g = ds.gt_px.at<float>(vo, uo);
      if (!ds.eval_mask.at<uchar>(vo, uo) || !std::isfinite(g)) continue;
      char& s = seen[std::size_t(vo) * ds.gt_px.cols + uo];
      if (s) continue;
      s = 1;
      ++n;
      bad += is_bad(u, v, pl, double(g));
    }
  const long total = scored_total(ds);
  bad += total - n;  // not covered by the rectified image: unmatched
  return total ? 100.0 * double(bad) / double(total) : 100.0;
}

}  // namespace

std::vector<cv::Vec3d> sweep_rotations(int n, double magnitude_rad) {
  std::mt19937 rng(20261215);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<cv::Vec3d> out;
  while (int(out.size()) < n) {
    const cv::Vec3d a(g(rng), g(rng), g(rng));
    const double len = cv::norm(a);
    if (len < 1e-6) continue;
    out.push_back(a * (magnitude_rad / len));
  }
  return out;
}

bool make_perturbed_pair(const StereoDataset& full, const cv::Vec3d& rvec, PerturbedPair* out,
                         std::string* error) {
  PerturbedPair& p = *out;
  const double f = full.focal_px;
  const double cx = full.cx_px >= 0 ? full.cx_px : 0.5 * (full.left.cols - 1);
  const double cy = full.cy_px >= 0 ? full.cy_px : 0.5 * (full.left.rows - 1);
  cv::Rodrigues(rvec, p.R_p);
  const cv::Matx33d K1(f, 0, cx + full.doffs_px, 0, f, cy, 0, 0, 1);
  const cv::Matx33d H = K1 * p.R_p * K1.inv();
  // Lanczos: a rotated camera does not blur its image (bilinear cost the known-pose run
  // 2-5 % more bad-2.0 than this).
  cv::Mat warped;
  cv::warpPerspective(full.right, warped, cv::Mat(H), full.right.size(), cv::INTER_LANCZOS4,
                      cv::BORDER_CONSTANT);
  const int m = valid_margin(H, full.right.size());
  if (m < 0) {
    if (error) *error = full.name + ": the perturbation leaves no valid frame";
    return false;
  }
  const cv::Rect roi(m, m, full.left.cols - 2 * m, full.left.rows - 2 * m);
  p.ds = full;
  p.ds.left = full.left(roi).clone();
  p.ds.right = full.right(roi).clone();
  p.ds.gt_px = full.gt_px(roi).clone();
  p.ds.eval_mask = full.eval_mask(roi).clone();
  if (!full.disc_mask.empty()) p.ds.disc_mask = full.disc_mask(roi).clone();
  p.right_p = warped(roi).clone();
  p.crop_px = m;
  p.f_px = f;
  p.cx_px = cx - m;
  p.cy_px = cy - m;
  p.baseline_m = full.baseline_m;
  p.doffs_px = full.doffs_px;
  const cv::Matx33d K_r(f, 0, p.cx_px + p.doffs_px, 0, f, p.cy_px, 0, 0, 1);
  p.H_pert = K_r * p.R_p * K_r.inv();
  const int w = roi.width, h = roi.height;
  p.intrinsics = {};
  p.intrinsics.left = scene::CameraModel::pinhole(w, h, f, f, p.cx_px, p.cy_px);
  p.intrinsics.right = scene::CameraModel::pinhole(w, h, f, f, p.cx_px + p.doffs_px, p.cy_px);
  p.intrinsics.left.name = "left";
  p.intrinsics.right.name = "right";
  // Which scored pixels the perturbed right camera sees: the partner (x - d_gt, y) in the
  // original right image, mapped by H_pert, inside right_p by the census half-window.
  p.seen_mask = p.ds.eval_mask.clone();
  p.unseen_px = 0;
  const int edge = 0;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      if (!p.seen_mask.at<uchar>(v, u)) continue;
      const float g = p.ds.gt_px.at<float>(v, u);
      if (!std::isfinite(g)) continue;
      const cv::Point2d q = apply(p.H_pert, u - g, v);
      if (q.x >= edge && q.y >= edge && q.x <= w - 1 - edge && q.y <= h - 1 - edge) continue;
      p.seen_mask.at<uchar>(v, u) = 0;
      ++p.unseen_px;
    }
  p.truth = p.intrinsics;
  const cv::Vec3d t = p.R_p * cv::Vec3d(-p.baseline_m, 0, 0);
  for (int i = 0; i < 9; ++i) p.truth.R_right_left[i] = p.R_p.val[i];
  for (int i = 0; i < 3; ++i) p.truth.t_right_left_m[i] = t[i];
  return true;
}

cv::Matx33d rect_to_raw(const scene::CameraModel& c) {
  const cv::Matx33d P3(c.P[0], c.P[1], c.P[2], c.P[4], c.P[5], c.P[6], c.P[8], c.P[9], c.P[10]);
  return to_matx(c.K) * to_matx(c.R).t() * P3.inv();
}

double bad2_disparity_pct(const cv::Mat& disparity_px, const cv::Matx33d& H_left,
                          const cv::Matx33d& H_right, const StereoDataset& ds) {
  return score_each_gt_pixel_once(disparity_px.size(), H_left, ds,
                                  [&](int u, int v, cv::Point2d pl, double g) {
                                    const float d = disparity_px.at<float>(v, u);
                                    if (!std::isfinite(d)) return true;
                                    const cv::Point2d pr = apply(H_right, u - d, v);
                                    return std::abs((pl.x - pr.x) - g) > 2.0;
                                  });
}

double bad2_depth_pct(const cv::Mat& depth_m, const cv::Matx33d& R_rect_orig, double f_rect,
                      cv::Point2d c_rect, const PerturbedPair& p) {
  const cv::Matx33d R = R_rect_orig.t();
  const cv::Matx33d K_rect(f_rect, 0, c_rect.x, 0, f_rect, c_rect.y, 0, 0, 1);
  const cv::Matx33d K(p.f_px, 0, p.cx_px, 0, p.f_px, p.cy_px, 0, 0, 1);
  const cv::Matx33d Ri_Kinv = R * K_rect.inv();
  return score_each_gt_pixel_once(
      depth_m.size(), K * Ri_Kinv, p.ds, [&](int u, int v, cv::Point2d, double g) {
        const float z = depth_m.at<float>(v, u);
        if (!std::isfinite(z) || z <= 0) return true;
        const cv::Vec3d ray = Ri_Kinv * cv::Vec3d(u, v, 1.0);
        const double d = p.f_px * p.baseline_m / (z * ray[2]) - p.doffs_px;
        return std::abs(d - g) > 2.0;
      });
}

Bad2Scores score_calibrated(const PerturbedPair& p, const stereo::PipelineOptions& options,
                            std::string* error) {
  const int w = p.ds.left.cols, h = p.ds.left.rows;
  auto pipe = stereo::StereoPipeline::create(
      stereo::StereoGeometry{w, h, p.f_px, p.cx_px, p.cy_px, p.baseline_m, p.doffs_px}, options);
  if (!pipe) {
    if (error) *error = p.ds.name + ": calibrated pipeline: " + pipe.error().message;
    return {};
  }
  auto out = pipe->process(p.ds.left, p.ds.right);
  if (!out) {
    if (error) *error = p.ds.name + ": calibrated pipeline: " + out.error().message;
    return {};
  }
  Bad2Scores s;
  // Already rectified: the disparity is x_left - x_right of the dataset's images.
  s.disparity_pct =
      bad2_disparity_pct(out->disparity.disparity_px, cv::Matx33d::eye(), cv::Matx33d::eye(), p.ds);
  StereoDataset seen = p.ds;
  seen.eval_mask = p.seen_mask;
  s.disparity_seen_pct =
      bad2_disparity_pct(out->disparity.disparity_px, cv::Matx33d::eye(), cv::Matx33d::eye(), seen);
  s.depth_pct = bad2_depth_pct(out->depth_m, cv::Matx33d::eye(), p.f_px, {p.cx_px, p.cy_px}, p);
  return s;
}

Bad2Scores score_rectified(const PerturbedPair& p, const std::array<scene::CameraModel, 2>& cams,
                           const stereo::PipelineOptions& options, std::string* error) {
  auto pipe = stereo::StereoPipeline::create(cams[0], cams[1], options);
  if (!pipe) {
    if (error) *error = p.ds.name + ": rectified pipeline: " + pipe.error().message;
    return {};
  }
  auto out = pipe->process(p.ds.left, p.right_p);
  if (!out) {
    if (error) *error = p.ds.name + ": rectified pipeline: " + out.error().message;
    return {};
  }
  const auto& c = pipe->camera();
  Bad2Scores s;
  const cv::Matx33d H_left = rect_to_raw(cams[0]);
  const cv::Matx33d H_right = p.H_pert.inv() * rect_to_raw(cams[1]);
  s.disparity_pct = bad2_disparity_pct(out->disparity.disparity_px, H_left, H_right, p.ds);
  StereoDataset seen = p.ds;
  seen.eval_mask = p.seen_mask;
  s.disparity_seen_pct = bad2_disparity_pct(out->disparity.disparity_px, H_left, H_right, seen);
  s.depth_pct = bad2_depth_pct(out->depth_m, to_matx(c.R), c.P[0], {c.P[2], c.P[6]}, p);
  return s;
}

}  // namespace argraph::bench

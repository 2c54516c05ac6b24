#pragma once
// Synthetic stereo pairs with analytic disparity, for tests.
#include <cmath>
#include <cstdint>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace argraph::stereo::testing {

/// A random, matchable colour texture (blurred noise), deterministic for a seed.
inline cv::Mat texture(cv::Size size, std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat t(size, CV_8UC3);
  rng.fill(t, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(t, t, cv::Size(3, 3), 0.8);
  return t;
}

/// A fronto-parallel foreground rectangle `fg` (left-image pixels) at disparity d_fg over a
/// background at d_bg. gt_px gets the left disparity; occluded gets the left pixels whose
/// match is hidden in the right image.
struct LayeredPair {
  cv::Mat left, right, gt_px, occluded;
};
inline LayeredPair layered_pair(cv::Size size, cv::Rect fg, int d_bg, int d_fg) {
  const int pad = 2 * d_fg + 2;
  const cv::Mat B = texture(cv::Size(size.width + pad, size.height), 1);
  const cv::Mat F = texture(size, 2);
  LayeredPair p;
  p.left.create(size, CV_8UC3);
  p.right.create(size, CV_8UC3);
  p.gt_px.create(size, CV_32FC1);
  p.occluded = cv::Mat::zeros(size, CV_8U);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      const bool in_fg = fg.contains(cv::Point(x, y));
      p.left.at<cv::Vec3b>(y, x) = in_fg ? F.at<cv::Vec3b>(y, x) : B.at<cv::Vec3b>(y, x + pad);
      p.gt_px.at<float>(y, x) = float(in_fg ? d_fg : d_bg);
      const int xf = x + d_fg;  // right pixel x sees the foreground pixel xf of the left
      const bool r_fg = fg.contains(cv::Point(xf, y));
      p.right.at<cv::Vec3b>(y, x) = r_fg ? F.at<cv::Vec3b>(y, xf) : B.at<cv::Vec3b>(y, x + d_bg + pad);
      if (!in_fg && fg.contains(cv::Point(x - d_bg + d_fg, y))) p.occluded.at<uchar>(y, x) = 255;
    }
  }
  return p;
}

/// Share of pixels in `mask` (all when empty) with |d - gt| > tol or d unknown.
inline double bad_fraction(const cv::Mat& d, const cv::Mat& gt, double tol,
                           const cv::Mat& mask = cv::Mat()) {
  long n = 0, bad = 0;
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      if (!mask.empty() && !mask.at<uchar>(y, x)) continue;
      ++n;
      const float v = d.at<float>(y, x);
      if (!std::isfinite(v) || std::abs(v - gt.at<float>(y, x)) > tol) ++bad;
    }
  return n ? double(bad) / n : 0.0;
}

}  // namespace argraph::stereo::testing

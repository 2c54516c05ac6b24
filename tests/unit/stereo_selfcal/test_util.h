#pragma once
// Helpers of the self-calibration tests: rotations, angles, the skimage Middlebury
// Motorcycle ground truth (.npz), bad-2.0 scoring of a rectified depth map against it.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>

#include <zlib.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "../../support/pose_angles.h"

namespace argraph::stereo::testing {

inline cv::Matx33d to_matx(const std::array<double, 9>& a) {
  return cv::Matx33d(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]);
}
inline cv::Vec3d to_vec(const std::array<double, 3>& a) { return cv::Vec3d(a[0], a[1], a[2]); }

using test_support::direction_diff_deg;
using test_support::rotation_diff_deg;
inline cv::Matx33d rodrigues(const cv::Vec3d& w) {
  cv::Matx33d R;
  cv::Rodrigues(w, R);
  return R;
}

inline std::uint32_t le32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int k = 3; k >= 0; --k) v = (v << 8) | static_cast<unsigned char>(s[at + k]);
  return v;
}

/// The first member of an .npz (stored or deflated) as a 2-D float32 array; empty on error.
inline cv::Mat read_npz_f32(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::string zip((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (zip.size() < 30 || le32(zip, 0) != 0x04034b50u) return {};
  const unsigned method = le32(zip, 8) & 0xffffu;
  const std::size_t csize = le32(zip, 18), usize = le32(zip, 22);
  const std::size_t start = 30 + (le32(zip, 26) & 0xffffu) + (le32(zip, 28) & 0xffffu);
  if (start + csize > zip.size()) return {};
  std::string npy;
  if (method == 0) {
    npy = zip.substr(start, csize);
  } else if (method == 8) {
    npy.assign(usize, '\0');
    z_stream zs{};
    if (inflateInit2(&zs, -MAX_WBITS) != Z_OK) return {};
    zs.next_in = reinterpret_cast<Bytef*>(zip.data() + start);
    zs.avail_in = static_cast<uInt>(csize);
    zs.next_out = reinterpret_cast<Bytef*>(npy.data());
    zs.avail_out = static_cast<uInt>(usize);
    const int rc = inflate(&zs, Z_FINISH);
    inflateEnd(&zs);
    if (rc != Z_STREAM_END) return {};
  } else {
    return {};
  }
  if (npy.size() < 10 || npy.compare(0, 6, "\x93NUMPY") != 0) return {};
  const std::size_t hlen =
      static_cast<unsigned char>(npy[8]) | (static_cast<unsigned char>(npy[9]) << 8);
  const std::string header = npy.substr(10, hlen);
  if (header.find("'<f4'") == std::string::npos || header.find("True") != std::string::npos)
    return {};
  int rows = 0, cols = 0;
  const auto lp = header.find('(');
  if (lp == std::string::npos || std::sscanf(header.c_str() + lp, "(%d, %d)", &rows, &cols) != 2)
    return {};
  if (npy.size() < 10 + hlen + std::size_t(rows) * cols * 4) return {};
  cv::Mat out(rows, cols, CV_32FC1);
  std::memcpy(out.data, npy.data() + 10 + hlen, std::size_t(rows) * cols * 4);
  return out;
}

/// Fraction (percent) of ground-truth pixels where the estimate is unknown or off by more
/// than 2 px. depth_rect_m is in a rectified left camera (focal f_rect, centre c_rect,
/// rotation R_rect_orig from the original left camera); the GT disparity lives in the
/// original left image: d = f_orig * B / Z - doffs. Pass R = I and the original camera for
/// an unrectified run.
inline double bad2_pct(const cv::Mat& depth_rect_m, const cv::Matx33d& R_rect_orig, double f_rect,
                       cv::Point2d c_rect, const cv::Mat& gt_px, double f_orig, cv::Point2d c_orig,
                       double baseline_m, double doffs_px, int* scored = nullptr) {
  long n = 0, bad = 0;
  const cv::Matx33d R = R_rect_orig.t();
  for (int v = 0; v < depth_rect_m.rows; ++v)
    for (int u = 0; u < depth_rect_m.cols; ++u) {
      cv::Vec3d ray = R * cv::Vec3d((u - c_rect.x) / f_rect, (v - c_rect.y) / f_rect, 1.0);
      if (ray[2] <= 0) continue;
      const int uo = int(std::lround(f_orig * ray[0] / ray[2] + c_orig.x));
      const int vo = int(std::lround(f_orig * ray[1] / ray[2] + c_orig.y));
      if (uo < 0 || vo < 0 || uo >= gt_px.cols || vo >= gt_px.rows) continue;
      const float g = gt_px.at<float>(vo, uo);
      if (!std::isfinite(g)) continue;
      ++n;
      const float z = depth_rect_m.at<float>(v, u);
      if (!std::isfinite(z) || z <= 0) {
        ++bad;
        continue;
      }
      const double z_orig = z * ray[2];  // X_orig = z * R^T K^-1 [u v 1]
      const double d = f_orig * baseline_m / z_orig - doffs_px;
      if (std::abs(d - g) > 2.0) ++bad;
    }
  if (scored) *scored = int(n);
  return n ? 100.0 * double(bad) / double(n) : 100.0;
}

/// 3-D value noise (trilinear between hashed lattice values in [0, 1]), at unit frequency.
inline double value_noise(double x, double y, double z) {
  auto hash = [](long i, long j, long k) {
    std::uint64_t h = std::uint64_t(i) * 0x9E3779B97F4A7C15ull ^
                      std::uint64_t(j) * 0xC2B2AE3D27D4EB4Full ^
                      std::uint64_t(k) * 0x165667B19E3779F9ull;
    h ^= h >> 29;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 32;
    return double(h & 0xFFFFFF) / double(0xFFFFFF);
  };
  const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const long i = long(fx), j = long(fy), k = long(fz);
  auto s = [](double t) { return t * t * (3 - 2 * t); };
  const double ax = s(x - fx), ay = s(y - fy), az = s(z - fz);
  double c[2][2];
  for (int dj = 0; dj < 2; ++dj)
    for (int dk = 0; dk < 2; ++dk)
      c[dj][dk] = (1 - ax) * hash(i, j + dj, k + dk) + ax * hash(i + 1, j + dj, k + dk);
  const double c0 = (1 - ay) * c[0][0] + ay * c[1][0], c1 = (1 - ay) * c[0][1] + ay * c[1][1];
  return (1 - az) * c0 + az * c1;
}

/// A synthetic scene for exact stereo pairs: a back wall (Z = 6 m), a floor (Y = 1 m) and a
/// slanted panel (|X| < 1, |Y| < 0.6 around (0, 0, 3.5)), textured with 3-D value noise
/// (three octaves, 20-80 cycles per metre) in the left camera's frame.
struct PlaneScene {
  /// Grey level of the first surface hit by the ray from `origin` along `dir`; 0 for none.
  double shade(const cv::Vec3d& origin, const cv::Vec3d& dir) const {
    double best = 1e9;
    auto hit = [&](const cv::Vec3d& n, double d, auto&& inside) {
      const double den = n.dot(dir);
      if (std::abs(den) < 1e-12) return;
      const double s = (d - n.dot(origin)) / den;
      if (s > 1e-6 && s < best && inside(origin + s * dir)) best = s;
    };
    hit(cv::Vec3d(0, 0, 1), 6.0, [](const cv::Vec3d&) { return true; });
    hit(cv::Vec3d(0, 1, 0), 1.0, [](const cv::Vec3d& p) { return p[2] < 6.0; });
    const cv::Vec3d np = cv::normalize(cv::Vec3d(0.5, 0, 1));
    hit(np, np.dot(cv::Vec3d(0, 0, 3.5)),
        [](const cv::Vec3d& p) { return std::abs(p[0]) < 1.0 && std::abs(p[1]) < 0.6; });
    if (best >= 1e9) return 0;
    const cv::Vec3d p = origin + best * dir;
    double v = 0, amp = 0.55;
    for (double fr : {20.0, 40.0, 80.0}) {
      v += amp * value_noise(fr * p[0], fr * p[1], fr * p[2]);
      amp *= 0.5;
    }
    return std::clamp(255.0 * (v - 0.1) / 0.85, 0.0, 255.0);
  }
};

/// Renders the camera K (pixel centres at integers) whose frame is X_cam = R * X + t (X in
/// the scene frame) with 3x3 supersampling.
inline cv::Mat render(const PlaneScene& scene, const cv::Matx33d& K, const cv::Matx33d& R,
                      const cv::Vec3d& t, cv::Size size) {
  cv::Mat out(size, CV_8UC1);
  const cv::Matx33d Rt = R.t();
  const cv::Vec3d centre = -(Rt * t);
  const cv::Matx33d Ki = K.inv();
  for (int v = 0; v < size.height; ++v)
    for (int u = 0; u < size.width; ++u) {
      double sum = 0;
      for (int a = -1; a <= 1; ++a)
        for (int b = -1; b <= 1; ++b) {
          const cv::Vec3d ray = Rt * (Ki * cv::Vec3d(u + a / 3.0, v + b / 3.0, 1.0));
          sum += scene.shade(centre, ray);
        }
      out.at<uchar>(v, u) = cv::saturate_cast<uchar>(sum / 9.0);
    }
  return out;
}

}  // namespace argraph::stereo::testing

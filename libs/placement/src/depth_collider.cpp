#include "argraph/placement/depth_collider.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace argraph::placement {

Pinhole Pinhole::from(const scene::CameraModel& camera) {
  Pinhole p;
  const bool has_p = camera.P[0] != 0;
  p.fx = has_p ? camera.P[0] : camera.fx();
  p.fy = has_p ? camera.P[5] : camera.fy();
  p.cx = has_p ? camera.P[2] : camera.cx();
  p.cy = has_p ? camera.P[6] : camera.cy();
  p.width_px = camera.width_px;
  p.height_px = camera.height_px;
  return p;
}

bool Pinhole::project(const Eigen::Vector3d& p, Eigen::Vector2d* uv) const {
  if (!(p.z() > 1e-12)) return false;
  *uv = Eigen::Vector2d(fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy);
  return true;
}

Eigen::Vector3d Pinhole::back_project(double u, double v, double z) const {
  return Eigen::Vector3d((u - cx) * z / fx, (v - cy) * z / fy, z);
}

bool Pinhole::in_image(const Eigen::Vector2d& uv) const {
  const double iu = std::floor(uv.x() + 0.5), iv = std::floor(uv.y() + 0.5);
  return iu >= 0 && iv >= 0 && iu <= width_px - 1 && iv <= height_px - 1;
}

bool Pinhole::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy)) {
    return bad("focal lengths must be finite and > 0 pixels");
  }
  if (!std::isfinite(cx) || !std::isfinite(cy)) return bad("principal point must be finite");
  if (width_px <= 0 || height_px <= 0) return bad("image size must be > 0 pixels");
  return true;
}

bool DepthColliderOptions::IsValid(std::string* error) const {
  (void)error;  // every combination is valid
  return true;
}

Result<DepthCollider, PlacementError> DepthCollider::create(const cv::Mat& depth_m,
                                                            const Pinhole& camera,
                                                            const DepthColliderOptions& options) {
  std::string why;
  if (!camera.IsValid(&why)) return fail(PlacementError::kInvalidArgument, "camera: " + why);
  if (!options.IsValid(&why)) return fail(PlacementError::kInvalidArgument, "options: " + why);
  if (depth_m.type() != CV_32FC1) {
    return fail(PlacementError::kInvalidArgument,
                "depth map: type " + std::to_string(depth_m.type()) + "; expected CV_32FC1 metres");
  }
  if (depth_m.cols != camera.width_px || depth_m.rows != camera.height_px) {
    return fail(PlacementError::kInvalidArgument,
                "depth map is " + std::to_string(depth_m.cols) + "x" + std::to_string(depth_m.rows) +
                    "; the camera is " + std::to_string(camera.width_px) + "x" +
                    std::to_string(camera.height_px));
  }
  DepthCollider c;
  c.camera_ = camera;
  c.options_ = options;
  const float unknown = options.unknown_is_solid ? -std::numeric_limits<float>::infinity()
                                                 : std::numeric_limits<float>::infinity();
  int w = depth_m.cols, h = depth_m.rows;
  std::vector<float> level0(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y) {
    const float* row = depth_m.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const float d = row[x];
      level0[static_cast<std::size_t>(y) * w + x] = (std::isfinite(d) && d > 0) ? d : unknown;
    }
  }
  c.levels_.push_back(std::move(level0));
  c.widths_.push_back(w);
  c.heights_.push_back(h);
  while (w > 1 || h > 1) {
    const int w2 = (w + 1) / 2, h2 = (h + 1) / 2;
    const std::vector<float>& src = c.levels_.back();
    std::vector<float> dst(static_cast<std::size_t>(w2) * h2);
    for (int y = 0; y < h2; ++y) {
      for (int x = 0; x < w2; ++x) {
        float m = std::numeric_limits<float>::infinity();
        for (int dy = 0; dy < 2; ++dy) {
          for (int dx = 0; dx < 2; ++dx) {
            const int sx = 2 * x + dx, sy = 2 * y + dy;
            if (sx < w && sy < h) m = std::min(m, src[static_cast<std::size_t>(sy) * w + sx]);
          }
        }
        dst[static_cast<std::size_t>(y) * w2 + x] = m;
      }
    }
    c.levels_.push_back(std::move(dst));
    c.widths_.push_back(w2);
    c.heights_.push_back(h2);
    w = w2;
    h = h2;
  }
  return c;
}

double DepthCollider::depth_at(double u, double v) const {
  const int w = widths_[0], h = heights_[0];
  if (!(std::abs(u) < 1e9) || !(std::abs(v) < 1e9)) return std::numeric_limits<double>::quiet_NaN();
  if (options_.lookup == DepthLookup::kBilinear) {
    const double x0 = std::floor(u), y0 = std::floor(v);
    const int ix = static_cast<int>(x0), iy = static_cast<int>(y0);
    if (ix >= 0 && iy >= 0 && ix + 1 < w && iy + 1 < h) {
      const double a = level0(ix, iy), b = level0(ix + 1, iy), c = level0(ix, iy + 1),
                   d = level0(ix + 1, iy + 1);
      if (std::isfinite(a) && std::isfinite(b) && std::isfinite(c) && std::isfinite(d)) {
        const double fu = u - x0, fv = v - y0;
        return (1 - fv) * ((1 - fu) * a + fu * b) + fv * ((1 - fu) * c + fu * d);
      }
    }
  }
  const int iu = static_cast<int>(std::floor(u + 0.5)), iv = static_cast<int>(std::floor(v + 0.5));
  if (iu < 0 || iv < 0 || iu >= w || iv >= h) return std::numeric_limits<double>::quiet_NaN();
  return level0(iu, iv);
}

bool DepthCollider::point_collides(const Eigen::Vector3d& p) const {
  ++point_queries_;
  Eigen::Vector2d uv;
  if (!camera_.project(p, &uv)) return options_.off_image_is_solid;
  const double d = depth_at(uv.x(), uv.y());
  if (std::isnan(d)) return options_.off_image_is_solid;
  return p.z() >= d;
}

bool DepthCollider::region_free(double u_min, double u_max, double v_min, double v_max,
                               double z_max) const {
  const int w = widths_[0], h = heights_[0];
  if (!(u_min <= u_max) || !(v_min <= v_max)) return false;  // NaN or empty: be cautious
  // The pixels any lookup inside the rectangle may read.
  const double lo = options_.lookup == DepthLookup::kBilinear ? 0.0 : 0.5;
  const double hi_extra = options_.lookup == DepthLookup::kBilinear ? 1.0 : 0.0;
  auto clampd = [](double x, double a, double b) { return std::min(std::max(x, a), b); };
  const int i0 = static_cast<int>(std::floor(clampd(u_min + lo, -2.0, w + 2.0)));
  const int i1 = static_cast<int>(std::floor(clampd(u_max + lo, -2.0, w + 2.0)) + hi_extra);
  const int j0 = static_cast<int>(std::floor(clampd(v_min + lo, -2.0, h + 2.0)));
  const int j1 = static_cast<int>(std::floor(clampd(v_max + lo, -2.0, h + 2.0)) + hi_extra);
  int x0 = i0, x1 = i1, y0 = j0, y1 = j1;
  if (x0 < 0 || y0 < 0 || x1 > w - 1 || y1 > h - 1) {
    if (options_.off_image_is_solid) return false;
    x0 = std::max(x0, 0);
    y0 = std::max(y0, 0);
    x1 = std::min(x1, w - 1);
    y1 = std::min(y1, h - 1);
    if (x0 > x1 || y0 > y1) return true;  // entirely off-image, which is free
  }
  std::size_t l = 0;
  while (l + 1 < levels_.size() && ((x1 >> l) - (x0 >> l) > 1 || (y1 >> l) - (y0 >> l) > 1)) ++l;
  ++region_queries_;
  const std::vector<float>& lev = levels_[l];
  const int lw = widths_[l];
  for (int ty = y0 >> l; ty <= (y1 >> l); ++ty) {
    for (int tx = x0 >> l; tx <= (x1 >> l); ++tx) {
      ++region_tile_reads_;
      if (!(z_max < lev[static_cast<std::size_t>(ty) * lw + tx])) return false;  // a surface may be hit
    }
  }
  return true;
}

}  // namespace argraph::placement

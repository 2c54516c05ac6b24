#include "distortion_warp.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace argraph::render {

namespace {
RenderResult<DistortionWarp> build(const scene::CameraModel& camera,
                                   const PinholeProjection& ideal);
}  // namespace

RenderResult<DistortionWarp> DistortionWarp::create(const scene::CameraModel& camera,
                                                    const PinholeProjection& ideal) {
  try {
    return build(camera, ideal);
  } catch (const cv::Exception& e) {  // OpenCV throws on input it cannot take
    return fail(RenderError::kInvalidArgument,
                "camera '" + camera.name + "': OpenCV refused the distortion: " + e.what());
  }
}

namespace {
RenderResult<DistortionWarp> build(const scene::CameraModel& camera,
                                   const PinholeProjection& ideal) {
  const int W = camera.width_px, H = camera.height_px;
  const cv::Matx33d K(ideal.fx, 0, ideal.cx, 0, ideal.fy, ideal.cy, 0, 0, 1);
  const cv::Mat D(camera.D, true);
  // Every camera pixel, undistorted to normalised coordinates (x/z, y/z).
  std::vector<cv::Point2d> pixels(size_t(W) * size_t(H));
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) pixels[size_t(v) * W + u] = {double(u), double(v)};
  std::vector<cv::Point2d> normalised;
  cv::undistortPoints(pixels, normalised, K, D, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-7));
  // Check the inversion: re-distorting must land on the pixel again.
  std::vector<cv::Point3d> rays(normalised.size());
  for (size_t i = 0; i < rays.size(); ++i) rays[i] = {normalised[i].x, normalised[i].y, 1.0};
  std::vector<cv::Point2d> back;
  cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, back);
  double worst = 0;
  size_t worst_i = 0;
  for (size_t i = 0; i < back.size(); ++i) {
    const double e = std::hypot(back[i].x - pixels[i].x, back[i].y - pixels[i].y);
    if (!(e <= worst)) worst = e, worst_i = i;  // NaN counts as worst
  }
  if (!(worst <= 1e-3)) {
    return fail(RenderError::kInvalidArgument,
                "camera '" + camera.name + "': the distortion cannot be inverted over the image (" +
                    "pixel (" + std::to_string(int(pixels[worst_i].x)) + ", " +
                    std::to_string(int(pixels[worst_i].y)) + ") re-distorts " +
                    std::to_string(worst) +
                    " px away); expected coefficients that do not fold "
                    "the image");
  }
  // The canvas: K's focal lengths, the bounds of the undistorted image plus one pixel.
  double u_lo = 1e300, u_hi = -1e300, v_lo = 1e300, v_hi = -1e300;
  for (const auto& n : normalised) {
    const double u = ideal.fx * n.x + ideal.cx, v = ideal.fy * n.y + ideal.cy;
    u_lo = std::min(u_lo, u), u_hi = std::max(u_hi, u);
    v_lo = std::min(v_lo, v), v_hi = std::max(v_hi, v);
  }
  const double u0 = std::floor(u_lo) - 1, v0 = std::floor(v_lo) - 1;
  const double cw = std::ceil(u_hi) + 1 - u0 + 1, ch = std::ceil(v_hi) + 1 - v0 + 1;
  if (cw * ch > 4.0 * W * H || cw > 16384 || ch > 16384) {
    return fail(RenderError::kInvalidArgument,
                "camera '" + camera.name + "': the undistorted image spans " +
                    std::to_string(int(cw)) + "x" + std::to_string(int(ch)) +
                    " px, more than 4x the image's pixels; expected a milder distortion");
  }
  DistortionWarp w;
  w.canvas = ideal;
  w.canvas.cx = ideal.cx - u0;
  w.canvas.cy = ideal.cy - v0;
  w.canvas.width_px = int(cw);
  w.canvas.height_px = int(ch);
  w.canvas_from_image.create(H, W, CV_32FC2);
  for (int v = 0; v < H; ++v) {
    auto* row = w.canvas_from_image.ptr<cv::Vec2f>(v);
    for (int u = 0; u < W; ++u) {
      const auto& n = normalised[size_t(v) * W + u];
      row[u] = {float(w.canvas.fx * n.x + w.canvas.cx), float(w.canvas.fy * n.y + w.canvas.cy)};
    }
  }
  const cv::Matx33d Kc(w.canvas.fx, 0, w.canvas.cx, 0, w.canvas.fy, w.canvas.cy, 0, 0, 1);
  cv::Mat mx, my;
  cv::initUndistortRectifyMap(K, D, cv::noArray(), Kc,
                              cv::Size(w.canvas.width_px, w.canvas.height_px), CV_32FC1, mx, my);
  cv::Mat unused;
  cv::convertMaps(mx, my, w.image_from_canvas, unused, CV_16SC2, true);
  cv::convertMaps(w.canvas_from_image, cv::noArray(), w.canvas_from_image_fixed,
                  w.canvas_from_image_frac, CV_16SC2);
  return w;
}
}  // namespace

}  // namespace argraph::render

#pragma once
// The OpenGL projection of a pinhole camera that matches OpenCV's projection exactly.
//
// OpenCV: u = fx * x / z + cx, v = fy * y / z + cy, pixel (0, 0) the centre of the top-left
// pixel, optical frame x right, y down, z forward (metres). The renderer draws image row v
// into GL window row v (so glReadPixels returns rows top-down, no flip), and GL puts the
// centre of window pixel (i, j) at (i + 0.5, j + 0.5). Hence, for a point of the camera
// frame, clip = P * (x, y, z, 1) with
//   x_clip = 2 fx / W * x + (2 (cx + 0.5) / W - 1) * z
//   y_clip = 2 fy / H * y + (2 (cy + 0.5) / H - 1) * z
//   z_clip = far / (far - near) * (z - near)        (glClipControl ZERO_TO_ONE)
//   w_clip = z
// and window depth d = far / (far - near) * (1 - near / z): 0 at near, 1 at far.
//
// The projection itself is an ideal pinhole; lens distortion is handled by the renderer
// (Intrinsics::kDistorted: the virtual layer is warped into the camera's distorted image
// geometry), or images must be undistorted/rectified. Thread-safe (pure functions).

#include <array>

#include <argraph/render/error.h>
#include <argraph/scene/camera_model.h>

namespace argraph::render {

/// Pinhole intrinsics in pixels plus the image size and the clip range (metres).
struct PinholeProjection {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width_px = 0, height_px = 0;
  double near_m = 0.05, far_m = 100.0;

  /// Column-major 4x4 (OpenGL order) mapping the camera optical frame to clip space.
  std::array<float, 16> clip_from_camera() const;
  /// Window depth in [0, 1] of a point at depth z_m (z along the optical axis), unclamped.
  double window_depth(double z_m) const { return far_m / (far_m - near_m) * (1.0 - near_m / z_m); }
  bool IsValid(std::string* error) const;
};

/// Which matrix of a CameraModel gives the intrinsics of the images handed to the renderer.
enum class Intrinsics {
  kK,  // K (the camera must have no distortion: undistort images first)
  kP,  // P (rectified images, e.g. the left image of a rectified stereo pair)
  kDistorted,  // K plus the camera's distortion (plumb_bob or rational_polynomial): images
               // in the camera's own, distorted geometry; the renderer draws with K on an
               // ideal canvas and warps the virtual layer with the distortion (see
               // occlusion_renderer.h). The projection returned here is that of K.
};

/// The projection of `camera` with near/far; fails (kInvalidArgument) when the camera is
/// invalid, when kK is asked of a camera with distortion, when kDistorted is asked of a
/// distortion model other than plumb_bob / rational_polynomial, or when near/far are not
/// 0 < near < far.
RenderResult<PinholeProjection> projection_from_camera(const scene::CameraModel& camera,
                                                       double near_m, double far_m,
                                                       Intrinsics intrinsics = Intrinsics::kK);

}  // namespace argraph::render

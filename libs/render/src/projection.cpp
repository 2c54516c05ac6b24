#include <argraph/render/projection.h>

#include <cmath>
#include <string>

namespace argraph::render {

std::array<float, 16> PinholeProjection::clip_from_camera() const {
  const double W = width_px, H = height_px;
  const double a = far_m / (far_m - near_m);
  std::array<float, 16> m{};  // column-major: m[col * 4 + row]
  m[0 * 4 + 0] = float(2.0 * fx / W);
  m[2 * 4 + 0] = float(2.0 * (cx + 0.5) / W - 1.0);
  m[1 * 4 + 1] = float(2.0 * fy / H);
  m[2 * 4 + 1] = float(2.0 * (cy + 0.5) / H - 1.0);
  m[2 * 4 + 2] = float(a);
  m[3 * 4 + 2] = float(-a * near_m);
  m[2 * 4 + 3] = 1.0f;
  return m;
}

bool PinholeProjection::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
    return bad("focal lengths must be positive and finite (fx " + std::to_string(fx) + ", fy " +
               std::to_string(fy) + ")");
  if (!std::isfinite(cx) || !std::isfinite(cy)) return bad("principal point is not finite");
  if (width_px <= 0 || height_px <= 0)
    return bad("image size must be positive (" + std::to_string(width_px) + "x" +
               std::to_string(height_px) + ")");
  if (!(near_m > 0) || !(far_m > near_m) || !std::isfinite(far_m))
    return bad("need 0 < near_m < far_m < inf (near " + std::to_string(near_m) + ", far " +
               std::to_string(far_m) + ")");
  return true;
}

RenderResult<PinholeProjection> projection_from_camera(const scene::CameraModel& camera,
                                                       double near_m, double far_m,
                                                       Intrinsics intrinsics) {
  PinholeProjection p;
  p.width_px = camera.width_px;
  p.height_px = camera.height_px;
  p.near_m = near_m;
  p.far_m = far_m;
  if (intrinsics == Intrinsics::kK || intrinsics == Intrinsics::kDistorted) {
    if (intrinsics == Intrinsics::kDistorted && !camera.undistorted() &&
        camera.distortion_model != "plumb_bob" && camera.distortion_model != "rational_polynomial") {
      return fail(RenderError::kInvalidArgument,
                  "camera '" + camera.name + "': distortion model '" + camera.distortion_model +
                      "' is not supported (expected plumb_bob or rational_polynomial)");
    }
    const size_t nd = camera.D.size();
    if (intrinsics == Intrinsics::kDistorted && !camera.undistorted() && nd != 4 && nd != 5 &&
        nd != 8 && nd != 12 && nd != 14) {
      return fail(RenderError::kInvalidArgument,
                  "camera '" + camera.name + "': " + std::to_string(nd) +
                      " distortion coefficients; expected 4, 5, 8, 12 or 14 (OpenCV's k1 k2 p1 "
                      "p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]])");
    }
    if (intrinsics == Intrinsics::kK && !camera.undistorted()) {
      return fail(RenderError::kInvalidArgument,
                  "camera '" + camera.name +
                      "' has lens distortion: the renderer draws an ideal pinhole; undistort the "
                      "images (and pass a distortion-free camera), use Intrinsics::kDistorted "
                      "for images in the camera's own geometry or Intrinsics::kP for rectified "
                      "images");
    }
    p.fx = camera.fx();
    p.fy = camera.fy();
    p.cx = camera.cx();
    p.cy = camera.cy();
  } else {
    p.fx = camera.P[0];
    p.fy = camera.P[5];
    p.cx = camera.P[2];
    p.cy = camera.P[6];
  }
  std::string why;
  if (!p.IsValid(&why)) {
    return fail(RenderError::kInvalidArgument, "camera '" + camera.name + "': " + why);
  }
  return p;
}

}  // namespace argraph::render

#include <argraph/stereo/depth.h>

#include <cmath>
#include <limits>

namespace argraph::stereo {

bool StereoGeometry::IsValid(std::string* error) const {
  auto bad = [&](const char* why) {
    if (error) *error = why;
    return false;
  };
  if (width_px <= 0 || height_px <= 0) return bad("image size must be positive");
  if (!(std::isfinite(focal_px) && focal_px > 0)) return bad("focal_px must be finite and > 0");
  if (!(std::isfinite(baseline_m) && baseline_m > 0))
    return bad("baseline_m must be finite and > 0");
  if (!std::isfinite(doffs_px) || !std::isfinite(cx_px) || !std::isfinite(cy_px))
    return bad("doffs_px, cx_px, cy_px must be finite");
  return true;
}

namespace {
// The same hyperbola both ways: out = f*B / (in + offset), unknown -> NaN.
// `out`: written in place when it has in's size and CV_32FC1 (create() keeps its memory).
Result<cv::Mat, StereoError> invert(const cv::Mat& in, const StereoGeometry& g, double offset_in,
                                    double offset_out, const char* what, cv::Mat out = {}) {
  std::string why;
  if (!g.IsValid(&why)) return fail(StereoError::kMissingCalibration, "StereoGeometry: " + why);
  if (in.empty() || in.type() != CV_32FC1)
    return fail(StereoError::kInvalidInput, std::string(what) + ": expected a CV_32FC1 image");
  const float fb = float(g.focal_px * g.baseline_m);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  out.create(in.size(), CV_32FC1);
  for (int y = 0; y < in.rows; ++y) {
    const float* p = in.ptr<float>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < in.cols; ++x) {
      const float v = p[x] + float(offset_in);
      o[x] = (std::isfinite(v) && v > 0) ? fb / v - float(offset_out) : nan;
    }
  }
  return out;
}
}  // namespace

Result<cv::Mat, StereoError> disparity_to_depth(const cv::Mat& disparity_px,
                                                const StereoGeometry& geometry, cv::Mat into) {
  return invert(disparity_px, geometry, geometry.doffs_px, 0.0, "disparity_to_depth", into);
}

Result<cv::Mat, StereoError> depth_to_disparity(const cv::Mat& depth_m,
                                                const StereoGeometry& geometry) {
  return invert(depth_m, geometry, 0.0, geometry.doffs_px, "depth_to_disparity");
}

}  // namespace argraph::stereo

#include <argraph/stereo/pipeline.h>

#include <chrono>

namespace argraph::stereo {
namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

bool PipelineOptions::IsValid(std::string* error) const {
  std::string why;
  if (!rectifier.IsValid(&why)) {
    if (error) *error = "rectifier: " + why;
    return false;
  }
  if (!matcher.IsValid(&why)) {
    if (error) *error = "matcher: " + why;
    return false;
  }
  if (!mesh.IsValid(&why)) {
    if (error) *error = "mesh: " + why;
    return false;
  }
  return true;
}

Result<StereoPipeline, StereoError> StereoPipeline::with_rectifier(
    Result<Rectifier, StereoError> rect, const PipelineOptions& options) {
  if (!rect) return fail(rect.error().code, rect.error().message);
  auto m = StereoMatcher::create(options.matcher);
  if (!m) return fail(m.error().code, m.error().message);
  StereoPipeline p(options, std::move(*m));
  p.geometry_ = rect->geometry();
  p.camera_ = rect->rectified_left();
  p.rectifier_.emplace(std::move(*rect));
  return p;
}

Result<StereoPipeline, StereoError> StereoPipeline::create(const scene::StereoModel& model,
                                                           const PipelineOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(StereoError::kInvalidOptions, "PipelineOptions: " + why);
  return with_rectifier(Rectifier::create(model, options.rectifier), options);
}

Result<StereoPipeline, StereoError> StereoPipeline::create(const scene::CameraModel& left,
                                                           const scene::CameraModel& right,
                                                           const PipelineOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(StereoError::kInvalidOptions, "PipelineOptions: " + why);
  return with_rectifier(Rectifier::create_from_cameras(left, right, options.rectifier), options);
}

Result<StereoPipeline, StereoError> StereoPipeline::create(const StereoGeometry& g,
                                                           const PipelineOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(StereoError::kInvalidOptions, "PipelineOptions: " + why);
  if (!g.IsValid(&why)) return fail(StereoError::kMissingCalibration, "StereoGeometry: " + why);
  auto m = StereoMatcher::create(options.matcher);
  if (!m) return fail(m.error().code, m.error().message);
  StereoPipeline p(options, std::move(*m));
  p.geometry_ = g;
  p.camera_ = scene::CameraModel::pinhole(g.width_px, g.height_px, g.focal_px, g.focal_px, g.cx_px,
                                          g.cy_px);
  return p;
}

Result<StereoFrame, StereoError> StereoPipeline::process(const cv::Mat& left,
                                                         const cv::Mat& right) {
  return process(left, right, PipelineOutputs{});
}

Result<StereoFrame, StereoError> StereoPipeline::process(const cv::Mat& left, const cv::Mat& right,
                                                         const PipelineOutputs& into) {
  const auto t0 = std::chrono::steady_clock::now();
  StereoFrame f;
  const cv::Size size(geometry_.width_px, geometry_.height_px);
  const bool rect_in_place = !into.left_rect.empty() && into.left_rect.size() == size &&
                             into.left_rect.type() == left.type();
  if (rect_in_place) f.left_rect = into.left_rect;  // remap / copyTo keep its memory
  cv::Mat right_rect;
  if (rectifier_) {
    auto r = rectifier_->rectify(left, right, &f.left_rect, &right_rect_);
    if (!r) return fail(r.error().code, r.error().message);
    right_rect = right_rect_;
  } else {
    if (left.cols != geometry_.width_px || left.rows != geometry_.height_px)
      return fail(StereoError::kSizeMismatch,
                  "stereo pair: calibration is for " + std::to_string(geometry_.width_px) + "x" +
                      std::to_string(geometry_.height_px) + " but the left image is " +
                      std::to_string(left.cols) + "x" + std::to_string(left.rows));
    if (rect_in_place)
      left.copyTo(f.left_rect);
    else
      f.left_rect = left;
    right_rect = right;
  }
  f.summary.rectify_ms = ms_since(t0);
  auto d = matcher_.compute(f.left_rect, right_rect);
  if (!d) return fail(d.error().code, d.error().message);
  f.disparity = std::move(*d);
  f.summary.matcher = f.disparity.summary;
  const auto t1 = std::chrono::steady_clock::now();
  auto z = disparity_to_depth(f.disparity.disparity_px, geometry_, into.depth_m);
  if (!z) return fail(z.error().code, z.error().message);
  f.depth_m = std::move(*z);
  f.summary.depth_ms = ms_since(t1);
  if (options_.build_mesh) {
    const auto t2 = std::chrono::steady_clock::now();
    auto m = build_depth_mesh(f.depth_m, DepthIntrinsics::from(geometry_), options_.mesh);
    if (!m) return fail(m.error().code, m.error().message);
    f.summary.mesh = m->summary;
    f.mesh = std::move(m->mesh);
    f.summary.mesh_ms = ms_since(t2);
  }
  f.summary.total_ms = ms_since(t0);
  return f;
}

}  // namespace argraph::stereo

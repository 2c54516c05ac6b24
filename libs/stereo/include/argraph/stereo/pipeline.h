#pragma once
// StereoPipeline: rectification (optional) -> disparity -> depth -> depth mesh (optional),
// the whole of what the stereo_depth node runs per frame, in one object.
//
// Frames: outputs are in the rectified left camera's optical frame (metres; depth NaN =
// unknown). Thread-safety: one object per thread (the matcher keeps buffers).

#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/scene/camera_model.h>
#include <argraph/stereo/depth.h>
#include <argraph/stereo/depth_mesh.h>
#include <argraph/stereo/disparity.h>
#include <argraph/stereo/rectifier.h>
#include <argraph/stereo/stereo_error.h>

namespace argraph::stereo {

struct PipelineOptions {
  RectifierOptions rectifier;  // used only when built from a StereoModel or two cameras
  MatcherOptions matcher;
  MeshOptions mesh;
  // The mesh costs ~100 ms per 640x480 frame at grid step 2 (~20 ms at step 4) on this
  // 2-core machine: only build it when someone wants it.
  bool build_mesh = false;
  bool IsValid(std::string* error) const;
};

struct PipelineSummary {
  MatcherSummary matcher;
  MeshSummary mesh;
  double rectify_ms = 0;
  double depth_ms = 0;
  double mesh_ms = 0;
  double total_ms = 0;
};

struct StereoFrame {
  cv::Mat left_rect;  // rectified left image (shares the input's pixels when the pair
                      // was already rectified)
  DisparityResult disparity;
  cv::Mat depth_m;  // CV_32FC1, metres, NaN = unknown
  std::optional<DepthMesh> mesh;
  PipelineSummary summary;
};

/// Where process() writes its image outputs when the caller wants them in its own memory
/// (e.g. the pixel vector of a message being built in a loaned bus slot). Each is a header
/// over memory the caller owns and keeps alive during process(); an empty one, or one of
/// another size or type, is not used (the output is then allocated as usual). Compare the
/// output's .data with the buffer's to see whether it landed in place.
struct PipelineOutputs {
  cv::Mat left_rect;  // geometry() size, the left input's type
  cv::Mat depth_m;    // geometry() size, CV_32FC1
};

class StereoPipeline {
 public:
  /// For raw pairs from a calibrated rig: rectifies with maps computed here once.
  static Result<StereoPipeline, StereoError> create(const scene::StereoModel& model,
                                                    const PipelineOptions& options = {});
  /// For raw pairs whose cameras carry their rectification (R, P; see
  /// Rectifier::create_from_cameras), e.g. from /camera/<side>/calibration.
  static Result<StereoPipeline, StereoError> create(const scene::CameraModel& left,
                                                    const scene::CameraModel& right,
                                                    const PipelineOptions& options = {});
  /// For pairs that are already rectified (e.g. Middlebury), with their geometry.
  static Result<StereoPipeline, StereoError> create(const StereoGeometry& rectified,
                                                    const PipelineOptions& options = {});

  /// Processes one synchronised pair. Errors as Rectifier::rectify / StereoMatcher::compute;
  /// textureless input is not an error (all-NaN depth, summary.matcher.all_unknown).
  Result<StereoFrame, StereoError> process(const cv::Mat& left, const cv::Mat& right);
  /// As above, with the rectified left image and the depth map written into `into`'s
  /// buffers where they fit (the frame's left_rect / depth_m then share them). The pipeline
  /// keeps its own intermediate buffers (the rectified right image) between calls.
  Result<StereoFrame, StereoError> process(const cv::Mat& left, const cv::Mat& right,
                                           const PipelineOutputs& into);

  const StereoGeometry& geometry() const { return geometry_; }
  /// The rectified left camera (distortion-free) that depth_m and the mesh belong to.
  const scene::CameraModel& camera() const { return camera_; }
  const PipelineOptions& options() const { return options_; }

 private:
  StereoPipeline(PipelineOptions o, StereoMatcher m) : options_(o), matcher_(std::move(m)) {}
  static Result<StereoPipeline, StereoError> with_rectifier(Result<Rectifier, StereoError> rect,
                                                            const PipelineOptions& options);
  PipelineOptions options_;
  StereoMatcher matcher_;
  std::optional<Rectifier> rectifier_;
  cv::Mat right_rect_;  // reused between frames
  StereoGeometry geometry_;
  scene::CameraModel camera_;
};

}  // namespace argraph::stereo

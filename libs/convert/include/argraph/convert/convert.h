#pragma once
// argraph::convert — the one place where messages (msgs/) meet domain types, for nodes:
// foxglove.RawImage <-> cv::Mat, foxglove.CameraCalibration <-> scene::CameraModel,
// foxglove.FrameTransform <-> scene::Pose, time stamps <-> foxglove.Time.
//
// Views returned by image_view() alias the message's bytes: they are valid only as long as
// the message (the bus Sample) is. Builders write into a FlatBufferBuilder (for instance one
// that builds inside a loaned bus slot). Thread-safe (no state). Errors name the field.

#include <cstdint>
#include <string>
#include <string_view>

#include <flatbuffers/flatbuffers.h>
#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/msgs/CameraCalibration_generated.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/RawImage_generated.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::convert {

enum class ConvertError { kMissingField, kBadSize, kUnsupportedEncoding };

/// ns since the Unix epoch <-> foxglove.Time.
foxglove::Time to_time(std::int64_t stamp_ns);
std::int64_t from_time(const foxglove::Time* t);

/// OpenCV type of a RawImage encoding (rgb8/bgr8 -> CV_8UC3, mono8 -> CV_8UC1, rgba8/bgra8 ->
/// CV_8UC4, 32FC1 -> CV_32FC1, mono16/16UC1 -> CV_16UC1), or -1.
int cv_type_of(std::string_view encoding);

/// A cv::Mat header over the message's pixels (no copy; read-only by contract).
Result<cv::Mat, ConvertError> image_view(const foxglove::RawImage& image);

/// Builds a RawImage holding a copy of `image` (one copy, straight into the builder's
/// buffer). `encoding` must match image.type() (e.g. "bgr8" for CV_8UC3 from OpenCV).
flatbuffers::Offset<foxglove::RawImage> build_image(flatbuffers::FlatBufferBuilder& b,
                                                    const cv::Mat& image,
                                                    std::string_view encoding,
                                                    std::string_view frame_id,
                                                    std::int64_t stamp_ns);

/// Calibration message <-> CameraModel.
flatbuffers::Offset<foxglove::CameraCalibration> build_calibration(
    flatbuffers::FlatBufferBuilder& b, const scene::CameraModel& model, std::int64_t stamp_ns);
Result<scene::CameraModel, ConvertError> camera_model(const foxglove::CameraCalibration& msg);

/// FrameTransform (T_parent_child) <-> Pose.
flatbuffers::Offset<foxglove::FrameTransform> build_transform(flatbuffers::FlatBufferBuilder& b,
                                                              const scene::Pose& T_parent_child,
                                                              std::string_view parent_frame,
                                                              std::string_view child_frame,
                                                              std::int64_t stamp_ns);
Result<scene::Pose, ConvertError> pose(const foxglove::FrameTransform& msg);

}  // namespace argraph::convert

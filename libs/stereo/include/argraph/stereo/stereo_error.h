#pragma once
// The error codes of argraph::stereo. Every fallible call returns
// Result<T, StereoError> whose message names the input and what was expected.

namespace argraph::stereo {

enum class StereoError {
  kInvalidOptions,      // an Options struct failed IsValid()
  kInvalidInput,        // empty image, wrong pixel type, NaN calibration value
  kSizeMismatch,        // left and right (or image and calibration) sizes differ
  kMissingCalibration,  // no usable focal length / baseline
  kUnsupported,         // e.g. a vertical stereo rig
  kOpenCv,              // OpenCV raised cv::Exception (message kept)
  kIo,                  // cannot read or write a file
};

/// Short name of a code, for messages and JSON ("invalid_input", ...).
const char* to_string(StereoError code);

}  // namespace argraph::stereo

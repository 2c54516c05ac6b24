#pragma once
// Disparity <-> depth for a rectified stereo pair, and the geometry that links them.
//
// Frames: everything is in the rectified left camera's optical frame (x right, y down,
// z forward, metres); pixel (0, 0) is the centre of the top-left pixel. Thread-safe (pure
// functions).

#include <string>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/stereo/stereo_error.h>

namespace argraph::stereo {

/// Geometry of a rectified pair: Z_m = focal_px * baseline_m / (disparity_px + doffs_px).
struct StereoGeometry {
  int width_px = 0;         // rectified image size
  int height_px = 0;
  double focal_px = 0;      // rectified focal length (fx = fy)
  double cx_px = 0;         // principal point of the rectified left camera
  double cy_px = 0;
  double baseline_m = 0;    // distance between the optical centres, > 0
  double doffs_px = 0;      // cx_right - cx_left (Middlebury "doffs"; 0 after zero-disparity
                            // rectification)
  /// True when focal, baseline and size are positive and finite; else writes why.
  bool IsValid(std::string* error) const;
};

/// Converts a CV_32FC1 disparity map (pixels, NaN or <= -doffs = unknown) into depth
/// (CV_32FC1, metres, NaN = unknown). Fails on a wrong type or an invalid geometry. The
/// result is written into `into`'s memory when that has the map's size and type (e.g. the
/// pixels of a message in a loaned bus slot), else into a new matrix.
Result<cv::Mat, StereoError> disparity_to_depth(const cv::Mat& disparity_px,
                                                const StereoGeometry& geometry,
                                                cv::Mat into = {});

/// The inverse: depth (CV_32FC1, metres, NaN/inf/<= 0 = unknown) to disparity (pixels, NaN).
Result<cv::Mat, StereoError> depth_to_disparity(const cv::Mat& depth_m,
                                                const StereoGeometry& geometry);

}  // namespace argraph::stereo

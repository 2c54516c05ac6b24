#pragma once
// Lens distortion for the renderer (Intrinsics::kDistorted): the scene is drawn with the
// ideal pinhole K on a canvas large enough to hold the undistorted view of the whole image,
// and the virtual layer is then warped into the camera's own, distorted image geometry.
//
// Two maps, computed once per camera with OpenCV's distortion model (the one cv::projectPoints
// applies):
//   canvas_from_image  image size, CV_32FC2: for each camera pixel (u, v) the canvas pixel
//                      where the ideal pinhole draws the same ray (cv::undistortPoints,
//                      iterated until re-distorting lands within 1e-3 px of (u, v));
//   image_from_canvas  canvas size: for each canvas pixel the nearest camera pixel of its ray
//                      (cv::initUndistortRectifyMap), used to move the depth map (which lives
//                      in the camera's geometry) onto the canvas.
// Pixel (0, 0) is the centre of the top-left pixel on both grids.
#include <opencv2/core.hpp>

#include <argraph/render/error.h>
#include <argraph/render/projection.h>
#include <argraph/scene/camera_model.h>

namespace argraph::render {

struct DistortionWarp {
  PinholeProjection canvas;   // K's focal lengths; principal point and size of the canvas
  cv::Mat canvas_from_image;  // CV_32FC2, camera size
  // The same as cv::remap's fixed-point maps (cv::convertMaps: CV_16SC2 + CV_16UC1), for
  // the bilinear warp of the rendered layer into the camera's geometry.
  cv::Mat canvas_from_image_fixed, canvas_from_image_frac;
  cv::Mat image_from_canvas;  // CV_16SC2, canvas size: nearest camera pixel (for depth maps)

  /// Builds the maps for `camera` (whose distortion must be non-zero) drawn with `ideal`
  /// (the K projection of the camera). Fails with kInvalidArgument when the distortion
  /// cannot be inverted over the image (re-distorted points miss by more than 1e-3 px, as
  /// with coefficients that fold the image) or the canvas would exceed 4x the image's
  /// pixels.
  static RenderResult<DistortionWarp> create(const scene::CameraModel& camera,
                                             const PinholeProjection& ideal);
};

}  // namespace argraph::render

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
//   image_from_canvas  canvas size, two CV_32FC1 (x, y): for each canvas pixel the camera
//                      pixel of its ray (cv::initUndistortRectifyMap), used to move the depth
//                      map (which lives in the camera's geometry) onto the canvas.
// Pixel (0, 0) is the centre of the top-left pixel on both grids.
#include <opencv2/core.hpp>

#include <argraph/render/error.h>
#include <argraph/render/projection.h>
#include <argraph/scene/camera_model.h>

namespace argraph::render {

struct DistortionWarp {
  PinholeProjection canvas;  // K's focal lengths; principal point and size of the canvas
  cv::Mat canvas_from_image;  // CV_32FC2, camera size
  cv::Mat image_from_canvas_x, image_from_canvas_y;  // CV_32FC1, canvas size

  /// Builds the maps for `camera` (whose distortion must be non-zero) drawn with `ideal`
  /// (the K projection of the camera). Fails with kInvalidArgument when the distortion
  /// cannot be inverted over the image (re-distorted points miss by more than 1e-3 px, as
  /// with coefficients that fold the image) or the canvas would exceed 4x the image's
  /// pixels.
  static RenderResult<DistortionWarp> create(const scene::CameraModel& camera,
                                             const PinholeProjection& ideal);
};

}  // namespace argraph::render

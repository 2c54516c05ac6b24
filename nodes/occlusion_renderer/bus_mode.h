#pragma once
// Bus mode of occlusion_renderer.
//   in:  /camera/left/image        foxglove.RawImage (bgr8, rgb8, mono8, bgra8, rgba8): each
//                                  image renders one frame, stamped with its capture stamp
//        /camera/left/calibration  foxglove.CameraCalibration (latched), unless the
//                                  `calibration` parameter names a camera file; images are in
//                                  the calibration's own geometry, its lens distortion applied
//                                  to the virtual layer (parameter `intrinsics`: distorted,
//                                  the default; K for undistorted, P for rectified images)
//        /tf                       foxglove.FrameTransforms: T_parent_child per frame; the
//                                  camera pose (child = camera frame) and object poses
//                                  (child = object id) override the scene's poses; an image
//                                  uses per child the latest transform at or before its
//                                  capture stamp (the transform's timestamp, else the
//                                  message's), the last 64 per child kept
//        /stereo/depth             foxglove.RawImage 32FC1, metres, NaN unknown
//        /stereo/mesh              argraph.DepthMesh, camera frame
//                                  depth and mesh are kept by capture stamp (the last 8): an
//                                  image uses the one of its own stamp, else the latest older
//                                  one at most `max_input_age_ms` older, else none, whatever
//                                  order they arrive in; with `input_wait_ms` > 0 an image
//                                  that comes before them is held (up to that long, wall
//                                  time, at most 4 images) until the depth map / mesh of its
//                                  stamp (or a later one) is in, for each topic once seen
//        /scene/objects            argraph.SceneObjects (latched): VIRTUAL objects are drawn,
//                                  REAL ones are phantoms; box_size or model_uri (relative to
//                                  the `model_dir` parameter), colour and occlusion override
//   out: /render/composite (bgr8), /render/key (bgr8, when publish_key),
//        /render/mask (mono8, 255 = virtual, when publish_mask); frame id of the image.
// An object whose pose cannot be expressed in the camera frame (no /tf path from its parent
// frame) is skipped with an error in /argraph/status; so are models that fail to load
// (once per model), images of the wrong size, and depth maps of the wrong size.
namespace argraph::occlusion_node {

/// Runs the node until shutdown; returns the process exit code.
int run_bus(int argc, char** argv);

}  // namespace argraph::occlusion_node

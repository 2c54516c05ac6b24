#pragma once
// Bus mode of stereo_depth.
//   in:  /camera/left/image, /camera/right/image (foxglove.RawImage, bgr8/rgb8/mono8/...;
//        a pair is two images with capture stamps within stamp_tolerance_ms)
//        /camera/left/calibration, /camera/right/calibration (foxglove.CameraCalibration,
//        latched, with the rig's rectification R and P) unless the `calibration` parameter
//        names a stereo file (argraph.stereo/1 or OpenCV stereo_calib output)
//   out: /stereo/depth (foxglove.RawImage 32FC1, metres along the optical axis, NaN unknown,
//        in the rectified left frame, with the capture stamp of the left input)
//        /stereo/calibration (foxglove.CameraCalibration of the rectified left camera, latched)
//        /stereo/mesh (argraph.DepthMesh) when publish_mesh is true
// Timing: free-running, a node that fell behind matches only the newest complete pair once
// it has taken every waiting image; the older images are dropped unprocessed and counted in
// /argraph/status as the drops of their topic (so latency stays about one matching time
// instead of a queue). In lockstep replay (ARGRAPH_LOCKSTEP=1) every pair is matched, in
// order, and nothing is dropped.
// Bad input (mismatched sizes, missing calibration, undecodable images) is reported in
// /argraph/status and the log, counted, and skipped; an all-unknown depth map is published
// as such (all NaN) with a warning.
namespace argraph::stereo_depth {

/// Runs the node until shutdown; returns the process exit code.
int run_bus(int argc, char** argv);

}  // namespace argraph::stereo_depth

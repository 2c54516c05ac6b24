#pragma once
// Bus mode of placement_solver.
//   in:  /placement/request (argraph.PlacementRequest): drop (or move) one object
//        /stereo/depth (foxglove.RawImage 32FC1, metres, NaN unknown): the latest map is used
//        /stereo/calibration (foxglove.CameraCalibration, latched) unless the `calibration`
//        parameter names a camera file; the rectified P (else K) gives the intrinsics
//        /scene/objects (argraph.SceneObjects, latched): the box size or model of a requested
//        object_id when the request carries neither
//   out: /placement/result (argraph.PlacementResult, stamped with the depth map's stamp)
//        /tf (foxglove.FrameTransforms): T_camera_object of the placed object (parent: the
//        depth map's frame id, child: object_id), so the renderer draws it where it rests
// Collision is depth-based (model-based placement is a library feature, drop_on_models).
// World-frame gravity is refused (INVALID_REQUEST): send it in the camera frame.
// A request that cannot be served (no depth or calibration yet, no model, bad values) gets
// an INVALID_REQUEST result with the reason, and is logged and counted in /argraph/status.
namespace argraph::placement_solver {

/// Runs the node until shutdown; returns the process exit code.
int run_bus(int argc, char** argv);

}  // namespace argraph::placement_solver

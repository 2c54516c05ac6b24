#pragma once
// Offline mode of placement_solver: one placement on a depth map from a file.
//   placement_solver --depth Z.pfm (--calibration FILE | --camera fx,fy,cx,cy,w,h)
//                    (--box SX,SY,SZ | --model FILE) --pose x,y,z,qx,qy,qz,qw
//                    [--gravity screen|x,y,z] [--mode paper|fast] [--points bbox|hull|all]
//                    [--move x,y,z] [--max-steps N] [--unknown-solid] [--off-image-solid]
//                    [--check-support]
//                    [--json]
// Depth: PFM of z in metres (inf or NaN unknown), aligned with the (rectified) camera.
// Pose: start T_camera_object, metres, quaternion x,y,z,w; camera frame x right, y down,
// z forward. Gravity: "screen" (image +y, the default) or a camera-frame vector x,y,z.
// --check-support: at three contacts, tip the object if its centroid overhangs the support.
// --move: instead of dropping, translate by x,y,z (camera frame) and stop at the first contact.
// Output (--json): {"status":..,"pose":[x,y,z,qx,qy,qz,qw],"contacts":[[x,y,z],..],
// "steps":..,"queries":..,"ms":..,"message":..}; without --json a line for people.
// Exit codes: 0 placed (any status: the status says how it ended); 1 bad input (named on
// stderr); 2 bad usage.

namespace argraph::placement_solver {

/// Runs the offline mode; returns the process exit code.
int run_offline(int argc, const char* const* argv);

}  // namespace argraph::placement_solver

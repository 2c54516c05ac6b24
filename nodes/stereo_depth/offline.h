#pragma once
// Offline mode of stereo_depth: one pair from files to PFM / PLY files.
//   stereo_depth --left L --right R (--calibration FILE | --middlebury-calib calib.txt)
//                --disparity-out D.pfm [--depth-out Z.pfm] [--mesh-out M.ply] [--json]
//                [--confidence-out C.pfm] [--num-disparities N] [--downscale 1|2]
//                [--mesh-triangles N] [--matcher sgbm|census]
// (confidence: 0..1 per pixel, 1 = matched, lower = filled; see StereoMatcher)
// Exit codes: 0 written; 1 bad input (named on stderr); 2 bad usage; 3 written, but the
// maps are all unknown (black, textureless or unrelated images; the reason is on stderr
// and in the JSON).
#include <string>
#include <vector>

namespace argraph::stereo_depth {

/// True when the arguments ask for the offline mode (--left is present).
bool wants_offline(int argc, const char* const* argv);

/// Runs the offline mode; returns the process exit code.
int run_offline(int argc, const char* const* argv);

}  // namespace argraph::stereo_depth

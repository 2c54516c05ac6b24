#pragma once
// Offline mode of stereo_depth: one pair from files to PFM / PLY files.
//   stereo_depth --left L --right R (--calibration FILE | --middlebury-calib calib.txt)
//                --disparity-out D.pfm [--depth-out Z.pfm] [--mesh-out M.ply] [--json]
//                [--confidence-out C.pfm] [--num-disparities N] [--downscale 1|2]
//                [--mesh-triangles N] [--matcher sgbm|census]
//                [--interpolation linear|cubic|lanczos]
// (confidence: 0..1 per pixel, 1 = matched, lower = filled; see StereoMatcher)
// --interpolation: the rectification's resampling (RectifierOptions), default linear.
// Self-calibration (issue 10): the rig's pose from the images, its scale from a known
// baseline, a chessboard or ArUco markers seen in the pairs, written as a stereo
// calibration file:
//   stereo_depth --self-calibrate --left L1 --right R1 [--left L2 --right R2 ...]
//                --intrinsics FILE (--baseline M | --chessboard COLSxROWS:SQUARE_M |
//                --marker DICT:ID:SIZE_M [--marker ...] [--marker-refinement R])
//                [--refine-rig-pose] [--dense-iterations N] [--keep-left PX]
//                [--calibration-out FILE] [--json] [--disparity-out D.pfm ...]
// --intrinsics: a stereo calibration file as --calibration reads (argraph.stereo/1, e.g.
// the calibrator's, or OpenCV's M1 D1 M2 D2 R T); only the cameras' K, D and size are used.
// The pose: stereo::self_calibrate over all pairs (ORB + FLANN, five-point RANSAC, Ceres),
// then --dense-iterations rounds (default 0) of its dense refinement (DenseRefineOptions,
// its default blocks; the matcher is --matcher over --num-disparities + 16).
// The scale: --baseline in metres, or --chessboard (inner corners, square side in metres)
// found in both images of each pair (findChessboardCorners + cornerSubPix; pairs without
// it are skipped with a warning, none with it is exit 1) and stereo::estimate_metric_scale;
// or --marker (repeatable: an ArUco dictionary, id and black-square side in metres, e.g.
// DICT_6X6_250:23:0.05) found in both images of each pair by libs/calib's detector
// (--marker-refinement none|subpix|contour|apriltag, default subpix; markers.h says which
// fits which markers), each marker in each pair a target of its own (4 corners in markers.h's
// object-frame order), a marker in one image only is left out of that pair with a warning,
// so is a view that alone does not fit the self-calibrated pose (estimate_metric_scale fails),
// none in both images of any pair is exit 1; without libs/calib in the build --marker is a
// usage error saying so. --refine-rig-pose (with --chessboard or --marker): the target's
// corners also refine the self-calibrated rotation and baseline direction
// (MetricScaleOptions::refine_rig_pose), whose error otherwise goes into the scale.
// --calibration-out: argraph.stereo/1 with the pose's rectification in the cameras' R and P
// (left_reference_rectification, disparity 0 at infinity; the left camera kept as it is when
// that moves no point by more than --keep-left px, default 0.25, else turned onto the
// baseline), read back by --calibration, the bus mode's `calibration` parameter and, through
// the grabber, /camera/<side>/calibration. --json: one line with the matches,
// inliers, rotation, baseline direction, scale and its residual. With --disparity-out (and
// the other outputs above) the first pair then goes through the pipeline as usual, a
// second JSON line. At least one of --calibration-out and --disparity-out is required.
// Exit codes: 0 written; 1 bad input (named on stderr; also a failed self-calibration or a
// chessboard or marker not found); 2 bad usage; 3 written, but the maps are all unknown (black,
// textureless or unrelated images; the reason is on stderr and in the JSON).
#include <string>
#include <vector>

namespace argraph::stereo_depth {

/// True when the arguments ask for the offline mode (--left or --self-calibrate is present).
bool wants_offline(int argc, const char* const* argv);

/// Runs the offline mode; returns the process exit code.
int run_offline(int argc, const char* const* argv);

}  // namespace argraph::stereo_depth

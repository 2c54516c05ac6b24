#pragma once
// The calibrator's commands: each runs one argraph::calib function on files and prints a
// human-readable report (or one JSON object with --json). Return value: process exit code
// (0 ok, 1 the calibration failed or missed its quality threshold, 2 bad input).

#include <string>

namespace argraph::calibrator {

struct IntrinsicsArgs {
  std::string images, board, out, format = "argraph";
  bool json = false, rational = false;
  int min_views = 5;
  double max_rms_px = 1.0;
};
int run_intrinsics(const IntrinsicsArgs& a);

struct StereoArgs {
  std::string left, right, board, out;
  bool json = false;
  double max_rms_px = 1.0, max_vertical_disparity_px = 0.5;
};
int run_stereo(const StereoArgs& a);

struct RegisterArgs {
  std::string calibration, model_points, image_points, solver = "p3p";
  double threshold_px = 2.0;
  bool json = false;
};
int run_register(const RegisterArgs& a);

struct PivotArgs {
  std::string poses;
  bool json = false;
  double max_rms_m = 0.005;
};
int run_pivot(const PivotArgs& a);

struct PointerRegisterArgs {
  std::string model_points, touched_points, method = "arun";
  bool json = false;
};
int run_pointer_register(const PointerRegisterArgs& a);

}  // namespace argraph::calibrator

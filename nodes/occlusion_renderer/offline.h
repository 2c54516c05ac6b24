#pragma once
// Offline mode of the occlusion_renderer node: files in, images out. Adapts files to the
// domain types of argraph::render (the renderer itself lives in libs/render).

#include <optional>
#include <string>
#include <vector>

#include <argraph/core/expected.h>

namespace argraph::occlusion_node {

struct OfflineOptions {
  std::string image_path;                // camera image (PNG/JPEG) in the calibration's geometry
  std::string depth_path;                // PFM depth, metres along z (inf/NaN/<=0 unknown)
  std::string disparity_path;            // PFM disparity, pixels (inf/NaN/<=0 unknown)
  std::string middlebury_calib_path;     // calib.txt: camera, baseline and doffs for disparity
  std::string calibration_path;          // camera file (argraph, ROS, OpenCV) or calib.txt
  double baseline_m = 0;                 // baseline for --disparity without a calib.txt
  double doffs_px = 0;                   // disparity offset for --disparity without calib.txt
  std::vector<std::string> objects;      // MODEL:POSE[:R,G,B]
  std::vector<std::string> phantoms;     // MODEL:POSE
  std::string mesh_path;                 // depth mesh (OBJ/PLY, camera frame) for --mode mesh
  std::string mode = "zbuffer";
  double near_m = 0.05;
  double far_m = 100.0;
  std::string out_path;                  // composite
  std::string key_out_path;              // optional
  std::string mask_out_path;             // optional
};

enum class OfflineError { kUsage, kInput, kRender, kOutput };

/// Loads everything, renders one frame and writes the outputs; the EGL choice goes to stderr.
Result<void, OfflineError> run_offline(const OfflineOptions& options);

/// True when the command line asks for the offline mode (it has --image).
bool wants_offline(int argc, const char* const* argv);
/// Parses the offline flags (CLI11), runs, prints errors; returns the exit code (0 ok,
/// 1 input/render/output error, 2 usage error).
int run_offline_cli(int argc, char** argv);

}  // namespace argraph::occlusion_node

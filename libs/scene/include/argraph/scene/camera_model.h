#pragma once
// Camera models and their files, shared by every algorithm library.
//
// A CameraModel is a pinhole camera with lens distortion in OpenCV/ROS conventions: pixel
// (0, 0) is the centre of the top-left pixel, x right, y down; the optical frame has x right,
// y down, z forward, metres. K, R, P are row-major (as in ROS camera_info and
// foxglove.CameraCalibration).
//
// Files: read_camera_model() reads our YAML (format: argraph.camera/1), ROS camera_info YAML
// and OpenCV FileStorage (YAML or XML with camera_matrix / distortion_coefficients, as
// calibrateCamera samples and the opencv-doc files write them); write_camera_model() writes
// ours or the two others. Thread-safe (no shared state). Errors name the file and the field.

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <argraph/core/expected.h>

namespace argraph::scene {

enum class CalibError {
  kIo,        // cannot open / read / write the file
  kParse,     // not YAML/XML, or a field has the wrong type or length
  kMissing,   // a required field is absent
  kInvalid,   // values make no sense (fx <= 0, zero size, NaN)
};

struct CameraModel {
  std::string name;                    // e.g. "left"
  std::string frame_id;                // optical frame name, e.g. "camera_left"
  int width_px = 0;
  int height_px = 0;
  std::string distortion_model = "plumb_bob";  // or "rational_polynomial"
  std::array<double, 9> K{};           // fx 0 cx / 0 fy cy / 0 0 1
  std::vector<double> D;               // k1 k2 p1 p2 k3 [k4 k5 k6]
  std::array<double, 9> R{1, 0, 0, 0, 1, 0, 0, 0, 1};  // rectification rotation
  std::array<double, 12> P{};          // rectified projection; zero = same as K, no Tx
  double rms_px = -1;                  // calibration reprojection RMS, -1 when unknown

  double fx() const { return K[0]; }
  double fy() const { return K[4]; }
  double cx() const { return K[2]; }
  double cy() const { return K[5]; }
  /// A distortion-free camera with these intrinsics (P = [K | 0]).
  static CameraModel pinhole(int width_px, int height_px, double fx, double fy, double cx,
                             double cy);
  /// True when every distortion coefficient is zero (or there are none).
  bool undistorted() const;
  /// Checks sizes and values; on failure writes the reason to *error.
  bool IsValid(std::string* error) const;
};

/// A calibrated stereo pair: T_right_left maps points of the left optical frame into the
/// right one (p_right = R * p_left + t), metres. After rectification both cameras share
/// the left rectified frame; baseline_m() = |t|.
struct StereoModel {
  CameraModel left;
  CameraModel right;
  std::array<double, 9> R_right_left{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major
  std::array<double, 3> t_right_left_m{0, 0, 0};
  double rms_px = -1;
  double baseline_m() const;
};

enum class CameraFileFormat { kArgraph, kRosCameraInfo, kOpenCv };

/// Reads a camera model from any of the three formats (detected from the content).
Result<CameraModel, CalibError> read_camera_model(const std::string& path);
Result<void, CalibError> write_camera_model(const std::string& path, const CameraModel& model,
                                            CameraFileFormat format = CameraFileFormat::kArgraph);

/// Stereo files: ours (format: argraph.stereo/1, with left:, right:, R_right_left,
/// t_right_left_m) or OpenCV's stereo_calib output (M1 D1 M2 D2 R T; image size given).
Result<StereoModel, CalibError> read_stereo_model(const std::string& path);
Result<void, CalibError> write_stereo_model(const std::string& path, const StereoModel& model);

/// Middlebury calib.txt (cam0=[f 0 cx; 0 f cy; 0 0 1], cam1, doffs, baseline in mm, width,
/// height, ndisp, ...): tolerant of extra spaces and unknown keys.
struct MiddleburyCalib {
  CameraModel cam0;         // left, rectified
  CameraModel cam1;         // right, rectified
  double doffs_px = 0;      // x-difference of principal points, cx1 - cx0
  double baseline_m = 0;    // converted from the file's millimetres
  int ndisp = 0;
};
Result<MiddleburyCalib, CalibError> read_middlebury_calib(const std::string& path);

}  // namespace argraph::scene

#pragma once
// Automatic registration from black-square markers (Breen et al. 1996, section 3): ArUco
// markers, grid boards and ChArUco boards placed at known poses in the world (a scene file)
// give T_camera_world for each image.
//
// Object frames (OpenCV's): a single marker has its centre at the origin, x right, y up,
// z out of the marker; corners clockwise from top-left (-s/2, s/2), (s/2, s/2), (s/2, -s/2),
// (-s/2, -s/2). Grid and ChArUco boards use cv::aruco 4.6's board frames: origin at the
// top-left corner of the first marker (grid) or of the board (ChArUco), x right, y down,
// z into the board (a camera in front of it looks along +z). A chessboard target uses the
// calibration board frame (board.h): origin at the first inner corner, x along its `cols`
// inner corners, y along its `rows`, z into the board; corner id = row * cols + col; the
// square between corners 0, 1, cols, cols + 1 is black (OpenCV's pattern.png with its
// top-left square black). cols + rows must be odd (e.g. 9x6): a board with cols + rows even
// looks the same after a half turn, so its corners could not be numbered consistently.
//
// Scene file (YAML):
//   dictionary: DICT_6X6_250
//   objects:
//     - {name: m23, type: marker, id: 23, size_m: 0.05, T_world_object: "x,y,z,qx,qy,qz,qw"}
//     - {name: grid, type: grid_board, markers_x: 5, markers_y: 7, marker_m: 0.04,
//        separation_m: 0.01, first_id: 0, T_world_object: "0,0,0,0,0,0,1"}
//     - {name: ch, type: charuco, squares_x: 5, squares_y: 7, square_m: 0.04, marker_m: 0.02,
//        T_world_object: "0,0,0,0,0,0,1"}
//     - {name: cb, type: chessboard, cols: 9, rows: 6, square_m: 0.025,
//        T_world_object: "0,0,0,0,0,0,1"}
//     - {name: pointer, type: marker, id: 7, size_m: 0.03, moving: true, tip_m: [0, -0.1, 0]}
// Optional top-level `corner_refinement: none|subpix|contour|apriltag` picks the ArUco corner
// refinement for this scene. T_world_object defaults to identity. Marker ids must be unique across the scene. Objects
// with `moving: true` are tracked, not used for the camera pose; `tip_m` is a pointer's tip.
// Chessboards are static only (they carry no id, so at most one per size and none moving).
//
// Thread-safety: MarkerTracker is not thread-safe (it keeps the previous pose); one per
// camera thread. It owns its dictionary and boards.

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <argraph/calib/errors.h>
#include <argraph/calib/registration.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::calib {

enum class MarkerObjectKind { kMarker, kGridBoard, kCharuco, kChessboard };

struct MarkerObject {
  std::string name;
  MarkerObjectKind kind = MarkerObjectKind::kMarker;
  int id = 0;               // kMarker: the marker id
  double size_m = 0;        // kMarker: side length
  int markers_x = 0, markers_y = 0;  // kGridBoard
  double marker_m = 0;      // kGridBoard, kCharuco: marker side
  double separation_m = 0;  // kGridBoard
  int first_id = 0;         // kGridBoard
  int squares_x = 0, squares_y = 0;  // kCharuco
  double square_m = 0;               // kCharuco, kChessboard: square side
  int cols = 0, rows = 0;            // kChessboard: inner corners along x and along y
  /// Where the object is in the world (static objects), or its initial guess (moving).
  scene::Pose T_world_object = scene::Pose::Identity();
  /// A moving object (the pointer, a tracked real object): left out of the camera pose and
  /// tracked on its own in each image (marker corners only, also for ChArUco boards).
  bool moving = false;
  /// Pointer tip in the object frame (from calibrate_pivot), metres; moving objects only.
  std::optional<Eigen::Vector3d> p_object_tip_m;
};

struct MarkerScene {
  std::string dictionary = "DICT_6X6_250";
  std::vector<MarkerObject> objects;
  /// The scene's choice of ArUco corner refinement (`corner_refinement:` in the file: none,
  /// subpix, contour or apriltag), overriding MarkerTrackerOptions::corner_refinement; empty:
  /// the options decide. Small or oblique markers fit apriltag best (see there).
  std::string corner_refinement;
  /// Checks sizes, dictionary name and id uniqueness.
  bool IsValid(std::string* error) const;
};

/// Parses a scene file's text / reads the file. kParse (naming the field), kIo.
CalibResult<MarkerScene> parse_marker_scene(const std::string& yaml_text);
CalibResult<MarkerScene> load_marker_scene(const std::string& path);

/// One detected marker: corners in pixels, clockwise from the marker's top-left.
struct MarkerDetection {
  int id = 0;
  std::array<Eigen::Vector2d, 4> corners_px;
};

struct MarkerTrackerOptions {
  /// Solver for the pose from all marker/ChArUco corners. Detected markers rarely have
  /// wrong ids, but RANSAC keeps a misdetection from spoiling the pose.
  RegistrationOptions registration;
  /// Corner refinement of the ArUco detector (a scene file's `corner_refinement:` overrides
  /// it). kSubpix (cornerSubPix) is accurate on markers of some size but falls back to the
  /// integer contour corner on small ones; kAprilTag (edge fits of the quad) is the most
  /// accurate on the synthetic room's small oblique markers: corners 0.62 px from the truth
  /// (a common ~0.4 px shift, harmless to the pose) against 0.83 px for kContour and 1.38 px
  /// for kSubpix, camera within 0.11 % and 0.14 deg against 1.3-5 % and 1.7 deg
  /// (tests/unit/camera, Synthetic.*); on other scenes it can misfit corners badly, so it is
  /// chosen per scene, not by default.
  enum class CornerRefinement { kNone, kSubpix, kContour, kAprilTag };
  CornerRefinement corner_refinement = CornerRefinement::kSubpix;
  /// Adaptive-threshold windows the detector tries (min, max, step; pixels, odd sizes):
  /// OpenCV's defaults 3..23 step 10 run three thresholding passes, robust to marker size and
  /// lighting; one window (e.g. 13..13) is about 3x faster when markers are 30..150 px.
  int threshold_window_min_px = 3;
  int threshold_window_max_px = 23;
  int threshold_window_step_px = 10;
  /// Use ChArUco chessboard corners (more accurate) instead of marker corners for ChArUco
  /// boards when at least this many are interpolated; 0 disables.
  int min_charuco_corners = 4;
  /// Chessboards: sub-pixel refinement half window (cornerSubPix), pixels; clamped per image
  /// to just under half the smallest corner spacing seen, so neighbouring corners never
  /// fall in one window. 0 disables refinement.
  int chessboard_subpix_half_window_px = 11;
  /// Chessboards: try findChessboardCorners' fast check first (cheap rejection of images
  /// without the board) when the board was not found in the previous image.
  bool chessboard_fast_check = true;
  /// Start from the previous frame's pose (refine only, no RANSAC) when it is available and
  /// its refined RMS stays below this, pixels; <= 0 disables.
  double prior_max_rms_px = 1.5;
  bool IsValid(std::string* error) const;
};

/// A chessboard target seen in an image: its inner corners by id (row * cols + col), in the
/// scene's numbering (the detector's order turned so that the black square is at corner 0).
struct ChessboardDetection {
  std::string name;
  std::vector<Eigen::Vector2d> corners_px;
};

/// A moving object seen in an image.
struct TrackedObject {
  std::string name;
  scene::Pose T_camera_object = scene::Pose::Identity();
  scene::Pose T_world_object = scene::Pose::Identity();  // T_camera_world^-1 * T_camera_object
  int num_points = 0;
  double rms_px = -1;
  std::optional<Eigen::Vector3d> p_world_tip_m;  // pointers: the tip in the world
};

struct CameraPoseEstimate {
  scene::Pose T_camera_world = scene::Pose::Identity();
  std::vector<MarkerDetection> markers;  // every detected marker, known to the scene or not
  std::vector<ChessboardDetection> chessboards;  // chessboard targets found (all corners)
  int num_points = 0;                    // correspondences used
  double rms_px = -1;
  /// Quality in [0, 1]: inlier fraction x exp(-rms_px / 2) (1 = every corner fits exactly).
  double quality = 0;
  bool from_prior = false;               // refined from the previous pose (no RANSAC)
  Registration registration;
  /// Moving objects seen in this image (with >= 4 corners and a valid registration).
  std::vector<TrackedObject> objects;
};

class MarkerTracker {
 public:
  /// Builds a tracker for a scene and a calibrated camera. kInvalidInput on bad input.
  static CalibResult<MarkerTracker> create(const MarkerScene& scene,
                                           const scene::CameraModel& camera,
                                           const MarkerTrackerOptions& options = {});
  ~MarkerTracker();
  MarkerTracker(MarkerTracker&&) noexcept;
  MarkerTracker& operator=(MarkerTracker&&) noexcept;

  /// Detects markers only (8-bit gray or BGR image).
  CalibResult<std::vector<MarkerDetection>> detect(const cv::Mat& image);
  /// Detects markers and chessboards and estimates T_camera_world from all their corners.
  /// kBoardNotFound when no scene marker or chessboard is seen (the previous pose is then
  /// forgotten); registration errors otherwise.
  CalibResult<CameraPoseEstimate> estimate(const cv::Mat& image);
  /// Forgets the previous pose (next estimate uses RANSAC).
  void reset();

 private:
  struct Impl;
  explicit MarkerTracker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::calib

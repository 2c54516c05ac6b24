#pragma once
// Calibration boards (chessboards and ChArUco boards) and their detection in images.
//
// Board frame: x along the board's columns, y along its rows, z = 0 on the board, metres.
// For a chessboard, corner id = row * cols + col over the inner corners, (0,0,0) at the first
// inner corner (OpenCV's findChessboardCorners order). For a ChArUco board, corner ids and
// positions are OpenCV's (CharucoBoard::chessboardCorners).
//
// Thread-safety: free functions without shared state; safe to call concurrently.

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <argraph/calib/errors.h>

namespace argraph::calib {

enum class BoardKind { kChessboard, kCharuco };

struct BoardSpec {
  BoardKind kind = BoardKind::kChessboard;
  /// Chessboard: inner corners per row. ChArUco: squares along x.
  int cols = 9;
  /// Chessboard: inner corners per column. ChArUco: squares along y.
  int rows = 6;
  /// Side of one chessboard square, metres (sets the scale of every translation).
  double square_m = 0.025;
  /// ChArUco only: side of the ArUco marker inside a white square, metres (< square_m).
  double marker_m = 0.0;
  /// ChArUco only: OpenCV predefined dictionary name.
  std::string dictionary = "DICT_6X6_250";

  /// Number of corners a full detection yields.
  int corner_count() const;
  /// All corners in the board frame, index = corner id (metres, z = 0).
  std::vector<Eigen::Vector3d> corners_board_m() const;
  bool IsValid(std::string* error) const;
};

/// Parses "chessboard:COLSxROWS:SQUARE_M" or "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]"
/// (e.g. "chessboard:9x6:0.025", "charuco:5x7:0.04:0.02:DICT_6X6_250"). kParse on bad text.
CalibResult<BoardSpec> parse_board(std::string_view text);

/// One image's detected board corners: pixels_px[i] is the image of points_board_m[i], whose
/// corner id is ids[i]. Pixel (0,0) is the centre of the top-left pixel.
struct BoardObservation {
  std::string source;  // file name or a label, used in reports and errors
  cv::Size image_size;
  std::vector<int> ids;
  std::vector<Eigen::Vector2d> pixels_px;
  std::vector<Eigen::Vector3d> points_board_m;
};

struct BoardDetectionOptions {
  /// Half window of the sub-pixel corner refinement (cornerSubPix), pixels; 0 disables it.
  /// 11 (a 23x23 window) with epsilon 0.001 is OpenCV's calibration tutorial setting, which
  /// gives the reference figures on the opencv-doc images.
  int subpix_half_window_px = 11;
  /// cornerSubPix stops when a corner moves less than this, pixels (or after 30 iterations).
  double subpix_epsilon_px = 0.001;
  /// ChArUco: fewest interpolated corners for a usable view (calibrateCamera needs >= 4
  /// non-collinear points; 6 keeps a margin).
  int min_charuco_corners = 6;
  /// Chessboard: run findChessboardCorners with CALIB_CB_FAST_CHECK first, which rejects
  /// board-less images quickly.
  bool fast_check = false;
  bool IsValid(std::string* error) const;
};

/// Detects the board in an 8-bit gray or BGR image. kInvalidInput for an empty image,
/// kBoardNotFound when the board (or too few ChArUco corners) is not found.
CalibResult<BoardObservation> detect_board(const cv::Mat& image, const BoardSpec& board,
                                           const BoardDetectionOptions& options = {},
                                           const std::string& source = "image");

/// Reads each file (cv::imread, gray) and detects the board. Files that cannot be read or
/// that show no board are listed in *failures as "path: reason" (if non-null) and skipped.
std::vector<BoardObservation> detect_board_in_files(const std::vector<std::string>& paths,
                                                    const BoardSpec& board,
                                                    const BoardDetectionOptions& options,
                                                    std::vector<std::string>* failures);

/// Expands a shell glob ("data/left*.jpg") into sorted paths; empty when nothing matches.
std::vector<std::string> expand_glob(const std::string& pattern);

}  // namespace argraph::calib

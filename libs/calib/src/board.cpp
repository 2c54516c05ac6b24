#include <argraph/calib/board.h>

#include <glob.h>

#include <algorithm>
#include <charconv>
#include <cmath>

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cv_util.h"

namespace argraph::calib {

namespace detail {

bool dictionary_by_name(const std::string& name, int* id) {
  static const std::pair<const char*, int> kNames[] = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},       {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},     {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},       {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},     {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},       {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},     {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},       {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},     {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
      {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
      {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
      {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
      {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
  };
  for (const auto& [n, v] : kNames) {
    if (name == n) {
      *id = v;
      return true;
    }
  }
  return false;
}

}  // namespace detail

namespace {

bool parse_int(std::string_view s, int* out) {
  auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool parse_double(std::string_view s, double* out) {
  try {
    size_t used = 0;
    std::string str(s);
    *out = std::stod(str, &used);
    return used == str.size() && std::isfinite(*out);
  } catch (...) {
    return false;
  }
}

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> parts;
  size_t start = 0;
  while (true) {
    size_t pos = s.find(sep, start);
    parts.push_back(s.substr(start, pos == std::string_view::npos ? pos : pos - start));
    if (pos == std::string_view::npos) break;
    start = pos + 1;
  }
  return parts;
}

cv::Ptr<cv::aruco::CharucoBoard> make_charuco(const BoardSpec& b) {
  int dict_id = 0;
  detail::dictionary_by_name(b.dictionary, &dict_id);
  return cv::aruco::CharucoBoard::create(b.cols, b.rows, static_cast<float>(b.square_m),
                                         static_cast<float>(b.marker_m),
                                         cv::aruco::getPredefinedDictionary(dict_id));
}

}  // namespace

int BoardSpec::corner_count() const {
  return kind == BoardKind::kChessboard ? cols * rows : (cols - 1) * (rows - 1);
}

std::vector<Eigen::Vector3d> BoardSpec::corners_board_m() const {
  std::vector<Eigen::Vector3d> pts;
  if (kind == BoardKind::kChessboard) {
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) pts.emplace_back(c * square_m, r * square_m, 0.0);
  } else {
    auto board = make_charuco(*this);
    for (const auto& p : board->chessboardCorners) pts.emplace_back(p.x, p.y, p.z);
  }
  return pts;
}

bool BoardSpec::IsValid(std::string* error) const {
  auto bad = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (kind == BoardKind::kChessboard && (cols < 2 || rows < 2))
    return bad("chessboard needs at least 2x2 inner corners");
  if (kind == BoardKind::kCharuco && (cols < 2 || rows < 2))
    return bad("ChArUco board needs at least 2x2 squares");
  if (!(square_m > 0) || !std::isfinite(square_m)) return bad("square_m must be > 0");
  if (kind == BoardKind::kCharuco) {
    if (!(marker_m > 0) || !(marker_m < square_m))
      return bad("ChArUco marker_m must be in (0, square_m)");
    int id = 0;
    if (!detail::dictionary_by_name(dictionary, &id))
      return bad("unknown ArUco dictionary '" + dictionary + "'");
  }
  return true;
}

CalibResult<BoardSpec> parse_board(std::string_view text) {
  const auto parts = split(text, ':');
  auto bad = [&](const std::string& why) {
    return fail(Error::kParse, "board '" + std::string(text) + "': " + why +
                                   " (expected chessboard:COLSxROWS:SQUARE_M or "
                                   "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT])");
  };
  if (parts.size() < 3) return bad("too few fields");
  BoardSpec b;
  if (parts[0] == "chessboard") {
    b.kind = BoardKind::kChessboard;
    if (parts.size() != 3) return bad("a chessboard has 3 fields");
  } else if (parts[0] == "charuco") {
    b.kind = BoardKind::kCharuco;
    if (parts.size() != 4 && parts.size() != 5) return bad("a ChArUco board has 4 or 5 fields");
  } else {
    return bad("unknown board kind '" + std::string(parts[0]) + "'");
  }
  const auto dims = split(parts[1], 'x');
  if (dims.size() != 2 || !parse_int(dims[0], &b.cols) || !parse_int(dims[1], &b.rows))
    return bad("size '" + std::string(parts[1]) + "' is not COLSxROWS");
  if (!parse_double(parts[2], &b.square_m)) return bad("square size is not a number");
  if (b.kind == BoardKind::kCharuco) {
    if (!parse_double(parts[3], &b.marker_m)) return bad("marker size is not a number");
    if (parts.size() == 5) b.dictionary = std::string(parts[4]);
  }
  std::string why;
  if (!b.IsValid(&why)) return bad(why);
  return b;
}

bool BoardDetectionOptions::IsValid(std::string* error) const {
  if (subpix_half_window_px < 0) {
    if (error) *error = "subpix_half_window_px must be >= 0";
    return false;
  }
  if (min_charuco_corners < 4) {
    if (error) *error = "min_charuco_corners must be >= 4";
    return false;
  }
  return true;
}

CalibResult<BoardObservation> detect_board(const cv::Mat& image, const BoardSpec& board,
                                           const BoardDetectionOptions& options,
                                           const std::string& source) {
  std::string why;
  if (!board.IsValid(&why)) return fail(Error::kInvalidInput, "board: " + why);
  if (!options.IsValid(&why)) return fail(Error::kInvalidInput, "detection options: " + why);
  if (image.empty()) return fail(Error::kInvalidInput, source + ": empty image");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    return fail(Error::kInvalidInput, source + ": expected an 8-bit gray or BGR image");
  try {
    cv::Mat gray;
    if (image.channels() == 3)
      cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    else
      gray = image;
    BoardObservation obs;
    obs.source = source;
    obs.image_size = gray.size();
    const auto corners = board.corners_board_m();
    if (board.kind == BoardKind::kChessboard) {
      std::vector<cv::Point2f> pts;
      int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
      if (options.fast_check) flags |= cv::CALIB_CB_FAST_CHECK;
      if (!cv::findChessboardCorners(gray, cv::Size(board.cols, board.rows), pts, flags))
        return fail(Error::kBoardNotFound,
                    source + ": no " + std::to_string(board.cols) + "x" +
                        std::to_string(board.rows) + " chessboard found");
      const int w = options.subpix_half_window_px;
      if (w > 0)
        cv::cornerSubPix(gray, pts, cv::Size(w, w), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, options.subpix_epsilon_px));
      for (size_t i = 0; i < pts.size(); ++i) {
        obs.ids.push_back(static_cast<int>(i));
        obs.pixels_px.emplace_back(pts[i].x, pts[i].y);
        obs.points_board_m.push_back(corners[i]);
      }
    } else {
      auto cb = make_charuco(board);
      std::vector<std::vector<cv::Point2f>> marker_corners;
      std::vector<int> marker_ids;
      auto params = cv::aruco::DetectorParameters::create();
      cv::aruco::detectMarkers(gray, cb->dictionary, marker_corners, marker_ids, params);
      if (marker_ids.empty())
        return fail(Error::kBoardNotFound, source + ": no ArUco marker of the ChArUco board found");
      std::vector<cv::Point2f> ch_corners;
      std::vector<int> ch_ids;
      cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, cb, ch_corners, ch_ids);
      if (static_cast<int>(ch_ids.size()) < options.min_charuco_corners)
        return fail(Error::kBoardNotFound, source + ": only " + std::to_string(ch_ids.size()) +
                                               " ChArUco corners found, need " +
                                               std::to_string(options.min_charuco_corners));
      for (size_t i = 0; i < ch_ids.size(); ++i) {
        obs.ids.push_back(ch_ids[i]);
        obs.pixels_px.emplace_back(ch_corners[i].x, ch_corners[i].y);
        obs.points_board_m.push_back(corners[static_cast<size_t>(ch_ids[i])]);
      }
    }
    return obs;
  } catch (const cv::Exception& e) {
    return fail(Error::kSolverFailed, source + ": OpenCV: " + e.what());
  }
}

std::vector<BoardObservation> detect_board_in_files(const std::vector<std::string>& paths,
                                                    const BoardSpec& board,
                                                    const BoardDetectionOptions& options,
                                                    std::vector<std::string>* failures) {
  std::vector<BoardObservation> out;
  for (const auto& path : paths) {
    cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (img.empty()) {
      if (failures) failures->push_back(path + ": cannot read image");
      continue;
    }
    auto obs = detect_board(img, board, options, path);
    if (!obs) {
      if (failures) failures->push_back(obs.error().message);
      continue;
    }
    out.push_back(std::move(obs.value()));
  }
  return out;
}

std::vector<std::string> expand_glob(const std::string& pattern) {
  std::vector<std::string> out;
  glob_t g{};
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0) {
    for (size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  globfree(&g);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace argraph::calib

#include <argraph/calib/markers.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>
#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "cv_util.h"

namespace argraph::calib {

namespace {
// A scene's corner_refinement name (empty or unknown: nullopt).
std::optional<MarkerTrackerOptions::CornerRefinement> refinement_by_name(const std::string& name) {
  using R = MarkerTrackerOptions::CornerRefinement;
  static const std::pair<const char*, R> kNames[] = {{"none", R::kNone},
                                                     {"subpix", R::kSubpix},
                                                     {"contour", R::kContour},
                                                     {"apriltag", R::kAprilTag}};
  for (const auto& [n, r] : kNames) {
    if (name == n) return r;
  }
  return std::nullopt;
}
}  // namespace

bool MarkerScene::IsValid(std::string* error) const {
  auto bad = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  int dict = 0;
  if (!detail::dictionary_by_name(dictionary, &dict))
    return bad("unknown dictionary '" + dictionary + "'");
  const int dict_size = cv::aruco::getPredefinedDictionary(dict)->bytesList.rows;
  if (objects.empty()) return bad("the scene has no marker objects");
  if (!corner_refinement.empty() && !refinement_by_name(corner_refinement))
    return bad("corner_refinement '" + corner_refinement +
               "': expected none, subpix, contour or apriltag");
  std::set<int> ids;
  auto claim = [&](int id, const std::string& name) -> bool {
    if (id < 0 || id >= dict_size)
      return bad(name + ": marker id " + std::to_string(id) + " is outside " + dictionary);
    if (!ids.insert(id).second)
      return bad(name + ": marker id " + std::to_string(id) + " is used twice");
    return true;
  };
  for (const auto& o : objects) {
    const std::string name = "object '" + o.name + "'";
    if (!o.T_world_object.matrix().allFinite()) return bad(name + ": pose is not finite");
    if (o.p_object_tip_m && !o.moving) return bad(name + ": tip_m needs moving: true");
    switch (o.kind) {
      case MarkerObjectKind::kChessboard:
        if (o.cols < 2 || o.rows < 2)
          return bad(name + ": a chessboard needs cols, rows >= 2 inner corners");
        if ((o.cols + o.rows) % 2 == 0)
          return bad(name + ": a " + std::to_string(o.cols) + "x" + std::to_string(o.rows) +
                     " chessboard looks the same after a half turn (cols + rows even), so its pose "
                     "is ambiguous; "
                     "use one with cols + rows odd, e.g. 9x6");
        if (!(o.square_m > 0)) return bad(name + ": square_m must be > 0");
        if (o.moving) return bad(name + ": chessboards can only be static (moving: false)");
        break;
      case MarkerObjectKind::kMarker:
        if (!(o.size_m > 0)) return bad(name + ": size_m must be > 0");
        if (!claim(o.id, name)) return false;
        break;
      case MarkerObjectKind::kGridBoard:
        if (o.markers_x < 1 || o.markers_y < 1)
          return bad(name + ": markers_x, markers_y must be >= 1");
        if (!(o.marker_m > 0) || !(o.separation_m >= 0))
          return bad(name + ": marker_m > 0, separation_m >= 0");
        for (int i = 0; i < o.markers_x * o.markers_y; ++i)
          if (!claim(o.first_id + i, name)) return false;
        break;
      case MarkerObjectKind::kCharuco:
        if (o.squares_x < 2 || o.squares_y < 2)
          return bad(name + ": squares_x, squares_y must be >= 2");
        if (!(o.square_m > 0) || !(o.marker_m > 0) || !(o.marker_m < o.square_m))
          return bad(name + ": need 0 < marker_m < square_m");
        for (int i = 0; i < (o.squares_x * o.squares_y) / 2; ++i)
          if (!claim(i, name)) return false;
        break;
    }
  }
  return true;
}

CalibResult<MarkerScene> parse_marker_scene(const std::string& text) {
  MarkerScene scene;
  try {
    const YAML::Node root = YAML::Load(text);
    if (!root.IsMap())
      return fail(Error::kParse, "marker scene: expected a YAML map with 'objects'");
    if (root["dictionary"]) scene.dictionary = root["dictionary"].as<std::string>();
    if (root["corner_refinement"])
      scene.corner_refinement = root["corner_refinement"].as<std::string>();
    const YAML::Node objs = root["objects"];
    if (!objs || !objs.IsSequence())
      return fail(Error::kParse, "marker scene: 'objects' must be a list");
    for (size_t i = 0; i < objs.size(); ++i) {
      const YAML::Node n = objs[i];
      MarkerObject o;
      o.name = n["name"] ? n["name"].as<std::string>() : "object" + std::to_string(i);
      const std::string where = "marker scene object " + std::to_string(i) + " ('" + o.name + "')";
      if (!n["type"])
        return fail(Error::kParse,
                    where + ": missing 'type' (marker, grid_board, charuco, chessboard)");
      const std::string type = n["type"].as<std::string>();
      auto need = [&](const char* key) -> CalibResult<YAML::Node> {
        if (!n[key]) return fail(Error::kParse, where + ": missing '" + key + "'");
        return n[key];
      };
#define ARGRAPH_FIELD(dst, key, T)                          \
  {                                                         \
    auto v = need(key);                                     \
    if (!v) return fail(v.error().code, v.error().message); \
    dst = v->as<T>();                                       \
  }
      if (type == "marker") {
        o.kind = MarkerObjectKind::kMarker;
        ARGRAPH_FIELD(o.id, "id", int);
        ARGRAPH_FIELD(o.size_m, "size_m", double);
      } else if (type == "grid_board") {
        o.kind = MarkerObjectKind::kGridBoard;
        ARGRAPH_FIELD(o.markers_x, "markers_x", int);
        ARGRAPH_FIELD(o.markers_y, "markers_y", int);
        ARGRAPH_FIELD(o.marker_m, "marker_m", double);
        ARGRAPH_FIELD(o.separation_m, "separation_m", double);
        o.first_id = n["first_id"] ? n["first_id"].as<int>() : 0;
      } else if (type == "charuco") {
        o.kind = MarkerObjectKind::kCharuco;
        ARGRAPH_FIELD(o.squares_x, "squares_x", int);
        ARGRAPH_FIELD(o.squares_y, "squares_y", int);
        ARGRAPH_FIELD(o.square_m, "square_m", double);
        ARGRAPH_FIELD(o.marker_m, "marker_m", double);
      } else if (type == "chessboard") {
        o.kind = MarkerObjectKind::kChessboard;
        ARGRAPH_FIELD(o.cols, "cols", int);
        ARGRAPH_FIELD(o.rows, "rows", int);
        ARGRAPH_FIELD(o.square_m, "square_m", double);
      } else {
        return fail(Error::kParse, where + ": unknown type '" + type +
                                       "' (marker, grid_board, charuco, chessboard)");
      }
#undef ARGRAPH_FIELD
      if (n["moving"]) o.moving = n["moving"].as<bool>();
      if (n["tip_m"]) {
        const auto v = n["tip_m"].as<std::vector<double>>();
        if (v.size() != 3) return fail(Error::kParse, where + ": tip_m must be [x, y, z]");
        o.p_object_tip_m = Eigen::Vector3d(v[0], v[1], v[2]);
      }
      if (n["T_world_object"]) {
        auto p = scene::parse_pose(n["T_world_object"].as<std::string>());
        if (!p) return fail(Error::kParse, where + ": T_world_object: " + p.error().message);
        o.T_world_object = *p;
      }
      scene.objects.push_back(o);
    }
  } catch (const YAML::Exception& e) {
    return fail(Error::kParse, std::string("marker scene: ") + e.what());
  }
  std::string why;
  if (!scene.IsValid(&why)) return fail(Error::kParse, "marker scene: " + why);
  return scene;
}

CalibResult<MarkerScene> load_marker_scene(const std::string& path) {
  std::ifstream in(path);
  if (!in) return fail(Error::kIo, "cannot read marker scene " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  auto s = parse_marker_scene(ss.str());
  if (!s) return fail(s.error().code, path + ": " + s.error().message);
  return s;
}

bool MarkerTrackerOptions::IsValid(std::string* error) const {
  if (!registration.IsValid(error)) return false;
  if (threshold_window_min_px < 3 || threshold_window_max_px < threshold_window_min_px ||
      threshold_window_step_px < 1) {
    if (error) *error = "threshold windows: need 3 <= min <= max and step >= 1";
    return false;
  }
  if (chessboard_subpix_half_window_px < 0) {
    if (error) *error = "chessboard_subpix_half_window_px must be >= 0";
    return false;
  }
  if (min_charuco_corners != 0 && min_charuco_corners < 4) {
    if (error) *error = "min_charuco_corners must be 0 or >= 4";
    return false;
  }
  return true;
}

struct MarkerTracker::Impl {
  MarkerScene scene;
  scene::CameraModel camera;
  MarkerTrackerOptions options;
  cv::Ptr<cv::aruco::Dictionary> dictionary;
  cv::Ptr<cv::aruco::DetectorParameters> params;
  cv::Mat K, D;
  // World corners of every known marker, by id.
  std::map<int, std::array<Eigen::Vector3d, 4>> marker_world;
  struct Charuco {
    cv::Ptr<cv::aruco::CharucoBoard> board;
    std::vector<Eigen::Vector3d> corners_world;  // by ChArUco corner id
    std::set<int> marker_ids;
  };
  std::vector<Charuco> charucos;
  struct Chessboard {
    std::string name;
    int cols = 0, rows = 0;
    std::vector<Eigen::Vector3d> corners_world;  // by corner id (row * cols + col)
    bool seen_last = false;                      // found in the previous image
  };
  std::vector<Chessboard> chessboards;
  std::optional<scene::Pose> prior;
  // Moving objects: marker corners in the object frame, by id -> (object index, corners).
  std::map<int, std::pair<size_t, std::array<Eigen::Vector3d, 4>>> moving_markers;
};

MarkerTracker::MarkerTracker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MarkerTracker::~MarkerTracker() = default;
MarkerTracker::MarkerTracker(MarkerTracker&&) noexcept = default;
MarkerTracker& MarkerTracker::operator=(MarkerTracker&&) noexcept = default;

void MarkerTracker::reset() {
  impl_->prior.reset();
  for (auto& cb : impl_->chessboards) cb.seen_last = false;
}

CalibResult<MarkerTracker> MarkerTracker::create(const MarkerScene& scene,
                                                 const scene::CameraModel& camera,
                                                 const MarkerTrackerOptions& options) {
  std::string why;
  if (!scene.IsValid(&why)) return fail(Error::kInvalidInput, "marker scene: " + why);
  if (!camera.IsValid(&why)) return fail(Error::kInvalidInput, "camera: " + why);
  if (!options.IsValid(&why)) return fail(Error::kInvalidInput, "marker tracker options: " + why);
  auto impl = std::make_unique<Impl>();
  impl->scene = scene;
  impl->camera = camera;
  impl->options = options;
  int dict = 0;
  detail::dictionary_by_name(scene.dictionary, &dict);
  try {
    impl->dictionary = cv::aruco::getPredefinedDictionary(dict);
    impl->params = cv::aruco::DetectorParameters::create();
    using Refinement = MarkerTrackerOptions::CornerRefinement;
    const Refinement refinement =
        refinement_by_name(scene.corner_refinement).value_or(options.corner_refinement);
    switch (refinement) {
      case MarkerTrackerOptions::CornerRefinement::kNone:
        impl->params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE;
        break;
      case MarkerTrackerOptions::CornerRefinement::kSubpix:
        impl->params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
        break;
      case MarkerTrackerOptions::CornerRefinement::kContour:
        impl->params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_CONTOUR;
        break;
      case MarkerTrackerOptions::CornerRefinement::kAprilTag:
        impl->params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_APRILTAG;
        break;
    }
    impl->params->adaptiveThreshWinSizeMin = options.threshold_window_min_px;
    impl->params->adaptiveThreshWinSizeMax = options.threshold_window_max_px;
    impl->params->adaptiveThreshWinSizeStep = options.threshold_window_step_px;
    impl->K = detail::camera_matrix(camera);
    impl->D = detail::dist_coeffs(camera);
    auto add_board = [&](const cv::aruco::Board& b, const scene::Pose& T) {
      for (size_t m = 0; m < b.ids.size(); ++m) {
        std::array<Eigen::Vector3d, 4> c;
        for (int k = 0; k < 4; ++k) {
          const cv::Point3f& p = b.objPoints[m][static_cast<size_t>(k)];
          c[static_cast<size_t>(k)] = T * Eigen::Vector3d(p.x, p.y, p.z);
        }
        impl->marker_world[b.ids[m]] = c;
      }
    };
    for (size_t oi = 0; oi < scene.objects.size(); ++oi) {
      const auto& o = scene.objects[oi];
      if (o.moving) {
        // Corners in the object's own frame.
        std::vector<std::pair<int, std::array<Eigen::Vector3d, 4>>> corners;
        if (o.kind == MarkerObjectKind::kMarker) {
          const double h = 0.5 * o.size_m;
          corners.push_back({o.id,
                             {Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0),
                              Eigen::Vector3d(h, -h, 0), Eigen::Vector3d(-h, -h, 0)}});
        } else {
          cv::Ptr<cv::aruco::Board> b;
          if (o.kind == MarkerObjectKind::kGridBoard)
            b = cv::aruco::GridBoard::create(
                o.markers_x, o.markers_y, static_cast<float>(o.marker_m),
                static_cast<float>(o.separation_m), impl->dictionary, o.first_id);
          else
            b = cv::aruco::CharucoBoard::create(o.squares_x, o.squares_y,
                                                static_cast<float>(o.square_m),
                                                static_cast<float>(o.marker_m), impl->dictionary);
          for (size_t m = 0; m < b->ids.size(); ++m) {
            std::array<Eigen::Vector3d, 4> c;
            for (size_t k = 0; k < 4; ++k) {
              const cv::Point3f& p = b->objPoints[m][k];
              c[k] = Eigen::Vector3d(p.x, p.y, p.z);
            }
            corners.push_back({b->ids[m], c});
          }
        }
        for (auto& [id, c] : corners) impl->moving_markers[id] = {oi, c};
        continue;
      }
      const scene::Pose& T = o.T_world_object;
      if (o.kind == MarkerObjectKind::kChessboard) {
        Impl::Chessboard cb;
        cb.name = o.name;
        cb.cols = o.cols;
        cb.rows = o.rows;
        for (int r = 0; r < o.rows; ++r)
          for (int c = 0; c < o.cols; ++c)
            cb.corners_world.push_back(T * Eigen::Vector3d(c * o.square_m, r * o.square_m, 0));
        impl->chessboards.push_back(std::move(cb));
      } else if (o.kind == MarkerObjectKind::kMarker) {
        const double h = 0.5 * o.size_m;
        impl->marker_world[o.id] = {T * Eigen::Vector3d(-h, h, 0), T * Eigen::Vector3d(h, h, 0),
                                    T * Eigen::Vector3d(h, -h, 0), T * Eigen::Vector3d(-h, -h, 0)};
      } else if (o.kind == MarkerObjectKind::kGridBoard) {
        auto b = cv::aruco::GridBoard::create(
            o.markers_x, o.markers_y, static_cast<float>(o.marker_m),
            static_cast<float>(o.separation_m), impl->dictionary, o.first_id);
        add_board(*b, T);
      } else {
        auto b = cv::aruco::CharucoBoard::create(o.squares_x, o.squares_y,
                                                 static_cast<float>(o.square_m),
                                                 static_cast<float>(o.marker_m), impl->dictionary);
        add_board(*b, T);
        Impl::Charuco ch;
        ch.board = b;
        for (const auto& p : b->chessboardCorners)
          ch.corners_world.push_back(T * Eigen::Vector3d(p.x, p.y, p.z));
        ch.marker_ids.insert(b->ids.begin(), b->ids.end());
        impl->charucos.push_back(std::move(ch));
      }
    }
  } catch (const cv::Exception& e) {
    return fail(Error::kInvalidInput, std::string("marker tracker: OpenCV: ") + e.what());
  }
  return MarkerTracker(std::move(impl));
}

namespace {

// Finds a cols x rows chessboard and numbers its corners in the board frame of markers.h:
// row-major with x then y turning clockwise in the image (the board seen from its front) and
// the black square between corners 0, 1, cols, cols + 1. Empty when the board is not found.
std::vector<cv::Point2f> find_chessboard(const cv::Mat& gray, int cols, int rows,
                                         int max_half_window_px, bool fast_check) {
  std::vector<cv::Point2f> pts;
  int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
  if (fast_check) flags |= cv::CALIB_CB_FAST_CHECK;
  if (!cv::findChessboardCorners(gray, cv::Size(cols, rows), pts, flags) ||
      pts.size() != static_cast<size_t>(cols * rows))
    return {};
  auto at = [&](int r, int c) -> cv::Point2f& { return pts[static_cast<size_t>(r * cols + c)]; };
  // Sub-pixel refinement with a window below half the smallest corner spacing.
  double spacing = 1e18;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      if (c + 1 < cols) spacing = std::min(spacing, cv::norm(at(r, c + 1) - at(r, c)));
      if (r + 1 < rows) spacing = std::min(spacing, cv::norm(at(r + 1, c) - at(r, c)));
    }
  const int w = std::min(max_half_window_px, static_cast<int>(0.5 * spacing) - 1);
  if (w >= 2)
    cv::cornerSubPix(gray, pts, cv::Size(w, w), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.001));
  // Handedness: the x (along a row) and y (down the columns) directions must turn clockwise
  // in the image (y down), as a board seen from its front does; else mirror each row.
  const cv::Point2f ex = at(0, cols - 1) - at(0, 0), ey = at(rows - 1, 0) - at(0, 0);
  if (ex.x * ey.y - ex.y * ey.x < 0)
    for (int r = 0; r < rows; ++r)
      std::reverse(pts.begin() + r * cols, pts.begin() + (r + 1) * cols);
  // Half turn: squares (i, j) of the inner grid with i + j even must be the dark ones.
  double score = 0;
  for (int j = 0; j + 1 < rows; ++j)
    for (int i = 0; i + 1 < cols; ++i) {
      const cv::Point2f centre =
          0.25f * (at(j, i) + at(j, i + 1) + at(j + 1, i) + at(j + 1, i + 1));
      cv::Mat patch;
      cv::getRectSubPix(gray, cv::Size(3, 3), centre, patch, CV_32F);
      const double v = cv::mean(patch)[0];
      score += (i + j) % 2 == 0 ? v : -v;
    }
  if (score > 0) std::reverse(pts.begin(), pts.end());
  return pts;
}

}  // namespace

CalibResult<std::vector<MarkerDetection>> MarkerTracker::detect(const cv::Mat& image) {
  if (image.empty()) return fail(Error::kInvalidInput, "marker detection: empty image");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    return fail(Error::kInvalidInput, "marker detection: expected an 8-bit gray or BGR image");
  std::vector<MarkerDetection> out;
  try {
    cv::Mat gray;
    if (image.channels() == 3)
      cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    else
      gray = image;
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(gray, impl_->dictionary, corners, ids, impl_->params);
    for (size_t i = 0; i < ids.size(); ++i) {
      MarkerDetection d;
      d.id = ids[i];
      for (size_t k = 0; k < 4; ++k)
        d.corners_px[k] = Eigen::Vector2d(corners[i][k].x, corners[i][k].y);
      out.push_back(d);
    }
  } catch (const cv::Exception& e) {
    return fail(Error::kSolverFailed, std::string("marker detection: OpenCV: ") + e.what());
  }
  return out;
}

CalibResult<CameraPoseEstimate> MarkerTracker::estimate(const cv::Mat& image) {
  CameraPoseEstimate est;
  // A scene of chessboards only has no marker to look for (the search costs ~6 ms on a
  // chessboard image, whose squares all look like marker candidates).
  const bool has_markers = impl_->chessboards.size() < impl_->scene.objects.size();
  if (has_markers) {
    auto det = detect(image);
    if (!det) return fail(det.error().code, det.error().message);
    est.markers = std::move(det.value());
  } else if (image.empty() || image.depth() != CV_8U ||
             (image.channels() != 1 && image.channels() != 3)) {
    return fail(Error::kInvalidInput,
                "chessboard detection: expected a non-empty 8-bit gray or BGR image");
  }
  std::vector<Eigen::Vector3d> world;
  std::vector<Eigen::Vector2d> px;
  std::set<int> used_by_charuco;
  try {
    cv::Mat gray;
    if (image.channels() == 3)
      cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    else
      gray = image;
    for (auto& cb : impl_->chessboards) {
      // The fast check only pays off where the board is likely absent; where it was just
      // seen it is a second pass over the image.
      const auto pts =
          find_chessboard(gray, cb.cols, cb.rows, impl_->options.chessboard_subpix_half_window_px,
                          impl_->options.chessboard_fast_check && !cb.seen_last);
      cb.seen_last = !pts.empty();
      if (pts.empty()) continue;
      ChessboardDetection d;
      d.name = cb.name;
      for (size_t i = 0; i < pts.size(); ++i) {
        d.corners_px.emplace_back(pts[i].x, pts[i].y);
        world.push_back(cb.corners_world[i]);
        px.push_back(d.corners_px.back());
      }
      est.chessboards.push_back(std::move(d));
    }
    if (impl_->options.min_charuco_corners > 0 && !impl_->charucos.empty()) {
      for (const auto& ch : impl_->charucos) {
        std::vector<std::vector<cv::Point2f>> mc;
        std::vector<int> mid;
        for (const auto& m : est.markers) {
          if (!ch.marker_ids.count(m.id)) continue;
          std::vector<cv::Point2f> c;
          for (const auto& p : m.corners_px)
            c.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
          mc.push_back(c);
          mid.push_back(m.id);
        }
        if (mid.empty()) continue;
        std::vector<cv::Point2f> cc;
        std::vector<int> cid;
        cv::aruco::interpolateCornersCharuco(mc, mid, gray, ch.board, cc, cid, impl_->K, impl_->D);
        if (static_cast<int>(cid.size()) < impl_->options.min_charuco_corners) continue;
        for (size_t i = 0; i < cid.size(); ++i) {
          world.push_back(ch.corners_world[static_cast<size_t>(cid[i])]);
          px.emplace_back(cc[i].x, cc[i].y);
        }
        used_by_charuco.insert(mid.begin(), mid.end());
      }
    }
  } catch (const cv::Exception& e) {
    return fail(Error::kSolverFailed,
                std::string("chessboard / ChArUco corners: OpenCV: ") + e.what());
  }
  for (const auto& m : est.markers) {
    if (used_by_charuco.count(m.id)) continue;
    auto it = impl_->marker_world.find(m.id);
    if (it == impl_->marker_world.end()) continue;
    for (size_t k = 0; k < 4; ++k) {
      world.push_back(it->second[k]);
      px.push_back(m.corners_px[k]);
    }
  }
  if (world.empty()) {
    impl_->prior.reset();
    return fail(Error::kBoardNotFound, "no marker or chessboard of the scene detected (" +
                                           std::to_string(est.markers.size()) +
                                           " unknown markers seen)");
  }
  est.num_points = static_cast<int>(world.size());
  const auto& opt = impl_->options;
  bool done = false;
  if (impl_->prior && opt.prior_max_rms_px > 0) {
    auto r = refine_registration(world, px, impl_->camera, *impl_->prior, opt.registration);
    if (r && r->summary.rms_px <= opt.prior_max_rms_px &&
        r->summary.num_inliers == est.num_points) {
      est.registration = std::move(r.value());
      est.from_prior = true;
      done = true;
    }
  }
  if (!done) {
    auto r = register_landmarks(world, px, impl_->camera, opt.registration);
    if (!r) {
      impl_->prior.reset();
      return fail(r.error().code, r.error().message);
    }
    est.registration = std::move(r.value());
  }
  est.T_camera_world = est.registration.T_camera_object;
  est.rms_px = est.registration.summary.rms_px;
  est.quality = static_cast<double>(est.registration.summary.num_inliers) / est.num_points *
                std::exp(-est.rms_px / 2.0);
  impl_->prior = est.T_camera_world;
  // Moving objects, each on its own corners.
  if (!impl_->moving_markers.empty()) {
    std::map<size_t, std::pair<std::vector<Eigen::Vector3d>, std::vector<Eigen::Vector2d>>>
        per_object;
    for (const auto& m : est.markers) {
      auto it = impl_->moving_markers.find(m.id);
      if (it == impl_->moving_markers.end()) continue;
      auto& [pts, pxs] = per_object[it->second.first];
      for (size_t k = 0; k < 4; ++k) {
        pts.push_back(it->second.second[k]);
        pxs.push_back(m.corners_px[k]);
      }
    }
    const scene::Pose T_world_camera = est.T_camera_world.inverse();
    for (auto& [oi, corr] : per_object) {
      auto r = register_landmarks(corr.first, corr.second, impl_->camera, opt.registration);
      if (!r) continue;
      const auto& o = impl_->scene.objects[oi];
      TrackedObject t;
      t.name = o.name;
      t.T_camera_object = r->T_camera_object;
      t.T_world_object = T_world_camera * r->T_camera_object;
      t.num_points = static_cast<int>(corr.first.size());
      t.rms_px = r->summary.rms_px;
      if (o.p_object_tip_m) t.p_world_tip_m = t.T_world_object * *o.p_object_tip_m;
      est.objects.push_back(t);
    }
  }
  return est;
}

}  // namespace argraph::calib

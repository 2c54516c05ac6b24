#include "offline.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>
#include <argraph/stereo/metric_scale.h>
#include <argraph/stereo/pipeline.h>
#include <argraph/stereo/self_calibration.h>
#if ARGRAPH_STEREO_DEPTH_MARKERS
#include <map>

#include <argraph/calib/markers.h>
#endif

namespace argraph::stereo_depth {
namespace {

constexpr const char* kUsage =
    "usage: stereo_depth --left L --right R (--calibration FILE | --middlebury-calib calib.txt)\n"
    "                    --disparity-out D.pfm [--depth-out Z.pfm] [--mesh-out M.ply] [--json]\n"
    "                    [--confidence-out C.pfm] [--num-disparities N] [--downscale 1|2]\n"
    "                    [--mesh-triangles N] [--matcher sgbm|census]\n"
    "                    [--interpolation linear|cubic|lanczos]\n"
    "       stereo_depth --self-calibrate --left L1 --right R1 [--left L2 --right R2 ...]\n"
    "                    --intrinsics FILE (--baseline M | --chessboard COLSxROWS:SQUARE_M |\n"
    "                    --marker DICT:ID:SIZE_M [--marker ...] [--marker-refinement R])\n"
    "                    [--refine-rig-pose] [--dense-iterations N] [--keep-left PX]\n"
    "                    [--calibration-out FILE] [--json] [--disparity-out D.pfm ...]\n";

// One --marker DICT:ID:SIZE_M.
struct MarkerSpec {
  std::string dictionary;  // OpenCV's name, e.g. DICT_6X6_250
  int id = 0;
  double size_m = 0;  // side of the black square, metres
  std::string label() const { return dictionary + ":" + std::to_string(id); }
};

struct Args {
  std::vector<std::string> lefts, rights;  // one each, or one per pair with --self-calibrate
  std::string left, right;                 // the (first) pair the disparity is computed for
  std::string calibration, middlebury, disparity_out, depth_out, mesh_out, confidence_out;
  bool self_calibrate = false;
  std::string intrinsics, calibration_out, chessboard, baseline;
  double baseline_m = 0;                  // --baseline, parsed
  cv::Size board;                         // --chessboard inner corners (cols, rows)
  double square_m = 0;                    // --chessboard square side
  std::vector<std::string> marker_args;   // --marker, as given
  std::vector<MarkerSpec> markers;        // --marker, parsed
  std::string marker_refinement;          // --marker-refinement (empty: subpix)
  bool refine_rig_pose = false;           // --refine-rig-pose
  std::string keep_left;                  // --keep-left, as given
  double keep_left_px = 0.25;             // --keep-left, parsed (LeftReferenceOptions)
  std::string interpolation = stereo::to_string(stereo::RectifierOptions{}.interpolation);
  std::string matcher = stereo::to_string(stereo::MatcherOptions{}.algorithm);
  bool json = false;
  int num_disparities = 0;  // 0: from calib.txt ndisp, or 128
  int downscale = 1;
  int mesh_triangles = 10000;
  int dense_iterations = 0;  // --dense-iterations (DenseRefineOptions::iterations)
};

std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      o += ' ';
      continue;
    }
    o += c;
  }
  return o;
}

// Reports a failure on stderr (and as JSON on stdout with --json); returns `code`.
int failure(const Args& a, int code, const std::string& message) {
  std::fprintf(stderr, "stereo_depth: %s\n", message.c_str());
  if (a.json)
    std::printf("{\"node\":\"stereo_depth\",\"status\":\"error\",\"error\":\"%s\"}\n",
                json_escape(message).c_str());
  return code;
}

#if ARGRAPH_STEREO_DEPTH_MARKERS
// The --marker markers as libs/calib marker scenes, one per dictionary (the detector takes
// one), with --marker-refinement as the scene's corner refinement. The poses stay identity:
// only the detector is used, each marker is its own target.
std::map<std::string, calib::MarkerScene> marker_scenes(const Args& a) {
  std::map<std::string, calib::MarkerScene> scenes;
  for (const MarkerSpec& m : a.markers) {
    calib::MarkerScene& s = scenes[m.dictionary];
    s.dictionary = m.dictionary;
    s.corner_refinement = a.marker_refinement;
    calib::MarkerObject o;
    o.name = m.label();
    o.id = m.id;
    o.size_m = m.size_m;
    s.objects.push_back(o);
  }
  return scenes;
}
#endif

// Parses --marker DICT:ID:SIZE_M (each) and --marker-refinement into a->markers; the
// dictionary, the id's range, unique ids and the refinement are checked by libs/calib's
// MarkerScene::IsValid. The reason goes to *error.
void parse_markers(Args* a, std::string* error) {
  for (const std::string& arg : a->marker_args) {
    const auto c1 = arg.find(':'), c2 = c1 == std::string::npos ? c1 : arg.find(':', c1 + 1);
    MarkerSpec m;
    char* end = nullptr;
    bool ok = c2 != std::string::npos && c1 > 0;
    if (ok) {
      m.dictionary = arg.substr(0, c1);
      const std::string id = arg.substr(c1 + 1, c2 - c1 - 1), size = arg.substr(c2 + 1);
      const long v = std::strtol(id.c_str(), &end, 10);
      ok = !id.empty() && *end == '\0' && v >= 0 && v < 1 << 20;
      m.id = int(v);
      m.size_m = std::strtod(size.c_str(), &end);
      ok = ok && !size.empty() && *end == '\0' && m.size_m > 0 && std::isfinite(m.size_m);
    }
    if (!ok) {
      *error =
          "--marker needs DICT:ID:SIZE_M (an ArUco dictionary, a marker id >= 0, the black "
          "square's side in metres > 0), e.g. DICT_6X6_250:23:0.05, got '" +
          arg + "'";
      return;
    }
    a->markers.push_back(m);
  }
#if ARGRAPH_STEREO_DEPTH_MARKERS
  for (const auto& [dict, s] : marker_scenes(*a)) {
    std::string why;
    if (!s.IsValid(&why)) {
      *error =
          (why.rfind("corner_refinement", 0) == 0 ? "--marker-refinement: " : "--marker: ") + why;
      return;
    }
  }
#else
  *error =
      "--marker: this stereo_depth was built without libs/calib (its ArUco detector), so "
      "markers are unavailable; use --chessboard or --baseline";
#endif
}

// The disparities the pipeline searches for --num-disparities `requested` (0: `fallback`),
// rounded up to a multiple of 32; the self-calibration's ranges use the same.
int searched_disparities(int requested, int fallback = 128) {
  const int n = requested != 0 ? requested : fallback;
  return (n + 31) / 32 * 32;
}

// A length in pixels >= 0 (all of `text`); false for anything else.
bool parse_pixels(const std::string& text, double* px) {
  char* end = nullptr;
  *px = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0' && *px >= 0 && std::isfinite(*px);
}

// Checks and parses the --self-calibrate options; the reason goes to *error.
void parse_self_calibration(Args* a, std::string* error) {
  if (!a->calibration.empty() || !a->middlebury.empty()) {
    *error = "--self-calibrate writes the calibration: give the cameras' --intrinsics FILE, "
             "not --calibration or --middlebury-calib";
  } else if (a->intrinsics.empty()) {
    *error = "--self-calibrate needs --intrinsics FILE (both cameras' K and D, a stereo "
             "calibration file; its R and t are not used)";
  } else if (int(!a->baseline.empty()) + int(!a->chessboard.empty()) +
                 int(!a->marker_args.empty()) !=
             1) {
    *error =
        "--self-calibrate needs exactly one scale: --baseline M (metres), --chessboard "
        "COLSxROWS:SQUARE_M (inner corners, square side in metres) or --marker "
        "DICT:ID:SIZE_M (an ArUco marker's dictionary, id and side in metres; repeatable)";
  } else if (!a->marker_refinement.empty() && a->marker_args.empty()) {
    *error = "--marker-refinement needs --marker";
  } else if (a->refine_rig_pose && !a->baseline.empty()) {
    *error = "--refine-rig-pose needs a target (--chessboard or --marker), not --baseline";
  } else if (a->calibration_out.empty() && a->disparity_out.empty()) {
    *error = "--self-calibrate needs --calibration-out FILE and/or --disparity-out D.pfm";
  } else if (a->dense_iterations > 10) {
    *error = "--dense-iterations wants 0 to 10 rounds, got " + std::to_string(a->dense_iterations);
  } else if (!a->keep_left.empty() && !parse_pixels(a->keep_left, &a->keep_left_px)) {
    *error = "--keep-left needs a bound in pixels >= 0 (0: always turn the left camera), got '" +
             a->keep_left + "'";
  } else if (!a->baseline.empty()) {
    char* end = nullptr;
    a->baseline_m = std::strtod(a->baseline.c_str(), &end);
    if (end == a->baseline.c_str() || *end != '\0' || !(a->baseline_m > 0) ||
        !std::isfinite(a->baseline_m))
      *error = "--baseline needs a length in metres > 0, got '" + a->baseline + "'";
  } else if (!a->marker_args.empty()) {
    parse_markers(a, error);
  } else {
    int cols = 0, rows = 0, used = 0;
    double square = 0;
    if (std::sscanf(a->chessboard.c_str(), "%dx%d:%lf%n", &cols, &rows, &square, &used) != 3 ||
        used != int(a->chessboard.size()) || cols < 3 || rows < 3 || !(square > 0) ||
        !std::isfinite(square))
      *error = "--chessboard needs COLSxROWS:SQUARE_M (inner corners, each >= 3; square side "
               "in metres > 0), e.g. 9x6:0.025, got '" + a->chessboard + "'";
    a->board = cv::Size(cols, rows);
    a->square_m = square;
  }
}

bool parse(int argc, const char* const* argv, Args* a, std::string* error) {
  for (int i = 1; i < argc; ++i) {
    std::string flag = argv[i], value;
    const auto eq = flag.find('=');
    const bool has_eq = flag.rfind("--", 0) == 0 && eq != std::string::npos;
    if (has_eq) {
      value = flag.substr(eq + 1);
      flag = flag.substr(0, eq);
    }
    if (flag == "--json") {
      a->json = true;
      continue;
    }
    if (flag == "--self-calibrate") {
      a->self_calibrate = true;
      continue;
    }
    if (flag == "--refine-rig-pose") {
      a->refine_rig_pose = true;
      continue;
    }
    if (flag == "--help" || flag == "-h") {
      *error = "help";
      return false;
    }
    std::vector<std::string>* list = flag == "--left"     ? &a->lefts
                                     : flag == "--right"  ? &a->rights
                                     : flag == "--marker" ? &a->marker_args
                                                          : nullptr;
    std::string* s = flag == "--calibration"         ? &a->calibration
                     : flag == "--intrinsics"        ? &a->intrinsics
                     : flag == "--calibration-out"   ? &a->calibration_out
                     : flag == "--chessboard"        ? &a->chessboard
                     : flag == "--marker-refinement" ? &a->marker_refinement
                     : flag == "--baseline"          ? &a->baseline
                     : flag == "--middlebury-calib"  ? &a->middlebury
                     : flag == "--disparity-out"     ? &a->disparity_out
                     : flag == "--depth-out"         ? &a->depth_out
                     : flag == "--mesh-out"          ? &a->mesh_out
                     : flag == "--confidence-out"    ? &a->confidence_out
                     : flag == "--matcher"           ? &a->matcher
                     : flag == "--interpolation"     ? &a->interpolation
                     : flag == "--keep-left"         ? &a->keep_left
                                                     : nullptr;
    int* n = flag == "--num-disparities" ? &a->num_disparities
             : flag == "--downscale"     ? &a->downscale
             : flag == "--mesh-triangles" ? &a->mesh_triangles
             : flag == "--dense-iterations" ? &a->dense_iterations
                                          : nullptr;
    if (!list && !s && !n) {
      *error = "unknown argument '" + std::string(argv[i]) + "'";
      return false;
    }
    if (!has_eq) {
      if (i + 1 >= argc) {
        *error = flag + " needs a value";
        return false;
      }
      value = argv[++i];
    }
    if (list) {
      list->push_back(value);
    } else if (s) {
      *s = value;
    } else {
      char* end = nullptr;
      const long v = std::strtol(value.c_str(), &end, 10);
      if (end == value.c_str() || *end != '\0' || v < 0 || v > 1 << 20) {
        *error = flag + " needs a non-negative integer, got '" + value + "'";
        return false;
      }
      *n = int(v);
    }
  }
  stereo::MatcherAlgorithm algorithm;
  if (a->lefts.empty() || a->rights.empty()) *error = "--left and --right are required";
  else if (!a->self_calibrate && (a->lefts.size() > 1 || a->rights.size() > 1))
    *error = "--left and --right given more than once; several pairs are for --self-calibrate";
  else if (a->lefts.size() != a->rights.size())
    *error = std::to_string(a->lefts.size()) + " --left but " + std::to_string(a->rights.size()) +
             " --right images; give them in pairs";
  else if (!stereo::parse_matcher_algorithm(a->matcher, &algorithm))
    *error = "--matcher must be 'sgbm' or 'census', got '" + a->matcher + "'";
  else if (stereo::RectifierOptions::Interpolation i;
           !stereo::parse_interpolation(a->interpolation, &i))
    *error =
        "--interpolation must be 'linear', 'cubic' or 'lanczos', got '" + a->interpolation + "'";
  else if (a->self_calibrate)
    parse_self_calibration(a, error);
  else if (a->disparity_out.empty()) *error = "--disparity-out is required";
  else if (a->calibration.empty() == a->middlebury.empty())
    *error = "missing calibration: give exactly one of --calibration FILE or "
             "--middlebury-calib calib.txt";
  else if (!a->intrinsics.empty() || !a->calibration_out.empty() || !a->chessboard.empty() ||
           !a->baseline.empty() || !a->marker_args.empty() || !a->marker_refinement.empty() ||
           a->refine_rig_pose || !a->keep_left.empty() || a->dense_iterations != 0)
    *error =
        "--intrinsics, --calibration-out, --chessboard, --marker, --marker-refinement, "
        "--refine-rig-pose, --keep-left, --dense-iterations and --baseline need "
        "--self-calibrate";
  if (error->empty()) {
    a->left = a->lefts.front();
    a->right = a->rights.front();
  }
  return error->empty();
}

// Inner corners of a chessboard in a grey image, sub-pixel: findChessboardCorners, then
// cornerSubPix with libs/calib's settings (a 23x23 window, 0.001 px or 30 iterations, the
// OpenCV calibration tutorial's, as the calibrator node's detections). False: not found.
bool find_chessboard(const cv::Mat& grey, cv::Size board, std::vector<cv::Point2d>* px) {
  std::vector<cv::Point2f> c;
  if (!cv::findChessboardCorners(grey, board, c,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
    return false;
  cv::cornerSubPix(grey, c, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.001));
  px->assign(c.begin(), c.end());
  return true;
}

#if ARGRAPH_STEREO_DEPTH_MARKERS
// The --marker markers in both images of each pair (libs/calib's ArUco detector, one per
// dictionary and camera, --marker-refinement's corner refinement): one target view per
// marker and pair. Its four corners come in markers.h's object-frame order, clockwise from
// the top-left: (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2), which is the order ArUco
// detects them in, the same in both images (the marker's code fixes its rotation). A marker
// seen in one image of a pair only, or more than once in an image, is left out of that pair
// with a warning. Returns 0 with the views (in pair order, then --marker order), or the exit
// code (no marker in both images of any pair, a detector error).
int find_marker_views(const Args& a, const scene::StereoModel& intrinsics,
                      const std::vector<cv::Mat>& left, const std::vector<cv::Mat>& right,
                      std::vector<stereo::TargetView>* views) {
  struct Detector {
    calib::MarkerScene scene;
    calib::MarkerTracker left, right;
  };
  std::vector<Detector> detectors;
  for (auto& [dict, scene] : marker_scenes(a)) {
    auto l = calib::MarkerTracker::create(scene, intrinsics.left);
    if (!l) return failure(a, 1, "--marker: " + l.error().message);
    auto r = calib::MarkerTracker::create(scene, intrinsics.right);
    if (!r) return failure(a, 1, "--marker: " + r.error().message);
    detectors.push_back(Detector{scene, std::move(*l), std::move(*r)});
  }
  std::map<std::string, int> views_of;  // marker label -> pairs it was used in
  for (std::size_t i = 0; i < left.size(); ++i) {
    for (Detector& d : detectors) {
      auto dl = d.left.detect(left[i]);
      if (!dl) return failure(a, 1, "'" + a.lefts[i] + "': " + dl.error().message);
      auto dr = d.right.detect(right[i]);
      if (!dr) return failure(a, 1, "'" + a.rights[i] + "': " + dr.error().message);
      for (const calib::MarkerObject& o : d.scene.objects) {
        std::vector<const calib::MarkerDetection*> in_l, in_r;
        for (const auto& m : *dl)
          if (m.id == o.id) in_l.push_back(&m);
        for (const auto& m : *dr)
          if (m.id == o.id) in_r.push_back(&m);
        if (in_l.empty() && in_r.empty()) continue;
        if (in_l.size() != 1 || in_r.size() != 1) {
          if (in_l.empty() || in_r.empty())
            std::fprintf(stderr,
                         "stereo_depth: warning: marker %s found in '%s' but not in '%s'; pair "
                         "%zu skipped for it\n",
                         o.name.c_str(), (in_l.empty() ? a.rights[i] : a.lefts[i]).c_str(),
                         (in_l.empty() ? a.lefts[i] : a.rights[i]).c_str(), i + 1);
          else
            std::fprintf(stderr,
                         "stereo_depth: warning: marker %s found %zu times in '%s' and %zu in "
                         "'%s'; pair %zu skipped for it\n",
                         o.name.c_str(), in_l.size(), a.lefts[i].c_str(), in_r.size(),
                         a.rights[i].c_str(), i + 1);
          continue;
        }
        stereo::TargetView v;
        const double h = 0.5 * o.size_m;
        v.points_target_m = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
        for (int k = 0; k < 4; ++k) {
          v.left_px.emplace_back(in_l[0]->corners_px[k].x(), in_l[0]->corners_px[k].y());
          v.right_px.emplace_back(in_r[0]->corners_px[k].x(), in_r[0]->corners_px[k].y());
        }
        v.source = a.lefts[i] + " marker " + o.name;
        views->push_back(std::move(v));
        ++views_of[o.name];
      }
    }
  }
  std::string unseen;
  for (const MarkerSpec& m : a.markers)
    if (!views_of.count(m.label())) unseen += (unseen.empty() ? "" : ", ") + m.label();
  if (views->empty())
    return failure(a, 1,
                   "marker(s) " + unseen + " not found in both images of any of the " +
                       std::to_string(left.size()) + " pair(s) (from '" + a.lefts[0] + "', '" +
                       a.rights[0] + "')");
  if (!unseen.empty())
    std::fprintf(stderr,
                 "stereo_depth: warning: marker(s) %s not found in both images of any pair; the "
                 "scale comes from the others\n",
                 unseen.c_str());
  return 0;
}
#endif

double rotation_angle_deg(const std::array<double, 9>& R) {
  const double c = std::clamp((R[0] + R[4] + R[8] - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / CV_PI;
}

// --self-calibrate: the rig's pose from the pairs (self_calibrate, unit baseline), its
// scale from --baseline or the chessboard, --calibration-out written, the summary printed.
// Returns 0 with the model in *out, or the exit code (the reason on stderr / in the JSON).
int run_self_calibration(const Args& a, const cv::Mat& left0, const cv::Mat& right0,
                         scene::StereoModel* out) {
  auto intrinsics = scene::read_stereo_model(a.intrinsics);
  if (!intrinsics) return failure(a, 1, "--intrinsics: " + intrinsics.error().message);
  std::vector<cv::Mat> left{left0}, right{right0};
  for (std::size_t i = 1; i < a.lefts.size(); ++i) {
    left.push_back(cv::imread(a.lefts[i], cv::IMREAD_COLOR));
    if (left.back().empty()) return failure(a, 1, "cannot read left image '" + a.lefts[i] + "'");
    right.push_back(cv::imread(a.rights[i], cv::IMREAD_COLOR));
    if (right.back().empty())
      return failure(a, 1, "cannot read right image '" + a.rights[i] + "'");
  }
  for (std::size_t i = 0; i < left.size(); ++i)
    if (left[i].size() != left[0].size() || right[i].size() != left[0].size())
      return failure(a, 1, "pair " + std::to_string(i + 1) + " ('" + a.lefts[i] + "', '" +
                               a.rights[i] + "') differs in size from the first left image");
  if (left[0].cols != intrinsics->left.width_px || left[0].rows != intrinsics->left.height_px)
    return failure(a, 1,
                   "the images are " + std::to_string(left[0].cols) + "x" +
                       std::to_string(left[0].rows) + " but --intrinsics '" + a.intrinsics +
                       "' is for " + std::to_string(intrinsics->left.width_px) + "x" +
                       std::to_string(intrinsics->left.height_px));

  // --dense-iterations: the dense stage's matcher is the pipeline's (--matcher), over the
  // disparities the pipeline searches plus 16 for the sparse pose's yaw error, shifted by
  // the raw principal columns' difference (its rectification keeps that offset); the blocks
  // are DenseRefineOptions' defaults, as in bench_selfcal.
  stereo::SelfCalibrationOptions so;
  so.dense.iterations = a.dense_iterations;
  stereo::parse_matcher_algorithm(a.matcher, &so.dense.matcher.algorithm);  // checked by parse()
  const double doffs = intrinsics->right.cx() - intrinsics->left.cx();
  const int nd = searched_disparities(a.num_disparities);
  so.dense.matcher.min_disparity_px = int(std::floor(-doffs)) - 8;
  so.dense.matcher.num_disparities = nd + 16;
  stereo::SelfCalibrationSummary sc;
  auto model = stereo::self_calibrate(left, right, *intrinsics, 1.0, so, &sc);
  if (!model)
    return failure(a, 1, std::string("self-calibration failed (") +
                             stereo::to_string(model.error().code) + "): " + model.error().message);

  stereo::MetricScaleSummary ms;
  int board_views = 0, reordered = 0, marker_views = 0;
  double scale = a.baseline_m;
  const char* scale_from = !a.chessboard.empty() ? "chessboard"
                           : !a.markers.empty()  ? "marker"
                                                 : "baseline";
  const bool from_target = a.baseline.empty();
  stereo::MetricScaleOptions scale_options;
  scale_options.refine_rig_pose = a.refine_rig_pose;
  std::optional<scene::StereoModel> scaled;  // the target fit's model (its pose refined or not)
#if ARGRAPH_STEREO_DEPTH_MARKERS
  if (!a.markers.empty()) {
    std::vector<stereo::TargetView> views;
    if (const int rc = find_marker_views(a, *intrinsics, left, right, &views); rc != 0) return rc;
    // Each view alone against the self-calibrated pose: one that does not fit it (a corner
    // triangulated behind a camera, or above the reprojection bound: a misdetection, or a
    // marker moved between the two images) is left out with a warning, so that it does not
    // spoil the pooled fit of the others.
    std::vector<stereo::TargetView> fitting;
    for (stereo::TargetView& v : views) {
      if (auto one = stereo::estimate_metric_scale(*model, {v}); !one) {
        std::fprintf(stderr, "stereo_depth: warning: %s left out: %s (%s)\n", v.source.c_str(),
                     one.error().message.c_str(), stereo::to_string(one.error().code));
        continue;
      }
      fitting.push_back(std::move(v));
    }
    if (fitting.empty())
      return failure(a, 1, "none of the " + std::to_string(views.size()) +
                               " marker view(s) fits the self-calibrated pose (see the "
                               "warnings): misdetected markers, or a wrong pose?");
    views = std::move(fitting);
    marker_views = int(views.size());
    auto r = stereo::estimate_metric_scale(*model, views, scale_options, &ms);
    if (!r)
      return failure(a, 1,
                     std::string("scale from the marker(s) failed (") +
                         stereo::to_string(r.error().code) + "): " + r.error().message);
    scale = r->scale;
    scaled = r->model;
  }
#endif
  if (!a.chessboard.empty()) {
    std::vector<stereo::TargetView> views;
    std::string missing;
    for (std::size_t i = 0; i < left.size(); ++i) {
      cv::Mat gl, gr;
      cv::cvtColor(left[i], gl, cv::COLOR_BGR2GRAY);
      cv::cvtColor(right[i], gr, cv::COLOR_BGR2GRAY);
      stereo::TargetView v;
      const bool in_left = find_chessboard(gl, a.board, &v.left_px);
      const bool in_right = in_left && find_chessboard(gr, a.board, &v.right_px);
      if (!in_left || !in_right) {
        missing += (missing.empty() ? "" : ", ") + (in_left ? a.rights[i] : a.lefts[i]);
        continue;
      }
      v.points_target_m = stereo::chessboard_points_m(a.board.width, a.board.height, a.square_m);
      v.source = a.lefts[i];
      // The detector may start the grid at either end of the board (it looks alike turned
      // by 180 degrees), independently in the two images: the right image's corners are
      // reversed when only that order fits the pose (the other triangulates behind a camera
      // or misses the board), or fits it better. Neither fitting is left to the pooled fit,
      // which then names the view.
      stereo::TargetView flipped = v;
      std::reverse(flipped.right_px.begin(), flipped.right_px.end());
      stereo::MetricScaleSummary as_is, as_flipped;
      const bool ok = bool(stereo::estimate_metric_scale(*model, {v}, {}, &as_is));
      const bool ok_flipped = bool(stereo::estimate_metric_scale(*model, {flipped}, {}, &as_flipped));
      if (ok_flipped && (!ok || as_flipped.reprojection_rms_px < as_is.reprojection_rms_px)) {
        v = std::move(flipped);
        ++reordered;
      }
      views.push_back(std::move(v));
    }
    if (views.empty())
      return failure(a, 1, "chessboard " + std::to_string(a.board.width) + "x" +
                               std::to_string(a.board.height) +
                               " (inner corners) not found in both images of any pair (not in " +
                               missing + ")");
    if (!missing.empty())
      std::fprintf(stderr, "stereo_depth: chessboard not found in %s; scale from %zu pair(s)\n",
                   missing.c_str(), views.size());
    board_views = int(views.size());
    auto r = stereo::estimate_metric_scale(*model, views, scale_options, &ms);
    if (!r)
      return failure(a, 1, std::string("scale from the chessboard failed (") +
                               stereo::to_string(r.error().code) + "): " + r.error().message);
    scale = r->scale;
    scaled = r->model;
  }
  scene::StereoModel m = *model;
  for (double& x : m.t_right_left_m) x *= scale;
  if (scaled) {
    m.R_right_left = scaled->R_right_left;
    m.t_right_left_m = scaled->t_right_left_m;
  }
  // The rectification of this pose goes into the file with it (the intrinsics file's own
  // belongs to another pose): left_reference_rectification, the left camera kept as it is
  // when that moves no point by more than --keep-left px, else turned onto the baseline, the
  // right camera turned to match, disparity 0 at infinity. Rectifier (--calibration, the
  // bus node's `calibration`) and the /camera/<side>/calibration path (the grabber
  // publishes the file's cameras) both rectify with it. Why not cv::stereoRectify: it turns
  // both cameras, and resampling the whole left image for a forward baseline component
  // the images hardly tell costs the census matcher (bench_selfcal, bench/stereo/README.md).
  stereo::LeftReferenceOptions keep;
  keep.keep_left_max_error_px = a.keep_left_px;
  keep.max_disparity_px = nd;
  keep.zero_disparity = true;
  // A pose that is no left/right rig (two views of a moving camera, a vertical rig) is still
  // a calibration: written without a rectification (R = I, P unset), with a warning.
  stereo::LeftReferenceSummary kept;
  auto cams = stereo::left_reference_rectification(m, keep, &kept);
  for (int side = 0; side < 2; ++side) {
    scene::CameraModel& c = side == 0 ? m.left : m.right;
    c.R = cams ? (*cams)[side].R : std::array<double, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1};
    c.P = cams ? (*cams)[side].P : std::array<double, 12>{};
  }
  if (!cams)
    std::fprintf(stderr,
                 "stereo_depth: warning: the self-calibrated pose is not rectified (%s); the "
                 "calibration carries no rectification\n",
                 cams.error().message.c_str());
  m.rms_px = -1;
  if (!a.calibration_out.empty())
    if (auto w = scene::write_stereo_model(a.calibration_out, m); !w)
      return failure(a, 1, w.error().message);

  if (a.json) {
    const auto& p = sc.pose;
    cv::Vec3d w;
    cv::Rodrigues(cv::Matx33d(m.R_right_left.data()), w);
    const double b = m.baseline_m();
    std::printf(
        "{\"node\":\"stereo_depth\",\"mode\":\"self_calibrate\",\"status\":\"ok\",\"pairs\":%zu,"
        "\"matches\":%d,\"inliers\":%d,\"final_inliers\":%d,\"epipolar_rms_px\":%.4f,"
        "\"dense_iterations\":%d,\"dense_correspondences\":%d,"
        "\"rotation_deg\":%.4f,\"rotation_rodrigues_rad\":[%.6f,%.6f,%.6f],"
        "\"baseline_direction\":[%.6f,%.6f,%.6f],\"scale_from\":\"%s\",\"board_views\":%d,"
        "\"board_reordered\":%d,\"marker_views\":%d,\"scale\":%.6g,"
        "\"scale_reprojection_rms_px\":%.4f,\"scale_rms_m\":%.6g,\"scale_relative_rms\":%.5f,"
        "\"scale_view_spread\":%.5f,\"rig_pose_refined\":%s,\"rig_rotation_change_deg\":%.4f,"
        "\"rig_direction_change_deg\":%.4f,\"baseline_m\":%.6f,\"rectified\":%s,"
        "\"left_kept\":%s,\"left_error_bound_px\":%.4f,\"calibration_out\":\"%s\"}\n",
        left.size(), sc.matching.matches, p.ransac_inliers, p.final_inliers, p.rms_after_px,
        a.dense_iterations, sc.dense_correspondences,
        rotation_angle_deg(m.R_right_left), w[0], w[1], w[2], m.t_right_left_m[0] / b,
        m.t_right_left_m[1] / b, m.t_right_left_m[2] / b, scale_from, board_views, reordered,
        marker_views, scale, from_target ? ms.reprojection_rms_px : 0.0,
        from_target ? ms.rms_m : 0.0, from_target ? ms.relative_rms : 0.0,
        from_target ? ms.view_scale_spread : 0.0, ms.rig_pose_refined ? "true" : "false",
        ms.rig_rotation_change_deg, ms.rig_direction_change_deg, b, cams ? "true" : "false",
        kept.left_kept ? "true" : "false", kept.error_bound_px,
        json_escape(a.calibration_out).c_str());
  } else if (!from_target) {
    std::printf("stereo_depth: self-calibrated from %zu pair(s): baseline %.6f m (given)\n",
                left.size(), m.baseline_m());
  } else if (!a.markers.empty()) {
    std::printf(
        "stereo_depth: self-calibrated from %zu pair(s): baseline %.6f m (%d marker "
        "view(s), reprojection RMS %.3f px)\n",
        left.size(), m.baseline_m(), marker_views, ms.reprojection_rms_px);
  } else {
    std::printf("stereo_depth: self-calibrated from %zu pair(s): baseline %.6f m (chessboard in "
                "%d pair(s), reprojection RMS %.3f px)\n",
                left.size(), m.baseline_m(), board_views, ms.reprojection_rms_px);
  }
  if (!a.json && cams) {
    if (kept.left_kept)
      std::printf("stereo_depth: rectification: left camera kept (rows and disparities off by "
                  "at most %.3f px)\n", kept.error_bound_px);
    else if (kept.error_bound_px >= 0)
      std::printf("stereo_depth: rectification: left camera turned onto the baseline (kept, "
                  "points would move by up to %.3f px, over --keep-left %.3g)\n",
                  kept.error_bound_px, a.keep_left_px);
    else
      std::printf("stereo_depth: rectification: left camera turned onto the baseline\n");
  }
  *out = m;
  return 0;
}

}  // namespace

bool wants_offline(int argc, const char* const* argv) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], "--left") == 0 || std::strncmp(argv[i], "--left=", 7) == 0 ||
        std::strcmp(argv[i], "--self-calibrate") == 0)
      return true;
  return false;
}

int run_offline(int argc, const char* const* argv) {
  Args a;
  std::string why;
  if (!parse(argc, argv, &a, &why)) {
    if (why == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fprintf(stderr, "stereo_depth: %s\n%s", why.c_str(), kUsage);
    return 2;
  }
  const cv::Mat left = cv::imread(a.left, cv::IMREAD_COLOR);
  if (left.empty()) return failure(a, 1, "cannot read left image '" + a.left + "'");
  const cv::Mat right = cv::imread(a.right, cv::IMREAD_COLOR);
  if (right.empty()) return failure(a, 1, "cannot read right image '" + a.right + "'");
  if (left.size() != right.size())
    return failure(a, 1,
                   "left '" + a.left + "' is " + std::to_string(left.cols) + "x" +
                       std::to_string(left.rows) + " but right '" + a.right + "' is " +
                       std::to_string(right.cols) + "x" + std::to_string(right.rows));

  std::optional<scene::StereoModel> self_model;
  if (a.self_calibrate) {
    scene::StereoModel m;
    if (const int rc = run_self_calibration(a, left, right, &m); rc != 0) return rc;
    if (a.disparity_out.empty()) return 0;
    self_model = m;
  }

  stereo::PipelineOptions po;
  po.matcher.downscale = a.downscale;
  stereo::parse_interpolation(a.interpolation, &po.rectifier.interpolation);  // checked by parse()
  stereo::parse_matcher_algorithm(a.matcher, &po.matcher.algorithm);  // checked by parse()
  po.build_mesh = !a.mesh_out.empty();
  po.mesh.target_triangles = std::max(1, a.mesh_triangles);
  auto pipeline = [&]() -> Result<stereo::StereoPipeline, stereo::StereoError> {
    if (!a.middlebury.empty()) {
      auto calib = scene::read_middlebury_calib(a.middlebury);
      if (!calib) return fail(stereo::StereoError::kMissingCalibration, calib.error().message);
      auto g = stereo::geometry_from_middlebury(*calib);
      if (!g) return fail(g.error().code, a.middlebury + ": " + g.error().message);
      po.matcher.num_disparities =
          searched_disparities(a.num_disparities, calib->ndisp > 0 ? calib->ndisp : 128);
      return stereo::StereoPipeline::create(*g, po);
    }
    po.matcher.num_disparities = searched_disparities(a.num_disparities);
    if (self_model) return stereo::StereoPipeline::create(*self_model, po);
    auto model = scene::read_stereo_model(a.calibration);
    if (!model) return fail(stereo::StereoError::kMissingCalibration, model.error().message);
    return stereo::StereoPipeline::create(*model, po);
  }();
  if (!pipeline) return failure(a, 1, pipeline.error().message);
  auto frame = pipeline->process(left, right);
  if (!frame) return failure(a, 1, frame.error().message);

  if (auto w = scene::write_pfm(a.disparity_out, frame->disparity.disparity_px); !w)
    return failure(a, 1, w.error().message);
  if (!a.depth_out.empty())
    if (auto w = scene::write_pfm(a.depth_out, frame->depth_m); !w)
      return failure(a, 1, w.error().message);
  if (!a.confidence_out.empty())
    if (auto w = scene::write_pfm(a.confidence_out, frame->disparity.confidence); !w)
      return failure(a, 1, w.error().message);
  if (!a.mesh_out.empty() && frame->mesh)
    if (auto w = stereo::write_ply(a.mesh_out, *frame->mesh); !w)
      return failure(a, 1, w.error().message);

  const auto& s = frame->summary;
  if (s.matcher.all_unknown)
    std::fprintf(stderr, "stereo_depth: warning: all depth unknown: %s\n",
                 s.matcher.reason.c_str());
  if (a.json) {
    std::printf(
        "{\"node\":\"stereo_depth\",\"status\":\"%s\",\"reason\":\"%s\",\"matcher\":\"%s\","
        "\"width\":%d,\"height\":%d,\"num_disparities\":%d,\"valid_fraction\":%.4f,\"density\":%.4f,"
        "\"rectify_ms\":%.2f,\"match_ms\":%.2f,\"refine_ms\":%.2f,\"depth_ms\":%.2f,"
        "\"mesh_ms\":%.2f,\"total_ms\":%.2f,\"triangles_before\":%zu,\"triangles_after\":%zu}\n",
        s.matcher.all_unknown ? "all_unknown" : "ok", json_escape(s.matcher.reason).c_str(),
        stereo::to_string(po.matcher.algorithm), s.matcher.width_px, s.matcher.height_px, po.matcher.num_disparities,
        s.matcher.valid_fraction, s.matcher.density, s.rectify_ms, s.matcher.match_ms,
        s.matcher.refine_ms, s.depth_ms, s.mesh_ms, s.total_ms, s.mesh.triangles_before,
        s.mesh.triangles_after);
  }
  return s.matcher.all_unknown ? 3 : 0;
}

}  // namespace argraph::stereo_depth

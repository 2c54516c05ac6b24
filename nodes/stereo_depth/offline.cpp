#include "offline.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>
#include <argraph/stereo/pipeline.h>

namespace argraph::stereo_depth {
namespace {

constexpr const char* kUsage =
    "usage: stereo_depth --left L --right R (--calibration FILE | --middlebury-calib calib.txt)\n"
    "                    --disparity-out D.pfm [--depth-out Z.pfm] [--mesh-out M.ply] [--json]\n"
    "                    [--confidence-out C.pfm] [--num-disparities N] [--downscale 1|2]\n"
    "                    [--mesh-triangles N] [--matcher sgbm|census]\n";

struct Args {
  std::string left, right, calibration, middlebury, disparity_out, depth_out, mesh_out,
      confidence_out;
  std::string matcher = stereo::to_string(stereo::MatcherOptions{}.algorithm);
  bool json = false;
  int num_disparities = 0;  // 0: from calib.txt ndisp, or 128
  int downscale = 1;
  int mesh_triangles = 10000;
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
    if (flag == "--help" || flag == "-h") {
      *error = "help";
      return false;
    }
    std::string* s = flag == "--left"               ? &a->left
                     : flag == "--right"            ? &a->right
                     : flag == "--calibration"      ? &a->calibration
                     : flag == "--middlebury-calib" ? &a->middlebury
                     : flag == "--disparity-out"    ? &a->disparity_out
                     : flag == "--depth-out"        ? &a->depth_out
                     : flag == "--mesh-out"         ? &a->mesh_out
                     : flag == "--confidence-out"   ? &a->confidence_out
                     : flag == "--matcher"          ? &a->matcher
                                                    : nullptr;
    int* n = flag == "--num-disparities" ? &a->num_disparities
             : flag == "--downscale"     ? &a->downscale
             : flag == "--mesh-triangles" ? &a->mesh_triangles
                                          : nullptr;
    if (!s && !n) {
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
    if (s) {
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
  if (a->left.empty() || a->right.empty()) *error = "--left and --right are required";
  else if (!stereo::parse_matcher_algorithm(a->matcher, &algorithm))
    *error = "--matcher must be 'sgbm' or 'census', got '" + a->matcher + "'";
  else if (a->disparity_out.empty()) *error = "--disparity-out is required";
  else if (a->calibration.empty() == a->middlebury.empty())
    *error = "missing calibration: give exactly one of --calibration FILE or "
             "--middlebury-calib calib.txt";
  return error->empty();
}

}  // namespace

bool wants_offline(int argc, const char* const* argv) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], "--left") == 0 || std::strncmp(argv[i], "--left=", 7) == 0)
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

  stereo::PipelineOptions po;
  po.matcher.downscale = a.downscale;
  stereo::parse_matcher_algorithm(a.matcher, &po.matcher.algorithm);  // checked by parse()
  po.build_mesh = !a.mesh_out.empty();
  po.mesh.target_triangles = std::max(1, a.mesh_triangles);
  int nd = a.num_disparities;
  auto pipeline = [&]() -> Result<stereo::StereoPipeline, stereo::StereoError> {
    if (!a.middlebury.empty()) {
      auto calib = scene::read_middlebury_calib(a.middlebury);
      if (!calib) return fail(stereo::StereoError::kMissingCalibration, calib.error().message);
      if (nd == 0) nd = calib->ndisp > 0 ? calib->ndisp : 128;
      auto g = stereo::geometry_from_middlebury(*calib);
      if (!g) return fail(g.error().code, a.middlebury + ": " + g.error().message);
      po.matcher.num_disparities = (nd + 31) / 32 * 32;
      return stereo::StereoPipeline::create(*g, po);
    }
    auto model = scene::read_stereo_model(a.calibration);
    if (!model) return fail(stereo::StereoError::kMissingCalibration, model.error().message);
    po.matcher.num_disparities = nd == 0 ? 128 : (nd + 31) / 32 * 32;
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

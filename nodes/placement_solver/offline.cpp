#include "offline.h"

#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <argraph/placement/mesh.h>
#include <argraph/placement/placement.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>
#include <argraph/scene/pose.h>

namespace argraph::placement_solver {
namespace {

using namespace argraph::placement;
using Eigen::Vector3d;

bool parse_numbers(const std::string& text, std::size_t count, std::vector<double>* out) {
  out->clear();
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      out->push_back(std::stod(item, &used));
      if (item.find_first_not_of(' ', used) != std::string::npos) return false;
    } catch (...) {
      return false;
    }
  }
  return out->size() == count;
}

int bad_input(const std::string& message) {
  std::fprintf(stderr, "placement_solver: %s\n", message.c_str());
  return 1;
}

}  // namespace

int run_offline(int argc, const char* const* argv) {
  CLI::App app{"placement_solver: drop a virtual object onto a depth map (paper section 5)"};
  std::string depth_path, calib_path, camera_text, box_text, model_path, pose_text, move_text;
  std::string gravity_text = "screen", mode_text = "paper", points_text = "bbox";
  int max_steps = 10000;
  bool json = false, unknown_solid = false, off_image_solid = false, check_support = false;
  app.add_option("--depth", depth_path, "depth map (PFM, metres, inf = unknown)")->required();
  auto* calib = app.add_option("--calibration", calib_path, "camera file (argraph, ROS, OpenCV)");
  auto* cam = app.add_option("--camera", camera_text, "fx,fy,cx,cy,width,height (pixels)");
  calib->excludes(cam);
  auto* box = app.add_option("--box", box_text, "box size SX,SY,SZ (metres), centred at the origin");
  auto* model = app.add_option("--model", model_path, "model file (OBJ, PLY, glTF, ...)");
  box->excludes(model);
  app.add_option("--pose", pose_text, "start pose x,y,z,qx,qy,qz,qw (camera frame)")->required();
  app.add_option("--gravity", gravity_text, "screen, or a camera-frame vector x,y,z");
  app.add_option("--mode", mode_text, "paper or fast")->check(CLI::IsMember({"paper", "fast"}));
  app.add_option("--points", points_text, "bbox, hull or all")->check(CLI::IsMember({"bbox", "hull", "all"}));
  app.add_option("--move", move_text, "translate by x,y,z (camera frame) instead of dropping");
  app.add_option("--max-steps", max_steps, "upper bound on steps");
  app.add_flag("--unknown-solid", unknown_solid, "unknown depth is solid (default free)");
  app.add_flag("--off-image-solid", off_image_solid, "off-image is solid (default free)");
  app.add_flag("--check-support", check_support, "tip objects whose centroid overhangs the support");
  app.add_flag("--json", json, "print one JSON object");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (calib->count() + cam->count() != 1) return bad_input("give one of --calibration or --camera");
  if (box->count() + model->count() != 1) return bad_input("give one of --box or --model");

  Pinhole pinhole;
  std::vector<double> v;
  if (cam->count()) {
    if (!parse_numbers(camera_text, 6, &v)) {
      return bad_input("--camera '" + camera_text + "': expected fx,fy,cx,cy,width,height");
    }
    pinhole = Pinhole{v[0], v[1], v[2], v[3], static_cast<int>(v[4]), static_cast<int>(v[5])};
  } else {
    auto m = scene::read_camera_model(calib_path);
    if (!m) return bad_input(m.error().message);
    pinhole = Pinhole::from(*m);
  }
  auto depth = scene::read_pfm(depth_path);
  if (!depth) return bad_input(depth.error().message);
  if (depth->type() != CV_32FC1) return bad_input("--depth '" + depth_path + "': expected a 1-channel PFM");
  DepthColliderOptions dopt;
  dopt.unknown_is_solid = unknown_solid;
  dopt.off_image_is_solid = off_image_solid;
  auto collider = DepthCollider::create(*depth, pinhole, dopt);
  if (!collider) return bad_input("--depth '" + depth_path + "': " + collider.error().message);

  Mesh mesh;
  if (box->count()) {
    if (!parse_numbers(box_text, 3, &v) || v[0] <= 0 || v[1] <= 0 || v[2] <= 0) {
      return bad_input("--box '" + box_text + "': expected three sizes > 0 (metres)");
    }
    mesh = make_box_mesh(Vector3d(v[0], v[1], v[2]));
  } else {
    auto m = load_mesh(model_path);
    if (!m) return bad_input(m.error().message);
    mesh = std::move(*m);
  }
  const TestedPoints kind = points_text == "all"    ? TestedPoints::kAllVertices
                            : points_text == "hull" ? TestedPoints::kConvexHull
                                                    : TestedPoints::kBoundingBox;
  auto points = tested_points(mesh, kind);
  if (!points) return bad_input(points.error().message);
  auto pose = scene::parse_pose(pose_text);
  if (!pose) return bad_input("--pose: " + pose.error().message);

  PlacementOptions options;
  options.mode = mode_text == "fast" ? PlacementMode::kFast : PlacementMode::kPaper;
  options.max_steps = max_steps;
  options.check_support = check_support;
  if (gravity_text != "screen") {
    if (!parse_numbers(gravity_text, 3, &v)) {
      return bad_input("--gravity '" + gravity_text + "': expected screen or x,y,z");
    }
    options.gravity.frame = GravityFrame::kCamera;
    options.gravity.direction = Vector3d(v[0], v[1], v[2]);
  }
  Result<PlacementSummary, PlacementError> result = fail(PlacementError::kInvalidArgument, "");
  if (!move_text.empty()) {
    if (!parse_numbers(move_text, 3, &v)) return bad_input("--move '" + move_text + "': expected x,y,z");
    result = move_on_depth(*collider, *points, *pose, Vector3d(v[0], v[1], v[2]),
                           Eigen::Quaterniond::Identity(), options);
  } else {
    result = drop_on_depth(*collider, *points, *pose, options);
  }
  if (!result) return bad_input(result.error().message);
  const PlacementSummary& s = *result;
  const Eigen::Quaterniond q(s.T_camera_object.linear());
  const Vector3d t = s.T_camera_object.translation();
  if (!json) {
    std::printf("%s after %d steps, %llu queries, %.3f ms: pose %s (%s)\n", to_string(s.status), s.steps(),
                static_cast<unsigned long long>(s.queries()), s.ms, scene::format_pose(s.T_camera_object).c_str(),
                s.message.c_str());
    return 0;
  }
  std::printf("{\"status\":\"%s\",\"pose\":[%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g],\"contacts\":[", to_string(s.status),
              t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
  for (std::size_t i = 0; i < s.contacts_camera_m.size(); ++i) {
    const Vector3d& c = s.contacts_camera_m[i];
    std::printf("%s[%.9g,%.9g,%.9g]", i ? "," : "", c.x(), c.y(), c.z());
  }
  std::string message;
  for (char ch : s.message) {
    if (ch == '"' || ch == '\\') message += '\\';
    message += ch;
  }
  std::printf("],\"steps\":%d,\"queries\":%llu,\"ms\":%.4f,\"message\":\"%s\"}\n", s.steps(),
              static_cast<unsigned long long>(s.queries()), s.ms, message.c_str());
  return 0;
}

}  // namespace argraph::placement_solver

#include "commands.h"

#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include <Eigen/Geometry>

#include <argraph/calib/board.h>
#include <argraph/calib/intrinsics.h>
#include <argraph/calib/pointer.h>
#include <argraph/calib/point_files.h>
#include <argraph/calib/registration.h>
#include <argraph/calib/stereo.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::calibrator {

namespace {

constexpr int kOk = 0, kFailed = 1, kBadInput = 2;

std::string q(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    }
    else if (c == '\n') o += "\\n";
    else if (static_cast<unsigned char>(c) < 0x20) o += ' ';
    else o += c;
  }
  return o + "\"";
}

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

template <class It>
std::string arr(It begin, It end) {
  std::string o = "[";
  for (It it = begin; it != end; ++it) {
    if (it != begin) o += ',';
    o += num(*it);
  }
  return o + "]";
}

// Prints an error (JSON or text) and returns the exit code for its kind.
int report_error(bool json, const std::string& command, calib::Error code, const std::string& message) {
  const bool bad_input = code == calib::Error::kInvalidInput || code == calib::Error::kTooFewViews ||
                         code == calib::Error::kTooFewPoints || code == calib::Error::kBoardNotFound ||
                         code == calib::Error::kDegenerate || code == calib::Error::kIo ||
                         code == calib::Error::kParse;
  if (json)
    std::cout << "{\"command\":" << q(command) << ",\"ok\":false,\"error\":" << q(calib::to_string(code))
              << ",\"message\":" << q(message) << "}\n";
  std::cerr << "calibrator " << command << ": " << message << "\n";
  return bad_input ? kBadInput : kFailed;
}

std::string views_json(const calib::IntrinsicsSummary& s) {
  std::string o = "[";
  for (size_t i = 0; i < s.views.size(); ++i) {
    const auto& v = s.views[i];
    std::ostringstream e;
    e << (i ? "," : "") << "{\"source\":" << q(v.source) << ",\"points\":" << v.num_points << ",\"rms_px\":"
      << num(v.rms_px) << ",\"rejected\":" << (v.rejected ? "true" : "false");
    if (v.rejected) e << ",\"reason\":" << q(v.reason);
    e << "}";
    o += e.str();
  }
  return o + "]";
}

void print_views(const calib::IntrinsicsSummary& s) {
  for (const auto& v : s.views)
    std::printf("  %-50s %3d corners  RMS %.3f px%s%s\n", v.source.c_str(), v.num_points, v.rms_px,
                v.rejected ? "  REJECTED: " : "", v.rejected ? v.reason.c_str() : "");
}

std::string pairs_json(const calib::StereoSummary& s) {
  std::string o = "[";
  for (size_t i = 0; i < s.pairs.size(); ++i) {
    const auto& p = s.pairs[i];
    std::ostringstream e;
    e << (i ? "," : "") << "{\"left\":" << q(p.left_source) << ",\"right\":" << q(p.right_source)
      << ",\"points\":" << p.num_points << ",\"rms_px\":" << num(p.rms_px)
      << ",\"rejected\":" << (p.rejected ? "true" : "false");
    if (p.rejected) e << ",\"reason\":" << q(p.reason);
    e << "}";
    o += e.str();
  }
  return o + "]";
}

std::string failures_json(const std::vector<std::string>& f) {
  std::string o = "[";
  for (size_t i = 0; i < f.size(); ++i) {
    if (i) o += ',';
    o += q(f[i]);
  }
  return o + "]";
}

}  // namespace

int run_intrinsics(const IntrinsicsArgs& a) {
  const char* cmd = "intrinsics";
  auto board = calib::parse_board(a.board);
  if (!board) return report_error(a.json, cmd, board.error().code, board.error().message);
  const auto paths = calib::expand_glob(a.images);
  if (paths.empty()) return report_error(a.json, cmd, calib::Error::kIo, "no image matches '" + a.images + "'");
  std::vector<std::string> failures;
  auto views = calib::detect_board_in_files(paths, *board, {}, &failures);
  if (views.empty())
    return report_error(a.json, cmd, calib::Error::kBoardNotFound,
                        "no board found in any of the " + std::to_string(paths.size()) + " images matching '" +
                            a.images + "'");
  calib::IntrinsicsOptions o;
  o.min_views = a.min_views;
  o.max_rms_px = a.max_rms_px;
  o.rational_model = a.rational;
  auto r = calib::calibrate_intrinsics(views, o);
  if (!r) return report_error(a.json, cmd, r.error().code, r.error().message);
  scene::CameraFileFormat format = scene::CameraFileFormat::kArgraph;
  if (a.format == "ros")
    format = scene::CameraFileFormat::kRosCameraInfo;
  else if (a.format == "opencv")
    format = scene::CameraFileFormat::kOpenCv;
  else if (a.format != "argraph")
    return report_error(a.json, cmd, calib::Error::kInvalidInput,
                        "--format must be argraph, ros or opencv, not '" + a.format + "'");
  auto saved = calib::save_intrinsics(a.out, *r, format);
  const auto& c = r->camera;
  if (a.json) {
    std::cout << "{\"command\":\"intrinsics\",\"ok\":" << (saved ? "true" : "false")
              << ",\"written\":" << (saved ? q(a.out) : "null") << ",\"rms_px\":" << num(r->summary.rms_px)
              << ",\"meets_quality\":" << (r->summary.meets_quality ? "true" : "false") << ",\"width_px\":"
              << c.width_px << ",\"height_px\":" << c.height_px << ",\"fx\":" << num(c.fx()) << ",\"fy\":"
              << num(c.fy()) << ",\"cx\":" << num(c.cx()) << ",\"cy\":" << num(c.cy())
              << ",\"D\":" << arr(c.D.begin(), c.D.end()) << ",\"used_views\":" << r->summary.used_views
              << ",\"rejected_views\":" << r->summary.rejected_views << ",\"views\":" << views_json(r->summary)
              << ",\"images_without_board\":" << failures_json(failures)
              << ",\"termination\":" << q(r->summary.termination) << "}\n";
  } else {
    std::printf("intrinsics: %s\n", r->summary.termination.c_str());
    std::printf("  fx %.3f fy %.3f cx %.3f cy %.3f  D", c.fx(), c.fy(), c.cx(), c.cy());
    for (double d : c.D) std::printf(" %.6g", d);
    std::printf("\n");
    print_views(r->summary);
    for (const auto& f : failures) std::printf("  skipped: %s\n", f.c_str());
  }
  if (!saved) {
    std::cerr << "calibrator intrinsics: " << saved.error().message << "\n";
    return kFailed;
  }
  if (!a.json) std::printf("wrote %s\n", a.out.c_str());
  return kOk;
}

int run_stereo(const StereoArgs& a) {
  const char* cmd = "stereo";
  auto board = calib::parse_board(a.board);
  if (!board) return report_error(a.json, cmd, board.error().code, board.error().message);
  const auto lp = calib::expand_glob(a.left), rp = calib::expand_glob(a.right);
  if (lp.empty()) return report_error(a.json, cmd, calib::Error::kIo, "no image matches '" + a.left + "'");
  if (rp.empty()) return report_error(a.json, cmd, calib::Error::kIo, "no image matches '" + a.right + "'");
  std::vector<std::string> failures;
  auto pairs = calib::detect_stereo_pairs(lp, rp, *board, {}, &failures);
  if (!pairs) return report_error(a.json, cmd, pairs.error().code, pairs.error().message);
  calib::StereoOptions o;
  o.max_rms_px = a.max_rms_px;
  o.max_vertical_disparity_px = a.max_vertical_disparity_px;
  auto r = calib::calibrate_stereo(pairs->first, pairs->second, o);
  if (!r) return report_error(a.json, cmd, r.error().code, r.error().message);
  auto saved = calib::save_stereo(a.out, *r);
  const auto& s = r->summary;
  const auto& m = r->model;
  if (a.json) {
    std::cout << "{\"command\":\"stereo\",\"ok\":" << (saved ? "true" : "false")
              << ",\"written\":" << (saved ? q(a.out) : "null")
              << ",\"pairs_used\":" << s.pairs_used << ",\"pairs_rejected\":" << s.pairs_rejected
              << ",\"pairs\":" << pairs_json(s) << ",\"rms_px\":" << num(s.rms_px)
              << ",\"mean_vertical_disparity_px\":" << num(s.mean_vertical_disparity_px)
              << ",\"max_vertical_disparity_px\":" << num(s.max_vertical_disparity_px)
              << ",\"baseline_m\":" << num(m.baseline_m())
              << ",\"R_right_left\":" << arr(m.R_right_left.begin(), m.R_right_left.end())
              << ",\"t_right_left_m\":" << arr(m.t_right_left_m.begin(), m.t_right_left_m.end())
              << ",\"left_rms_px\":" << num(s.left.rms_px)
              << ",\"right_rms_px\":" << num(s.right.rms_px)
              << ",\"meets_quality\":" << (s.meets_quality ? "true" : "false")
              << ",\"pairs_skipped\":" << failures_json(failures)
              << ",\"termination\":" << q(s.termination) << "}\n";
  } else {
    std::printf("stereo: %s\n", s.termination.c_str());
    std::printf("  t_right_left_m %.5f %.5f %.5f\n", m.t_right_left_m[0], m.t_right_left_m[1], m.t_right_left_m[2]);
    std::printf("pairs:\n");
    for (const auto& p : s.pairs)
      std::printf("  %s + %s  %3d corners  RMS %.3f px%s%s\n", p.left_source.c_str(),
                  p.right_source.c_str(), p.num_points, p.rms_px, p.rejected ? "  REJECTED: " : "",
                  p.rejected ? p.reason.c_str() : "");
    std::printf("left camera:\n");
    print_views(s.left);
    std::printf("right camera:\n");
    print_views(s.right);
    for (const auto& f : failures) std::printf("  skipped: %s\n", f.c_str());
  }
  if (!saved) {
    std::cerr << "calibrator stereo: " << saved.error().message << "\n";
    return kFailed;
  }
  if (!a.json) std::printf("wrote %s\n", a.out.c_str());
  return kOk;
}

int run_register(const RegisterArgs& a) {
  const char* cmd = "register";
  auto cam = scene::read_camera_model(a.calibration);
  if (!cam) return report_error(a.json, cmd, calib::Error::kIo, cam.error().message);
  auto pts = calib::read_points3(a.model_points);
  if (!pts) return report_error(a.json, cmd, pts.error().code, pts.error().message);
  auto px = calib::read_points2(a.image_points);
  if (!px) return report_error(a.json, cmd, px.error().code, px.error().message);
  calib::RegistrationOptions o;
  if (a.solver == "epnp")
    o.solver = calib::MinimalSolver::kEpnp;
  else if (a.solver != "p3p")
    return report_error(a.json, cmd, calib::Error::kInvalidInput, "--solver must be p3p or epnp, not '" + a.solver + "'");
  o.ransac_threshold_px = a.threshold_px;
  o.final_inlier_threshold_px = std::max(o.final_inlier_threshold_px, a.threshold_px);
  auto r = calib::register_landmarks(*pts, *px, *cam, o);
  if (!r) return report_error(a.json, cmd, r.error().code, r.error().message);
  const auto& s = r->summary;
  Eigen::Matrix<double, 6, 1> sigma = r->covariance.diagonal().cwiseSqrt();
  if (a.json) {
    std::string inl = "[";
    for (size_t i = 0; i < r->inliers.size(); ++i) {
      if (i) inl += ',';
      inl += r->inliers[i] ? "true" : "false";
    }
    std::vector<double> cov(r->covariance.data(), r->covariance.data() + 36);
    std::cout << "{\"command\":\"register\",\"ok\":true,\"T_camera_object\":" << q(scene::format_pose(r->T_camera_object))
              << ",\"rms_px\":" << num(s.rms_px) << ",\"points\":" << s.num_points << ",\"inliers\":" << s.num_inliers
              << ",\"residuals_px\":" << arr(r->residuals_px.begin(), r->residuals_px.end())
              << ",\"inlier\":" << inl << "]"
              << ",\"covariance\":" << arr(cov.begin(), cov.end())
              << ",\"sigma_rot_rad\":" << arr(sigma.data(), sigma.data() + 3) << ",\"sigma_t_m\":"
              << arr(sigma.data() + 3, sigma.data() + 6) << ",\"termination\":" << q(s.termination) << "}\n";
  } else {
    std::printf("register: %s\n", s.termination.c_str());
    std::printf("  T_camera_object %s\n", scene::format_pose(r->T_camera_object).c_str());
    std::printf("  1-sigma rotation %.4f %.4f %.4f deg, translation %.5f %.5f %.5f m\n", sigma[0] * 180 / M_PI,
                sigma[1] * 180 / M_PI, sigma[2] * 180 / M_PI, sigma[3], sigma[4], sigma[5]);
    for (size_t i = 0; i < r->residuals_px.size(); ++i)
      std::printf("  point %2zu residual %.3f px%s\n", i, r->residuals_px[i], r->inliers[i] ? "" : "  (outlier)");
  }
  return kOk;
}

int run_pivot(const PivotArgs& a) {
  const char* cmd = "pivot";
  auto poses = calib::read_poses(a.poses);
  if (!poses) return report_error(a.json, cmd, poses.error().code, poses.error().message);
  calib::PivotOptions o;
  o.max_rms_m = a.max_rms_m;
  auto r = calib::calibrate_pivot(*poses, o);
  if (!r) return report_error(a.json, cmd, r.error().code, r.error().message);
  if (a.json) {
    std::cout << "{\"command\":\"pivot\",\"ok\":" << (r->meets_quality ? "true" : "false")
              << ",\"p_pointer_tip_m\":" << arr(r->p_pointer_tip_m.data(), r->p_pointer_tip_m.data() + 3)
              << ",\"p_world_pivot_m\":" << arr(r->p_world_pivot_m.data(), r->p_world_pivot_m.data() + 3)
              << ",\"rms_m\":" << num(r->rms_m) << ",\"poses\":" << poses->size()
              << ",\"rotation_spread_deg\":" << num(r->rotation_spread_deg)
              << ",\"residuals_m\":" << arr(r->residuals_m.begin(), r->residuals_m.end())
              << ",\"meets_quality\":" << (r->meets_quality ? "true" : "false")
              << ",\"termination\":" << q(r->termination) << "}\n";
  } else {
    std::printf("pivot: %s\n", r->termination.c_str());
    std::printf("  p_pointer_tip_m %.6f %.6f %.6f\n", r->p_pointer_tip_m.x(), r->p_pointer_tip_m.y(), r->p_pointer_tip_m.z());
    std::printf("  p_world_pivot_m %.6f %.6f %.6f\n", r->p_world_pivot_m.x(), r->p_world_pivot_m.y(), r->p_world_pivot_m.z());
  }
  if (!r->meets_quality) {
    std::cerr << "calibrator pivot: RMS " << r->rms_m << " m exceeds --max-rms-m " << a.max_rms_m << "\n";
    return kFailed;
  }
  return kOk;
}

int run_pointer_register(const PointerRegisterArgs& a) {
  const char* cmd = "pointer-register";
  auto obj = calib::read_points3(a.model_points);
  if (!obj) return report_error(a.json, cmd, obj.error().code, obj.error().message);
  auto world = calib::read_points3(a.touched_points);
  if (!world) return report_error(a.json, cmd, world.error().code, world.error().message);
  calib::PointRegistrationOptions o;
  if (a.method == "umeyama")
    o.method = calib::PointRegistrationMethod::kUmeyama;
  else if (a.method != "arun")
    return report_error(a.json, cmd, calib::Error::kInvalidInput, "--method must be arun or umeyama, not '" + a.method + "'");
  auto r = calib::register_points(*obj, *world, o);
  if (!r) return report_error(a.json, cmd, r.error().code, r.error().message);
  if (a.json) {
    std::cout << "{\"command\":\"pointer-register\",\"ok\":true,\"T_world_object\":" << q(scene::format_pose(r->T_world_object))
              << ",\"rms_m\":" << num(r->rms_m) << ",\"residuals_m\":" << arr(r->residuals_m.begin(), r->residuals_m.end())
              << "}\n";
  } else {
    std::printf("pointer-register: %zu landmarks, RMS %.6f m\n", obj->size(), r->rms_m);
    std::printf("  T_world_object %s\n", scene::format_pose(r->T_world_object).c_str());
  }
  return kOk;
}

}  // namespace argraph::calibrator

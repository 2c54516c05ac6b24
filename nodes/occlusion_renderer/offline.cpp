#include "offline.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <argraph/render/occlusion_renderer.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pfm.h>
#include <argraph/scene/pose.h>

namespace argraph::occlusion_node {

namespace {

using render::RenderError;

struct ObjectSpec {
  std::string model;
  scene::Pose T_camera_object;
  std::optional<std::array<float, 4>> color_rgba;
};

bool parse_floats(const std::string& text, std::vector<double>* out) {
  out->clear();
  const char* p = text.c_str();
  while (*p) {
    char* end = nullptr;
    const double v = std::strtod(p, &end);
    if (end == p) return false;
    out->push_back(v);
    p = end;
    if (*p == ',') ++p;
    else if (*p) return false;
  }
  return true;
}

// MODEL:POSE[:R,G,B]; MODEL may itself contain ':' (box:SX,SY,SZ).
Result<ObjectSpec, OfflineError> parse_object(const std::string& flag, const std::string& text) {
  auto bad = [&](const std::string& why) {
    return fail(OfflineError::kUsage, flag + " '" + text + "': " + why +
                                          " (expected MODEL:x,y,z,qx,qy,qz,qw[:r,g,b], metres, "
                                          "camera frame; MODEL a file or box:SX,SY,SZ)");
  };
  std::string rest = text;
  ObjectSpec spec;
  std::vector<double> nums;
  size_t colon = rest.rfind(':');
  if (colon == std::string::npos) return bad("no pose");
  if (parse_floats(rest.substr(colon + 1), &nums) && nums.size() == 3) {
    spec.color_rgba = std::array<float, 4>{float(nums[0]), float(nums[1]), float(nums[2]), 1.0f};
    rest = rest.substr(0, colon);
    colon = rest.rfind(':');
    if (colon == std::string::npos) return bad("no pose");
  }
  auto pose = scene::parse_pose(rest.substr(colon + 1));
  if (!pose) return bad(pose.error().message);
  spec.T_camera_object = *pose;
  spec.model = rest.substr(0, colon);
  if (spec.model.empty()) return bad("no model");
  return spec;
}

Result<scene::CameraModel, OfflineError> read_camera(const OfflineOptions& o,
                                                     std::optional<scene::MiddleburyCalib>* mb) {
  if (!o.middlebury_calib_path.empty()) {
    auto m = scene::read_middlebury_calib(o.middlebury_calib_path);
    if (!m) return fail(OfflineError::kInput, "--middlebury-calib: " + m.error().message);
    *mb = *m;
  }
  if (o.calibration_path.empty()) {
    if (*mb) return (*mb)->cam0;
    return fail(OfflineError::kUsage, "--calibration FILE is required");
  }
  auto cam = scene::read_camera_model(o.calibration_path);
  if (cam) return *cam;
  auto m = scene::read_middlebury_calib(o.calibration_path);  // a calib.txt as calibration
  if (m) {
    if (!*mb) *mb = *m;
    return m->cam0;
  }
  return fail(OfflineError::kInput, "--calibration: " + cam.error().message);
}

Result<cv::Mat, OfflineError> read_depth(const OfflineOptions& o, const scene::CameraModel& cam,
                                         const std::optional<scene::MiddleburyCalib>& mb) {
  if (o.depth_path.empty() && o.disparity_path.empty()) return cv::Mat();
  if (!o.depth_path.empty() && !o.disparity_path.empty())
    return fail(OfflineError::kUsage, "give --depth or --disparity, not both");
  const bool disparity = !o.disparity_path.empty();
  const std::string& path = disparity ? o.disparity_path : o.depth_path;
  auto pfm = scene::read_pfm(path);
  if (!pfm) return fail(OfflineError::kInput, std::string(disparity ? "--disparity" : "--depth") + ": " + pfm.error().message);
  cv::Mat m = *pfm;
  if (m.channels() != 1) return fail(OfflineError::kInput, "'" + path + "' must have one channel (Pf)");
  if (m.cols != cam.width_px || m.rows != cam.height_px)
    return fail(OfflineError::kInput, "'" + path + "' is " + std::to_string(m.cols) + "x" +
                                          std::to_string(m.rows) + ", the calibration says " +
                                          std::to_string(cam.width_px) + "x" + std::to_string(cam.height_px));
  if (!disparity) return m;
  const double f = cam.fx();
  const double baseline = mb ? mb->baseline_m : o.baseline_m;
  const double doffs = mb ? mb->doffs_px : o.doffs_px;
  if (!(baseline > 0))
    return fail(OfflineError::kUsage, "--disparity needs a baseline: --middlebury-calib calib.txt or --baseline-m");
  cv::Mat depth(m.size(), CV_32FC1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < m.rows; ++v)
    for (int u = 0; u < m.cols; ++u) {
      const float d = m.at<float>(v, u);
      const double s = double(d) + doffs;
      depth.at<float>(v, u) = (std::isfinite(d) && d > 0 && s > 0) ? float(f * baseline / s) : nan;
    }
  return depth;
}

}  // namespace

Result<void, OfflineError> run_offline(const OfflineOptions& o) {
  if (o.image_path.empty()) return fail(OfflineError::kUsage, "--image is required");
  if (o.out_path.empty()) return fail(OfflineError::kUsage, "--out is required");
  auto mode = render::parse_occlusion_mode(o.mode);
  if (!mode) return fail(OfflineError::kUsage, "--mode: " + mode.error().message);
  std::optional<scene::MiddleburyCalib> mb;
  auto cam = read_camera(o, &mb);
  if (!cam) return unexpected(cam.error());
  if (!std::filesystem::exists(o.image_path))
    return fail(OfflineError::kInput, "--image '" + o.image_path + "' does not exist");
  cv::Mat image = cv::imread(o.image_path, cv::IMREAD_COLOR);
  if (image.empty()) return fail(OfflineError::kInput, "--image '" + o.image_path + "' is not a readable image");
  if (image.cols != cam->width_px || image.rows != cam->height_px)
    return fail(OfflineError::kInput, "--image '" + o.image_path + "' is " + std::to_string(image.cols) +
                                          "x" + std::to_string(image.rows) + ", the calibration says " +
                                          std::to_string(cam->width_px) + "x" + std::to_string(cam->height_px));
  auto depth = read_depth(o, *cam, mb);
  if (!depth) return unexpected(depth.error());

  render::RendererOptions ro;
  ro.mode = *mode;
  ro.near_m = o.near_m;
  ro.far_m = o.far_m;
  // The image is taken in the calibration's own geometry: a calibration with distortion gets
  // the virtual layer warped to match (undistorted/rectified images come with D = 0).
  ro.intrinsics = render::Intrinsics::kDistorted;
  auto renderer = render::OcclusionRenderer::create(*cam, ro);
  if (!renderer) return fail(OfflineError::kRender, renderer.error().message);
  std::fprintf(stderr, "occlusion_renderer: %s\n", renderer->context_info().summary().c_str());

  auto add = [&](const std::string& flag, const std::string& text, ObjectSpec* spec) -> Result<render::ModelId, OfflineError> {
    auto s = parse_object(flag, text);
    if (!s) return unexpected(s.error());
    *spec = *s;
    auto model = render::load_model_spec(s->model);
    if (!model) return fail(OfflineError::kInput, flag + ": " + model.error().message);
    auto id = renderer->add_model(*model);
    if (!id) return fail(OfflineError::kInput, flag + ": " + id.error().message);
    return *id;
  };
  std::vector<render::VirtualObject> objects;
  std::vector<render::PhantomObject> phantoms;
  for (const auto& text : o.objects) {
    ObjectSpec spec;
    auto id = add("--object", text, &spec);
    if (!id) return unexpected(id.error());
    objects.push_back({*id, spec.T_camera_object, render::ParentFrame::kCamera, {}, spec.color_rgba});
  }
  for (const auto& text : o.phantoms) {
    ObjectSpec spec;
    auto id = add("--phantom", text, &spec);
    if (!id) return unexpected(id.error());
    phantoms.push_back({*id, spec.T_camera_object, render::ParentFrame::kCamera});
  }
  std::vector<float> mesh_vertices;  // every part of the mesh file, camera frame
  std::vector<std::uint32_t> mesh_indices;
  if (!o.mesh_path.empty()) {
    auto m = render::load_model(o.mesh_path);
    if (!m) return fail(OfflineError::kInput, "--mesh: " + m.error().message);
    for (const auto& part : m->parts) {
      const auto base = std::uint32_t(mesh_vertices.size() / 3);
      mesh_vertices.insert(mesh_vertices.end(), part.positions_m.begin(), part.positions_m.end());
      for (auto i : part.indices) mesh_indices.push_back(base + i);
    }
  }
  render::FrameInput in;
  in.image = image;
  in.depth_m = *depth;
  in.depth_mesh = {mesh_vertices, mesh_indices};
  in.objects = objects;
  in.phantoms = phantoms;
  render::OutputSelection sel{true, !o.key_out_path.empty(), !o.mask_out_path.empty()};
  render::FrameOutputs out;
  // The levels of detail are built in the background: the one frame uses them whatever the
  // timing.
  if (auto lod = renderer->wait_for_levels_of_detail(); !lod)
    return fail(OfflineError::kRender, lod.error().message);
  auto ok = renderer->render(in, sel, &out);
  if (!ok) return fail(OfflineError::kRender, ok.error().message);
  auto write = [](const std::string& flag, const std::string& path, const cv::Mat& m) -> Result<void, OfflineError> {
    bool written = false;
    try {
      written = cv::imwrite(path, m);
    } catch (const cv::Exception&) {
      written = false;
    }
    if (!written) return fail(OfflineError::kOutput, flag + " '" + path + "': cannot write the image");
    return {};
  };
  if (auto w = write("--out", o.out_path, out.composite); !w) return w;
  if (sel.key)
    if (auto w = write("--key-out", o.key_out_path, out.key); !w) return w;
  if (sel.mask)
    if (auto w = write("--mask-out", o.mask_out_path, out.mask); !w) return w;
  return {};
}

bool wants_offline(int argc, const char* const* argv) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], "--image") == 0 || std::strncmp(argv[i], "--image=", 8) == 0) return true;
  return false;
}

int run_offline_cli(int argc, char** argv) {
  OfflineOptions o;
  CLI::App app{"occlusion_renderer: draws virtual objects over an image, hidden by real surfaces"};
  app.add_option("--image", o.image_path, "camera image, in the geometry of --calibration (its distortion is applied to the virtual objects)")->required();
  app.add_option("--depth", o.depth_path, "depth map PFM, metres along z (inf/NaN unknown)");
  app.add_option("--disparity", o.disparity_path, "disparity PFM, pixels (inf/NaN unknown)");
  app.add_option("--middlebury-calib", o.middlebury_calib_path, "Middlebury calib.txt (f, baseline, doffs)");
  app.add_option("--baseline-m", o.baseline_m, "stereo baseline for --disparity without calib.txt");
  app.add_option("--doffs-px", o.doffs_px, "disparity offset for --disparity without calib.txt");
  app.add_option("--calibration", o.calibration_path, "camera file (argraph, ROS, OpenCV YAML) or calib.txt");
  app.add_option("--object", o.objects, "virtual object MODEL:x,y,z,qx,qy,qz,qw[:r,g,b] (camera frame, m)");
  app.add_option("--phantom", o.phantoms, "real object model MODEL:x,y,z,qx,qy,qz,qw (camera frame, m)");
  app.add_option("--mesh", o.mesh_path, "depth mesh OBJ/PLY in the camera frame (--mode mesh)");
  app.add_option("--mode", o.mode, "none|model|zbuffer|mesh|mixed")->capture_default_str();
  app.add_option("--near", o.near_m, "near clip, metres")->capture_default_str();
  app.add_option("--far", o.far_m, "far clip, metres")->capture_default_str();
  app.add_option("--out", o.out_path, "composite image")->required();
  app.add_option("--key-out", o.key_out_path, "key image (virtual objects on black)");
  app.add_option("--mask-out", o.mask_out_path, "mask image (255 = virtual)");
  CLI11_PARSE(app, argc, argv);
  auto ok = run_offline(o);
  if (!ok) {
    std::fprintf(stderr, "occlusion_renderer: %s\n", ok.error().message.c_str());
    return ok.error().code == OfflineError::kUsage ? 2 : 1;
  }
  return 0;
}

}  // namespace argraph::occlusion_node

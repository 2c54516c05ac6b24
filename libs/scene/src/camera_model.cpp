#include "argraph/scene/camera_model.h"

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include <opencv2/core.hpp>
#include <yaml-cpp/yaml.h>

namespace argraph::scene {

namespace {

using CamResult = Result<CameraModel, CalibError>;

std::string read_text(const std::string& path, bool* ok) {
  std::ifstream in(path, std::ios::binary);
  *ok = bool(in);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool is_opencv_storage(const std::string& text) {
  return text.rfind("%YAML:1.0", 0) == 0 || text.rfind("%YAML 1.0", 0) == 0 ||
         text.find("<opencv_storage>") != std::string::npos;
}

// Reads a list of doubles of a given length (0 = any) from a YAML node, or from a ROS-style
// {rows, cols, data} map.
Result<std::vector<double>, CalibError> yaml_doubles(const YAML::Node& parent, const char* key,
                                                     const std::string& path, std::size_t n,
                                                     bool required = true) {
  YAML::Node node = parent[key];
  if (!node) {
    if (!required) return std::vector<double>{};
    return fail(CalibError::kMissing, path + ": field '" + key + "' is missing");
  }
  if (node.IsMap() && node["data"]) node = node["data"];
  if (!node.IsSequence()) {
    return fail(CalibError::kParse, path + ": field '" + key + "' must be a list of numbers");
  }
  std::vector<double> v;
  try {
    for (const auto& x : node) v.push_back(x.as<double>());
  } catch (const YAML::Exception&) {
    return fail(CalibError::kParse, path + ": field '" + key + "' must hold numbers only");
  }
  if (n && v.size() != n) {
    return fail(CalibError::kParse, path + ": field '" + key + "' has " +
                                        std::to_string(v.size()) + " numbers; expected " +
                                        std::to_string(n));
  }
  return v;
}

template <class T>
Result<T, CalibError> yaml_scalar(const YAML::Node& parent, const char* key,
                                  const std::string& path, const T& fallback, bool required) {
  YAML::Node node = parent[key];
  if (!node) {
    if (required) return fail(CalibError::kMissing, path + ": field '" + key + "' is missing");
    return fallback;
  }
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    return fail(CalibError::kParse, path + ": field '" + key + "' has the wrong type");
  }
}

template <std::size_t N>
void copy_to(std::array<double, N>& dst, const std::vector<double>& src) {
  for (std::size_t i = 0; i < N && i < src.size(); ++i) dst[i] = src[i];
}

#define TRY_ASSIGN(var, expr)                          \
  auto var##_r = (expr);                               \
  if (!var##_r) return unexpected(var##_r.error());    \
  auto var = std::move(*var##_r)

CamResult camera_from_yaml(const YAML::Node& n, const std::string& path, bool ros) {
  CameraModel m;
  const char* kw = ros ? "image_width" : "width_px";
  const char* kh = ros ? "image_height" : "height_px";
  TRY_ASSIGN(w, yaml_scalar<int>(n, kw, path, 0, true));
  TRY_ASSIGN(h, yaml_scalar<int>(n, kh, path, 0, true));
  m.width_px = w;
  m.height_px = h;
  TRY_ASSIGN(name, yaml_scalar<std::string>(n, ros ? "camera_name" : "name", path, "", false));
  m.name = name;
  TRY_ASSIGN(frame, yaml_scalar<std::string>(n, "frame_id", path, m.name, false));
  m.frame_id = frame;
  TRY_ASSIGN(model, yaml_scalar<std::string>(n, "distortion_model", path, "plumb_bob", false));
  m.distortion_model = model;
  TRY_ASSIGN(K, yaml_doubles(n, ros ? "camera_matrix" : "K", path, 9));
  copy_to(m.K, K);
  TRY_ASSIGN(D, yaml_doubles(n, ros ? "distortion_coefficients" : "D", path, 0, false));
  m.D = D;
  TRY_ASSIGN(R, yaml_doubles(n, ros ? "rectification_matrix" : "R", path, 9, false));
  if (!R.empty()) copy_to(m.R, R);
  TRY_ASSIGN(P, yaml_doubles(n, ros ? "projection_matrix" : "P", path, 12, false));
  if (!P.empty()) copy_to(m.P, P);
  TRY_ASSIGN(rms, yaml_scalar<double>(n, "rms_px", path, -1.0, false));
  m.rms_px = rms;
  std::string why;
  if (!m.IsValid(&why)) return fail(CalibError::kInvalid, path + ": " + why);
  return m;
}

CamResult camera_from_opencv(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) {
      return fail(CalibError::kParse, path + ": OpenCV FileStorage could not parse the file");
    }
    CameraModel m;
    cv::Mat K, D;
    fs["camera_matrix"] >> K;
    if (K.empty()) fs["M1"] >> K;
    fs["distortion_coefficients"] >> D;
    if (D.empty()) fs["D1"] >> D;
    if (K.empty() || K.total() != 9) {
      return fail(CalibError::kMissing,
                  path + ": expected a 3x3 'camera_matrix' (OpenCV FileStorage)");
    }
    K.convertTo(K, CV_64F);
    for (int i = 0; i < 9; ++i) m.K[i] = K.at<double>(i / 3, i % 3);
    if (!D.empty()) {
      D.convertTo(D, CV_64F);
      D = D.reshape(1, 1);
      for (int i = 0; i < D.cols; ++i) m.D.push_back(D.at<double>(0, i));
    }
    if (m.D.size() > 5) m.distortion_model = "rational_polynomial";
    int w = 0, h = 0;
    if (!fs["image_width"].empty()) fs["image_width"] >> w;
    if (!fs["image_height"].empty()) fs["image_height"] >> h;
    if (w == 0 && !fs["width"].empty()) fs["width"] >> w;
    if (h == 0 && !fs["height"].empty()) fs["height"] >> h;
    if (w == 0 && h == 0) {
      // OpenCV's calibration sample writes no size; its principal point is near the centre.
      w = int(std::lround(2 * m.K[2]));
      h = int(std::lround(2 * m.K[5]));
    }
    m.width_px = w;
    m.height_px = h;
    if (!fs["avg_reprojection_error"].empty()) fs["avg_reprojection_error"] >> m.rms_px;
    std::string why;
    if (!m.IsValid(&why)) return fail(CalibError::kInvalid, path + ": " + why);
    return m;
  } catch (const cv::Exception& e) {
    return fail(CalibError::kParse, path + ": " + e.what());
  }
}

void emit_list(YAML::Emitter& out, const char* key, const double* v, std::size_t n) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (std::size_t i = 0; i < n; ++i) out << v[i];
  out << YAML::EndSeq;
}

void emit_camera(YAML::Emitter& out, const CameraModel& m) {
  out << YAML::Key << "name" << YAML::Value << m.name;
  out << YAML::Key << "frame_id" << YAML::Value << m.frame_id;
  out << YAML::Key << "width_px" << YAML::Value << m.width_px;
  out << YAML::Key << "height_px" << YAML::Value << m.height_px;
  out << YAML::Key << "distortion_model" << YAML::Value << m.distortion_model;
  emit_list(out, "K", m.K.data(), 9);
  emit_list(out, "D", m.D.data(), m.D.size());
  emit_list(out, "R", m.R.data(), 9);
  emit_list(out, "P", m.P.data(), 12);
  out << YAML::Key << "rms_px" << YAML::Value << m.rms_px;
}

void emit_ros_matrix(YAML::Emitter& out, const char* key, int rows, int cols, const double* v) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "rows" << YAML::Value << rows;
  out << YAML::Key << "cols" << YAML::Value << cols;
  emit_list(out, "data", v, std::size_t(rows) * cols);
  out << YAML::EndMap;
}

Result<void, CalibError> write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  if (!f) return fail(CalibError::kIo, "cannot create '" + path + "'");
  f << text;
  if (!f) return fail(CalibError::kIo, "writing '" + path + "' failed");
  return {};
}

}  // namespace

CameraModel CameraModel::pinhole(int width_px, int height_px, double fx, double fy, double cx,
                                 double cy) {
  CameraModel m;
  m.width_px = width_px;
  m.height_px = height_px;
  m.K = {fx, 0, cx, 0, fy, cy, 0, 0, 1};
  m.D = {0, 0, 0, 0, 0};
  m.P = {fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0};
  return m;
}

bool CameraModel::undistorted() const {
  for (double d : D) {
    if (d != 0) return false;
  }
  return true;
}

bool CameraModel::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (width_px <= 0 || height_px <= 0) {
    return bad("image size " + std::to_string(width_px) + "x" + std::to_string(height_px) +
               " must be positive");
  }
  for (double k : K) {
    if (!std::isfinite(k)) return bad("K holds a non-finite value");
  }
  for (double d : D) {
    if (!std::isfinite(d)) return bad("D holds a non-finite value");
  }
  if (fx() <= 0 || fy() <= 0) return bad("focal lengths fx, fy must be positive");
  if (distortion_model != "plumb_bob" && distortion_model != "rational_polynomial" &&
      distortion_model != "none") {
    return bad("distortion_model '" + distortion_model +
               "' unknown; expected plumb_bob or rational_polynomial");
  }
  return true;
}

double StereoModel::baseline_m() const {
  return std::sqrt(t_right_left_m[0] * t_right_left_m[0] + t_right_left_m[1] * t_right_left_m[1] +
                   t_right_left_m[2] * t_right_left_m[2]);
}

Result<CameraModel, CalibError> read_camera_model(const std::string& path) {
  bool ok = false;
  const std::string text = read_text(path, &ok);
  if (!ok) return fail(CalibError::kIo, "cannot open calibration file '" + path + "'");
  if (is_opencv_storage(text)) return camera_from_opencv(path);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return fail(CalibError::kParse, path + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap()) return fail(CalibError::kParse, path + ": expected a YAML map");
  if (root["format"]) {
    const std::string format = root["format"].as<std::string>("");
    if (format == "argraph.stereo/1" && root["left"]) {
      return camera_from_yaml(root["left"], path + " (left)", false);
    }
    if (format != "argraph.camera/1") {
      return fail(CalibError::kParse, path + ": format '" + format +
                                          "' unknown; expected argraph.camera/1");
    }
    return camera_from_yaml(root, path, false);
  }
  if (root["camera_matrix"]) return camera_from_yaml(root, path, true);
  return fail(CalibError::kParse,
              path + ": not a camera calibration: expected 'format: argraph.camera/1', a ROS "
                     "camera_info YAML (camera_matrix) or an OpenCV FileStorage file");
}

Result<void, CalibError> write_camera_model(const std::string& path, const CameraModel& m,
                                            CameraFileFormat format) {
  std::string why;
  if (!m.IsValid(&why)) return fail(CalibError::kInvalid, "refusing to write '" + path + "': " + why);
  if (format == CameraFileFormat::kOpenCv) {
    try {
      cv::FileStorage fs(path, cv::FileStorage::WRITE);
      if (!fs.isOpened()) return fail(CalibError::kIo, "cannot create '" + path + "'");
      fs << "image_width" << m.width_px << "image_height" << m.height_px;
      fs << "camera_matrix" << cv::Mat(3, 3, CV_64F, const_cast<double*>(m.K.data())).clone();
      fs << "distortion_coefficients"
         << cv::Mat(1, int(m.D.size()), CV_64F, const_cast<double*>(m.D.data())).clone();
      if (m.rms_px >= 0) fs << "avg_reprojection_error" << m.rms_px;
      return {};
    } catch (const cv::Exception& e) {
      return fail(CalibError::kIo, path + ": " + e.what());
    }
  }
  YAML::Emitter out;
  out << YAML::BeginMap;
  if (format == CameraFileFormat::kArgraph) {
    out << YAML::Key << "format" << YAML::Value << "argraph.camera/1";
    emit_camera(out, m);
  } else {
    out << YAML::Key << "image_width" << YAML::Value << m.width_px;
    out << YAML::Key << "image_height" << YAML::Value << m.height_px;
    out << YAML::Key << "camera_name" << YAML::Value << m.name;
    emit_ros_matrix(out, "camera_matrix", 3, 3, m.K.data());
    out << YAML::Key << "distortion_model" << YAML::Value << m.distortion_model;
    emit_ros_matrix(out, "distortion_coefficients", 1, int(m.D.size()), m.D.data());
    emit_ros_matrix(out, "rectification_matrix", 3, 3, m.R.data());
    emit_ros_matrix(out, "projection_matrix", 3, 4, m.P.data());
  }
  out << YAML::EndMap;
  return write_text(path, std::string(out.c_str()) + "\n");
}

Result<StereoModel, CalibError> read_stereo_model(const std::string& path) {
  bool ok = false;
  const std::string text = read_text(path, &ok);
  if (!ok) return fail(CalibError::kIo, "cannot open stereo calibration file '" + path + "'");
  StereoModel s;
  if (is_opencv_storage(text)) {
    try {
      cv::FileStorage fs(path, cv::FileStorage::READ);
      cv::Mat M1, D1, M2, D2, R, T;
      fs["M1"] >> M1; fs["D1"] >> D1; fs["M2"] >> M2; fs["D2"] >> D2; fs["R"] >> R; fs["T"] >> T;
      int w = 0, h = 0;
      if (!fs["image_width"].empty()) fs["image_width"] >> w;
      if (!fs["image_height"].empty()) fs["image_height"] >> h;
      if (M1.total() != 9 || M2.total() != 9 || R.total() != 9 || T.total() != 3) {
        return fail(CalibError::kMissing,
                    path + ": expected M1, D1, M2, D2 (3x3, 1xN), R (3x3) and T (3x1)");
      }
      if (w <= 0 || h <= 0) {
        return fail(CalibError::kMissing, path + ": expected image_width and image_height");
      }
      auto cam = [&](const cv::Mat& Mi, const cv::Mat& Di, const char* name) {
        cv::Mat K64, D64;
        Mi.convertTo(K64, CV_64F);
        CameraModel m;
        m.name = name;
        m.frame_id = std::string("camera_") + name;
        m.width_px = w;
        m.height_px = h;
        for (int i = 0; i < 9; ++i) m.K[i] = K64.at<double>(i / 3, i % 3);
        if (!Di.empty()) {
          Di.convertTo(D64, CV_64F);
          D64 = D64.reshape(1, 1);
          for (int i = 0; i < D64.cols; ++i) m.D.push_back(D64.at<double>(0, i));
        }
        return m;
      };
      s.left = cam(M1, D1, "left");
      s.right = cam(M2, D2, "right");
      cv::Mat R64, T64;
      R.convertTo(R64, CV_64F);
      T.convertTo(T64, CV_64F);
      for (int i = 0; i < 9; ++i) s.R_right_left[i] = R64.at<double>(i / 3, i % 3);
      for (int i = 0; i < 3; ++i) s.t_right_left_m[i] = T64.at<double>(i);
      return s;
    } catch (const cv::Exception& e) {
      return fail(CalibError::kParse, path + ": " + e.what());
    }
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return fail(CalibError::kParse, path + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap() || root["format"].as<std::string>("") != "argraph.stereo/1") {
    return fail(CalibError::kParse, path + ": expected 'format: argraph.stereo/1' or an OpenCV "
                                           "FileStorage file with M1 D1 M2 D2 R T");
  }
  if (!root["left"] || !root["right"]) {
    return fail(CalibError::kMissing, path + ": expected 'left:' and 'right:' camera sections");
  }
  TRY_ASSIGN(left, camera_from_yaml(root["left"], path + " (left)", false));
  TRY_ASSIGN(right, camera_from_yaml(root["right"], path + " (right)", false));
  TRY_ASSIGN(R, yaml_doubles(root, "R_right_left", path, 9));
  TRY_ASSIGN(t, yaml_doubles(root, "t_right_left_m", path, 3));
  TRY_ASSIGN(rms, yaml_scalar<double>(root, "rms_px", path, -1.0, false));
  s.left = left;
  s.right = right;
  copy_to(s.R_right_left, R);
  copy_to(s.t_right_left_m, t);
  s.rms_px = rms;
  return s;
}

Result<void, CalibError> write_stereo_model(const std::string& path, const StereoModel& s) {
  std::string why;
  if (!s.left.IsValid(&why) || !s.right.IsValid(&why)) {
    return fail(CalibError::kInvalid, "refusing to write '" + path + "': " + why);
  }
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << "argraph.stereo/1";
  out << YAML::Key << "left" << YAML::Value << YAML::BeginMap;
  emit_camera(out, s.left);
  out << YAML::EndMap;
  out << YAML::Key << "right" << YAML::Value << YAML::BeginMap;
  emit_camera(out, s.right);
  out << YAML::EndMap;
  emit_list(out, "R_right_left", s.R_right_left.data(), 9);
  emit_list(out, "t_right_left_m", s.t_right_left_m.data(), 3);
  out << YAML::Key << "rms_px" << YAML::Value << s.rms_px;
  out << YAML::EndMap;
  return write_text(path, std::string(out.c_str()) + "\n");
}

Result<MiddleburyCalib, CalibError> read_middlebury_calib(const std::string& path) {
  bool ok = false;
  const std::string text = read_text(path, &ok);
  if (!ok) return fail(CalibError::kIo, "cannot open Middlebury calib file '" + path + "'");
  std::map<std::string, std::string> kv;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    auto trim = [](std::string s) {
      const auto a = s.find_first_not_of(" \t\r");
      const auto b = s.find_last_not_of(" \t\r");
      return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
    };
    kv[trim(line.substr(0, eq))] = trim(line.substr(eq + 1));
  }
  auto matrix = [&](const char* key, std::array<double, 9>* K) -> Result<void, CalibError> {
    auto it = kv.find(key);
    if (it == kv.end()) return fail(CalibError::kMissing, path + ": '" + key + "=' is missing");
    std::string s = it->second;
    for (char& c : s) {
      if (c == '[' || c == ']' || c == ';' || c == ',') c = ' ';
    }
    std::istringstream in(s);
    for (int i = 0; i < 9; ++i) {
      if (!(in >> (*K)[i])) {
        return fail(CalibError::kParse,
                    path + ": '" + key + "' must be a 3x3 matrix like [f 0 cx; 0 f cy; 0 0 1]");
      }
    }
    return {};
  };
  auto number = [&](const char* key, double* v, bool required) -> Result<void, CalibError> {
    auto it = kv.find(key);
    if (it == kv.end()) {
      if (required) return fail(CalibError::kMissing, path + ": '" + key + "=' is missing");
      return {};
    }
    char* end = nullptr;
    *v = std::strtod(it->second.c_str(), &end);
    if (end == it->second.c_str()) {
      return fail(CalibError::kParse, path + ": '" + key + "' must be a number");
    }
    return {};
  };
  MiddleburyCalib c;
  double width = 0, height = 0, baseline_mm = 0, ndisp = 0;
  for (auto r : {matrix("cam0", &c.cam0.K), matrix("cam1", &c.cam1.K),
                 number("doffs", &c.doffs_px, true), number("baseline", &baseline_mm, true),
                 number("width", &width, true), number("height", &height, true),
                 number("ndisp", &ndisp, false)}) {
    if (!r) return unexpected(r.error());
  }
  c.baseline_m = baseline_mm / 1000.0;
  c.ndisp = int(ndisp);
  int i = 0;
  for (CameraModel* m : {&c.cam0, &c.cam1}) {
    m->name = i == 0 ? "left" : "right";
    m->frame_id = i == 0 ? "camera_left" : "camera_right";
    m->width_px = int(width);
    m->height_px = int(height);
    m->D = {0, 0, 0, 0, 0};
    m->P = {m->K[0], 0, m->K[2], i == 0 ? 0.0 : -m->K[0] * c.baseline_m,
            0, m->K[4], m->K[5], 0, 0, 0, 1, 0};
    std::string why;
    if (!m->IsValid(&why)) return fail(CalibError::kInvalid, path + ": " + why);
    ++i;
  }
  return c;
}

}  // namespace argraph::scene

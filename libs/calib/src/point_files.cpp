#include <argraph/calib/point_files.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <Eigen/Geometry>

namespace argraph::calib {

namespace {

// Calls fn(line_number, numbers, raw_line) for each non-empty line.
template <class Fn>
CalibResult<void> each_line(const std::string& path, Fn&& fn) {
  std::ifstream in(path);
  if (!in) return fail(Error::kIo, "cannot read " + path);
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::string clean = line;
    for (char& c : clean)
      if (c == ',' || c == '\t' || c == ';') c = ' ';
    std::istringstream ss(clean);
    std::vector<double> nums;
    std::string tok;
    while (ss >> tok) {
      char* end = nullptr;
      const double v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0' || !std::isfinite(v))
        return fail(Error::kParse, path + ":" + std::to_string(no) + ": '" + tok + "' is not a finite number");
      nums.push_back(v);
    }
    if (nums.empty()) continue;
    if (auto r = fn(no, nums, line); !r) return r;
  }
  return {};
}

template <int N>
CalibResult<std::vector<Eigen::Matrix<double, N, 1>>> read_points(const std::string& path, const char* what) {
  std::vector<Eigen::Matrix<double, N, 1>> out;
  auto r = each_line(path, [&](int no, const std::vector<double>& v, const std::string&) -> CalibResult<void> {
    if (static_cast<int>(v.size()) != N)
      return fail(Error::kParse, path + ":" + std::to_string(no) + ": expected " + what + ", got " +
                                     std::to_string(v.size()) + " numbers");
    Eigen::Matrix<double, N, 1> p;
    for (int i = 0; i < N; ++i) p(i) = v[static_cast<size_t>(i)];
    out.push_back(p);
    return {};
  });
  if (!r) return fail(r.error().code, r.error().message);
  return out;
}

}  // namespace

CalibResult<std::vector<Eigen::Vector3d>> read_points3(const std::string& path) {
  return read_points<3>(path, "3 numbers (x y z, metres)");
}

CalibResult<std::vector<Eigen::Vector2d>> read_points2(const std::string& path) {
  return read_points<2>(path, "2 numbers (u v, pixels)");
}

CalibResult<std::vector<scene::Pose>> read_poses(const std::string& path) {
  std::vector<scene::Pose> out;
  auto r = each_line(path, [&](int no, const std::vector<double>& v, const std::string&) -> CalibResult<void> {
    if (v.size() != 7)
      return fail(Error::kParse, path + ":" + std::to_string(no) + ": expected a pose x,y,z,qx,qy,qz,qw, got " +
                                     std::to_string(v.size()) + " numbers");
    Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (q.norm() < 1e-12) return fail(Error::kParse, path + ":" + std::to_string(no) + ": zero quaternion");
    scene::Pose T = scene::Pose::Identity();
    T.linear() = q.normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    out.push_back(T);
    return {};
  });
  if (!r) return fail(r.error().code, r.error().message);
  return out;
}

CalibResult<std::vector<StampedPose>> read_pose_stream(const std::string& path) {
  std::ifstream in(path);
  if (!in) return fail(Error::kIo, "cannot read " + path);
  std::vector<StampedPose> out;
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    if (line.rfind("stamp", 0) == 0) continue;  // header
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string item;
    while (std::getline(ss, item, ',')) {
      const auto a = item.find_first_not_of(" \t\r"), b = item.find_last_not_of(" \t\r");
      f.push_back(a == std::string::npos ? "" : item.substr(a, b - a + 1));
    }
    const std::string where = path + ":" + std::to_string(no) + ": ";
    if (f.size() != 9) return fail(Error::kParse, where + "expected stamp_ns,child_frame,x,y,z,qx,qy,qz,qw");
    StampedPose p;
    char* end = nullptr;
    p.stamp_ns = std::strtoll(f[0].c_str(), &end, 10);
    if (f[0].empty() || *end != '\0') return fail(Error::kParse, where + "stamp_ns '" + f[0] + "' is not an integer");
    if (f[1].empty()) return fail(Error::kParse, where + "empty child_frame");
    p.child_frame = f[1];
    double v[7];
    for (int i = 0; i < 7; ++i) {
      v[i] = std::strtod(f[static_cast<size_t>(i + 2)].c_str(), &end);
      if (f[static_cast<size_t>(i + 2)].empty() || *end != '\0' || !std::isfinite(v[i]))
        return fail(Error::kParse, where + "'" + f[static_cast<size_t>(i + 2)] + "' is not a finite number");
    }
    Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (q.norm() < 1e-12) return fail(Error::kParse, where + "zero quaternion");
    p.T_world_child.linear() = q.normalized().toRotationMatrix();
    p.T_world_child.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    if (!out.empty() && p.stamp_ns < out.back().stamp_ns)
      return fail(Error::kParse, where + "stamp_ns goes back in time");
    out.push_back(p);
  }
  return out;
}

}  // namespace argraph::calib

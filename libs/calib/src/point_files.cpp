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

}  // namespace argraph::calib

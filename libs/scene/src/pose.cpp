#include "argraph/scene/pose.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace argraph::scene {

Result<Pose, PoseError> parse_pose(std::string_view text) {
  std::vector<double> v;
  std::string s(text);
  std::size_t start = 0;
  while (start <= s.size()) {
    std::size_t comma = s.find(',', start);
    std::string item = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    double x = std::strtod(item.c_str(), &end);
    while (end && *end == ' ') ++end;
    if (item.find_first_not_of(' ') == std::string::npos || !end || *end != '\0' || !std::isfinite(x)) {
      return fail(PoseError::kParse, "pose '" + s + "': '" + item +
                                         "' is not a number; expected x,y,z,qx,qy,qz,qw");
    }
    v.push_back(x);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (v.size() != 7) {
    return fail(PoseError::kParse, "pose '" + s + "' has " + std::to_string(v.size()) +
                                       " numbers; expected 7: x,y,z,qx,qy,qz,qw (metres)");
  }
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  if (q.norm() < 1e-12) {
    return fail(PoseError::kParse, "pose '" + s + "' has a zero quaternion");
  }
  q.normalize();
  Pose pose = Pose::Identity();
  pose.linear() = q.toRotationMatrix();
  pose.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return pose;
}

std::string format_pose(const Pose& pose) {
  Eigen::Quaterniond q(pose.rotation());
  const Eigen::Vector3d t = pose.translation();
  char buf[256];
  std::snprintf(buf, sizeof buf, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g", t.x(), t.y(), t.z(),
                q.x(), q.y(), q.z(), q.w());
  return buf;
}

}  // namespace argraph::scene

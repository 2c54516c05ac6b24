#pragma once
// Rigid transforms. T_a_b maps points of frame b into frame a: p_a = R * p_b + t; translation
// in metres; quaternions Hamilton, stored/printed in the order x, y, z, w (as in msgs/).

#include <string>
#include <string_view>

#include <Eigen/Geometry>

#include <argraph/core/expected.h>

namespace argraph::scene {

using Pose = Eigen::Isometry3d;

enum class PoseError { kParse };

/// Parses "x,y,z,qx,qy,qz,qw" (metres; the quaternion is normalised; a zero quaternion is an
/// error). Spaces around numbers are allowed.
Result<Pose, PoseError> parse_pose(std::string_view text);
/// Formats as "x,y,z,qx,qy,qz,qw" with full precision.
std::string format_pose(const Pose& pose);

}  // namespace argraph::scene

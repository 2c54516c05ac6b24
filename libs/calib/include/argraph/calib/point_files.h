#pragma once
// Plain-text point and pose files for the calibrator tool and tests: one item per line,
// numbers separated by spaces and/or commas, '#' starts a comment, blank lines ignored.
//   3D points (metres):        x y z
//   pixels:                    u v          ((0,0) = centre of the top-left pixel)
//   poses T_a_b:               x,y,z,qx,qy,qz,qw   (scene::parse_pose; quaternion x y z w)
// Errors (kIo, kParse) name the file and the 1-based line. Thread-safe.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <argraph/calib/errors.h>
#include <argraph/scene/pose.h>

namespace argraph::calib {

CalibResult<std::vector<Eigen::Vector3d>> read_points3(const std::string& path);
CalibResult<std::vector<Eigen::Vector2d>> read_points2(const std::string& path);
CalibResult<std::vector<scene::Pose>> read_poses(const std::string& path);

/// One reading of an external 6-DOF tracker (the paper's magnetic tracker): T_world_child at
/// stamp_ns (ns since the Unix epoch, or since the start of the recording).
struct StampedPose {
  std::int64_t stamp_ns = 0;
  std::string child_frame;
  /// Frame the pose is given in; empty = the world frame (CSV recordings).
  std::string parent_frame;
  scene::Pose T_world_child = scene::Pose::Identity();
};

/// Reads a tracker recording as CSV: one reading per line, "stamp_ns,child_frame,x,y,z,qx,qy,
/// qz,qw"; '#' comments, blank lines and a header line starting with "stamp" are skipped.
/// Readings must be in time order. kIo, kParse (file and line).
CalibResult<std::vector<StampedPose>> read_pose_stream(const std::string& path);

}  // namespace argraph::calib

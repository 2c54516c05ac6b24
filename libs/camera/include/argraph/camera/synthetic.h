#pragma once
// The synthetic ground-truth scene behind the `synthetic:room` source: a room with a
// textured floor and walls, a table on four legs carrying ArUco markers (DICT_6X6_250),
// real objects (a crate on the floor, a box on the table), seen by a stereo rig that moves
// along an arc. Everything is made of axis-aligned boxes in the world frame (x east,
// y north, z up, metres), so true depth is exact (ray casting) and the images are rendered
// with libs/render (EGL; llvmpipe on CPU machines).
//
// Camera frames are optical (x right, y down, z forward); T_world_camera maps camera points
// into the world. The right camera sits baseline_m along the left camera's +x, with the
// same orientation (a rectified pair: disparity = fx * baseline / depth).
// Thread-safety: SyntheticRoom is a value; its const methods are thread-safe.

#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::camera {

struct RoomBox {
  std::string name;
  std::array<double, 3> min_m;  // world, metres
  std::array<double, 3> max_m;
  std::array<float, 4> color_rgba;
  bool real_object = false;  // a "real object" whose model the tracker may register
};

struct RoomMarker {
  int id = 0;              // DICT_6X6_250 id
  double size_m = 0.1;     // side of the black square (with its 1-cell border: 8/8 of it)
  std::array<double, 3> center_m;  // on the table top, world
  /// Corners in world, clockwise from top-left as ArUco orders them when seen from above
  /// with +y up in the image.
  std::array<std::array<double, 3>, 4> corners_m() const;
};

struct SyntheticRoom {
  std::vector<RoomBox> boxes;
  std::vector<RoomMarker> markers;
  scene::CameraModel left;   // 640x480, fx = fy = 500
  scene::CameraModel right;  // same intrinsics, P with Tx = -fx * baseline
  double baseline_m = 0.12;
  int frames = 120;          // length of the camera path (it loops)

  /// The default room.
  static SyntheticRoom make_default();
  /// Pose of the left camera at frame i (smooth arc around the table, looking at it).
  scene::Pose T_world_left(int frame) const;
  scene::Pose T_world_right(int frame) const;
  /// Exact depth (metres along the optical axis) seen by `camera` at T_world_camera,
  /// CV_32FC1; every pixel hits something inside the room.
  cv::Mat true_depth(const scene::CameraModel& camera, const scene::Pose& T_world_camera) const;
};

}  // namespace argraph::camera

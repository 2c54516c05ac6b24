#pragma once
// Depth-based collision queries (paper section 5): a point of a virtual object, in the camera
// frame, collides when its z is at or beyond the depth stored at its pixel; the space behind
// visible surfaces is taken to be solid.
//
// Camera: a distortion-free pinhole (the depth map is rectified), optical frame x right,
// y down, z forward, metres; pixel (0, 0) is the centre of the top-left pixel, so a point
// projects to pixel (round(u), round(v)). The depth map holds z (distance from the image
// plane, metres, CV_32FC1); NaN, +-inf and values <= 0 are unknown.
//
// Besides point queries, the collider answers conservative region queries from a min-depth
// pyramid (level l holds, per 2^l x 2^l tile, the nearest surface): "is every pixel of this
// rectangle farther than z_max?". Fast placement uses them to skip free space without ever
// skipping a surface, however thin.
//
// Thread-safety: queries only read the depth data but increment the query counters, so one
// collider must not be queried from several threads at once (make one per thread; copying is
// cheap relative to building, the pyramid is copied too).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/placement/mesh.h>
#include <argraph/scene/camera_model.h>

namespace argraph::placement {

/// Pinhole intrinsics of the (rectified) depth camera, pixels.
struct Pinhole {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width_px = 0, height_px = 0;

  /// From a camera model: its rectified projection P when set, else K; distortion ignored
  /// (depth maps are rectified).
  static Pinhole from(const scene::CameraModel& camera);
  /// Projects a camera-frame point (metres) to pixel coordinates; false when z <= 0.
  bool project(const Eigen::Vector3d& p_camera_m, Eigen::Vector2d* uv_px) const;
  /// The camera-frame point at pixel (u, v) with depth z_m.
  Eigen::Vector3d back_project(double u_px, double v_px, double z_m) const;
  /// True when pixel coordinates round to a pixel of the image.
  bool in_image(const Eigen::Vector2d& uv_px) const;
  bool IsValid(std::string* error) const;
};

/// How a point's depth is read from the map.
enum class DepthLookup {
  kNearest,   // the pixel the point rounds to (the paper)
  kBilinear,  // bilinear between the 4 surrounding pixels (nearest when one is unknown)
};

struct DepthColliderOptions {
  /// Unknown depth counts as free space (default: holes in a stereo map do not stop objects)
  /// or as solid (a cautious setting: objects never enter unmeasured regions).
  bool unknown_is_solid = false;
  /// Points projecting outside the image (or behind the camera) are free by default, so
  /// objects can leave the image; solid keeps them inside the field of view.
  bool off_image_is_solid = false;
  /// Depth lookup; kNearest is what the paper describes.
  DepthLookup lookup = DepthLookup::kNearest;
  bool IsValid(std::string* error) const;
};

/// A depth map plus camera, answering collision queries. Build with create().
class DepthCollider {
 public:
  /// Copies depth_m (CV_32FC1, camera.width_px x camera.height_px) and builds the pyramid.
  /// Fails with kInvalidArgument when the type or size does not match or intrinsics are bad.
  static Result<DepthCollider, PlacementError> create(const cv::Mat& depth_m,
                                                      const Pinhole& camera,
                                                      const DepthColliderOptions& options = {});

  /// True when the camera-frame point (metres) collides. Counts one point query.
  bool point_collides(const Eigen::Vector3d& p_camera_m) const;

  /// Conservative region test over pixel coordinates [u_min, u_max] x [v_min, v_max]: true
  /// only when every lookup a point inside could make is free for any z <= z_max_m.
  /// Counts one region query when it reads the pyramid (at most 4 tiles of one level).
  bool region_free(double u_min_px, double u_max_px, double v_min_px, double v_max_px,
                  double z_max_m) const;

  /// The depth a point at pixel coordinates (u, v) is compared with (metres; +inf unknown
  /// and free, -inf unknown and solid, NaN off-image). Does not count a query.
  double depth_at(double u_px, double v_px) const;

  const Pinhole& camera() const { return camera_; }
  const DepthColliderOptions& options() const { return options_; }
  std::uint64_t point_queries() const { return point_queries_; }
  std::uint64_t region_queries() const { return region_queries_; }
  /// Pyramid tiles read by region queries (1 to 4 each).
  std::uint64_t region_tile_reads() const { return region_tile_reads_; }
  void reset_counters() const { point_queries_ = region_queries_ = region_tile_reads_ = 0; }

 private:
  DepthCollider() = default;
  float level0(int x, int y) const { return levels_[0][static_cast<std::size_t>(y) * widths_[0] + x]; }

  Pinhole camera_;
  DepthColliderOptions options_;
  // levels_[l]: widths_[l] x heights_[l] tiles, row-major; level 0 = the depth map with
  // unknown mapped to +inf (free) or -inf (solid).
  std::vector<std::vector<float>> levels_;
  std::vector<int> widths_, heights_;
  mutable std::uint64_t point_queries_ = 0;
  mutable std::uint64_t region_queries_ = 0;
  mutable std::uint64_t region_tile_reads_ = 0;
};

}  // namespace argraph::placement

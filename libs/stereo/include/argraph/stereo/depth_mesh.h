#pragma once
// Depth-map mesh (Breen et al. 1996, 4.3): the depth map is tessellated on a regular pixel
// grid into triangles that never bridge a depth discontinuity, then decimated to a target
// triangle count (or error bound) so that it can be rendered like a registered model.
//
// Frames: vertices are in the optical frame of the camera the depth map belongs to (the
// rectified left camera), metres, x right, y down, z forward; a grid vertex at pixel (u, v)
// with depth z is ((u - cx) z / fx, (v - cy) z / fy, z). Triangles are counter-clockwise seen
// from the camera. Thread-safety: pure functions, no shared state.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>
#include <argraph/stereo/depth.h>
#include <argraph/stereo/stereo_error.h>

namespace argraph::stereo {

/// Pinhole intrinsics of the depth map's camera, pixels.
struct DepthIntrinsics {
  double fx_px = 0, fy_px = 0, cx_px = 0, cy_px = 0;
  static DepthIntrinsics from(const StereoGeometry& g) {
    return {g.focal_px, g.focal_px, g.cx_px, g.cy_px};
  }
  bool IsValid(std::string* error) const;
};

enum class DecimationMethod {
  kNone,           // the full tessellation
  kMeshopt,        // meshopt_simplify: edge collapse with quadric error, keeps topology
  kMeshoptSloppy,  // meshopt_simplifySloppy: vertex clustering, fast, may merge across gaps
  kGridSubsample,  // baseline: tessellate on a coarser grid sized for the target count
};

struct MeshOptions {
  // Tessellation grid step, pixels: 2 keeps detail at a quarter of the triangles of 1.
  int grid_step_px = 2;
  // An edge between two grid vertices is cut (its triangles dropped) when their depths
  // differ by more than this fraction of the nearer one: 5% separates objects a few cm
  // apart at 1 m but keeps surfaces slanted up to ~85 degrees at step 2.
  double max_depth_jump_ratio = 0.05;
  // Decimation: meshopt with locked borders measured best (lowest max depth error at equal
  // count, highest coverage) against meshopt unlocked, meshopt sloppy and a coarser grid;
  // it is also the slowest (~50-150 ms for 150k triangles here): grid_step_px 4 cuts that
  // by ~5x for a few % less coverage.
  DecimationMethod method = DecimationMethod::kMeshopt;
  // Triangles to decimate down to; 10k is what the renderer draws in ~0.5 ms here.
  int target_triangles = 10000;
  // Optional error bound, metres (meshopt stops at whichever of count or error comes first);
  // <= 0: no bound, the count decides.
  double target_error_m = 0.0;
  // meshopt only: keep the mesh's borders (the silhouettes at depth discontinuities and the
  // image border) in place, so decimation never moves an occluding edge. Measured (bench):
  // max depth error against the full tessellation 0.36 vs 1.7 m on cones, 0.6 vs 5.6 m on
  // Aloe 640x480 at 10k triangles, and the best coverage; it costs ~10% more time. When
  // the locked result is still over 1.2x the target (borders too long for it, e.g. 10k
  // triangles for a 1282x1110 map), the full mesh is simplified again without the lock.
  bool lock_border = true;
  bool IsValid(std::string* error) const;
};

struct DepthMesh {
  std::vector<float> vertices_m;       // x y z per vertex, metres
  std::vector<std::uint32_t> indices;  // 3 per triangle, CCW seen from the camera
  std::size_t triangle_count() const { return indices.size() / 3; }
  std::size_t vertex_count() const { return vertices_m.size() / 3; }
};

struct MeshSummary {
  std::size_t triangles_before = 0;  // full tessellation at grid_step_px
  std::size_t triangles_after = 0;
  double simplify_error_m = 0;       // meshopt's own error estimate (3-D distance), metres
  double tessellate_ms = 0;
  double decimate_ms = 0;
};

struct DepthMeshResult {
  DepthMesh mesh;
  MeshSummary summary;
};

/// Tessellates depth_m (CV_32FC1, metres; NaN, inf and <= 0 unknown) on a grid of step_px
/// without bridging discontinuities. Fails with kInvalidInput on a wrong type / options.
Result<DepthMesh, StereoError> tessellate_depth(const cv::Mat& depth_m,
                                                const DepthIntrinsics& intrinsics, int step_px,
                                                double max_depth_jump_ratio);

/// Tessellates and decimates as `options` say. An all-unknown depth map gives an empty mesh.
Result<DepthMeshResult, StereoError> build_depth_mesh(const cv::Mat& depth_m,
                                                      const DepthIntrinsics& intrinsics,
                                                      const MeshOptions& options = {});

/// Renders the mesh's depth (z, metres) into a CV_32FC1 image of `size` by software
/// rasterisation at pixel centres with a z-buffer (nearest wins); NaN where no triangle.
cv::Mat render_mesh_depth(const DepthMesh& mesh, const DepthIntrinsics& intrinsics,
                          cv::Size size);

/// Depth error of a mesh against the depth map it came from, over pixels known in both.
struct MeshDepthError {
  double max_error_m = 0;
  double p99_error_m = 0;
  double mean_error_m = 0;
  double max_relative_error = 0;  // max |z_mesh - z_map| / z_map
  double p99_relative_error = 0;
  double coverage = 0;  // share of the map's known pixels that the mesh covers
};
MeshDepthError measure_mesh_depth_error(const DepthMesh& mesh, const cv::Mat& depth_m,
                                        const DepthIntrinsics& intrinsics);
/// measure_mesh_depth_error(...).max_error_m alone (the same value, bit for bit), without
/// the per-pixel error lists and percentiles the full measure sorts: for a caller that only
/// reports the maximum (stereo_depth's /stereo/mesh max_error_m). 0 when no pixel is known
/// in both, or when depth_m is not a CV_32FC1 image.
double max_mesh_depth_error(const DepthMesh& mesh, const cv::Mat& depth_m,
                            const DepthIntrinsics& intrinsics);

/// Writes the mesh as binary little-endian PLY (float x y z, uchar-count uint32 faces).
Result<void, StereoError> write_ply(const std::string& path, const DepthMesh& mesh);

}  // namespace argraph::stereo

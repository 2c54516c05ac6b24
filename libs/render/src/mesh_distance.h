#pragma once
// Distances between a point and a triangle mesh (a uniform grid over the triangles), and a
// certified upper bound on the symmetric Hausdorff distance between two triangle meshes over
// one vertex array: what the levels of detail store as their geometric error.
//
// Positions are x y z floats per vertex (metres in the renderer, any unit here), indices 3 per
// triangle; both are borrowed and must outlive the objects that hold them. Every position must
// be finite (the caller checks). Not thread-safe: a query stamps the triangles it visits.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <glm/glm.hpp>

namespace argraph::render::detail {

/// The point of triangle (a, b, c) nearest to p; degenerate triangles (zero area) too.
glm::dvec3 closest_point_on_triangle(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b,
                                     const glm::dvec3& c);

struct Nearest {
  double distance = 0;         // to the nearest triangle
  std::uint32_t triangle = 0;  // which (index / 3 into the indices)
};

/// A uniform grid of cells holding the triangles whose bounding boxes they overlap; cells
/// are about 0.8 mean edge lengths wide (50k-triangle sphere: 20 % faster than 1.5, 0.5 and 3
/// slower), at most 8 cells per triangle in all.
class TriangleGrid {
 public:
  /// indices must be non-empty, 3 per triangle, in range (the caller checks).
  TriangleGrid(std::span<const float> positions, std::span<const std::uint32_t> indices);

  /// The nearest triangle to p. `hint` is a triangle to start from (its distance bounds the
  /// search, so a nearby one makes the query cheap); kNoHint searches from scratch.
  static constexpr std::uint32_t kNoHint = 0xffffffffu;
  Nearest nearest(const glm::dvec3& p, std::uint32_t hint = kNoHint);

  /// Distance from p to one triangle.
  double distance_to(const glm::dvec3& p, std::uint32_t triangle) const;

  /// The sine of the largest angle between unit vector n and the normals of the triangles
  /// whose boxes overlap [lo, hi]; 1 when one of them is degenerate, faces away from n, or
  /// has an edge not shared by exactly two triangles (by position): there the nearest-point
  /// directions are not within the face normals' cone.
  double max_sine_to(const glm::dvec3& n, const glm::dvec3& lo, const glm::dvec3& hi);

  /// Whether the gridded mesh has a triangle on the positions of vertices (i0, i1, i2) (in
  /// any order; vertices with equal positions are one): its distance is 0 everywhere.
  bool has_triangle(std::uint32_t i0, std::uint32_t i1, std::uint32_t i2) const;

  std::size_t triangle_count() const { return tri_.size(); }

 private:
  struct Tri {
    glm::dvec3 a, b, c;
    glm::dvec3 lo, hi;       // bounding box
    glm::dvec3 normal{0.0};  // unit; 0 when degenerate or on an open/non-manifold edge
  };
  std::vector<Tri> tri_;
  glm::dvec3 origin_{0.0};                 // lower corner of cell (0, 0, 0)
  double cell_ = 1;                        // cell width
  glm::ivec3 dims_{1};                     // cells per axis
  std::vector<std::uint32_t> cell_start_;  // CSR: triangles of cell k at [start[k], start[k+1])
  std::vector<std::uint32_t> cell_tris_;
  std::vector<std::uint32_t> same_;  // per vertex: the first vertex with its position
  std::vector<std::array<std::uint32_t, 3>> keys_;  // triangles as sorted same_ ids, sorted
  std::vector<std::uint32_t> stamp_;                // per triangle: the query that last tested it
  std::uint32_t query_ = 0;

  glm::ivec3 cell_of(const glm::dvec3& p) const;  // clamped into the grid
  std::size_t linear(int x, int y, int z) const;  // index of cell (x, y, z)
  void begin_query();                             // a fresh stamp for the triangles it visits
};

struct HausdorffOptions {
  // Relative tolerance: the bound is refined until it is within this fraction of the largest
  // distance found (the true distance lies between the two).
  double tolerance = 0.05;
  // Absolute tolerance (same unit as the positions): no refinement below it.
  double absolute_tolerance = 1e-7;
  // Subdivision depth limit per triangle (4^depth sub-triangles at most); the bound stays
  // an upper bound when it is reached, only looser.
  int max_depth = 12;
};

/// An upper bound on the symmetric Hausdorff distance between the surfaces of meshes a and b
/// (the largest distance from a point of either surface to the other surface), within
/// options.tolerance of the true value when the depth limit is not reached. `start` is a
/// value the result may not go below (0, or a known lower bound such as the simplifier's
/// estimate: a value above the truth is kept, so the result stays an upper bound).
///
/// How: the distance to the other surface is 1-Lipschitz, and convex over a triangle for
/// one triangle of the other surface, so a triangle's largest distance is at most
/// min over candidate triangles t of max over its corners of the distance to t. Triangles
/// whose bound exceeds the largest distance found so far are split in four until the bound
/// and the corners' distances meet within the tolerance (branch and bound).
double hausdorff_bound(std::span<const float> positions, std::span<const std::uint32_t> a,
                       std::span<const std::uint32_t> b, const HausdorffOptions& options = {},
                       double start = 0);

/// Where a bound computation stands (passed through both directions of one pair).
struct HausdorffState {
  double bound = 0;  // upper bound so far (never lowered; may start at a hint)
  double lower = 0;  // largest distance measured at a point: a lower bound of the truth
};

/// Unit normal of triangle (a, b, c) (counter-clockwise), or 0 when degenerate.
glm::dvec3 triangle_normal(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c);

/// The directed part: raises state.bound to an upper bound on the largest distance from a
/// point of the surface of `from` to the surface gridded in `to`.
void directed_hausdorff_bound(std::span<const float> positions, std::span<const std::uint32_t> from,
                              TriangleGrid& to, const HausdorffOptions& options,
                              HausdorffState& state);

}  // namespace argraph::render::detail

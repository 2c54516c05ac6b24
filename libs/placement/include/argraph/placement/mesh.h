#pragma once
// Triangle meshes of virtual and real objects, and the points of a virtual object that the
// depth-based collision test checks (paper section 5: bounding-box vertices; convex-hull or
// all vertices also possible).
//
// Frames and units: vertices are in the object's own frame, metres. Thread-safety: free
// functions without shared state; a Mesh is a plain value. Failures come back as
// Result<..., PlacementError> with a message naming the input.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <argraph/core/expected.h>

namespace argraph::placement {

/// Error codes of libs/placement.
enum class PlacementError {
  kInvalidArgument,  // an option or input is out of range (message names it)
  kIo,               // a file cannot be opened or read
  kFormat,           // a file was read but holds no usable mesh
  kBackend,          // qhull or FCL reported an error
};

/// An indexed triangle mesh in the object frame (metres). Triangles index vertices_m,
/// counter-clockwise seen from outside.
struct Mesh {
  std::vector<Eigen::Vector3d> vertices_m;
  std::vector<std::array<int, 3>> triangles;
};

/// An axis-aligned box of size_m (x, y, z extents, metres) centred at the object origin. Each
/// face is split into `subdivisions` x `subdivisions` quads (>= 1; 1 gives the 8-vertex box),
/// with vertices shared along edges: (n+1)^3 - (n-1)^3 vertices for n subdivisions.
Mesh make_box_mesh(const Eigen::Vector3d& size_m, int subdivisions = 1);

/// Loads every mesh of a model file (OBJ, PLY, STL, glTF/GLB, ... through assimp), applying
/// the node transforms, into one mesh; units as stored in the file (taken as metres).
/// Fails with kIo (unreadable) or kFormat (no triangles).
Result<Mesh, PlacementError> load_mesh(const std::string& path);

/// Which vertices of the object the depth-based test checks.
enum class TestedPoints {
  kBoundingBox,  // the 8 corners of the axis-aligned bounding box in the object frame (paper)
  kConvexHull,   // the vertices of the convex hull (qhull); points on hull faces are dropped
  kAllVertices,  // every vertex, duplicates (closer than 1e-9 m) removed
};

/// The points of `mesh` (object frame, metres) for `kind`. Fails with kInvalidArgument on an
/// empty mesh, kBackend when qhull fails (e.g. all points coplanar: then use kBoundingBox).
Result<std::vector<Eigen::Vector3d>, PlacementError> tested_points(const Mesh& mesh,
                                                                   TestedPoints kind);

/// "bbox", "hull", "all".
const char* to_string(TestedPoints kind);

}  // namespace argraph::placement

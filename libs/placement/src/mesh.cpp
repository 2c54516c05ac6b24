#include "argraph/placement/mesh.h"

#include <algorithm>
#include <cmath>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

namespace argraph::placement {

Mesh make_box_mesh(const Eigen::Vector3d& size_m, int subdivisions) {
  const int n = std::max(1, subdivisions);
  const int g = n + 1;
  Mesh mesh;
  std::vector<int> id(static_cast<std::size_t>(g) * g * g, -1);
  auto vertex = [&](int i, int j, int k) {
    int& v = id[(static_cast<std::size_t>(i) * g + j) * g + k];
    if (v < 0) {
      v = static_cast<int>(mesh.vertices_m.size());
      const Eigen::Vector3d f(double(i) / n - 0.5, double(j) / n - 0.5, double(k) / n - 0.5);
      mesh.vertices_m.push_back(f.cwiseProduct(size_m));
    }
    return v;
  };
  for (int d = 0; d < 3; ++d) {
    const int d1 = (d + 1) % 3, d2 = (d + 2) % 3;
    for (int side : {0, n}) {
      for (int a = 0; a < n; ++a) {
        for (int b = 0; b < n; ++b) {
          int q[4];
          const int corners[4][2] = {{a, b}, {a + 1, b}, {a + 1, b + 1}, {a, b + 1}};
          for (int c = 0; c < 4; ++c) {
            int ijk[3];
            ijk[d] = side;
            ijk[d1] = corners[c][0];
            ijk[d2] = corners[c][1];
            q[c] = vertex(ijk[0], ijk[1], ijk[2]);
          }
          // e_d1 x e_d2 = e_d: counter-clockwise seen from +d; reversed on the -d side.
          if (side == n) {
            mesh.triangles.push_back({q[0], q[1], q[2]});
            mesh.triangles.push_back({q[0], q[2], q[3]});
          } else {
            mesh.triangles.push_back({q[0], q[2], q[1]});
            mesh.triangles.push_back({q[0], q[3], q[2]});
          }
        }
      }
    }
  }
  return mesh;
}

Result<Mesh, PlacementError> load_mesh(const std::string& path) {
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices);
  if (!scene) {
    return fail(PlacementError::kIo, "model '" + path + "': " + importer.GetErrorString());
  }
  Mesh mesh;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* am = scene->mMeshes[m];
    const int base = static_cast<int>(mesh.vertices_m.size());
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      mesh.vertices_m.emplace_back(am->mVertices[v].x, am->mVertices[v].y, am->mVertices[v].z);
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      mesh.triangles.push_back({base + static_cast<int>(face.mIndices[0]),
                                base + static_cast<int>(face.mIndices[1]),
                                base + static_cast<int>(face.mIndices[2])});
    }
  }
  if (mesh.triangles.empty()) {
    return fail(PlacementError::kFormat, "model '" + path + "' holds no triangles");
  }
  return mesh;
}

const char* to_string(TestedPoints kind) {
  switch (kind) {
    case TestedPoints::kBoundingBox: return "bbox";
    case TestedPoints::kConvexHull: return "hull";
    case TestedPoints::kAllVertices: return "all";
  }
  return "unknown";
}

// Defined in hull.cpp (qhull).
Result<std::vector<Eigen::Vector3d>, PlacementError> convex_hull_vertices(
    const std::vector<Eigen::Vector3d>& points);

Result<std::vector<Eigen::Vector3d>, PlacementError> tested_points(const Mesh& mesh,
                                                                   TestedPoints kind) {
  if (mesh.vertices_m.empty()) {
    return fail(PlacementError::kInvalidArgument, "tested points: the mesh has no vertices");
  }
  for (const auto& v : mesh.vertices_m) {
    if (!v.allFinite()) return fail(PlacementError::kInvalidArgument, "tested points: a vertex is not finite");
  }
  switch (kind) {
    case TestedPoints::kBoundingBox: {
      Eigen::Vector3d lo = mesh.vertices_m.front(), hi = lo;
      for (const auto& v : mesh.vertices_m) {
        lo = lo.cwiseMin(v);
        hi = hi.cwiseMax(v);
      }
      std::vector<Eigen::Vector3d> out;
      for (int c = 0; c < 8; ++c) {
        out.emplace_back((c & 1) ? hi.x() : lo.x(), (c & 2) ? hi.y() : lo.y(), (c & 4) ? hi.z() : lo.z());
      }
      return out;
    }
    case TestedPoints::kConvexHull:
      return convex_hull_vertices(mesh.vertices_m);
    case TestedPoints::kAllVertices: {
      std::vector<Eigen::Vector3d> v = mesh.vertices_m;
      std::sort(v.begin(), v.end(), [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
        return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
      });
      std::vector<Eigen::Vector3d> out;
      for (const auto& p : v) {
        if (out.empty() || (out.back() - p).norm() > 1e-9) out.push_back(p);
      }
      return out;
    }
  }
  return fail(PlacementError::kInvalidArgument, "tested points: unknown kind");
}

}  // namespace argraph::placement

// Convex-hull vertices with qhull (reentrant API). Kept apart so that only this unit sees
// qhull's macros.
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Core>

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

#include "argraph/placement/mesh.h"

namespace argraph::placement {

Result<std::vector<Eigen::Vector3d>, PlacementError> convex_hull_vertices(
    const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 4) {
    return fail(PlacementError::kInvalidArgument,
                "convex hull: " + std::to_string(points.size()) + " points; expected at least 4");
  }
  std::vector<coordT> coords;
  coords.reserve(points.size() * 3);
  for (const auto& p : points) coords.insert(coords.end(), {p.x(), p.y(), p.z()});
  char* err_text = nullptr;
  std::size_t err_len = 0;
  FILE* err = open_memstream(&err_text, &err_len);
  qhT qh_storage;
  qhT* qh = &qh_storage;
  qh_zero(qh, err);
  char flags[] = "qhull Qt";
  const int code = qh_new_qhull(qh, 3, static_cast<int>(points.size()), coords.data(), False, flags,
                                nullptr, err);
  std::vector<Eigen::Vector3d> out;
  if (code == 0) {
    vertexT* vertex;
    FORALLvertices {
      const int id = qh_pointid(qh, vertex->point);
      if (id >= 0 && id < static_cast<int>(points.size())) out.push_back(points[static_cast<std::size_t>(id)]);
    }
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  std::fclose(err);
  std::string message = err_text ? std::string(err_text, err_len) : std::string();
  std::free(err_text);
  if (code != 0 || out.empty()) {
    return fail(PlacementError::kBackend,
                "convex hull: qhull failed (code " + std::to_string(code) + "): " +
                    message.substr(0, 300));
  }
  return out;
}

}  // namespace argraph::placement

// Levels of detail: meshoptimizer simplifies, mesh_distance measures.
#include <argraph/render/level_of_detail.h>

#include <cmath>

#include <meshoptimizer.h>

#include "mesh_distance.h"

namespace argraph::render {

bool LodOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (!(triangle_ratio > 0 && triangle_ratio < 1))
    return bad("LodOptions::triangle_ratio " + std::to_string(triangle_ratio) +
               ": expected (0, 1)");
  if (!(min_reduction > 0 && min_reduction <= 1))
    return bad("LodOptions::min_reduction " + std::to_string(min_reduction) + ": expected (0, 1]");
  if (!(measure_tolerance > 0) || !std::isfinite(measure_tolerance))
    return bad("LodOptions::measure_tolerance " + std::to_string(measure_tolerance) +
               ": expected > 0");
  if (min_triangles < 1) return bad("LodOptions::min_triangles must be >= 1");
  return true;
}

RenderResult<LevelsOfDetail> build_levels_of_detail(std::span<const float> positions_m,
                                                    std::span<const std::uint32_t> indices,
                                                    const LodOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(RenderError::kInvalidArgument, why);
  if (positions_m.size() % 3 != 0)
    return fail(RenderError::kModel, "positions: " + std::to_string(positions_m.size()) +
                                         " floats, expected 3 per vertex");
  if (indices.size() % 3 != 0)
    return fail(RenderError::kModel,
                "indices: " + std::to_string(indices.size()) + ", expected 3 per triangle");
  const size_t nv = positions_m.size() / 3;
  for (size_t i = 0; i < positions_m.size(); ++i)
    if (!std::isfinite(positions_m[i]))
      return fail(RenderError::kModel,
                  "vertex " + std::to_string(i / 3) +
                      " has a non-finite coordinate; expected finite positions");
  for (const auto i : indices)
    if (i >= nv)
      return fail(RenderError::kModel, "index " + std::to_string(i) + " out of range (" +
                                           std::to_string(nv) + " vertices)");
  LevelsOfDetail out;
  out.indices.resize(indices.size());
  meshopt_optimizeVertexCache(out.indices.data(), indices.data(), indices.size(), nv);
  out.levels.push_back({0, indices.size(), 0.0, 0.0});
  const size_t triangles = indices.size() / 3;
  if (triangles < options.min_source_triangles || triangles == 0) return out;

  const float scale = meshopt_simplifyScale(positions_m.data(), nv, 3 * sizeof(float));
  detail::TriangleGrid full_grid(positions_m, indices);
  detail::HausdorffOptions measure;
  measure.tolerance = options.measure_tolerance;
  measure.absolute_tolerance = 1e-6 * double(scale);
  std::vector<std::uint32_t> level(indices.size());
  size_t previous = indices.size();
  for (;;) {
    if (options.cancel && options.cancel->load()) break;
    const size_t target = size_t(double(previous / 3) * options.triangle_ratio) * 3;
    if (target < 3 * options.min_triangles) break;
    float error = 0;
    // Always from the full mesh, as before the error was measured; the simplifier stops at
    // 5 % of the mesh size (relative error), the measurement says what it came to.
    const size_t n =
        meshopt_simplify(level.data(), indices.data(), indices.size(), positions_m.data(), nv,
                         3 * sizeof(float), target, 0.05f, 0, &error);
    if (n == 0 || double(n) > double(previous) * options.min_reduction) break;
    const std::span<const std::uint32_t> lv(level.data(), n);
    // The error: from the full surface to the level's, then back, starting at the
    // simplifier's estimate (a hint; the result never goes below it).
    LodLevel l{out.indices.size(), n, 0.0, double(error) * double(scale)};
    detail::TriangleGrid level_grid(positions_m, lv);
    detail::HausdorffState state{l.simplifier_error_m, 0};
    detail::directed_hausdorff_bound(positions_m, indices, level_grid, measure, state);
    detail::directed_hausdorff_bound(positions_m, lv, full_grid, measure, state);
    l.error_m = state.bound;
    out.levels.push_back(l);
    meshopt_optimizeVertexCache(level.data(), level.data(), n, nv);
    out.indices.insert(out.indices.end(), level.begin(), level.begin() + long(n));
    previous = n;
  }
  return out;
}

}  // namespace argraph::render

#pragma once
// Levels of detail of one triangle mesh (what OcclusionRenderer::add_model builds for every
// model part) with a measured geometric error per level. Plain functions and values: no GL,
// thread-safe (nothing shared).

#include <atomic>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <argraph/render/error.h>

namespace argraph::render {

struct LodOptions {
  // Each level aims at this fraction of the triangles of the level before: finer steps than
  // halving let farther parts drop detail sooner. In (0, 1).
  double triangle_ratio = 0.7;
  // No level with fewer triangles than this, and no levels at all for meshes with fewer
  // than min_source_triangles (small meshes cost little to draw).
  std::size_t min_triangles = 128;
  std::size_t min_source_triangles = 512;
  // A level is kept only when it has at most this fraction of the triangles of the level
  // before (the simplifier stalls on borders and seams). In (0, 1].
  double min_reduction = 0.9;
  // Relative tolerance of the measured error: error_m is >= the true deviation and at most
  // about (1 + tolerance) times it. > 0; smaller costs more upload time.
  double measure_tolerance = 0.05;
  // Not owned; when set and true (another thread may set it), the build stops before the
  // next level and returns the levels finished so far (each with its measured error). For a
  // build on a worker thread that is no longer wanted (OcclusionRenderer's destructor).
  const std::atomic<bool>* cancel = nullptr;
  bool IsValid(std::string* error) const;
};

struct LodLevel {
  std::size_t first_index = 0;  // first index of this level in LevelsOfDetail::indices
  std::size_t index_count = 0;  // its indices (3 per triangle)
  // Upper bound on the symmetric Hausdorff distance between this level's surface and the
  // full mesh's (no point of either surface is farther than this from the other), in the
  // positions' unit (metres for models). Measured on the meshes: a uniform grid over the
  // triangles and a branch and bound over triangles (1-Lipschitz and convexity bounds),
  // refined until within measure_tolerance. 0 for level 0.
  double error_m = 0;
  // What meshoptimizer reported for the level, same unit: only a hint (it starts the
  // measurement). For a 10k-triangle sphere it is 0.27-0.48x the true deviation.
  double simplifier_error_m = 0;
  std::size_t triangle_count() const { return index_count / 3; }
};

struct LevelsOfDetail {
  // Every level's indices one after the other; level 0 is the full mesh, the others follow
  // with fewer triangles each. Each level's triangles are ordered for the post-transform
  // vertex cache (so level 0 is a reordering of the input's triangles).
  std::vector<std::uint32_t> indices;
  std::vector<LodLevel> levels;  // levels[0]: full detail; coarser ones after it
};

/// Builds the levels (meshoptimizer's edge-collapse simplifier, the vertices stay those of
/// the full mesh) and measures each one's error against the full mesh. positions_m: x y z
/// per vertex; indices: 3 per triangle. Fails with kInvalidArgument for invalid options and
/// kModel for indices not a multiple of 3, out of range, or non-finite positions (naming
/// the first bad one). Slow for large meshes: ~0.4 s for 10k triangles, ~2 s for 50k,
/// ~4 s for 100k on one core of the 2-core CI VM (bench_render's render_upload rows).
RenderResult<LevelsOfDetail> build_levels_of_detail(std::span<const float> positions_m,
                                                    std::span<const std::uint32_t> indices,
                                                    const LodOptions& options = {});

}  // namespace argraph::render

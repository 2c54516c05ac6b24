// Point-mesh distances on a uniform grid and the branch-and-bound Hausdorff bound.
#include "mesh_distance.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <meshoptimizer.h>

namespace argraph::render::detail {
namespace {

glm::dvec3 vertex(std::span<const float> positions, std::uint32_t i) {
  return {positions[3 * size_t(i)], positions[3 * size_t(i) + 1], positions[3 * size_t(i) + 2]};
}

glm::dvec3 closest_point_on_segment(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b) {
  const glm::dvec3 ab = b - a;
  const double len2 = glm::dot(ab, ab);
  if (!(len2 > 0)) return a;
  return a + ab * std::clamp(glm::dot(p - a, ab) / len2, 0.0, 1.0);
}

double distance2(const glm::dvec3& a, const glm::dvec3& b) {
  const glm::dvec3 d = a - b;
  return glm::dot(d, d);
}

}  // namespace

glm::dvec3 closest_point_on_triangle(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b,
                                     const glm::dvec3& c) {
  const glm::dvec3 ab = b - a, ac = c - a;
  const glm::dvec3 n = glm::cross(ab, ac);
  // Degenerate (a segment or a point, up to rounding): the nearest of its three edges.
  if (!(glm::dot(n, n) > 1e-24 * glm::dot(ab, ab) * glm::dot(ac, ac))) {
    glm::dvec3 best = closest_point_on_segment(p, a, b);
    for (const glm::dvec3& q :
         {closest_point_on_segment(p, b, c), closest_point_on_segment(p, c, a)})
      if (distance2(p, q) < distance2(p, best)) best = q;
    return best;
  }
  // Voronoi regions of the corners, then of the edges, else the face (barycentric).
  const glm::dvec3 ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const glm::dvec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const glm::dvec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

glm::dvec3 triangle_normal(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  const glm::dvec3 ab = b - a, ac = c - a, n = glm::cross(ab, ac);
  const double len2 = glm::dot(n, n);
  if (!(len2 > 1e-24 * glm::dot(ab, ab) * glm::dot(ac, ac)) || !(len2 > 0)) return glm::dvec3(0.0);
  return n / std::sqrt(len2);
}

TriangleGrid::TriangleGrid(std::span<const float> positions,
                           std::span<const std::uint32_t> indices) {
  const size_t n = indices.size() / 3;
  tri_.resize(n);
  // Edges by position (vertices with equal positions are one), to find open and
  // non-manifold edges: their triangles get no normal (max_sine_to answers 1 near them).
  const size_t nv = positions.size() / 3;
  same_.resize(nv);
  meshopt_generateVertexRemap(same_.data(), nullptr, nv, positions.data(), nv, 3 * sizeof(float));
  const std::vector<std::uint32_t>& same = same_;
  keys_.resize(n);
  for (size_t t = 0; t < n; ++t) {
    keys_[t] = {same_[indices[3 * t]], same_[indices[3 * t + 1]], same_[indices[3 * t + 2]]};
    std::sort(keys_[t].begin(), keys_[t].end());
  }
  std::sort(keys_.begin(), keys_.end());
  std::vector<std::uint64_t> edges;
  edges.reserve(indices.size());
  auto edge_key = [&](std::uint32_t a, std::uint32_t b) {
    a = same[a], b = same[b];
    if (a > b) std::swap(a, b);
    return (std::uint64_t(a) << 32) | b;
  };
  for (size_t t = 0; t < n; ++t)
    for (size_t e = 0; e < 3; ++e)
      edges.push_back(edge_key(indices[3 * t + e], indices[3 * t + (e + 1) % 3]));
  std::vector<std::uint64_t> sorted = edges;
  std::sort(sorted.begin(), sorted.end());
  auto shared_by_two = [&](std::uint64_t k) {
    const auto r = std::equal_range(sorted.begin(), sorted.end(), k);
    return r.second - r.first == 2 && (k >> 32) != (k & 0xffffffffu);
  };
  glm::dvec3 lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
  double edge_sum = 0;
  for (size_t t = 0; t < n; ++t) {
    Tri& tr = tri_[t];
    tr.a = vertex(positions, indices[3 * t]);
    tr.b = vertex(positions, indices[3 * t + 1]);
    tr.c = vertex(positions, indices[3 * t + 2]);
    tr.lo = glm::min(tr.a, glm::min(tr.b, tr.c));
    tr.hi = glm::max(tr.a, glm::max(tr.b, tr.c));
    const bool closed = shared_by_two(edges[3 * t]) && shared_by_two(edges[3 * t + 1]) &&
                        shared_by_two(edges[3 * t + 2]);
    tr.normal = closed ? triangle_normal(tr.a, tr.b, tr.c) : glm::dvec3(0.0);
    lo = glm::min(lo, tr.lo);
    hi = glm::max(hi, tr.hi);
    edge_sum += glm::length(tr.b - tr.a) + glm::length(tr.c - tr.b) + glm::length(tr.a - tr.c);
  }
  const glm::dvec3 extent = hi - lo;
  const double size = std::max({extent.x, extent.y, extent.z});
  cell_ = 0.8 * edge_sum / double(3 * std::max<size_t>(n, 1));
  if (!(cell_ > 1e-9 * size) || !(cell_ > 0)) cell_ = size > 0 ? size / 16 : 1.0;
  // At most ~8 cells per triangle (thin models, mixed triangle sizes).
  const double max_cells = 8.0 * double(n) + 64;
  for (;;) {
    dims_ = glm::max(glm::ivec3(glm::ceil(extent / cell_ + 1e-9)), glm::ivec3(1));
    if (double(dims_.x) * double(dims_.y) * double(dims_.z) <= max_cells) break;
    cell_ *= 1.26;
  }
  origin_ = lo;
  const size_t cells = size_t(dims_.x) * size_t(dims_.y) * size_t(dims_.z);
  cell_start_.assign(cells + 1, 0);
  // Two passes over each triangle's box of cells: count, then fill.
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t t = 0; t < n; ++t) {
      const Tri& tr = tri_[t];
      const glm::ivec3 c0 = cell_of(tr.lo);
      const glm::ivec3 c1 = cell_of(tr.hi);
      for (int z = c0.z; z <= c1.z; ++z)
        for (int y = c0.y; y <= c1.y; ++y)
          for (int x = c0.x; x <= c1.x; ++x) {
            const size_t k = linear(x, y, z);
            if (pass == 0)
              ++cell_start_[k + 1];
            else
              cell_tris_[cell_start_[k]++] = std::uint32_t(t);
          }
    }
    if (pass == 0) {
      for (size_t k = 0; k < cells; ++k) cell_start_[k + 1] += cell_start_[k];
      cell_tris_.resize(cell_start_[cells]);
    } else {
      // The fill advanced each start to the next cell's; shift back.
      for (size_t k = cells; k > 0; --k) cell_start_[k] = cell_start_[k - 1];
      cell_start_[0] = 0;
    }
  }
  stamp_.assign(n, 0);
}

glm::ivec3 TriangleGrid::cell_of(const glm::dvec3& p) const {
  return glm::clamp(glm::ivec3(glm::floor((p - origin_) / cell_)), glm::ivec3(0), dims_ - 1);
}

size_t TriangleGrid::linear(int x, int y, int z) const {
  return (size_t(z) * size_t(dims_.y) + size_t(y)) * size_t(dims_.x) + size_t(x);
}

void TriangleGrid::begin_query() {
  if (++query_ == 0) {  // wrapped: forget old stamps
    std::fill(stamp_.begin(), stamp_.end(), 0);
    query_ = 1;
  }
}

double TriangleGrid::distance_to(const glm::dvec3& p, std::uint32_t triangle) const {
  const Tri& t = tri_[triangle];
  return std::sqrt(distance2(p, closest_point_on_triangle(p, t.a, t.b, t.c)));
}

bool TriangleGrid::has_triangle(std::uint32_t i0, std::uint32_t i1, std::uint32_t i2) const {
  std::array<std::uint32_t, 3> k{same_[i0], same_[i1], same_[i2]};
  std::sort(k.begin(), k.end());
  return std::binary_search(keys_.begin(), keys_.end(), k);
}

double TriangleGrid::max_sine_to(const glm::dvec3& n, const glm::dvec3& lo, const glm::dvec3& hi) {
  begin_query();
  const glm::ivec3 c0 = cell_of(lo), c1 = cell_of(hi);
  double min_cos = 1;
  for (int z = c0.z; z <= c1.z; ++z)
    for (int y = c0.y; y <= c1.y; ++y)
      for (int x = c0.x; x <= c1.x; ++x) {
        const size_t k = linear(x, y, z);
        for (std::uint32_t i = cell_start_[k]; i < cell_start_[k + 1]; ++i) {
          const std::uint32_t t = cell_tris_[i];
          if (stamp_[t] == query_) continue;
          stamp_[t] = query_;
          const Tri& tr = tri_[t];
          if (glm::any(glm::lessThan(tr.hi, lo)) || glm::any(glm::greaterThan(tr.lo, hi))) continue;
          const double cs = glm::dot(tr.normal, n);  // 0 for triangles without a normal
          if (!(cs > 0)) return 1.0;
          min_cos = std::min(min_cos, cs);
        }
      }
  return std::sqrt(std::max(0.0, 1 - min_cos * min_cos));
}

Nearest TriangleGrid::nearest(const glm::dvec3& p, std::uint32_t hint) {
  begin_query();
  double best2 = std::numeric_limits<double>::infinity();
  std::uint32_t best_t = 0;
  if (hint != kNoHint && hint < tri_.size()) {
    const Tri& t = tri_[hint];
    best2 = distance2(p, closest_point_on_triangle(p, t.a, t.b, t.c));
    best_t = hint;
    stamp_[hint] = query_;
  }
  const glm::ivec3 c = cell_of(p);
  const int max_ring =
      std::max({c.x, dims_.x - 1 - c.x, c.y, dims_.y - 1 - c.y, c.z, dims_.z - 1 - c.z});
  auto visit = [&](int x, int y, int z) {
    // Skip the cell when its box is no nearer than the best so far.
    const glm::dvec3 lo = origin_ + glm::dvec3(x, y, z) * cell_;
    const glm::dvec3 d = glm::max(glm::max(lo - p, p - (lo + cell_)), glm::dvec3(0.0));
    if (glm::dot(d, d) >= best2) return;
    const size_t k = linear(x, y, z);
    for (std::uint32_t i = cell_start_[k]; i < cell_start_[k + 1]; ++i) {
      const std::uint32_t t = cell_tris_[i];
      if (stamp_[t] == query_) continue;
      stamp_[t] = query_;
      const Tri& tr = tri_[t];
      const double d2 = distance2(p, closest_point_on_triangle(p, tr.a, tr.b, tr.c));
      if (d2 < best2) best2 = d2, best_t = t;
    }
  };
  for (int k = 0; k <= max_ring; ++k) {
    // Cells of ring k are at least (k - 1) cells away from p (p is in or beyond cell c).
    const double reach = double(k - 1) * cell_;
    if (k > 0 && reach > 0 && best2 <= reach * reach) break;
    const int x0 = std::max(c.x - k, 0), x1 = std::min(c.x + k, dims_.x - 1);
    const int y0 = std::max(c.y - k, 0), y1 = std::min(c.y + k, dims_.y - 1);
    for (int x = x0; x <= x1; ++x)
      for (int y = y0; y <= y1; ++y) {
        if (std::abs(x - c.x) == k || std::abs(y - c.y) == k) {
          for (int z = std::max(c.z - k, 0); z <= std::min(c.z + k, dims_.z - 1); ++z)
            visit(x, y, z);
        } else {
          if (c.z - k >= 0) visit(x, y, c.z - k);
          if (c.z + k < dims_.z) visit(x, y, c.z + k);
        }
      }
  }
  return {std::sqrt(best2), best_t};
}

namespace {

// The branch and bound over the triangles of one mesh against a grid of the other.
struct Bounder {
  TriangleGrid& to;
  const HausdorffOptions& options;
  double& running;  // the bound so far: every part of the surface seen has distance <= it
  double& lower;    // the largest distance measured at a point: a lower bound of the truth

  // slope: an upper bound on the distance's slope along this triangle known from a
  // triangle containing it (its reach covers this one's), or < 0: not known yet.
  void refine(const glm::dvec3 (&p)[3], const Nearest (&h)[3], int depth, double slope = -1) {
    const double lb = std::max({h[0].distance, h[1].distance, h[2].distance});
    lower = std::max(lower, lb);
    running = std::max(running, lb);
    // 1-Lipschitz: every point is within the covering radius of a corner (<= longest edge
    // / sqrt 3: the circumradius of an acute triangle, half the longest edge otherwise).
    const double longest =
        std::sqrt(std::max({distance2(p[0], p[1]), distance2(p[1], p[2]), distance2(p[2], p[0])}));
    const double cover = longest / std::sqrt(3.0);
    double ub = lb + cover;
    if (ub <= running) return;
    // Convexity: the distance to one triangle t is convex, so its largest value over this
    // triangle is at a corner; the distance to the surface is at most that.
    for (int j = 0; j < 3; ++j) {
      const std::uint32_t t = h[j].triangle;
      if ((j > 0 && t == h[0].triangle) || (j > 1 && t == h[1].triangle)) continue;
      double m = 0;
      for (int i = 0; i < 3 && m < ub; ++i)
        m = std::max(m, h[i].triangle == t ? h[i].distance : to.distance_to(p[i], t));
      ub = std::min(ub, m);
    }
    if (ub <= running) return;
    // Slope: along this triangle the distance changes at most by the sine of the angle
    // between its normal and the direction to the nearest point, which lies in the normal
    // cone of the other surface there: within the normals of its triangles in reach (every
    // nearest point is within ub of its point), when those are closed and face the same
    // way.
    if (slope >= 0) ub = std::min(ub, lb + slope * cover);
    if (ub <= running) return;
    // This triangle's own slope (a smaller reach than its parent's: fewer normals).
    const glm::dvec3 n = triangle_normal(p[0], p[1], p[2]);
    if (n != glm::dvec3(0.0)) {
      const glm::dvec3 lo = glm::min(p[0], glm::min(p[1], p[2])) - ub;
      const glm::dvec3 hi = glm::max(p[0], glm::max(p[1], p[2])) + ub;
      const double own = to.max_sine_to(n, lo, hi);
      slope = slope >= 0 ? std::min(slope, own) : own;
      ub = std::min(ub, lb + slope * cover);
    }
    if (ub <= running) return;
    if (depth >= options.max_depth ||
        ub <= (1 + options.tolerance) * lower + options.absolute_tolerance) {
      running = ub;
      return;
    }
    const glm::dvec3 q[3] = {(p[0] + p[1]) * 0.5, (p[1] + p[2]) * 0.5, (p[2] + p[0]) * 0.5};
    const Nearest g[3] = {to.nearest(q[0], h[0].triangle), to.nearest(q[1], h[1].triangle),
                          to.nearest(q[2], h[2].triangle)};
    // The parts lie in this triangle and within its reach: its slope holds for them.
    refine({q[0], q[1], q[2]}, {g[0], g[1], g[2]}, depth + 1, slope);  // the middle first
    refine({p[0], q[0], q[2]}, {h[0], g[0], g[2]}, depth + 1, slope);
    refine({q[0], p[1], q[1]}, {g[0], h[1], g[1]}, depth + 1, slope);
    refine({q[2], q[1], p[2]}, {g[2], g[1], h[2]}, depth + 1, slope);
  }
};

}  // namespace

void directed_hausdorff_bound(std::span<const float> positions, std::span<const std::uint32_t> from,
                              TriangleGrid& to, const HausdorffOptions& options,
                              HausdorffState& state) {
  Bounder b{to, options, state.bound, state.lower};
  const size_t nv = positions.size() / 3;
  std::vector<Nearest> hit(nv);
  std::vector<std::uint8_t> known(nv, 0);
  std::uint32_t hint = TriangleGrid::kNoHint;
  // The corners first, so that the lower bound is the largest corner distance before any
  // triangle is refined (fewer splits); triangle order keeps each query's hint near.
  for (const std::uint32_t v : from) {
    if (known[v]) continue;
    hit[v] = to.nearest(vertex(positions, v), hint);
    known[v] = 1;
    hint = hit[v].triangle;
    state.lower = std::max(state.lower, hit[v].distance);
  }
  state.bound = std::max(state.bound, state.lower);
  for (size_t t = 0; t + 2 < from.size(); t += 3) {
    if (to.has_triangle(from[t], from[t + 1], from[t + 2])) continue;  // the same surface
    const Nearest h[3] = {hit[from[t]], hit[from[t + 1]], hit[from[t + 2]]};
    const glm::dvec3 p[3] = {vertex(positions, from[t]), vertex(positions, from[t + 1]),
                             vertex(positions, from[t + 2])};
    b.refine(p, h, 0);
  }
}

double hausdorff_bound(std::span<const float> positions, std::span<const std::uint32_t> a,
                       std::span<const std::uint32_t> b, const HausdorffOptions& options,
                       double start) {
  TriangleGrid grid_a(positions, a), grid_b(positions, b);
  HausdorffState state{start, 0};
  directed_hausdorff_bound(positions, a, grid_b, options, state);
  directed_hausdorff_bound(positions, b, grid_a, options, state);
  return state.bound;
}

}  // namespace argraph::render::detail

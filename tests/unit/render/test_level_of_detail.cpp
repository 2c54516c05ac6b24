// Levels of detail: each level's stored error is at least its true deviation from the full
// mesh (measured here by dense sampling and brute force, independently of the renderer's
// grid and bounds), and silhouettes drawn with LOD stay within the pixel budget.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include <argraph/render/level_of_detail.h>
#include <argraph/render/model.h>
#include <argraph/render/occlusion_renderer.h>

#include "render_test_util.h"

namespace argraph::render {
namespace {

using V3 = Eigen::Vector3d;

V3 vertex(const std::vector<float>& positions, std::uint32_t i) {
  return {positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]};
}

// A torus (major radius R, tube radius r) whose tube radius varies by +-bump_m with 7 x 5
// bumps: non-convex in every direction. Triangles wind counter-clockwise seen from outside.
ModelPart make_bumpy_torus(double R, double r, double bump_m, int nu, int nv) {
  ModelPart part;
  for (int i = 0; i < nu; ++i) {
    const double u = 2 * M_PI * i / nu;
    for (int j = 0; j < nv; ++j) {
      const double v = 2 * M_PI * j / nv;
      const double rr = r + bump_m * std::sin(7 * u) * std::sin(5 * v);
      const double n[3] = {std::cos(u) * std::cos(v), std::sin(u) * std::cos(v), std::sin(v)};
      part.positions_m.insert(part.positions_m.end(), {float((R + rr * std::cos(v)) * std::cos(u)),
                                                       float((R + rr * std::cos(v)) * std::sin(u)),
                                                       float(rr * std::sin(v))});
      part.normals.insert(part.normals.end(), {float(n[0]), float(n[1]), float(n[2])});
    }
  }
  auto id = [&](int i, int j) { return std::uint32_t((i % nu) * nv + (j % nv)); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const auto a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      part.indices.insert(part.indices.end(), {a, b, c, a, c, d});
    }
  return part;
}

// Distance from p to triangle (a, b, c), the plain way: the plane when p projects inside,
// else the nearest of the three edges.
double segment_distance(const V3& p, const V3& a, const V3& b) {
  const V3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

double triangle_distance(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 n = (b - a).cross(c - a);
  const double n2 = n.squaredNorm();
  if (n2 > 0) {
    const V3 q = p - n * ((p - a).dot(n) / n2);  // projection onto the plane
    const bool inside = (b - a).cross(q - a).dot(n) >= 0 && (c - b).cross(q - b).dot(n) >= 0 &&
                        (a - c).cross(q - c).dot(n) >= 0;
    if (inside) return (p - q).norm();
  }
  return std::min(
      {segment_distance(p, a, b), segment_distance(p, b, c), segment_distance(p, c, a)});
}

// A triangle soup for brute-force distance queries (each triangle's bounding sphere skips
// the ones that cannot be nearer; every triangle is still looked at).
struct Soup {
  std::vector<V3> a, b, c, centre;
  std::vector<double> radius;  // of each triangle's bounding sphere
  Soup(const std::vector<float>& positions, std::span<const std::uint32_t> indices) {
    for (size_t t = 0; t < indices.size(); t += 3) {
      a.push_back(vertex(positions, indices[t]));
      b.push_back(vertex(positions, indices[t + 1]));
      c.push_back(vertex(positions, indices[t + 2]));
      centre.push_back((a.back() + b.back() + c.back()) / 3);
      radius.push_back(
          std::max({(a.back() - centre.back()).norm(), (b.back() - centre.back()).norm(),
                    (c.back() - centre.back()).norm()}));
    }
  }
  double distance(const V3& p) const {
    double best = std::numeric_limits<double>::infinity();
    for (size_t t = 0; t < a.size(); ++t) {
      const double reach = best + radius[t];
      if ((p - centre[t]).squaredNorm() >= reach * reach) continue;
      best = std::min(best, triangle_distance(p, a[t], b[t], c[t]));
    }
    return best;
  }
};

// Largest distance from points sampled on the triangles of `from` (a barycentric lattice
// with spacing <= step_m, plus random points) to the surface of `to`.
double sampled_deviation(const std::vector<float>& positions, std::span<const std::uint32_t> from,
                         const Soup& to, double step_m) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(0, 1);
  double worst = 0;
  for (size_t t = 0; t < from.size(); t += 3) {
    const V3 a = vertex(positions, from[t]), b = vertex(positions, from[t + 1]),
             c = vertex(positions, from[t + 2]);
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    const int n = std::max(1, int(std::ceil(longest / step_m)));
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j)
        worst =
            std::max(worst, to.distance(a + (b - a) * (double(i) / n) + (c - a) * (double(j) / n)));
    for (int k = 0; k < 4; ++k) {
      double s = uni(rng), r = uni(rng);
      if (s + r > 1) s = 1 - s, r = 1 - r;
      worst = std::max(worst, to.distance(a + (b - a) * s + (c - a) * r));
    }
  }
  return worst;
}

struct Measured {
  double stored_m, simplifier_m, sampled_m;
  size_t triangles;
};

// Every coarse level: its stored error, the simplifier's, and the deviation sampled both
// ways (full surface to level surface, level to full).
std::vector<Measured> measure_levels(const ModelPart& part, double step_m) {
  auto lods = build_levels_of_detail(part.positions_m, part.indices);
  EXPECT_TRUE(lods) << lods.error().message;
  if (!lods) return {};
  const std::span<const std::uint32_t> full(part.indices);
  const Soup full_soup(part.positions_m, full);
  std::vector<Measured> out;
  for (size_t k = 1; k < lods->levels.size(); ++k) {
    const LodLevel& l = lods->levels[k];
    const std::span<const std::uint32_t> level(lods->indices.data() + l.first_index, l.index_count);
    const Soup level_soup(part.positions_m, level);
    const double sampled = std::max(sampled_deviation(part.positions_m, full, level_soup, step_m),
                                    sampled_deviation(part.positions_m, level, full_soup, step_m));
    out.push_back({l.error_m, l.simplifier_error_m, sampled, l.triangle_count()});
  }
  return out;
}

void expect_errors_bound_the_deviation(const ModelPart& part, double step_m, size_t min_levels) {
  const auto levels = measure_levels(part, step_m);
  ASSERT_GE(levels.size(), min_levels);
  bool simplifier_short = false;
  for (const Measured& m : levels) {
    SCOPED_TRACE(::testing::Message()
                 << m.triangles << " triangles: stored " << m.stored_m * 1e3 << " mm, sampled "
                 << m.sampled_m * 1e3 << " mm, simplifier " << m.simplifier_m * 1e3 << " mm");
    std::printf("  level %zu triangles: stored %.3f mm, sampled %.3f mm, simplifier %.3f mm\n",
                m.triangles, m.stored_m * 1e3, m.sampled_m * 1e3, m.simplifier_m * 1e3);
    EXPECT_GT(m.sampled_m, 0.0);
    EXPECT_GE(m.stored_m, m.sampled_m);
    // Not vacuous: within the measurement's tolerance (5 %) and the sampling's slack.
    EXPECT_LE(m.stored_m, 1.25 * m.sampled_m);
    if (m.simplifier_m < m.sampled_m) simplifier_short = true;
  }
  // The reason for measuring: the simplifier's own estimate falls short on some level.
  EXPECT_TRUE(simplifier_short);
}

TEST(LevelOfDetail, StoredErrorBoundsTheSampledDeviationOfASphere) {
  const Model sphere = make_sphere(0.07, 25, 50);
  expect_errors_bound_the_deviation(sphere.parts[0], 1.5e-3, 3);
}

TEST(LevelOfDetail, StoredErrorBoundsTheSampledDeviationOfABumpyTorus) {
  const ModelPart torus = make_bumpy_torus(0.06, 0.025, 0.004, 48, 24);
  expect_errors_bound_the_deviation(torus, 1.5e-3, 3);
}

TEST(LevelOfDetail, ErrorsOfTheFullMeshAndOfIdenticalLevelsAreZero) {
  const Model sphere = make_sphere(0.07, 25, 50);
  auto lods = build_levels_of_detail(sphere.parts[0].positions_m, sphere.parts[0].indices);
  ASSERT_TRUE(lods) << lods.error().message;
  EXPECT_EQ(lods->levels[0].error_m, 0.0);
  EXPECT_EQ(lods->levels[0].index_count, sphere.parts[0].indices.size());
  for (size_t k = 1; k < lods->levels.size(); ++k) {
    EXPECT_LT(lods->levels[k].index_count, lods->levels[k - 1].index_count);
    EXPECT_GT(lods->levels[k].error_m, 0.0);
  }
}

// Edges (by position: seam copies are one vertex) used by other than two triangles.
int open_edges(const std::vector<float>& positions, std::span<const std::uint32_t> indices) {
  std::map<std::pair<std::array<float, 3>, std::array<float, 3>>, int> uses;
  auto at = [&](std::uint32_t v) {
    return std::array<float, 3>{positions[3 * v], positions[3 * v + 1], positions[3 * v + 2]};
  };
  for (size_t t = 0; t < indices.size(); t += 3)
    for (size_t e = 0; e < 3; ++e) {
      auto a = at(indices[t + e]), b = at(indices[t + (e + 1) % 3]);
      if (b < a) std::swap(a, b);
      ++uses[{a, b}];
    }
  int open = 0;
  for (const auto& [edge, n] : uses) open += n != 2;
  return open;
}

TEST(LevelOfDetail, LevelsOfAClosedMeshAreClosed) {
  const ModelPart sphere = make_sphere(0.07, 51, 100).parts[0];
  const ModelPart torus = make_bumpy_torus(0.06, 0.025, 0.004, 48, 24);
  for (const ModelPart* part : {&sphere, &torus}) {
    ASSERT_EQ(open_edges(part->positions_m, part->indices), 0);
    auto lods = build_levels_of_detail(part->positions_m, part->indices);
    ASSERT_TRUE(lods) << lods.error().message;
    ASSERT_GT(lods->levels.size(), 3u);
    for (const LodLevel& l : lods->levels)
      EXPECT_EQ(
          open_edges(part->positions_m, std::span<const std::uint32_t>(
                                            lods->indices.data() + l.first_index, l.index_count)),
          0)
          << l.triangle_count() << " triangles";
  }
}

TEST(LevelOfDetail, BadInputIsRefusedWithAReason) {
  ModelPart part = make_sphere(0.07, 25, 50).parts[0];
  part.positions_m[10] = std::numeric_limits<float>::quiet_NaN();
  auto nan = build_levels_of_detail(part.positions_m, part.indices);
  ASSERT_FALSE(nan);
  EXPECT_EQ(nan.error().code, RenderError::kModel);
  EXPECT_NE(nan.error().message.find("vertex 3"), std::string::npos) << nan.error().message;
  EXPECT_NE(nan.error().message.find("non-finite"), std::string::npos) << nan.error().message;

  const ModelPart good = make_sphere(0.07, 25, 50).parts[0];
  std::vector<std::uint32_t> two(good.indices.begin(), good.indices.begin() + 2);
  auto partial = build_levels_of_detail(good.positions_m, two);
  ASSERT_FALSE(partial);
  EXPECT_NE(partial.error().message.find("3 per triangle"), std::string::npos);

  LodOptions bad;
  bad.triangle_ratio = 1.5;
  auto opt = build_levels_of_detail(good.positions_m, good.indices, bad);
  ASSERT_FALSE(opt);
  EXPECT_EQ(opt.error().code, RenderError::kInvalidArgument);
  EXPECT_NE(opt.error().message.find("triangle_ratio"), std::string::npos) << opt.error().message;
}

TEST(LevelOfDetail, ModelWithNonFinitePositionIsRefusedOnUpload) {
  auto r = OcclusionRenderer::create(scene::CameraModel::pinhole(32, 32, 30, 30, 16, 16));
  ASSERT_TRUE(r) << r.error().message;
  Model m = make_sphere(0.07, 25, 50);
  m.parts[0].positions_m[4] = std::numeric_limits<float>::infinity();
  auto id = r->add_model(m);
  ASSERT_FALSE(id);
  EXPECT_EQ(id.error().code, RenderError::kModel);
  EXPECT_NE(id.error().message.find("sphere"), std::string::npos) << id.error().message;
  EXPECT_NE(id.error().message.find("non-finite"), std::string::npos) << id.error().message;
}

// Masks of one model drawn with LOD (budget px) and at full detail, same pose.
struct MaskPair {
  cv::Mat lod, full;
  FrameStats lod_stats;
};

MaskPair render_pair(const scene::CameraModel& cam, const Model& model, float budget_px,
                     const Eigen::Isometry3d& T_camera_object) {
  RendererOptions with, without;
  with.mode = without.mode = OcclusionMode::kNone;
  with.lod_max_error_px = budget_px;
  without.lod_max_error_px = 0;
  MaskPair out;
  for (const RendererOptions* o : {&with, &without}) {
    auto r = OcclusionRenderer::create(cam, *o);
    EXPECT_TRUE(r) << r.error().message;
    if (!r) return out;
    auto id = r->add_model(model);
    EXPECT_TRUE(id) << id.error().message;
    if (!id) return out;
    EXPECT_TRUE(r->wait_for_levels_of_detail());
    VirtualObject obj{*id, T_camera_object, ParentFrame::kCamera, {}, {}};
    FrameInput in;
    in.objects = std::span<const VirtualObject>(&obj, 1);
    FrameOutputs fo;
    EXPECT_TRUE(r->render(in, OutputSelection{false, false, true}, &fo));
    (o == &with ? out.lod : out.full) = fo.mask.clone();
    if (o == &with) out.lod_stats = fo.stats;
  }
  return out;
}

// With a budget below 1 px, a pixel whose centre flips lies between the two silhouettes,
// within the budget of the full one: inside the full mask's 1 px boundary band (the band
// holds every pixel with a neighbour, diagonals included, of the other value; a straight
// edge moved by less than 1 px leaves no flip outside it).
void expect_silhouette_within_band(const Model& model, const std::vector<Eigen::Isometry3d>& poses,
                                   float budget_px) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 500, 500, 319.5, 239.5);
  for (const auto& T : poses) {
    SCOPED_TRACE(::testing::Message() << model.name << " at " << T.translation().transpose()
                                      << ", budget " << budget_px << " px");
    const MaskPair m = render_pair(cam, model, budget_px, T);
    ASSERT_FALSE(m.lod.empty() || m.full.empty());
    ASSERT_GT(cv::countNonZero(m.full), 100);
    // LOD is exercised: a coarser level than the full one was drawn.
    EXPECT_LT(m.lod_stats.triangles_drawn, m.lod_stats.triangles_full);
    EXPECT_EQ(testing::mismatches_outside(m.lod, m.full, testing::boundary_band(m.full)), 0);
  }
}

// A sphere's silhouette is known exactly: every pixel where the LOD mask differs from the
// true sphere lies within the budget of the true silhouette. The ray through the pixel
// passes the centre at rho; a level within e (3D) of the sphere's surface covers it only if
// rho <= r + e and misses it only if rho >= r - e (the level is closed), and e projects to at
// most the budget: f e / t <= budget for the ray's distance t to the tangent point. The full
// tessellation's own error (~0.03 mm) is ~0.01 px here.
TEST(LevelOfDetail, SphereSilhouetteOfCoarseLevelsIsWithinTheBudgetOfTheTrueOne) {
  const double radius_m = 0.07;
  const Model sphere = make_sphere(radius_m, 51, 100);
  const auto cam = scene::CameraModel::pinhole(640, 480, 500, 500, 319.5, 239.5);
  for (const float budget : {0.25f, 0.5f, 1.0f})
    for (const V3& c : {V3(0.0, 0.0, 1.2), V3(0.3, -0.2, 1.6), V3(-0.6, 0.4, 2.5)}) {
      SCOPED_TRACE(::testing::Message() << "centre " << c.transpose() << ", budget " << budget);
      const MaskPair m = render_pair(cam, sphere, budget, testing::pose(c.x(), c.y(), c.z()));
      ASSERT_FALSE(m.lod.empty());
      EXPECT_LT(m.lod_stats.triangles_drawn, m.lod_stats.triangles_full);
      double worst_px = 0;
      int flips = 0;
      for (int v = 0; v < m.lod.rows; ++v)
        for (int u = 0; u < m.lod.cols; ++u) {
          const V3 d = testing::pixel_ray(cam, u, v).normalized();
          const double t = c.dot(d), rho = (c - t * d).norm();
          if ((m.lod.at<uchar>(v, u) != 0) == (rho < radius_m)) continue;
          ++flips;
          worst_px = std::max(worst_px, cam.fx() * std::abs(rho - radius_m) / t);
        }
      EXPECT_LE(worst_px, budget + 0.02) << flips << " pixels differ from the true sphere";
    }
}

TEST(LevelOfDetail, SilhouettesOfCoarseLevelsStayWithinTheBudget) {
  const Model sphere = make_sphere(0.07, 51, 100);
  Model torus;
  torus.name = "bumpy torus";
  torus.parts.push_back(make_bumpy_torus(0.06, 0.025, 0.004, 120, 48));
  const std::vector<Eigen::Isometry3d> poses{testing::pose(0.0, 0.0, 1.2, 0.3, 0.2, 0),
                                             testing::pose(0.25, -0.15, 1.4, 1.1, 0.4, 0.2),
                                             testing::pose(-0.5, 0.3, 2.0, 0.6, -0.9, 0)};
  for (const float budget : {0.25f, 0.75f}) {
    expect_silhouette_within_band(sphere, poses, budget);
    expect_silhouette_within_band(torus, poses, budget);
  }
}

}  // namespace
}  // namespace argraph::render

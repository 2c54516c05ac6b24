#include <argraph/stereo/depth_mesh.h>

#include <meshoptimizer.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

namespace argraph::stereo {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool known(float z) { return std::isfinite(z) && z > 0; }

// Removes unreferenced vertices and renumbers the indices.
void compact(DepthMesh* m) {
  if (m->indices.empty()) {
    m->vertices_m.clear();
    return;
  }
  std::vector<float> out(m->vertices_m.size());
  const std::size_t n =
      meshopt_optimizeVertexFetch(out.data(), m->indices.data(), m->indices.size(),
                                  m->vertices_m.data(), m->vertex_count(), 3 * sizeof(float));
  out.resize(3 * n);
  m->vertices_m.swap(out);
}

}  // namespace

bool DepthIntrinsics::IsValid(std::string* error) const {
  if (!(fx_px > 0 && fy_px > 0 && std::isfinite(fx_px) && std::isfinite(fy_px) &&
        std::isfinite(cx_px) && std::isfinite(cy_px))) {
    if (error) *error = "intrinsics need finite fx_px, fy_px > 0 and a finite principal point";
    return false;
  }
  return true;
}

bool MeshOptions::IsValid(std::string* error) const {
  auto bad = [&](const char* why) {
    if (error) *error = why;
    return false;
  };
  if (grid_step_px < 1 || grid_step_px > 64) return bad("grid_step_px: 1..64");
  if (!(max_depth_jump_ratio > 0)) return bad("max_depth_jump_ratio must be > 0");
  if (target_triangles < 1) return bad("target_triangles must be >= 1");
  if (!std::isfinite(target_error_m)) return bad("target_error_m must be finite");
  return true;
}

Result<DepthMesh, StereoError> tessellate_depth(const cv::Mat& depth_m, const DepthIntrinsics& intr,
                                                int step, double jump_ratio) {
  std::string why;
  if (!intr.IsValid(&why)) return fail(StereoError::kMissingCalibration, "tessellate: " + why);
  if (depth_m.empty() || depth_m.type() != CV_32FC1)
    return fail(StereoError::kInvalidInput, "tessellate: depth must be a non-empty CV_32FC1 image");
  if (step < 1 || !(jump_ratio > 0))
    return fail(StereoError::kInvalidInput, "tessellate: step >= 1 and jump ratio > 0 needed");
  const int gw = (depth_m.cols - 1) / step + 1, gh = (depth_m.rows - 1) / step + 1;
  std::vector<std::uint32_t> index(std::size_t(gw) * gh, UINT32_MAX);
  std::vector<float> z(std::size_t(gw) * gh, 0.f);
  DepthMesh m;
  for (int j = 0; j < gh; ++j) {
    const float* row = depth_m.ptr<float>(j * step);
    for (int i = 0; i < gw; ++i) {
      const float d = row[i * step];
      if (!known(d)) continue;
      const std::size_t k = std::size_t(j) * gw + i;
      index[k] = std::uint32_t(m.vertex_count());
      z[k] = d;
      m.vertices_m.push_back(float((i * step - intr.cx_px) * d / intr.fx_px));
      m.vertices_m.push_back(float((j * step - intr.cy_px) * d / intr.fy_px));
      m.vertices_m.push_back(d);
    }
  }
  const float ratio = float(jump_ratio);
  auto joined = [&](std::size_t a, std::size_t b) {
    return std::abs(z[a] - z[b]) <= ratio * std::min(z[a], z[b]);
  };
  auto tri = [&](std::size_t a, std::size_t b, std::size_t c) {
    if (index[a] == UINT32_MAX || index[b] == UINT32_MAX || index[c] == UINT32_MAX) return;
    if (!joined(a, b) || !joined(b, c) || !joined(a, c)) return;
    m.indices.insert(m.indices.end(), {index[a], index[b], index[c]});
  };
  for (int j = 0; j + 1 < gh; ++j) {
    for (int i = 0; i + 1 < gw; ++i) {
      const std::size_t tl = std::size_t(j) * gw + i, tr = tl + 1, bl = tl + gw, br = bl + 1;
      // Split along the diagonal with the smaller depth difference (follows creases).
      const bool ok_d1 = index[tl] != UINT32_MAX && index[br] != UINT32_MAX;
      const bool ok_d2 = index[tr] != UINT32_MAX && index[bl] != UINT32_MAX;
      const float d1 = ok_d1 ? std::abs(z[tl] - z[br]) : 1e30f;
      const float d2 = ok_d2 ? std::abs(z[tr] - z[bl]) : 1e30f;
      if (d2 <= d1) {
        tri(tl, bl, tr);
        tri(tr, bl, br);
      } else {
        tri(tl, bl, br);
        tri(tl, br, tr);
      }
    }
  }
  compact(&m);
  return m;
}

Result<DepthMeshResult, StereoError> build_depth_mesh(const cv::Mat& depth_m,
                                                      const DepthIntrinsics& intr,
                                                      const MeshOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return fail(StereoError::kInvalidOptions, "MeshOptions: " + why);
  DepthMeshResult r;
  const auto t0 = std::chrono::steady_clock::now();
  auto full = tessellate_depth(depth_m, intr, o.grid_step_px, o.max_depth_jump_ratio);
  if (!full) return fail(full.error().code, full.error().message);
  r.summary.tessellate_ms = ms_since(t0);
  r.summary.triangles_before = full->triangle_count();
  const std::size_t target = std::size_t(o.target_triangles);
  const auto t1 = std::chrono::steady_clock::now();
  if (o.method == DecimationMethod::kNone || full->triangle_count() <= target) {
    r.mesh = std::move(*full);
  } else if (o.method == DecimationMethod::kGridSubsample) {
    // Triangles scale with 1/step^2: pick the step that lands nearest the target.
    const double k = std::sqrt(double(full->triangle_count()) / double(target));
    const int step = std::max(o.grid_step_px + 1, int(std::lround(o.grid_step_px * k)));
    auto coarse = tessellate_depth(depth_m, intr, step, o.max_depth_jump_ratio);
    if (!coarse) return fail(coarse.error().code, coarse.error().message);
    r.mesh = std::move(*coarse);
  } else {
    DepthMesh& m = *full;
    const float scale =
        meshopt_simplifyScale(m.vertices_m.data(), m.vertex_count(), 3 * sizeof(float));
    const float rel_error =
        o.target_error_m > 0 && scale > 0 ? float(o.target_error_m / scale) : 1.0f;
    std::vector<std::uint32_t> out(m.indices.size());
    float result_error = 0;
    std::size_t n = 0;
    if (o.method == DecimationMethod::kMeshopt) {
      n = meshopt_simplify(out.data(), m.indices.data(), m.indices.size(), m.vertices_m.data(),
                           m.vertex_count(), 3 * sizeof(float), 3 * target, rel_error,
                           o.lock_border ? unsigned(meshopt_SimplifyLockBorder) : 0u,
                           &result_error);
    } else {
      n = meshopt_simplifySloppy(out.data(), m.indices.data(), m.indices.size(),
                                 m.vertices_m.data(), m.vertex_count(), 3 * sizeof(float),
                                 3 * target, rel_error, &result_error);
    }
    out.resize(n);
    if (o.method == DecimationMethod::kMeshopt && o.lock_border &&
        n > 3 * target + 3 * target / 5) {
      // Locked borders alone can hold more vertices than the target allows (small targets,
      // ragged silhouettes): simplify the full mesh again without the lock so the count is
      // met (measured better than finishing the locked result: Aloe full size 7.9 vs 13 m).
      out.resize(m.indices.size());
      n = meshopt_simplify(out.data(), m.indices.data(), m.indices.size(), m.vertices_m.data(),
                           m.vertex_count(), 3 * sizeof(float), 3 * target, rel_error, 0,
                           &result_error);
      out.resize(n);
    }
    m.indices.swap(out);
    compact(&m);
    r.summary.simplify_error_m = double(result_error) * scale;
    r.mesh = std::move(m);
  }
  r.summary.decimate_ms = ms_since(t1);
  r.summary.triangles_after = r.mesh.triangle_count();
  return r;
}

cv::Mat render_mesh_depth(const DepthMesh& mesh, const DepthIntrinsics& intr, cv::Size size) {
  cv::Mat out(size, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  cv::Mat inv_z(size, CV_32FC1, cv::Scalar(0.f));  // 1/z buffer, 0 = empty (nearest = largest)
  const auto& v = mesh.vertices_m;
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    double u[3], w[3], iz[3];
    bool ok = true;
    for (int k = 0; k < 3; ++k) {
      const std::size_t i = 3 * std::size_t(mesh.indices[t + k]);
      const double z = v[i + 2];
      if (!(z > 0)) ok = false;
      u[k] = intr.fx_px * v[i] / z + intr.cx_px;
      w[k] = intr.fy_px * v[i + 1] / z + intr.cy_px;
      iz[k] = 1.0 / z;
    }
    if (!ok) continue;
    const double area = (u[1] - u[0]) * (w[2] - w[0]) - (u[2] - u[0]) * (w[1] - w[0]);
    if (std::abs(area) < 1e-12) continue;
    const int x0 = std::max(0, int(std::ceil(std::min({u[0], u[1], u[2]}) - 1e-4)));
    const int x1 = std::min(size.width - 1, int(std::floor(std::max({u[0], u[1], u[2]}) + 1e-4)));
    const int y0 = std::max(0, int(std::ceil(std::min({w[0], w[1], w[2]}) - 1e-4)));
    const int y1 = std::min(size.height - 1, int(std::floor(std::max({w[0], w[1], w[2]}) + 1e-4)));
    // Pixels on shared edges go to both triangles (float vertices are ~1e-5 px off).
    const double eps = -1e-5;
    for (int y = y0; y <= y1; ++y) {
      float* po = out.ptr<float>(y);
      float* pz = inv_z.ptr<float>(y);
      for (int x = x0; x <= x1; ++x) {
        // Barycentric weights in screen space; 1/z is affine there for a planar triangle.
        const double b0 = ((u[1] - x) * (w[2] - y) - (u[2] - x) * (w[1] - y)) / area;
        const double b1 = ((u[2] - x) * (w[0] - y) - (u[0] - x) * (w[2] - y)) / area;
        const double b2 = 1.0 - b0 - b1;
        if (b0 < eps || b1 < eps || b2 < eps) continue;
        const double izp = b0 * iz[0] + b1 * iz[1] + b2 * iz[2];
        if (izp > pz[x]) {
          pz[x] = float(izp);
          po[x] = float(1.0 / izp);
        }
      }
    }
  }
  return out;
}

MeshDepthError measure_mesh_depth_error(const DepthMesh& mesh, const cv::Mat& depth_m,
                                        const DepthIntrinsics& intr) {
  MeshDepthError e;
  if (depth_m.empty() || depth_m.type() != CV_32FC1) return e;
  const cv::Mat r = render_mesh_depth(mesh, intr, depth_m.size());
  std::vector<float> errs, rel;
  std::size_t n_known = 0;
  double sum = 0;
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* pd = depth_m.ptr<float>(y);
    const float* pr = r.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      if (!known(pd[x])) continue;
      ++n_known;
      if (!std::isfinite(pr[x])) continue;
      const float d = std::abs(pr[x] - pd[x]);
      errs.push_back(d);
      rel.push_back(d / pd[x]);
      sum += d;
    }
  }
  if (errs.empty()) return e;
  e.coverage = double(errs.size()) / double(n_known);
  e.mean_error_m = sum / double(errs.size());
  const std::size_t k99 = std::min(errs.size() - 1, std::size_t(0.99 * double(errs.size())));
  std::nth_element(errs.begin(), errs.begin() + k99, errs.end());
  e.p99_error_m = errs[k99];
  e.max_error_m = *std::max_element(errs.begin() + k99, errs.end());
  std::nth_element(rel.begin(), rel.begin() + k99, rel.end());
  e.p99_relative_error = rel[k99];
  e.max_relative_error = *std::max_element(rel.begin() + k99, rel.end());
  return e;
}

double max_mesh_depth_error(const DepthMesh& mesh, const cv::Mat& depth_m,
                            const DepthIntrinsics& intr) {
  if (depth_m.empty() || depth_m.type() != CV_32FC1) return 0;
  const cv::Mat r = render_mesh_depth(mesh, intr, depth_m.size());
  float max_error = 0;  // the errors are >= 0: 0 also stands for "no pixel in both"
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* pd = depth_m.ptr<float>(y);
    const float* pr = r.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x)
      if (known(pd[x]) && std::isfinite(pr[x]))
        max_error = std::max(max_error, std::abs(pr[x] - pd[x]));
  }
  return max_error;
}

Result<void, StereoError> write_ply(const std::string& path, const DepthMesh& mesh) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return fail(StereoError::kIo, "write_ply: cannot open '" + path + "' for writing");
  std::fprintf(f,
               "ply\nformat binary_little_endian 1.0\ncomment argraph depth mesh, metres, "
               "camera optical frame\nelement vertex %zu\nproperty float x\nproperty float y\n"
               "property float z\nelement face %zu\nproperty list uchar uint vertex_indices\n"
               "end_header\n",
               mesh.vertex_count(), mesh.triangle_count());
  bool ok = std::fwrite(mesh.vertices_m.data(), sizeof(float), mesh.vertices_m.size(), f) ==
            mesh.vertices_m.size();
  for (std::size_t t = 0; ok && t < mesh.triangle_count(); ++t) {
    const unsigned char three = 3;
    ok = std::fwrite(&three, 1, 1, f) == 1 &&
         std::fwrite(&mesh.indices[3 * t], sizeof(std::uint32_t), 3, f) == 3;
  }
  ok = (std::fclose(f) == 0) && ok;
  if (!ok) return fail(StereoError::kIo, "write_ply: write to '" + path + "' failed");
  return {};
}

}  // namespace argraph::stereo

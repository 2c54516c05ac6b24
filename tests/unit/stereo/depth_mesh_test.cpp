#include <argraph/stereo/depth_mesh.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include <gtest/gtest.h>

namespace argraph::stereo {
namespace {

constexpr int kW = 160, kH = 120;
const DepthIntrinsics kIntr{200, 200, 80, 60};

// Depth of the plane n . p = 2 (camera frame) along each pixel's ray.
cv::Mat slanted_plane() {
  cv::Mat z(kH, kW, CV_32FC1);
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) {
      const double x = (u - kIntr.cx_px) / kIntr.fx_px, y = (v - kIntr.cy_px) / kIntr.fy_px;
      z.at<float>(v, u) = float(2.0 / (0.3 * x + 0.2 * y + 1.0));
    }
  return z;
}

TEST(DepthMesh, PlaneTessellationRendersBackItsDepth) {
  const cv::Mat z = slanted_plane();
  auto m = tessellate_depth(z, kIntr, 1, 0.05);
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->triangle_count(), std::size_t(2 * (kW - 1) * (kH - 1)));
  const auto e = measure_mesh_depth_error(*m, z, kIntr);
  EXPECT_LT(e.max_error_m, 1e-4);
  EXPECT_DOUBLE_EQ(e.coverage, 1.0);
}

TEST(DepthMesh, TrianglesAreCounterClockwiseSeenFromTheCamera) {
  auto m = tessellate_depth(slanted_plane(), kIntr, 4, 0.05);
  ASSERT_TRUE(m);
  const auto& v = m->vertices_m;
  for (std::size_t t = 0; t < m->indices.size(); t += 3) {
    double u[3], w[3];
    for (int k = 0; k < 3; ++k) {
      const std::size_t i = 3 * m->indices[t + k];
      u[k] = v[i] / v[i + 2];
      w[k] = v[i + 1] / v[i + 2];
    }
    // In image coordinates (y down), counter-clockwise on screen has a negative cross product.
    const double cross = (u[1] - u[0]) * (w[2] - w[0]) - (u[2] - u[0]) * (w[1] - w[0]);
    ASSERT_LT(cross, 0) << "triangle " << t / 3;
  }
}

TEST(DepthMesh, DecimatedPlaneHitsTheTargetWithoutError) {
  MeshOptions o;
  o.grid_step_px = 1;
  o.target_triangles = 200;
  const cv::Mat z = slanted_plane();
  auto r = build_depth_mesh(z, kIntr, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->summary.triangles_before, std::size_t(2 * (kW - 1) * (kH - 1)));
  EXPECT_LE(r->summary.triangles_after, 200u);
  EXPECT_GT(r->summary.triangles_after, 0u);
  const auto e = measure_mesh_depth_error(r->mesh, z, kIntr);
  EXPECT_LT(e.max_error_m, 1e-3);
  EXPECT_GT(e.coverage, 0.99);
}

TEST(DepthMesh, DoesNotBridgeADepthDiscontinuity) {
  cv::Mat z(kH, kW, CV_32FC1, cv::Scalar(1.0f));
  z(cv::Rect(kW / 2, 0, kW / 2, kH)) = 2.0f;
  for (auto method : {DecimationMethod::kNone, DecimationMethod::kMeshopt,
                      DecimationMethod::kGridSubsample}) {
    MeshOptions o;
    o.method = method;
    o.target_triangles = 100;
    auto r = build_depth_mesh(z, kIntr, o);
    ASSERT_TRUE(r);
    const auto& v = r->mesh.vertices_m;
    for (std::size_t t = 0; t < r->mesh.indices.size(); t += 3) {
      const float z0 = v[3 * r->mesh.indices[t] + 2], z1 = v[3 * r->mesh.indices[t + 1] + 2],
                  z2 = v[3 * r->mesh.indices[t + 2] + 2];
      ASSERT_LT(std::max({z0, z1, z2}) / std::min({z0, z1, z2}), 1.05);
    }
    const auto e = measure_mesh_depth_error(r->mesh, z, kIntr);
    EXPECT_LT(e.max_error_m, 1e-3) << int(method);
    // The gap left at the step is one grid cell wide: wide for the coarse grid baseline.
    EXPECT_GT(e.coverage, method == DecimationMethod::kGridSubsample ? 0.75 : 0.95) << int(method);
  }
}

TEST(DepthMesh, MaxErrorAloneIsTheFullMeasuresMaximum) {
  // A curved surface with noise, decimated hard: errors of many sizes, and unknown pixels.
  cv::Mat z(kH, kW, CV_32FC1);
  cv::randu(z, cv::Scalar(0.0f), cv::Scalar(0.02f));
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) z.at<float>(v, u) += float(1.5 + 0.3 * std::sin(u * 0.1) * v / kH);
  z(cv::Rect(10, 10, 20, 15)) = std::numeric_limits<float>::quiet_NaN();
  MeshOptions o;
  o.target_triangles = 150;
  auto r = build_depth_mesh(z, kIntr, o);
  ASSERT_TRUE(r) << r.error().message;
  const auto full = measure_mesh_depth_error(r->mesh, z, kIntr);
  ASSERT_GT(full.max_error_m, 0.01);  // the decimation left real error to find
  EXPECT_EQ(max_mesh_depth_error(r->mesh, z, kIntr), full.max_error_m);
  // Nothing to compare: 0, as the full measure says.
  EXPECT_EQ(max_mesh_depth_error(DepthMesh{}, z, kIntr), 0.0);
  EXPECT_EQ(max_mesh_depth_error(r->mesh, cv::Mat(kH, kW, CV_8UC1), kIntr), 0.0);
}

TEST(DepthMesh, UnknownDepthGivesNoTriangles) {
  cv::Mat z(kH, kW, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  auto r = build_depth_mesh(z, kIntr);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->mesh.triangle_count(), 0u);
  EXPECT_EQ(r->mesh.vertex_count(), 0u);
  z(cv::Rect(10, 10, 20, 20)) = 1.5f;
  z.at<float>(15, 15) = std::numeric_limits<float>::infinity();
  auto r2 = tessellate_depth(z, kIntr, 1, 0.05);
  ASSERT_TRUE(r2);
  // The 4 quads around the unknown vertex each keep the triangle that avoids it.
  EXPECT_EQ(r2->triangle_count(), std::size_t(2 * 19 * 19 - 4));
}

TEST(DepthMesh, BadInputIsAnError) {
  EXPECT_FALSE(tessellate_depth(cv::Mat(), kIntr, 1, 0.05));
  EXPECT_FALSE(tessellate_depth(cv::Mat(4, 4, CV_8UC1), kIntr, 1, 0.05));
  EXPECT_FALSE(tessellate_depth(slanted_plane(), DepthIntrinsics{}, 1, 0.05));
  MeshOptions o;
  o.grid_step_px = 0;
  auto r = build_depth_mesh(slanted_plane(), kIntr, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, StereoError::kInvalidOptions);
}

TEST(DepthMesh, WritesBinaryPly) {
  auto m = tessellate_depth(slanted_plane(), kIntr, 8, 0.05);
  ASSERT_TRUE(m);
  const std::string path = ::testing::TempDir() + "/argraph_depth_mesh_test.ply";
  ASSERT_TRUE(write_ply(path, *m));
  std::ifstream f(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_NE(text.find("element vertex " + std::to_string(m->vertex_count())), std::string::npos);
  EXPECT_NE(text.find("element face " + std::to_string(m->triangle_count())), std::string::npos);
  const std::size_t header = text.find("end_header\n") + 11;
  EXPECT_EQ(text.size() - header, m->vertices_m.size() * 4 + m->triangle_count() * 13);
  std::remove(path.c_str());
  EXPECT_FALSE(write_ply("/nonexistent-dir/x.ply", *m));
}

}  // namespace
}  // namespace argraph::stereo

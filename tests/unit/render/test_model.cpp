// Models: generated boxes and spheres, and files written by the test (OBJ, PLY, glTF) read
// back through assimp and rendered.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "render_test_util.h"

namespace argraph::render {
namespace {

namespace fs = std::filesystem;

class ModelFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("argraph_render_models_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const auto p = (dir_ / name).string();
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  fs::path dir_;
};

// A 0.2 m square in the z = 0 plane (two triangles).
const char* kSquareObj =
    "v -0.1 -0.1 0\nv 0.1 -0.1 0\nv 0.1 0.1 0\nv -0.1 0.1 0\n"
    "f 1 2 3\nf 1 3 4\n";

TEST(Model, BoxHasTwelveOutwardFacingTriangles) {
  const Model m = make_box(1, 2, 3);
  ASSERT_EQ(m.parts.size(), 1u);
  EXPECT_EQ(m.triangle_count(), 12u);
  EXPECT_EQ(m.vertex_count(), 24u);
  const auto& p = m.parts[0];
  for (size_t t = 0; t < p.indices.size(); t += 3) {
    Eigen::Vector3f v[3];
    for (int k = 0; k < 3; ++k) v[k] = Eigen::Vector3f(&p.positions_m[3 * p.indices[t + size_t(k)]]);
    const Eigen::Vector3f n = (v[1] - v[0]).cross(v[2] - v[0]);
    EXPECT_GT(n.dot(v[0]), 0.f) << "triangle " << t / 3 << " faces inward";
  }
}

TEST(Model, SphereHasRequestedTriangleCount) {
  const Model m = make_sphere(1.0, 50, 100);
  EXPECT_EQ(m.triangle_count(), 2u * 50 * 100 - 2 * 100);
}

TEST(Model, BoxSpecParsesSizesAndRejectsGarbage) {
  auto m = load_model_spec("box:0.1,0.2,0.3");
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->triangle_count(), 12u);
  EXPECT_FALSE(load_model_spec("box:0.1,0.2"));
  EXPECT_FALSE(load_model_spec("box:0.1,-1,0.3"));
  EXPECT_FALSE(load_model_spec("box:a,b,c"));
}

TEST_F(ModelFiles, MissingFileErrorNamesThePath) {
  auto m = load_model((dir_ / "nope.obj").string());
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().code, RenderError::kModel);
  EXPECT_NE(m.error().message.find("nope.obj"), std::string::npos);
}

TEST_F(ModelFiles, UnreadableFileIsAnError) {
  auto m = load_model(write("junk.ply", "this is not a ply file\n"));
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("junk.ply"), std::string::npos);
}

TEST_F(ModelFiles, ReadsObjWithMaterialColour) {
  write("sq.mtl", "newmtl red\nKd 1 0 0\n");
  auto m = load_model(write("sq.obj", std::string("mtllib sq.mtl\nusemtl red\n") + kSquareObj));
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->triangle_count(), 2u);
  EXPECT_FLOAT_EQ(m->parts[0].color_rgba[0], 1.0f);
  EXPECT_FLOAT_EQ(m->parts[0].color_rgba[1], 0.0f);
  EXPECT_EQ(m->parts[0].normals.size(), m->parts[0].positions_m.size());
}

TEST_F(ModelFiles, ReadsAsciiPly) {
  auto m = load_model(write("sq.ply",
                            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                            "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                            "end_header\n-0.1 -0.1 0\n0.1 -0.1 0\n0.1 0.1 0\n-0.1 0.1 0\n3 0 1 2\n3 0 2 3\n"));
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->triangle_count(), 2u);
}

TEST_F(ModelFiles, ReadsGltfWithEmbeddedBuffer) {
  // Positions (4 x vec3 float) then indices (6 x uint16), base64 in a data URI.
  const float pos[12] = {-0.1f, -0.1f, 0, 0.1f, -0.1f, 0, 0.1f, 0.1f, 0, -0.1f, 0.1f, 0};
  const std::uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
  std::string bytes(reinterpret_cast<const char*>(pos), sizeof pos);
  bytes.append(reinterpret_cast<const char*>(idx), sizeof idx);
  static const char* b64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string enc;
  for (size_t i = 0; i < bytes.size(); i += 3) {
    unsigned n = unsigned(uchar(bytes[i])) << 16;
    if (i + 1 < bytes.size()) n |= unsigned(uchar(bytes[i + 1])) << 8;
    if (i + 2 < bytes.size()) n |= unsigned(uchar(bytes[i + 2]));
    enc += b64[(n >> 18) & 63];
    enc += b64[(n >> 12) & 63];
    enc += i + 1 < bytes.size() ? b64[(n >> 6) & 63] : '=';
    enc += i + 2 < bytes.size() ? b64[n & 63] : '=';
  }
  const std::string gltf =
      R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"material":0}]}],)"
      R"("materials":[{"pbrMetallicRoughness":{"baseColorFactor":[0,0,1,1]}}],)"
      R"("buffers":[{"byteLength":60,"uri":"data:application/octet-stream;base64,)" + enc + R"("}],)"
      R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":12}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-0.1,-0.1,0],"max":[0.1,0.1,0]},)"
      R"({"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}]})";
  auto m = load_model(write("sq.gltf", gltf));
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->triangle_count(), 2u);
  EXPECT_FLOAT_EQ(m->parts[0].color_rgba[2], 1.0f);
}

TEST_F(ModelFiles, TexturedObjIsDrawnWithItsTexture) {
  // A 2x2 texture: left column green, right column blue (BGR).
  cv::Mat tex(2, 2, CV_8UC3);
  tex.col(0).setTo(cv::Scalar(0, 255, 0));
  tex.col(1).setTo(cv::Scalar(255, 0, 0));
  cv::imwrite((dir_ / "tex.png").string(), tex);
  write("t.mtl", "newmtl t\nKd 1 1 1\nmap_Kd tex.png\n");
  auto m = load_model(write("t.obj",
                            "mtllib t.mtl\nusemtl t\n"
                            "v -0.1 -0.1 0\nv 0.1 -0.1 0\nv 0.1 0.1 0\nv -0.1 0.1 0\n"
                            "vt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nvn 0 0 -1\n"
                            "f 1/1/1 3/3/1 2/2/1\nf 1/1/1 4/4/1 3/3/1\n"));  // facing the camera
  ASSERT_TRUE(m) << m.error().message;
  ASSERT_FALSE(m->parts[0].texture_bgr.empty());
  const auto cam = scene::CameraModel::pinhole(64, 64, 100, 100, 31.5, 31.5);
  RendererOptions options;
  options.mode = OcclusionMode::kNone;
  options.ambient = 1.0f;
  options.diffuse = 0.0f;
  auto r = OcclusionRenderer::create(cam, options);
  ASSERT_TRUE(r) << r.error().message;
  auto id = r->add_model(*m);
  ASSERT_TRUE(id) << id.error().message;
  VirtualObject o{*id, testing::pose(0, 0, 0.5), ParentFrame::kCamera, {}, {}};
  FrameInput in;
  in.objects = std::span<const VirtualObject>(&o, 1);
  FrameOutputs out;
  ASSERT_TRUE(r->render(in, {}, &out));
  const cv::Vec3b left = out.composite.at<cv::Vec3b>(32, 25), right = out.composite.at<cv::Vec3b>(32, 38);
  EXPECT_GT(left[1], 200);
  EXPECT_LT(left[0], 60);
  EXPECT_GT(right[0], 200);
  EXPECT_LT(right[1], 60);
}

TEST(Model, BackFacesAreCulledOnlyWhenAsked) {
  // One triangle wound counter-clockwise seen from +z: its back faces the camera at z = -0.5.
  Model tri;
  tri.name = "triangle";
  tri.parts.resize(1);
  tri.parts[0].positions_m = {-0.1f, -0.1f, 0, 0.1f, -0.1f, 0, 0, 0.1f, 0};
  tri.parts[0].indices = {0, 1, 2};
  const auto cam = scene::CameraModel::pinhole(64, 64, 100, 100, 31.5, 31.5);
  for (const bool cull : {true, false}) {
    RendererOptions options;
    options.mode = OcclusionMode::kNone;
    options.cull_back_faces = cull;
    auto r = OcclusionRenderer::create(cam, options);
    ASSERT_TRUE(r) << r.error().message;
    const auto id = *r->add_model(tri);
    VirtualObject o{id, testing::pose(0, 0, 0.5), ParentFrame::kCamera, {}, {}};
    FrameInput in;
    in.objects = std::span<const VirtualObject>(&o, 1);
    FrameOutputs out;
    ASSERT_TRUE(r->render(in, OutputSelection{false, false, true}, &out));
    EXPECT_EQ(cv::countNonZero(out.mask) > 0, !cull) << "cull_back_faces " << cull;
  }
}

TEST(Model, BackFaceCullingKeepsTheFrontOfAMirroredModel) {
  // A closed box half in front of a wall at its centre's depth: only its front face shows.
  // Mirrored (det -1, x -> -x) every triangle winds the other way; culling must still drop
  // the back faces, not the front ones (which would leave nothing in front of the wall).
  const auto cam = scene::CameraModel::pinhole(64, 64, 100, 100, 31.5, 31.5);
  const cv::Mat wall(64, 64, CV_32FC1, cv::Scalar(0.5f));
  cv::Mat masks[2][2];  // [mirrored][cull]
  for (const bool mirrored : {false, true}) {
    for (const bool cull : {false, true}) {
      RendererOptions options;
      options.cull_back_faces = cull;
      auto r = OcclusionRenderer::create(cam, options);
      ASSERT_TRUE(r) << r.error().message;
      const auto id = *r->add_model(make_box(0.1, 0.08, 0.1));
      scene::Pose T = testing::pose(0.01, 0, 0.5);
      if (mirrored) T.linear() = Eigen::Vector3d(-1, 1, 1).asDiagonal();
      ASSERT_EQ(T.linear().determinant() < 0, mirrored);
      VirtualObject o{id, T, ParentFrame::kCamera, {}, {}};
      FrameInput in;
      in.depth_m = wall;
      in.objects = std::span<const VirtualObject>(&o, 1);
      FrameOutputs out;
      ASSERT_TRUE(r->render(in, OutputSelection{false, false, true}, &out));
      masks[mirrored][cull] = out.mask.clone();
    }
  }
  // Front face 0.1 x 0.08 m at z = 0.45 m: ~22 x 18 px.
  EXPECT_GT(cv::countNonZero(masks[0][0]), 300);
  for (const bool mirrored : {false, true})
    EXPECT_EQ(cv::countNonZero(masks[mirrored][1] != masks[mirrored][0]), 0)
        << "mirrored " << mirrored << ": culling changed the mask";
  EXPECT_EQ(cv::countNonZero(masks[1][1] != masks[0][0]), 0) << "the box is symmetric in x";
}

TEST(Model, EmptyModelIsRejectedOnUpload) {
  auto r = OcclusionRenderer::create(scene::CameraModel::pinhole(32, 32, 30, 30, 16, 16));
  ASSERT_TRUE(r) << r.error().message;
  Model empty;
  empty.name = "empty";
  auto id = r->add_model(empty);
  ASSERT_FALSE(id);
  EXPECT_EQ(id.error().code, RenderError::kModel);
  Model bad = make_box(1, 1, 1);
  bad.parts[0].indices.push_back(1000);
  bad.parts[0].indices.push_back(0);
  bad.parts[0].indices.push_back(1);
  EXPECT_FALSE(r->add_model(bad));
}

}  // namespace
}  // namespace argraph::render

namespace argraph::render {
namespace {

cv::Mat render_sphere(OcclusionRenderer& r, ModelId id, double z, FrameStats* stats) {
  VirtualObject o{id, testing::pose(0.05, -0.03, z), ParentFrame::kCamera, {}, {}};
  FrameInput in;
  in.objects = std::span<const VirtualObject>(&o, 1);
  FrameOutputs out;
  EXPECT_TRUE(r.render(in, OutputSelection{false, false, true}, &out));
  *stats = out.stats;
  return out.mask;
}

TEST(LevelOfDetail, DistantModelsDrawFewerTrianglesWithTheSameSilhouette) {
  const auto cam = scene::CameraModel::pinhole(320, 240, 300, 300, 159.5, 119.5);
  RendererOptions lod, full;
  lod.mode = full.mode = OcclusionMode::kNone;
  full.lod_max_error_px = 0;
  auto a = OcclusionRenderer::create(cam, lod);
  auto b = OcclusionRenderer::create(cam, full);
  ASSERT_TRUE(a && b);
  const Model sphere = make_sphere(0.1, 51, 100);
  ASSERT_TRUE(a->make_current());
  const auto ia = *a->add_model(sphere);
  ASSERT_TRUE(a->wait_for_levels_of_detail());
  ASSERT_TRUE(b->make_current());
  const auto ib = *b->add_model(sphere);
  ASSERT_TRUE(b->wait_for_levels_of_detail());
  for (const double z : {0.5, 1.5, 4.0}) {
    FrameStats sa, sb;
    ASSERT_TRUE(a->make_current());
    const cv::Mat ma = render_sphere(*a, ia, z, &sa);
    ASSERT_TRUE(b->make_current());
    const cv::Mat mb = render_sphere(*b, ib, z, &sb);
    EXPECT_EQ(sb.triangles_drawn, sphere.triangle_count());
    EXPECT_EQ(sa.triangles_full, sphere.triangle_count());
    if (z > 1.0) {
      EXPECT_LT(sa.triangles_drawn * 2, sa.triangles_full) << "z " << z;
    }
    EXPECT_EQ(testing::mismatches_outside(ma, mb, testing::boundary_band(mb)), 0) << "z " << z;
  }
}

}  // namespace
}  // namespace argraph::render

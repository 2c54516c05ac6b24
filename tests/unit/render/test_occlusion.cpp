// The analytic scene: a wall at 2 m, a real box whose front face is at 1 m, and a virtual
// cube straddling the box edge and the wall. Every mode must match the ray-cast expectation
// outside a 1 px boundary band, and the modes must agree with each other.
#include <gtest/gtest.h>

#include <limits>
#include <vector>

#include "render_test_util.h"

namespace argraph::render {
namespace {

using testing::pose;

constexpr double kWallZ = 2.0;
constexpr double kBoxHalf = 0.3;   // real box front face: |x|, |y| <= 0.3 at z = 1
constexpr double kBoxFrontZ = 1.0;
constexpr double kBoxDepth = 0.4;

class AnalyticScene : public ::testing::Test {
 protected:
  void SetUp() override {
    cam_ = scene::CameraModel::pinhole(160, 120, 150.0, 150.0, 79.5, 59.5);
    // Virtual cube: rotated, behind the real box on its left part, crossing the wall.
    cube_size_ = Eigen::Vector3d(0.5, 0.5, 0.5);
    T_camera_cube_ = pose(0.42, 0.05, 1.8, 0.35, 0.5, 0.2);
    image_ = cv::Mat(cam_.height_px, cam_.width_px, CV_8UC3);
    for (int v = 0; v < image_.rows; ++v)
      for (int u = 0; u < image_.cols; ++u)
        image_.at<cv::Vec3b>(v, u) = cv::Vec3b(uchar(u), uchar(v), 90);
    depth_ = cv::Mat(cam_.height_px, cam_.width_px, CV_32FC1);
    expected_ = cv::Mat(cam_.height_px, cam_.width_px, CV_8UC1);
    unoccluded_ = expected_.clone();
    for (int v = 0; v < depth_.rows; ++v)
      for (int u = 0; u < depth_.cols; ++u) {
        const Eigen::Vector3d dir = testing::pixel_ray(cam_, u, v);
        const bool on_box = std::abs(dir.x() * kBoxFrontZ) <= kBoxHalf &&
                            std::abs(dir.y() * kBoxFrontZ) <= kBoxHalf;
        const double real_z = on_box ? kBoxFrontZ : kWallZ;
        depth_.at<float>(v, u) = float(real_z);
        const auto z = testing::ray_box_depth(dir, T_camera_cube_, cube_size_);
        unoccluded_.at<uchar>(v, u) = z ? 255 : 0;
        expected_.at<uchar>(v, u) = (z && *z < real_z) ? 255 : 0;
      }
    band_ = testing::boundary_band(expected_);
    auto r = OcclusionRenderer::create(cam_);
    ASSERT_TRUE(r) << r.error().message;
    renderer_.emplace(std::move(*r));
    cube_ = *renderer_->add_model(make_box(cube_size_.x(), cube_size_.y(), cube_size_.z()));
    wall_ = *renderer_->add_model(make_box(20, 20, 0.01));
    real_box_ = *renderer_->add_model(make_box(2 * kBoxHalf, 2 * kBoxHalf, kBoxDepth));
  }

  std::vector<PhantomObject> phantoms(bool with_wall) const {
    std::vector<PhantomObject> p;
    if (with_wall) p.push_back({wall_, pose(0, 0, kWallZ + 0.005), ParentFrame::kCamera});
    p.push_back({real_box_, pose(0, 0, kBoxFrontZ + kBoxDepth / 2), ParentFrame::kCamera});
    return p;
  }

  // Wall quad and box front face in the camera frame, as a depth mesh would give them.
  void depth_mesh(std::vector<float>* vertices, std::vector<std::uint32_t>* indices) const {
    const double w = 10.0, b = kBoxHalf;
    *vertices = {float(-w), float(-w), float(kWallZ), float(w), float(-w), float(kWallZ),
                 float(w),  float(w),  float(kWallZ), float(-w), float(w), float(kWallZ),
                 float(-b), float(-b), float(kBoxFrontZ), float(b), float(-b), float(kBoxFrontZ),
                 float(b),  float(b),  float(kBoxFrontZ), float(-b), float(b), float(kBoxFrontZ)};
    *indices = {0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7};
  }

  FrameOutputs render(OcclusionMode mode, const cv::Mat& depth, const std::vector<PhantomObject>& ph,
                      DepthMeshView mesh = {}) {
    renderer_->set_mode(mode);
    VirtualObject o;
    o.model = cube_;
    o.T_parent_object = T_camera_cube_;
    o.color_rgba = std::array<float, 4>{1.0f, 0.2f, 0.1f, 1.0f};
    FrameInput in;
    in.image = image_;
    in.depth_m = depth;
    in.depth_mesh = mesh;
    in.objects = std::span<const VirtualObject>(&o, 1);
    in.phantoms = ph;
    FrameOutputs out;
    OutputSelection sel;
    sel.key = sel.mask = true;
    auto ok = renderer_->render(in, sel, &out);
    EXPECT_TRUE(ok) << (ok ? "" : ok.error().message);
    return out;
  }

  // Composite = image where the mask is 0, = key where it is 255; key black where mask 0.
  void expect_consistent_outputs(const FrameOutputs& out) {
    int bad = 0;
    for (int v = 0; v < image_.rows; ++v)
      for (int u = 0; u < image_.cols; ++u) {
        const bool m = out.mask.at<uchar>(v, u) != 0;
        const cv::Vec3b c = out.composite.at<cv::Vec3b>(v, u), k = out.key.at<cv::Vec3b>(v, u);
        if (m ? (c != k || k == cv::Vec3b(0, 0, 0)) : (c != image_.at<cv::Vec3b>(v, u) || k != cv::Vec3b(0, 0, 0)))
          ++bad;
      }
    EXPECT_EQ(bad, 0);
  }

  scene::CameraModel cam_;
  Eigen::Vector3d cube_size_;
  Eigen::Isometry3d T_camera_cube_;
  cv::Mat image_, depth_, expected_, unoccluded_, band_;
  std::optional<OcclusionRenderer> renderer_;
  ModelId cube_ = 0, wall_ = 0, real_box_ = 0;
};

TEST_F(AnalyticScene, SceneHasVisibleAndHiddenPartsOfTheCube) {
  EXPECT_GT(cv::countNonZero(expected_), 300);
  EXPECT_GT(cv::countNonZero(unoccluded_) - cv::countNonZero(expected_), 300);
  EXPECT_LT(cv::countNonZero(band_), expected_.total() / 10);
  std::printf("visible %d, hidden %d, band %d\n", cv::countNonZero(expected_),
              cv::countNonZero(unoccluded_) - cv::countNonZero(expected_), cv::countNonZero(band_));
}

TEST_F(AnalyticScene, ZBufferModeMatchesAnalyticVisibility) {
  const FrameOutputs out = render(OcclusionMode::kZBuffer, depth_, {});
  EXPECT_EQ(testing::mismatches_outside(out.mask, expected_, band_), 0);
  expect_consistent_outputs(out);
}

TEST_F(AnalyticScene, EveryDepthUploadPathMatchesAnalyticVisibility) {
  for (const auto path : {RendererOptions::DepthUpload::kFragmentTest, RendererOptions::DepthUpload::kGpuPass,
                          RendererOptions::DepthUpload::kCpu}) {
    RendererOptions options;
    options.depth_upload = path;
    auto r = OcclusionRenderer::create(cam_, options);
    ASSERT_TRUE(r) << r.error().message;
    const auto cube = *r->add_model(make_box(cube_size_.x(), cube_size_.y(), cube_size_.z()));
    cv::Mat unknown = depth_.clone();
    unknown(cv::Rect(0, 0, 160, 60)).setTo(std::numeric_limits<float>::quiet_NaN());
    for (const cv::Mat* depth : {&depth_, &unknown}) {
      const VirtualObject o{cube, T_camera_cube_, ParentFrame::kCamera, {}, {}};
      FrameInput in;
      in.depth_m = *depth;
      in.objects = std::span<const VirtualObject>(&o, 1);
      FrameOutputs out;
      ASSERT_TRUE(r->render(in, OutputSelection{false, false, true}, &out));
      // Top half unknown: there the cube shows wherever it is.
      cv::Mat want = expected_.clone();
      if (depth == &unknown) unoccluded_(cv::Rect(0, 0, 160, 60)).copyTo(want(cv::Rect(0, 0, 160, 60)));
      EXPECT_EQ(testing::mismatches_outside(out.mask, want, testing::boundary_band(want)), 0)
          << "path " << int(path) << (depth == &unknown ? " with unknown depth" : "");
    }
  }
  renderer_->make_current().value();
}

TEST_F(AnalyticScene, ModelModeMatchesAnalyticVisibility) {
  const FrameOutputs out = render(OcclusionMode::kModel, {}, phantoms(true));
  EXPECT_EQ(testing::mismatches_outside(out.mask, expected_, band_), 0);
  expect_consistent_outputs(out);
}

TEST_F(AnalyticScene, MeshModeMatchesAnalyticVisibility) {
  std::vector<float> vertices;
  std::vector<std::uint32_t> indices;
  depth_mesh(&vertices, &indices);
  const FrameOutputs out = render(OcclusionMode::kMesh, {}, {}, DepthMeshView{vertices, indices});
  EXPECT_EQ(testing::mismatches_outside(out.mask, expected_, band_), 0);
  expect_consistent_outputs(out);
}

TEST_F(AnalyticScene, MixedModeTakesWallFromDepthAndBoxFromModel) {
  const cv::Mat wall_only(depth_.size(), CV_32FC1, cv::Scalar(kWallZ));
  const FrameOutputs out = render(OcclusionMode::kMixed, wall_only, phantoms(false));
  EXPECT_EQ(testing::mismatches_outside(out.mask, expected_, band_), 0);
  expect_consistent_outputs(out);
}

TEST_F(AnalyticScene, ModelZBufferAndMeshAgree) {
  std::vector<float> vertices;
  std::vector<std::uint32_t> indices;
  depth_mesh(&vertices, &indices);
  const cv::Mat z = render(OcclusionMode::kZBuffer, depth_, {}).mask;
  const cv::Mat m = render(OcclusionMode::kModel, {}, phantoms(true)).mask;
  const cv::Mat s = render(OcclusionMode::kMesh, {}, {}, DepthMeshView{vertices, indices}).mask;
  EXPECT_EQ(testing::mismatches_outside(z, m, band_), 0);
  EXPECT_EQ(testing::mismatches_outside(z, s, band_), 0);
}

TEST_F(AnalyticScene, NoneModeDrawsVirtualOverReal) {
  const FrameOutputs out = render(OcclusionMode::kNone, depth_, phantoms(true));
  const cv::Mat band = testing::boundary_band(unoccluded_);
  EXPECT_EQ(testing::mismatches_outside(out.mask, unoccluded_, band), 0);
  expect_consistent_outputs(out);
}

TEST_F(AnalyticScene, UnknownDepthNeverOccludes) {
  cv::Mat depth(depth_.size(), CV_32FC1);
  const float unknown[] = {std::numeric_limits<float>::quiet_NaN(),
                           std::numeric_limits<float>::infinity(), 0.0f, -1.0f,
                           -std::numeric_limits<float>::infinity()};
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) depth.at<float>(v, u) = unknown[(u / 7 + v / 5) % 5];
  const FrameOutputs out = render(OcclusionMode::kZBuffer, depth, {});
  const cv::Mat band = testing::boundary_band(unoccluded_);
  EXPECT_EQ(testing::mismatches_outside(out.mask, unoccluded_, band), 0);
}

TEST_F(AnalyticScene, MissingDepthMapMeansUnknownDepth) {
  const FrameOutputs out = render(OcclusionMode::kZBuffer, {}, {});
  EXPECT_EQ(testing::mismatches_outside(out.mask, unoccluded_, testing::boundary_band(unoccluded_)), 0);
}

TEST_F(AnalyticScene, DepthCloserThanNearOccludesEverything) {
  const cv::Mat close(depth_.size(), CV_32FC1, cv::Scalar(0.01));  // near is 0.05 m
  const FrameOutputs out = render(OcclusionMode::kZBuffer, close, {});
  EXPECT_EQ(cv::countNonZero(out.mask), 0);
}

TEST_F(AnalyticScene, DepthBeyondFarNeverOccludes) {
  const cv::Mat far(depth_.size(), CV_32FC1, cv::Scalar(1000.0));  // far is 100 m
  const FrameOutputs out = render(OcclusionMode::kZBuffer, far, {});
  EXPECT_EQ(testing::mismatches_outside(out.mask, unoccluded_, testing::boundary_band(unoccluded_)), 0);
}

TEST_F(AnalyticScene, ObjectsOutsideNearFarAreNotDrawn) {
  VirtualObject beyond{cube_, pose(0, 0, 150.0), ParentFrame::kCamera, OcclusionMode::kNone, {}};
  VirtualObject before{real_box_, pose(0, 0, 0.02), ParentFrame::kCamera, OcclusionMode::kNone, {}};
  const std::vector<VirtualObject> objects{beyond};
  FrameInput in;
  in.objects = objects;
  FrameOutputs out;
  OutputSelection sel{false, false, true};
  ASSERT_TRUE(renderer_->render(in, sel, &out));
  EXPECT_EQ(cv::countNonZero(out.mask), 0);
  // A 1 cm cube 2 cm in front of the camera lies entirely closer than near (5 cm).
  const auto tiny = renderer_->add_model(make_box(0.01, 0.01, 0.01));
  ASSERT_TRUE(tiny);
  before.model = *tiny;
  const std::vector<VirtualObject> objects2{before};
  in.objects = objects2;
  ASSERT_TRUE(renderer_->render(in, sel, &out));
  EXPECT_EQ(cv::countNonZero(out.mask), 0);
}

TEST_F(AnalyticScene, PerObjectModeOverridesRendererMode) {
  renderer_->set_mode(OcclusionMode::kZBuffer);
  VirtualObject occluded{cube_, T_camera_cube_, ParentFrame::kCamera, {}, {}};
  VirtualObject on_top{cube_, T_camera_cube_, ParentFrame::kCamera, OcclusionMode::kNone, {}};
  for (const auto& [o, want] : {std::pair{occluded, &expected_}, std::pair{on_top, &unoccluded_}}) {
    FrameInput in;
    in.image = image_;
    in.depth_m = depth_;
    in.objects = std::span<const VirtualObject>(&o, 1);
    FrameOutputs out;
    ASSERT_TRUE(renderer_->render(in, OutputSelection{false, false, true}, &out));
    EXPECT_EQ(testing::mismatches_outside(out.mask, *want, testing::boundary_band(*want)), 0);
  }
}

TEST_F(AnalyticScene, VirtualObjectsOfDifferentModesStillOccludeEachOther) {
  // A small cube in front of the big one, drawn unoccluded, hides it where they overlap.
  const auto small = *renderer_->add_model(make_box(0.1, 0.1, 0.1));
  const Eigen::Isometry3d T_small = pose(0.2, 0.05, 1.2);
  const std::vector<VirtualObject> objects{
      {small, T_small, ParentFrame::kCamera, OcclusionMode::kNone, std::array<float, 4>{0, 1, 0, 1}},
      {cube_, T_camera_cube_, ParentFrame::kCamera, OcclusionMode::kZBuffer, std::array<float, 4>{1, 0, 0, 1}}};
  FrameInput in;
  in.depth_m = depth_;
  in.objects = objects;
  FrameOutputs out;
  ASSERT_TRUE(renderer_->render(in, OutputSelection{false, true, true}, &out));
  // Inside the small cube's silhouette the key shows green only.
  int red_inside = 0, green = 0;
  for (int v = 0; v < out.key.rows; ++v)
    for (int u = 0; u < out.key.cols; ++u) {
      const auto z = testing::ray_box_depth(testing::pixel_ray(cam_, u, v), T_small, {0.1, 0.1, 0.1});
      const cv::Vec3b k = out.key.at<cv::Vec3b>(v, u);
      if (k[1] > 0 && k[2] == 0) ++green;
      if (z && k[2] > 0) ++red_inside;
    }
  EXPECT_GT(green, 50);
  EXPECT_LE(red_inside, 40);  // the silhouette's 1 px rim
}

TEST_F(AnalyticScene, WorldFramePosesUseTheCameraPose) {
  const Eigen::Isometry3d T_camera_world = pose(0.1, -0.2, 0.5, 0.1, 0.2, 0.3);
  const VirtualObject in_world{cube_, T_camera_world.inverse() * T_camera_cube_, ParentFrame::kWorld, {}, {}};
  FrameInput in;
  in.depth_m = depth_;
  in.T_camera_world = T_camera_world;
  in.objects = std::span<const VirtualObject>(&in_world, 1);
  FrameOutputs out;
  renderer_->set_mode(OcclusionMode::kZBuffer);
  ASSERT_TRUE(renderer_->render(in, OutputSelection{false, false, true}, &out));
  EXPECT_EQ(testing::mismatches_outside(out.mask, expected_, band_), 0);
}

TEST_F(AnalyticScene, RejectsMismatchedSizesAndUnknownModels) {
  FrameOutputs out;
  FrameInput in;
  in.image = cv::Mat(10, 10, CV_8UC3, cv::Scalar(0));
  auto r1 = renderer_->render(in, {}, &out);
  ASSERT_FALSE(r1);
  EXPECT_EQ(r1.error().code, RenderError::kInvalidArgument);
  EXPECT_NE(r1.error().message.find("10x10"), std::string::npos);
  in.image = cv::Mat();
  in.depth_m = cv::Mat(cam_.height_px, cam_.width_px, CV_64FC1, cv::Scalar(1));
  EXPECT_FALSE(renderer_->render(in, {}, &out));
  in.depth_m = cv::Mat();
  const VirtualObject bogus{999, pose(0, 0, 1), ParentFrame::kCamera, {}, {}};
  in.objects = std::span<const VirtualObject>(&bogus, 1);
  EXPECT_FALSE(renderer_->render(in, {}, &out));
  const std::vector<float> v{0, 0, 1};
  const std::vector<std::uint32_t> idx{0, 0, 5};
  in.objects = {};
  in.depth_mesh = DepthMeshView{v, idx};
  EXPECT_FALSE(renderer_->render(in, {}, &out));
}

TEST_F(AnalyticScene, AcceptsGrayAndBgraImages) {
  cv::Mat gray(image_.size(), CV_8UC1, cv::Scalar(77));
  cv::Mat bgra(image_.size(), CV_8UC4, cv::Scalar(10, 20, 30, 255));
  FrameOutputs out;
  FrameInput in;
  in.image = gray;
  ASSERT_TRUE(renderer_->render(in, {}, &out));
  EXPECT_EQ(out.composite.at<cv::Vec3b>(5, 5), cv::Vec3b(77, 77, 77));
  in.image = bgra;
  ASSERT_TRUE(renderer_->render(in, {}, &out));
  EXPECT_EQ(out.composite.at<cv::Vec3b>(5, 5), cv::Vec3b(10, 20, 30));
}

}  // namespace
}  // namespace argraph::render

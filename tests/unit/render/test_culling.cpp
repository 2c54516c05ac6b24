// Object culling and cropping (RendererOptions::cull_objects, crop_to_objects): objects that
// cannot show are not drawn, only the canvas region the visible objects can cover is drawn
// and read back, and the outputs stay those of drawing every object on the whole canvas.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "render_test_util.h"

namespace argraph::render {
namespace {

using testing::pose;

constexpr double kWallZ = 2.0;

cv::Mat gradient_image(int w, int h) {
  cv::Mat image(h, w, CV_8UC3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) image.at<cv::Vec3b>(v, u) = cv::Vec3b(uchar(u), uchar(v), 90);
  return image;
}

// Pixels where two images of the same size and type differ.
int differing_pixels(const cv::Mat& a, const cv::Mat& b) {
  EXPECT_EQ(a.size(), b.size());
  EXPECT_EQ(a.type(), b.type());
  if (a.size() != b.size() || a.type() != b.type()) return -1;
  int n = 0;
  const size_t bytes = a.elemSize();
  for (int v = 0; v < a.rows; ++v)
    for (int u = 0; u < a.cols; ++u) n += std::memcmp(a.ptr(v, u), b.ptr(v, u), bytes) != 0;
  return n;
}

// Renders one frame with every output selected; a failure fails the test.
FrameOutputs render_all(OcclusionRenderer& r, const cv::Mat& image, const cv::Mat& depth,
                        const std::vector<VirtualObject>& objects,
                        const std::vector<PhantomObject>& phantoms = {}) {
  FrameInput in;
  in.image = image;
  in.depth_m = depth;
  in.objects = objects;
  in.phantoms = phantoms;
  FrameOutputs out;
  auto ok = r.render(in, OutputSelection{true, true, true}, &out);
  EXPECT_TRUE(ok) << (ok ? "" : ok.error().message);
  return out;
}

RendererOptions whole_canvas(RendererOptions o) {
  o.cull_objects = false;
  o.crop_to_objects = false;
  return o;
}

class Culling : public ::testing::Test {
 protected:
  void SetUp() override {
    cam_ = scene::CameraModel::pinhole(160, 120, 150.0, 150.0, 79.5, 59.5);
    image_ = gradient_image(cam_.width_px, cam_.height_px);
    wall_ = cv::Mat(cam_.height_px, cam_.width_px, CV_32FC1, cv::Scalar(kWallZ));
  }

  OcclusionRenderer make(const RendererOptions& options) {
    auto r = OcclusionRenderer::create(cam_, options);
    EXPECT_TRUE(r) << r.error().message;
    return std::move(*r);
  }

  FrameOutputs render(OcclusionRenderer& r, const std::vector<VirtualObject>& objects,
                      const cv::Mat& depth) {
    return render_all(r, image_, depth, objects);
  }

  scene::CameraModel cam_;
  cv::Mat image_, wall_;
};

TEST_F(Culling, ObjectEntirelyBehindTheDepthMapIsNotDrawnAndLeavesTheImage) {
  auto r = make({});
  const ModelId sphere = *r.add_model(make_sphere(0.1, 16, 32));
  EXPECT_TRUE(r.wait_for_levels_of_detail());  // the same levels in every frame
  const std::vector<VirtualObject> objects{
      {sphere, pose(0.1, 0, 3.0), ParentFrame::kCamera, {}, {}}};
  const FrameOutputs out = render(r, objects, wall_);
  EXPECT_EQ(out.stats.objects_culled, 1u);
  EXPECT_EQ(out.stats.triangles_drawn, 0u);
  EXPECT_EQ(out.stats.region_px, 0u);  // nothing visible: no GL work
  EXPECT_EQ(differing_pixels(out.composite, image_), 0);
  EXPECT_EQ(cv::countNonZero(out.mask), 0);
  EXPECT_EQ(differing_pixels(out.key, cv::Mat::zeros(image_.size(), CV_8UC3)), 0);
}

TEST_F(Culling, ObjectCrossingTheRealSurfaceIsDrawn) {
  auto r = make({});
  const ModelId sphere = *r.add_model(make_sphere(0.1, 16, 32));
  EXPECT_TRUE(r.wait_for_levels_of_detail());  // the same levels in every frame
  const std::vector<VirtualObject> objects{
      {sphere, pose(0, 0, kWallZ), ParentFrame::kCamera, {}, {}}};
  const FrameOutputs out = render(r, objects, wall_);
  EXPECT_EQ(out.stats.objects_culled, 0u);
  EXPECT_GT(cv::countNonZero(out.mask), 100);  // the front half sticks out of the wall
}

TEST_F(Culling, ObjectBeforeTheDepthMapIsDrawnWithoutItsTestAndLooksTheSame) {
  // Before the wall (unknown depth under part of it, which never occludes): no fragment can
  // fail the depth map test, so it is skipped; across the wall it is kept. Either way the
  // outputs are those of every object drawn with the test (culling off).
  cv::Mat depth = wall_.clone();
  depth(cv::Rect(70, 50, 10, 10)).setTo(std::numeric_limits<float>::quiet_NaN());
  for (const double z : {1.0, kWallZ}) {
    SCOPED_TRACE(::testing::Message() << "sphere at z " << z);
    FrameOutputs out[2];
    for (int k = 0; k < 2; ++k) {
      auto r = make(k == 0 ? RendererOptions{} : whole_canvas({}));
      const ModelId sphere = *r.add_model(make_sphere(0.1, 16, 32));
      EXPECT_TRUE(r.wait_for_levels_of_detail());
      out[k] = render(r, {{sphere, pose(0, 0, z), ParentFrame::kCamera, {}, {}}}, depth);
    }
    EXPECT_EQ(out[0].stats.objects_without_depth_test, z < kWallZ ? 1u : 0u);
    EXPECT_EQ(out[1].stats.objects_without_depth_test, 0u);
    EXPECT_GT(cv::countNonZero(out[0].mask), 100);
    EXPECT_EQ(differing_pixels(out[0].composite, out[1].composite), 0);
    EXPECT_EQ(differing_pixels(out[0].mask, out[1].mask), 0);
  }
}

TEST_F(Culling, OneUnknownDepthPixelKeepsAnObjectBehindTheWallDrawnThere) {
  auto r = make({});
  const ModelId sphere = *r.add_model(make_sphere(0.1, 16, 32));
  EXPECT_TRUE(r.wait_for_levels_of_detail());  // the same levels in every frame
  const std::vector<VirtualObject> objects{{sphere, pose(0, 0, 3.0), ParentFrame::kCamera, {}, {}}};
  cv::Mat depth = wall_.clone();
  depth.at<float>(60, 80) = std::numeric_limits<float>::quiet_NaN();  // on the sphere's centre
  const FrameOutputs out = render(r, objects, depth);
  EXPECT_EQ(out.stats.objects_culled, 0u);
  EXPECT_EQ(out.mask.at<uchar>(60, 80), 255);  // unknown depth never occludes
  EXPECT_EQ(cv::countNonZero(out.mask), 1);
}

TEST_F(Culling, ObjectOutsideTheViewIsNotDrawn) {
  auto r = make({});
  const ModelId sphere = *r.add_model(make_sphere(0.1, 16, 32));
  EXPECT_TRUE(r.wait_for_levels_of_detail());  // the same levels in every frame
  const std::vector<VirtualObject> objects{
      {sphere, pose(2.0, 0, 1.0), ParentFrame::kCamera, OcclusionMode::kNone, {}},  // right of view
      {sphere, pose(0, 0, -1.0), ParentFrame::kCamera, OcclusionMode::kNone, {}},   // behind camera
      {sphere, pose(0, 0, 200.0), ParentFrame::kCamera, OcclusionMode::kNone, {}}};  // beyond far
  const FrameOutputs out = render(r, objects, {});
  EXPECT_EQ(out.stats.objects_culled, 3u);
  EXPECT_EQ(out.stats.region_px, 0u);
  EXPECT_EQ(differing_pixels(out.composite, image_), 0);
}

TEST_F(Culling, ObjectHiddenByTheDepthMapStillHidesAnObjectOfAnotherMode) {
  // A big zbuffer sphere behind the wall, a small unoccluded (kNone) box behind the sphere:
  // the sphere is not drawn shaded, yet still hides the box.
  auto r = make({});
  const ModelId sphere = *r.add_model(make_sphere(0.3, 16, 32));
  EXPECT_TRUE(r.wait_for_levels_of_detail());  // the same levels in every frame
  const ModelId box = *r.add_model(make_box(0.2, 0.2, 0.2));
  const VirtualObject hidden{
      sphere, pose(0, 0, 3.0), ParentFrame::kCamera, OcclusionMode::kZBuffer, {}};
  const VirtualObject behind{box, pose(0, 0, 3.6), ParentFrame::kCamera, OcclusionMode::kNone, {}};
  const FrameOutputs alone = render(r, {behind}, wall_);
  ASSERT_GT(cv::countNonZero(alone.mask), 20);  // kNone: drawn over the wall
  const FrameOutputs both = render(r, {hidden, behind}, wall_);
  EXPECT_EQ(both.stats.objects_culled, 1u);
  EXPECT_EQ(cv::countNonZero(both.mask), 0);
}

// A scene on the right half of a 320x240 image that exercises the bounds: objects on the
// right border and the bottom-right corner, one behind the depth map, one seen only through
// a hole of unknown depth in the wall (hole_depth()), one out of view, several modes and a
// phantom; with `through_near` also a box through the near plane (it may cover any pixel:
// the whole canvas is drawn).
struct CropScene {
  std::vector<VirtualObject> objects;
  std::vector<PhantomObject> phantoms;
  std::size_t culled_with_hole = 2;     // of the objects above, with hole_depth()
  std::size_t culled_without_hole = 3;  // with the plain wall
};

const scene::CameraModel kCropCamera =
    scene::CameraModel::pinhole(320, 240, 300, 300, 159.5, 119.5);

cv::Mat hole_depth() {
  cv::Mat depth(240, 320, CV_32FC1, cv::Scalar(kWallZ));
  depth(cv::Rect(165, 84, 8, 8)).setTo(std::numeric_limits<float>::quiet_NaN());
  return depth;
}

CropScene crop_scene(OcclusionRenderer& r, bool through_near = false) {
  const ModelId sphere = *r.add_model(make_sphere(0.08, 24, 48, {0.2f, 0.9f, 0.3f, 1}));
  EXPECT_TRUE(r.wait_for_levels_of_detail());  // the same levels in every frame
  const ModelId box = *r.add_model(make_box(0.15, 0.1, 0.12, {0.9f, 0.3f, 0.2f, 1}));
  const ModelId real = *r.add_model(make_box(0.3, 0.3, 0.3));
  CropScene s;
  auto add = [&](ModelId m, const Eigen::Isometry3d& T, std::optional<OcclusionMode> mode) {
    s.objects.push_back({m, T, ParentFrame::kCamera, mode, {}});
  };
  add(sphere, pose(0.2, 0.02, 1.5), {});                      // in front of the wall
  add(box, pose(1.05, -0.1, 1.9, 0.3, 0.6, 0.1), {});         // crosses the right border
  add(sphere, pose(1.05, 0.78, 1.95), OcclusionMode::kNone);  // bottom-right corner
  add(sphere, pose(0.4, 0.3, 2.6), {});                       // behind the wall: culled
  add(box, pose(0.4, 0.3, 2.8), OcclusionMode::kModel);       // behind the culled sphere
  add(sphere, pose(0.1, -0.25, 2.5), {});                     // behind the wall but the hole
  add(sphere, pose(0.3, 3.0, 1.0), OcclusionMode::kModel);    // below the view: culled
  add(sphere, pose(0.45, 0.1, 1.2), OcclusionMode::kMixed);   // partly behind the phantom
  if (through_near) add(box, pose(0.3, -0.3, 0.06, 0.2, 0.1, 0.4), OcclusionMode::kNone);
  s.phantoms.push_back({real, pose(0.5, 0.1, 1.0), ParentFrame::kCamera});
  return s;
}

// The cropped frame equals the whole-canvas one up to rasterisation rounding (the viewport
// offset changes window coordinates in their last float bits): masks agree outside the 1 px
// boundary band and in all but 0.5 % of it, colours within 2 levels where both show an
// object, the image and black elsewhere.
void expect_same_outputs(const FrameOutputs& a, const FrameOutputs& b, const cv::Mat& image) {
  ASSERT_GT(cv::countNonZero(b.mask), 500);
  const cv::Mat band = testing::boundary_band(b.mask);
  EXPECT_EQ(testing::mismatches_outside(a.mask, b.mask, band), 0);
  EXPECT_LE(differing_pixels(a.mask, b.mask), std::max(2, cv::countNonZero(band) / 200));
  int colour_off = 0, image_off = 0;
  for (int v = 0; v < image.rows; ++v)
    for (int u = 0; u < image.cols; ++u) {
      const bool ma = a.mask.at<uchar>(v, u) != 0, mb = b.mask.at<uchar>(v, u) != 0;
      const cv::Vec3b ca = a.composite.at<cv::Vec3b>(v, u), cb = b.composite.at<cv::Vec3b>(v, u);
      const cv::Vec3b ka = a.key.at<cv::Vec3b>(v, u), kb = b.key.at<cv::Vec3b>(v, u);
      if (ma && mb) {
        for (int c = 0; c < 3; ++c)
          if (std::abs(ca[c] - cb[c]) > 2 || std::abs(ka[c] - kb[c]) > 2) ++colour_off;
      } else if (!ma && !mb) {
        if (ca != image.at<cv::Vec3b>(v, u) || cb != ca || ka != cv::Vec3b() || kb != ka)
          ++image_off;
      }
    }
  EXPECT_EQ(colour_off, 0);
  EXPECT_EQ(image_off, 0);
}

// The crop scene drawn by a cropping, culling renderer (first) and by one that draws every
// object on the whole canvas (second), both with `options` otherwise.
std::pair<FrameOutputs, FrameOutputs> crop_pair(const scene::CameraModel& cam,
                                                const RendererOptions& options,
                                                const cv::Mat& image, const cv::Mat& depth,
                                                bool through_near = false) {
  std::pair<FrameOutputs, FrameOutputs> out;
  for (int k = 0; k < 2; ++k) {
    auto r = OcclusionRenderer::create(cam, k == 0 ? options : whole_canvas(options));
    EXPECT_TRUE(r) << r.error().message;
    if (!r) return out;
    const CropScene s = crop_scene(*r, through_near);
    (k == 0 ? out.first : out.second) = render_all(*r, image, depth, s.objects, s.phantoms);
  }
  return out;
}

TEST_F(Culling, CroppedAndCulledFramesEqualWholeCanvasFramesOnEveryDepthPath) {
  const cv::Mat image = gradient_image(320, 240);
  for (auto path : {RendererOptions::DepthUpload::kFragmentTest,
                    RendererOptions::DepthUpload::kGpuPass, RendererOptions::DepthUpload::kCpu}) {
    SCOPED_TRACE(int(path));
    RendererOptions options;
    options.depth_upload = path;
    const auto [cropped, whole] = crop_pair(kCropCamera, options, image, hole_depth());
    EXPECT_EQ(cropped.stats.objects_culled, CropScene{}.culled_with_hole);
    EXPECT_EQ(whole.stats.objects_culled, 0u);
    EXPECT_EQ(whole.stats.region_px, image.total());
    EXPECT_GT(cropped.stats.region_px, 0u);
    EXPECT_LE(cropped.stats.region_px, image.total() / 2);  // the objects' half of the image
    expect_same_outputs(cropped, whole, image);
    // The sphere behind the hole shows through it (unknown depth never occludes).
    EXPECT_EQ(cropped.mask.at<uchar>(88, 169), 255);
  }
}

TEST_F(Culling, ObjectThroughTheNearPlaneDrawsTheWholeCanvas) {
  const cv::Mat image = gradient_image(320, 240);
  const auto [cropped, whole] = crop_pair(kCropCamera, {}, image, hole_depth(), true);
  EXPECT_EQ(cropped.stats.region_px, image.total());
  expect_same_outputs(cropped, whole, image);
}

TEST_F(Culling, ASmallObjectDrawsAndReadsBackOnlyItsTiles) {
  const auto cam = scene::CameraModel::pinhole(640, 480, 576, 576, 319.5, 239.5);
  auto cropped = OcclusionRenderer::create(cam);
  auto whole = OcclusionRenderer::create(cam, whole_canvas({}));
  ASSERT_TRUE(cropped && whole);
  const cv::Mat image = gradient_image(640, 480);
  const cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(kWallZ));
  FrameOutputs out[2];
  for (int k = 0; k < 2; ++k) {
    OcclusionRenderer& r = k == 0 ? *cropped : *whole;
    ASSERT_TRUE(r.make_current());
    const ModelId sphere = *r.add_model(make_sphere(0.07, 24, 48));
    EXPECT_TRUE(r.wait_for_levels_of_detail());  // the same levels in every frame
    // Near the top-right corner (u ~ 600, v ~ 30), 25 px in radius: its tile is placed
    // against the canvas's right edge.
    const std::vector<VirtualObject> objects{
        {sphere, pose(0.78, -0.58, 1.6), ParentFrame::kCamera, {}, {}}};
    out[k] = render_all(r, image, depth, objects);
    ASSERT_FALSE(::testing::Test::HasFailure());
  }
  EXPECT_GT(out[0].stats.region_px, 0u);
  EXPECT_LE(out[0].stats.region_px, 128u * 128u);
  expect_same_outputs(out[0], out[1], image);
}

TEST_F(Culling, CroppedFramesEqualWholeCanvasFramesWithLensDistortion) {
  scene::CameraModel cam = kCropCamera;
  cam.D = {-0.27, 0.05, 0.0, 0.0, 0.0};
  RendererOptions options;
  options.intrinsics = Intrinsics::kDistorted;
  const cv::Mat image = gradient_image(320, 240);
  const cv::Mat wall(240, 320, CV_32FC1, cv::Scalar(kWallZ));
  const auto [cropped, whole] = crop_pair(cam, options, image, wall);
  EXPECT_EQ(cropped.stats.objects_culled, CropScene{}.culled_without_hole);
  EXPECT_LT(cropped.stats.region_px, whole.stats.region_px);
  expect_same_outputs(cropped, whole, image);
}

}  // namespace
}  // namespace argraph::render

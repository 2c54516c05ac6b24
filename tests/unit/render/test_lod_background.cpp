// Levels of detail built on the renderer's worker thread (RendererOptions::lod_in_background):
// add_model returns before they exist, frames meanwhile are full detail, and once they are
// taken up the frames are those of a renderer that built them before add_model returned.
#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <argraph/render/level_of_detail.h>
#include <argraph/render/occlusion_renderer.h>

#include "render_test_util.h"

namespace argraph::render {
namespace {

const scene::CameraModel kCamera = scene::CameraModel::pinhole(320, 240, 300, 300, 159.5, 119.5);

struct Frame {
  cv::Mat composite, mask;
  FrameStats stats;
};

// A sphere at 1.5 m, left of centre, over a gradient, in front of a wall (zbuffer mode).
Frame draw(OcclusionRenderer& r, ModelId sphere) {
  EXPECT_TRUE(r.make_current());
  static const cv::Mat image = [] {
    cv::Mat m(240, 320, CV_8UC3);
    for (int v = 0; v < m.rows; ++v)
      for (int u = 0; u < m.cols; ++u) m.at<cv::Vec3b>(v, u) = cv::Vec3b(uchar(u), uchar(v), 90);
    return m;
  }();
  static const cv::Mat depth(240, 320, CV_32FC1, cv::Scalar(3.0f));
  const VirtualObject o{sphere, testing::pose(-0.1, 0.05, 1.5), ParentFrame::kCamera, {}, {}};
  FrameInput in;
  in.image = image;
  in.depth_m = depth;
  in.objects = std::span<const VirtualObject>(&o, 1);
  FrameOutputs out;
  const auto ok = r.render(in, OutputSelection{true, false, true}, &out);
  EXPECT_TRUE(ok) << (ok ? "" : ok.error().message);
  return {out.composite.clone(), out.mask.clone(), out.stats};
}

RenderResult<OcclusionRenderer> make(bool background, float lod_px = 0.25f) {
  RendererOptions o;
  o.lod_in_background = background;
  o.lod_max_error_px = lod_px;
  return OcclusionRenderer::create(kCamera, o);
}

bool same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(LodInBackground, AddModelReturnsBeforeTheLevelsAndDrawsFullDetailUntilTheyAreTakenUp) {
  // ~25k triangles: ~1 s of measurement on the worker, far longer than add_model's upload.
  const Model sphere = make_sphere(0.07, 80, 158);
  auto bg = make(true), sync = make(false), full = make(true, 0.0f);
  ASSERT_TRUE(bg && sync && full);
  ASSERT_TRUE(bg->make_current());
  const ModelId id = *bg->add_model(sphere);
  EXPECT_EQ(*bg->lod_state(id), LodState::kPending) << "add_model waited for the levels";
  const Frame meanwhile = draw(*bg, id);

  ASSERT_TRUE(sync->make_current());
  const ModelId sync_id = *sync->add_model(sphere);
  EXPECT_EQ(*sync->lod_state(sync_id), LodState::kReady);
  ASSERT_TRUE(full->make_current());
  const ModelId full_id = *full->add_model(sphere);
  EXPECT_EQ(*full->lod_state(full_id), LodState::kNone);
  const Frame at_full = draw(*full, full_id), at_lod = draw(*sync, sync_id);
  ASSERT_GT(cv::countNonZero(at_full.mask), 500);
  ASSERT_LT(at_lod.stats.triangles_drawn, at_lod.stats.triangles_full) << "no coarser level drawn";

  // Meanwhile: every triangle, and exactly the full-detail frame.
  EXPECT_EQ(meanwhile.stats.triangles_drawn, sphere.triangle_count());
  EXPECT_EQ(meanwhile.stats.parts_lod_pending, 1u);
  EXPECT_TRUE(same(meanwhile.composite, at_full.composite));
  EXPECT_TRUE(same(meanwhile.mask, at_full.mask));

  // Once waited for: the levels are used, and the frame is the synchronous renderer's.
  ASSERT_TRUE(bg->make_current());
  ASSERT_TRUE(bg->wait_for_levels_of_detail());
  EXPECT_EQ(*bg->lod_state(id), LodState::kReady);
  const Frame after = draw(*bg, id);
  EXPECT_EQ(after.stats.parts_lod_pending, 0u);
  EXPECT_EQ(after.stats.triangles_drawn, at_lod.stats.triangles_drawn);
  EXPECT_TRUE(same(after.composite, at_lod.composite));
  EXPECT_TRUE(same(after.mask, at_lod.mask));
}

TEST(LodInBackground, RenderTakesUpFinishedLevelsWithoutWaiting) {
  const Model sphere = make_sphere(0.07, 51, 100);  // 10k triangles, ~0.4 s
  auto r = make(true);
  ASSERT_TRUE(r);
  const ModelId id = *r->add_model(sphere);
  Frame f = draw(*r, id);
  // No timing assumed: frames keep coming until one uses the levels (bounded for a hang).
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(2);
  while (f.stats.triangles_drawn == f.stats.triangles_full &&
         std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    f = draw(*r, id);
  }
  EXPECT_LT(f.stats.triangles_drawn, f.stats.triangles_full);
  EXPECT_EQ(f.stats.parts_lod_pending, 0u);
  EXPECT_EQ(*r->lod_state(id), LodState::kReady);
  EXPECT_TRUE(r->wait_for_levels_of_detail());  // nothing left: returns at once
}

TEST(LodInBackground, SmallModelsAndLodOffAreNeverPending) {
  auto r = make(true), off = make(true, 0.0f);
  ASSERT_TRUE(r && off);
  ASSERT_TRUE(r->make_current());
  const ModelId box = *r->add_model(make_box(0.1, 0.1, 0.1));  // 12 triangles: no levels
  EXPECT_EQ(*r->lod_state(box), LodState::kNone);
  ASSERT_TRUE(off->make_current());
  const ModelId sphere = *off->add_model(make_sphere(0.07, 51, 100));
  EXPECT_EQ(*off->lod_state(sphere), LodState::kNone);
  const auto unknown = off->lod_state(7);
  ASSERT_FALSE(unknown);
  EXPECT_EQ(unknown.error().code, RenderError::kInvalidArgument);
  EXPECT_NE(unknown.error().message.find("unknown model id 7"), std::string::npos)
      << unknown.error().message;
}

TEST(LodInBackground, RendererDestroyedWhileItsLevelsAreBuiltShutsTheWorkerDown) {
  auto r = make(true);
  ASSERT_TRUE(r);
  const ModelId id = *r->add_model(make_sphere(0.07, 112, 222));  // ~49k triangles, ~2 s
  EXPECT_EQ(*r->lod_state(id), LodState::kPending);
  r = make(false);  // the old renderer and its worker go (cancelled between two levels)
  ASSERT_TRUE(r);
  const ModelId next = *r->add_model(make_box(0.1, 0.1, 0.1));
  EXPECT_EQ(*r->lod_state(next), LodState::kNone);
}

TEST(LodInBackground, CancelledBuildStopsBeforeTheNextLevel) {
  const Model sphere = make_sphere(0.07, 51, 100);
  const auto& p = sphere.parts[0];
  std::atomic<bool> cancel{true};
  LodOptions options;
  options.cancel = &cancel;
  auto cancelled = build_levels_of_detail(p.positions_m, p.indices, options);
  ASSERT_TRUE(cancelled) << cancelled.error().message;
  EXPECT_EQ(cancelled->levels.size(), 1u);  // level 0 only
  EXPECT_EQ(cancelled->indices.size(), p.indices.size());
  cancel = false;
  auto whole = build_levels_of_detail(p.positions_m, p.indices, options);
  ASSERT_TRUE(whole) << whole.error().message;
  EXPECT_GT(whole->levels.size(), 3u);
}

}  // namespace
}  // namespace argraph::render

// bench_render: ms per frame of OcclusionRenderer::render() (upload, draw, read back the
// composite) per mode at 640x480 and 1280x720 with 1, 10, 100 spheres of 10k triangles, and
// the transfer floor in the same process: upload the RGB image (as BGRA) and the R32F depth,
// read back RGBA8, draw nothing. One JSON line per configuration on stdout.
//
// Rows: "objects":0 (zbuffer only) is the renderer's fixed cost with nothing to draw.
// "lod_px" is the renderer's level-of-detail budget (0 = full detail; one zbuffer row at
// 640x480 / 10 objects is repeated at full detail), "crop":false the same frame drawn without
// culling and cropping (every object, whole canvas: RendererOptions cull_objects and
// crop_to_objects off), "triangles_drawn" what it drew, "objects_culled" and "region_px" what
// culling and cropping left out, "ms" the median wall time, "cpu_ms" the mean process CPU
// time (all llvmpipe threads), "of_floor" ms / floor_ms.
//
// The goal line ("bench":"render_goal", issue 7): zbuffer at 640x480 with 10 objects at
// >= 60 frames/s and within 2x of the floor, measured in 8 interleaved rounds of floor and
// frame (medians of the per-round medians), with the triangle cost it implies: ns per
// triangle (the 10-object row minus the 1-object row over their triangles), "other_ms" the
// frame less its triangles at that cost, and "triangles_within_2x" how many triangles the 2x
// budget leaves after other_ms.
//
// "render_upload" rows: a sphere of 10k, 50k and 100k triangles: build_levels_of_detail
// (simplification and the measured error of every level; wall and CPU ms, one core), and
// add_model (wall ms, incl. the GL upload) with the levels built in the background (what the
// caller waits: "add_model_ms"; then until they are ready: "add_model_wait_ms"), with them
// built before it returns ("add_model_sync_ms") and without LOD.
//
// Usage: bench_render [--quick | --loop SECONDS]   llvmpipe's threads are the renderer's
// choice (EglOptions::llvmpipe_threads auto: 0 on <= 2 CPUs, LP_NUM_THREADS from the
// environment when set, e.g. LP_NUM_THREADS=2 for the runs before that choice); the
// render_floor rows print it. --loop renders only zbuffer at 640x480 with 10 objects for
// SECONDS, for a profiler (perf record -g bench_render --loop 10).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include <epoxy/gl.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/render/level_of_detail.h>
#include <argraph/render/occlusion_renderer.h>

namespace {

using namespace argraph;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// CPU time of the whole process (all llvmpipe threads), ms: robust on a shared machine.
double process_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) * 1e3 + double(t.tv_nsec) / 1e6;
}

struct Timing {
  double ms = 0;      // median wall time per frame
  double cpu_ms = 0;  // mean process CPU time per frame
};

// Timing of `fn` over at least min_frames and about budget_ms, after 3 warm-up calls.
template <class Fn>
Timing time_frames(Fn&& fn, int min_frames, double budget_ms) {
  for (int i = 0; i < 3; ++i) fn();
  std::vector<double> t;
  const auto start = Clock::now();
  const double cpu0 = process_cpu_ms();
  while (int(t.size()) < min_frames || (ms_since(start) < budget_ms && t.size() < 500)) {
    const auto t0 = Clock::now();
    fn();
    t.push_back(ms_since(t0));
  }
  Timing out;
  out.cpu_ms = (process_cpu_ms() - cpu0) / double(t.size());
  std::nth_element(t.begin(), t.begin() + long(t.size() / 2), t.end());
  out.ms = t[t.size() / 2];
  return out;
}

// The floor: raw GL on the renderer's context, same formats as the renderer.
Timing transfer_floor(int w, int h, const cv::Mat& bgra, const cv::Mat& depth, double budget_ms) {
  GLuint tex[3], fbo;
  glCreateTextures(GL_TEXTURE_2D, 3, tex);
  glTextureStorage2D(tex[0], 1, GL_RGBA8, w, h);
  glTextureStorage2D(tex[1], 1, GL_R32F, w, h);
  glTextureStorage2D(tex[2], 1, GL_RGBA8, w, h);
  glCreateFramebuffers(1, &fbo);
  glNamedFramebufferTexture(fbo, GL_COLOR_ATTACHMENT0, tex[2], 0);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  std::vector<unsigned char> out(size_t(w) * size_t(h) * 4);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  const Timing ms = time_frames(
      [&] {
        glTextureSubImage2D(tex[0], 0, 0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, bgra.data);
        glTextureSubImage2D(tex[1], 0, 0, 0, w, h, GL_RED, GL_FLOAT, depth.data);
        glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, out.data());
      },
      10, budget_ms);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glDeleteFramebuffers(1, &fbo);
  glDeleteTextures(3, tex);
  return ms;
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  const double loop_s = argc > 2 && std::strcmp(argv[1], "--loop") == 0 ? std::atof(argv[2]) : 0.0;
  const double budget_ms = quick ? 150 : 600;
  const int sizes[2][2] = {{640, 480}, {1280, 720}};
  // Upload: levels of detail and their measured error (build_levels_of_detail, one core),
  // and add_model with and without LOD, per sphere size.
  if (loop_s == 0) {
    const auto small = scene::CameraModel::pinhole(64, 48, 60, 60, 31.5, 23.5);
    render::RendererOptions no_lod, sync;
    no_lod.lod_max_error_px = 0;
    sync.lod_in_background = false;
    auto r = render::OcclusionRenderer::create(small);
    auto rs = render::OcclusionRenderer::create(small, sync);
    auto r0 = render::OcclusionRenderer::create(small, no_lod);
    if (!r || !rs || !r0) return 1;
    for (const int stacks : {51, 112, 158}) {
      const render::Model m = render::make_sphere(0.07, stacks, 2 * stacks - 2);
      const auto& part = m.parts[0];
      const double cpu0 = process_cpu_ms();
      auto t0 = Clock::now();
      auto lods = render::build_levels_of_detail(part.positions_m, part.indices);
      const double build_ms = ms_since(t0), build_cpu_ms = process_cpu_ms() - cpu0;
      if (!lods) return 1;
      if (!r->make_current()) return 1;
      t0 = Clock::now();
      if (!r->add_model(m)) return 1;
      const double lod_ms = ms_since(t0);
      if (!r->wait_for_levels_of_detail()) return 1;
      const double lod_wait_ms = ms_since(t0);
      if (!rs->make_current()) return 1;
      t0 = Clock::now();
      if (!rs->add_model(m)) return 1;
      const double sync_ms = ms_since(t0);
      if (!r0->make_current()) return 1;
      t0 = Clock::now();
      if (!r0->add_model(m)) return 1;
      const double no_lod_ms = ms_since(t0);
      const auto& lv = lods->levels;
      std::printf(
          "{\"bench\":\"render_upload\",\"triangles\":%zu,\"levels\":%zu,"
          "\"build_lod_ms\":%.1f,\"build_lod_cpu_ms\":%.1f,\"add_model_ms\":%.1f,"
          "\"add_model_wait_ms\":%.1f,\"add_model_sync_ms\":%.1f,"
          "\"add_model_no_lod_ms\":%.1f,\"coarsest_triangles\":%zu,"
          "\"coarsest_error_mm\":%.3f,\"coarsest_simplifier_error_mm\":%.3f}\n",
          m.triangle_count(), lv.size(), build_ms, build_cpu_ms, lod_ms, lod_wait_ms, sync_ms,
          no_lod_ms, lv.back().triangle_count(), lv.back().error_m * 1e3,
          lv.back().simplifier_error_m * 1e3);
      std::fflush(stdout);
    }
  }
  for (const auto& sz : sizes) {
    const int W = sz[0], H = sz[1];
    if (loop_s > 0 && W != 640) break;
    const double f = 0.9 * W;
    const auto cam = scene::CameraModel::pinhole(W, H, f, f, (W - 1) / 2.0, (H - 1) / 2.0);
    auto r = render::OcclusionRenderer::create(cam);
    if (!r) {
      std::fprintf(stderr, "bench_render: %s\n", r.error().message.c_str());
      return 1;
    }
    const auto& info = r->context_info();
    // A 10,000-triangle sphere, and a real box as the phantom.
    const auto sphere = *r->add_model(render::make_sphere(0.07, 51, 100));
    const auto real_box = *r->add_model(render::make_box(0.8, 0.6, 0.4));
    if (!r->wait_for_levels_of_detail()) return 1;  // every frame below with its levels
    // The real scene: a slanted wall from 2.2 m (left) to 3.2 m (right) with the box's
    // front face at 1.8 m in the middle (the analytic depth map of this scene).
    cv::Mat image(H, W, CV_8UC3), depth(H, W, CV_32FC1);
    cv::randu(image, 0, 255);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const double x = (u - cam.cx()) / f, y = (v - cam.cy()) / f;
        const double wall = 2.2 + double(u) / W;
        depth.at<float>(v, u) = (std::abs(x * 1.8) <= 0.4 && std::abs(y * 1.8) <= 0.3) ? 1.8f : float(wall);
      }
    cv::Mat bgra;
    cv::cvtColor(image, bgra, cv::COLOR_BGR2BGRA);
    // Depth mesh: a 160x120 grid of the depth map.
    std::vector<float> mesh_v;
    std::vector<std::uint32_t> mesh_i;
    const int gw = 160, gh = 120;
    for (int j = 0; j < gh; ++j)
      for (int i = 0; i < gw; ++i) {
        const int u = i * (W - 1) / (gw - 1), v = j * (H - 1) / (gh - 1);
        const double z = depth.at<float>(v, u);
        mesh_v.insert(mesh_v.end(), {float((u - cam.cx()) / f * z), float((v - cam.cy()) / f * z), float(z)});
      }
    for (int j = 0; j + 1 < gh; ++j)
      for (int i = 0; i + 1 < gw; ++i) {
        const auto a = std::uint32_t(j * gw + i), b = a + 1, c = a + std::uint32_t(gw), d = c + 1;
        mesh_i.insert(mesh_i.end(), {a, b, c, b, d, c});
      }
    const std::vector<render::PhantomObject> phantoms{
        {real_box, Eigen::Isometry3d(Eigen::Translation3d(0, 0, 2.0)), render::ParentFrame::kCamera}};

    // A second renderer at full detail (no level of detail), for one comparison row.
    render::RendererOptions full_options;
    full_options.lod_max_error_px = 0;
    auto full = render::OcclusionRenderer::create(cam, full_options);
    if (!full) return 1;
    const auto full_sphere = *full->add_model(render::make_sphere(0.07, 51, 100));
    // A third without culling and cropping (every object drawn on the whole canvas).
    render::RendererOptions whole_options;
    whole_options.cull_objects = false;
    whole_options.crop_to_objects = false;
    auto whole = render::OcclusionRenderer::create(cam, whole_options);
    if (!whole) return 1;
    const auto whole_sphere = *whole->add_model(render::make_sphere(0.07, 51, 100));
    if (!whole->wait_for_levels_of_detail()) return 1;
    if (!r->make_current()) return 1;
    const Timing fl = transfer_floor(W, H, bgra, depth, budget_ms);
    Timing zb1{}, zb10{};  // zbuffer with 1 and 10 objects: the goal line's triangle cost
    std::size_t zb1_triangles = 0, zb10_triangles = 0;
    const double floor_ms = fl.ms;
    std::printf("{\"bench\":\"render_floor\",\"width\":%d,\"height\":%d,\"floor_ms\":%.3f,"
                "\"floor_cpu_ms\":%.3f,\"renderer\":\"%s\",\"platform\":\"%s\",\"lp_num_threads\":\"%s\"}\n",
                W, H, floor_ms, fl.cpu_ms, info.gl_renderer.c_str(), info.platform.c_str(),
                std::getenv("LP_NUM_THREADS") ? std::getenv("LP_NUM_THREADS") : "");
    std::fflush(stdout);
    for (const int n : {0, 1, 10, 100}) {
      if (loop_s > 0 && n != 10) continue;
      // Spheres on a grid in a 1.2 x 0.9 m window at 1.5 .. 2.7 m: some hidden, some not.
      std::vector<render::VirtualObject> objects;
      const int cols = int(std::ceil(std::sqrt(n * 4.0 / 3.0)));
      for (int k = 0; k < n; ++k) {
        const int i = k % cols, j = k / cols;
        const double z = 1.5 + 1.2 * ((k * 7) % 11) / 10.0;
        const double x = (cols == 1 ? 0 : -0.6 + 1.2 * i / (cols - 1)) * z / 2;
        const double y = (-0.45 + 0.9 * (j + 0.5) / std::max(1, (n + cols - 1) / cols)) * z / 2;
        objects.push_back({sphere, Eigen::Isometry3d(Eigen::Translation3d(x, y, z)),
                           render::ParentFrame::kCamera, {}, std::array<float, 4>{0.9f, 0.5f, 0.1f, 1}});
      }
      std::vector<render::VirtualObject> objects_full = objects;
      for (auto mode : {render::OcclusionMode::kNone, render::OcclusionMode::kModel,
                        render::OcclusionMode::kZBuffer, render::OcclusionMode::kMesh,
                        render::OcclusionMode::kMixed}) {
        if ((loop_s > 0 || n == 0) && mode != render::OcclusionMode::kZBuffer) continue;
        r->set_mode(mode);
        render::FrameInput in;
        in.image = image;
        in.objects = objects;
        if (mode == render::OcclusionMode::kZBuffer || mode == render::OcclusionMode::kMixed) in.depth_m = depth;
        if (mode == render::OcclusionMode::kModel || mode == render::OcclusionMode::kMixed) in.phantoms = phantoms;
        if (mode == render::OcclusionMode::kMesh) in.depth_mesh = {mesh_v, mesh_i};
        for (auto* rr : {&*r, &*full, &*whole}) {
          if (rr != &*r && !(mode == render::OcclusionMode::kZBuffer && n == 10)) continue;
          if (!rr->make_current()) return 1;
          rr->set_mode(mode);
          render::FrameInput fin = in;
          if (rr == &*full || rr == &*whole) {  // the same scene, model ids of that renderer
            for (auto& o : objects_full) o.model = rr == &*full ? full_sphere : whole_sphere;
            fin.objects = objects_full;
            fin.phantoms = {};
          }
          render::FrameOutputs out;
          bool ok = true;
          if (loop_s > 0) {
            if (rr != &*r) continue;
            int frames = 0;
            for (const auto t0 = Clock::now(); ms_since(t0) < 500; ++frames) ok = ok && bool(rr->render(fin, {}, &out));  // warm-up
            const double cpu0 = process_cpu_ms();
            const auto t0 = Clock::now();
            for (frames = 0; ms_since(t0) < loop_s * 1e3; ++frames) ok = ok && bool(rr->render(fin, {}, &out));
            std::printf("{\"bench\":\"render_loop\",\"frames\":%d,\"ms\":%.3f,\"cpu_ms\":%.3f}\n", frames,
                        ms_since(t0) / frames, (process_cpu_ms() - cpu0) / frames);
            return ok ? 0 : 1;
          }
          const Timing t = time_frames([&] { ok = ok && bool(rr->render(fin, {}, &out)); }, 5, budget_ms);
          if (!ok) {
            std::fprintf(stderr, "bench_render: render failed\n");
            return 1;
          }
          if (mode == render::OcclusionMode::kZBuffer && (n == 1 || n == 10) && rr == &*r) {
            (n == 1 ? zb1 : zb10) = t;
            (n == 1 ? zb1_triangles : zb10_triangles) = out.stats.triangles_drawn;
          }
          std::printf("{\"bench\":\"render\",\"mode\":\"%s\",\"width\":%d,\"height\":%d,\"objects\":%d,"
                      "\"triangles\":%zu,\"triangles_drawn\":%zu,\"lod_px\":%.2f,\"crop\":%s,"
                      "\"objects_culled\":%zu,\"region_px\":%zu,\"ms\":%.3f,\"fps\":%.1f,"
                      "\"cpu_ms\":%.3f,\"floor_ms\":%.3f,\"floor_cpu_ms\":%.3f,\"of_floor\":%.2f,"
                      "\"renderer\":\"%s\"}\n",
                      render::to_string(mode), W, H, n, size_t(n) * 10000, out.stats.triangles_drawn,
                      double(rr->options().lod_max_error_px),
                      rr->options().crop_to_objects ? "true" : "false", out.stats.objects_culled,
                      out.stats.region_px, t.ms, 1000.0 / t.ms, t.cpu_ms, floor_ms, fl.cpu_ms,
                      t.ms / floor_ms, info.gl_renderer.c_str());
          std::fflush(stdout);
        }
        if (!r->make_current()) return 1;
      }
      // The same zbuffer frame through a camera with strong lens distortion (K of this
      // camera, k1 = -0.27 as the opencv-doc chessboard camera): the canvas, the depth remap
      // and the warp pass (Intrinsics::kDistorted).
      if (n == 10 && loop_s == 0) {
        scene::CameraModel dcam = cam;
        dcam.D = {-0.27, 0.05, 0.0, 0.0, 0.0};
        render::RendererOptions dopt;
        dopt.intrinsics = render::Intrinsics::kDistorted;
        auto d = render::OcclusionRenderer::create(dcam, dopt);
        if (!d) {
          std::fprintf(stderr, "bench_render: %s\n", d.error().message.c_str());
          return 1;
        }
        std::vector<render::VirtualObject> dobjects = objects;
        const auto dsphere = *d->add_model(render::make_sphere(0.07, 51, 100));
        if (!d->wait_for_levels_of_detail()) return 1;
        for (auto& o : dobjects) o.model = dsphere;
        render::FrameInput in;
        in.image = image;
        in.depth_m = depth;
        in.objects = dobjects;
        render::FrameOutputs out;
        bool ok = true;
        const Timing t = time_frames([&] { ok = ok && bool(d->render(in, {}, &out)); }, 5, budget_ms);
        if (!ok) return 1;
        std::printf("{\"bench\":\"render\",\"mode\":\"zbuffer\",\"distortion\":true,\"width\":%d,"
                    "\"height\":%d,\"objects\":%d,\"triangles_drawn\":%zu,\"ms\":%.3f,\"fps\":%.1f,"
                    "\"cpu_ms\":%.3f,\"floor_ms\":%.3f}\n",
                    W, H, n, out.stats.triangles_drawn, t.ms, 1000.0 / t.ms, t.cpu_ms, floor_ms);
        std::fflush(stdout);
        if (!r->make_current()) return 1;
      }
      // The goal line: floor and frame in interleaved rounds, on the renderer's context.
      if (n == 10 && W == 640 && loop_s == 0) {
        if (!r->make_current()) return 1;  // the distortion renderer's destructor took it
        r->set_mode(render::OcclusionMode::kZBuffer);
        render::FrameInput in;
        in.image = image;
        in.depth_m = depth;
        in.objects = objects;
        render::FrameOutputs out;
        bool ok = true;
        std::vector<double> f_ms, f_cpu, z_ms, z_cpu;
        for (int round = 0; round < 8; ++round) {
          const Timing a = transfer_floor(W, H, bgra, depth, budget_ms / 4);
          const Timing b = time_frames([&] { ok = ok && bool(r->render(in, {}, &out)); }, 5, budget_ms / 4);
          f_ms.push_back(a.ms), f_cpu.push_back(a.cpu_ms), z_ms.push_back(b.ms), z_cpu.push_back(b.cpu_ms);
        }
        if (!ok) return 1;
        auto median = [](std::vector<double> v) {
          std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
          return v[v.size() / 2];
        };
        const double fm = median(f_ms), fc = median(f_cpu), zm = median(z_ms), zc = median(z_cpu);
        // Cost of a triangle as these objects have them (LOD'd to ~2 px each): the 10-object
        // row minus the 1-object row over their triangle difference (the larger region and
        // the 9 draw calls more are charged to the triangles, so this errs high); the rest of
        // the frame is what fewer triangles cannot remove.
        const double extra = double(zb10_triangles) - double(zb1_triangles);
        const double ns_per_triangle = extra > 0 ? (zb10.ms - zb1.ms) * 1e6 / extra : 0.0;
        const double other_ms = zm - double(zb10_triangles) * ns_per_triangle * 1e-6;
        const double budget_triangles =
            ns_per_triangle > 0 ? (2 * fm - other_ms) * 1e6 / ns_per_triangle : 0.0;
        const bool fps_met = 1000.0 / zm >= 60.0, floor_met = zm <= 2 * fm;
        std::printf("{\"bench\":\"render_goal\",\"goal\":\"zbuffer 640x480 10 objects >= 60 fps and <= 2x floor\","
                    "\"rounds\":8,\"ms\":%.3f,\"floor_ms\":%.3f,\"of_floor\":%.2f,\"cpu_ms\":%.3f,"
                    "\"floor_cpu_ms\":%.3f,\"cpu_of_floor\":%.2f,\"fps\":%.1f,\"triangles_drawn\":%zu,"
                    "\"objects_culled\":%zu,\"objects_without_depth_test\":%zu,\"region_px\":%zu,"
                    "\"ns_per_triangle\":%.0f,\"other_ms\":%.3f,"
                    "\"triangles_within_2x\":%.0f,\"fps_met\":%s,\"floor_2x_met\":%s,\"goal_met\":%s}\n",
                    zm, fm, zm / fm, zc, fc, zc / fc, 1000.0 / zm, out.stats.triangles_drawn,
                    out.stats.objects_culled, out.stats.objects_without_depth_test,
                    out.stats.region_px, ns_per_triangle, other_ms,
                    std::max(0.0, budget_triangles), fps_met ? "true" : "false",
                    floor_met ? "true" : "false", fps_met && floor_met ? "true" : "false");
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

// bench_stereo: bad-2.0 / average error / density / time of argraph's disparity pipeline with
// each raw matcher (argraph-sgbm: StereoSGBM, argraph-census: census / SGM; -fast: matching
// at half resolution) and of plain OpenCV StereoBM and StereoSGBM (3-way), run in the same
// process on each dataset, then depth-mesh decimation figures (of the default matcher's map).
// One JSON object per line on stdout.
//
// Scoring (Middlebury): over the non-occluded pixels with known ground truth, a pixel is bad
// when it has no estimate or |d - d_gt| > 2 px; avgerr_px is the mean |d - d_gt| over the
// scored pixels that have an estimate; density is the share of all pixels with an estimate;
// bad2_disc_pct is bad-2.0 over the pixels near depth discontinuities (Middlebury disc.png);
// bad1_pct the same at 1 px. frac_hist_pct / frac_near_int_pct (argraph impls, census-raw):
// the fractional parts of the estimates over the scored pixels, for pixel-locking.
// --shift-right PX moves the right image PX to the left (Lanczos) before matching: every
// disparity, and the ground truth it is scored against, grows by PX (the sub-pixel phase
// alone changes). --no-fast leaves out the -fast impls.
// ms is the median of --runs runs (default 5, taken round-robin over the impls) after one
// warm-up, cv::getNumThreads() threads;
// loadavg is the machine's 1-minute load average when the line was printed (ratios between
// impls of one dataset are what to compare; absolute ms only when loadavg < cores).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/stereo/census_sgm.h>
#include <argraph/stereo/depth.h>
#include <argraph/stereo/depth_mesh.h>
#include <argraph/stereo/disparity.h>

#include "datasets.h"
#include "vtk_decimate.h"

namespace {

using argraph::bench::StereoDataset;
namespace st = argraph::stereo;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

struct Score {
  double bad2_pct = 0, bad1_pct = 0, avgerr_px = 0, density = 0;
};

// bad-2.0 % over the pixels of `mask` with known ground truth (unknown estimates bad).
double bad2_in(const cv::Mat& d, const StereoDataset& ds, const cv::Mat& mask) {
  long n = 0, bad = 0;
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const float g = ds.gt_px.at<float>(y, x);
      if (!mask.at<uchar>(y, x) || !std::isfinite(g)) continue;
      ++n;
      const float v = d.at<float>(y, x);
      bad += !std::isfinite(v) || std::abs(v - g) > 2.0f;
    }
  return n ? 100.0 * bad / n : 0.0;
}

Score score(const cv::Mat& d, const StereoDataset& ds) {
  long n = 0, bad = 0, bad1 = 0, n_est = 0, n_finite = 0;
  double err = 0;
  for (int y = 0; y < d.rows; ++y) {
    const float* pd = d.ptr<float>(y);
    const float* pg = ds.gt_px.ptr<float>(y);
    const uchar* pm = ds.eval_mask.ptr<uchar>(y);
    for (int x = 0; x < d.cols; ++x) {
      const bool est = std::isfinite(pd[x]);
      n_finite += est;
      if (!pm[x]) continue;
      ++n;
      if (!est) {
        ++bad;
        ++bad1;
        continue;
      }
      const double e = std::abs(pd[x] - pg[x]);
      err += e;
      ++n_est;
      bad += e > 2.0;
      bad1 += e > 1.0;
    }
  }
  Score s;
  s.bad2_pct = n ? 100.0 * bad / n : 0;
  s.bad1_pct = n ? 100.0 * bad1 / n : 0;
  s.avgerr_px = n_est ? err / n_est : 0;
  s.density = double(n_finite) / double(d.total());
  return s;
}

// Pixel-locking figures of a map: the fractional parts of its estimates over the scored pixels,
// in 8 bins of 1/8 px (bin 0: [0, 1/8)), percent, and the share within 1/8 px of a whole
// pixel (uniform: 25 %).
std::string frac_figures(const cv::Mat& d, const StereoDataset& ds) {
  long n = 0, near = 0, bins[8] = {};
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const float v = d.at<float>(y, x);
      if (!ds.eval_mask.at<uchar>(y, x) || !std::isfinite(v)) continue;
      const double f = v - std::floor(v);
      ++n;
      ++bins[std::min(7, int(f * 8))];
      near += f < 0.125 || f > 0.875;
    }
  std::string out = ",\"frac_hist_pct\":[";
  char buf[32];
  for (int i = 0; i < 8; ++i) {
    std::snprintf(buf, sizeof buf, "%s%.1f", i ? "," : "", n ? 100.0 * bins[i] / n : 0.0);
    out += buf;
  }
  std::snprintf(buf, sizeof buf, "],\"frac_near_int_pct\":%.1f", n ? 100.0 * near / n : 0.0);
  return out + buf;
}

cv::Mat from_fixed16(const cv::Mat& d16, int min_disp) {
  cv::Mat f;
  d16.convertTo(f, CV_32F, 1.0 / 16.0);
  f.setTo(kNaN, d16 < min_disp * 16);
  return f;
}

// Runs fn once to warm up, then `runs` times; returns the median ms and the last output.
double time_median(int runs, const std::function<void()>& fn) {
  fn();
  std::vector<double> ms;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

// The 1-minute load average: timings taken while others load the machine are not comparable.
double loadavg() {
  double l[1] = {-1};
  return getloadavg(l, 1) == 1 ? l[0] : -1;
}

void emit(const StereoDataset& ds, const char* impl, const Score& s, double ms,
          const std::string& extra = "") {
  std::printf(
      "{\"bench\":\"stereo\",\"dataset\":\"%s\",\"impl\":\"%s\",\"width\":%d,\"height\":%d,"
      "\"num_disparities\":%d,\"threads\":%d,\"bad2_pct\":%.2f,\"bad1_pct\":%.2f,"
      "\"avgerr_px\":%.3f,\"density\":%.4f,\"ms\":%.1f,\"loadavg\":%.1f%s}\n",
      ds.name.c_str(), impl, ds.left.cols, ds.left.rows, ds.num_disparities, cv::getNumThreads(),
      s.bad2_pct, s.bad1_pct, s.avgerr_px, s.density, ms, loadavg(), extra.c_str());
  std::fflush(stdout);
}

// Mesh figures for one dataset: every decimation method at the same target count, errors
// against the depth map (what occlusion sees) and against the full step-2 tessellation
// (what decimation alone adds).
void run_mesh(const StereoDataset& ds, const cv::Mat& disparity_px) {
  st::StereoGeometry g;
  g.width_px = ds.left.cols;
  g.height_px = ds.left.rows;
  g.focal_px = ds.focal_px;
  g.cx_px = ds.left.cols / 2.0;
  g.cy_px = ds.left.rows / 2.0;
  g.baseline_m = ds.baseline_m;
  g.doffs_px = ds.doffs_px;
  auto depth = st::disparity_to_depth(disparity_px, g);
  if (!depth) return;
  const auto intr = st::DepthIntrinsics::from(g);
  cv::Mat full_depth;
  for (const char* method :
       {"full", "meshopt", "meshopt-lockborder", "meshopt-step4", "meshopt-lockborder-step4",
        "meshopt-sloppy", "grid-subsample", "vtk-quadric"}) {
    const std::string m = method;
    st::MeshOptions mo;
    mo.method = m.rfind("meshopt", 0) == 0 ? st::DecimationMethod::kMeshopt
                                           : st::DecimationMethod::kGridSubsample;
    if (m == "full" || m == "vtk-quadric") mo.method = st::DecimationMethod::kNone;
    if (m == "meshopt-sloppy") mo.method = st::DecimationMethod::kMeshoptSloppy;
    mo.lock_border = m.find("lockborder") != std::string::npos;
    mo.grid_step_px = m.find("step4") != std::string::npos ? 4 : 2;
    st::DepthMeshResult r;
    bool ok = true;
    const double ms = time_median(1, [&] {
      auto res = st::build_depth_mesh(*depth, intr, mo);
      ok = bool(res);
      if (ok) r = std::move(*res);
    });
    if (!ok) continue;
    if (m == "vtk-quadric") {
#ifdef ARGRAPH_HAVE_VTK
      st::DepthMesh out;
      const auto t0 = std::chrono::steady_clock::now();
      argraph::bench::vtk_quadric_decimate(r.mesh, std::size_t(mo.target_triangles), &out);
      r.summary.decimate_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      r.mesh = std::move(out);
      r.summary.triangles_after = r.mesh.triangle_count();
#else
      continue;
#endif
    }
    const auto err = st::measure_mesh_depth_error(r.mesh, *depth, intr);
    if (m == "full") full_depth = st::render_mesh_depth(r.mesh, intr, depth->size());
    const auto dec = st::measure_mesh_depth_error(r.mesh, full_depth, intr);
    std::printf(
        "{\"bench\":\"stereo_mesh\",\"dataset\":\"%s\",\"impl\":\"%s\",\"grid_step_px\":%d,"
        "\"triangles_before\":%zu,\"triangles_after\":%zu,\"target_triangles\":%d,"
        "\"max_error_m\":%.4f,\"p99_error_m\":%.4f,\"mean_error_m\":%.5f,\"max_rel_error\":%.4f,"
        "\"p99_rel_error\":%.4f,\"coverage\":%.4f,\"max_error_vs_full_m\":%.4f,"
        "\"p99_error_vs_full_m\":%.4f,\"tessellate_ms\":%.1f,\"decimate_ms\":%.1f,\"ms\":%.1f,"
        "\"loadavg\":%.1f}\n",
        ds.name.c_str(), method, mo.grid_step_px, r.summary.triangles_before,
        r.summary.triangles_after, mo.target_triangles, err.max_error_m, err.p99_error_m,
        err.mean_error_m, err.max_relative_error, err.p99_relative_error, err.coverage,
        dec.max_error_m, dec.p99_error_m, r.summary.tessellate_ms, r.summary.decimate_ms,
        m == "vtk-quadric" ? ms + r.summary.decimate_ms : ms, loadavg());
    std::fflush(stdout);
  }
}

}  // namespace

// One implementation under test: run() computes a disparity map into out (CV_32FC1, NaN
// unknown); times are collected round-robin with the others so that load changes hit all.
struct Impl {
  std::string name;
  std::function<void()> run;
  cv::Mat out;
  std::vector<double> ms;
  std::vector<double> cpu_ms;  // process CPU time (all threads) per run
  st::MatcherSummary summary;  // argraph impls only
  bool ours = false;
};

// CPU time of this process (all threads), ms: less sensitive than wall time to other
// processes sharing the cores.
double cpu_now_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

int main(int argc, char** argv) {
  int runs = 5;
  bool mesh = true;
  std::string only;
  std::vector<std::string> settings;
  std::vector<std::string> matchers = {"sgbm", "census"};
  bool peers = true;
  bool raw = false;
  bool no_fast = false;
  std::string dump_dir;
  double shift_right_px = 0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc)
      runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--no-mesh"))
      mesh = false;
    else if (!std::strcmp(argv[i], "--dataset") && i + 1 < argc)
      only = argv[++i];
    else if (!std::strcmp(argv[i], "--set") && i + 1 < argc)
      settings.push_back(argv[++i]);
    else if (!std::strcmp(argv[i], "--no-peers"))
      peers = false;
    else if (!std::strcmp(argv[i], "--raw"))
      raw = true;
    else if (!std::strcmp(argv[i], "--no-fast"))
      no_fast = true;
    else if (!std::strcmp(argv[i], "--dump") && i + 1 < argc)
      dump_dir = argv[++i];
    else if (!std::strcmp(argv[i], "--shift-right") && i + 1 < argc)
      shift_right_px = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--matcher") && i + 1 < argc) {
      st::MatcherAlgorithm a;
      if (std::strcmp(argv[i + 1], "both") != 0 && !st::parse_matcher_algorithm(argv[i + 1], &a)) {
        std::fprintf(stderr, "bench_stereo: --matcher expects sgbm, census or both, got %s\n",
                     argv[i + 1]);
        return 2;
      }
      matchers = !std::strcmp(argv[++i], "both") ? std::vector<std::string>{"sgbm", "census"}
                                                 : std::vector<std::string>{argv[i]};
    } else {
      std::fprintf(stderr,
                   "usage: bench_stereo [--runs N] [--no-mesh] [--dataset NAME] [--no-peers]"
                   " [--matcher sgbm|census|both] [--raw] [--no-fast] [--dump DIR]"
                   " [--shift-right PX] [--set key=value ...]\n");
      return 2;
    }
  }
  for (StereoDataset& ds : argraph::bench::load_datasets()) {
    if (!only.empty() && ds.name != only) continue;
    if (shift_right_px != 0) {
      // The right image moved left by PX (Lanczos, borders replicated): every disparity
      // grows by PX, as does the ground truth it is scored against.
      const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, shift_right_px, 0, 1, 0);
      cv::Mat r;
      cv::warpAffine(ds.right, r, m, ds.right.size(), cv::INTER_LANCZOS4 | cv::WARP_INVERSE_MAP,
                     cv::BORDER_REPLICATE);
      ds.right = r;
      ds.gt_px += shift_right_px;
    }
    const int nd = ds.num_disparities;
    cv::Mat gl, gr;
    cv::cvtColor(ds.left, gl, cv::COLOR_BGR2GRAY);
    cv::cvtColor(ds.right, gr, cv::COLOR_BGR2GRAY);
    std::vector<std::unique_ptr<Impl>> impls;
    if (peers) {
      // Plain StereoBM (grey), with the same LR check and speckle filter as the SGBM peer.
      auto bm = cv::StereoBM::create(nd, 15);
      bm->setDisp12MaxDiff(1);
      bm->setSpeckleWindowSize(100);
      bm->setSpeckleRange(2);
      auto a = std::make_unique<Impl>();
      a->name = "opencv-bm";
      a->run = [bm, &gl, &gr, p = a.get()] {
        cv::Mat d16;
        bm->compute(gl, gr, d16);
        p->out = from_fixed16(d16, 0);
      };
      impls.push_back(std::move(a));
      // Plain StereoSGBM 3-way, MEASURED.md parameters.
      auto sg = cv::StereoSGBM::create(0, nd, 5, 8 * 3 * 25, 32 * 3 * 25, 1, 63, 10, 100, 2,
                                       cv::StereoSGBM::MODE_SGBM_3WAY);
      auto b = std::make_unique<Impl>();
      b->name = "opencv-sgbm3way";
      b->run = [sg, &ds, p = b.get()] {
        cv::Mat d16;
        sg->compute(ds.left, ds.right, d16);
        p->out = from_fixed16(d16, 0);
      };
      impls.push_back(std::move(b));
    }
    std::string mesh_impl;
    for (int variant = 0; variant < 2 * int(matchers.size()); ++variant) {
      st::MatcherOptions o;
      o.num_disparities = nd;
      const bool fast = variant % 2 == 1;
      st::parse_matcher_algorithm(matchers[variant / 2], &o.algorithm);
      for (const auto& kv : settings) {
        if (!argraph::bench::apply_matcher_setting(&o, kv)) {
          std::fprintf(stderr, "bench_stereo: unknown setting %s\n", kv.c_str());
          return 2;
        }
      }
      if (fast) {
        if (nd % 32 != 0 || no_fast) continue;
        o.downscale = 2;
      }
      auto m = st::StereoMatcher::create(o);
      if (!m) {
        std::fprintf(stderr, "bench_stereo: %s\n", m.error().message.c_str());
        return 1;
      }
      auto matcher = std::make_shared<st::StereoMatcher>(std::move(*m));
      auto c = std::make_unique<Impl>();
      c->name = std::string("argraph-") + st::to_string(o.algorithm) + (fast ? "-fast" : "");
      if (!fast && (mesh_impl.empty() || o.algorithm == st::MatcherOptions{}.algorithm))
        mesh_impl = c->name;
      c->ours = true;
      c->run = [matcher, &ds, p = c.get()] {
        auto r = matcher->compute(ds.left, ds.right);
        if (!r) return;
        p->out = r->disparity_px;
        p->summary = r->summary;
      };
      impls.push_back(std::move(c));
    }
    if (raw) {
      // CensusSgm alone on the grey pair (no refinement), with the census options the
      // matcher would get (full resolution): its raw map, rejected pixels unknown.
      st::MatcherOptions o;
      for (const auto& kv : settings) argraph::bench::apply_matcher_setting(&o, kv);
      st::CensusSgmOptions co;
      co.num_disparities = nd;
      co.window_width_px = o.census_width_px;
      co.window_height_px = o.census_height_px;
      co.p1 = o.census_p1;
      co.p2 = o.census_p2;
      co.paths = o.census_paths;
      co.uniqueness_ratio = o.uniqueness_ratio;
      co.lr_max_diff_px = o.lr_max_diff_px;
      co.speckle_window_px = o.speckle_window_px;
      co.speckle_range_px = o.speckle_range_px;
      co.simd = o.simd;
      co.threads = o.census_threads;
      auto m = st::CensusSgm::create(co);
      if (!m) {
        std::fprintf(stderr, "bench_stereo: %s\n", m.error().message.c_str());
        return 1;
      }
      auto census = std::make_shared<st::CensusSgm>(std::move(*m));
      auto c = std::make_unique<Impl>();
      c->name = "census-raw";
      c->run = [census, &gl, &gr, p = c.get()] {
        cv::Mat d16;
        if (census->compute(gl, gr, &d16)) p->out = from_fixed16(d16, 0);
      };
      impls.push_back(std::move(c));
    }
    for (auto& i : impls) i->run();  // warm-up
    for (int r = 0; r < runs; ++r) {
      for (auto& i : impls) {
        const double c0 = cpu_now_ms();
        const auto t0 = std::chrono::steady_clock::now();
        i->run();
        i->ms.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
        i->cpu_ms.push_back(cpu_now_ms() - c0);
      }
    }
    double sgbm_ms = 0;
    for (auto& i : impls)
      if (i->name == "opencv-sgbm3way") sgbm_ms = median(i->ms);
    for (auto& i : impls) {
      const double ms = median(i->ms);
      std::string extra;
      {
        char buf[96];
        std::snprintf(buf, sizeof buf, ",\"cpu_ms\":%.1f", median(i->cpu_ms));
        extra = buf;
        if (!ds.disc_mask.empty()) {  // edges: where occlusion quality is decided
          std::snprintf(buf, sizeof buf, ",\"bad2_disc_pct\":%.2f",
                        bad2_in(i->out, ds, ds.disc_mask));
          extra += buf;
        }
      }
      if (i->ours || i->name == "census-raw") extra += frac_figures(i->out, ds);
      if (i->ours) {
        char buf[256];
        std::snprintf(buf, sizeof buf,
                      ",\"x_sgbm_ms\":%.2f,\"match_ms\":%.1f,\"refine_ms\":%.1f,"
                      "\"valid_fraction\":%.4f",
                      sgbm_ms > 0 ? ms / sgbm_ms : 0.0, i->summary.match_ms, i->summary.refine_ms,
                      i->summary.valid_fraction);
        extra += buf;
      }
      emit(ds, i->name.c_str(), score(i->out, ds), ms, extra);
      // The map itself (CV_32F, NaN unknown), for comparing builds byte for byte.
      if (!dump_dir.empty() && !i->out.empty() &&
          !cv::imwrite(dump_dir + "/" + ds.name + "_" + i->name + ".tiff", i->out)) {
        std::fprintf(stderr, "bench_stereo: cannot write into --dump %s\n", dump_dir.c_str());
        return 1;
      }
    }
    if (mesh)
      for (auto& i : impls)
        if (i->name == mesh_impl) run_mesh(ds, i->out);
  }
  return 0;
}

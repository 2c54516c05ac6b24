// bench_pipeline_alloc: CPU time and minor page faults per 640x480 frame of what stereo_depth
// runs per pair (StereoPipeline::process with rectification, into reused output buffers as
// the node's loaned slots), A against B. Prints JSON lines (DESIGN.md "Benchmarks").
//   --ab malloc (default): glibc's default allocator settings against the ones the node sets
//     (nodes/stereo_depth/malloc_tuning.h), OpenCV's default threads in both.
//   --ab threads: OpenCV's default thread pool against the node's policy (thread_policy.h:
//     OpenCV on one thread, the census on its own two), the node's allocator settings in both.
//
// Each round is a fresh child process (so the default round really has glibc's defaults,
// dynamic thresholds included), the two settings alternate round by round so that load
// changes hit both, and the child reports getrusage over its frames after two warm-up
// frames: CPU = user + system of all its threads (SGBM runs on OpenCV's pool).
// Input: aloeL/aloeR.jpg from opencv-doc, half size, a 640x480 crop (bench_stereo's
// aloe-640x480), matched as a rectified rig with an identity rectification.
//
//   bench_pipeline_alloc [--frames N] [--rounds R] [--num-disparities N] [--downscale 1|2]
//                        [--ab malloc|threads]
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/stereo/pipeline.h>

#include "malloc_tuning.h"
#include "thread_policy.h"

namespace {

constexpr const char* kData = "/usr/share/doc/opencv-doc/examples/data/";

struct Args {
  int frames = 10;
  int rounds = 4;
  int num_disparities = 64;
  int downscale = 1;
  bool ab_threads = false;  // --ab threads (else malloc)
};

struct Round {
  double cpu_ms_per_frame = 0;
  double wall_ms_per_frame = 0;
  double minor_faults_per_frame = 0;
};

double cpu_s(const rusage& u) {
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         double(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

// The child: loads the pair, builds the pipeline, runs 2 + frames frames; writes a Round to
// `fd`. Returns its exit code. `b`: the B side of the comparison (--ab).
int child(const Args& a, bool b, int fd) {
  const bool tuned = a.ab_threads || b;
  if (tuned && !argraph::stereo_depth::keep_freed_memory()) {
    std::fprintf(stderr, "bench_pipeline_alloc: mallopt refused the thresholds\n");
    return 1;
  }
  const cv::Mat L = cv::imread(std::string(kData) + "aloeL.jpg", cv::IMREAD_COLOR);
  const cv::Mat R = cv::imread(std::string(kData) + "aloeR.jpg", cv::IMREAD_COLOR);
  if (L.empty() || R.empty()) {
    std::fprintf(stderr,
                 "bench_pipeline_alloc: cannot read %saloeL.jpg / aloeR.jpg "
                 "(Debian package opencv-doc)\n",
                 kData);
    return 1;
  }
  cv::Mat l, r;
  cv::resize(L, l, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(R, r, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  const cv::Rect roi(0, 35, 640, 480);
  if (l.cols < roi.br().x || l.rows < roi.br().y) {
    std::fprintf(stderr, "bench_pipeline_alloc: aloe at half size is %dx%d, expected >= 640x515\n",
                 l.cols, l.rows);
    return 1;
  }
  const cv::Mat left = l(roi).clone(), right = r(roi).clone();
  argraph::scene::CameraModel cl =
      argraph::scene::CameraModel::pinhole(640, 480, 700, 700, 320, 240);
  argraph::scene::CameraModel cr = cl;
  cl.P = {700, 0, 320, 0, 0, 700, 240, 0, 0, 0, 1, 0};
  cr.P = {700, 0, 320, -700 * 0.16, 0, 700, 240, 0, 0, 0, 1, 0};
  argraph::stereo::PipelineOptions o;
  o.matcher.num_disparities = a.num_disparities;
  o.matcher.downscale = a.downscale;
  if (a.ab_threads && b) {  // as stereo_depth does with its default parameters
    o.matcher.census_threads = argraph::stereo_depth::resolve_census_threads(0);
    argraph::stereo_depth::apply_opencv_threads(1);
  }
  auto p = argraph::stereo::StereoPipeline::create(cl, cr, o);
  if (!p) {
    std::fprintf(stderr, "bench_pipeline_alloc: %s\n", p.error().message.c_str());
    return 1;
  }
  // Like the node's loaned slots: output buffers that outlive the frames.
  cv::Mat rect_slot(480, 640, CV_8UC3), depth_slot(480, 640, CV_32FC1);
  const argraph::stereo::PipelineOutputs into{rect_slot, depth_slot};
  rusage u0{}, u1{};
  std::chrono::steady_clock::time_point t0;
  for (int i = 0; i < 2 + a.frames; ++i) {
    if (i == 2) {
      getrusage(RUSAGE_SELF, &u0);
      t0 = std::chrono::steady_clock::now();
    }
    auto f = p->process(left, right, into);
    if (!f) {
      std::fprintf(stderr, "bench_pipeline_alloc: %s\n", f.error().message.c_str());
      return 1;
    }
  }
  getrusage(RUSAGE_SELF, &u1);
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Round out;
  out.cpu_ms_per_frame = (cpu_s(u1) - cpu_s(u0)) * 1e3 / a.frames;
  out.wall_ms_per_frame = wall_s * 1e3 / a.frames;
  out.minor_faults_per_frame = double(u1.ru_minflt - u0.ru_minflt) / a.frames;
  return write(fd, &out, sizeof out) == ssize_t(sizeof out) ? 0 : 1;
}

bool run_round(const Args& a, bool tuned, Round* out) {
  int fds[2];
  if (pipe(fds) != 0) return false;
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    _exit(child(a, tuned, fds[1]));
  }
  close(fds[1]);
  const bool read_ok = pid > 0 && read(fds[0], out, sizeof *out) == ssize_t(sizeof *out);
  close(fds[0]);
  int st = 0;
  if (pid > 0) waitpid(pid, &st, 0);
  return read_ok && WIFEXITED(st) && WEXITSTATUS(st) == 0;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? 0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    const bool has = i + 1 < argc;
    if (k == "--frames" && has)
      a.frames = std::atoi(argv[++i]);
    else if (k == "--rounds" && has)
      a.rounds = std::atoi(argv[++i]);
    else if (k == "--num-disparities" && has)
      a.num_disparities = std::atoi(argv[++i]);
    else if (k == "--downscale" && has)
      a.downscale = std::atoi(argv[++i]);
    else if (k == "--ab" && has &&
             (std::strcmp(argv[i + 1], "malloc") == 0 || std::strcmp(argv[i + 1], "threads") == 0))
      a.ab_threads = std::strcmp(argv[++i], "threads") == 0;
    else {
      std::fprintf(stderr,
                   "usage: bench_pipeline_alloc [--frames N] [--rounds R] "
                   "[--num-disparities N] [--downscale 1|2] [--ab malloc|threads]\n");
      return 2;
    }
  }
  if (a.frames < 1 || a.rounds < 1) {
    std::fprintf(stderr, "bench_pipeline_alloc: --frames and --rounds must be >= 1\n");
    return 2;
  }
  std::vector<double> cpu[2], wall[2], faults[2];
  for (int round = 0; round < a.rounds; ++round) {
    for (int tuned = 0; tuned < 2; ++tuned) {
      Round r;
      if (!run_round(a, tuned == 1, &r)) {
        std::fprintf(stderr, "bench_pipeline_alloc: a %s round failed\n", tuned ? "B" : "A");
        return 1;
      }
      cpu[tuned].push_back(r.cpu_ms_per_frame);
      wall[tuned].push_back(r.wall_ms_per_frame);
      faults[tuned].push_back(r.minor_faults_per_frame);
    }
  }
  double load[3] = {0, 0, 0};
  getloadavg(load, 3);
  for (int tuned = 0; tuned < 2; ++tuned) {
    std::printf(
        "{\"bench\":\"pipeline_alloc\",\"impl\":\"%s\",\"width\":640,\"height\":480,"
        "\"num_disparities\":%d,\"downscale\":%d,\"rounds\":%d,\"frames_per_round\":%d,"
        "\"cpu_ms_per_frame\":%.1f,\"wall_ms_per_frame\":%.1f,\"minor_faults_per_frame\":%.0f,"
        "\"loadavg\":%.1f}\n",
        a.ab_threads ? (tuned ? "opencv_one_thread" : "opencv_default_threads")
                     : (tuned ? "malloc_tuned" : "glibc_default"),
        a.num_disparities, a.downscale, a.rounds, a.frames, median(cpu[tuned]), median(wall[tuned]),
        median(faults[tuned]), load[0]);
  }
  std::printf(
      "{\"bench\":\"pipeline_alloc\",\"impl\":\"ratio\",\"num_disparities\":%d,"
      "\"downscale\":%d,\"ab\":\"%s\",\"cpu_b_over_a\":%.3f,\"wall_b_over_a\":%.3f}\n",
      a.num_disparities, a.downscale, a.ab_threads ? "threads" : "malloc",
      median(cpu[1]) / median(cpu[0]), median(wall[1]) / median(wall[0]));
  return 0;
}

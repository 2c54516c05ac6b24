// bench_camera: frames/s and grab-to-copy latency from Aravis's fake GigE Vision camera
// (arv-fake-gv-camera-0.8 on 127.0.0.1, started by the benchmark) and the in-process Fake.
// The latency is grab-to-publish: from the buffer's system timestamp (set by Aravis when the
// frame is complete) to the return of bus::Publisher::publish() after the frame's single
// copy into a loaned bus slot (what camera_grabber does), with one subscriber attached.
// One JSON line per row:
// {"bench":"camera","impl":"aravis_gv|aravis_fake","width":..,"height":..,"frames":..,
//  "fps":..,"p50_us":..,"p99_us":..,"copies_per_frame":1,"dropped":..}
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <thread>
#include <vector>

#include <unistd.h>

#include <argraph/bus/bus.h>
#include <argraph/camera/source.h>
#include <argraph/core/time.h>

extern char** environ;
using namespace std::chrono_literals;

namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(p * double(v.size())))];
}

void run(const char* impl, const std::string& spec, int width, int height, int frames) {
  argraph::camera::SourceOptions o;
  o.width_px = width;
  o.height_px = height;
  o.frame_rate_hz = 1000;  // as fast as the fake camera goes
  auto src = argraph::camera::open_source(spec, o);
  if (!src) {
    std::fprintf(stderr, "bench_camera: %s\n", src.error().message.c_str());
    return;
  }
  const argraph::bus::Graph graph{"benchcam" + std::to_string(getpid())};
  argraph::bus::TopicOptions t;
  t.slot_bytes = std::size_t(width) * height * 4 + 4096;
  t.slots = 8;
  auto pub = argraph::bus::Publisher::create(graph, "/camera/left/image", {}, t);
  auto sub = argraph::bus::Subscriber::create(graph, "/camera/left/image", {});
  if (!pub || !sub) {
    std::fprintf(stderr, "bench_camera: bus: %s\n",
                 (!pub ? pub.error().message : sub.error().message).c_str());
    return;
  }
  std::vector<double> lat_us;
  std::uint64_t publish_failures = 0;
  int got = 0;
  const std::int64_t t0 = argraph::steady_now_ns();
  for (int i = 0; i < frames * 4 && got < frames; ++i) {
    auto r = (*src)->grab(2000ms, [&](std::span<const argraph::camera::FrameView> v) {
      auto loan = pub->loan();
      if (!loan) return void(++publish_failures);
      const std::size_t n = std::min(loan->buffer().size(), v[0].bytes);
      std::memcpy(loan->buffer().data(), v[0].data, n);
      if (!pub->publish(std::move(*loan), n, v[0].stamp_ns)) return void(++publish_failures);
      lat_us.push_back(double(argraph::wall_now_ns() - v[0].stamp_ns) / 1e3);
      while (auto s = sub->take()) {
        if (!*s) break;  // drain: the subscriber keeps up (it only releases its views)
      }
    });
    if (r) ++got;
  }
  const double s = double(argraph::steady_now_ns() - t0) / 1e9;
  std::printf("{\"bench\":\"camera\",\"impl\":\"%s\",\"width\":%d,\"height\":%d,\"frames\":%d,"
              "\"fps\":%.1f,\"p50_us\":%.1f,\"p99_us\":%.1f,\"copies_per_frame\":1,"
              "\"dropped\":%llu,\"publish_failures\":%llu}\n",
              impl, width, height, got, got / s, percentile(lat_us, 0.5),
              percentile(lat_us, 0.99), (unsigned long long)(*src)->dropped(), (unsigned long long)publish_failures);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = (argc > 1 && !std::strcmp(argv[1], "--quick")) ? 30 : 200;
  run("aravis_fake", "aravis:Fake_1", 512, 512, frames);
  run("aravis_fake", "aravis:Fake_1", 2048, 2048, frames / 2);

  pid_t pid = -1;
  const char* args[] = {"arv-fake-gv-camera-0.8", "-i", "127.0.0.1", "-s", "BENCH", nullptr};
  if (posix_spawnp(&pid, args[0], nullptr, nullptr, const_cast<char**>(args), environ) != 0) {
    std::fprintf(stderr, "bench_camera: cannot start arv-fake-gv-camera-0.8 (aravis-tools)\n");
    return 1;
  }
  std::this_thread::sleep_for(1s);
  run("aravis_gv", "aravis:Aravis-Fake-BENCH", 512, 512, frames);
  run("aravis_gv", "aravis:Aravis-Fake-BENCH", 2048, 2048, frames / 2);
  kill(pid, SIGTERM);
  waitpid(pid, nullptr, 0);
  return 0;
}

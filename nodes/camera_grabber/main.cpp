// camera_grabber: publishes frames of a camera::Source on /camera/<side>/image, and the
// calibration files latched on /camera/<side>/calibration. Each frame goes from the driver
// buffer into the loaned bus slot with one copy (debayering included).
//   camera_grabber --list                       every backend's devices
//   camera_grabber --param source=SPEC [--frames N]   N frames, then one JSON line
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>

#include <argraph/camera/source.h>
#include "frame_publisher.h"
#include <argraph/core/time.h>
#include <argraph/node/start.h>
#include <spdlog/spdlog.h>

using namespace argraph;

namespace {
node::Params declare() {
  node::Params p;
  p.declare_string("source", "aravis:", "aravis:ID, libcamera:INDEX|ID, files:GLOB, video:FILE, "
                   "stereo:LEFT_GLOB,RIGHT_GLOB, synthetic:room");
  p.declare_string("encoding", "rgb8", "published encoding; 'raw' keeps the camera's",
                   {"rgb8", "bgr8", "mono8", "raw"});
  p.declare_string("calibration", "", "left (or only) camera calibration file, or a stereo "
                   "file (argraph.stereo/1, OpenCV stereo) for both cameras; latched "
                   "(default: the source's own, e.g. synthetic:room)");
  p.declare_string("calibration_right", "", "right camera calibration file, latched");
  p.declare_string("frame_id", "camera_left", "optical frame of the left (or only) camera");
  p.declare_string("frame_id_right", "camera_right", "optical frame of the right camera");
  p.declare_string("pixel_format", "", "GenICam PixelFormat to request (Mono8, RGB8, BayerRG8..)");
  p.declare_int("width", 0, "region width in pixels, 0 keeps the camera's", {0, 65535});
  p.declare_int("height", 0, "region height in pixels, 0 keeps the camera's", {0, 65535});
  p.declare_int("offset_x", 0, "region x offset in pixels", {0, 65535});
  p.declare_int("offset_y", 0, "region y offset in pixels", {0, 65535});
  p.declare_double("frame_rate_hz", 0, "acquisition / file frame rate, 0 keeps the camera's", {0, 10000});
  p.declare_double("exposure_us", -1, "exposure in microseconds, <0 keeps the camera's");
  p.declare_double("gain_db", -1, "analog gain in dB, <0 keeps the camera's");
  p.declare_string("trigger", "off", "off, software, or a trigger line name (Line1)");
  p.declare_int("buffers", 8, "driver buffers in the pool", {2, 256});
  p.declare_bool("loop", false, "files/video: start again at the end");
  p.declare_double("loss_timeout_s", 5, "a free-running live camera silent this long is "
                   "treated as lost and reconnected", {0.1, 3600});
  p.declare_double("max_backoff_s", 2, "longest wait between reconnection attempts",
                   {0.01, 3600});
  p.declare_double("wait_for_subscribers_s", 0, "wait this long for a first subscriber of each "
                   "new topic (recorders discovering topics)", {0, 3600});
  p.declare_int("frames", 0, "stop after this many frames (0: run until stopped)", {0, 1e12});
  return p;
}
}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--list")) {
      std::vector<std::string> notes;
      for (const auto& d : camera::list_devices(&notes)) {
        std::printf("%-40s %s\n", d.spec.c_str(), d.description.c_str());
      }
      for (const auto& n : notes) std::printf("# %s\n", n.c_str());
      return 0;
    }
  }
  node::StartOptions so;
  so.allow_extra_args = true;  // --frames N
  auto started = node::start_node(argc, argv, "camera_grabber", declare(),
                                  "Publishes camera frames and calibration on the bus", so);
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  const node::Params& p = n.params();
  std::int64_t max_frames = p.get_int("frames");
  for (std::size_t i = 0; i + 1 < started.rest.size(); ++i) {
    if (started.rest[i] == "--frames") max_frames = std::stoll(started.rest[i + 1]);
  }
  camera::SourceOptions o;
  o.pixel_format = p.get_string("pixel_format");
  o.width_px = int(p.get_int("width"));
  o.height_px = int(p.get_int("height"));
  o.offset_x_px = int(p.get_int("offset_x"));
  o.offset_y_px = int(p.get_int("offset_y"));
  o.frame_rate_hz = p.get_double("frame_rate_hz");
  o.exposure_us = p.get_double("exposure_us");
  o.gain_db = p.get_double("gain_db");
  o.trigger = p.get_string("trigger");
  o.buffers = int(p.get_int("buffers"));
  o.loop = p.get_bool("loop");
  o.loss_timeout = std::chrono::milliseconds(std::int64_t(1000 * p.get_double("loss_timeout_s")));
  o.max_backoff = std::chrono::milliseconds(std::int64_t(1000 * p.get_double("max_backoff_s")));
  auto source = camera::open_source(p.get_string("source"), o);
  if (!source) {
    n.log().error("{}", source.error().message);
    return 1;
  }
  n.log().info("{}", (*source)->describe());

  grabber::FramePublisher out(n, p.get_string("encoding"),
                             {p.get_string("frame_id"), p.get_string("frame_id_right")},
                             std::chrono::milliseconds(std::int64_t(1000 * p.get_double("wait_for_subscribers_s"))));
  const std::string calib[2] = {p.get_string("calibration"), p.get_string("calibration_right")};
  const auto known = (*source)->cameras();
  // A stereo file (argraph.stereo/1 or OpenCV's stereo output) as `calibration` gives both
  // cameras, unless calibration_right names another file for the right one.
  std::optional<scene::StereoModel> stereo_file;
  if (!calib[0].empty()) {
    if (auto st = scene::read_stereo_model(calib[0])) stereo_file = std::move(*st);
  }
  for (int v = 0; v < std::min((*source)->views(), 2); ++v) {
    if (calib[v].empty() && !stereo_file && std::size_t(v) >= known.size()) continue;
    Result<scene::CameraModel, scene::CalibError> model =
        stereo_file && (v == 0 || calib[1].empty()) ? (v == 0 ? stereo_file->left : stereo_file->right)
        : calib[v].empty()                          ? known[v]
                                                    : scene::read_camera_model(calib[v]);
    if (!model) return n.log().error("{}", model.error().message), 1;
    if (!out.publish_calibration(v, *model)) return 1;
  }
  std::uint64_t published = 0, failed = 0;
  std::string last_warning;
  std::uint64_t repeats = 0;
  std::int64_t first = 0, last = 0;
  const std::int64_t t0 = steady_now_ns();
  while (n.ok() && (max_frames == 0 || std::int64_t(published) < max_frames)) {
    auto got = (*source)->grab(std::chrono::milliseconds(200), [&](auto views) {
      if (!out.publish(views)) ++failed;
      if (!first) first = views[0].stamp_ns;
      last = views[0].stamp_ns;
      ++published;
    });
    if (!got && got.error().code == camera::CameraError::kEndOfStream) break;
    if (!got && got.error().code != camera::CameraError::kTimeout) {
      // While a camera is away the same message comes every attempt: say it once, then
      // how often it repeated when something else happens.
      if (got.error().message != last_warning) {
        if (repeats) n.log().warn("(previous message repeated {} times)", repeats);
        n.log().warn("{}", got.error().message);
        last_warning = got.error().message;
        repeats = 0;
      } else {
        ++repeats;
      }
    } else if (got) {
      if (!last_warning.empty()) {
        n.log().info("frames flow again (last problem: {}{})", last_warning,
                     repeats ? " (repeated " + std::to_string(repeats) + " times)" : "");
      }
      last_warning.clear();
      repeats = 0;
    }
    (void)n.spin_once(std::chrono::nanoseconds(0));
  }
  const double s = double(steady_now_ns() - t0) / 1e9;
  if (max_frames > 0) {
    std::printf("{\"frames\":%llu,\"dropped\":%llu,\"fps\":%.2f,\"first_stamp_ns\":%lld,"
                "\"last_stamp_ns\":%lld}\n",
                (unsigned long long)published, (unsigned long long)((*source)->dropped() + failed),
                s > 0 ? published / s : 0.0, (long long)first, (long long)last);
  }
  return 0;
}

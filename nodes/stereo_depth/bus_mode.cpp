#include "bus_mode.h"
#include "malloc_tuning.h"
#include "thread_policy.h"

#include <cstdlib>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <spdlog/spdlog.h>
#include <opencv2/imgproc.hpp>

#include <argraph/convert/convert.h>
#include <argraph/msgs/DepthMesh_generated.h>
#include <argraph/node/start.h>
#include <argraph/scene/camera_model.h>
#include <argraph/stereo/pipeline.h>

namespace argraph::stereo_depth {
namespace {

struct Frame {
  cv::Mat image;  // own copy, 8-bit, 1 or 3 channels (a pooled buffer, see Side::spare)
  std::int64_t stamp_ns = -1;
  std::string frame_id;
  std::string encoding;  // of the message (the channel order of image)
};

// Images waiting for their partner, oldest first (the topics are taken independently, so a
// pair's two halves may arrive several messages apart).
struct Side {
  std::deque<Frame> pending;
  // Pixel buffers of frames done with, reused for the next images (no allocation per image).
  std::vector<cv::Mat> spare;
  std::optional<scene::CameraModel> calibration;
  node::Subscription images;
};
constexpr std::size_t kMaxPending = 8;

// Copies a RawImage into `out` (reusing its buffer when the size and type match) as an 8-bit
// image SGBM takes (colour order does not matter to it).
Result<void, std::string> to_matchable(const foxglove::RawImage& msg, cv::Mat* out) {
  auto view = convert::image_view(msg);
  if (!view) return fail(std::string("image"), view.error().message);
  if (view->type() == CV_8UC4) {
    cv::cvtColor(*view, *out, cv::COLOR_BGRA2BGR);
  } else if (view->type() == CV_8UC3 || view->type() == CV_8UC1) {
    view->copyTo(*out);
  } else {
    return fail(std::string("image"), "encoding '" + msg.encoding()->str() +
                                          "' is not an 8-bit image (mono8, bgr8, rgb8, ...)");
  }
  return {};
}

// A RawImage being built in a loaned slot: header, strings and table written, pixels not
// yet. `pixels` is a cv::Mat header over the message's data vector, inside the slot.
struct SlotImage {
  node::MessageLoan loan;
  flatbuffers::Offset<foxglove::RawImage> root;
  cv::Mat pixels;
};

Result<SlotImage, std::string> loan_image(node::Publisher<foxglove::RawImage>& pub, cv::Size size,
                                          int type, std::string_view encoding,
                                          std::string_view frame_id, std::int64_t stamp_ns) {
  const std::size_t row = std::size_t(size.width) * CV_ELEM_SIZE(type);
  const std::size_t bytes = row * std::size_t(size.height);
  // Strings and table take well under 64 KiB; with that headroom the builder never leaves
  // the slot, so the pixel pointer stays valid until publish.
  if (bytes + (64 << 10) > pub.slot_bytes())
    return fail(pub.topic(), "slots of " + std::to_string(pub.slot_bytes()) +
                                 " bytes are too small for a " + std::to_string(size.width) + "x" +
                                 std::to_string(size.height) + " " + std::string(encoding) +
                                 " image (" + std::to_string(bytes) + " bytes + 64 KiB)");
  auto l = pub.loan();
  if (!l) return fail(pub.topic(), l.error().message);
  SlotImage out{std::move(*l), {}, {}};
  auto& b = out.loan.builder();
  auto frame = b.CreateString(frame_id.data(), frame_id.size());
  auto enc = b.CreateString(encoding.data(), encoding.size());
  std::uint8_t* dst = nullptr;
  auto data = b.CreateUninitializedVector<std::uint8_t>(bytes, &dst);
  const foxglove::Time t = convert::to_time(stamp_ns);
  out.root = foxglove::CreateRawImage(b, &t, frame, std::uint32_t(size.width),
                                      std::uint32_t(size.height), enc, std::uint32_t(row), data);
  out.pixels = cv::Mat(size, type, dst, row);
  return out;
}

class StereoDepthNode {
 public:
  explicit StereoDepthNode(node::Node& n) : n_(n) {
    const auto& p = n.params();
    options_.matcher.num_disparities = int(p.get_int("num_disparities"));
    options_.matcher.downscale = int(p.get_int("downscale"));
    // The census keeps its own threads whatever opencv_threads says (thread_policy.h).
    options_.matcher.census_threads = resolve_census_threads(int(p.get_int("census_threads")));
    apply_opencv_threads(int(p.get_int("opencv_threads")));
    const std::string matcher = p.get_string("matcher"), simd = p.get_string("simd");
    if (!stereo::parse_matcher_algorithm(matcher, &options_.matcher.algorithm))
      param_error_ = "matcher must be 'sgbm' or 'census', got '" + matcher + "'";
    else if (!stereo::parse_simd_level(simd, &options_.matcher.simd))
      param_error_ = "simd must be 'auto', 'scalar', 'avx2' or 'avx512', got '" + simd + "'";
    else if (const std::string i = p.get_string("interpolation");
             !stereo::parse_interpolation(i, &options_.rectifier.interpolation))
      param_error_ = "interpolation must be 'linear', 'cubic' or 'lanczos', got '" + i + "'";
    options_.build_mesh = p.get_bool("publish_mesh");
    options_.mesh.target_triangles = int(p.get_int("mesh_triangles"));
    options_.mesh.grid_step_px = int(p.get_int("mesh_grid_step_px"));
    tolerance_ns_ = std::int64_t(p.get_double("stamp_tolerance_ms") * 1e6);
    publish_rectified_ = p.get_bool("publish_rectified");
  }

  bool start() {
    std::string why;
    if (!param_error_.empty()) return n_.log().error("parameters: {}", param_error_), false;
    if (!options_.IsValid(&why)) return n_.log().error("parameters: {}", why), false;
    const std::string file = n_.params().get_string("calibration");
    if (!file.empty()) {
      auto model = scene::read_stereo_model(file);
      if (!model) return n_.log().error("{}", model.error().message), false;
      auto p = stereo::StereoPipeline::create(*model, options_);
      if (!p) return n_.log().error("{}: {}", file, p.error().message), false;
      set_pipeline(std::move(*p));
    } else {
      for (int s = 0; s < 2; ++s) {
        node::SubscribeOptions latched;
        latched.bus.history = 1;
        auto sub = n_.subscribe<foxglove::CameraCalibration>(
            s == 0 ? "/camera/left/calibration" : "/camera/right/calibration",
            [this, s](const foxglove::CameraCalibration& m, const bus::Sample&) {
              on_calibration(s, m);
            },
            latched);
        if (!sub) return n_.log().error("{}", sub.error().message), false;
      }
    }
    for (int s = 0; s < 2; ++s) {
      auto sub = n_.subscribe<foxglove::RawImage>(
          s == 0 ? "/camera/left/image" : "/camera/right/image",
          [this, s](const foxglove::RawImage& m, const bus::Sample& sample) {
            on_image(s, m, sample);
          });
      if (!sub) return n_.log().error("{}", sub.error().message), false;
      side_[s].images = std::move(*sub);
    }
    bus::TopicOptions latched;
    latched.history_depth = 1;
    latched.slot_bytes = 64 << 10;
    auto cal = n_.advertise<foxglove::CameraCalibration>("/stereo/calibration", latched);
    if (!cal) return n_.log().error("{}", cal.error().message), false;
    calibration_pub_ = std::move(*cal);
    if (pipeline_) publish_calibration();
    return true;
  }

 private:
  void set_pipeline(stereo::StereoPipeline p) {
    pipeline_.emplace(std::move(p));
    const auto& g = pipeline_->geometry();
    n_.log().info("rectified geometry {}x{}, f {:.1f} px, baseline {:.4f} m, {} disparities",
                  g.width_px, g.height_px, g.focal_px, g.baseline_m,
                  options_.matcher.num_disparities);
    if (calibration_pub_.valid()) publish_calibration();
  }

  void publish_calibration() {
    auto r = calibration_pub_.build_and_publish(n_.now_ns(), [&](auto& b) {
      return convert::build_calibration(b, pipeline_->camera(), n_.now_ns());
    });
    if (!r) n_.report_error(r.error().message);
  }

  void on_calibration(int s, const foxglove::CameraCalibration& m) {
    auto model = convert::camera_model(m);
    if (!model) return n_.report_error("calibration: " + model.error().message);
    side_[s].calibration = *model;
    if (!side_[0].calibration || !side_[1].calibration) return;
    auto p = stereo::StereoPipeline::create(*side_[0].calibration, *side_[1].calibration, options_);
    if (!p) return n_.report_error("calibration: " + p.error().message);
    set_pipeline(std::move(*p));
  }

  void recycle(Side& side, Frame& f) {
    if (!f.image.empty() && side.spare.size() < kMaxPending + 2)
      side.spare.push_back(std::move(f.image));
    f.image = cv::Mat();
  }

  // Drops side.pending[0, n) unprocessed, counted in the topic's drops.
  void drop_oldest(Side& side, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      recycle(side, side.pending.front());
      side.pending.pop_front();
    }
    side.images.count_dropped(n);
  }

  void on_image(int s, const foxglove::RawImage& m, const bus::Sample& sample) {
    Side& side = side_[s];
    Frame f;
    if (!side.spare.empty()) {
      f.image = std::move(side.spare.back());
      side.spare.pop_back();
    }
    if (auto ok = to_matchable(m, &f.image); !ok) {
      recycle(side, f);
      return n_.report_error((s == 0 ? "left " : "right ") + ok.error().message);
    }
    std::string encoding = m.encoding() ? m.encoding()->str() : "";
    if (encoding == "rgba8") encoding = "rgb8";  // the alpha channel was dropped
    if (encoding == "bgra8") encoding = "bgr8";
    if (f.image.channels() == 3 && encoding != "rgb8") encoding = "bgr8";
    if (f.image.channels() == 1) encoding = "mono8";
    f.stamp_ns = sample.stamp_ns();
    f.frame_id = m.frame_id() ? m.frame_id()->str() : "";
    f.encoding = std::move(encoding);
    side.pending.push_back(std::move(f));
    if (side.pending.size() > kMaxPending) drop_oldest(side, 1);
    // Free-running, a node that fell behind matches only the newest complete pair: while
    // more images wait in the bus, this one is not the newest, so match after taking them
    // (latency stays one processing time instead of a queue). In lockstep replay the player
    // waits for this callback's ack before it publishes more, so no image is ever waiting
    // and every pair is matched, in order. A full queue is matched anyway, so that images
    // arriving faster than they are taken cannot hold the matching off for ever.
    const bool more_waiting = side_[0].images.has_pending() || side_[1].images.has_pending();
    if (!n_.lockstep() && more_waiting && side.pending.size() < kMaxPending) return;
    process_newest_pair();
  }

  // Matches the newest left image that has a right partner (the right image nearest in
  // stamp, within the tolerance); the images older than the pair are dropped, counted.
  void process_newest_pair() {
    auto& lefts = side_[0].pending;
    auto& rights = side_[1].pending;
    std::size_t li = lefts.size(), ri = rights.size();
    while (li > 0 && ri == rights.size()) {
      --li;
      const std::int64_t t = lefts[li].stamp_ns;
      for (std::size_t j = 0; j < rights.size(); ++j) {
        const std::int64_t gap = std::llabs(rights[j].stamp_ns - t);
        if (gap <= tolerance_ns_ &&
            (ri == rights.size() || gap < std::llabs(rights[ri].stamp_ns - t)))
          ri = j;
      }
    }
    if (ri == rights.size()) return;  // wait for a partner
    drop_oldest(side_[0], li);
    drop_oldest(side_[1], ri);
    Frame l = std::move(lefts.front()), r = std::move(rights.front());
    lefts.pop_front();
    rights.pop_front();
    if (l.stamp_ns <= last_stamp_ns_) {
      // Not newer than the pair last matched (a stamp replayed or sent twice).
      side_[0].images.count_dropped();
      side_[1].images.count_dropped();
    } else if (!pipeline_) {
      if (!warned_no_calibration_)
        n_.report_error("no calibration yet: waiting for /camera/{left,right}/calibration");
      warned_no_calibration_ = true;
      side_[0].images.count_dropped();
      side_[1].images.count_dropped();
    } else {
      last_stamp_ns_ = l.stamp_ns;
      process(l, r);
    }
    recycle(side_[0], l);
    recycle(side_[1], r);
  }

  // Opens /stereo/depth and /stereo/left/image_rect for images of the rectified size.
  bool open_outputs(const Frame& left) {
    const auto& g = pipeline_->geometry();
    const std::size_t pixels = std::size_t(g.width_px) * std::size_t(g.height_px);
    if (!depth_pub_.valid()) {
      bus::TopicOptions t;
      t.slot_bytes = pixels * sizeof(float) + (64 << 10);
      t.slots = 8;
      auto pub = n_.advertise<foxglove::RawImage>("/stereo/depth", t);
      if (!pub) return n_.report_error(pub.error().message), false;
      depth_pub_ = std::move(*pub);
    }
    if (publish_rectified_ && !rect_pub_.valid()) {
      bus::TopicOptions t;
      t.slot_bytes = pixels * left.image.elemSize() + (64 << 10);
      t.slots = 8;
      auto pub = n_.advertise<foxglove::RawImage>("/stereo/left/image_rect", t);
      if (!pub) return n_.report_error(pub.error().message), false;
      rect_pub_ = std::move(*pub);
    }
    return true;
  }

  void process(const Frame& l, const Frame& r) {
    if (!open_outputs(l)) return;
    const std::string& frame =
        pipeline_->camera().frame_id.empty() ? l.frame_id : pipeline_->camera().frame_id;
    const auto& g = pipeline_->geometry();
    const cv::Size size(g.width_px, g.height_px);
    // The pipeline writes the rectified left image and the depth map straight into the
    // pixel vectors of their messages, in the loaned slots.
    std::optional<SlotImage> rect;
    if (publish_rectified_) {
      // Without a slot for it (reported) the depth map is still published.
      auto s = loan_image(rect_pub_, size, l.image.type(), l.encoding, frame, l.stamp_ns);
      if (s)
        rect.emplace(std::move(*s));
      else
        n_.report_error(s.error().message);
    }
    auto depth = loan_image(depth_pub_, size, CV_32FC1, "32FC1", frame, l.stamp_ns);
    if (!depth) return n_.report_error(depth.error().message);
    const stereo::PipelineOutputs into{rect ? rect->pixels : cv::Mat(), depth->pixels};
    auto f = pipeline_->process(l.image, r.image, into);
    if (!f) return n_.report_error(f.error().message);
    if (f->summary.matcher.all_unknown)
      n_.log().warn("all depth unknown: {}", f->summary.matcher.reason);
    // The rectified left image first: the depth map is what triggers the rest of the graph
    // (placements, the scenario's frame barrier), and it belongs to this image.
    if (rect) publish_image(rect_pub_, *rect, f->left_rect, l.stamp_ns);
    publish_image(depth_pub_, *depth, f->depth_m, l.stamp_ns);
    if (f->mesh) publish_mesh(*f, frame, l.stamp_ns);
  }

  // Publishes `slot` once its pixels hold `image` (copied only when the pipeline could not
  // write in place); failures are reported.
  void publish_image(node::Publisher<foxglove::RawImage>& pub, SlotImage& slot,
                     const cv::Mat& image, std::int64_t stamp_ns) {
    if (image.data != slot.pixels.data) {
      if (image.size() != slot.pixels.size() || image.type() != slot.pixels.type())
        return n_.report_error(pub.topic() + ": the pipeline's image does not match the " +
                               "rectified geometry");
      image.copyTo(slot.pixels);
    }
    auto r = pub.publish(std::move(slot.loan), slot.root, stamp_ns);
    if (!r) n_.report_error(r.error().message);
  }

  void publish_mesh(const stereo::StereoFrame& f, const std::string& frame, std::int64_t stamp_ns) {
    if (!mesh_pub_.valid()) {
      bus::TopicOptions t;
      // Vertices <= 3 per triangle (12 B each) + 12 B of indices per triangle.
      t.slot_bytes = std::size_t(options_.mesh.target_triangles) * 48 + (64 << 10);
      t.slots = 8;
      auto pub = n_.advertise<argraph::DepthMesh>("/stereo/mesh", t);
      if (!pub) return n_.report_error(pub.error().message);
      mesh_pub_ = std::move(*pub);
    }
    // The message carries the maximum only: not the full measure's percentiles (sorting
    // ~300k errors per frame), the same value.
    const double max_error_m = stereo::max_mesh_depth_error(
        *f.mesh, f.depth_m, stereo::DepthIntrinsics::from(pipeline_->geometry()));
    auto r = mesh_pub_.build_and_publish(stamp_ns, [&](auto& b) {
      return argraph::CreateDepthMeshDirect(
          b, std::uint64_t(stamp_ns), frame.c_str(), &f.mesh->vertices_m, &f.mesh->indices,
          std::uint32_t(f.summary.mesh.triangles_before), float(max_error_m));
    });
    if (!r) n_.report_error(r.error().message);
  }

  node::Node& n_;
  stereo::PipelineOptions options_;
  std::int64_t tolerance_ns_ = 0;
  std::optional<stereo::StereoPipeline> pipeline_;
  Side side_[2];
  std::int64_t last_stamp_ns_ = -1;
  bool warned_no_calibration_ = false;
  node::Publisher<foxglove::RawImage> depth_pub_;
  node::Publisher<foxglove::CameraCalibration> calibration_pub_;
  node::Publisher<argraph::DepthMesh> mesh_pub_;
  node::Publisher<foxglove::RawImage> rect_pub_;
  bool publish_rectified_ = true;
  std::string param_error_;  // a string parameter out of its set (reported by start())
};

}  // namespace

int run_bus(int argc, char** argv) {
  const bool malloc_tuned = keep_freed_memory();  // malloc_tuning.h: no page faults per frame
  node::Params p;
  p.declare_string("calibration", "",
                   "stereo calibration file; empty: use /camera/{left,right}/calibration")
      .declare_int("num_disparities", 128, "disparities searched (multiple of 16)", {16, 1024})
      .declare_int("downscale", 1, "match at 1/downscale resolution (1 or 2)", {1, 2})
      .declare_string("matcher", stereo::to_string(stereo::MatcherOptions{}.algorithm),
                      "raw matcher: sgbm (OpenCV StereoSGBM) or census (census / SGM)",
                      {"sgbm", "census"})
      .declare_int("census_threads", 0,
                   "census matcher threads: 1, 2, or 0 = 2 when OpenCV may use several", {0, 2})
      .declare_int("opencv_threads", 0,
                   "threads of OpenCV's calls (remap, smoother, filters); 0: OpenCV's default. "
                   "1: ~4 ms less CPU per pair, ~5 ms more latency (bench/pipeline/README.md)",
                   {0, 64})
      .declare_string("simd", "auto",
                      "census kernels: auto (best this CPU runs), scalar, avx2 or avx512",
                      {"auto", "scalar", "avx2", "avx512"})
      .declare_string("interpolation", stereo::to_string(stereo::RectifierOptions{}.interpolation),
                      "rectification resampling: linear, cubic (~3x linear's time; use it "
                      "for a self-calibrated rig, bench/stereo/README.md) or lanczos",
                      {"linear", "cubic", "lanczos"})
      .declare_double("stamp_tolerance_ms", 1.0, "largest left/right capture-stamp gap", {0, 1e3})
      .declare_bool("publish_mesh", true, "publish /stereo/mesh")
      .declare_bool(
          "publish_rectified", true,
          "publish the rectified left image (the depth map's pixels) on /stereo/left/image_rect")
      .declare_int("mesh_triangles", 10000, "triangles of the decimated mesh", {1, 1e7})
      .declare_int("mesh_grid_step_px", 2, "tessellation grid step, pixels", {1, 64});
  auto started = node::start_node(argc, argv, "stereo_depth", std::move(p),
                                  "Dense depth and its mesh from a stereo pair. Offline mode: "
                                  "stereo_depth --left L --right R (--calibration F | "
                                  "--middlebury-calib C) --disparity-out D.pfm [--depth-out "
                                  "Z.pfm] [--mesh-out M.ply] [--json] (--left L --help: all "
                                  "offline flags)");
  if (!started.node) return started.exit_code;
  if (!malloc_tuned)
    started.node->log().warn("mallopt refused the thresholds: large buffers fault in per frame");
  StereoDepthNode node(*started.node);
  if (!node.start()) return 1;
  return started.node->spin() ? 0 : 1;
}

}  // namespace argraph::stereo_depth

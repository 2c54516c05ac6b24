#include "bus_mode.h"

#include <cstdlib>
#include <deque>
#include <optional>
#include <string>

#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include <argraph/convert/convert.h>
#include <argraph/msgs/DepthMesh_generated.h>
#include <argraph/node/start.h>
#include <argraph/scene/camera_model.h>
#include <argraph/stereo/pipeline.h>

namespace argraph::stereo_depth {
namespace {

struct Frame {
  cv::Mat image;  // own copy, 8-bit, 1 or 3 channels
  std::int64_t stamp_ns = -1;
  std::string frame_id;
  std::string encoding;  // of the message (the channel order of image)
};

// Images waiting for their partner, oldest first (the topics are taken independently, so a
// pair's two halves may arrive several messages apart).
struct Side {
  std::deque<Frame> pending;
  std::optional<scene::CameraModel> calibration;
};
constexpr std::size_t kMaxPending = 8;

// Copies a RawImage into an 8-bit image SGBM takes (colour order does not matter to it).
Result<cv::Mat, std::string> to_matchable(const foxglove::RawImage& msg) {
  auto view = convert::image_view(msg);
  if (!view) return fail(std::string("image"), view.error().message);
  cv::Mat out;
  if (view->type() == CV_8UC4) {
    cv::cvtColor(*view, out, cv::COLOR_BGRA2BGR);
  } else if (view->type() == CV_8UC3 || view->type() == CV_8UC1) {
    out = view->clone();
  } else {
    return fail(std::string("image"), "encoding '" + msg.encoding()->str() +
                                          "' is not an 8-bit image (mono8, bgr8, rgb8, ...)");
  }
  return out;
}

class StereoDepthNode {
 public:
  explicit StereoDepthNode(node::Node& n) : n_(n) {
    const auto& p = n.params();
    options_.matcher.num_disparities = int(p.get_int("num_disparities"));
    options_.matcher.downscale = int(p.get_int("downscale"));
    options_.build_mesh = p.get_bool("publish_mesh");
    options_.mesh.target_triangles = int(p.get_int("mesh_triangles"));
    options_.mesh.grid_step_px = int(p.get_int("mesh_grid_step_px"));
    tolerance_ns_ = std::int64_t(p.get_double("stamp_tolerance_ms") * 1e6);
    publish_rectified_ = p.get_bool("publish_rectified");
  }

  bool start() {
    std::string why;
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

  void on_image(int s, const foxglove::RawImage& m, const bus::Sample& sample) {
    auto img = to_matchable(m);
    if (!img) return n_.report_error((s == 0 ? "left " : "right ") + img.error().message);
    auto& mine = side_[s].pending;
    std::string encoding = m.encoding() ? m.encoding()->str() : "";
    if (encoding == "rgba8") encoding = "rgb8";  // the alpha channel was dropped
    if (encoding == "bgra8") encoding = "bgr8";
    if (img->channels() == 3 && encoding != "rgb8") encoding = "bgr8";
    if (img->channels() == 1) encoding = "mono8";
    mine.push_back({std::move(*img), sample.stamp_ns(), m.frame_id() ? m.frame_id()->str() : "",
                    std::move(encoding)});
    if (mine.size() > kMaxPending) mine.pop_front();
    // The partner: the other side's pending image nearest in stamp, within the tolerance.
    auto& other = side_[1 - s].pending;
    const std::int64_t t = mine.back().stamp_ns;
    auto best = other.end();
    for (auto it = other.begin(); it != other.end(); ++it)
      if (std::llabs(it->stamp_ns - t) <= tolerance_ns_ &&
          (best == other.end() || std::llabs(it->stamp_ns - t) < std::llabs(best->stamp_ns - t)))
        best = it;
    if (best == other.end()) return;  // wait for the partner
    Frame a = std::move(mine.back()), b = std::move(*best);
    // Everything up to the pair is older than it: drop it.
    mine.clear();
    other.erase(other.begin(), best + 1);
    const Frame& l = s == 0 ? a : b;
    const Frame& r = s == 0 ? b : a;
    if (l.stamp_ns <= last_stamp_ns_) return;
    last_stamp_ns_ = l.stamp_ns;
    if (!pipeline_) {
      if (!warned_no_calibration_)
        n_.report_error("no calibration yet: waiting for /camera/{left,right}/calibration");
      warned_no_calibration_ = true;
      return;
    }
    left_frame_id_ = l.frame_id;
    left_encoding_ = l.encoding;
    process(l.image, r.image, l.stamp_ns);
  }

  void process(const cv::Mat& left, const cv::Mat& right, std::int64_t stamp_ns) {
    auto f = pipeline_->process(left, right);
    if (!f) return n_.report_error(f.error().message);
    if (f->summary.matcher.all_unknown)
      n_.log().warn("all depth unknown: {}", f->summary.matcher.reason);
    const std::string& frame = pipeline_->camera().frame_id.empty()
                                   ? left_frame_id_
                                   : pipeline_->camera().frame_id;
    // The rectified left image first: the depth map is what triggers the rest of the graph
    // (placements, the scenario's frame barrier), and it belongs to this image.
    if (publish_rectified_) publish_rectified(f->left_rect, frame, stamp_ns);
    if (!depth_pub_.valid()) {
      bus::TopicOptions t;
      t.slot_bytes = f->depth_m.total() * sizeof(float) + (64 << 10);
      t.slots = 8;
      auto pub = n_.advertise<foxglove::RawImage>("/stereo/depth", t);
      if (!pub) return n_.report_error(pub.error().message);
      depth_pub_ = std::move(*pub);
    }
    auto r = depth_pub_.build_and_publish(stamp_ns, [&](auto& b) {
      return convert::build_image(b, f->depth_m, "32FC1", frame, stamp_ns);
    });
    if (!r) n_.report_error(r.error().message);
    if (f->mesh) publish_mesh(*f, frame, stamp_ns);
  }

  void publish_rectified(const cv::Mat& image, const std::string& frame, std::int64_t stamp_ns) {
    if (!rect_pub_.valid()) {
      bus::TopicOptions t;
      t.slot_bytes = image.total() * image.elemSize() + (64 << 10);
      t.slots = 8;
      auto pub = n_.advertise<foxglove::RawImage>("/stereo/left/image_rect", t);
      if (!pub) return n_.report_error(pub.error().message);
      rect_pub_ = std::move(*pub);
    }
    auto r = rect_pub_.build_and_publish(stamp_ns, [&](auto& b) {
      return convert::build_image(b, image, left_encoding_, frame, stamp_ns);
    });
    if (!r) n_.report_error(r.error().message);
  }

  void publish_mesh(const stereo::StereoFrame& f, const std::string& frame,
                    std::int64_t stamp_ns) {
    if (!mesh_pub_.valid()) {
      bus::TopicOptions t;
      // Vertices <= 3 per triangle (12 B each) + 12 B of indices per triangle.
      t.slot_bytes = std::size_t(options_.mesh.target_triangles) * 48 + (64 << 10);
      t.slots = 8;
      auto pub = n_.advertise<argraph::DepthMesh>("/stereo/mesh", t);
      if (!pub) return n_.report_error(pub.error().message);
      mesh_pub_ = std::move(*pub);
    }
    const auto err = stereo::measure_mesh_depth_error(*f.mesh, f.depth_m,
                                                      stereo::DepthIntrinsics::from(pipeline_->geometry()));
    auto r = mesh_pub_.build_and_publish(stamp_ns, [&](auto& b) {
      return argraph::CreateDepthMeshDirect(b, std::uint64_t(stamp_ns), frame.c_str(),
                                            &f.mesh->vertices_m, &f.mesh->indices,
                                            std::uint32_t(f.summary.mesh.triangles_before),
                                            float(err.max_error_m));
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
  std::string left_frame_id_;
  node::Publisher<foxglove::RawImage> depth_pub_;
  node::Publisher<foxglove::CameraCalibration> calibration_pub_;
  node::Publisher<argraph::DepthMesh> mesh_pub_;
  node::Publisher<foxglove::RawImage> rect_pub_;
  bool publish_rectified_ = true;
  std::string left_encoding_;
};

}  // namespace

int run_bus(int argc, char** argv) {
  node::Params p;
  p.declare_string("calibration", "",
                   "stereo calibration file; empty: use /camera/{left,right}/calibration")
      .declare_int("num_disparities", 128, "disparities searched (multiple of 16)", {16, 1024})
      .declare_int("downscale", 1, "match at 1/downscale resolution (1 or 2)", {1, 2})
      .declare_double("stamp_tolerance_ms", 1.0, "largest left/right capture-stamp gap", {0, 1e3})
      .declare_bool("publish_mesh", true, "publish /stereo/mesh")
      .declare_bool("publish_rectified", true,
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
  StereoDepthNode node(*started.node);
  if (!node.start()) return 1;
  return started.node->spin() ? 0 : 1;
}

}  // namespace argraph::stereo_depth

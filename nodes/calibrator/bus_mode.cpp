#include "bus_mode.h"

#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include <argraph/calib/board.h>
#include <argraph/calib/intrinsics.h>
#include <argraph/convert/convert.h>
#include <argraph/msgs/CameraCalibration_generated.h>
#include <argraph/msgs/RawImage_generated.h>
#include <argraph/node/start.h>

namespace argraph::calibrator {

namespace {

struct Collector {
  node::Node* n = nullptr;
  calib::BoardSpec board;
  calib::IntrinsicsOptions options;
  int views_wanted = 15;
  std::int64_t min_interval_ns = 0;
  std::string out;
  bool collecting = false;
  std::int64_t last_view_ns = 0;
  std::vector<calib::BoardObservation> views;
  node::Publisher<foxglove::CameraCalibration> pub;
  std::vector<node::Subscription> subs;

  void start_collecting() {
    views.clear();
    collecting = true;
    last_view_ns = 0;
    n->log().info("collecting {} views of the board", views_wanted);
  }

  void on_image(const foxglove::RawImage& msg, const bus::Sample& s) {
    if (!collecting) return;
    if (last_view_ns != 0 && s.stamp_ns() - last_view_ns < min_interval_ns) return;
    auto view = convert::image_view(msg);
    if (!view) return n->report_error("image: " + view.error().message);
    cv::Mat img = *view;
    if (img.type() == CV_8UC4) cv::cvtColor(*view, img, cv::COLOR_BGRA2GRAY);
    if (img.depth() != CV_8U) return n->report_error("image: expected an 8-bit encoding");
    auto obs = calib::detect_board(img, board, {}, "frame " + std::to_string(s.sequence()));
    if (!obs) return;  // no board in this frame
    last_view_ns = s.stamp_ns();
    views.push_back(std::move(*obs));
    n->log().info("view {}/{}", views.size(), views_wanted);
    if (static_cast<int>(views.size()) < views_wanted) return;
    collecting = false;
    auto r = calib::calibrate_intrinsics(views, options);
    if (!r) return n->report_error("calibration: " + r.error().message);
    n->log().info("{}", r->summary.termination);
    if (!r->summary.meets_quality) return n->report_error("calibration not published: " + r->summary.termination);
    if (!out.empty()) {
      auto w = calib::save_intrinsics(out, *r);
      if (!w) n->report_error(w.error().message);
    }
    auto p = pub.build_and_publish(s.stamp_ns(), [&](flatbuffers::FlatBufferBuilder& b) {
      return convert::build_calibration(b, r->camera, s.stamp_ns());
    });
    if (!p) n->report_error("calibration topic: " + p.error().message);
  }
};

}  // namespace

int run_node(int argc, char** argv) {
  node::Params params;
  params.declare_string("board", "chessboard:9x6:0.025", "board, as for `calibrator intrinsics --board`");
  params.declare_string("image", "/camera/left/image", "images to calibrate from (foxglove.RawImage, 8-bit)");
  params.declare_string("trigger", "", "a message here (any type) starts a collection; empty: start at once");
  params.declare_string("calibration_topic", "/camera/left/calibration", "where the result is published, latched");
  params.declare_string("out", "", "also write the calibration here (argraph.camera/1)");
  params.declare_string("frame_id", "camera_left", "optical frame of the camera");
  params.declare_int("views", 15, "views with the board to collect", {3, 1000});
  params.declare_int("min_interval_ms", 500, "least time between two collected views", {0, 60000});
  params.declare_double("max_rms_px", 1.0, "quality threshold: a worse calibration is not published", {0.01, 100});
  std::vector<char*> args(argv, argv + argc);
  args.erase(args.begin() + 1);  // "node"
  auto started = node::start_node(static_cast<int>(args.size()), args.data(), "calibrator", std::move(params),
                                  "Collects board views from images on command and publishes the calibration");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  auto c = std::make_shared<Collector>();
  c->n = &n;
  const auto& p = n.params();
  auto board = calib::parse_board(p.get_string("board"));
  if (!board) return n.log().error("{}", board.error().message), 2;
  c->board = *board;
  c->views_wanted = static_cast<int>(p.get_int("views"));
  c->min_interval_ns = p.get_int("min_interval_ms") * 1000000;
  c->out = p.get_string("out");
  c->options.max_rms_px = p.get_double("max_rms_px");
  c->options.min_views = std::min(c->options.min_views, c->views_wanted);
  c->options.frame_id = p.get_string("frame_id");
  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  auto pub = n.advertise<foxglove::CameraCalibration>(p.get_string("calibration_topic"), latched);
  if (!pub) return n.log().error("{}", pub.error().message), 1;
  c->pub = std::move(*pub);
  auto sub = n.subscribe<foxglove::RawImage>(
      p.get_string("image"), [c](const foxglove::RawImage& m, const bus::Sample& s) { c->on_image(m, s); });
  if (!sub) return n.log().error("{}", sub.error().message), 1;
  c->subs.push_back(std::move(*sub));
  if (p.get_string("trigger").empty()) {
    c->start_collecting();
  } else {
    auto t = n.subscribe_raw(p.get_string("trigger"), bus::TypeId{}, [c](const bus::Sample&) { c->start_collecting(); });
    if (!t) return n.log().error("{}", t.error().message), 1;
    c->subs.push_back(std::move(*t));
  }
  return n.spin() ? 0 : 1;
}

}  // namespace argraph::calibrator

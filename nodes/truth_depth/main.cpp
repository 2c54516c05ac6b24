// truth_depth: stands in for stereo_depth with the true depth of a synthetic session, so that
// placement and occlusion can be judged apart from stereo errors (launch/experiments/
// gt_depth.yaml).
//   in:  /truth/depth              foxglove.RawImage 32FC1 (camera_grabber's synthetic:room
//                                  source: metres along the optical axis of the left camera)
//        /camera/left/calibration  foxglove.CameraCalibration (latched)
//   out: /stereo/depth             the same images, byte for byte, with their capture stamps
//        /stereo/calibration       the left calibration, latched (a synthetic rig is
//                                  rectified: the left camera is the depth map's camera)
// Topics are remappable (--remap /truth/depth:=...). Images that are not 32FC1 are reported in
// /argraph/status and skipped.
#include <spdlog/spdlog.h>

#include <argraph/msgs/CameraCalibration_generated.h>
#include <argraph/msgs/RawImage_generated.h>
#include <argraph/node/start.h>

int main(int argc, char** argv) {
  using namespace argraph;
  auto started = node::start_node(argc, argv, "truth_depth", node::Params{},
                                  "Publishes the true depth of a synthetic session as /stereo/depth");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;

  node::Publisher<foxglove::RawImage> depth_pub;  // opened on the first map, sized for it
  auto depth = n.subscribe<foxglove::RawImage>(
      "/truth/depth", [&](const foxglove::RawImage& m, const bus::Sample& s) {
        if (!m.encoding() || m.encoding()->str() != "32FC1")
          return n.report_error("/truth/depth: expected encoding 32FC1, got '" +
                                (m.encoding() ? m.encoding()->str() : std::string()) + "' (skipped)");
        if (!depth_pub.valid()) {
          bus::TopicOptions t;
          t.slot_bytes = s.data().size() + (64 << 10);
          t.slots = 8;
          auto p = n.advertise<foxglove::RawImage>("/stereo/depth", t);
          if (!p) return n.report_error(p.error().message);
          depth_pub = std::move(*p);
        }
        if (auto r = depth_pub.publish_bytes(s.data(), s.stamp_ns()); !r) n.report_error(r.error().message);
      });

  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  auto calibration_pub = n.advertise<foxglove::CameraCalibration>("/stereo/calibration", latched);
  if (!calibration_pub) return n.log().error("{}", calibration_pub.error().message), 1;
  node::SubscribeOptions history;
  history.bus.history = 1;
  auto calibration = n.subscribe<foxglove::CameraCalibration>(
      "/camera/left/calibration",
      [&](const foxglove::CameraCalibration&, const bus::Sample& s) {
        if (auto r = calibration_pub->publish_bytes(s.data(), s.stamp_ns()); !r)
          n.report_error(r.error().message);
      },
      history);
  if (!depth || !calibration) {
    n.log().error("{}", !depth ? depth.error().message : calibration.error().message);
    return 1;
  }
  n.log().info("true depth {} -> {}", *n.resolve("/truth/depth"), *n.resolve("/stereo/depth"));
  return n.spin() ? 0 : 1;
}

#pragma once
// Bridges camera::Source frames to the bus: one RawImage per view, built in the loaned slot
// with the frame's single copy (camera::convert), latched calibrations, and, for sources that
// know the truth (synthetic), true depth on /truth/depth and true poses on /truth/tf.
#include <chrono>
#include <string>
#include <vector>

#include <argraph/camera/source.h>
#include <argraph/msgs/CameraCalibration_generated.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/RawImage_generated.h>
#include <argraph/node/node.h>

namespace argraph::grabber {

class FramePublisher {
 public:
  /// encoding: rgb8 | bgr8 | mono8 | raw (the camera's own); frame_ids per view.
  /// wait_for_subscribers: after creating a topic, wait up to this long for a first
  /// subscriber before publishing on it (so a recorder that discovers topics misses nothing).
  FramePublisher(node::Node& node, std::string encoding, std::vector<std::string> frame_ids,
                 std::chrono::milliseconds wait_for_subscribers = {});
  /// Publishes `model` latched on /camera/<side>/calibration (view 0 left, 1 right).
  bool publish_calibration(int view, scene::CameraModel model);
  /// Publishes every view of one frame; returns false when a publication failed.
  bool publish(std::span<const camera::FrameView> views);

 private:
  bool publish_view(int view, const camera::FrameView& f);
  void await_subscriber(const node::RawPublisher& pub);
  node::Node& node_;
  std::chrono::milliseconds wait_;
  std::string encoding_;
  std::vector<std::string> frame_ids_;
  std::vector<node::Publisher<foxglove::RawImage>> images_;
  std::vector<node::Publisher<foxglove::CameraCalibration>> calibrations_;
  node::Publisher<foxglove::FrameTransforms> truth_tf_;
};

}  // namespace argraph::grabber

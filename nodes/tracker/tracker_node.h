#pragma once
// The tracker node's bridge between the bus and calib::MarkerTracker: images in, marker
// detections on /markers, T_world_camera on /tf (foxglove.FrameTransforms, refined from the
// previous frame's pose, with its quality on /markers) and each moving object (pointer and
// tip), the scene's static marker objects as real objects latched on /scene/objects
// (optional); with features=true, track::HybridTracker takes over from the markers when they
// leave the view (depth maps from depth_topic make the keyframes). Single-threaded (runs on
// the node's executor).

#include <memory>
#include <optional>

#include <argraph/calib/markers.h>
#include <argraph/node/node.h>

namespace argraph::tracker {

/// Declares the node's parameters.
void declare_params(node::Params& params);

/// Subscribes and advertises. Returns the tracker's state: keep it while the node spins and
/// destroy it before the node, so that its publishers and subscriptions close (and the bus
/// segments it was the last user of go). Null (after logging why) on bad parameters or files.
std::shared_ptr<void> start(node::Node& n);

}  // namespace argraph::tracker

// tracker: follows the camera from black-square markers (ArUco markers, grid and ChArUco
// boards at known world poses, from a marker scene file). Per image on `image`: the detected
// markers on /markers (argraph.MarkerDetections, with the pose's RMS and quality), world <-
// camera on /tf (foxglove.FrameTransforms) with world <- each moving object (child frame = its
// name) and a pointer's tip ("<name>_tip"); the scene's static boards as real objects latched on
// /scene/objects when publish_objects is set. With features=true it carries on from natural
// features (libs/track) when the markers leave the view: marker-posed images with a depth map
// (depth_topic) become keyframes, a source switch glides instead of jumping, and /markers
// says which source each pose came from (pose_source) and its quality. external_poses
// replays an external 6-DOF tracker's CSV or MCAP recording on /tf. The algorithms live in
// libs/calib and libs/track.
#include <argraph/node/start.h>

#include "tracker_node.h"

int main(int argc, char** argv) {
  argraph::node::Params params;
  argraph::tracker::declare_params(params);
  auto started =
      argraph::node::start_node(argc, argv, "tracker", std::move(params),
                                "Camera pose from markers: /markers, /tf, /scene/objects");
  if (!started.node) return started.exit_code;
  auto tracker = argraph::tracker::start(*started.node);  // destroyed before the node
  if (!tracker) return 2;
  return started.node->spin() ? 0 : 1;
}

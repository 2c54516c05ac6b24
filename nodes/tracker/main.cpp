// tracker: follows the camera from black-square markers (ArUco markers, grid and ChArUco
// boards at known world poses, from a marker scene file). Per image on `image`: the detected
// markers on /markers (argraph.MarkerDetections, with the pose's RMS and quality), world <-
// camera on /tf (foxglove.FrameTransforms) with world <- each moving object (child frame = its
// name) and a pointer's tip ("<name>_tip"); the scene's static boards as real objects latched on
// /scene/objects when publish_objects is set. The algorithms live in libs/calib.
#include <argraph/node/start.h>

#include "tracker_node.h"

int main(int argc, char** argv) {
  argraph::node::Params params;
  argraph::tracker::declare_params(params);
  auto started = argraph::node::start_node(argc, argv, "tracker", std::move(params),
                                           "Camera pose from markers: /markers, /tf, /scene/objects");
  if (!started.node) return started.exit_code;
  if (!argraph::tracker::start(*started.node)) return 2;
  return started.node->spin() ? 0 : 1;
}

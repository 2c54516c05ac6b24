#pragma once
// `calibrator node ...`: the calibrator as a bus node. After a message on `trigger` (any
// type; empty trigger: at once) it takes the images on `image` in which the board is found,
// at least min_interval_ms apart, until it has `views` of them; then it calibrates, publishes
// the result latched on `calibration_topic` (foxglove.CameraCalibration) and writes `out`
// (when set) -- both only when the calibration meets max_rms_px. Then it waits for the next
// trigger.

namespace argraph::calibrator {

/// argv[0] is the program, argv[1] == "node"; the rest is the node command line.
int run_node(int argc, char** argv);

}  // namespace argraph::calibrator

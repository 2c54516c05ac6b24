// stereo_depth: dense depth (and its mesh) from a stereo pair.
//   offline: stereo_depth --left L --right R (--calibration F | --middlebury-calib C)
//            --disparity-out D.pfm [--depth-out Z.pfm] [--mesh-out M.ply] [--json]
//   bus:     stereo_depth [--param ...] [--remap ...]   (see bus_mode.h for the topics)
#include "bus_mode.h"
#include "offline.h"

int main(int argc, char** argv) {
  using namespace argraph::stereo_depth;
  if (wants_offline(argc, argv)) return run_offline(argc, argv);
  return run_bus(argc, argv);
}

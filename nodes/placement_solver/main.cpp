// placement_solver: automatic placement of virtual objects (paper section 5).
//   offline: placement_solver --depth Z.pfm (--calibration FILE | --camera fx,fy,cx,cy,w,h)
//            (--box SX,SY,SZ | --model FILE) --pose x,y,z,qx,qy,qz,qw [--gravity screen|x,y,z]
//            [--mode paper|fast] [--points bbox|hull|all] --json   (see offline.h)
//   bus:     placement_solver [--param ...] [--remap ...]          (see bus_mode.h)
#include <string_view>

#include "bus_mode.h"
#include "offline.h"

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string_view(argv[i]) == "--depth") return argraph::placement_solver::run_offline(argc, argv);
  }
  return argraph::placement_solver::run_bus(argc, argv);
}

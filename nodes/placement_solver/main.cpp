// placement_solver: automatic placement of virtual objects (paper section 5).
//   offline: placement_solver --depth Z.pfm (--calibration FILE | --camera fx,fy,cx,cy,w,h)
//            (--box SX,SY,SZ | --model FILE) --pose x,y,z,qx,qy,qz,qw [--gravity screen|x,y,z]
//            [--mode paper|fast] [--points bbox|hull|all] --json
//   (see offline.h for every option and the exit codes)
#include "offline.h"

int main(int argc, char** argv) { return argraph::placement_solver::run_offline(argc, argv); }

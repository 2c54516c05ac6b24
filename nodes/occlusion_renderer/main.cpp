// occlusion_renderer: virtual objects over camera images, hidden by real surfaces.
//   offline: occlusion_renderer --image I.png (--depth Z.pfm | --disparity D.pfm
//            [--middlebury-calib calib.txt]) --calibration FILE --object MODEL:POSE ...
//            [--phantom MODEL:POSE ...] [--mesh M.obj] --mode none|model|zbuffer|mesh|mixed
//            --out composite.png [--key-out key.png] [--mask-out mask.png]   (offline.h)
//   bus:     occlusion_renderer [--param ...] [--remap ...]   (topics in bus_mode.h)
#include <cstdio>

#include "bus_mode.h"
#include "offline.h"

int main(int argc, char** argv) {
  using namespace argraph::occlusion_node;
  if (wants_offline(argc, argv)) return run_offline_cli(argc, argv);
#ifdef ARGRAPH_OCCLUSION_BUS_MODE
  return run_bus(argc, argv);
#else
  std::fprintf(stderr, "occlusion_renderer: built without libs/node: only the offline mode "
                       "(--image ...) is available\n");
  return 2;
#endif
}

// Bus mode stand-in for builds without libs/node (offline mode only).
#include <cstdio>

#include "bus_mode.h"

namespace argraph::stereo_depth {

int run_bus(int, char**) {
  std::fprintf(stderr,
               "stereo_depth: built without libs/node: only the offline mode is available "
               "(stereo_depth --left L --right R ... --disparity-out D.pfm)\n");
  return 2;
}

}  // namespace argraph::stereo_depth

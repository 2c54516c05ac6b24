// Census / SGM kernels: portable C++ (the driver's plain loops, whatever the target flags).
#include "census_sgm_kernels.h"

#define ARGRAPH_CENSUS_LEVEL 0
#include "census_sgm_driver.inc"

namespace argraph::stereo::census_detail {

KernelTable scalar_kernels() { return make_table(); }

}  // namespace argraph::stereo::census_detail

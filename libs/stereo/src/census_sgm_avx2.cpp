// Census / SGM kernels: AVX2 + POPCNT (compiled with -mavx2 -mpopcnt on x86-64).
#include "census_sgm_kernels.h"

#if defined(__AVX2__) && defined(__POPCNT__)
#define ARGRAPH_CENSUS_LEVEL 1
#include "census_sgm_driver.inc"
#endif

namespace argraph::stereo::census_detail {

KernelTable avx2_kernels() {
#if defined(__AVX2__) && defined(__POPCNT__)
  return make_table();
#else
  return {};
#endif
}

}  // namespace argraph::stereo::census_detail

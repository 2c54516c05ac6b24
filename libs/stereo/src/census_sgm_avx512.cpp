// Census / SGM kernels: AVX-512F/BW/VL/VPOPCNTDQ + POPCNT (compiled with -mavx512f -mavx512bw
// -mavx512vl -mavx512vpopcntdq -mpopcnt on x86-64).
#include "census_sgm_kernels.h"

#if defined(__AVX512BW__) && defined(__AVX512VL__) && defined(__AVX512VPOPCNTDQ__) && \
    defined(__POPCNT__)
#define ARGRAPH_CENSUS_LEVEL 2
#include "census_sgm_driver.inc"
#endif

namespace argraph::stereo::census_detail {

KernelTable avx512_kernels() {
#if defined(__AVX512BW__) && defined(__AVX512VL__) && defined(__AVX512VPOPCNTDQ__) && \
    defined(__POPCNT__)
  return make_table();
#else
  return {};
#endif
}

}  // namespace argraph::stereo::census_detail

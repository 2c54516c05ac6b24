#pragma once
// Private: the census / SGM kernels, one table per instruction set. Each table is compiled in
// its own translation unit with that unit's target flags (census_sgm_scalar.cpp,
// census_sgm_avx2.cpp, census_sgm_avx512.cpp) from the same source (census_sgm_driver.inc),
// so that the levels differ only in the instructions the compiler and the intrinsics use.
#include <cstddef>
#include <cstdint>

namespace argraph::stereo::census_detail {

struct Geometry {
  int width = 0, height = 0;      // image, pixels
  int num_disp = 0;               // D: disparities searched (multiple of 16)
  int min_disp = 0;               // disparity of index 0
  int win_w = 0, win_h = 0;       // census window (odd)
  int p1 = 0, p2 = 0;             // SGM penalties
  int paths = 8;                  // 4 or 8
  int uniqueness = 0;             // percent
  int lr_max_diff = 1;            // < 0: no left-right check
  std::uint8_t invalid_cost = 0;  // cost of a disparity whose right pixel is off the image
};

// Elements of uint16_t work space aggregate() needs.
inline std::size_t aggregate_work_elems(const Geometry& g) {
  const std::size_t st = std::size_t(g.num_disp) + 16;
  return 6 * std::size_t(g.width) * st + 2 * st + 6 * std::size_t(g.width);
}
inline std::size_t wta_work_elems(const Geometry& g) { return 2 * std::size_t(g.width); }

struct KernelTable {
  // Census words of rows [y0, y1). `padded`: the grey image with replicated borders, win_h/2
  // rows above and below, win_w/2 columns left and win_w/2 + 32 right; `stride` its row
  // step in bytes. out: width words per row, row y at out + y * width.
  void (*census_rows)(const std::uint8_t* padded, std::ptrdiff_t stride, const Geometry& g, int y0,
                      int y1, std::uint64_t* out) = nullptr;
  // Hamming costs of rows [y0, y1): costs[(y * width + x) * D + k] for disparity min + k.
  void (*cost_rows)(const std::uint64_t* census_l, const std::uint64_t* census_r, const Geometry& g,
                    int y0, int y1, std::uint8_t* costs) = nullptr;
  // One pass over the whole image: forward = top-down (with left-to-right, and the two top
  // diagonals when 8 paths), else bottom-up (right-to-left, bottom diagonals). Row by row,
  // through row_state[y] (0 untouched, 1 being summed, 2 summed; zeroed before the first
  // pass): the first pass to reach a row writes its path sums into sums (same layout as
  // costs); the second waits until that row is summed, adds its own, and takes the row's
  // winner-take-all, uniqueness, sub-pixel and left-right check, written as disparity * 16
  // (invalid: (min - 1) * 16) to disp16 rows of disp_stride elements. The two passes may run
  // one after the other or at once on two threads (same result: the sums do not saturate).
  // work: aggregate_work_elems() per pass; wta_work: wta_work_elems() per pass.
  void (*aggregate)(const std::uint8_t* costs, const Geometry& g, bool forward, std::uint16_t* sums,
                    std::uint16_t* work, std::int16_t* disp16, std::ptrdiff_t disp_stride,
                    std::uint16_t* wta_work, int* row_state) = nullptr;
};

// The tables; a level whose unit was compiled without its instructions (not x86-64) has
// null entries.
KernelTable scalar_kernels();
KernelTable avx2_kernels();
KernelTable avx512_kernels();

}  // namespace argraph::stereo::census_detail

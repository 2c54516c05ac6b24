#pragma once
// The glibc allocator settings stereo_depth runs with (bench_pipeline_alloc measures them).
//
// A frame allocates and frees many image-sized buffers (OpenCV's SGBM and smoother, the
// disparity and depth maps). With glibc's defaults, freed heap tops above the trim threshold
// go back to the OS and large blocks are served by mmap and unmapped on free, so every frame
// faulted the same memory in again (~10 % of the node's CPU in page faults at 640x480).
// These keep it: blocks up to 32 MiB (glibc's largest mmap threshold) come from the heap,
// and the heap keeps up to 256 MiB of free top; the node's working set is a few tens of MB.
#include <malloc.h>

namespace argraph::stereo_depth {

/// Sets the thresholds for this process (call before the first large allocation). Returns
/// false when glibc refused a value.
inline bool keep_freed_memory() {
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1;
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, 256 << 20) == 1;
  return mmap_ok && trim_ok;
}

}  // namespace argraph::stereo_depth

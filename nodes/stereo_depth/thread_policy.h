#pragma once
// The threads stereo_depth runs with (bench_pipeline_alloc --ab threads measures them).
//
// The census matcher has its own two threads (plain threads: its forward and backward
// passes). Everything else in a pair's work (remap, colour conversion, the smoother, the
// median and speckle filters) is a short OpenCV call; on OpenCV's pool each one wakes the
// pool's workers, which then spin before they sleep. OpenCV on one thread (parameter
// opencv_threads 1) saved ~4 ms of CPU per 640x480 pair in process for ~5 ms more latency,
// but no CPU visible in the loaded pipeline, where the latency cost slack
// (bench/pipeline/README.md): the default (0) leaves OpenCV's pool as it was.
#include <opencv2/core/utility.hpp>

#include <argraph/stereo/census_sgm.h>

namespace argraph::stereo_depth {

/// The census matcher's thread count for the `census_threads` parameter (0 resolved as
/// CensusSgmOptions::resolved_threads() does), taken before apply_opencv_threads() changes
/// what cv::getNumThreads() says.
inline int resolve_census_threads(int census_threads) {
  stereo::CensusSgmOptions o;
  o.threads = census_threads;
  return o.resolved_threads();
}

/// Sets OpenCV's thread count for this process (0 leaves OpenCV's default). Call once, at
/// start, after resolve_census_threads().
inline void apply_opencv_threads(int opencv_threads) {
  if (opencv_threads > 0) cv::setNumThreads(opencv_threads);
}

}  // namespace argraph::stereo_depth

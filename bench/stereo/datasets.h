#pragma once
// Stereo datasets with ground truth for bench_stereo (read in place, never copied).
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/stereo/disparity.h>

namespace argraph::bench {

struct StereoDataset {
  std::string name;
  cv::Mat left, right;  // CV_8UC3, rectified
  cv::Mat gt_px;        // CV_32FC1 disparity, pixels; NaN = unknown
  cv::Mat eval_mask;    // CV_8UC1, nonzero = scored (non-occluded and known)
  cv::Mat disc_mask;    // CV_8UC1, nonzero = near a depth discontinuity (Middlebury disc.png)
  int num_disparities = 64;
  double focal_px = 1000, baseline_m = 0.1, doffs_px = 0;  // for depth / mesh figures
  double cx_px = -1, cy_px = -1;  // principal point where known (< 0: image centre)
};

/// Every dataset that is present: Aloe (opencv-doc, full size and a 640x480 crop of the half
/// size), Motorcycle (skimage), and with $ARGRAPH_DATA_DIR tsukuba, cones, teddy. Missing
/// ones are reported on stderr and skipped.
std::vector<StereoDataset> load_datasets();

/// Reads the first array of a .npz (float32 or float64, C order) as CV_32FC1.
cv::Mat read_npz_first_array(const std::string& path);

/// Applies one `key=value` override of MatcherOptions (bench_stereo's and bench_selfcal's
/// --set: census_w, census_h, census_p1, census_p2, census_paths, census_threads, simd, block,
/// p1, p2, uniq, lr, speckle, ...); false for an unknown key or a bad simd name.
bool apply_matcher_setting(stereo::MatcherOptions* o, const std::string& kv);

}  // namespace argraph::bench

#pragma once
// A rectified dataset pair with its right camera turned by a known rotation, and the bad-2.0
// scores of the self-calibration benchmark (bench_selfcal) and its tests (issue #10): the
// calibrated pipeline on the pair as it is against pipelines on the perturbed pair,
// rectified by some estimate of the rig, all scored against the dataset's ground truth in
// its original left image.
//
// Frames: the dataset's images are rectified (x_left - x_right = disparity, rows aligned);
// the perturbed right image shows what the right camera sees after X_right' = R_p X_right
// (warped by H_pert = K_r R_p K_r^-1, Lanczos), and everything is cropped to where that
// warp is defined. Pixels: (0, 0) is the centre of the top-left pixel.
#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/scene/camera_model.h>
#include <argraph/stereo/pipeline.h>

#include "datasets.h"

namespace argraph::bench {

struct PerturbedPair {
  StereoDataset ds;  // the dataset cropped by crop_px on every side (right unperturbed)
  cv::Mat right_p;   // the perturbed right image, same crop
  int crop_px = 0;   // the crop: the smallest margin without undefined warped pixels
  double f_px = 0;   // focal length of both cameras
  double cx_px = 0;  // left principal point in the crop (the right one: cx_px + doffs_px)
  double cy_px = 0;
  double baseline_m = 0;
  double doffs_px = 0;            // the dataset's disparity offset (right cx - left cx)
  cv::Matx33d R_p;                // the perturbation of the right camera
  cv::Matx33d H_pert;             // original right pixel -> perturbed right pixel (homogeneous)
  scene::StereoModel intrinsics;  // both cameras' K at the crop (R = I, t = 0: unknown)
  scene::StereoModel truth;       // the perturbed rig: R_right_left = R_p, t = R_p (-B, 0, 0)
  // Scored pixels (ds.eval_mask) whose ground-truth partner the perturbed right camera does
  // not see (it falls outside right_p): the turned camera looks past them, so no
  // rectification can match them, as the dataset's mask leaves out pixels the unperturbed
  // right camera does not see. Counted, and left out of the `_seen` scores.
  long unseen_px = 0;
  cv::Mat seen_mask;  // CV_8UC1: ds.eval_mask without those pixels
};

/// `n` rotations of `magnitude_rad` about axes drawn from a fixed seed (the same on every
/// call): bench_selfcal --sweep and its test.
std::vector<cv::Vec3d> sweep_rotations(int n, double magnitude_rad);

/// Warps full.right by the rotation `rvec` (Rodrigues, rad) of the right camera and crops
/// both images and the ground truth. False with *error when the warp leaves no valid frame.
bool make_perturbed_pair(const StereoDataset& full, const cv::Vec3d& rvec, PerturbedPair* out,
                         std::string* error);

/// The homography from a rectified camera's pixels to its raw image, x_raw ~ K R^T P3^-1
/// x_rect (camera K, rectifying rotation R, P3 = the rectified projection's 3x3 part).
/// Distortion-free cameras only.
cv::Matx33d rect_to_raw(const scene::CameraModel& rectified);

/// bad-2.0 %, over the dataset's eval mask, of a DISPARITY map of a rectified pair scored as
/// correspondences: each rectified-left pixel (u, v) and its partner (u - d, v) are mapped
/// to the original images (H_left: rectified left -> original left, H_right: rectified right
/// -> original unperturbed right), and x_left - x_right there is compared with the ground
/// truth at the left point. It scores the matching alone, whatever yaw (a disparity offset
/// of f * yaw) the rectification carries. Each ground-truth pixel is scored once; unknown
/// disparities and pixels the rectified image does not cover count as bad.
double bad2_disparity_pct(const cv::Mat& disparity_px, const cv::Matx33d& H_left,
                          const cv::Matx33d& H_right, const StereoDataset& ds);

/// bad-2.0 % of a DEPTH map in a rectified left camera (rotation R_rect_orig from the
/// original left camera, focal f_rect, centre c_rect) against the ground truth through the
/// calibrated baseline, d = f B / (Z ray_z) - doffs: the metric depth, where the
/// estimate's yaw error counts too. Same rules as bad2_disparity_pct.
double bad2_depth_pct(const cv::Mat& depth_m, const cv::Matx33d& R_rect_orig, double f_rect,
                      cv::Point2d c_rect, const PerturbedPair& p);

/// The scores of one pipeline run (-1: the run failed, *error says why).
struct Bad2Scores {
  double disparity_pct = -1;       // bad2_disparity_pct: the figure of issue #10's 10 % goal
  double depth_pct = -1;           // bad2_depth_pct
  double disparity_seen_pct = -1;  // bad2_disparity_pct over seen_mask only
};

/// The calibrated pipeline on the unperturbed pair (already rectified, its geometry known).
Bad2Scores score_calibrated(const PerturbedPair& p, const stereo::PipelineOptions& options,
                            std::string* error);

/// The pipeline on (left, perturbed right) rectified by `cams` (e.g.
/// left_reference_rectification of an estimate of the perturbed rig).
Bad2Scores score_rectified(const PerturbedPair& p, const std::array<scene::CameraModel, 2>& cams,
                           const stereo::PipelineOptions& options, std::string* error);

}  // namespace argraph::bench

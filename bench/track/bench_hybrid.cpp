// bench_hybrid: the tracker's marker-to-features hand-over (track::HybridTracker with
// calib::MarkerTracker poses) at 640x480 on one core, on the ground-truth sequence of
// tests/unit/track/hybrid_sequence.h (four markers leave the view on frame ~27, features
// carry on for 134 frames), for each FLANN index. JSON lines on stdout.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>

#include <argraph/calib/markers.h>
#include <argraph/track/hybrid_tracker.h>

#include "../../tests/unit/track/hybrid_sequence.h"

namespace {

using namespace argraph;
using Clock = std::chrono::steady_clock;

double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

}  // namespace

int main() {
  cv::setNumThreads(1);
  namespace seq = track::testing;
  const cv::Mat key = seq::texture();
  if (key.empty()) {
    std::fprintf(stderr, "bench_hybrid: python3-skimage data not installed\n");
    return 0;
  }
  std::vector<cv::Mat> images, depths;
  for (int i = 0; i <= seq::kFrames; ++i) {
    images.push_back(seq::view(key, i));
    depths.push_back(seq::depth(i));
  }
  for (const auto index : {track::FeatureIndex::kHierarchical, track::FeatureIndex::kLsh}) {
    auto markers = calib::MarkerTracker::create(seq::marker_scene(), seq::camera());
    track::HybridOptions o;
    o.features.index = index;
    auto hybrid = track::HybridTracker::create(seq::camera(), o);
    if (!markers || !hybrid) return 1;
    double ms_markers = 0, ms_features = 0, ms_search = 0, worst_pct = 0, travelled = 0;
    int marker_frames = 0, feature_frames = 0, lost = 0;
    for (int i = 0; i <= seq::kFrames; ++i) {
      if (i > 0)
        travelled +=
            (seq::T_world_camera(i).translation() - seq::T_world_camera(i - 1).translation())
                .norm();
      const auto t0 = Clock::now();
      auto e = markers->estimate(images[i]);
      const double ms_detect = ms_between(t0, Clock::now());
      std::optional<track::MarkerPose> mp;
      if (e)
        mp = track::MarkerPose{e->T_camera_world.inverse(), e->quality, e->rms_px, e->num_points};
      auto r = hybrid->update(images[i], mp, mp ? depths[i] : cv::Mat());
      const double ms = ms_between(t0, Clock::now());
      if (!r) {
        ++lost;
        continue;
      }
      if (r->source == track::PoseSource::kMarker) {
        ms_markers += ms, ++marker_frames;
      } else {
        ms_features += ms, ++feature_frames;
        ms_search += ms_detect;
        const double err =
            (r->T_world_camera.translation() - seq::T_world_camera(i).translation()).norm();
        worst_pct = std::max(worst_pct, 100 * err / travelled);
      }
    }
    const double ms = (ms_markers + ms_features) / std::max(1, marker_frames + feature_frames);
    std::printf(
        "{\"bench\":\"hybrid_tracking\",\"impl\":\"argraph_hybrid_%s\",\"image\":\"640x480\","
        "\"threads\":1,"
        "\"frames\":%d,\"marker_frames\":%d,\"feature_frames\":%d,\"lost\":%d,\"fps\":%.1f,"
        "\"ms_per_marker_frame\":%.2f,\"ms_per_feature_frame\":%.2f,\"ms_marker_search_per_feature_"
        "frame\":%.2f,\"worst_pos_pct_of_travelled\":"
        "%.3f}\n",
        index == track::FeatureIndex::kLsh ? "lsh" : "hierarchical", seq::kFrames + 1,
        marker_frames, feature_frames, lost, 1000.0 / ms, ms_markers / std::max(1, marker_frames),
        ms_features / std::max(1, feature_frames), ms_search / std::max(1, feature_frames),
        worst_pct);
    std::fflush(stdout);
  }
  return 0;
}

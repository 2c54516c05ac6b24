#pragma once
// A ground-truth sequence for marker-to-features hand-over tests (in process and through the
// tracker node): a textured plane (Middlebury Motorcycle from python3-skimage) 2 m in front
// of the first camera, with four ArUco markers (DICT_6X6_250, ids 0..3) printed on its left
// edge; the camera slides so that the markers leave the image, then wanders. Images are the
// plane-induced homography of frame 0's image; depth maps are exact.
#include <cmath>
#include <string>

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/calib/markers.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::track::testing {

constexpr const char* kImage = "/usr/lib/python3/dist-packages/skimage/data/motorcycle_left.png";
constexpr double kPlaneDepthM = 2.0, kF = 500, kCx = 320, kCy = 240;
constexpr int kMarkerPx = 84, kMarkerU0 = 20, kQuietPx = 16;
constexpr int kFramesWithMarkers = 40,
              kFrames = 160;  // the first: the slides (markers seen in part)

inline scene::CameraModel camera() {
  return scene::CameraModel::pinhole(640, 480, kF, kF, kCx, kCy);
}

// Frame 0 is the world. Slide 0.2 m left (the markers move into the image), then 0.8 m right
// (they leave it at x ~ 0.08 m, on frame ~27), then wander with x >= 0.55 m, where the
// markers (within 120 px of the texture's left edge) stay out of view.
inline scene::Pose T_world_camera(int i) {
  scene::Pose T = scene::Pose::Identity();
  if (i <= kFramesWithMarkers) {
    const double x = i <= 20 ? -0.01 * i : -0.2 + 0.04 * (i - 20);
    T.translation() = Eigen::Vector3d(x, 0.001 * i, 0.0);
    return T;
  }
  const double a = (i - kFramesWithMarkers) / 20.0;
  T.linear() = (Eigen::AngleAxisd(0.01 * std::sin(a), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(0.008 * std::sin(0.7 * a), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.6 + 0.05 * std::sin(a), 0.04 + 0.05 * std::sin(0.6 * a),
                                    0.08 * std::sin(0.5 * a));
  return T;
}

inline cv::Mat texture() {
  cv::Mat img = cv::imread(kImage, cv::IMREAD_GRAYSCALE);
  if (img.empty()) return img;
  cv::Mat out;
  cv::resize(img, out, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
  for (int k = 0; k < 4; ++k) {
    const int v0 = 20 + 115 * k;
    out(cv::Rect(kMarkerU0 - kQuietPx, v0 - kQuietPx, kMarkerPx + 2 * kQuietPx,
                 kMarkerPx + 2 * kQuietPx))
        .setTo(255);
    cv::Mat m;
    cv::aruco::drawMarker(dict, k, kMarkerPx, m, 1);
    m.copyTo(out(cv::Rect(kMarkerU0, v0, kMarkerPx, kMarkerPx)));
  }
  return out;
}

// The markers as a scene: marker k's corners are the pixel edges of its square in frame 0,
// on the plane; marker frame x right, y up, z towards the camera (a half turn about x).
inline calib::MarkerScene marker_scene() {
  calib::MarkerScene s;
  for (int k = 0; k < 4; ++k) {
    const double v0 = 20 + 115 * k, size_m = kMarkerPx / kF * kPlaneDepthM;
    calib::MarkerObject o;
    o.name = "m";
    o.name += std::to_string(k);  // (not "m" + ...: GCC 12 -Wrestrict false positive)
    o.id = k;
    o.size_m = size_m;
    o.T_world_object = scene::Pose::Identity();
    o.T_world_object.linear() =
        Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    o.T_world_object.translation() =
        Eigen::Vector3d((kMarkerU0 - 0.5 + kMarkerPx / 2.0 - kCx) / kF * kPlaneDepthM,
                        (v0 - 0.5 + kMarkerPx / 2.0 - kCy) / kF * kPlaneDepthM, kPlaneDepthM);
    s.objects.push_back(o);
  }
  return s;
}

// Frame i: the plane-induced homography of frame 0's image.
inline cv::Mat view(const cv::Mat& key, int i) {
  const scene::Pose T_i_key = T_world_camera(i).inverse();
  const Eigen::Matrix3d K{{kF, 0, kCx}, {0, kF, kCy}, {0, 0, 1}};
  const Eigen::Matrix3d H =
      K *
      (T_i_key.linear() +
       T_i_key.translation() * Eigen::Vector3d(0, 0, 1).transpose() / kPlaneDepthM) *
      K.inverse();
  cv::Matx33d Hc;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Hc(r, c) = H(r, c);
  cv::Mat out;
  cv::warpPerspective(key, out, cv::Mat(Hc), key.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return out;
}

// Depth of frame i along its optical axis: the plane z = 2 m of the world.
inline cv::Mat depth(int i) {
  const scene::Pose T = T_world_camera(i);
  cv::Mat d(480, 640, CV_32FC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const Eigen::Vector3d ray = T.linear() * Eigen::Vector3d((u - kCx) / kF, (v - kCy) / kF, 1.0);
      d.at<float>(v, u) = float((kPlaneDepthM - T.translation().z()) / ray.z());
    }
  return d;
}

}  // namespace argraph::track::testing

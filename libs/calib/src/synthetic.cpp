#include <argraph/calib/synthetic.h>

#include <algorithm>
#include <cmath>
#include <random>

#include <argraph/calib/registration.h>

#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>

#include "cv_util.h"

namespace argraph::calib {

namespace {

struct Quad {
  int id;
  std::array<cv::Point2d, 4> corners;  // object plane (x, y), metres
};

// Warps src into the region of dst covered by the quad dst_corners (homography from the
// src pixel-edge corners), touching only that region.
void warp_into(const cv::Mat& src, const std::array<cv::Point2d, 4>& src_corners,
               const std::array<cv::Point2d, 4>& dst_corners, cv::Mat& dst, int interp) {
  std::vector<cv::Point2f> s(4), d(4);
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (int k = 0; k < 4; ++k) {
    s[k] = src_corners[k];
    d[k] = dst_corners[k];
    x0 = std::min(x0, dst_corners[k].x), y0 = std::min(y0, dst_corners[k].y);
    x1 = std::max(x1, dst_corners[k].x), y1 = std::max(y1, dst_corners[k].y);
  }
  cv::Rect roi(static_cast<int>(std::floor(x0)) - 2, static_cast<int>(std::floor(y0)) - 2,
               static_cast<int>(std::ceil(x1 - x0)) + 5, static_cast<int>(std::ceil(y1 - y0)) + 5);
  roi &= cv::Rect(0, 0, dst.cols, dst.rows);
  if (roi.empty()) return;
  cv::Mat H = cv::getPerspectiveTransform(s, d);
  cv::Mat shift = (cv::Mat_<double>(3, 3) << 1, 0, -roi.x, 0, 1, -roi.y, 0, 0, 1);
  cv::Mat out = dst(roi);
  cv::warpPerspective(src, out, shift * H, roi.size(), interp, cv::BORDER_TRANSPARENT);
}

}  // namespace

CalibResult<cv::Mat> render_marker_scene(const MarkerScene& scene, const scene::CameraModel& camera,
                                         const scene::Pose& T_camera_world, const SyntheticViewOptions& opt) {
  std::string why;
  if (!scene.IsValid(&why)) return fail(Error::kInvalidInput, "synthetic view: scene: " + why);
  if (!camera.IsValid(&why)) return fail(Error::kInvalidInput, "synthetic view: camera: " + why);
  if (opt.supersample < 1 || !(opt.texture_px_per_m > 0))
    return fail(Error::kInvalidInput, "synthetic view: supersample >= 1 and texture_px_per_m > 0 required");
  int dict_id = 0;
  detail::dictionary_by_name(scene.dictionary, &dict_id);
  const int f = opt.supersample;
  try {
    auto dict = cv::aruco::getPredefinedDictionary(dict_id);
    cv::Mat view_ss(camera.height_px * f, camera.width_px * f, CV_8U, cv::Scalar(opt.background));
    for (const auto& o : scene.objects) {
      // Markers and black squares in the object plane; the white area they sit on.
      std::vector<Quad> quads;
      std::vector<std::array<cv::Point2d, 4>> black;
      double xmin, xmax, ymin, ymax;
      auto add_board = [&](const cv::aruco::Board& b) {
        for (size_t m = 0; m < b.ids.size(); ++m) {
          Quad q{b.ids[m], {}};
          for (int k = 0; k < 4; ++k) q.corners[k] = {b.objPoints[m][k].x, b.objPoints[m][k].y};
          quads.push_back(q);
        }
      };
      if (o.kind == MarkerObjectKind::kMarker) {
        const double h = 0.5 * o.size_m;
        quads.push_back({o.id, {cv::Point2d(-h, h), cv::Point2d(h, h), cv::Point2d(h, -h), cv::Point2d(-h, -h)}});
        xmin = ymin = -1.5 * h;
        xmax = ymax = 1.5 * h;
      } else if (o.kind == MarkerObjectKind::kChessboard) {
        // (cols + 1) x (rows + 1) squares around the inner corners; square (i, j) spans
        // [i s, (i + 1) s] x [j s, (j + 1) s] and is black when i + j is even (markers.h).
        const double L = o.square_m;
        for (int j = -1; j < o.rows; ++j)
          for (int i = -1; i < o.cols; ++i)
            if ((i + j + 2) % 2 == 0)
              black.push_back({cv::Point2d(i * L, j * L), cv::Point2d((i + 1) * L, j * L),
                               cv::Point2d((i + 1) * L, (j + 1) * L),
                               cv::Point2d(i * L, (j + 1) * L)});
        xmin = ymin = -1.75 * L;
        xmax = (o.cols + 0.75) * L;
        ymax = (o.rows + 0.75) * L;
      } else if (o.kind == MarkerObjectKind::kGridBoard) {
        auto b = cv::aruco::GridBoard::create(o.markers_x, o.markers_y, static_cast<float>(o.marker_m),
                                              static_cast<float>(o.separation_m), dict, o.first_id);
        add_board(*b);
        xmin = ymin = 1e18;
        xmax = ymax = -1e18;
        for (const auto& q : quads)
          for (const auto& c : q.corners)
            xmin = std::min(xmin, c.x), xmax = std::max(xmax, c.x), ymin = std::min(ymin, c.y), ymax = std::max(ymax, c.y);
        const double margin = std::max(o.separation_m, 0.25 * o.marker_m);
        xmin -= margin, ymin -= margin, xmax += margin, ymax += margin;
      } else {
        auto b = cv::aruco::CharucoBoard::create(o.squares_x, o.squares_y, static_cast<float>(o.square_m),
                                                 static_cast<float>(o.marker_m), dict);
        add_board(*b);
        const double L = o.square_m;
        for (int j = 0; j < o.squares_y; ++j)
          for (int i = 0; i < o.squares_x; ++i) {
            const double x0 = i * L, y0 = j * L;
            bool has_marker = false;
            for (const auto& q : quads) {
              const double cx = 0.25 * (q.corners[0].x + q.corners[1].x + q.corners[2].x + q.corners[3].x);
              const double cy = 0.25 * (q.corners[0].y + q.corners[1].y + q.corners[2].y + q.corners[3].y);
              if (cx > x0 && cx < x0 + L && cy > y0 && cy < y0 + L) has_marker = true;
            }
            if (!has_marker)
              black.push_back({cv::Point2d(x0, y0), cv::Point2d(x0 + L, y0), cv::Point2d(x0 + L, y0 + L),
                               cv::Point2d(x0, y0 + L)});
          }
        xmin = ymin = -0.5 * L;
        xmax = o.squares_x * L + 0.5 * L;
        ymax = o.squares_y * L + 0.5 * L;
      }
      // Texture: canvas pixel centre (u, v) <-> object (xmin + (u + .5)/ppm, ymax - (v + .5)/ppm).
      const double ppm = opt.texture_px_per_m;
      const cv::Size canvas_size(static_cast<int>(std::ceil((xmax - xmin) * ppm)),
                                 static_cast<int>(std::ceil((ymax - ymin) * ppm)));
      cv::Mat canvas(canvas_size, CV_8U, cv::Scalar(opt.white));
      auto to_canvas = [&](const cv::Point2d& p) {
        return cv::Point2d((p.x - xmin) * ppm - 0.5, (ymax - p.y) * ppm - 0.5);
      };
      cv::Mat black_patch(8, 8, CV_8U, cv::Scalar(opt.black));
      const std::array<cv::Point2d, 4> patch_edges = {cv::Point2d(-0.5, -0.5), cv::Point2d(7.5, -0.5),
                                                      cv::Point2d(7.5, 7.5), cv::Point2d(-0.5, 7.5)};
      for (const auto& sq : black) {
        std::array<cv::Point2d, 4> d;
        for (int k = 0; k < 4; ++k) d[k] = to_canvas(sq[k]);
        warp_into(black_patch, patch_edges, d, canvas, cv::INTER_NEAREST);
      }
      const int bits = dict->markerSize + 2;
      for (const auto& q : quads) {
        cv::Mat marker;
        cv::aruco::drawMarker(dict, q.id, bits * 16, marker, 1);
        marker.setTo(opt.black, marker < 128);
        marker.setTo(opt.white, marker >= 128);
        const double s = marker.cols;
        const std::array<cv::Point2d, 4> edges = {cv::Point2d(-0.5, -0.5), cv::Point2d(s - 0.5, -0.5),
                                                  cv::Point2d(s - 0.5, s - 0.5), cv::Point2d(-0.5, s - 0.5)};
        std::array<cv::Point2d, 4> d;
        for (int k = 0; k < 4; ++k) d[k] = to_canvas(q.corners[k]);
        warp_into(marker, edges, d, canvas, cv::INTER_NEAREST);
      }
      // Canvas -> supersampled view.
      const scene::Pose T = T_camera_world * o.T_world_object;
      std::array<cv::Point2d, 4> canvas_edges = {
          cv::Point2d(-0.5, -0.5), cv::Point2d(canvas.cols - 0.5, -0.5),
          cv::Point2d(canvas.cols - 0.5, canvas.rows - 0.5), cv::Point2d(-0.5, canvas.rows - 0.5)};
      const double xend = xmin + canvas.cols / ppm, yend = ymax - canvas.rows / ppm;
      const std::array<cv::Point2d, 4> plane = {cv::Point2d(xmin, ymax), cv::Point2d(xend, ymax),
                                                cv::Point2d(xend, yend), cv::Point2d(xmin, yend)};
      std::array<cv::Point2d, 4> img;
      bool visible = true;
      for (int k = 0; k < 4; ++k) {
        const Eigen::Vector3d p = T * Eigen::Vector3d(plane[k].x, plane[k].y, 0);
        if (p.z() <= 1e-6) visible = false;
        const double u = camera.fx() * p.x() / p.z() + camera.K[1] * p.y() / p.z() + camera.cx();
        const double v = camera.fy() * p.y() / p.z() + camera.cy();
        img[k] = {f * u + 0.5 * (f - 1), f * v + 0.5 * (f - 1)};
      }
      if (!visible) continue;
      warp_into(canvas, canvas_edges, img, view_ss, cv::INTER_LINEAR);
    }
    cv::Mat view;
    if (f > 1)
      cv::resize(view_ss, view, cv::Size(camera.width_px, camera.height_px), 0, 0, cv::INTER_AREA);
    else
      view = view_ss;
    if (opt.noise_sigma > 0) {
      cv::RNG rng(opt.seed);
      cv::Mat noise(view.size(), CV_32F), v32;
      rng.fill(noise, cv::RNG::NORMAL, 0.0, opt.noise_sigma);
      view.convertTo(v32, CV_32F);
      v32 += noise;
      v32.convertTo(view, CV_8U);
    }
    return view;
  } catch (const cv::Exception& e) {
    return fail(Error::kSolverFailed, std::string("synthetic view: OpenCV: ") + e.what());
  }
}

SyntheticLandmarks make_synthetic_landmarks(int count, const scene::Pose& T_camera_object,
                                            const scene::CameraModel& cam, double noise_px, double outlier_fraction,
                                            std::uint64_t seed, double box_m) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> box(-0.5 * box_m, 0.5 * box_m), uu(0, cam.width_px - 1),
      vv(0, cam.height_px - 1);
  std::normal_distribution<double> noise(0, noise_px > 0 ? noise_px : 1.0);
  SyntheticLandmarks s;
  const int n_out = static_cast<int>(std::lround(outlier_fraction * count));
  for (int tries = 0; static_cast<int>(s.points_object_m.size()) < count && tries < 1000 * count; ++tries) {
    const Eigen::Vector3d p(box(rng), box(rng), box(rng));
    const Eigen::Vector3d pc = T_camera_object * p;
    if (pc.z() <= 0) continue;
    Eigen::Vector2d px = project_px(cam, pc);
    if (!(px.x() >= 0 && px.x() < cam.width_px && px.y() >= 0 && px.y() < cam.height_px)) continue;
    if (noise_px > 0) px += Eigen::Vector2d(noise(rng), noise(rng));
    const bool out = static_cast<int>(s.points_object_m.size()) < n_out;
    if (out) {
      Eigen::Vector2d o;
      do o = Eigen::Vector2d(uu(rng), vv(rng));
      while ((o - px).norm() < 20);
      px = o;
    }
    s.points_object_m.push_back(p);
    s.pixels_px.push_back(px);
    s.is_outlier.push_back(out);
  }
  return s;
}

}  // namespace argraph::calib

// The synthetic room (geometry, camera path, exact depth) and the `synthetic:room` source.
#include <argraph/camera/synthetic.h>

#include <cmath>
#include <limits>
#include <thread>

#include <argraph/core/time.h>
#include <argraph/render/occlusion_renderer.h>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "backends.h"

namespace argraph::camera {

std::array<std::array<double, 3>, 4> RoomMarker::corners_m() const {
  const double h = size_m / 2, z = center_m[2];
  const double x = center_m[0], y = center_m[1];
  // Seen from above with north (+y) up in the image: top-left, top-right, bottom-right,
  // bottom-left.
  return {{{x - h, y + h, z}, {x + h, y + h, z}, {x + h, y - h, z}, {x - h, y - h, z}}};
}

SyntheticRoom SyntheticRoom::make_default() {
  SyntheticRoom r;
  auto box = [&](std::string name, std::array<double, 3> lo, std::array<double, 3> hi,
                 std::array<float, 4> c, bool real = false) {
    r.boxes.push_back({std::move(name), lo, hi, c, real});
  };
  box("floor", {-3, -2, -0.05}, {3, 4, 0}, {0.55f, 0.5f, 0.45f, 1});
  box("wall_north", {-3, 4, 0}, {3, 4.1, 3}, {0.75f, 0.75f, 0.7f, 1});
  box("wall_west", {-3.1, -2, 0}, {-3, 4, 3}, {0.6f, 0.7f, 0.75f, 1});
  box("wall_east", {3, -2, 0}, {3.1, 4, 3}, {0.7f, 0.65f, 0.6f, 1});
  box("wall_south", {-3, -2.1, 0}, {3, -2, 3}, {0.65f, 0.65f, 0.65f, 1});
  box("ceiling", {-3, -2, 3}, {3, 4, 3.05}, {0.9f, 0.9f, 0.9f, 1});
  box("table_top", {-0.6, 0.6, 0.72}, {0.6, 1.4, 0.76}, {0.6f, 0.4f, 0.25f, 1}, true);
  for (double x : {-0.55, 0.5}) {
    for (double y : {0.65, 1.3}) {
      box("table_leg", {x, y, 0}, {x + 0.05, y + 0.05, 0.72}, {0.35f, 0.25f, 0.15f, 1}, true);
    }
  }
  box("crate", {0.9, 1.2, 0}, {1.3, 1.5, 0.35}, {0.3f, 0.45f, 0.7f, 1}, true);
  box("book", {-0.4, 1.05, 0.76}, {-0.15, 1.25, 0.8}, {0.7f, 0.2f, 0.2f, 1}, true);
  int id = 0;
  for (double x : {-0.3, 0.3}) {
    for (double y : {0.85, 1.17}) {
      if (x < 0 && y > 1) continue;  // the book stands there
      r.markers.push_back({id++, 0.18, {x, y, 0.7605}});
    }
  }
  r.left = scene::CameraModel::pinhole(640, 480, 500, 500, 319.5, 239.5);
  r.left.name = "left";
  r.left.frame_id = "camera_left";
  r.right = r.left;
  r.right.name = "right";
  r.right.frame_id = "camera_right";
  r.right.P[3] = -r.right.fx() * r.baseline_m;
  return r;
}

scene::Pose SyntheticRoom::T_world_left(int frame) const {
  const double a = -0.5 + 1.0 * std::sin(2 * M_PI * double(frame % frames) / frames);
  const Eigen::Vector3d target(0, 1.0, 0.6);
  const Eigen::Vector3d eye(target.x() + 1.6 * std::sin(a), target.y() - 1.6 * std::cos(a),
                            1.5 + 0.1 * std::cos(2 * a));
  const Eigen::Vector3d z = (target - eye).normalized();             // optical axis
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);                              // down
  scene::Pose T = scene::Pose::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye;
  return T;
}

scene::Pose SyntheticRoom::T_world_right(int frame) const {
  scene::Pose T_left_right = scene::Pose::Identity();
  T_left_right.translation() = Eigen::Vector3d(baseline_m, 0, 0);
  return T_world_left(frame) * T_left_right;
}

cv::Mat SyntheticRoom::true_depth(const scene::CameraModel& cam, const scene::Pose& T_wc) const {
  cv::Mat depth(cam.height_px, cam.width_px, CV_32FC1);
  const Eigen::Matrix3d R = T_wc.rotation();
  const Eigen::Vector3d o = T_wc.translation();
  for (int v = 0; v < cam.height_px; ++v) {
    float* row = depth.ptr<float>(v);
    for (int u = 0; u < cam.width_px; ++u) {
      const Eigen::Vector3d ray_c((u - cam.cx()) / cam.fx(), (v - cam.cy()) / cam.fy(), 1.0);
      const Eigen::Vector3d d = R * ray_c;  // world direction; t is depth along z_c
      double best = std::numeric_limits<double>::infinity();
      for (const RoomBox& b : boxes) {
        double t0 = 0, t1 = best;
        bool hit = true;
        for (int k = 0; k < 3 && hit; ++k) {
          if (std::abs(d[k]) < 1e-12) {
            hit = o[k] >= b.min_m[k] && o[k] <= b.max_m[k];
            continue;
          }
          double ta = (b.min_m[k] - o[k]) / d[k], tb = (b.max_m[k] - o[k]) / d[k];
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
          hit = t0 <= t1;
        }
        if (hit && t0 > 0 && t0 < best) best = t0;
      }
      row[u] = std::isfinite(best) ? float(best) : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return depth;
}

namespace detail {
namespace {

cv::Mat noise_texture(std::uint64_t seed, std::array<float, 4> c) {
  cv::RNG rng(seed);
  cv::Mat n(256, 256, CV_32FC1);
  rng.fill(n, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::Mat coarse(32, 32, CV_32FC1);
  rng.fill(coarse, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::resize(coarse, coarse, n.size(), 0, 0, cv::INTER_CUBIC);
  cv::GaussianBlur(n, n, cv::Size(3, 3), 0);
  cv::Mat tex(256, 256, CV_8UC3);
  for (int y = 0; y < 256; ++y) {
    for (int x = 0; x < 256; ++x) {
      const float s = 0.45f + 0.35f * n.at<float>(y, x) + 0.3f * coarse.at<float>(y, x);
      tex.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(255 * c[2] * s),
                                          cv::saturate_cast<uchar>(255 * c[1] * s),
                                          cv::saturate_cast<uchar>(255 * c[0] * s));
    }
  }
  return tex;
}

// A box from world min/max with 6 textured faces (uv 0..1 per face), outward CCW winding.
render::ModelPart textured_box(const RoomBox& b, cv::Mat texture) {
  render::ModelPart part;
  part.color_rgba = b.color_rgba;
  part.texture_bgr = std::move(texture);
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      const int a = (axis + 1) % 3, c = (axis + 2) % 3;
      const auto base = std::uint32_t(part.positions_m.size() / 3);
      const float corners[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (const auto& k : corners) {
        float p[3], n[3] = {0, 0, 0};
        p[axis] = float(sign > 0 ? b.max_m[axis] : b.min_m[axis]);
        p[a] = float(k[0] ? b.max_m[a] : b.min_m[a]);
        p[c] = float(k[1] ? b.max_m[c] : b.min_m[c]);
        n[axis] = float(sign);
        part.positions_m.insert(part.positions_m.end(), p, p + 3);
        part.normals.insert(part.normals.end(), n, n + 3);
        part.uvs.push_back(k[0]);
        part.uvs.push_back(k[1]);
      }
      if (sign > 0) {
        part.indices.insert(part.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      } else {
        part.indices.insert(part.indices.end(), {base, base + 2, base + 1, base, base + 3, base + 2});
      }
    }
  }
  return part;
}

// A marker quad lying on the table (normal +z), with its white quiet zone around it.
render::ModelPart marker_quad(const RoomMarker& m) {
  cv::Mat code;
  const cv::Ptr<cv::aruco::Dictionary> dict =
      cv::aruco::getPredefinedDictionary(cv::aruco::DICT_6X6_250);
  cv::aruco::drawMarker(dict, m.id, 240, code, 1);
  cv::Mat tex(320, 320, CV_8UC1, cv::Scalar(255));
  code.copyTo(tex(cv::Rect(40, 40, 240, 240)));
  cv::cvtColor(tex, tex, cv::COLOR_GRAY2BGR);
  render::ModelPart part;
  part.color_rgba = {1, 1, 1, 1};
  part.texture_bgr = tex;
  const double h = m.size_m / 2 * 320.0 / 240.0;  // with the quiet zone
  const double x = m.center_m[0], y = m.center_m[1], z = m.center_m[2];
  // texture v = 0 at the top row: the north edge (+y).
  const float P[4][3] = {{float(x - h), float(y + h), float(z)}, {float(x + h), float(y + h), float(z)},
                         {float(x + h), float(y - h), float(z)}, {float(x - h), float(y - h), float(z)}};
  const float UV[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (int i = 0; i < 4; ++i) {
    part.positions_m.insert(part.positions_m.end(), P[i], P[i] + 3);
    part.normals.insert(part.normals.end(), {0.f, 0.f, 1.f});
    part.uvs.insert(part.uvs.end(), UV[i], UV[i] + 2);
  }
  part.indices = {0, 2, 1, 0, 3, 2};  // counter-clockwise seen from above (+z)
  return part;
}

class SyntheticSource final : public Source {
 public:
  SyntheticSource(SyntheticRoom room, render::OcclusionRenderer renderer, double rate_hz)
      : room_(std::move(room)), renderer_(std::move(renderer)),
        period_ns_(rate_hz > 0 ? std::int64_t(1e9 / rate_hz) : 0) {}

  CameraResult<void> upload() {
    render::Model scene;
    std::uint64_t seed = 1;
    for (const RoomBox& b : room_.boxes) scene.parts.push_back(textured_box(b, noise_texture(seed++, b.color_rgba)));
    for (const RoomMarker& m : room_.markers) scene.parts.push_back(marker_quad(m));
    auto id = renderer_.add_model(scene);
    if (!id) return fail(CameraError::kOpen, "synthetic: " + id.error().message);
    object_.model = *id;
    object_.parent = render::ParentFrame::kWorld;
    object_.occlusion = render::OcclusionMode::kNone;
    return {};
  }

  int views() const override { return 3; }
  std::string describe() const override {
    return "synthetic: room with table, markers and real objects, stereo 640x480 + true depth, " +
           std::to_string(room_.frames) + "-frame loop";
  }
  std::uint64_t dropped() const override { return 0; }
  std::vector<scene::CameraModel> cameras() const override { return {room_.left, room_.right}; }

  CameraResult<std::uint64_t> grab(
      std::chrono::milliseconds,
      const std::function<void(std::span<const FrameView>)>& consume) override {
    const int i = int(frame_ % std::uint64_t(room_.frames));
    // Deterministic stamps: a fixed start plus the frame period (30 Hz when unpaced).
    const std::int64_t stamp = 1'700'000'000'000'000'000LL +
                               std::int64_t(frame_) * (period_ns_ ? period_ns_ : 33'333'333);
    if (period_ns_) {
      const std::int64_t now = steady_now_ns();
      if (!next_ns_) next_ns_ = now;
      if (next_ns_ > now) std::this_thread::sleep_for(std::chrono::nanoseconds(next_ns_ - now));
      next_ns_ += period_ns_;
    }
    const scene::Pose poses[2] = {room_.T_world_left(i), room_.T_world_right(i)};
    std::array<FrameView, 3> views;
    for (int s = 0; s < 2; ++s) {
      render::FrameInput in;
      in.T_camera_world = poses[s].inverse();
      in.objects = std::span<const render::VirtualObject>(&object_, 1);
      if (auto r = renderer_.render(in, {}, &out_[s]); !r) {
        return fail(CameraError::kFrameError, "synthetic: " + r.error().message);
      }
      views[s] = view_of(out_[s].composite, "bgr8", stamp, poses[s]);
    }
    depth_ = room_.true_depth(room_.left, poses[0]);
    views[2] = view_of(depth_, "32FC1", stamp, poses[0]);
    consume(views);
    return frame_++;
  }

 private:
  FrameView view_of(const cv::Mat& m, const char* enc, std::int64_t stamp, const scene::Pose& T) {
    FrameView v;
    v.data = m.data;
    v.width_px = m.cols;
    v.height_px = m.rows;
    v.step_bytes = m.step;
    v.bytes = m.step * m.rows;
    v.encoding = enc;
    v.stamp_ns = stamp;
    v.frame_number = frame_;
    const Eigen::Quaterniond q(T.rotation());
    v.T_world_camera = {T.translation().x(), T.translation().y(), T.translation().z(),
                        q.x(), q.y(), q.z(), q.w()};
    v.has_pose = true;
    return v;
  }

  SyntheticRoom room_;
  render::OcclusionRenderer renderer_;
  render::VirtualObject object_;
  render::FrameOutputs out_[2];
  cv::Mat depth_;
  std::int64_t period_ns_;
  std::int64_t next_ns_ = 0;
  std::uint64_t frame_ = 0;
};

}  // namespace

CameraResult<std::unique_ptr<Source>> open_synthetic(std::string_view name,
                                                     const SourceOptions& options) {
  if (name != "room" && !name.empty()) {
    return fail(CameraError::kNotFound, "synthetic: unknown scene '" + std::string(name) +
                                            "'; expected synthetic:room");
  }
  SyntheticRoom room = SyntheticRoom::make_default();
  render::RendererOptions ro;
  ro.mode = render::OcclusionMode::kNone;
  ro.near_m = 0.05;
  ro.far_m = 20;
  ro.ambient = 0.55f;
  ro.diffuse = 0.45f;
  auto renderer = render::OcclusionRenderer::create(room.left, ro);
  if (!renderer) return fail(CameraError::kOpen, "synthetic: " + renderer.error().message);
  auto s = std::make_unique<SyntheticSource>(std::move(room), std::move(*renderer),
                                             options.frame_rate_hz);
  if (auto r = s->upload(); !r) return unexpected(r.error());
  return std::unique_ptr<Source>(std::move(s));
}

}  // namespace detail
}  // namespace argraph::camera

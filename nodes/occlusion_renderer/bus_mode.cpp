#include "bus_mode.h"

#include <algorithm>
#include <chrono>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include <argraph/convert/convert.h>
#include <argraph/msgs/DepthMesh_generated.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/SceneObjects_generated.h>
#include <argraph/node/start.h>
#include <argraph/render/occlusion_renderer.h>
#include <argraph/scene/camera_model.h>

namespace argraph::occlusion_node {
namespace {

struct SceneEntry {
  std::string id;
  bool real = false;
  std::string model_key;  // "box:SX,SY,SZ" or a path
  scene::Pose T_parent_object = scene::Pose::Identity();
  std::string parent_frame;
  std::optional<std::array<float, 4>> color_rgba;
  std::optional<render::OcclusionMode> occlusion;
};

std::optional<render::OcclusionMode> occlusion_of(argraph::OcclusionMode m) {
  switch (m) {
    case argraph::OcclusionMode::NONE: return render::OcclusionMode::kNone;
    case argraph::OcclusionMode::MODEL: return render::OcclusionMode::kModel;
    case argraph::OcclusionMode::ZBUFFER: return render::OcclusionMode::kZBuffer;
    case argraph::OcclusionMode::MESH: return render::OcclusionMode::kMesh;
    case argraph::OcclusionMode::MIXED: return render::OcclusionMode::kMixed;
    default: return std::nullopt;
  }
}

class OcclusionRendererNode {
 public:
  explicit OcclusionRendererNode(node::Node& n) : n_(n) {
    const auto& p = n.params();
    camera_frame_ = p.get_string("camera_frame");
    model_dir_ = p.get_string("model_dir");
    publish_key_ = p.get_bool("publish_key");
    publish_mask_ = p.get_bool("publish_mask");
    options_.near_m = p.get_double("near_m");
    options_.far_m = p.get_double("far_m");
    options_.cull_back_faces = p.get_bool("cull_back_faces");
    options_.lod_max_error_px = float(p.get_double("lod_max_error_px"));
    options_.lod_in_background = p.get_bool("lod_in_background");
    intrinsics_ = p.get_string("intrinsics");
    max_input_age_ns_ = std::int64_t(p.get_double("max_input_age_ms") * 1e6);
    input_wait_ = std::chrono::microseconds(std::int64_t(p.get_double("input_wait_ms") * 1e3));
  }

  bool start() {
    if (intrinsics_ == "distorted") {
      options_.intrinsics = render::Intrinsics::kDistorted;
    } else if (intrinsics_ == "K") {
      options_.intrinsics = render::Intrinsics::kK;
    } else if (intrinsics_ == "P") {
      options_.intrinsics = render::Intrinsics::kP;
    } else {
      return n_.log().error("parameter intrinsics: '{}', expected distorted, K or P", intrinsics_), false;
    }
    auto mode = render::parse_occlusion_mode(n_.params().get_string("mode"));
    if (!mode) return n_.log().error("parameter mode: {}", mode.error().message), false;
    options_.mode = *mode;
    std::string why;
    if (!options_.IsValid(&why)) return n_.log().error("parameters: {}", why), false;
    if (input_wait_.count() > 0) {
      const auto period = std::max<std::chrono::nanoseconds>(std::chrono::milliseconds(1), input_wait_ / 4);
      wait_timer_ = n_.create_timer(period, [this] { release_ready(); });
    }
    node::SubscribeOptions latched;
    latched.bus.history = 1;
    const std::string file = n_.params().get_string("calibration");
    if (!file.empty()) {
      auto cam = scene::read_camera_model(file);
      if (!cam) return n_.log().error("{}", cam.error().message), false;
      if (!set_camera(*cam)) return false;
    } else if (!subscribe<foxglove::CameraCalibration>("/camera/left/calibration", latched,
                                                        &OcclusionRendererNode::on_calibration)) {
      return false;
    }
    // The image comes last: the executor serves ready subscriptions in the order they were
    // made, so poses, depth, mesh and scene that arrived with a frame are applied before the
    // frame is drawn (lockstep replays then draw every frame with its own inputs).
    return subscribe<foxglove::FrameTransforms>("/tf", {}, &OcclusionRendererNode::on_tf) &&
           subscribe<foxglove::RawImage>("/stereo/depth", {}, &OcclusionRendererNode::on_depth) &&
           subscribe<argraph::DepthMesh>("/stereo/mesh", {}, &OcclusionRendererNode::on_mesh) &&
           subscribe<argraph::SceneObjects>("/scene/objects", latched, &OcclusionRendererNode::on_scene) &&
           subscribe<foxglove::RawImage>("/camera/left/image", {}, &OcclusionRendererNode::on_image);
  }

 private:
  template <class T>
  bool subscribe(const char* topic, const node::SubscribeOptions& o,
                 void (OcclusionRendererNode::*fn)(const T&, const bus::Sample&)) {
    auto sub = n_.subscribe<T>(topic, [this, fn](const T& m, const bus::Sample& s) { (this->*fn)(m, s); }, o);
    if (!sub) n_.log().error("{}", sub.error().message);
    return bool(sub);
  }

  bool set_camera(const scene::CameraModel& cam) {
    if (renderer_) {
      auto ok = renderer_->set_camera(cam);
      if (!ok) return n_.report_error("calibration: " + ok.error().message), false;
    } else {
      auto r = render::OcclusionRenderer::create(cam, options_);
      if (!r) return n_.report_error("renderer: " + r.error().message), false;
      renderer_.emplace(std::move(*r));
      n_.log().info("{}", renderer_->context_info().summary());
    }
    if (camera_frame_.empty()) camera_frame_ = cam.frame_id.empty() ? "camera" : cam.frame_id;
    width_ = cam.width_px;
    height_ = cam.height_px;
    return true;
  }

  void on_calibration(const foxglove::CameraCalibration& m, const bus::Sample&) {
    auto cam = convert::camera_model(m);
    if (!cam) return n_.report_error("calibration: " + cam.error().message);
    scene::CameraModel c = *cam;
    if (options_.intrinsics == render::Intrinsics::kK && !c.undistorted()) {
      n_.log().warn("calibration has distortion: images are taken as undistorted with K");
      c.D.assign(c.D.size(), 0.0);
    }
    set_camera(c);
  }

  // /tf: per child frame its transforms by stamp (the transform's own timestamp, else the
  // message's); an image uses, per child, the latest one at or before its stamp.
  void on_tf(const foxglove::FrameTransforms& m, const bus::Sample& sample) {
    if (!m.transforms()) return;
    for (const auto* t : *m.transforms()) {
      auto pose = convert::pose(*t);
      if (!pose || !t->child_frame_id()) {
        n_.report_error("/tf: malformed transform skipped");
        continue;
      }
      const std::int64_t own = t->timestamp() ? convert::from_time(t->timestamp()) : 0;
      auto& history = tf_[t->child_frame_id()->str()];
      history[own != 0 ? own : sample.stamp_ns()] = {t->parent_frame_id() ? t->parent_frame_id()->str() : "", *pose};
      while (history.size() > kTfHistory) history.erase(history.begin());
    }
  }

  void on_depth(const foxglove::RawImage& m, const bus::Sample& sample) {
    auto view = convert::image_view(m);
    if (!view || view->type() != CV_32FC1) return n_.report_error("/stereo/depth: expected 32FC1");
    view->copyTo(depth_by_stamp_[sample.stamp_ns()]);
    while (depth_by_stamp_.size() > kInputHistory) depth_by_stamp_.erase(depth_by_stamp_.begin());
    depth_seen_ = true;
    release_ready();
  }

  void on_mesh(const argraph::DepthMesh& m, const bus::Sample& sample) {
    DepthMesh& mesh = mesh_by_stamp_[sample.stamp_ns()];
    mesh.vertices.clear();
    mesh.indices.clear();
    if (m.vertices()) mesh.vertices.assign(m.vertices()->begin(), m.vertices()->end());
    if (m.indices()) mesh.indices.assign(m.indices()->begin(), m.indices()->end());
    while (mesh_by_stamp_.size() > kInputHistory) mesh_by_stamp_.erase(mesh_by_stamp_.begin());
    mesh_seen_ = true;
    release_ready();
  }

  // input_wait_ms: an image is held until the depth map and the mesh of its stamp are in
  // (or a later one: its own will not come), each only once that topic has been seen, or
  // until it has waited input_wait_ms; held images are drawn in arrival order.
  bool inputs_in(std::int64_t stamp_ns) const {
    const bool depth = !depth_seen_ || depth_by_stamp_.lower_bound(stamp_ns) != depth_by_stamp_.end();
    const bool mesh = !mesh_seen_ || mesh_by_stamp_.lower_bound(stamp_ns) != mesh_by_stamp_.end();
    return depth && mesh;
  }

  void release_ready() {
    const auto now = std::chrono::steady_clock::now();
    while (!held_.empty()) {
      const HeldImage& h = held_.front();
      if (held_.size() <= kMaxHeld && now - h.since < input_wait_ && !inputs_in(h.stamp_ns)) break;
      draw(h.image, h.frame_id, h.stamp_ns);
      held_.pop_front();
    }
  }

  // The entry of `stamp_ns`, else the latest older one no more than `max_age_ns` older
  // (any age when max_age_ns < 0); end() when there is none.
  template <class Map>
  static typename Map::const_iterator at_or_before(const Map& m, std::int64_t stamp_ns,
                                                   std::int64_t max_age_ns) {
    auto it = m.upper_bound(stamp_ns);
    if (it == m.begin()) return m.end();
    --it;
    if (max_age_ns >= 0 && stamp_ns - it->first > max_age_ns) return m.end();
    return it;
  }

  // The transform of `child` for an image of `stamp_ns` (parent frame, T_parent_child).
  const std::pair<std::string, scene::Pose>* tf_at(const std::string& child, std::int64_t stamp_ns) const {
    auto h = tf_.find(child);
    if (h == tf_.end()) return nullptr;
    auto it = at_or_before(h->second, stamp_ns, -1);
    return it == h->second.end() ? nullptr : &it->second;
  }

  void on_scene(const argraph::SceneObjects& m, const bus::Sample&) {
    scene_.clear();
    if (!m.objects()) return;
    for (const auto* o : *m.objects()) {
      SceneEntry e;
      e.id = o->id() ? o->id()->str() : "";
      e.real = o->role() == argraph::ObjectRole::REAL;
      if (o->model_uri() && o->model_uri()->size() > 0) {
        const std::string uri = o->model_uri()->str();
        e.model_key = (uri[0] == '/' || model_dir_.empty()) ? uri : model_dir_ + "/" + uri;
      } else if (o->box_size()) {
        e.model_key = "box:" + std::to_string(o->box_size()->x()) + "," + std::to_string(o->box_size()->y()) +
                      "," + std::to_string(o->box_size()->z());
      } else {
        n_.report_error("/scene/objects: object '" + e.id + "' has neither model_uri nor box_size");
        continue;
      }
      if (const auto* p = o->pose()) {
        const auto& t = p->translation();
        e.T_parent_object = scene::Pose::Identity();
        e.T_parent_object.translation() = Eigen::Vector3d(t.x(), t.y(), t.z());
        e.T_parent_object.linear() = Eigen::Quaterniond(p->qw(), p->qx(), p->qy(), p->qz()).normalized().toRotationMatrix();
      }
      e.parent_frame = o->parent_frame() ? o->parent_frame()->str() : "";
      if (o->color() && o->color()->size() >= 3) {
        const auto* c = o->color();
        e.color_rgba = std::array<float, 4>{c->Get(0), c->Get(1), c->Get(2), c->size() > 3 ? c->Get(3) : 1.0f};
      }
      e.occlusion = occlusion_of(o->occlusion());
      scene_.push_back(std::move(e));
    }
  }

  std::optional<render::ModelId> model(const std::string& key) {
    if (auto it = models_.find(key); it != models_.end()) return it->second;
    if (failed_models_.count(key)) return std::nullopt;
    auto m = render::load_model_spec(key);
    auto id = m ? renderer_->add_model(*m) : render::RenderResult<render::ModelId>(unexpected(m.error()));
    if (!id) {
      failed_models_.insert({key, true});
      n_.report_error("model: " + id.error().message);
      return std::nullopt;
    }
    // Levels of detail are built on the renderer's worker thread and used from the first
    // frame after they are ready, which depends on timing. A lockstep replay must draw the
    // same frames every time, and it is not real time: wait for them here, so that every
    // frame uses them (as when add_model built them itself).
    if (const auto lod_state = renderer_->lod_state(*id);
        lod_state && *lod_state == render::LodState::kPending) {
      if (n_.lockstep()) {
        if (auto lod = renderer_->wait_for_levels_of_detail(); !lod)
          n_.report_error("model: " + lod.error().message);
      } else {
        n_.log().info("model '{}': levels of detail are being built; full detail until then", key);
        lod_pending_[key] = *id;
      }
    }
    models_[key] = *id;
    return *id;
  }

  // T_camera_object through /tf: the object's own transform if any, then its parent up to
  // the camera frame (parent = camera, or parent = frame of the camera's /tf parent).
  std::optional<scene::Pose> camera_pose(const SceneEntry& e, std::int64_t stamp_ns) {
    std::string parent = e.parent_frame;
    scene::Pose T = e.T_parent_object;
    if (const auto* own = e.id.empty() ? nullptr : tf_at(e.id, stamp_ns)) {
      parent = own->first;
      T = own->second;
    }
    if (parent.empty() || parent == camera_frame_) return T;
    if (const auto* cam = tf_at(camera_frame_, stamp_ns)) {
      if (cam->first == parent) return cam->second.inverse() * T;  // T_camera_parent * T
      if (const auto* up = tf_at(parent, stamp_ns); up && up->first == cam->first)
        return cam->second.inverse() * up->second * T;
    }
    if (!unresolved_.count(e.id + "@" + parent)) {
      unresolved_.insert({e.id + "@" + parent, true});
      n_.report_error("object '" + e.id + "': no /tf from '" + parent + "' to the camera frame '" +
                      camera_frame_ + "' (skipped)");
    }
    return std::nullopt;
  }

  void on_image(const foxglove::RawImage& m, const bus::Sample& sample) {
    if (!renderer_) {
      if (!warned_no_camera_) n_.report_error("no calibration yet: waiting for /camera/left/calibration");
      warned_no_camera_ = true;
      return;
    }
    auto view = convert::image_view(m);
    if (!view) return n_.report_error("/camera/left/image: " + view.error().message);
    cv::Mat image = *view;
    const std::string enc = m.encoding() ? m.encoding()->str() : "";
    if (enc == "rgb8") cv::cvtColor(*view, image, cv::COLOR_RGB2BGR);
    if (enc == "rgba8") cv::cvtColor(*view, image, cv::COLOR_RGBA2BGRA);
    if (image.depth() != CV_8U) return n_.report_error("/camera/left/image: encoding '" + enc + "' is not 8-bit");
    const std::string frame = m.frame_id() ? m.frame_id()->str() : camera_frame_;
    if (input_wait_.count() == 0) return draw(image, frame, sample.stamp_ns());
    held_.push_back({image.data == view->data ? image.clone() : image, frame, sample.stamp_ns(),
                     std::chrono::steady_clock::now()});
    release_ready();
  }

  // Draws and publishes the frame of `stamp_ns` with the inputs of that stamp.
  void draw(const cv::Mat& image, const std::string& frame, std::int64_t stamp_ns) {
    std::vector<render::VirtualObject> objects;
    std::vector<render::PhantomObject> phantoms;
    for (const auto& e : scene_) {
      auto id = model(e.model_key);
      auto T = id ? camera_pose(e, stamp_ns) : std::nullopt;
      if (!T) continue;
      if (e.real) {
        phantoms.push_back({*id, *T, render::ParentFrame::kCamera});
      } else {
        objects.push_back({*id, *T, render::ParentFrame::kCamera, e.occlusion, e.color_rgba});
      }
    }
    render::FrameInput in;
    in.image = image;
    // Depth and mesh of this image's stamp (or the latest older one within max_input_age_ms).
    if (auto d = at_or_before(depth_by_stamp_, stamp_ns, max_input_age_ns_); d != depth_by_stamp_.end()) {
      if (d->second.cols == width_ && d->second.rows == height_) {
        in.depth_m = d->second;
      } else if (!warned_depth_size_) {
        warned_depth_size_ = true;
        n_.report_error("/stereo/depth: size differs from the camera (ignored)");
      }
    }
    if (auto mesh = at_or_before(mesh_by_stamp_, stamp_ns, max_input_age_ns_); mesh != mesh_by_stamp_.end())
      in.depth_mesh = {mesh->second.vertices, mesh->second.indices};
    in.objects = objects;
    in.phantoms = phantoms;
    const render::OutputSelection sel{true, publish_key_, publish_mask_};
    auto ok = renderer_->render(in, sel, &out_);
    if (!ok) return n_.report_error(ok.error().message);
    report_levels_of_detail();
    publish(composite_pub_, "/render/composite", out_.composite, "bgr8", frame, stamp_ns);
    if (publish_key_) publish(key_pub_, "/render/key", out_.key, "bgr8", frame, stamp_ns);
    if (publish_mask_) publish(mask_pub_, "/render/mask", out_.mask, "mono8", frame, stamp_ns);
  }

  // Says when a model's levels of detail, built in the background, were taken up by a frame
  // (or failed: it stays at full detail).
  void report_levels_of_detail() {
    for (auto it = lod_pending_.begin(); it != lod_pending_.end();) {
      const auto state = renderer_->lod_state(it->second);
      if (state && *state == render::LodState::kPending) {
        ++it;
        continue;
      }
      if (state && *state == render::LodState::kFailed)
        n_.report_error("model '" + it->first +
                        "': building its levels of detail failed; drawn at full detail");
      else
        n_.log().info("model '{}': levels of detail in use", it->first);
      it = lod_pending_.erase(it);
    }
  }

  void publish(node::Publisher<foxglove::RawImage>& pub, const char* topic, const cv::Mat& image,
               const char* encoding, const std::string& frame, std::int64_t stamp_ns) {
    if (!pub.valid()) {
      bus::TopicOptions t;
      t.slot_bytes = image.total() * image.elemSize() + (64 << 10);
      t.slots = 8;
      auto p = n_.advertise<foxglove::RawImage>(topic, t);
      if (!p) return n_.report_error(p.error().message);
      pub = std::move(*p);
    }
    auto r = pub.build_and_publish(stamp_ns, [&](auto& b) {
      return convert::build_image(b, image, encoding, frame, stamp_ns);
    });
    if (!r) n_.report_error(r.error().message);
  }

  node::Node& n_;
  render::RendererOptions options_;
  std::optional<render::OcclusionRenderer> renderer_;
  std::string camera_frame_, model_dir_, intrinsics_;
  bool publish_key_ = true, publish_mask_ = false;
  int width_ = 0, height_ = 0;
  struct DepthMesh {
    std::vector<float> vertices;
    std::vector<std::uint32_t> indices;
  };
  static constexpr std::size_t kInputHistory = 8;  // depth maps / meshes kept by stamp
  static constexpr std::size_t kTfHistory = 64;    // transforms kept per child frame
  std::int64_t max_input_age_ns_ = 0;
  struct HeldImage {
    cv::Mat image;  // owned
    std::string frame_id;
    std::int64_t stamp_ns = 0;
    std::chrono::steady_clock::time_point since;
  };
  static constexpr std::size_t kMaxHeld = 4;  // a fifth image releases the oldest
  std::chrono::microseconds input_wait_{0};
  std::deque<HeldImage> held_;
  node::Timer wait_timer_;
  bool depth_seen_ = false, mesh_seen_ = false;
  // child -> stamp -> (parent, T_parent_child)
  std::map<std::string, std::map<std::int64_t, std::pair<std::string, scene::Pose>>> tf_;
  std::vector<SceneEntry> scene_;
  std::map<std::string, render::ModelId> models_;
  std::map<std::string, render::ModelId> lod_pending_;  // levels being built (not lockstep)
  std::map<std::string, bool> failed_models_, unresolved_;
  std::map<std::int64_t, cv::Mat> depth_by_stamp_;
  std::map<std::int64_t, DepthMesh> mesh_by_stamp_;
  render::FrameOutputs out_;
  bool warned_no_camera_ = false, warned_depth_size_ = false;
  node::Publisher<foxglove::RawImage> composite_pub_, key_pub_, mask_pub_;
};

}  // namespace

int run_bus(int argc, char** argv) {
  node::Params p;
  p.declare_string("mode", "zbuffer", "occlusion mode: none|model|zbuffer|mesh|mixed")
      .declare_string("calibration", "", "camera file; empty: use /camera/left/calibration")
      .declare_string("intrinsics", "distorted",
                      "distorted (images in the calibration's own geometry: its distortion is "
                      "applied to the virtual layer), K (undistorted images; distortion ignored) "
                      "or P (rectified images)")
      .declare_string("camera_frame", "", "optical frame of the camera; empty: the calibration's")
      .declare_string("model_dir", "", "directory for relative model_uri of /scene/objects")
      .declare_double("max_input_age_ms", 200.0,
                      "an image without a depth map / mesh of its own stamp uses the latest older "
                      "one at most this much older (capture stamps), else none",
                      {0.0, 1e7})
      .declare_double("input_wait_ms", 0.0,
                      "hold an image up to this long (wall time) until the depth map / mesh of its "
                      "stamp arrive; 0 draws at once (keep 0 for lockstep replays)",
                      {0.0, 1e4})
      .declare_double("near_m", 0.05, "near clip, metres", {1e-4, 1e3})
      .declare_double("far_m", 100.0, "far clip, metres", {1e-3, 1e6})
      .declare_bool("cull_back_faces", true, "skip back faces (off for open models)")
      .declare_double("lod_max_error_px", double(render::RendererOptions{}.lod_max_error_px),
                      "levels of detail: draw the coarsest one whose error projects below this "
                      "many pixels; 0 draws every model at full detail",
                      {0.0, 100.0})
      .declare_bool("lod_in_background", render::RendererOptions{}.lod_in_background,
                    "build a model's levels of detail on a worker thread (full detail until "
                    "they are ready; lockstep replays wait for them); false builds them before "
                    "the model's first frame")
      .declare_bool("publish_key", true, "publish /render/key")
      .declare_bool("publish_mask", false, "publish /render/mask");
  auto started = node::start_node(argc, argv, "occlusion_renderer", std::move(p),
                                  "Virtual objects over the camera image, hidden by real surfaces");
  if (!started.node) return started.exit_code;
  OcclusionRendererNode node(*started.node);
  if (!node.start()) return 1;
  return started.node->spin() ? 0 : 1;
}

}  // namespace argraph::occlusion_node

#include "bus_mode.h"

#include <deque>
#include <map>
#include <optional>
#include <string>

#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/PlacementRequest_generated.h>
#include <argraph/msgs/PlacementResult_generated.h>
#include <argraph/msgs/SceneObjects_generated.h>
#include <argraph/node/start.h>
#include <argraph/placement/mesh.h>
#include <argraph/placement/model_collider.h>
#include <argraph/placement/placement.h>
#include <spdlog/spdlog.h>

namespace argraph::placement_solver {
namespace {

namespace pl = argraph::placement;
using Eigen::Vector3d;

Vector3d vec(const argraph::Vec3& v) { return Vector3d(v.x(), v.y(), v.z()); }

scene::Pose pose_of(const argraph::Transform& t) {
  scene::Pose T = scene::Pose::Identity();
  Eigen::Quaterniond q(t.qw(), t.qx(), t.qy(), t.qz());
  if (q.norm() < 1e-12) q = Eigen::Quaterniond::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = vec(t.translation());
  return T;
}

argraph::PlacementStatus status_msg(pl::PlacementStatus s) {
  switch (s) {
    case pl::PlacementStatus::kRested: return argraph::PlacementStatus::RESTED;
    case pl::PlacementStatus::kNoSupport: return argraph::PlacementStatus::NO_SUPPORT;
    case pl::PlacementStatus::kLeftImage: return argraph::PlacementStatus::LEFT_IMAGE;
    case pl::PlacementStatus::kStartedInCollision: return argraph::PlacementStatus::STARTED_IN_COLLISION;
    case pl::PlacementStatus::kStepBudgetExhausted: return argraph::PlacementStatus::STEP_BUDGET_EXHAUSTED;
    case pl::PlacementStatus::kStoppedAtContact: return argraph::PlacementStatus::STOPPED_AT_CONTACT;
    case pl::PlacementStatus::kMoveCompleted: return argraph::PlacementStatus::MOVE_COMPLETED;
  }
  return argraph::PlacementStatus::INVALID_REQUEST;
}

struct SceneEntry {
  Vector3d box_size_m = Vector3d::Zero();
  std::string model_uri;
  bool real = false;
  scene::Pose T_parent_object = scene::Pose::Identity();
  std::string parent_frame;
};

/// What collides with the falling object.
enum class Collision { kDepth, kModel, kMixed };

Result<pl::Mesh, std::string> mesh_of(const SceneEntry& e) {
  if (e.box_size_m.minCoeff() > 0) return pl::make_box_mesh(e.box_size_m);
  if (e.model_uri.empty()) return fail(std::string("model"), std::string("no box_size or model_uri"));
  auto m = pl::load_mesh(e.model_uri);
  if (!m) return fail(std::string("model"), m.error().message);
  return std::move(*m);
}

class PlacementNode {
 public:
  explicit PlacementNode(node::Node& n) : n_(n) {
    dopt_.unknown_is_solid = n.params().get_bool("unknown_is_solid");
    dopt_.off_image_is_solid = n.params().get_bool("off_image_is_solid");
    check_support_ = n.params().get_bool("check_support");
    const std::string c = n.params().get_string("collision");
    collision_ = c == "model" ? Collision::kModel : c == "mixed" ? Collision::kMixed : Collision::kDepth;
    max_pending_ = std::size_t(n.params().get_int("max_pending"));
  }

  bool start() {
    const std::string file = n_.params().get_string("calibration");
    if (!file.empty()) {
      auto m = scene::read_camera_model(file);
      if (!m) return n_.log().error("{}", m.error().message), false;
      camera_ = pl::Pinhole::from(*m);
    } else {
      node::SubscribeOptions latched;
      latched.bus.history = 1;
      auto sub = n_.subscribe<foxglove::CameraCalibration>(
          "/stereo/calibration",
          [this](const foxglove::CameraCalibration& m, const bus::Sample&) {
            auto model = convert::camera_model(m);
            if (!model) return n_.report_error("calibration: " + model.error().message);
            camera_ = pl::Pinhole::from(*model);
            collider_.reset();
          },
          latched);
      if (!sub) return n_.log().error("{}", sub.error().message), false;
    }
    node::SubscribeOptions latched;
    latched.bus.history = 1;
    auto objects = n_.subscribe<argraph::SceneObjects>(
        "/scene/objects", [this](const argraph::SceneObjects& m, const bus::Sample&) { on_scene(m); }, latched);
    auto depth = n_.subscribe<foxglove::RawImage>(
        "/stereo/depth", [this](const foxglove::RawImage& m, const bus::Sample& s) { on_depth(m, s); });
    auto request = n_.subscribe<argraph::PlacementRequest>(
        "/placement/request", [this](const argraph::PlacementRequest& m, const bus::Sample& s) { on_request(m, s); });
    for (auto* r : {&objects, &depth, &request}) {
      if (!*r) return n_.log().error("{}", r->error().message), false;
    }
    if (collision_ != Collision::kDepth) {
      // Real objects registered in the world need the camera's pose: T_world_camera from
      // the tracker (or the truth of a synthetic session) on this topic.
      auto tf = n_.subscribe<foxglove::FrameTransforms>(
          n_.params().get_string("camera_tf_topic"),
          [this](const foxglove::FrameTransforms& m, const bus::Sample& s) { on_camera_tf(m, s); });
      if (!tf) return n_.log().error("{}", tf.error().message), false;
    }
    bus::TopicOptions t;
    t.slot_bytes = 64 << 10;
    auto result = n_.advertise<argraph::PlacementResult>("/placement/result", t);
    // /tf has other publishers (the tracker): take its segment as it is.
    bus::TopicOptions tf_options;
    tf_options.adopt_existing = true;
    auto tf = n_.advertise<foxglove::FrameTransforms>("/tf", tf_options);
    if (!result) return n_.log().error("{}", result.error().message), false;
    if (!tf) return n_.log().error("{}", tf.error().message), false;
    result_pub_ = std::move(*result);
    tf_pub_ = std::move(*tf);
    return true;
  }

 private:
  void on_scene(const argraph::SceneObjects& m) {
    scene_.clear();
    if (!m.objects()) return;
    for (const argraph::SceneObject* o : *m.objects()) {
      if (!o->id()) continue;
      SceneEntry e;
      if (o->box_size()) e.box_size_m = vec(*o->box_size());
      if (o->model_uri()) e.model_uri = o->model_uri()->str();
      e.real = o->role() == argraph::ObjectRole::REAL;
      if (o->pose()) e.T_parent_object = pose_of(*o->pose());
      e.parent_frame = o->parent_frame() ? o->parent_frame()->str() : "";
      if (e.real && collision_ != Collision::kDepth) {
        auto mesh = mesh_of(e);
        if (!mesh) {
          n_.report_error("real object '" + o->id()->str() + "': " + mesh.error().message + " (not a collider)");
          continue;
        }
        real_meshes_[o->id()->str()] = std::move(*mesh);
      }
      scene_[o->id()->str()] = e;
    }
  }

  // Poses of the camera (child = the depth map's frame) by stamp, for real objects given in
  // another frame (normally the world). Requests that came before their frame's camera pose
  // wait for it.
  void on_camera_tf(const foxglove::FrameTransforms& m, const bus::Sample& s) {
    if (!m.transforms()) return;
    for (const auto* t : *m.transforms()) {
      if (!t->child_frame_id() || !t->parent_frame_id()) continue;
      auto T = convert::pose(*t);
      if (!T) {
        n_.report_error("camera pose: " + T.error().message);
        continue;
      }
      const std::int64_t stamp = t->timestamp() ? convert::from_time(t->timestamp()) : s.stamp_ns();
      auto& h = camera_poses_[t->child_frame_id()->str()];
      h[stamp] = {t->parent_frame_id()->str(), *T};
      while (h.size() > 64) h.erase(h.begin());
    }
    serve_pending(false);
  }

  // T_camera_real of every real object for a frame; nullopt when a pose in another frame has
  // no camera pose of that stamp yet (`exact`), or none at all.
  using RealPoses = std::vector<std::pair<std::string, scene::Pose>>;  // T_camera_real by id
  std::optional<RealPoses> real_poses(std::int64_t stamp, bool exact, std::string* why) {
    RealPoses out;
    for (const auto& [id, mesh] : real_meshes_) {
      const SceneEntry& e = scene_.at(id);
      if (e.parent_frame.empty() || e.parent_frame == depth_frame_) {
        out.emplace_back(id, e.T_parent_object);
        continue;
      }
      auto h = camera_poses_.find(depth_frame_);
      auto it = h == camera_poses_.end() ? decltype(h->second.end()){} : h->second.upper_bound(stamp);
      if (h == camera_poses_.end() || it == h->second.begin()) {
        *why = "no pose of camera '" + depth_frame_ + "' in '" + e.parent_frame + "' yet";
        return std::nullopt;
      }
      --it;
      if (exact && it->first != stamp) {
        *why = "no pose of camera '" + depth_frame_ + "' for this frame";
        return std::nullopt;
      }
      if (it->second.first != e.parent_frame) {
        *why = "camera '" + depth_frame_ + "' has a pose in '" + it->second.first + "', object '" + id +
               "' in '" + e.parent_frame + "'";
        return std::nullopt;
      }
      out.emplace_back(id, it->second.second.inverse() * e.T_parent_object);
    }
    return out;
  }

  // Requests waiting for their frame's camera pose, served in order; with `force` (too many
  // waiting) the oldest goes with the latest earlier pose.
  void serve_pending(bool force) {
    while (!pending_.empty()) {
      const auto& [stamp, bytes] = pending_.front();
      std::string why;
      const bool last_resort = force && pending_.size() > max_pending_;
      auto reals = real_poses(stamp, !last_resort, &why);
      if (!reals) {
        if (!last_resort) return;
        n_.log().warn("placement for stamp {}: {}; using the latest earlier camera pose", stamp, why);
      }
      place(*flatbuffers::GetRoot<argraph::PlacementRequest>(bytes.data()), reals, why);
      pending_.pop_front();
    }
  }

  void on_depth(const foxglove::RawImage& m, const bus::Sample& s) {
    auto view = convert::image_view(m);
    if (!view) return n_.report_error("depth: " + view.error().message);
    if (view->type() != CV_32FC1) return n_.report_error("depth: expected encoding 32FC1 (metres)");
    depth_ = view->clone();
    depth_stamp_ns_ = s.stamp_ns();
    depth_frame_ = m.frame_id() ? m.frame_id()->str() : "camera";
    collider_.reset();
  }

  Result<std::vector<Vector3d>, std::string> points_for(const argraph::PlacementRequest& r,
                                                        pl::Mesh* mesh_out = nullptr) {
    SceneEntry e;
    if (r.box_size()) e.box_size_m = vec(*r.box_size());
    if (r.model_uri()) e.model_uri = r.model_uri()->str();
    if (e.box_size_m.minCoeff() <= 0 && e.model_uri.empty() && r.object_id()) {
      auto it = scene_.find(r.object_id()->str());
      if (it != scene_.end()) e = it->second;
    }
    auto built = mesh_of(e);
    if (!built) return fail(std::string("model"), built.error().message + " in the request nor in /scene/objects");
    pl::Mesh mesh = std::move(*built);
    if (mesh_out) *mesh_out = mesh;
    const pl::TestedPoints kind = r.points() == argraph::TestedPoints::ALL    ? pl::TestedPoints::kAllVertices
                              : r.points() == argraph::TestedPoints::HULL ? pl::TestedPoints::kConvexHull
                                                                          : pl::TestedPoints::kBoundingBox;
    auto p = pl::tested_points(mesh, kind);
    if (!p) return fail(std::string("points"), p.error().message);
    return *p;
  }

  void on_request(const argraph::PlacementRequest& r, const bus::Sample& sample) {
    if (collision_ == Collision::kDepth || r.action() != argraph::PlacementAction::DROP) return place(r, {}, "");
    // A drop against registered models needs the camera pose of the request's frame: it
    // waits (a copy of the verified message) when that pose has not come yet.
    std::string why;
    const std::int64_t stamp = std::int64_t(r.stamp_ns());
    auto reals = pending_.empty() ? real_poses(stamp, true, &why) : std::nullopt;
    if (reals) return place(r, reals, why);
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(sample.data().data());
    pending_.emplace_back(stamp, std::vector<std::uint8_t>(bytes, bytes + sample.data().size()));
    serve_pending(true);
  }

  // `reals`: the real objects' poses for a drop against models (nullopt: none, for `why`).
  void place(const argraph::PlacementRequest& r, const std::optional<RealPoses>& reals, const std::string& why) {
    const std::string id = r.object_id() ? r.object_id()->str() : "";
    request_stamp_ns_ = r.stamp_ns() ? std::int64_t(r.stamp_ns()) : depth_stamp_ns_;
    const bool need_depth = collision_ != Collision::kModel || r.action() == argraph::PlacementAction::MOVE;
    if (!camera_) return invalid(id, "no calibration received yet");
    if (need_depth && depth_.empty()) return invalid(id, "no depth map received yet");
    if (!r.start()) return invalid(id, "request has no start pose");
    if (need_depth && !collider_) {
      auto c = pl::DepthCollider::create(depth_, *camera_, dopt_);
      if (!c) return invalid(id, "depth: " + c.error().message);
      collider_.emplace(std::move(*c));
    }
    pl::Mesh mesh;
    auto points = points_for(r, &mesh);
    if (!points) return invalid(id, points.error().message);
    pl::PlacementOptions o;
    o.mode = r.mode() == argraph::PlacementMode::FAST ? pl::PlacementMode::kFast : pl::PlacementMode::kPaper;
    o.max_steps = static_cast<int>(std::min<std::uint32_t>(r.max_steps(), 1u << 30));
    o.check_support = check_support_;
    if (r.gravity() && vec(*r.gravity()).norm() > 0) o.gravity.direction = vec(*r.gravity());
    switch (r.gravity_frame()) {
      case argraph::GravityFrame::SCREEN: o.gravity.frame = pl::GravityFrame::kScreen; break;
      case argraph::GravityFrame::CAMERA: o.gravity.frame = pl::GravityFrame::kCamera; break;
      case argraph::GravityFrame::OBJECT: o.gravity.frame = pl::GravityFrame::kObject; break;
      default: return invalid(id, "world-frame gravity is not served in bus mode: send it in the camera frame");
    }
    const scene::Pose start = pose_of(*r.start());
    Result<pl::PlacementSummary, pl::PlacementError> s = fail(pl::PlacementError::kInvalidArgument, "");
    if (r.action() == argraph::PlacementAction::MOVE) {
      if (!r.motion()) return invalid(id, "MOVE without motion");
      const scene::Pose m = pose_of(*r.motion());
      s = pl::move_on_depth(*collider_, *points, start, m.translation(), Eigen::Quaterniond(m.linear()), o);
    } else if (collision_ == Collision::kDepth) {
      s = pl::drop_on_depth(*collider_, *points, start, o);
    } else {
      if (!reals) return invalid(id, why);
      auto models = pl::ModelCollider::create(mesh);
      if (!models) return invalid(id, "model collider: " + models.error().message);
      for (const auto& [real_id, T] : *reals) {
        if (auto a = models->add_real_object(real_id, real_meshes_.at(real_id), T); !a)
          return invalid(id, "real object '" + real_id + "': " + a.error().message);
      }
      s = collision_ == Collision::kModel ? pl::drop_on_models(*models, *camera_, *points, start, o)
                                          : pl::drop_on_depth_and_models(*collider_, *models, *points, start, o);
    }
    if (!s) return invalid(id, s.error().message);
    publish(id, *s);
  }

  void publish(const std::string& id, const pl::PlacementSummary& s) {
    const Eigen::Quaterniond q(s.T_camera_object.linear());
    const Vector3d t = s.T_camera_object.translation();
    const argraph::Transform pose(argraph::Vec3(t.x(), t.y(), t.z()), q.x(), q.y(), q.z(), q.w());
    std::vector<argraph::Vec3> contacts;
    for (const Vector3d& c : s.contacts_camera_m) contacts.emplace_back(c.x(), c.y(), c.z());
    // The pose goes out before the result, so that whoever waits for the result (the
    // scenario's frame barrier) knows the pose has been published.
    if (s.status != pl::PlacementStatus::kStartedInCollision) {  // else the object was not placed
    auto tf = tf_pub_.build_and_publish(request_stamp_ns_, [&](auto& b) {
      std::vector<flatbuffers::Offset<foxglove::FrameTransform>> v{
          convert::build_transform(b, s.T_camera_object, depth_frame_, id, request_stamp_ns_)};
      return foxglove::CreateFrameTransforms(b, b.CreateVector(v));
    });
    if (!tf) n_.report_error(tf.error().message);
    }
    auto r = result_pub_.build_and_publish(request_stamp_ns_, [&](auto& b) {
      return argraph::CreatePlacementResultDirect(b, std::uint64_t(request_stamp_ns_), id.c_str(),
                                                  status_msg(s.status), &pose, &contacts,
                                                  std::uint32_t(s.steps()), s.queries(), s.ms,
                                                  s.message.c_str());
    });
    if (!r) n_.report_error(r.error().message);
  }

  void invalid(const std::string& id, const std::string& why) {
    n_.report_error("placement request '" + id + "': " + why);
    auto r = result_pub_.build_and_publish(request_stamp_ns_, [&](auto& b) {
      return argraph::CreatePlacementResultDirect(b, std::uint64_t(std::max<std::int64_t>(0, request_stamp_ns_)),
                                                  id.c_str(), argraph::PlacementStatus::INVALID_REQUEST,
                                                  nullptr, nullptr, 0, 0, 0.0, why.c_str());
    });
    if (!r) n_.report_error(r.error().message);
  }

  node::Node& n_;
  pl::DepthColliderOptions dopt_;
  bool check_support_ = false;
  std::optional<pl::Pinhole> camera_;
  cv::Mat depth_;
  std::int64_t depth_stamp_ns_ = 0;
  std::string depth_frame_ = "camera";
  std::optional<pl::DepthCollider> collider_;
  std::map<std::string, SceneEntry> scene_;
  Collision collision_ = Collision::kDepth;
  std::size_t max_pending_ = 4;
  std::map<std::string, pl::Mesh> real_meshes_;
  std::map<std::string, std::map<std::int64_t, std::pair<std::string, scene::Pose>>> camera_poses_;
  std::deque<std::pair<std::int64_t, std::vector<std::uint8_t>>> pending_;
  std::int64_t request_stamp_ns_ = 0;
  node::Publisher<argraph::PlacementResult> result_pub_;
  node::Publisher<foxglove::FrameTransforms> tf_pub_;
};

}  // namespace

int run_bus(int argc, char** argv) {
  node::Params p;
  p.declare_string("calibration", "", "camera file; empty: use /stereo/calibration")
      .declare_bool("unknown_is_solid", false, "unknown depth is solid (default: free)")
      .declare_bool("off_image_is_solid", false, "off-image is solid (default: free)")
      .declare_bool("check_support", false, "tip objects whose centroid overhangs the support (paper: off)")
      .declare_string("collision", "depth",
                      "what the falling object hits: depth (the depth map), model (the registered "
                      "real objects of /scene/objects, FCL) or mixed (both)",
                      {"depth", "model", "mixed"})
      .declare_string("camera_tf_topic", "/tf",
                      "camera poses (child = the depth frame) for real objects given in the world")
      .declare_int("max_pending", 4, "drops held for their frame's camera pose at most", {1, 1000});
  auto started = node::start_node(argc, argv, "placement_solver", std::move(p),
                                  "Automatic placement of virtual objects on the depth map");
  if (!started.node) return started.exit_code;
  PlacementNode node(*started.node);
  if (!node.start()) return 1;
  return started.node->spin() ? 0 : 1;
}

}  // namespace argraph::placement_solver

#include "bus_mode.h"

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
};

class PlacementNode {
 public:
  explicit PlacementNode(node::Node& n) : n_(n) {
    dopt_.unknown_is_solid = n.params().get_bool("unknown_is_solid");
    dopt_.off_image_is_solid = n.params().get_bool("off_image_is_solid");
    check_support_ = n.params().get_bool("check_support");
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
        "/placement/request", [this](const argraph::PlacementRequest& m, const bus::Sample&) { on_request(m); });
    for (auto* r : {&objects, &depth, &request}) {
      if (!*r) return n_.log().error("{}", r->error().message), false;
    }
    bus::TopicOptions t;
    t.slot_bytes = 64 << 10;
    auto result = n_.advertise<argraph::PlacementResult>("/placement/result", t);
    auto tf = n_.advertise<foxglove::FrameTransforms>("/tf", t);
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
      scene_[o->id()->str()] = e;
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

  Result<std::vector<Vector3d>, std::string> points_for(const argraph::PlacementRequest& r) {
    SceneEntry e;
    if (r.box_size()) e.box_size_m = vec(*r.box_size());
    if (r.model_uri()) e.model_uri = r.model_uri()->str();
    if (e.box_size_m.minCoeff() <= 0 && e.model_uri.empty() && r.object_id()) {
      auto it = scene_.find(r.object_id()->str());
      if (it != scene_.end()) e = it->second;
    }
    pl::Mesh mesh;
    if (e.box_size_m.minCoeff() > 0) {
      mesh = pl::make_box_mesh(e.box_size_m);
    } else if (!e.model_uri.empty()) {
      auto m = pl::load_mesh(e.model_uri);
      if (!m) return fail(std::string("model"), m.error().message);
      mesh = std::move(*m);
    } else {
      return fail(std::string("model"), "no box_size or model_uri in the request nor in /scene/objects");
    }
    const pl::TestedPoints kind = r.points() == argraph::TestedPoints::ALL    ? pl::TestedPoints::kAllVertices
                              : r.points() == argraph::TestedPoints::HULL ? pl::TestedPoints::kConvexHull
                                                                          : pl::TestedPoints::kBoundingBox;
    auto p = pl::tested_points(mesh, kind);
    if (!p) return fail(std::string("points"), p.error().message);
    return *p;
  }

  void on_request(const argraph::PlacementRequest& r) {
    const std::string id = r.object_id() ? r.object_id()->str() : "";
    if (depth_.empty() || !camera_) return invalid(id, "no depth map or calibration received yet");
    if (!r.start()) return invalid(id, "request has no start pose");
    if (!collider_) {
      auto c = pl::DepthCollider::create(depth_, *camera_, dopt_);
      if (!c) return invalid(id, "depth: " + c.error().message);
      collider_.emplace(std::move(*c));
    }
    auto points = points_for(r);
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
    } else {
      s = pl::drop_on_depth(*collider_, *points, start, o);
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
    auto tf = tf_pub_.build_and_publish(depth_stamp_ns_, [&](auto& b) {
      std::vector<flatbuffers::Offset<foxglove::FrameTransform>> v{
          convert::build_transform(b, s.T_camera_object, depth_frame_, id, depth_stamp_ns_)};
      return foxglove::CreateFrameTransforms(b, b.CreateVector(v));
    });
    if (!tf) n_.report_error(tf.error().message);
    }
    auto r = result_pub_.build_and_publish(depth_stamp_ns_, [&](auto& b) {
      return argraph::CreatePlacementResultDirect(b, std::uint64_t(depth_stamp_ns_), id.c_str(),
                                                  status_msg(s.status), &pose, &contacts,
                                                  std::uint32_t(s.steps()), s.queries(), s.ms,
                                                  s.message.c_str());
    });
    if (!r) n_.report_error(r.error().message);
  }

  void invalid(const std::string& id, const std::string& why) {
    n_.report_error("placement request '" + id + "': " + why);
    auto r = result_pub_.build_and_publish(depth_stamp_ns_, [&](auto& b) {
      return argraph::CreatePlacementResultDirect(b, std::uint64_t(std::max<std::int64_t>(0, depth_stamp_ns_)),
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
  node::Publisher<argraph::PlacementResult> result_pub_;
  node::Publisher<foxglove::FrameTransforms> tf_pub_;
};

}  // namespace

int run_bus(int argc, char** argv) {
  node::Params p;
  p.declare_string("calibration", "", "camera file; empty: use /stereo/calibration")
      .declare_bool("unknown_is_solid", false, "unknown depth is solid (default: free)")
      .declare_bool("off_image_is_solid", false, "off-image is solid (default: free)")
      .declare_bool("check_support", false, "tip objects whose centroid overhangs the support (paper: off)");
  auto started = node::start_node(argc, argv, "placement_solver", std::move(p),
                                  "Automatic placement of virtual objects on the depth map");
  if (!started.node) return started.exit_code;
  PlacementNode node(*started.node);
  if (!node.start()) return 1;
  return started.node->spin() ? 0 : 1;
}

}  // namespace argraph::placement_solver

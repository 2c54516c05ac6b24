// scenario: the experiment's script. Publishes the scene file's objects latched on
// /scene/objects (argraph.SceneObjects) and, for every message on the trigger topic (by
// default each new depth map), one argraph.PlacementRequest per object marked `drop: true`,
// so that virtual objects fall onto the real surfaces of the current view.
//
// Frame barrier: the left image of a frame is held until the placement results of that
// frame's requests are in, then republished on `image_out` (default /scenario/image). A
// renderer fed from there draws each frame with its own depth map and resting poses, which
// makes lockstep replays reproduce every composite exactly. `wait_for` names more topics
// (e.g. /stereo/mesh for mesh occlusion) whose message of the same capture stamp must have
// come before the image goes out; an image still waiting when `max_held` newer frames are
// held is released anyway, with a warning that names what it lacked.
#include <map>
#include <set>

#include <argraph/msgs/PlacementRequest_generated.h>
#include <argraph/msgs/PlacementResult_generated.h>
#include <argraph/msgs/RawImage_generated.h>
#include <argraph/msgs/SceneObjects_generated.h>
#include <argraph/node/start.h>
#include <argraph/scene/scene_file.h>
#include <spdlog/spdlog.h>

using namespace argraph;

namespace {
argraph::Transform to_msg(const scene::Pose& T) {
  const Eigen::Quaterniond q(T.rotation());
  const Eigen::Vector3d t = T.translation();
  return argraph::Transform(argraph::Vec3(t.x(), t.y(), t.z()), q.x(), q.y(), q.z(), q.w());
}

argraph::OcclusionMode occlusion_of(const std::string& s) {
  if (s == "none") return argraph::OcclusionMode::NONE;
  if (s == "model") return argraph::OcclusionMode::MODEL;
  if (s == "zbuffer") return argraph::OcclusionMode::ZBUFFER;
  if (s == "mesh") return argraph::OcclusionMode::MESH;
  if (s == "mixed") return argraph::OcclusionMode::MIXED;
  return argraph::OcclusionMode::DEFAULT;
}
}  // namespace

int main(int argc, char** argv) {
  node::Params params;
  params.declare_string("scene", "", "scene file (format argraph.scene/1)");
  params.declare_string("camera_frame", "camera_left", "frame of poses given in the camera frame");
  params.declare_string("trigger", "/stereo/depth", "each message here re-sends the drop requests");
  params.declare_int("max_steps", 20000, "step budget of each placement", {1, 1e7});
  params.declare_string("image_in", "/camera/left/image", "images to hold back (empty: no barrier)");
  params.declare_string("image_out", "/scenario/image", "where held images are republished");
  params.declare_string_list("wait_for", {}, "topics whose message of a frame's stamp must "
                             "come before its image is released (e.g. /stereo/mesh)");
  params.declare_int("max_held", 4, "images held at most; the oldest then goes out as is",
                     {1, 1000});
  auto started = node::start_node(argc, argv, "scenario", std::move(params),
                                  "Publishes the scene's objects and placement requests");
  if (!started.node) return started.exit_code;
  node::Node& n = *started.node;
  auto scene = scene::read_scene(n.params().get_string("scene"));
  if (!scene) return n.log().error("{}", scene.error().message), 2;

  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 256 << 10;
  auto objects_pub = n.advertise<argraph::SceneObjects>("/scene/objects", latched);
  auto request_pub = n.advertise<argraph::PlacementRequest>("/placement/request");
  if (!objects_pub || !request_pub) return n.log().error("cannot open the scene topics"), 1;

  const std::string camera_frame = n.params().get_string("camera_frame");
  auto r = objects_pub->build_and_publish(n.now_ns(), [&](flatbuffers::FlatBufferBuilder& b) {
    std::vector<flatbuffers::Offset<argraph::SceneObject>> objs;
    for (const auto& o : scene->objects) {
      const argraph::Vec3 box(o.box_m[0], o.box_m[1], o.box_m[2]);
      const argraph::Transform pose = to_msg(o.T_parent_object);
      const std::vector<float> color(o.color_rgba.begin(), o.color_rgba.end());
      objs.push_back(argraph::CreateSceneObjectDirect(
          b, o.id.c_str(), o.real ? argraph::ObjectRole::REAL : argraph::ObjectRole::VIRTUAL,
          o.model.c_str(), &box, &pose, o.parent == "world" ? "world" : camera_frame.c_str(), &color,
          occlusion_of(o.occlusion)));
    }
    return argraph::CreateSceneObjectsDirect(b, n.now_ns(), &objs);
  });
  if (!r) return n.log().error("{}", r.error().message), 1;
  n.log().info("published {} objects on /scene/objects", scene->objects.size());

  const std::uint32_t max_steps = std::uint32_t(n.params().get_int("max_steps"));
  int drops = 0;
  for (const auto& o : scene->objects) drops += (o.drop && !o.real) ? 1 : 0;

  // The frame barrier: held images by capture stamp, results still awaited per stamp, and
  // the stamps seen on each wait_for topic.
  std::map<std::int64_t, std::vector<std::byte>> held;
  std::map<std::int64_t, int> awaited;
  const std::vector<std::string> wait_for = n.params().get_string_list("wait_for");
  std::vector<std::set<std::int64_t>> seen(wait_for.size());
  std::set<std::int64_t> triggered;  // stamps whose drop requests went out
  const std::string trigger = n.params().get_string("trigger");
  const std::size_t max_held = std::size_t(n.params().get_int("max_held"));
  node::RawPublisher image_pub;
  auto missing = [&](std::int64_t stamp) {
    std::string out;
    if (drops && !triggered.count(stamp)) out += " " + trigger;
    if (awaited.count(stamp)) out += " placement results";
    for (std::size_t i = 0; i < wait_for.size(); ++i) {
      if (!seen[i].count(stamp)) out += " " + wait_for[i];
    }
    return out;
  };
  auto publish = [&](std::map<std::int64_t, std::vector<std::byte>>::iterator it) {
    const std::int64_t stamp = it->first;
    if (!image_pub.valid()) {
      bus::TopicOptions t;
      t.slot_bytes = it->second.size() + (64 << 10);
      auto p = n.advertise<foxglove::RawImage>(n.params().get_string("image_out"), t);
      if (!p) return n.report_error(p.error().message);
      image_pub = std::move(*p);
    }
    if (auto r = image_pub.publish_bytes(it->second, stamp); !r) n.report_error(r.error().message);
    // Older frames that never completed go too, and what was waited for them is forgotten.
    held.erase(held.begin(), std::next(it));
    awaited.erase(awaited.begin(), awaited.upper_bound(stamp));
    triggered.erase(triggered.begin(), triggered.upper_bound(stamp));
    for (auto& s : seen) s.erase(s.begin(), s.upper_bound(stamp));
  };
  auto remember = [](std::set<std::int64_t>& stamps, std::int64_t stamp) {
    stamps.insert(stamp);
    if (stamps.size() > 64) stamps.erase(stamps.begin());  // no image ever came for those
  };
  auto release = [&](std::int64_t stamp) {
    auto it = held.find(stamp);
    if (it != held.end() && missing(stamp).empty()) publish(it);
    while (held.size() > max_held) {
      n.log().warn("releasing the image of stamp {} without{}", held.begin()->first,
                   missing(held.begin()->first));
      publish(held.begin());
    }
  };
  std::vector<node::Subscription> barrier;
  if (!n.params().get_string("image_in").empty()) {
    auto img = n.subscribe_raw(n.params().get_string("image_in"), bus::TypeId{},
                               [&](const bus::Sample& s) {
                                 held[s.stamp_ns()].assign(s.data().begin(), s.data().end());
                                 release(s.stamp_ns());
                               });
    auto res = n.subscribe<argraph::PlacementResult>(
        "/placement/result", [&](const argraph::PlacementResult& r, const bus::Sample&) {
          const auto stamp = std::int64_t(r.stamp_ns());
          auto it = awaited.find(stamp);
          if (it == awaited.end()) return;
          if (--it->second == 0) {
            awaited.erase(it);
            release(stamp);
          }
        });
    if (!img || !res) return n.log().error("cannot subscribe the barrier topics"), 1;
    barrier.push_back(std::move(*img));
    barrier.push_back(std::move(*res));
    for (std::size_t i = 0; i < wait_for.size(); ++i) {
      auto w = n.subscribe_raw(wait_for[i], bus::TypeId{}, [&, i](const bus::Sample& s) {
        if (!held.empty() && s.stamp_ns() < held.begin()->first) return;  // already gone
        remember(seen[i], s.stamp_ns());
        release(s.stamp_ns());
      });
      if (!w) return n.log().error("cannot subscribe {}: {}", wait_for[i], w.error().message), 1;
      barrier.push_back(std::move(*w));
    }
  }

  auto sub = n.subscribe_raw(
      trigger, bus::TypeId{}, [&](const bus::Sample& s) {
        if (drops) awaited[s.stamp_ns()] = drops;
        remember(triggered, s.stamp_ns());
        for (const auto& o : scene->objects) {
          if (!o.drop || o.real) continue;
          auto sent = request_pub->build_and_publish(s.stamp_ns(), [&](auto& b) {
            const argraph::Vec3 box(o.box_m[0], o.box_m[1], o.box_m[2]);
            const argraph::Transform start = to_msg(o.T_parent_object);
            const argraph::Transform identity(argraph::Vec3(0, 0, 0), 0, 0, 0, 1);
            const argraph::Vec3 down(0, 1, 0);
            return argraph::CreatePlacementRequestDirect(
                b, std::uint64_t(s.stamp_ns()), o.id.c_str(), &box, o.model.c_str(), &start,
                argraph::PlacementAction::DROP, &identity, argraph::GravityFrame::SCREEN, &down,
                o.placement == "fast" ? argraph::PlacementMode::FAST : argraph::PlacementMode::PAPER,
                argraph::TestedPoints::BBOX, max_steps);
          });
          if (!sent) n.report_error(sent.error().message);
        }
      });
  if (!sub) return n.log().error("{}", sub.error().message), 1;
  return n.spin() ? 0 : 1;
}

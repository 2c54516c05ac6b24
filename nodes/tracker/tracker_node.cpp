#include "tracker_node.h"

#include <deque>
#include <memory>
#include <string>

#include <spdlog/spdlog.h>
#include <opencv2/imgproc.hpp>

#include <argraph/calib/point_files.h>

#include <argraph/convert/convert.h>
#include <argraph/msgs/FrameTransforms_generated.h>
#include <argraph/msgs/MarkerDetections_generated.h>
#include <argraph/msgs/RawImage_generated.h>
#include <argraph/msgs/SceneObjects_generated.h>
#include <argraph/scene/camera_model.h>
#include <argraph/track/hybrid_tracker.h>
#include "external_poses.h"

namespace argraph::tracker {

void declare_params(node::Params& p) {
  p.declare_string("markers", "",
                   "marker scene file (YAML: dictionary, objects with poses in world); empty: no "
                   "image tracking");
  p.declare_string(
      "external_poses", "",
      "recording of an external 6-DOF tracker, replayed on /tf at its recorded timing: a CSV "
      "(stamp_ns,child_frame,x,y,z,qx,qy,qz,qw; T_world_child) or an MCAP file of "
      "foxglove.FrameTransforms / FrameTransform messages (parent and child frames as recorded)");
  p.declare_string("external_topic", "",
                   "MCAP external_poses: the topic to replay; empty: every transform channel");
  p.declare_string("calibration", "", "camera file; empty: take the latched calibration topic");
  p.declare_string("image", "/camera/left/image", "input images (foxglove.RawImage, 8-bit)");
  p.declare_string("calibration_topic", "/camera/left/calibration", "camera calibration topic");
  p.declare_string("world_frame", "world", "parent frame of the published camera pose");
  p.declare_string("camera_frame", "", "child frame; empty: the image's frame_id");
  p.declare_bool("publish_objects", false,
                 "publish the scene's boards as real objects on /scene/objects");
  p.declare_int("threshold_window_min_px", 3, "detector adaptive-threshold windows: smallest",
                {3, 201});
  p.declare_int("threshold_window_max_px", 23, "largest (one window = one pass, about 3x faster)",
                {3, 201});
  p.declare_int("threshold_window_step_px", 10, "step between windows", {1, 200});
  p.declare_double("ransac_threshold_px", 2.0, "RANSAC inlier threshold", {0.1, 100});
  p.declare_double("prior_max_rms_px", 1.5,
                   "refine from the previous pose while its RMS stays below this; 0: never",
                   {0, 100});
  p.declare_bool("features", false,
                 "carry on from natural features (libs/track) when the markers are out of view: "
                 "marker poses with a "
                 "depth map become keyframes; /markers says which source each pose came from");
  p.declare_string("depth_topic", "/stereo/depth",
                   "features: depth maps aligned to `image` (foxglove.RawImage 32FC1, metres, same "
                   "stamp as the image)");
  p.declare_double("keyframe_distance_m", 0.05,
                   "features: a new keyframe when every keyframe is farther than this",
                   {0.001, 100});
  p.declare_double("keyframe_angle_deg", 5.0, "... or turned more than this", {0.1, 180});
  p.declare_int("max_keyframes", 50, "features: keyframes kept at most", {1, 10000});
  p.declare_int(
      "blend_frames", 10,
      "features: frames over which a source switch glides onto the new source; 0: at once",
      {0, 1000});
  p.declare_double("min_marker_quality", 0.3,
                   "features: marker poses below this quality are not used", {0, 1});
  p.declare_int("feature_keypoints", track::TrackerOptions{}.max_keypoints,
                "features: ORB keypoints per image (fewer: faster, a little less accurate)",
                {10, 100000});
  p.declare_string("feature_index", "hierarchical",
                   "features: FLANN index of the keyframe descriptors: hierarchical (the same "
                   "poses on every run, "
                   "for lockstep replays) or lsh (faster; its hash masks differ from run to run)");
}

namespace {

argraph::Transform to_msg(const scene::Pose& T) {
  const Eigen::Quaterniond q(T.rotation());
  const Eigen::Vector3d t = T.translation();
  return argraph::Transform(argraph::Vec3(t.x(), t.y(), t.z()), q.x(), q.y(), q.z(), q.w());
}

struct State {
  node::Node* n = nullptr;
  calib::MarkerScene scene;
  calib::MarkerTrackerOptions options;
  std::optional<calib::MarkerTracker> tracker;
  node::Publisher<argraph::MarkerDetections> markers_pub;
  node::Publisher<foxglove::FrameTransforms> tf_pub;
  node::Publisher<argraph::SceneObjects> objects_pub;
  std::vector<node::Subscription> subs;
  // External tracker replay.
  std::vector<calib::StampedPose> external;
  size_t next_external = 0;
  std::int64_t replay_start_ns = -1;
  node::Timer replay_timer;

  // Publishes every external reading that is due: live, at its offset from the first reading
  // after the node started (stamped now); on the replay clock, when the clock passes it.
  void replay_due() {
    const std::int64_t now = n->now_ns();
    if (replay_start_ns < 0) replay_start_ns = now;
    while (next_external < external.size()) {
      const auto& e = external[next_external];
      const std::int64_t due = n->use_sim_time()
                                   ? e.stamp_ns
                                   : replay_start_ns + (e.stamp_ns - external.front().stamp_ns);
      if (due > now) break;
      auto t = tf_pub.build_and_publish(due, [&](flatbuffers::FlatBufferBuilder& b) {
        std::vector<flatbuffers::Offset<foxglove::FrameTransform>> tfs = {convert::build_transform(
            b, e.T_world_child, e.parent_frame.empty() ? world_frame : e.parent_frame,
            e.child_frame, due)};
        return foxglove::CreateFrameTransformsDirect(b, &tfs);
      });
      if (!t) n->report_error("/tf: " + t.error().message);
      ++next_external;
    }
    if (next_external == external.size()) {
      n->log().info("external tracker recording replayed ({} readings)", external.size());
      replay_timer.cancel();
    }
  }
  std::string world_frame, camera_frame;

  std::optional<scene::CameraModel> camera;
  // Natural-feature tracking (features = true).
  bool use_features = false;
  track::HybridOptions hybrid_options;
  std::optional<track::HybridTracker> hybrid;
  struct Depth {
    std::int64_t stamp_ns;
    cv::Mat depth_m;
  };
  std::deque<Depth> depths;  // the latest few depth maps, by stamp
  struct Pending {           // a marker-posed image waiting for its depth map
    std::int64_t stamp_ns;
    cv::Mat gray;
    scene::Pose T_world_camera;
  };
  std::deque<Pending> pending;
  static constexpr std::size_t kKeep = 4;

  void on_depth(const foxglove::RawImage& msg, const bus::Sample& sample) {
    auto view = convert::image_view(msg);
    if (!view) return n->report_error("depth: " + view.error().message);
    if (view->type() != CV_32FC1)
      return n->report_error("depth: expected encoding 32FC1, got " + msg.encoding()->str());
    const std::int64_t stamp = sample.stamp_ns();
    for (auto it = pending.begin(); it != pending.end(); ++it) {
      if (it->stamp_ns != stamp) continue;
      if (hybrid) {
        auto k = hybrid->add_keyframe(it->gray, *view, it->T_world_camera);
        if (!k) n->report_error("keyframe: " + k.error().message);
      }
      pending.erase(it);
      return;
    }
    depths.push_back({stamp, view->clone()});
    while (depths.size() > kKeep) depths.pop_front();
  }
  cv::Mat depth_at(std::int64_t stamp) const {
    for (const auto& d : depths)
      if (d.stamp_ns == stamp) return d.depth_m;
    return {};
  }

  bool set_camera(const scene::CameraModel& cam) {
    // A latched calibration arrives again on every reconnect: keep the tracker (and its
    // previous pose) when nothing changed.
    if (tracker && camera && camera->K == cam.K && camera->D == cam.D &&
        camera->width_px == cam.width_px && camera->height_px == cam.height_px)
      return true;
    camera = cam;
    auto t = calib::MarkerTracker::create(scene, cam, options);
    if (!t) {
      n->report_error("tracker: " + t.error().message);
      return false;
    }
    tracker.emplace(std::move(*t));
    if (use_features) {
      auto h = track::HybridTracker::create(cam, hybrid_options);
      if (!h) {
        n->report_error("features: " + h.error().message);
        return false;
      }
      hybrid.emplace(std::move(*h));
      pending.clear();
    }
    n->log().info("tracking with camera {}x{} fx {:.1f}{}", cam.width_px, cam.height_px, cam.fx(),
                  use_features ? ", markers then natural features" : "");
    return true;
  }

  void on_image(const foxglove::RawImage& msg, const bus::Sample& sample) {
    if (!tracker) return;  // no calibration yet
    auto view = convert::image_view(msg);
    if (!view) return n->report_error("image: " + view.error().message);
    cv::Mat img = *view;
    if (img.type() == CV_8UC4) cv::cvtColor(*view, img, cv::COLOR_BGRA2GRAY);
    if (img.depth() != CV_8U)
      return n->report_error("image: expected an 8-bit encoding, got " + msg.encoding()->str());
    const std::int64_t stamp = sample.stamp_ns();
    const std::string frame =
        camera_frame.empty() && msg.frame_id() ? msg.frame_id()->str() : camera_frame;
    auto est = tracker->estimate(img);
    std::vector<calib::MarkerDetection> seen;
    if (est) {
      seen = est->markers;
    } else if (auto d = tracker->detect(img)) {
      seen = *d;
    }
    if (!est && est.error().code != calib::Error::kBoardNotFound)
      n->report_error("pose: " + est.error().message);
    // The pose of this frame: the markers', or with features on, the hybrid tracker's.
    std::optional<scene::Pose> T_world_camera;
    argraph::PoseSource source = argraph::PoseSource::NONE;
    float rms = -1, quality = 0;
    int points = 0;
    if (est) {
      T_world_camera = est->T_camera_world.inverse();
      source = argraph::PoseSource::MARKERS;
      rms = float(est->rms_px);
      quality = float(est->quality);
      points = est->num_points;
    }
    if (hybrid) {
      std::optional<track::MarkerPose> mp;
      if (est) mp = track::MarkerPose{*T_world_camera, est->quality, est->rms_px, est->num_points};
      const cv::Mat depth = est ? depth_at(stamp) : cv::Mat();
      auto h = hybrid->update(img, mp, depth);
      if (h) {
        T_world_camera = h->T_world_camera;
        source = h->source == track::PoseSource::kMarker ? argraph::PoseSource::MARKERS
                                                         : argraph::PoseSource::FEATURES;
        rms = float(h->rms_px);
        quality = float(h->quality);
        points = h->points;
        if (h->keyframe_added)
          n->log().debug("keyframe {} at frame {}", hybrid->keyframes(), stamp);
      } else {
        T_world_camera.reset();
        source = argraph::PoseSource::NONE;
        if (h.error().code != track::TrackError::kTooFewMatches)
          n->report_error("features: " + h.error().message);
      }
      if (est && depth.empty() && hybrid->keyframes() < hybrid_options.max_keyframes) {
        // Its depth map may still be on its way: keep the image for a keyframe until then.
        pending.push_back({stamp, img.clone(), est->T_camera_world.inverse()});
        while (pending.size() > kKeep) pending.pop_front();
      }
    }
    // /tf before /markers: a node that waits for the frame's /markers (the scenario's frame
    // barrier) then also has its camera pose.
    if (T_world_camera) {
      auto t = tf_pub.build_and_publish(stamp, [&](flatbuffers::FlatBufferBuilder& b) {
        std::vector<flatbuffers::Offset<foxglove::FrameTransform>> tfs = {
            convert::build_transform(b, *T_world_camera, world_frame, frame, stamp)};
        // Moving objects (the pointer, tracked objects) and pointer tips, seen with the markers.
        if (est) {
          for (const auto& o : est->objects) {
            tfs.push_back(
                convert::build_transform(b, o.T_world_object, world_frame, o.name, stamp));
            if (o.p_world_tip_m) {
              scene::Pose T_world_tip = o.T_world_object;
              T_world_tip.translation() = *o.p_world_tip_m;
              tfs.push_back(
                  convert::build_transform(b, T_world_tip, world_frame, o.name + "_tip", stamp));
            }
          }
        }
        return foxglove::CreateFrameTransformsDirect(b, &tfs);
      });
      if (!t) n->report_error("/tf: " + t.error().message);
    }
    auto r = markers_pub.build_and_publish(stamp, [&](flatbuffers::FlatBufferBuilder& b) {
      std::vector<argraph::MarkerCorners> corners;
      for (const auto& m : seen) {
        const auto& c = m.corners_px;
        corners.emplace_back(m.id, float(c[0].x()), float(c[0].y()), float(c[1].x()),
                             float(c[1].y()), float(c[2].x()), float(c[2].y()), float(c[3].x()),
                             float(c[3].y()));
      }
      return argraph::CreateMarkerDetectionsDirect(
          b, std::uint64_t(stamp), frame.c_str(), scene.dictionary.c_str(), &corners,
          bool(T_world_camera), rms, quality, points, source);
    });
    if (!r) n->report_error("/markers: " + r.error().message);
  }

  void publish_objects() {
    auto r = objects_pub.build_and_publish(n->now_ns(), [&](flatbuffers::FlatBufferBuilder& b) {
      std::vector<flatbuffers::Offset<argraph::SceneObject>> objs;
      for (const auto& o : scene.objects) {
        if (o.moving) continue;  // tracked on /tf, not a static real object
        // A thin box over the printed area, centred on it (object frames: see markers.h).
        double w = o.size_m, h = o.size_m;
        scene::Pose centre = scene::Pose::Identity();
        if (o.kind == calib::MarkerObjectKind::kGridBoard) {
          w = o.markers_x * (o.marker_m + o.separation_m) - o.separation_m;
          h = o.markers_y * (o.marker_m + o.separation_m) - o.separation_m;
          centre.translation() = Eigen::Vector3d(w / 2, h / 2, 0);
        } else if (o.kind == calib::MarkerObjectKind::kChessboard) {
          w = (o.cols + 1) * o.square_m;
          h = (o.rows + 1) * o.square_m;
          centre.translation() =
              Eigen::Vector3d((o.cols - 1) * o.square_m / 2, (o.rows - 1) * o.square_m / 2, 0);
        } else if (o.kind == calib::MarkerObjectKind::kCharuco) {
          w = o.squares_x * o.square_m;
          h = o.squares_y * o.square_m;
          centre.translation() = Eigen::Vector3d(w / 2, h / 2, 0);
        }
        const argraph::Vec3 box(w, h, 0.002);
        const argraph::Transform pose = to_msg(o.T_world_object * centre);
        const std::vector<float> color = {1, 1, 1, 1};
        objs.push_back(argraph::CreateSceneObjectDirect(
            b, o.name.c_str(), argraph::ObjectRole::REAL, "", &box, &pose, world_frame.c_str(),
            &color, argraph::OcclusionMode::DEFAULT));
      }
      return argraph::CreateSceneObjectsDirect(b, std::uint64_t(n->now_ns()), &objs);
    });
    if (!r) n->report_error("/scene/objects: " + r.error().message);
  }
};

}  // namespace

std::shared_ptr<void> start(node::Node& n) {
  auto st = std::make_shared<State>();
  st->n = &n;
  const auto& p = n.params();
  const std::string markers_file = p.get_string("markers"),
                    external_file = p.get_string("external_poses");
  if (markers_file.empty() && external_file.empty())
    return n.log().error("set markers (a marker scene file) and/or external_poses (a tracker CSV)"),
           nullptr;
  st->options.registration.ransac_threshold_px = p.get_double("ransac_threshold_px");
  st->options.prior_max_rms_px = p.get_double("prior_max_rms_px");
  st->options.threshold_window_min_px = int(p.get_int("threshold_window_min_px"));
  st->options.threshold_window_max_px = int(p.get_int("threshold_window_max_px"));
  st->options.threshold_window_step_px = int(p.get_int("threshold_window_step_px"));
  st->world_frame = p.get_string("world_frame");
  st->use_features = p.get_bool("features");
  st->hybrid_options.keyframe_distance_m = p.get_double("keyframe_distance_m");
  st->hybrid_options.keyframe_angle_deg = p.get_double("keyframe_angle_deg");
  st->hybrid_options.max_keyframes = int(p.get_int("max_keyframes"));
  st->hybrid_options.blend_frames = int(p.get_int("blend_frames"));
  st->hybrid_options.min_marker_quality = p.get_double("min_marker_quality");
  st->hybrid_options.features.max_keypoints = int(p.get_int("feature_keypoints"));
  const std::string index = p.get_string("feature_index");
  if (index != "hierarchical" && index != "lsh")
    return n.log().error("feature_index '{}': expected hierarchical or lsh", index), nullptr;
  st->hybrid_options.features.index =
      index == "lsh" ? track::FeatureIndex::kLsh : track::FeatureIndex::kHierarchical;
  if (std::string why; st->use_features && !st->hybrid_options.IsValid(&why))
    return n.log().error("features: {}", why), nullptr;
  st->camera_frame = p.get_string("camera_frame");

  auto markers_pub = n.advertise<argraph::MarkerDetections>("/markers");
  auto tf_pub = n.advertise<foxglove::FrameTransforms>("/tf");
  if (!markers_pub || !tf_pub) return n.log().error("cannot open /markers or /tf"), nullptr;
  st->markers_pub = std::move(*markers_pub);
  st->tf_pub = std::move(*tf_pub);
  if (!external_file.empty()) {
    auto ext = read_external_poses(external_file, p.get_string("external_topic"));
    if (!ext) return n.log().error("external_poses: {}", ext.error().message), nullptr;
    for (const auto& w : ext->warnings) n.log().warn("external_poses {}: {}", external_file, w);
    n.log().info("external_poses {}: {} readings to replay", external_file, ext->poses.size());
    st->external = std::move(ext->poses);
    if (!st->external.empty())
      st->replay_timer =
          n.create_timer(std::chrono::milliseconds(1), [self = st.get()] { self->replay_due(); });
  }
  if (markers_file.empty()) return st;  // external poses only
  auto scene = calib::load_marker_scene(markers_file);
  if (!scene) return n.log().error("markers: {}", scene.error().message), nullptr;
  st->scene = *scene;
  if (p.get_bool("publish_objects")) {
    bus::TopicOptions latched;
    latched.history_depth = 1;
    latched.slot_bytes = 256 << 10;
    auto op = n.advertise<argraph::SceneObjects>("/scene/objects", latched);
    if (!op) return n.log().error("cannot open /scene/objects: {}", op.error().message), nullptr;
    st->objects_pub = std::move(*op);
    st->publish_objects();
  }

  const std::string file = p.get_string("calibration");
  if (!file.empty()) {
    auto cam = scene::read_camera_model(file);
    if (!cam) return n.log().error("{}", cam.error().message), nullptr;
    if (!st->set_camera(*cam)) return nullptr;
  } else {
    node::SubscribeOptions latched;
    latched.bus.history = 1;
    auto sub = n.subscribe<foxglove::CameraCalibration>(
        p.get_string("calibration_topic"),
        [self = st.get()](const foxglove::CameraCalibration& m, const bus::Sample&) {
          auto cam = convert::camera_model(m);
          if (!cam) return self->n->report_error("calibration: " + cam.error().message);
          self->set_camera(*cam);
        },
        latched);
    if (!sub) return n.log().error("{}", sub.error().message), nullptr;
    st->subs.push_back(std::move(*sub));
  }
  if (st->use_features) {
    auto dsub = n.subscribe<foxglove::RawImage>(
        p.get_string("depth_topic"),
        [self = st.get()](const foxglove::RawImage& m, const bus::Sample& s) {
          self->on_depth(m, s);
        });
    if (!dsub) return n.log().error("{}", dsub.error().message), nullptr;
    st->subs.push_back(std::move(*dsub));
  }
  auto sub = n.subscribe<foxglove::RawImage>(
      p.get_string("image"), [self = st.get()](const foxglove::RawImage& m, const bus::Sample& s) {
        self->on_image(m, s);
      });
  if (!sub) return n.log().error("{}", sub.error().message), nullptr;
  st->subs.push_back(std::move(*sub));
  return st;
}

}  // namespace argraph::tracker

#include "frame_publisher.h"

#include <argraph/convert/convert.h>
#include <spdlog/spdlog.h>

#include <thread>

namespace argraph::grabber {

namespace {
const char* image_topic(int view) {
  static const char* topics[] = {"/camera/left/image", "/camera/right/image", "/truth/depth"};
  return view < 3 ? topics[view] : "/camera/extra/image";
}
}  // namespace

FramePublisher::FramePublisher(node::Node& node, std::string encoding,
                               std::vector<std::string> frame_ids,
                               std::chrono::milliseconds wait_for_subscribers)
    : node_(node), wait_(wait_for_subscribers), encoding_(std::move(encoding)),
      frame_ids_(std::move(frame_ids)) {}

void FramePublisher::await_subscriber(const node::RawPublisher& pub) {
  const auto deadline = std::chrono::steady_clock::now() + wait_;
  while (pub.subscriber_count() == 0 && node_.ok() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

bool FramePublisher::publish_calibration(int view, scene::CameraModel model) {
  model.frame_id = frame_ids_[std::min<std::size_t>(view, frame_ids_.size() - 1)];
  bus::TopicOptions latched;
  latched.history_depth = 1;
  latched.slot_bytes = 64 << 10;
  auto pub = node_.advertise<foxglove::CameraCalibration>(
      view == 0 ? "/camera/left/calibration" : "/camera/right/calibration", latched);
  if (!pub) return node_.report_error(pub.error().message), false;
  await_subscriber(*pub);
  auto r = pub->build_and_publish(node_.now_ns(), [&](auto& b) {
    return convert::build_calibration(b, model, node_.now_ns());
  });
  if (!r) return node_.report_error(r.error().message), false;
  calibrations_.push_back(std::move(*pub));
  return true;
}

bool FramePublisher::publish_view(int v, const camera::FrameView& f) {
  const bool is_float = f.encoding == "32FC1";
  const std::string enc = (encoding_ == "raw" || is_float) ? f.encoding : encoding_;
  const std::size_t step = std::size_t(f.width_px) * camera::bytes_per_pixel(enc);
  if (images_.size() <= std::size_t(v)) images_.resize(v + 1);
  if (!images_[v].valid()) {
    bus::TopicOptions t;
    t.slot_bytes = step * f.height_px + (64 << 10);
    t.slots = 8;
    auto pub = node_.advertise<foxglove::RawImage>(image_topic(v), t);
    if (!pub) return node_.report_error(pub.error().message), false;
    images_[v] = std::move(*pub);
    await_subscriber(images_[v]);
  }
  const std::string& frame = frame_ids_[std::min<std::size_t>(is_float ? 0 : v, frame_ids_.size() - 1)];
  bool converted = true;
  auto r = images_[v].build_and_publish(f.stamp_ns, [&](flatbuffers::FlatBufferBuilder& b) {
    auto frame_s = b.CreateString(frame);
    auto enc_s = b.CreateString(enc);
    std::uint8_t* dst = nullptr;
    auto data = b.CreateUninitializedVector<std::uint8_t>(step * f.height_px, &dst);
    if (auto c = camera::convert(f, enc, {dst, step * f.height_px}, step); !c) {
      node_.report_error(c.error().message);
      converted = false;
    }
    const foxglove::Time t = convert::to_time(f.stamp_ns);
    return foxglove::CreateRawImage(b, &t, frame_s, f.width_px, f.height_px, enc_s, step, data);
  });
  if (!r) node_.report_error(r.error().message);
  return r && converted;
}

bool FramePublisher::publish(std::span<const camera::FrameView> views) {
  bool ok = true;
  for (std::size_t v = 0; v < views.size(); ++v) ok = publish_view(int(v), views[v]) && ok;
  if (views.empty() || !views[0].has_pose) return ok;
  if (!truth_tf_.valid()) {
    auto pub = node_.advertise<foxglove::FrameTransforms>("/truth/tf");
    if (!pub) return node_.report_error(pub.error().message), false;
    truth_tf_ = std::move(*pub);
    await_subscriber(truth_tf_);
  }
  auto r = truth_tf_.build_and_publish(views[0].stamp_ns, [&](flatbuffers::FlatBufferBuilder& b) {
    std::vector<flatbuffers::Offset<foxglove::FrameTransform>> tfs;
    for (std::size_t v = 0; v < views.size() && v < 2; ++v) {
      const auto& p = views[v].T_world_camera;
      scene::Pose T = scene::Pose::Identity();
      T.linear() = Eigen::Quaterniond(p[6], p[3], p[4], p[5]).toRotationMatrix();
      T.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
      tfs.push_back(convert::build_transform(b, T, "world", frame_ids_[std::min(v, frame_ids_.size() - 1)],
                                             views[v].stamp_ns));
    }
    return foxglove::CreateFrameTransformsDirect(b, &tfs);
  });
  if (!r) node_.report_error(r.error().message);
  return ok && r;
}

}  // namespace argraph::grabber

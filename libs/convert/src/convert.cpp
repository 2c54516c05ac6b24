#include <argraph/convert/convert.h>

#include <cstring>

namespace argraph::convert {

foxglove::Time to_time(std::int64_t ns) {
  if (ns < 0) ns = 0;
  return foxglove::Time(std::uint32_t(ns / 1000000000LL), std::uint32_t(ns % 1000000000LL));
}

std::int64_t from_time(const foxglove::Time* t) {
  return t ? std::int64_t(t->sec()) * 1000000000LL + t->nsec() : 0;
}

int cv_type_of(std::string_view e) {
  if (e == "rgb8" || e == "bgr8" || e == "8UC3") return CV_8UC3;
  if (e == "mono8" || e == "8UC1" || e.rfind("bayer_", 0) == 0) return CV_8UC1;
  if (e == "rgba8" || e == "bgra8" || e == "8UC4") return CV_8UC4;
  if (e == "32FC1") return CV_32FC1;
  if (e == "mono16" || e == "16UC1") return CV_16UC1;
  return -1;
}

Result<cv::Mat, ConvertError> image_view(const foxglove::RawImage& m) {
  if (!m.encoding() || !m.data()) {
    return fail(ConvertError::kMissingField, "RawImage without encoding or data");
  }
  const int type = cv_type_of(m.encoding()->string_view());
  if (type < 0) {
    return fail(ConvertError::kUnsupportedEncoding,
                "RawImage encoding '" + m.encoding()->str() +
                    "' unsupported; expected rgb8, bgr8, mono8, rgba8, bgra8, mono16 or 32FC1");
  }
  const std::size_t row = std::size_t(m.width()) * CV_ELEM_SIZE(type);
  if (m.width() == 0 || m.height() == 0 || m.step() < row ||
      m.data()->size() < std::size_t(m.step()) * (m.height() - 1) + row) {
    return fail(ConvertError::kBadSize,
                "RawImage " + std::to_string(m.width()) + "x" + std::to_string(m.height()) +
                    " step " + std::to_string(m.step()) + " does not fit its " +
                    std::to_string(m.data()->size()) + " data bytes");
  }
  return cv::Mat(int(m.height()), int(m.width()), type, const_cast<std::uint8_t*>(m.data()->data()),
                 m.step());
}

flatbuffers::Offset<foxglove::RawImage> build_image(flatbuffers::FlatBufferBuilder& b,
                                                    const cv::Mat& image,
                                                    std::string_view encoding,
                                                    std::string_view frame_id,
                                                    std::int64_t stamp_ns) {
  auto frame = b.CreateString(frame_id.data(), frame_id.size());
  auto enc = b.CreateString(encoding.data(), encoding.size());
  const std::size_t row = image.cols * image.elemSize();
  std::uint8_t* dst = nullptr;
  auto data = b.CreateUninitializedVector<std::uint8_t>(row * image.rows, &dst);
  if (image.isContinuous()) {
    std::memcpy(dst, image.data, row * image.rows);
  } else {
    for (int r = 0; r < image.rows; ++r) std::memcpy(dst + r * row, image.ptr(r), row);
  }
  const foxglove::Time t = to_time(stamp_ns);
  return foxglove::CreateRawImage(b, &t, frame, image.cols, image.rows, enc, std::uint32_t(row),
                                  data);
}

flatbuffers::Offset<foxglove::CameraCalibration> build_calibration(
    flatbuffers::FlatBufferBuilder& b, const scene::CameraModel& m, std::int64_t stamp_ns) {
  std::array<double, 12> P = m.P;
  bool zero = true;
  for (double v : P) zero = zero && v == 0;
  if (zero) P = {m.K[0], m.K[1], m.K[2], 0, m.K[3], m.K[4], m.K[5], 0, 0, 0, 1, 0};
  auto frame = b.CreateString(m.frame_id);
  auto model = b.CreateString(m.distortion_model);
  auto D = b.CreateVector(m.D);
  auto K = b.CreateVector(m.K.data(), m.K.size());
  auto R = b.CreateVector(m.R.data(), m.R.size());
  auto Pv = b.CreateVector(P.data(), P.size());
  const foxglove::Time t = to_time(stamp_ns);
  return foxglove::CreateCameraCalibration(b, &t, frame, m.width_px, m.height_px, model, D, K, R,
                                           Pv);
}

Result<scene::CameraModel, ConvertError> camera_model(const foxglove::CameraCalibration& msg) {
  if (!msg.K() || msg.K()->size() != 9) {
    return fail(ConvertError::kMissingField, "CameraCalibration.K must hold 9 numbers");
  }
  scene::CameraModel m;
  m.frame_id = msg.frame_id() ? msg.frame_id()->str() : "";
  m.name = m.frame_id;
  m.width_px = int(msg.width());
  m.height_px = int(msg.height());
  if (msg.distortion_model() && msg.distortion_model()->size()) {
    m.distortion_model = msg.distortion_model()->str();
  }
  for (int i = 0; i < 9; ++i) m.K[i] = msg.K()->Get(i);
  if (msg.D()) m.D.assign(msg.D()->begin(), msg.D()->end());
  if (msg.R() && msg.R()->size() == 9) {
    for (int i = 0; i < 9; ++i) m.R[i] = msg.R()->Get(i);
  }
  if (msg.P() && msg.P()->size() == 12) {
    for (int i = 0; i < 12; ++i) m.P[i] = msg.P()->Get(i);
  }
  std::string why;
  if (!m.IsValid(&why)) return fail(ConvertError::kBadSize, "CameraCalibration: " + why);
  return m;
}

flatbuffers::Offset<foxglove::FrameTransform> build_transform(flatbuffers::FlatBufferBuilder& b,
                                                              const scene::Pose& T,
                                                              std::string_view parent,
                                                              std::string_view child,
                                                              std::int64_t stamp_ns) {
  auto p = b.CreateString(parent.data(), parent.size());
  auto c = b.CreateString(child.data(), child.size());
  const Eigen::Vector3d t = T.translation();
  const Eigen::Quaterniond q(T.rotation());
  auto tr = foxglove::CreateVector3(b, t.x(), t.y(), t.z());
  auto rot = foxglove::CreateQuaternion(b, q.x(), q.y(), q.z(), q.w());
  const foxglove::Time time = to_time(stamp_ns);
  return foxglove::CreateFrameTransform(b, &time, p, c, tr, rot);
}

Result<scene::Pose, ConvertError> pose(const foxglove::FrameTransform& msg) {
  if (!msg.translation() || !msg.rotation()) {
    return fail(ConvertError::kMissingField, "FrameTransform without translation or rotation");
  }
  const auto* r = msg.rotation();
  Eigen::Quaterniond q(r->w(), r->x(), r->y(), r->z());
  if (!(q.norm() > 1e-9)) {
    return fail(ConvertError::kBadSize, "FrameTransform rotation is not a unit quaternion");
  }
  q.normalize();
  scene::Pose T = scene::Pose::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(msg.translation()->x(), msg.translation()->y(),
                                    msg.translation()->z());
  return T;
}

}  // namespace argraph::convert

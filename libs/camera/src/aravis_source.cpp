// Aravis 0.8 backend: GenICam cameras over GigE Vision and USB3 Vision, and Aravis's
// in-process Fake interface (device ids starting with "Fake").
#include <arv.h>

#include <atomic>
#include <thread>

#include <argraph/core/time.h>

#include "backends.h"

namespace argraph::camera::detail {
namespace {

std::string take_error(GError** e) {
  std::string m = (e && *e) ? (*e)->message : "unknown error";
  if (e && *e) g_clear_error(e);
  return m;
}

std::string encoding_of(ArvPixelFormat f) {
  switch (f) {
    case ARV_PIXEL_FORMAT_MONO_8: return "mono8";
    case ARV_PIXEL_FORMAT_MONO_16: return "mono16";
    case ARV_PIXEL_FORMAT_RGB_8_PACKED: return "rgb8";
    case ARV_PIXEL_FORMAT_BGR_8_PACKED: return "bgr8";
    case ARV_PIXEL_FORMAT_BAYER_RG_8: return "bayer_rggb8";
    case ARV_PIXEL_FORMAT_BAYER_GR_8: return "bayer_grbg8";
    case ARV_PIXEL_FORMAT_BAYER_GB_8: return "bayer_gbrg8";
    case ARV_PIXEL_FORMAT_BAYER_BG_8: return "bayer_bggr8";
    default: return "";
  }
}

class AravisSource final : public Source {
 public:
  AravisSource(std::string id, const SourceOptions& o) : id_(std::move(id)), options_(o) {}
  ~AravisSource() override { close(); }

  CameraResult<void> open() {
    if (id_.rfind("Fake", 0) == 0) arv_enable_interface("Fake");
    arv_update_device_list();
    GError* err = nullptr;
    camera_ = arv_camera_new(id_.empty() ? nullptr : id_.c_str(), &err);
    if (!camera_) {
      const unsigned n = arv_get_n_devices();
      std::string found;
      for (unsigned i = 0; i < n; ++i) found += std::string(i ? ", " : "") + arv_get_device_id(i);
      return fail(CameraError::kNotFound,
                  "aravis: cannot open camera '" + (id_.empty() ? std::string("<first>") : id_) +
                      "': " + take_error(&err) + " (" + std::to_string(n) +
                      " devices found" + (n ? ": " + found : std::string()) + ")");
    }
    if (id_.empty()) id_ = arv_camera_get_device_id(camera_, nullptr) ?: "";
    if (auto r = configure(); !r) {
      close();
      return r;
    }
    ArvDevice* device = arv_camera_get_device(camera_);
    lost_ = false;
    g_signal_connect(device, "control-lost", G_CALLBACK(+[](ArvDevice*, gpointer self) {
                       static_cast<AravisSource*>(self)->lost_ = true;
                     }), this);
    stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &err);
    if (!stream_) {
      const std::string m = take_error(&err);
      close();
      return fail(CameraError::kOpen, "aravis: cannot create a stream on '" + id_ + "': " + m);
    }
    const guint payload = arv_camera_get_payload(camera_, &err);
    if (err) {
      const std::string m = take_error(&err);
      close();
      return fail(CameraError::kOpen, "aravis: no payload size from '" + id_ + "': " + m);
    }
    for (int i = 0; i < options_.buffers; ++i) {
      arv_stream_push_buffer(stream_, arv_buffer_new_allocate(payload));
    }
    arv_camera_start_acquisition(camera_, &err);
    if (err) {
      const std::string m = take_error(&err);
      close();
      return fail(CameraError::kOpen, "aravis: cannot start acquisition on '" + id_ + "': " + m);
    }
    last_frame_ns_ = steady_now_ns();
    return {};
  }

  int views() const override { return 1; }
  std::string describe() const override {
    return "aravis: " + id_ + " " + std::to_string(width_) + "x" + std::to_string(height_) + " " +
           format_;
  }
  std::uint64_t dropped() const override { return dropped_; }

  CameraResult<std::uint64_t> grab(
      std::chrono::milliseconds timeout,
      const std::function<void(std::span<const FrameView>)>& consume) override {
    if (!stream_ || lost_) return reconnect();
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, guint64(timeout.count()) * 1000);
    if (!buffer) {
      // A free-running camera that sends nothing for long is as good as lost (the heartbeat
      // may take a while to notice a vanished GigE device).
      const std::int64_t quiet_ns = steady_now_ns() - last_frame_ns_;
      if (options_.trigger == "off" && quiet_ns > options_.loss_timeout.count() * 1'000'000) {
        lost_ = true;
        return fail(CameraError::kLost, "aravis: no frame from '" + id_ + "' for " +
                                            std::to_string(quiet_ns / 1'000'000) + " ms");
      }
      return fail(CameraError::kTimeout, "aravis: no frame from '" + id_ + "' within " +
                                             std::to_string(timeout.count()) + " ms");
    }
    struct Recycle {
      ArvStream* s;
      ArvBuffer* b;
      ~Recycle() { arv_stream_push_buffer(s, b); }
    } recycle{stream_, buffer};
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      ++dropped_;
      return fail(CameraError::kFrameError,
                  "aravis: frame from '" + id_ + "' has status " + std::to_string(int(status)));
    }
    FrameView v;
    size_t size = 0;
    v.data = static_cast<const std::uint8_t*>(arv_buffer_get_data(buffer, &size));
    v.bytes = size;
    v.width_px = arv_buffer_get_image_width(buffer);
    v.height_px = arv_buffer_get_image_height(buffer);
    v.encoding = encoding_of(arv_buffer_get_image_pixel_format(buffer));
    if (v.encoding.empty()) {
      ++dropped_;
      return fail(CameraError::kUnsupported, "aravis: pixel format 0x" +
                                                 std::to_string(arv_buffer_get_image_pixel_format(buffer)) +
                                                 " of '" + id_ + "' is not supported");
    }
    v.step_bytes = std::size_t(v.width_px) * bytes_per_pixel(v.encoding);
    const guint64 sys = arv_buffer_get_system_timestamp(buffer);
    v.stamp_ns = sys ? std::int64_t(sys) : wall_now_ns();
    v.device_timestamp_ns = arv_buffer_get_timestamp(buffer);
    v.frame_number = frame_;
    last_frame_ns_ = steady_now_ns();
    consume(std::span<const FrameView>(&v, 1));
    return frame_++;
  }

 private:
  CameraResult<void> configure() {
    GError* err = nullptr;
    auto check = [&](const char* what) -> CameraResult<void> {
      if (!err) return {};
      return fail(CameraError::kConfig, "aravis: '" + id_ + "' refused " + what + ": " +
                                            take_error(&err));
    };
    if (!options_.pixel_format.empty()) {
      arv_camera_set_pixel_format_from_string(camera_, options_.pixel_format.c_str(), &err);
      if (auto r = check(("PixelFormat " + options_.pixel_format).c_str()); !r) return r;
    }
    gint x = 0, y = 0, w = 0, h = 0;
    arv_camera_get_region(camera_, &x, &y, &w, &h, &err);
    if (auto r = check("region query"); !r) return r;
    if (options_.width_px || options_.height_px || options_.offset_x_px || options_.offset_y_px) {
      arv_camera_set_region(camera_, options_.offset_x_px,
                            options_.offset_y_px, options_.width_px ? options_.width_px : w,
                            options_.height_px ? options_.height_px : h, &err);
      if (auto r = check("region"); !r) return r;
      arv_camera_get_region(camera_, &x, &y, &w, &h, &err);
    }
    width_ = w;
    height_ = h;
    if (options_.frame_rate_hz > 0) {
      arv_camera_set_frame_rate(camera_, options_.frame_rate_hz, &err);
      if (auto r = check("AcquisitionFrameRate"); !r) return r;
    }
    if (options_.exposure_us >= 0) {
      arv_camera_set_exposure_time(camera_, options_.exposure_us, &err);
      if (auto r = check("ExposureTime"); !r) return r;
    }
    if (options_.gain_db >= 0) {
      arv_camera_set_gain(camera_, options_.gain_db, &err);
      if (auto r = check("Gain"); !r) return r;
    }
    if (options_.trigger == "off") {
      arv_camera_clear_triggers(camera_, &err);
      g_clear_error(&err);  // not every camera has trigger features
    } else {
      arv_camera_set_trigger(camera_, options_.trigger == "software" ? "Software"
                                                                      : options_.trigger.c_str(),
                             &err);
      if (auto r = check(("trigger " + options_.trigger).c_str()); !r) return r;
    }
    const char* pf = arv_camera_get_pixel_format_as_string(camera_, &err);
    g_clear_error(&err);
    format_ = pf ? pf : "?";
    return {};
  }

  void close() {
    if (camera_ && stream_) arv_camera_stop_acquisition(camera_, nullptr);
    if (stream_) g_object_unref(stream_);
    if (camera_) g_object_unref(camera_);
    stream_ = nullptr;
    camera_ = nullptr;
  }

  CameraResult<std::uint64_t> reconnect() {
    const std::int64_t now = steady_now_ns();
    if (now < next_attempt_ns_) {
      std::this_thread::sleep_for(std::chrono::nanoseconds(
          std::min<std::int64_t>(next_attempt_ns_ - now, 100'000'000)));
      return fail(CameraError::kLost, "aravis: '" + id_ + "' lost; reconnecting");
    }
    close();
    if (auto r = open(); !r) {
      backoff_ms_ = std::min<std::int64_t>(backoff_ms_ ? backoff_ms_ * 2 : 100,
                                           options_.max_backoff.count());
      next_attempt_ns_ = steady_now_ns() + backoff_ms_ * 1'000'000;
      return fail(CameraError::kLost, "aravis: '" + id_ + "' lost; reconnect failed (" +
                                          r.error().message + "), next try in " +
                                          std::to_string(backoff_ms_) + " ms");
    }
    backoff_ms_ = 0;
    return fail(CameraError::kTimeout, "aravis: '" + id_ + "' reconnected");
  }

  std::string id_;
  SourceOptions options_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  std::atomic<bool> lost_{false};
  int width_ = 0, height_ = 0;
  std::string format_;
  std::uint64_t frame_ = 0;
  std::uint64_t dropped_ = 0;
  std::int64_t last_frame_ns_ = 0;
  std::int64_t next_attempt_ns_ = 0;
  std::int64_t backoff_ms_ = 0;
};

}  // namespace

CameraResult<std::unique_ptr<Source>> open_aravis(std::string_view device_id,
                                                  const SourceOptions& options) {
  auto s = std::make_unique<AravisSource>(std::string(device_id), options);
  if (auto r = s->open(); !r) return unexpected(r.error());
  return std::unique_ptr<Source>(std::move(s));
}

void list_aravis(std::vector<DeviceInfo>* out, std::vector<std::string>* notes) {
  arv_update_device_list();
  const unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n; ++i) {
    DeviceInfo d;
    d.backend = "aravis";
    d.spec = std::string("aravis:") + arv_get_device_id(i);
    d.description = std::string(arv_get_device_vendor(i) ?: "") + " " +
                    (arv_get_device_model(i) ?: "") + " serial " +
                    (arv_get_device_serial_nbr(i) ?: "") + " (" +
                    (arv_get_device_protocol(i) ?: "") + ")";
    out->push_back(std::move(d));
  }
  if (notes) {
    notes->push_back("aravis " + std::to_string(arv_get_major_version()) + "." +
                     std::to_string(arv_get_minor_version()) + "." +
                     std::to_string(arv_get_micro_version()) + ": " + std::to_string(n) +
                     " cameras (GigE Vision, USB3 Vision; the in-process fake is aravis:Fake_1)");
  }
}

}  // namespace argraph::camera::detail

// libcamera backend: CameraManager, one stream, a pool of requests re-queued after use.
// Completed requests arrive on libcamera's thread; the callback only queues them (never
// blocks) and grab() does the work on the caller's thread.
#include <sys/mman.h>

#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>

#include <libcamera/libcamera.h>

#include <argraph/core/time.h>

#include "backends.h"

namespace argraph::camera::detail {
namespace {

using namespace libcamera;

std::string encoding_of(const PixelFormat& f) {
  // libcamera follows DRM fourcc naming: RGB888 is stored B, G, R in memory.
  if (f == formats::RGB888) return "bgr8";
  if (f == formats::BGR888) return "rgb8";
  if (f == formats::R8) return "mono8";
  if (f == formats::SRGGB8) return "bayer_rggb8";
  if (f == formats::SGRBG8) return "bayer_grbg8";
  if (f == formats::SGBRG8) return "bayer_gbrg8";
  if (f == formats::SBGGR8) return "bayer_bggr8";
  return "";
}

class LibcameraSource final : public Source {
 public:
  LibcameraSource(std::unique_ptr<CameraManager> cm, std::shared_ptr<Camera> cam,
                  const SourceOptions& o)
      : cm_(std::move(cm)), camera_(std::move(cam)), options_(o) {}

  ~LibcameraSource() override {
    if (started_) camera_->stop();
    camera_->requestCompleted.disconnect(this);
    for (auto& [ptr, len] : maps_) munmap(ptr, len);
    requests_.clear();
    allocator_.reset();
    if (acquired_) camera_->release();
    camera_.reset();
    cm_->stop();
  }

  CameraResult<void> start() {
    if (camera_->acquire() != 0) {
      return fail(CameraError::kOpen, "libcamera: camera '" + camera_->id() + "' is busy");
    }
    acquired_ = true;
    config_ = camera_->generateConfiguration({StreamRole::VideoRecording});
    if (!config_ || config_->empty()) {
      return fail(CameraError::kConfig, "libcamera: no configuration for '" + camera_->id() + "'");
    }
    StreamConfiguration& sc = config_->at(0);
    if (options_.width_px) sc.size.width = options_.width_px;
    if (options_.height_px) sc.size.height = options_.height_px;
    sc.pixelFormat = formats::BGR888;
    sc.bufferCount = options_.buffers;
    if (config_->validate() == CameraConfiguration::Invalid) {
      return fail(CameraError::kConfig, "libcamera: configuration of '" + camera_->id() +
                                            "' is invalid");
    }
    if (encoding_of(sc.pixelFormat).empty()) {
      return fail(CameraError::kUnsupported, "libcamera: '" + camera_->id() + "' offers " +
                                                 sc.pixelFormat.toString() +
                                                 "; expected RGB888, BGR888, R8 or 8-bit Bayer");
    }
    if (camera_->configure(config_.get()) != 0) {
      return fail(CameraError::kConfig, "libcamera: configure() failed on '" + camera_->id() + "'");
    }
    stream_ = sc.stream();
    allocator_ = std::make_unique<FrameBufferAllocator>(camera_);
    if (allocator_->allocate(stream_) < 0) {
      return fail(CameraError::kOpen, "libcamera: cannot allocate buffers");
    }
    for (const auto& buffer : allocator_->buffers(stream_)) {
      std::unique_ptr<Request> req = camera_->createRequest();
      if (!req || req->addBuffer(stream_, buffer.get()) != 0) {
        return fail(CameraError::kOpen, "libcamera: cannot create a request");
      }
      const FrameBuffer::Plane& p = buffer->planes()[0];
      void* m = mmap(nullptr, p.length + p.offset, PROT_READ, MAP_SHARED, p.fd.get(), 0);
      if (m == MAP_FAILED) return fail(CameraError::kOpen, "libcamera: mmap of a buffer failed");
      maps_[m] = p.length + p.offset;
      memory_[buffer.get()] = static_cast<const std::uint8_t*>(m) + p.offset;
      requests_.push_back(std::move(req));
    }
    camera_->requestCompleted.connect(this, &LibcameraSource::completed);
    if (camera_->start() != 0) return fail(CameraError::kOpen, "libcamera: start() failed");
    started_ = true;
    for (auto& r : requests_) camera_->queueRequest(r.get());
    return {};
  }

  int views() const override { return 1; }
  std::string describe() const override {
    return "libcamera: " + camera_->id() + " " + config_->at(0).toString();
  }
  std::uint64_t dropped() const override { return dropped_; }

  CameraResult<std::uint64_t> grab(
      std::chrono::milliseconds timeout,
      const std::function<void(std::span<const FrameView>)>& consume) override {
    Request* req = nullptr;
    {
      std::unique_lock lock(mutex_);
      if (!cv_.wait_for(lock, timeout, [&] { return !done_.empty(); })) {
        return fail(CameraError::kTimeout, "libcamera: no frame from '" + camera_->id() +
                                               "' within " + std::to_string(timeout.count()) +
                                               " ms");
      }
      req = done_.front();
      done_.pop_front();
    }
    struct Requeue {
      Camera* c;
      Request* r;
      ~Requeue() {
        r->reuse(Request::ReuseBuffers);
        c->queueRequest(r);
      }
    } requeue{camera_.get(), req};
    if (req->status() != Request::RequestComplete) {
      ++dropped_;
      return fail(CameraError::kFrameError, "libcamera: request cancelled");
    }
    FrameBuffer* buffer = req->buffers().begin()->second;
    const FrameMetadata& md = buffer->metadata();
    if (md.status != FrameMetadata::FrameSuccess) {
      ++dropped_;
      return fail(CameraError::kFrameError, "libcamera: frame error");
    }
    const StreamConfiguration& sc = config_->at(0);
    FrameView v;
    v.data = memory_[buffer];
    v.bytes = md.planes()[0].bytesused;
    v.width_px = int(sc.size.width);
    v.height_px = int(sc.size.height);
    v.step_bytes = sc.stride;
    v.encoding = encoding_of(sc.pixelFormat);
    v.device_timestamp_ns = md.timestamp;
    v.stamp_ns = wall_now_ns();
    v.frame_number = frame_;
    consume(std::span<const FrameView>(&v, 1));
    return frame_++;
  }

 private:
  void completed(Request* request) {
    std::lock_guard lock(mutex_);
    done_.push_back(request);
    cv_.notify_one();
  }

  std::unique_ptr<CameraManager> cm_;
  std::shared_ptr<Camera> camera_;
  SourceOptions options_;
  std::unique_ptr<CameraConfiguration> config_;
  std::unique_ptr<FrameBufferAllocator> allocator_;
  Stream* stream_ = nullptr;
  std::vector<std::unique_ptr<Request>> requests_;
  std::map<void*, std::size_t> maps_;
  std::map<const FrameBuffer*, const std::uint8_t*> memory_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Request*> done_;
  bool acquired_ = false;
  bool started_ = false;
  std::uint64_t frame_ = 0;
  std::uint64_t dropped_ = 0;
};

std::string no_camera_message(std::size_t n) {
  return "libcamera " + CameraManager::version() + " found " + std::to_string(n) +
         " camera(s) (its pipeline handlers probe V4L2 media devices: /dev/media*, /dev/video*)";
}

}  // namespace

CameraResult<std::unique_ptr<Source>> open_libcamera(std::string_view arg,
                                                     const SourceOptions& options) {
  auto cm = std::make_unique<CameraManager>();
  if (cm->start() != 0) return fail(CameraError::kOpen, "libcamera: CameraManager failed to start");
  const auto cameras = cm->cameras();
  std::shared_ptr<Camera> cam;
  const std::string a(arg);
  if (!a.empty() && a.find_first_not_of("0123456789") == std::string::npos) {
    const std::size_t i = std::stoul(a);
    if (i < cameras.size()) cam = cameras[i];
  } else if (!a.empty()) {
    cam = cm->get(a);
  } else if (!cameras.empty()) {
    cam = cameras[0];
  }
  if (!cam) {
    const std::string msg = "libcamera: no camera '" + a + "': " + no_camera_message(cameras.size());
    cm->stop();
    return fail(CameraError::kNotFound, msg);
  }
  auto s = std::make_unique<LibcameraSource>(std::move(cm), std::move(cam), options);
  if (auto r = s->start(); !r) return unexpected(r.error());
  return std::unique_ptr<Source>(std::move(s));
}

void list_libcamera(std::vector<DeviceInfo>* out, std::vector<std::string>* notes) {
  CameraManager cm;
  if (cm.start() != 0) {
    if (notes) notes->push_back("libcamera " + CameraManager::version() + ": failed to start");
    return;
  }
  const auto cameras = cm.cameras();
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    out->push_back({"libcamera:" + std::to_string(i), "libcamera", cameras[i]->id()});
  }
  if (notes) notes->push_back(no_camera_message(cameras.size()));
  cm.stop();
}

}  // namespace argraph::camera::detail

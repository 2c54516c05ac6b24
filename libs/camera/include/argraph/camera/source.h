#pragma once
// argraph::camera — frame sources: Aravis (GigE Vision / USB3 Vision), libcamera, image files,
// video files and synchronised stereo pairs of image files.
//
// A Source owns a fixed pool of driver buffers (libcamera `cam` / Aravis style): grab() pops
// one filled buffer, checks its status, hands a read-only FrameView of it to the consumer and
// pushes the buffer back to the driver when the consumer returns. The consumer must copy what
// it keeps (a node copies straight into a loaned bus slot: the frame's one copy). FrameViews
// are valid only during the callback.
//
// Thread-safety: a Source is used from one thread. Errors: Result<T, CameraError> with a
// message naming the device and what was expected. A lost device (Aravis control-lost,
// stream errors) makes grab() return kLost; the source then reconnects with back-off on the
// following grab() calls and resumes by itself.

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <argraph/core/expected.h>
#include <argraph/scene/camera_model.h>

namespace argraph::camera {

enum class CameraError {
  kInvalidArgument,  // bad source spec or option
  kNotFound,         // no such device / no file matches
  kOpen,             // device or file could not be opened
  kConfig,           // the device refused a setting
  kTimeout,          // no frame within the timeout (device still there)
  kLost,             // device lost; reconnecting
  kFrameError,       // a frame arrived incomplete or corrupt (skipped)
  kEndOfStream,      // files / video exhausted
  kUnsupported,      // pixel format or feature not available
};

template <class T>
using CameraResult = Result<T, CameraError>;

/// One image of a frame, read-only, valid during the grab() callback only.
struct FrameView {
  const std::uint8_t* data = nullptr;
  std::size_t bytes = 0;
  int width_px = 0;
  int height_px = 0;
  std::size_t step_bytes = 0;  // bytes between row starts
  /// foxglove.RawImage encoding: mono8, mono16, rgb8, bgr8, bayer_rggb8, bayer_grbg8,
  /// bayer_gbrg8, bayer_bggr8.
  std::string encoding;
  std::int64_t stamp_ns = 0;       // capture time, ns since the Unix epoch
  std::uint64_t device_timestamp_ns = 0;  // camera clock, when the device provides one; 0 otherwise
  std::uint64_t frame_number = 0;  // counter of the source, from 0
  /// True pose of this view's camera (synthetic sources): x, y, z, qx, qy, qz, qw of
  /// T_world_camera, metres.
  std::array<double, 7> T_world_camera{0, 0, 0, 0, 0, 0, 1};
  bool has_pose = false;
};

struct SourceOptions {
  /// GenICam PixelFormat to request (Mono8, RGB8, BGR8, BayerRG8, BayerGR8...); empty keeps
  /// the device's current format.
  std::string pixel_format;
  /// Region of interest in pixels; 0 keeps the device's value.
  int width_px = 0;
  int height_px = 0;
  int offset_x_px = 0;
  int offset_y_px = 0;
  /// Acquisition frame rate; 0 keeps the device's (files: 0 = as fast as grab() is called).
  double frame_rate_hz = 0;
  /// Exposure time in microseconds; < 0 keeps the device's.
  double exposure_us = -1;
  /// Analog gain in dB; < 0 keeps the device's.
  double gain_db = -1;
  /// Trigger: "off" (free run), "software", or a line name ("Line1").
  std::string trigger = "off";
  /// Driver buffers in the pool.
  int buffers = 8;
  /// Files/video: start again at the end instead of returning kEndOfStream.
  bool loop = false;
  /// Longest wait between reconnection attempts of a lost device.
  std::chrono::milliseconds max_backoff{2000};
  /// A free-running live camera that delivers nothing for this long counts as lost (the GigE
  /// heartbeat may take longer to notice a vanished device).
  std::chrono::milliseconds loss_timeout{5000};
  bool IsValid(std::string* error) const;
};

/// A frame source; see the file comment.
class Source {
 public:
  virtual ~Source() = default;
  /// Images per frame: 1, or 2 for a stereo pair (left then right, one stamp).
  virtual int views() const = 0;
  /// Human-readable description: backend, device, size, format.
  virtual std::string describe() const = 0;
  /// Waits up to `timeout` for the next frame and calls `consume` with its views.
  /// Returns the frame number delivered.
  virtual CameraResult<std::uint64_t> grab(
      std::chrono::milliseconds timeout,
      const std::function<void(std::span<const FrameView>)>& consume) = 0;
  /// Frames the driver reported lost or incomplete so far.
  virtual std::uint64_t dropped() const = 0;
  /// Calibration the source knows itself, one per image view (synthetic sources); empty
  /// when it must come from a calibration file.
  virtual std::vector<scene::CameraModel> cameras() const { return {}; }
};

/// Opens a source from a spec: `aravis:DEVICE_ID` (an id from list_devices(); `aravis:` alone
/// takes the first device; `aravis:Fake_1` is Aravis's in-process fake camera),
/// `libcamera:INDEX|ID`, `files:GLOB`, `video:FILE`, `stereo:LEFT_GLOB,RIGHT_GLOB`,
/// `synthetic:room` (synthetic.h: left, right and true depth 32FC1 views with true poses).
CameraResult<std::unique_ptr<Source>> open_source(std::string_view spec,
                                                  const SourceOptions& options = {});

struct DeviceInfo {
  std::string spec;         // what open_source() takes, e.g. "aravis:Aravis-Fake-GV01"
  std::string backend;      // aravis, libcamera
  std::string description;  // vendor, model, serial, protocol
};

/// Enumerates the cameras of every backend. `notes` receives one line per backend saying what
/// it found (e.g. "libcamera 0.0.3: 0 cameras").
std::vector<DeviceInfo> list_devices(std::vector<std::string>* notes = nullptr);

/// Bytes per pixel of an encoding (bayer and mono8: 1, mono16: 2, rgb8/bgr8: 3), 0 if unknown.
int bytes_per_pixel(std::string_view encoding);

/// Converts a view to `encoding` ("rgb8", "bgr8", "mono8" or the same encoding) into `out`
/// (rows of `out_step_bytes`), debayering with OpenCV. This is the single copy of a frame.
CameraResult<void> convert(const FrameView& in, std::string_view encoding,
                           std::span<std::uint8_t> out, std::size_t out_step_bytes);

}  // namespace argraph::camera

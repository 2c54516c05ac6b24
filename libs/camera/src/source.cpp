#include <argraph/camera/source.h>

#include <opencv2/imgproc.hpp>

#include "backends.h"

namespace argraph::camera {

bool SourceOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (width_px < 0 || height_px < 0 || offset_x_px < 0 || offset_y_px < 0) {
    return bad("width, height and offsets must be >= 0 pixels");
  }
  if (frame_rate_hz < 0) return bad("frame_rate_hz must be >= 0");
  if (buffers < 2 || buffers > 256) return bad("buffers must be in 2..256");
  if (trigger.empty()) return bad("trigger must be 'off', 'software' or a line name");
  if (max_backoff.count() <= 0) return bad("max_backoff must be positive");
  if (loss_timeout.count() <= 0) return bad("loss_timeout must be positive");
  return true;
}

CameraResult<std::unique_ptr<Source>> open_source(std::string_view spec,
                                                  const SourceOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(CameraError::kInvalidArgument, "camera options: " + why);
  const auto colon = spec.find(':');
  if (colon == std::string_view::npos) {
    return fail(CameraError::kInvalidArgument,
                "source '" + std::string(spec) +
                    "': expected aravis:ID, libcamera:INDEX|ID, files:GLOB, video:FILE or "
                    "stereo:LEFT_GLOB,RIGHT_GLOB");
  }
  const std::string_view kind = spec.substr(0, colon);
  const std::string_view arg = spec.substr(colon + 1);
  if (kind == "aravis") return detail::open_aravis(arg, options);
  if (kind == "libcamera") return detail::open_libcamera(arg, options);
  if (kind == "files") return detail::open_files(arg, options);
  if (kind == "video") return detail::open_video(arg, options);
  if (kind == "synthetic") return detail::open_synthetic(arg, options);
  if (kind == "stereo") {
    const auto comma = arg.find(',');
    if (comma == std::string_view::npos) {
      return fail(CameraError::kInvalidArgument,
                  "source '" + std::string(spec) + "': expected stereo:LEFT_GLOB,RIGHT_GLOB");
    }
    return detail::open_stereo_files(arg.substr(0, comma), arg.substr(comma + 1), options);
  }
  return fail(CameraError::kInvalidArgument,
              "source kind '" + std::string(kind) +
                  "' unknown; expected aravis, libcamera, files, video, stereo or synthetic");
}

std::vector<DeviceInfo> list_devices(std::vector<std::string>* notes) {
  std::vector<DeviceInfo> out;
  detail::list_aravis(&out, notes);
  detail::list_libcamera(&out, notes);
  return out;
}

int bytes_per_pixel(std::string_view e) {
  if (e == "mono8" || e == "8UC1" || e.rfind("bayer_", 0) == 0) return 1;
  if (e == "mono16" || e == "16UC1") return 2;
  if (e == "rgb8" || e == "bgr8" || e == "8UC3") return 3;
  if (e == "rgba8" || e == "bgra8" || e == "32FC1") return 4;
  return 0;
}

namespace {
// OpenCV names Bayer patterns after the second row's pixels: a sensor whose top-left 2x2 is
// R G / G B (GenICam BayerRG8, bayer_rggb8) is cv::COLOR_BayerBG2*.
int bayer_code(std::string_view e, bool to_bgr) {
  if (e == "bayer_rggb8") return to_bgr ? cv::COLOR_BayerBG2BGR : cv::COLOR_BayerBG2RGB;
  if (e == "bayer_bggr8") return to_bgr ? cv::COLOR_BayerRG2BGR : cv::COLOR_BayerRG2RGB;
  if (e == "bayer_grbg8") return to_bgr ? cv::COLOR_BayerGB2BGR : cv::COLOR_BayerGB2RGB;
  if (e == "bayer_gbrg8") return to_bgr ? cv::COLOR_BayerGR2BGR : cv::COLOR_BayerGR2RGB;
  return -1;
}
}  // namespace

CameraResult<void> convert(const FrameView& in, std::string_view encoding,
                           std::span<std::uint8_t> out, std::size_t out_step) {
  const int in_bpp = bytes_per_pixel(in.encoding);
  const int out_bpp = bytes_per_pixel(encoding);
  if (in_bpp == 0 || out_bpp == 0) {
    return fail(CameraError::kUnsupported, "cannot convert " + in.encoding + " to " +
                                               std::string(encoding));
  }
  if (in.width_px <= 0 || in.height_px <= 0 || in.step_bytes < std::size_t(in.width_px) * in_bpp ||
      in.bytes < in.step_bytes * (in.height_px - 1) + std::size_t(in.width_px) * in_bpp) {
    return fail(CameraError::kFrameError, "frame of " + std::to_string(in.bytes) +
                                              " bytes is too small for " +
                                              std::to_string(in.width_px) + "x" +
                                              std::to_string(in.height_px) + " " + in.encoding);
  }
  if (out_step < std::size_t(in.width_px) * out_bpp ||
      out.size() < out_step * (in.height_px - 1) + std::size_t(in.width_px) * out_bpp) {
    return fail(CameraError::kInvalidArgument, "output buffer too small");
  }
  const int in_type = in_bpp == 1 ? CV_8UC1 : in_bpp == 2 ? CV_16UC1 : in_bpp == 3 ? CV_8UC3 : CV_8UC4;
  const int out_type = out_bpp == 1 ? CV_8UC1 : out_bpp == 2 ? CV_16UC1 : out_bpp == 3 ? CV_8UC3 : CV_8UC4;
  cv::Mat src(in.height_px, in.width_px, in_type, const_cast<std::uint8_t*>(in.data), in.step_bytes);
  cv::Mat dst(in.height_px, in.width_px, out_type, out.data(), out_step);
  try {
    if (in.encoding == encoding) {
      src.copyTo(dst);
    } else if (int code = bayer_code(in.encoding, encoding == "bgr8"); code >= 0 && out_bpp == 3) {
      cv::cvtColor(src, dst, code);
    } else if (in.encoding == "mono8" && encoding == "rgb8") {
      cv::cvtColor(src, dst, cv::COLOR_GRAY2RGB);
    } else if (in.encoding == "mono8" && encoding == "bgr8") {
      cv::cvtColor(src, dst, cv::COLOR_GRAY2BGR);
    } else if ((in.encoding == "rgb8" && encoding == "bgr8") ||
               (in.encoding == "bgr8" && encoding == "rgb8")) {
      cv::cvtColor(src, dst, cv::COLOR_RGB2BGR);
    } else if (in.encoding == "rgb8" && encoding == "mono8") {
      cv::cvtColor(src, dst, cv::COLOR_RGB2GRAY);
    } else if (in.encoding == "bgr8" && encoding == "mono8") {
      cv::cvtColor(src, dst, cv::COLOR_BGR2GRAY);
    } else if (in.encoding == "mono16" && encoding == "mono8") {
      src.convertTo(dst, CV_8U, 1.0 / 256);
    } else {
      return fail(CameraError::kUnsupported, "cannot convert " + in.encoding + " to " +
                                                 std::string(encoding));
    }
  } catch (const cv::Exception& e) {
    return fail(CameraError::kFrameError, std::string("conversion failed: ") + e.what());
  }
  return {};
}

}  // namespace argraph::camera

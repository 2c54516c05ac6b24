// Image files (glob), video files (OpenCV VideoCapture) and synchronised stereo image pairs.
#include <glob.h>

#include <thread>

#include <argraph/core/time.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "backends.h"

namespace argraph::camera::detail {
namespace {

std::vector<std::string> expand(std::string_view pattern) {
  std::vector<std::string> out;
  glob_t g{};
  const std::string p(pattern);
  if (::glob(p.c_str(), 0, nullptr, &g) == 0) {
    for (std::size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  globfree(&g);
  return out;  // glob(3) sorts its results
}

// Paces frames at the configured rate (0: no pacing); returns the stamp of the frame.
class Pacer {
 public:
  explicit Pacer(double rate_hz) : period_ns_(rate_hz > 0 ? std::int64_t(1e9 / rate_hz) : 0) {}
  std::int64_t next() {
    if (period_ns_ > 0) {
      const std::int64_t now = steady_now_ns();
      if (next_ns_ == 0) next_ns_ = now;
      if (next_ns_ > now) std::this_thread::sleep_for(std::chrono::nanoseconds(next_ns_ - now));
      next_ns_ += period_ns_;
    }
    return wall_now_ns();
  }

 private:
  std::int64_t period_ns_;
  std::int64_t next_ns_ = 0;
};

FrameView view_of(const cv::Mat& bgr, std::int64_t stamp_ns, std::uint64_t n) {
  FrameView v;
  v.data = bgr.data;
  v.width_px = bgr.cols;
  v.height_px = bgr.rows;
  v.step_bytes = bgr.step;
  v.bytes = bgr.step * bgr.rows;
  v.encoding = bgr.channels() == 1 ? "mono8" : "bgr8";
  v.stamp_ns = stamp_ns;
  v.frame_number = n;
  return v;
}

class FileSource final : public Source {
 public:
  FileSource(std::vector<std::vector<std::string>> lists, const SourceOptions& o)
      : lists_(std::move(lists)), options_(o), pacer_(o.frame_rate_hz) {}
  int views() const override { return int(lists_.size()); }
  std::string describe() const override {
    return "files: " + std::to_string(lists_[0].size()) + " frames of " +
           std::to_string(lists_.size()) + " view(s), first " + lists_[0][0];
  }
  std::uint64_t dropped() const override { return dropped_; }

  CameraResult<std::uint64_t> grab(
      std::chrono::milliseconds, const std::function<void(std::span<const FrameView>)>& consume)
      override {
    if (index_ >= lists_[0].size()) {
      if (!options_.loop) {
        return fail(CameraError::kEndOfStream, "files: all " +
                                                   std::to_string(lists_[0].size()) +
                                                   " frames delivered");
      }
      index_ = 0;
    }
    const std::size_t i = index_++;
    std::vector<cv::Mat> images;
    for (const auto& list : lists_) {
      cv::Mat m = cv::imread(list[i], cv::IMREAD_UNCHANGED);
      if (m.empty()) {
        ++dropped_;
        return fail(CameraError::kFrameError, "cannot read image '" + list[i] + "'");
      }
      if (m.depth() != CV_8U) m.convertTo(m, CV_8U, m.depth() == CV_16U ? 1.0 / 256 : 1.0);
      if (m.channels() == 4) cv::cvtColor(m, m, cv::COLOR_BGRA2BGR);
      images.push_back(std::move(m));
    }
    if (images.size() == 2 && images[0].size() != images[1].size()) {
      ++dropped_;
      return fail(CameraError::kFrameError, "stereo pair '" + lists_[0][i] + "' / '" +
                                                lists_[1][i] + "' differ in size");
    }
    const std::int64_t stamp = pacer_.next();
    std::vector<FrameView> views;
    for (const auto& m : images) views.push_back(view_of(m, stamp, frame_));
    consume(views);
    return frame_++;
  }

 private:
  std::vector<std::vector<std::string>> lists_;
  SourceOptions options_;
  Pacer pacer_;
  std::size_t index_ = 0;
  std::uint64_t frame_ = 0;
  std::uint64_t dropped_ = 0;
};

class VideoSource final : public Source {
 public:
  VideoSource(std::string path, const SourceOptions& o)
      : path_(std::move(path)), options_(o), pacer_(o.frame_rate_hz) {}
  bool open() { return cap_.open(path_); }
  int views() const override { return 1; }
  std::string describe() const override { return "video: " + path_; }
  std::uint64_t dropped() const override { return 0; }
  CameraResult<std::uint64_t> grab(
      std::chrono::milliseconds, const std::function<void(std::span<const FrameView>)>& consume)
      override {
    cv::Mat m;
    if (!cap_.read(m) || m.empty()) {
      if (options_.loop && frame_ > 0) {
        cap_.release();
        if (open() && cap_.read(m) && !m.empty()) goto have;
      }
      return fail(CameraError::kEndOfStream, "video '" + path_ + "' ended");
    }
  have:
    FrameView v = view_of(m, pacer_.next(), frame_);
    consume(std::span<const FrameView>(&v, 1));
    return frame_++;
  }

 private:
  std::string path_;
  SourceOptions options_;
  Pacer pacer_;
  cv::VideoCapture cap_;
  std::uint64_t frame_ = 0;
};

}  // namespace

CameraResult<std::unique_ptr<Source>> open_files(std::string_view pattern,
                                                 const SourceOptions& options) {
  auto files = expand(pattern);
  if (files.empty()) {
    return fail(CameraError::kNotFound, "files: no file matches '" + std::string(pattern) + "'");
  }
  return std::unique_ptr<Source>(new FileSource({std::move(files)}, options));
}

CameraResult<std::unique_ptr<Source>> open_stereo_files(std::string_view left,
                                                        std::string_view right,
                                                        const SourceOptions& options) {
  auto l = expand(left);
  auto r = expand(right);
  if (l.empty() || r.empty()) {
    return fail(CameraError::kNotFound, "stereo: no file matches '" +
                                            std::string(l.empty() ? left : right) + "'");
  }
  if (l.size() != r.size()) {
    return fail(CameraError::kInvalidArgument,
                "stereo: " + std::to_string(l.size()) + " left images but " +
                    std::to_string(r.size()) + " right images; expected equal counts");
  }
  return std::unique_ptr<Source>(new FileSource({std::move(l), std::move(r)}, options));
}

CameraResult<std::unique_ptr<Source>> open_video(std::string_view path,
                                                 const SourceOptions& options) {
  auto v = std::make_unique<VideoSource>(std::string(path), options);
  if (!v->open()) {
    return fail(CameraError::kOpen, "video: cannot open '" + std::string(path) + "'");
  }
  return std::unique_ptr<Source>(std::move(v));
}

}  // namespace argraph::camera::detail

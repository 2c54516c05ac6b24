#include "argraph/scene/pfm.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

namespace argraph::scene {

namespace {
bool host_little_endian() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}
}  // namespace

Result<cv::Mat, PfmError> read_pfm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(PfmError::kIo, "cannot open PFM file '" + path + "'");
  std::string magic;
  int width = 0, height = 0;
  double scale = 0;
  in >> magic >> width >> height >> scale;
  if (!in || (magic != "Pf" && magic != "PF")) {
    return fail(PfmError::kFormat, "'" + path + "' is not a PFM file: expected a 'Pf' or 'PF' "
                                   "header followed by width, height and scale");
  }
  if (width <= 0 || height <= 0 || width > 1 << 16 || height > 1 << 16 || scale == 0 ||
      !std::isfinite(scale)) {
    return fail(PfmError::kFormat, "'" + path + "': bad PFM header (width " +
                                       std::to_string(width) + ", height " +
                                       std::to_string(height) + ", scale must be non-zero)");
  }
  in.get();  // the single whitespace character after the scale
  const int channels = magic == "PF" ? 3 : 1;
  cv::Mat image(height, width, channels == 3 ? CV_32FC3 : CV_32FC1);
  const std::size_t row_bytes = std::size_t(width) * channels * sizeof(float);
  const bool swap = (scale < 0) != host_little_endian();
  for (int r = height - 1; r >= 0; --r) {
    if (!in.read(reinterpret_cast<char*>(image.ptr(r)), std::streamsize(row_bytes))) {
      return fail(PfmError::kTruncated,
                  "'" + path + "' is truncated: expected " +
                      std::to_string(row_bytes * height) + " bytes of float32 pixels");
    }
    if (swap) {
      auto* p = image.ptr<std::uint32_t>(r);
      for (std::size_t i = 0; i < std::size_t(width) * channels; ++i) p[i] = __builtin_bswap32(p[i]);
    }
  }
  return image;
}

Result<void, PfmError> write_pfm(const std::string& path, const cv::Mat& image) {
  if (image.empty() || (image.type() != CV_32FC1 && image.type() != CV_32FC3)) {
    return fail(PfmError::kFormat, "write_pfm('" + path + "'): expected a non-empty CV_32FC1 or "
                                   "CV_32FC3 image");
  }
  std::ofstream out(path, std::ios::binary);
  if (!out) return fail(PfmError::kIo, "cannot create PFM file '" + path + "'");
  const int channels = image.channels();
  out << (channels == 3 ? "PF" : "Pf") << "\n"
      << image.cols << " " << image.rows << "\n"
      << (host_little_endian() ? "-1.0" : "1.0") << "\n";
  std::vector<float> row(std::size_t(image.cols) * channels);
  for (int r = image.rows - 1; r >= 0; --r) {
    const float* p = image.ptr<float>(r);
    for (std::size_t i = 0; i < row.size(); ++i) {
      row[i] = std::isnan(p[i]) ? std::numeric_limits<float>::infinity() : p[i];
    }
    out.write(reinterpret_cast<const char*>(row.data()), std::streamsize(row.size() * sizeof(float)));
  }
  if (!out) return fail(PfmError::kIo, "writing PFM file '" + path + "' failed");
  return {};
}

}  // namespace argraph::scene

#pragma once
// PFM images as Middlebury writes them: "Pf" (1 channel) or "PF" (3), width height, a scale
// whose sign gives the byte order (negative = little endian), float32 rows stored bottom-up;
// infinity marks unknown values. read_pfm() returns rows top-down (OpenCV order) as CV_32FC1
// or CV_32FC3 and keeps inf as inf. Errors name the file and what was wrong.

#include <string>

#include <opencv2/core.hpp>

#include <argraph/core/expected.h>

namespace argraph::scene {

enum class PfmError { kIo, kFormat, kTruncated };

Result<cv::Mat, PfmError> read_pfm(const std::string& path);
/// Writes a CV_32FC1 or CV_32FC3 image (little endian, bottom-up rows); NaN is written as
/// +inf (unknown).
Result<void, PfmError> write_pfm(const std::string& path, const cv::Mat& image);

}  // namespace argraph::scene

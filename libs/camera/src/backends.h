#pragma once
// Private factory functions of each backend.
#include <argraph/camera/source.h>

namespace argraph::camera::detail {

CameraResult<std::unique_ptr<Source>> open_aravis(std::string_view device_id,
                                                  const SourceOptions& options);
CameraResult<std::unique_ptr<Source>> open_libcamera(std::string_view index_or_id,
                                                     const SourceOptions& options);
CameraResult<std::unique_ptr<Source>> open_files(std::string_view glob_pattern,
                                                 const SourceOptions& options);
CameraResult<std::unique_ptr<Source>> open_video(std::string_view path,
                                                 const SourceOptions& options);
CameraResult<std::unique_ptr<Source>> open_stereo_files(std::string_view left_glob,
                                                        std::string_view right_glob,
                                                        const SourceOptions& options);
CameraResult<std::unique_ptr<Source>> open_synthetic(std::string_view name,
                                                     const SourceOptions& options);
void list_aravis(std::vector<DeviceInfo>* out, std::vector<std::string>* notes);
void list_libcamera(std::vector<DeviceInfo>* out, std::vector<std::string>* notes);

}  // namespace argraph::camera::detail

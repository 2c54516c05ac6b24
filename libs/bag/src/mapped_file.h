#pragma once
// A read-only memory map of a whole file (shared by readers).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include <argraph/bag/mcap.h>

namespace argraph::bag {

struct MappedFile {
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
  static BagResult<std::shared_ptr<MappedFile>> open(const std::string& path);
  MappedFile() = default;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile();
};

}  // namespace argraph::bag

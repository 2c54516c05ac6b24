#pragma once
// One GL object: a vertex array with its buffers (positions at location 0, normals at 1,
// texture coordinates at 2, indices). Context must be current on the calling thread.

#include <cstdint>
#include <span>

#include <epoxy/gl.h>

namespace argraph::render::gl {

class MeshBuffer {
 public:
  MeshBuffer();
  MeshBuffer(MeshBuffer&& o) noexcept { *this = static_cast<MeshBuffer&&>(o); }
  MeshBuffer& operator=(MeshBuffer&& o) noexcept;
  MeshBuffer(const MeshBuffer&) = delete;
  MeshBuffer& operator=(const MeshBuffer&) = delete;
  ~MeshBuffer();

  /// Replaces the contents. positions xyz per vertex; normals xyz (or empty: a constant
  /// normal); uvs uv (or empty); indices 3 per triangle. `dynamic` hints per-frame updates.
  void upload(std::span<const float> positions, std::span<const float> normals,
              std::span<const float> uvs, std::span<const std::uint32_t> indices, bool dynamic);
  /// Replaces the indices only (e.g. level 0 by level 0 followed by coarser levels).
  void replace_indices(std::span<const std::uint32_t> indices);
  /// Draws all triangles (the caller binds the program).
  void draw() const { draw_range(0, index_count_); }
  /// Draws `count` indices from index `first` (a level of detail stored after level 0).
  void draw_range(std::size_t first, std::size_t count) const;
  std::size_t index_count() const { return index_count_; }

 private:
  GLuint vao_ = 0;
  GLuint buffers_[4] = {0, 0, 0, 0};  // positions, normals, uvs, indices
  std::size_t index_count_ = 0;
  bool has_normals_ = false;
  bool has_uvs_ = false;
};

}  // namespace argraph::render::gl

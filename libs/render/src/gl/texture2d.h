#pragma once
// One GL object: an immutable-storage 2D texture (one level, nearest filtering, clamp to
// edge). Context must be current on the calling thread.

#include <epoxy/gl.h>

namespace argraph::render::gl {

class Texture2D {
 public:
  Texture2D() = default;
  /// Allocates width x height of internal_format (GL_RGBA8, GL_R8, GL_R32F, ...).
  Texture2D(GLenum internal_format, int width_px, int height_px);
  Texture2D(Texture2D&& o) noexcept { *this = static_cast<Texture2D&&>(o); }
  Texture2D& operator=(Texture2D&& o) noexcept;
  Texture2D(const Texture2D&) = delete;
  Texture2D& operator=(const Texture2D&) = delete;
  ~Texture2D();

  /// Replaces the whole image; first row = texture row 0. Rows are `row_length_px` pixels
  /// apart in `pixels` (0: tightly packed), so a sub-rectangle of a larger image can be given.
  void upload(GLenum format, GLenum type, const void* pixels, int row_length_px = 0);
  /// Replaces the w x h pixels at (x, y) (texture row y first); rows `row_length_px` pixels
  /// apart in `pixels` (0: w).
  void upload_rect(int x, int y, int w, int h, GLenum format, GLenum type, const void* pixels,
                   int row_length_px = 0);
  void bind(GLuint unit) const { glBindTextureUnit(unit, id_); }
  GLuint id() const { return id_; }
  int width_px() const { return width_; }
  int height_px() const { return height_; }

 private:
  GLuint id_ = 0;
  int width_ = 0;
  int height_ = 0;
};

}  // namespace argraph::render::gl

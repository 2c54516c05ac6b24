#pragma once
// One GL object: a framebuffer with colour attachments taken from textures and a
// GL_DEPTH_COMPONENT32F renderbuffer. Context must be current on the calling thread.

#include <vector>

#include <epoxy/gl.h>

#include <argraph/render/error.h>

#include "gl/texture2d.h"

namespace argraph::render::gl {

class Framebuffer {
 public:
  Framebuffer() = default;
  /// Attaches colour[i] to GL_COLOR_ATTACHMENT0 + i (all of one size) and `depth` (a
  /// GL_DEPTH_COMPONENT32F texture, so that depth can be uploaded) or, when null, a 32F depth
  /// renderbuffer; fails with kGl when incomplete. The textures must outlive the framebuffer.
  static RenderResult<Framebuffer> create(const std::vector<const Texture2D*>& colour,
                                          const Texture2D* depth = nullptr);
  Framebuffer(Framebuffer&& o) noexcept { *this = static_cast<Framebuffer&&>(o); }
  Framebuffer& operator=(Framebuffer&& o) noexcept;
  Framebuffer(const Framebuffer&) = delete;
  Framebuffer& operator=(const Framebuffer&) = delete;
  ~Framebuffer();

  void bind() const { glBindFramebuffer(GL_FRAMEBUFFER, id_); }
  /// Enables drawing into attachment i when bit i of `mask` is set (others get GL_NONE, so
  /// fragment outputs to them cost nothing).
  void set_draw_buffers(unsigned mask);
  /// Reads attachment `index` (rows bottom-up in GL = image rows top-down as the renderer
  /// draws them) into memory whose rows are `row_length_px` pixels apart (0: tightly packed),
  /// so that it can land in a sub-rectangle of a larger image.
  void read(int index, GLenum format, GLenum type, void* pixels, int row_length_px = 0) const;
  /// The same for the w x h pixels at (x, y) only.
  void read_rect(int index, int x, int y, int w, int h, GLenum format, GLenum type, void* pixels,
                 int row_length_px = 0) const;
  int width_px() const { return width_; }
  int height_px() const { return height_; }
  GLuint id() const { return id_; }

 private:
  GLuint id_ = 0;
  GLuint depth_ = 0;
  int width_ = 0;
  int height_ = 0;
  int attachments_ = 0;
  unsigned draw_mask_ = ~0u;
};

}  // namespace argraph::render::gl

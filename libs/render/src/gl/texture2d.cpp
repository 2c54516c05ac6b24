#include "gl/texture2d.h"

namespace argraph::render::gl {

Texture2D::Texture2D(GLenum internal_format, int width_px, int height_px)
    : width_(width_px), height_(height_px) {
  glCreateTextures(GL_TEXTURE_2D, 1, &id_);
  glTextureStorage2D(id_, 1, internal_format, width_px, height_px);
  glTextureParameteri(id_, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTextureParameteri(id_, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTextureParameteri(id_, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(id_, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

Texture2D& Texture2D::operator=(Texture2D&& o) noexcept {
  if (this != &o) {
    if (id_) glDeleteTextures(1, &id_);
    id_ = o.id_;
    width_ = o.width_;
    height_ = o.height_;
    o.id_ = 0;
  }
  return *this;
}

Texture2D::~Texture2D() {
  if (id_) glDeleteTextures(1, &id_);
}

void Texture2D::upload(GLenum format, GLenum type, const void* pixels, int row_length_px) {
  upload_rect(0, 0, width_, height_, format, type, pixels, row_length_px);
}

void Texture2D::upload_rect(int x, int y, int w, int h, GLenum format, GLenum type,
                            const void* pixels, int row_length_px) {
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, row_length_px);
  glTextureSubImage2D(id_, 0, x, y, w, h, format, type, pixels);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
}

}  // namespace argraph::render::gl

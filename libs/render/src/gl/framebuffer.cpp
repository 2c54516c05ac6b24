#include "gl/framebuffer.h"

#include <string>

namespace argraph::render::gl {

RenderResult<Framebuffer> Framebuffer::create(const std::vector<const Texture2D*>& colour,
                                              const Texture2D* depth) {
  if (colour.empty()) return fail(RenderError::kInvalidArgument, "framebuffer without colour");
  Framebuffer fb;
  fb.width_ = colour[0]->width_px();
  fb.height_ = colour[0]->height_px();
  glCreateFramebuffers(1, &fb.id_);
  std::vector<GLenum> draw;
  for (size_t i = 0; i < colour.size(); ++i) {
    glNamedFramebufferTexture(fb.id_, GL_COLOR_ATTACHMENT0 + GLenum(i), colour[i]->id(), 0);
    draw.push_back(GL_COLOR_ATTACHMENT0 + GLenum(i));
  }
  glNamedFramebufferDrawBuffers(fb.id_, GLsizei(draw.size()), draw.data());
  fb.attachments_ = int(colour.size());
  if (depth != nullptr) {
    glNamedFramebufferTexture(fb.id_, GL_DEPTH_ATTACHMENT, depth->id(), 0);
  } else {
    glCreateRenderbuffers(1, &fb.depth_);
    glNamedRenderbufferStorage(fb.depth_, GL_DEPTH_COMPONENT32F, fb.width_, fb.height_);
    glNamedFramebufferRenderbuffer(fb.id_, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, fb.depth_);
  }
  GLenum status = glCheckNamedFramebufferStatus(fb.id_, GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    return fail(RenderError::kGl, "framebuffer incomplete (status " + std::to_string(status) + ")");
  }
  return fb;
}

Framebuffer& Framebuffer::operator=(Framebuffer&& o) noexcept {
  if (this != &o) {
    if (id_) glDeleteFramebuffers(1, &id_);
    if (depth_) glDeleteRenderbuffers(1, &depth_);
    id_ = o.id_;
    depth_ = o.depth_;
    width_ = o.width_;
    height_ = o.height_;
    attachments_ = o.attachments_;
    draw_mask_ = o.draw_mask_;
    o.id_ = 0;
    o.depth_ = 0;
  }
  return *this;
}

Framebuffer::~Framebuffer() {
  if (id_) glDeleteFramebuffers(1, &id_);
  if (depth_) glDeleteRenderbuffers(1, &depth_);
}

void Framebuffer::set_draw_buffers(unsigned mask) {
  if (mask == draw_mask_) return;
  draw_mask_ = mask;
  std::vector<GLenum> draw;
  for (int i = 0; i < attachments_; ++i) {
    draw.push_back((mask >> i) & 1u ? GL_COLOR_ATTACHMENT0 + GLenum(i) : GL_NONE);
  }
  glNamedFramebufferDrawBuffers(id_, GLsizei(draw.size()), draw.data());
}

void Framebuffer::read(int index, GLenum format, GLenum type, void* pixels,
                       int row_length_px) const {
  read_rect(index, 0, 0, width_, height_, format, type, pixels, row_length_px);
}

void Framebuffer::read_rect(int index, int x, int y, int w, int h, GLenum format, GLenum type,
                            void* pixels, int row_length_px) const {
  glBindFramebuffer(GL_READ_FRAMEBUFFER, id_);
  glNamedFramebufferReadBuffer(id_, GL_COLOR_ATTACHMENT0 + GLenum(index));
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ROW_LENGTH, row_length_px);
  glReadPixels(x, y, w, h, format, type, pixels);
  glPixelStorei(GL_PACK_ROW_LENGTH, 0);
}

}  // namespace argraph::render::gl

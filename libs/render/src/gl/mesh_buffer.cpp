#include "gl/mesh_buffer.h"

namespace argraph::render::gl {

MeshBuffer::MeshBuffer() {
  glCreateVertexArrays(1, &vao_);
  glCreateBuffers(4, buffers_);
}

MeshBuffer& MeshBuffer::operator=(MeshBuffer&& o) noexcept {
  if (this != &o) {
    if (vao_) glDeleteVertexArrays(1, &vao_);
    if (buffers_[0]) glDeleteBuffers(4, buffers_);
    vao_ = o.vao_;
    for (int i = 0; i < 4; ++i) {
      buffers_[i] = o.buffers_[i];
      o.buffers_[i] = 0;
    }
    index_count_ = o.index_count_;
    has_normals_ = o.has_normals_;
    has_uvs_ = o.has_uvs_;
    o.vao_ = 0;
  }
  return *this;
}

MeshBuffer::~MeshBuffer() {
  if (vao_) glDeleteVertexArrays(1, &vao_);
  if (buffers_[0]) glDeleteBuffers(4, buffers_);
}

void MeshBuffer::upload(std::span<const float> positions, std::span<const float> normals,
                        std::span<const float> uvs, std::span<const std::uint32_t> indices,
                        bool dynamic) {
  const GLenum usage = dynamic ? GL_STREAM_DRAW : GL_STATIC_DRAW;
  auto attrib = [&](GLuint loc, GLuint buf, std::span<const float> data, GLint comps,
                    const float* fallback) {
    if (data.empty()) {
      (void)fallback;
      glDisableVertexArrayAttrib(vao_, loc);
      return;
    }
    glNamedBufferData(buf, GLsizeiptr(data.size_bytes()), data.data(), usage);
    glVertexArrayVertexBuffer(vao_, loc, buf, 0, GLsizei(comps * sizeof(float)));
    glVertexArrayAttribFormat(vao_, loc, comps, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(vao_, loc, loc);
    glEnableVertexArrayAttrib(vao_, loc);
  };
  const float zero[3] = {0, 0, 0};
  const float toward_camera[3] = {0, 0, -1};
  attrib(0, buffers_[0], positions, 3, zero);
  attrib(1, buffers_[1], normals, 3, toward_camera);
  attrib(2, buffers_[2], uvs, 2, zero);
  glNamedBufferData(buffers_[3], GLsizeiptr(indices.size_bytes()), indices.data(), usage);
  glVertexArrayElementBuffer(vao_, buffers_[3]);
  index_count_ = indices.size();
  has_normals_ = !normals.empty();
  has_uvs_ = !uvs.empty();
}

void MeshBuffer::replace_indices(std::span<const std::uint32_t> indices) {
  glNamedBufferData(buffers_[3], GLsizeiptr(indices.size_bytes()), indices.data(), GL_STATIC_DRAW);
  index_count_ = indices.size();
}

void MeshBuffer::draw_range(std::size_t first, std::size_t count) const {
  if (count == 0) return;
  glBindVertexArray(vao_);
  // Disabled attributes read the context-wide current value: set it for this mesh.
  if (!has_normals_) glVertexAttrib3f(1, 0.0f, 0.0f, -1.0f);
  if (!has_uvs_) glVertexAttrib2f(2, 0.0f, 0.0f);
  glDrawElements(GL_TRIANGLES, GLsizei(count), GL_UNSIGNED_INT,
                 reinterpret_cast<const void*>(first * sizeof(std::uint32_t)));
}

}  // namespace argraph::render::gl

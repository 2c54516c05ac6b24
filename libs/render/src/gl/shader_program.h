#pragma once
// One GL object: a linked shader program (vertex + optional fragment stage). Owns the GL
// name; needs the context current on the calling thread for every call, destructor included.

#include <string>

#include <epoxy/gl.h>

#include <argraph/render/error.h>

namespace argraph::render::gl {

class ShaderProgram {
 public:
  /// Compiles and links; fragment_src may be empty (depth-only). Errors carry the info log.
  static RenderResult<ShaderProgram> create(const std::string& name, const char* vertex_src,
                                            const char* fragment_src);
  ShaderProgram() = default;
  ShaderProgram(ShaderProgram&& o) noexcept : id_(o.id_) { o.id_ = 0; }
  ShaderProgram& operator=(ShaderProgram&& o) noexcept;
  ShaderProgram(const ShaderProgram&) = delete;
  ShaderProgram& operator=(const ShaderProgram&) = delete;
  ~ShaderProgram();

  GLuint id() const { return id_; }
  void use() const { glUseProgram(id_); }
  /// Location of a uniform, -1 when absent (optimised out).
  GLint uniform(const char* name) const { return glGetUniformLocation(id_, name); }

 private:
  GLuint id_ = 0;
};

}  // namespace argraph::render::gl

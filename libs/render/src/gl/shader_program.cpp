#include "gl/shader_program.h"

#include <vector>

namespace argraph::render::gl {

namespace {

std::string info_log(GLuint object, bool program) {
  GLint len = 0;
  if (program) {
    glGetProgramiv(object, GL_INFO_LOG_LENGTH, &len);
  } else {
    glGetShaderiv(object, GL_INFO_LOG_LENGTH, &len);
  }
  std::vector<char> log(static_cast<size_t>(len > 0 ? len : 1), '\0');
  if (program) {
    glGetProgramInfoLog(object, len, nullptr, log.data());
  } else {
    glGetShaderInfoLog(object, len, nullptr, log.data());
  }
  return std::string(log.data());
}

RenderResult<GLuint> compile(const std::string& name, GLenum stage, const char* src) {
  GLuint s = glCreateShader(stage);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    std::string log = info_log(s, false);
    glDeleteShader(s);
    return fail(RenderError::kGl, "shader '" + name + "' (" +
                                      (stage == GL_VERTEX_SHADER ? "vertex" : "fragment") +
                                      ") does not compile: " + log);
  }
  return s;
}

}  // namespace

RenderResult<ShaderProgram> ShaderProgram::create(const std::string& name, const char* vertex_src,
                                                  const char* fragment_src) {
  auto vs = compile(name, GL_VERTEX_SHADER, vertex_src);
  if (!vs) return unexpected(vs.error());
  GLuint fs = 0;
  if (fragment_src != nullptr && fragment_src[0] != '\0') {
    auto f = compile(name, GL_FRAGMENT_SHADER, fragment_src);
    if (!f) {
      glDeleteShader(*vs);
      return unexpected(f.error());
    }
    fs = *f;
  }
  ShaderProgram p;
  p.id_ = glCreateProgram();
  glAttachShader(p.id_, *vs);
  if (fs) glAttachShader(p.id_, fs);
  glLinkProgram(p.id_);
  glDeleteShader(*vs);
  if (fs) glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(p.id_, GL_LINK_STATUS, &ok);
  if (!ok) return fail(RenderError::kGl, "shader '" + name + "' does not link: " + info_log(p.id_, true));
  return p;
}

ShaderProgram& ShaderProgram::operator=(ShaderProgram&& o) noexcept {
  if (this != &o) {
    if (id_) glDeleteProgram(id_);
    id_ = o.id_;
    o.id_ = 0;
  }
  return *this;
}

ShaderProgram::~ShaderProgram() {
  if (id_) glDeleteProgram(id_);
}

}  // namespace argraph::render::gl

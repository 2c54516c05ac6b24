#pragma once
// Error codes of argraph::render. Every failing call returns Result<T, RenderError> with a
// message naming the input and what was expected.

#include <argraph/core/expected.h>

namespace argraph::render {

enum class RenderError {
  kNoDisplay,        // no EGL platform/display could be initialised
  kNoContext,        // no OpenGL 4.5 core context could be created or made current
  kGl,               // a GL call failed (shader compile/link, incomplete framebuffer, GL error)
  kInvalidArgument,  // bad options, camera, sizes or ids
  kModel,            // a model file could not be read or has no triangles
};

template <class T>
using RenderResult = Result<T, RenderError>;

}  // namespace argraph::render

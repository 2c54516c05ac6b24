#pragma once
// GLSL sources of the renderer (OpenGL 4.5 core). Colours are kept in B, G, R, A order
// throughout (the layer is RGBA8 holding B, G, R and the mask as alpha), so readback needs
// no swizzle. Object fragments write the layer at location 0.

#include <string>

namespace argraph::render::shaders {

// Full-screen triangle writing the depth map into the depth buffer (colour writes off):
// window depth d = a - b / z; unknown depth (NaN, inf, <= 0) -> 1 (far), never occludes.
inline constexpr const char* kDepthPassVertex = R"(#version 450 core
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
)";

inline constexpr const char* kDepthPassFragment = R"(#version 450 core
layout(binding = 1) uniform sampler2D u_depth;
uniform vec2 u_depth_ab;
void main() {
  float z = texelFetch(u_depth, ivec2(gl_FragCoord.xy), 0).r;
  gl_FragDepth = (z > 0.0 && !isinf(z)) ? clamp(u_depth_ab.x - u_depth_ab.y / z, 0.0, 1.0) : 1.0;
}
)";

// Objects: one vertex stage for shaded and depth-only draws (invariant: equal depths).
// Lambert per vertex (Gouraud): one interpolated intensity instead of a position and a
// normal, which is what llvmpipe pays for per triangle; two-sided (normals turned toward the
// camera).
inline constexpr const char* kObjectVertex = R"(#version 450 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
uniform mat4 u_clip_from_object;
uniform mat4 u_camera_from_object;
uniform vec3 u_light_c;
uniform vec2 u_ambient_diffuse;
out float v_intensity;
out vec2 v_uv;
invariant gl_Position;
void main() {
  vec3 pc = (u_camera_from_object * vec4(a_position, 1.0)).xyz;
  vec3 n = normalize(mat3(u_camera_from_object) * a_normal);
  if (dot(n, pc) > 0.0) n = -n;
  v_intensity = u_ambient_diffuse.x + u_ambient_diffuse.y * max(dot(n, -u_light_c), 0.0);
  v_uv = a_uv;
  gl_Position = u_clip_from_object * vec4(a_position, 1.0);
}
)";

// The depth map test (DepthUpload::kFragmentTest): a fragment behind the real surface of its
// pixel (window depth d = a - b / z of the metric depth map; unknown never occludes) is
// discarded, as the LEQUAL depth test against the depth map would; only the objects' own
// pixels pay for it, not a full-screen pass.
// The source has no #version line: object_fragment_source() puts it first, then the
// variant's defines. Variants instead of uniform branches because llvmpipe runs both sides
// of a uniform `? :` (the texture was sampled for untextured parts too): the bench's zbuffer
// 640x480 / 10 objects frame redone in raw GL, 1.60 -> 1.47 ms (a constant-colour shader,
// the floor of shading cost, 1.27 ms).
//   TEXTURED    albedo from u_texture at v_uv (else u_color_bgra)
//   DEPTH_TEST  the depth map test above
inline constexpr const char* kObjectFragmentBody = R"(
#if DEPTH_TEST
layout(binding = 1) uniform sampler2D u_depth;
uniform vec2 u_depth_ab;
#endif
#if TEXTURED
layout(binding = 0) uniform sampler2D u_texture;
#else
uniform vec4 u_color_bgra;
#endif
in float v_intensity;
in vec2 v_uv;
layout(location = 0) out vec4 o_layer;  // B, G, R, mask
void main() {
#if DEPTH_TEST
  float z = texelFetch(u_depth, ivec2(gl_FragCoord.xy), 0).r;
  float d = (z > 0.0 && !isinf(z)) ? clamp(u_depth_ab.x - u_depth_ab.y / z, 0.0, 1.0) : 1.0;
  if (gl_FragCoord.z > d) discard;
#endif
#if TEXTURED
  vec3 albedo = texture(u_texture, v_uv).rgb;
#else
  vec3 albedo = u_color_bgra.rgb;
#endif
  o_layer = vec4(albedo * v_intensity, 1.0);
}
)";

/// The object fragment shader of one variant (see kObjectFragmentBody).
inline std::string object_fragment_source(bool textured, bool depth_test) {
  return std::string("#version 450 core\n#define TEXTURED ") + (textured ? "1" : "0") +
         "\n#define DEPTH_TEST " + (depth_test ? "1" : "0") + "\n" + kObjectFragmentBody;
}

}  // namespace argraph::render::shaders

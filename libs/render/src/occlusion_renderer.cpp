// Occlusion logic: passes per occlusion mode over the GL objects of src/gl/.
#include <argraph/render/occlusion_renderer.h>

#include <malloc.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <vector>

#include <epoxy/gl.h>
#include <meshoptimizer.h>
#include <glm/glm.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include <argraph/render/level_of_detail.h>

#include "distortion_warp.h"
#include "gl/framebuffer.h"
#include "gl/mesh_buffer.h"
#include "gl/shader_program.h"
#include "gl/texture2d.h"
#include "lod_builder.h"
#include "shaders.h"

namespace argraph::render {

const char* to_string(OcclusionMode mode) {
  switch (mode) {
    case OcclusionMode::kNone: return "none";
    case OcclusionMode::kModel: return "model";
    case OcclusionMode::kZBuffer: return "zbuffer";
    case OcclusionMode::kMesh: return "mesh";
    case OcclusionMode::kMixed: return "mixed";
  }
  return "?";
}

RenderResult<OcclusionMode> parse_occlusion_mode(std::string_view text) {
  for (auto m : {OcclusionMode::kNone, OcclusionMode::kModel, OcclusionMode::kZBuffer,
                 OcclusionMode::kMesh, OcclusionMode::kMixed}) {
    if (text == to_string(m)) return m;
  }
  return fail(RenderError::kInvalidArgument, "occlusion mode '" + std::string(text) +
                                                 "': expected none, model, zbuffer, mesh or mixed");
}

bool RendererOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (!(near_m > 0) || !(far_m > near_m) || !std::isfinite(far_m))
    return bad("need 0 < near_m < far_m < inf (near " + std::to_string(near_m) + ", far " +
               std::to_string(far_m) + ")");
  if (!(ambient >= 0) || !(diffuse >= 0)) return bad("ambient and diffuse must be >= 0");
  const auto& l = light_direction_camera;
  if (!(l[0] * l[0] + l[1] * l[1] + l[2] * l[2] > 0)) return bad("light direction is zero");
  return egl.IsValid(error);
}

namespace {

struct Lod {
  std::size_t first = 0;  // first index in the part's index buffer
  std::size_t count = 0;  // indices
  double error_m = 0;     // geometric error of this level, metres (model frame)
};

struct GpuPart {
  gl::MeshBuffer mesh;
  std::vector<Lod> lods;  // lods[0]: full detail; coarser ones after it
  glm::vec3 centre{0.0f};  // bounding sphere, model frame
  float radius = 0;
  gl::Texture2D texture;
  bool textured = false;
  std::array<float, 4> color_bgra{};
  std::uint64_t lod_job = 0;  // its levels' job on the LodBuilder while being built, else 0
  bool lod_failed = false;    // that build failed: full detail only
};

struct GpuModel {
  std::string name;  // for messages
  std::vector<GpuPart> parts;
};

std::array<float, 4> to_bgra(const std::array<float, 4>& rgba) {
  return {rgba[2], rgba[1], rgba[0], rgba[3]};
}

// Where a virtual object can show this frame.
struct ObjectView {
  bool in_view = false;           // some part between near and far and on the canvas
  cv::Rect rect;                  // canvas pixels it may cover (conservative)
  float z_min_m = 1e30f;          // its nearest possible depth, metres along z
  float z_max_m = -1e30f;         // its farthest possible depth, metres along z
  bool behind_depth_map = false;  // every pixel of rect has known depth nearer than z_min_m
  bool before_depth_map = false;  // no pixel of rect has known depth nearer than z_max_m
};

// True when the depth map is known and nearer than z_m at every pixel of rect, so that every
// fragment of an object no nearer than z_m fails the depth map's test (window depth is
// monotonic in z; the 1e-4 relative margin covers the shader's float arithmetic).
bool entirely_behind(const cv::Mat& depth_m, const cv::Rect& rect, float z_m) {
  const float limit = z_m * (1.0f - 1e-4f);
  for (int v = rect.y; v < rect.y + rect.height; ++v) {
    const float* z = depth_m.ptr<float>(v);
    for (int u = rect.x; u < rect.x + rect.width; ++u)
      if (!(z[u] > 0.0f && z[u] < limit)) return false;  // unknown (NaN, <= 0) or not nearer
  }
  return !rect.empty();
}

// True when no pixel of rect has known depth at or nearer than z_m, so that no fragment of an
// object no farther than z_m fails the depth map's test (the same margin as above): the
// object can be drawn without the test and gives the same pixels.
bool entirely_before(const cv::Mat& depth_m, const cv::Rect& rect, float z_m) {
  const float limit = z_m * (1.0f + 1e-4f);
  for (int v = rect.y; v < rect.y + rect.height; ++v) {
    const float* z = depth_m.ptr<float>(v);
    for (int u = rect.x; u < rect.x + rect.width; ++u)
      if (z[u] > 0.0f && z[u] <= limit) return false;  // known and not farther (NaN, inf: unknown)
  }
  return true;
}

bool uses_depth_map(OcclusionMode m) {
  return m == OcclusionMode::kZBuffer || m == OcclusionMode::kMixed;
}
bool uses_phantoms(OcclusionMode m) {
  return m == OcclusionMode::kModel || m == OcclusionMode::kMixed;
}

}  // namespace

struct OcclusionRenderer::Impl {
  EglContext context;
  RendererOptions options;
  PinholeProjection projection;  // the camera's (K or P), camera image size
  // Where the scene is drawn: `projection` itself, or with kDistorted and a distorted
  // camera the ideal canvas of `warp`, whose read-back virtual layer is then warped into the
  // camera's geometry on the CPU.
  PinholeProjection canvas;
  std::optional<DistortionWarp> warp;
  glm::mat4 clip_from_camera{1.0f};  // of `canvas`
  // The shaded program in its variants, indexed [textured][depth test] (shaders.h), with
  // their uniform locations.
  struct Shaded {
    gl::ShaderProgram program;
    GLint clip = -1, cam = -1, color = -1, light = -1, ad = -1, depth_ab = -1;
  };
  Shaded shaded[2][2];
  const Shaded* shaded_current = nullptr;  // in use during a group's shaded pass
  gl::ShaderProgram depth_only;
  gl::ShaderProgram depth_pass;  // depth map -> depth buffer
  GLint dp_ab = -1;
  GLuint empty_vao = 0;
  // The virtual layer: one RGBA8 attachment holding B, G, R and, as alpha, the mask (255
  // where a virtual object is visible, cleared to 0); composite, key and mask are made on the
  // CPU from it and the camera image. (One attachment: llvmpipe pays per fragment output.)
  // A frame draws into a framebuffer that covers only the canvas region its visible objects
  // can reach (whole 64 px tiles); the depth map is uploaded and the layer read back under
  // the objects' rectangles only (`rects`). Framebuffers are kept per size, the least
  // recently used dropped beyond kMaxTargets.
  struct Target {
    int width_px = 0, height_px = 0;
    gl::Texture2D depth_m_tex, depth_tex, key_tex;
    gl::Framebuffer fbo;  // after the textures it refers to: destroyed first
    std::uint64_t last_used = 0;
  };
  static constexpr std::size_t kMaxTargets = 8;
  std::vector<std::unique_ptr<Target>> targets;
  std::uint64_t target_clock = 0;
  RendererOptions::DepthUpload depth_path = RendererOptions::DepthUpload::kFragmentTest;
  cv::Mat window_depth;    // this frame's depth map as window depth (kCpu), framebuffer region
  std::vector<ObjectView> object_views;  // per virtual object, this frame
  std::vector<cv::Rect> rects;  // this frame: canvas rectangles the visible objects may cover
  cv::Mat depth_canvas;  // this frame's depth map moved onto the canvas (distortion)
  cv::Mat key_bgra;     // the virtual layer in the camera's geometry (B, G, R, mask)
  cv::Mat canvas_layer;  // distortion: the layer read back from the canvas
  std::unique_ptr<gl::MeshBuffer> depth_mesh;
  std::vector<GpuModel> models;
  std::vector<glm::mat4> camera_from_object;  // per virtual object, this frame

  GLint do_clip = -1, do_cam = -1;

  // Levels of detail built in the background (RendererOptions::lod_in_background): the
  // worker (made with the first job) and which part each job is for.
  struct LodJob {
    ModelId model = 0;
    std::size_t part = 0;
  };
  std::unique_ptr<detail::LodBuilder> lod_builder;
  std::map<std::uint64_t, LodJob> lod_jobs;
  std::string lod_failure;  // the first failed build, for wait_for_levels_of_detail()

  // Uploads finished levels and switches their parts to them (level 0 is the same triangles
  // in the same order as drawn meanwhile, so full-detail frames do not change).
  void install_lods(std::vector<detail::LodBuilder::Finished> finished) {
    for (auto& f : finished) {
      const auto it = lod_jobs.find(f.job);
      assert(it != lod_jobs.end() && "a finished LOD job the renderer did not submit");
      GpuModel& m = models[it->second.model];
      GpuPart& part = m.parts[it->second.part];
      part.lod_job = 0;
      if (!f.levels) {
        part.lod_failed = true;
        if (lod_failure.empty())
          lod_failure = "model '" + m.name + "' part " + std::to_string(it->second.part) +
                        ": levels of detail: " + f.levels.error().message;
      } else {
        assert(f.levels->levels[0].index_count == part.lods[0].count);
        part.mesh.replace_indices(f.levels->indices);
        part.lods.clear();
        for (const LodLevel& l : f.levels->levels)
          part.lods.push_back({l.first_index, l.index_count, l.error_m});
      }
      lod_jobs.erase(it);
    }
  }

  explicit Impl(EglContext c) : context(std::move(c)) {}
  ~Impl() {
    if (empty_vao) glDeleteVertexArrays(1, &empty_vao);
  }

  // The canvas changed size: framebuffers are made again on demand.
  RenderResult<void> resize(int w, int h) {
    targets.clear();
    auto t = target(w, h);  // fails early when GL cannot make one
    if (!t) return unexpected(t.error());
    return {};
  }

  // The framebuffer of w x h pixels, made when missing.
  RenderResult<Target*> target(int w, int h) {
    ++target_clock;
    for (auto& t : targets) {
      if (t->width_px == w && t->height_px == h) {
        t->last_used = target_clock;
        return t.get();
      }
    }
    auto t = std::make_unique<Target>();
    t->width_px = w;
    t->height_px = h;
    t->depth_m_tex = gl::Texture2D(GL_R32F, w, h);
    t->depth_tex = gl::Texture2D(GL_DEPTH_COMPONENT32F, w, h);
    t->key_tex = gl::Texture2D(GL_RGBA8, w, h);
    auto fb = gl::Framebuffer::create({&t->key_tex}, &t->depth_tex);
    if (!fb) return unexpected(fb.error());
    t->fbo = std::move(*fb);
    t->last_used = target_clock;
    if (targets.size() >= kMaxTargets) {
      auto oldest = std::min_element(targets.begin(), targets.end(), [](const auto& a, const auto& b) {
        return a->last_used < b->last_used;
      });
      targets.erase(oldest);
    }
    targets.push_back(std::move(t));
    return targets.back().get();
  }

  // Where an object can show on the canvas, from its parts' bounding spheres: the pixels whose
  // centres the projection of the camera-aligned cube around each sphere can reach, plus a
  // 1 px margin (the projection of a convex body in front of the camera is the hull of its
  // vertices' projections). A part reaching the near plane may cover any pixel; parts
  // entirely before near or beyond far show nothing.
  ObjectView view_of(const GpuModel& m, const glm::mat4& T_camera_object) const {
    ObjectView view;
    const double near = canvas.near_m, far = canvas.far_m;
    const cv::Rect whole(0, 0, canvas.width_px, canvas.height_px);
    for (const auto& part : m.parts) {
      const glm::vec3 c = glm::vec3(T_camera_object * glm::vec4(part.centre, 1.0f));
      const double r = double(part.radius) * 1.0001 + 1e-6;  // float rounding of centre/radius
      if (c.z + r <= near || c.z - r >= far) continue;
      view.z_min_m = std::min(view.z_min_m, float(c.z - r));
      view.z_max_m = std::max(view.z_max_m, float(c.z + r));
      cv::Rect rect = whole;
      if (c.z - r > near) {
        double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
        for (int k = 0; k < 8; ++k) {
          const double x = c.x + ((k & 1) ? r : -r), y = c.y + ((k & 2) ? r : -r);
          const double z = c.z + ((k & 4) ? r : -r);
          const double u = canvas.fx * x / z + canvas.cx, v = canvas.fy * y / z + canvas.cy;
          u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
        }
        auto clamp_px = [](double p, int hi) { return int(std::clamp(p, -1.0, double(hi))); };
        const int x0 = clamp_px(std::floor(u0) - 1, whole.width);
        const int x1 = clamp_px(std::ceil(u1) + 2, whole.width);
        const int y0 = clamp_px(std::floor(v0) - 1, whole.height);
        const int y1 = clamp_px(std::ceil(v1) + 2, whole.height);
        rect = cv::Rect(x0, y0, x1 - x0, y1 - y0) & whole;
      }
      if (rect.empty()) continue;
      view.rect |= rect;
      view.in_view = true;
    }
    return view;
  }

  FrameStats* stats = nullptr;  // of the frame being drawn

  // The coarsest level whose error projects below lod_max_error_px. A level's error_m
  // bounds how far any point of its surface is from the full surface and back (metres), so
  // it bounds how far silhouettes and depths move. A displacement e at camera point
  // (x, y, z) moves the image point by at most f e sqrt(1 + (x/z)^2 + (y/z)^2) / z px (the
  // largest singular value of the projection's Jacobian, times max(fx, fy)); the segment
  // between the two points lies in the part's bounding sphere, so z >= its nearest depth and
  // |x/z|, |y/z| are at most those of the sphere's box at that depth.
  const Lod& pick_lod(const GpuPart& part, const glm::mat4& T_camera_object) const {
    const float max_px = options.lod_max_error_px;
    if (max_px <= 0 || part.lods.size() == 1) return part.lods[0];
    const glm::vec3 c = glm::vec3(T_camera_object * glm::vec4(part.centre, 1.0f));
    const double z = double(c.z) - double(part.radius);
    if (z <= projection.near_m) return part.lods[0];
    const double tx = (std::abs(double(c.x)) + double(part.radius)) / z;
    const double ty = (std::abs(double(c.y)) + double(part.radius)) / z;
    const double px_per_m = std::max(canvas.fx, canvas.fy) * std::sqrt(1 + tx * tx + ty * ty) / z;
    size_t best = 0;
    for (size_t i = 1; i < part.lods.size(); ++i)
      if (part.lods[i].error_m * px_per_m <= max_px) best = i;
    return part.lods[best];
  }

  void draw_part(const GpuPart& part, const glm::mat4& T_camera_object) {
    const Lod& lod = pick_lod(part, T_camera_object);
    part.mesh.draw_range(lod.first, lod.count);
    if (stats) {
      if (part.lod_job) ++stats->parts_lod_pending;
      stats->triangles_drawn += lod.count / 3;
      stats->triangles_full += part.lods[0].count / 3;
    }
  }

  // Front faces wind clockwise in window space (see create()); a pose with a mirror
  // (det < 0, which a scene::Pose can hold) turns every triangle's winding over, so that
  // back-face culling would drop the faces that face the camera: wind the other way then.
  bool mirrored = false;  // glFrontFace is GL_CCW
  void set_winding(const glm::mat4& T_camera_object) {
    const bool m = glm::determinant(glm::mat3(T_camera_object)) < 0.0f;
    if (m != mirrored) glFrontFace(m ? GL_CCW : GL_CW);
    mirrored = m;
  }

  void draw_object_depth(const GpuModel& m, const glm::mat4& T_camera_object) {
    set_winding(T_camera_object);
    const glm::mat4 clip = clip_from_camera * T_camera_object;
    glUniformMatrix4fv(do_clip, 1, GL_FALSE, glm::value_ptr(clip));
    for (const auto& part : m.parts) draw_part(part, T_camera_object);
  }

  // Draws with the variant of the group's depth test (`depth_test`) that fits each part;
  // per-frame uniforms of the variants are set by the caller.
  void draw_object_shaded(const GpuModel& m, const glm::mat4& T_camera_object,
                          const std::optional<std::array<float, 4>>& color_rgba, bool depth_test) {
    set_winding(T_camera_object);
    const glm::mat4 clip = clip_from_camera * T_camera_object;
    for (const auto& part : m.parts) {
      const bool textured = part.textured && !color_rgba;
      const Shaded& sh = shaded[textured][depth_test];
      if (shaded_current != &sh) {
        sh.program.use();
        shaded_current = &sh;
      }
      glUniformMatrix4fv(sh.clip, 1, GL_FALSE, glm::value_ptr(clip));
      glUniformMatrix4fv(sh.cam, 1, GL_FALSE, glm::value_ptr(T_camera_object));
      if (textured) {
        part.texture.bind(0);
      } else {
        const auto c = color_rgba ? to_bgra(*color_rgba) : part.color_bgra;
        glUniform4f(sh.color, c[0], c[1], c[2], c[3]);
      }
      draw_part(part, T_camera_object);
    }
  }
};

namespace {

// Metric depth (z, metres) -> window depth of `p`; unknown (NaN, inf, <= 0) -> 1 (far),
// the formula of the depth pass. Rows split over OpenCV's threads.
void to_window_depth(const cv::Mat& depth_m, const PinholeProjection& p, cv::Mat* out) {
  out->create(depth_m.size(), CV_32FC1);
  const float a = float(p.far_m / (p.far_m - p.near_m)), b = a * float(p.near_m);
  cv::parallel_for_(cv::Range(0, depth_m.rows), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      const float* z = depth_m.ptr<float>(v);
      float* d = out->ptr<float>(v);
      for (int u = 0; u < depth_m.cols; ++u) {
        const float zz = z[u];
        float w = a - b / zz;
        w = w < 0.0f ? 0.0f : (w > 1.0f ? 1.0f : w);
        d[u] = (zz > 0.0f && zz <= 3.4e38f) ? w : 1.0f;  // false for NaN and inf
      }
    }
  });
}

// From the layer (B, G, R premultiplied by the mask, mask as alpha: 0 or 255 as drawn,
// in between where the distortion warp interpolated an edge), read only inside the `valid`
// rectangles (empty outside them; they do not overlap): the virtual layer is visible where
// alpha >= 128, in colour B G R * 255 / alpha.
// composite = image (BGR, grey or BGRA; black when empty) with the visible layer over it;
// key = the visible layer on black; mask = 255 where visible. Any may be null. Rows split over
// OpenCV's threads.
void compose(const cv::Mat& image, cv::Mat& layer, std::span<const cv::Rect> valid,
             cv::Mat* composite, cv::Mat* key, cv::Mat* mask) {
  if (composite) composite->create(layer.size(), CV_8UC3);
  if (key) key->create(layer.size(), CV_8UC3);
  if (mask) mask->create(layer.size(), CV_8UC1);
  const int channels = image.empty() ? 0 : image.channels();
  const int W = layer.cols;
  cv::parallel_for_(cv::Range(0, layer.rows), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      uchar* k = layer.ptr<uchar>(v);
      uchar* c = composite ? composite->ptr<uchar>(v) : nullptr;
      uchar* o = key ? key->ptr<uchar>(v) : nullptr;
      uchar* m = mask ? mask->ptr<uchar>(v) : nullptr;
      if (c) {
        if (channels == 3) {
          std::memcpy(c, image.ptr<uchar>(v), size_t(W) * 3);
        } else if (channels == 4) {
          const uchar* p = image.ptr<uchar>(v);
          for (int u = 0; u < W; ++u) c[3 * u] = p[4 * u], c[3 * u + 1] = p[4 * u + 1], c[3 * u + 2] = p[4 * u + 2];
        } else if (channels == 1) {
          const uchar* p = image.ptr<uchar>(v);
          for (int u = 0; u < W; ++u) c[3 * u] = c[3 * u + 1] = c[3 * u + 2] = p[u];
        } else {
          std::memset(c, 0, size_t(W) * 3);
        }
      }
      if (o) std::memset(o, 0, size_t(W) * 3);
      if (m) std::memset(m, 0, size_t(W));
      for (const cv::Rect& r : valid) {
        if (v < r.y || v >= r.y + r.height) continue;
        for (int u = r.x; u < r.x + r.width; ++u) {
          uchar* w = k + 4 * u;
          unsigned a = w[3];
          if (a == 0) continue;
          if (a != 255) {  // interpolated (distortion): visible from 128, un-premultiplied
            if (a < 128) continue;
            for (int ch = 0; ch < 3; ++ch) w[ch] = uchar(std::min(255u, (w[ch] * 255u + a / 2) / a));
            w[3] = 255;
          }
          if (c) c[3 * u] = w[0], c[3 * u + 1] = w[1], c[3 * u + 2] = w[2];
          if (o) o[3 * u] = w[0], o[3 * u + 1] = w[1], o[3 * u + 2] = w[2];
          if (m) m[u] = 255;
        }
      }
    }
  });
}

// Replaces overlapping rectangles by their bounding box until none overlap; more than
// kMaxRects become their one bounding box (few large reads beat many small ones).
void merge_overlapping(std::vector<cv::Rect>* rects) {
  constexpr std::size_t kMaxRects = 32;
  for (bool merged = true; merged;) {
    merged = false;
    for (size_t i = 0; i < rects->size() && !merged; ++i)
      for (size_t j = i + 1; j < rects->size() && !merged; ++j)
        if (((*rects)[i] & (*rects)[j]).area() > 0) {
          (*rects)[i] |= (*rects)[j];
          rects->erase(rects->begin() + long(j));
          merged = true;
        }
  }
  if (rects->size() > kMaxRects) {
    cv::Rect all;
    for (const auto& r : *rects) all |= r;
    *rects = {all};
  }
}

glm::mat4 to_glm(const scene::Pose& T) {
  glm::mat4 m(1.0f);
  const Eigen::Matrix4d& M = T.matrix();
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) m[c][r] = float(M(r, c));
  return m;
}

}  // namespace

RenderResult<OcclusionRenderer> OcclusionRenderer::create(const scene::CameraModel& camera,
                                                          const RendererOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(RenderError::kInvalidArgument, "renderer options: " + why);
  auto proj = projection_from_camera(camera, options.near_m, options.far_m, options.intrinsics);
  if (!proj) return unexpected(proj.error());
  if (options.tune_malloc) {
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
  }
  auto ctx = EglContext::create(options.egl);
  if (!ctx) return unexpected(ctx.error());
  auto impl = std::make_unique<Impl>(std::move(*ctx));
  impl->options = options;

  for (int textured = 0; textured < 2; ++textured) {
    for (int depth_test = 0; depth_test < 2; ++depth_test) {
      const std::string fs = shaders::object_fragment_source(textured, depth_test);
      auto sh = gl::ShaderProgram::create(std::string("shaded") + (textured ? ", textured" : "") +
                                              (depth_test ? ", depth test" : ""),
                                          shaders::kObjectVertex, fs.c_str());
      if (!sh) return unexpected(sh.error());
      auto& v = impl->shaded[textured][depth_test];
      v.program = std::move(*sh);
      v.clip = v.program.uniform("u_clip_from_object");
      v.cam = v.program.uniform("u_camera_from_object");
      v.color = v.program.uniform("u_color_bgra");
      v.light = v.program.uniform("u_light_c");
      v.ad = v.program.uniform("u_ambient_diffuse");
      v.depth_ab = v.program.uniform("u_depth_ab");
    }
  }
  auto zp = gl::ShaderProgram::create("depth pass", shaders::kDepthPassVertex,
                                      shaders::kDepthPassFragment);
  if (!zp) return unexpected(zp.error());
  impl->depth_pass = std::move(*zp);
  impl->dp_ab = impl->depth_pass.uniform("u_depth_ab");
  glCreateVertexArrays(1, &impl->empty_vao);
  impl->depth_path = options.depth_upload == RendererOptions::DepthUpload::kAuto
                         ? RendererOptions::DepthUpload::kFragmentTest
                         : options.depth_upload;
  auto dp = gl::ShaderProgram::create("depth-only", shaders::kObjectVertex, nullptr);
  if (!dp) return unexpected(dp.error());
  impl->depth_only = std::move(*dp);
  Impl& I = *impl;
  I.do_clip = I.depth_only.uniform("u_clip_from_object");
  I.do_cam = I.depth_only.uniform("u_camera_from_object");
  glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
  // Image rows go to GL rows unflipped, which mirrors the window: front faces wind clockwise.
  glFrontFace(GL_CW);
  glCullFace(GL_BACK);
  glDisable(GL_CULL_FACE);
  glDisable(GL_DITHER);

  OcclusionRenderer r(std::move(impl));
  auto cam = r.set_camera(camera);
  if (!cam) return unexpected(cam.error());
  if (glGetError() != GL_NO_ERROR) return fail(RenderError::kGl, "GL error while setting up");
  return r;
}

OcclusionRenderer::OcclusionRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
OcclusionRenderer::OcclusionRenderer(OcclusionRenderer&&) noexcept = default;
OcclusionRenderer& OcclusionRenderer::operator=(OcclusionRenderer&&) noexcept = default;
OcclusionRenderer::~OcclusionRenderer() {
  if (impl_) (void)impl_->context.make_current();  // GL objects die with a current context
}

RenderResult<void> OcclusionRenderer::set_camera(const scene::CameraModel& camera) {
  auto proj = projection_from_camera(camera, impl_->options.near_m, impl_->options.far_m,
                                     impl_->options.intrinsics);
  if (!proj) return unexpected(proj.error());
  std::optional<DistortionWarp> warp;
  if (impl_->options.intrinsics == Intrinsics::kDistorted && !camera.undistorted()) {
    auto w = DistortionWarp::create(camera, *proj);
    if (!w) return unexpected(w.error());
    warp = std::move(*w);
  }
  const PinholeProjection canvas = warp ? warp->canvas : *proj;
  const bool resize = canvas.width_px != impl_->canvas.width_px ||
                      canvas.height_px != impl_->canvas.height_px;
  impl_->projection = *proj;
  impl_->canvas = canvas;
  impl_->warp = std::move(warp);
  impl_->clip_from_camera = glm::make_mat4(canvas.clip_from_camera().data());
  if (resize) return impl_->resize(canvas.width_px, canvas.height_px);
  return {};
}

void OcclusionRenderer::set_mode(OcclusionMode mode) { impl_->options.mode = mode; }

RenderResult<ModelId> OcclusionRenderer::add_model(const Model& model) {
  Impl& I = *impl_;
  if (model.parts.empty() || model.triangle_count() == 0) {
    return fail(RenderError::kModel, "model '" + model.name + "' has no triangles");
  }
  for (const auto& part : model.parts) {
    const size_t nv = part.positions_m.size() / 3;
    if (part.positions_m.size() % 3 != 0 || part.indices.size() % 3 != 0 ||
        (!part.normals.empty() && part.normals.size() != part.positions_m.size()) ||
        (!part.uvs.empty() && part.uvs.size() / 2 != nv)) {
      return fail(RenderError::kModel, "model '" + model.name +
                                           "': positions/normals/uvs/indices have inconsistent sizes");
    }
    for (auto i : part.indices) {
      if (i >= nv) {
        return fail(RenderError::kModel, "model '" + model.name + "': index " + std::to_string(i) +
                                             " out of range (" + std::to_string(nv) + " vertices)");
      }
    }
    for (size_t i = 0; i < part.positions_m.size(); ++i)
      if (!std::isfinite(part.positions_m[i]))
        return fail(RenderError::kModel,
                    "model '" + model.name + "': vertex " + std::to_string(i / 3) +
                        " has a non-finite coordinate; expected finite positions");
  }
  // Levels of detail with their measured error (none when LOD is off).
  LodOptions lod_options;
  if (!(I.options.lod_max_error_px > 0)) lod_options.min_source_triangles = SIZE_MAX;
  GpuModel gm;
  gm.name = model.name;
  std::vector<size_t> background;  // parts whose levels the worker builds
  for (const auto& part : model.parts) {
    const size_t nv = part.positions_m.size() / 3;
    GpuPart gp;
    const bool textured = !part.texture_bgr.empty() && !part.uvs.empty();
    std::vector<std::uint32_t> indices;
    if (I.options.lod_in_background && part.triangle_count() >= lod_options.min_source_triangles) {
      // Level 0 now, ordered as build_levels_of_detail orders it (the same call), so that
      // frames at full detail stay the same when the levels arrive.
      indices.resize(part.indices.size());
      meshopt_optimizeVertexCache(indices.data(), part.indices.data(), part.indices.size(), nv);
      gp.lods.push_back({0, indices.size(), 0.0});
      background.push_back(gm.parts.size());
    } else {
      auto lods = build_levels_of_detail(part.positions_m, part.indices, lod_options);
      if (!lods)
        return fail(RenderError::kModel, "model '" + model.name + "': " + lods.error().message);
      for (const LodLevel& l : lods->levels)
        gp.lods.push_back({l.first_index, l.index_count, l.error_m});
      indices = std::move(lods->indices);
    }
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (size_t v = 0; v < nv; ++v) {
      const glm::vec3 p = glm::make_vec3(&part.positions_m[3 * v]);
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
    gp.centre = (lo + hi) * 0.5f;
    gp.radius = glm::length(hi - lo) * 0.5f;
    gp.mesh.upload(part.positions_m, part.normals, textured ? std::span<const float>(part.uvs)
                                                            : std::span<const float>(),
                   indices, false);
    gp.color_bgra = to_bgra(part.color_rgba);
    if (textured) {
      cv::Mat bgra;
      if (part.texture_bgr.channels() == 4) {
        bgra = part.texture_bgr.clone();
      } else {
        cv::cvtColor(part.texture_bgr, bgra, part.texture_bgr.channels() == 1 ? cv::COLOR_GRAY2BGRA
                                                                             : cv::COLOR_BGR2BGRA);
      }
      gp.texture = gl::Texture2D(GL_RGBA8, bgra.cols, bgra.rows);
      gp.texture.upload(GL_RGBA, GL_UNSIGNED_BYTE, bgra.data);
      glTextureParameteri(gp.texture.id(), GL_TEXTURE_MIN_FILTER, GL_LINEAR);
      glTextureParameteri(gp.texture.id(), GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTextureParameteri(gp.texture.id(), GL_TEXTURE_WRAP_S, GL_REPEAT);
      glTextureParameteri(gp.texture.id(), GL_TEXTURE_WRAP_T, GL_REPEAT);
      gp.textured = true;
    }
    gm.parts.push_back(std::move(gp));
  }
  const auto id = ModelId(I.models.size());
  for (const size_t k : background) {
    if (!I.lod_builder) I.lod_builder = std::make_unique<detail::LodBuilder>(lod_options);
    const ModelPart& part = model.parts[k];
    gm.parts[k].lod_job = I.lod_builder->submit(part.positions_m, part.indices);
    I.lod_jobs[gm.parts[k].lod_job] = {id, k};
  }
  I.models.push_back(std::move(gm));
  return id;
}

RenderResult<void> OcclusionRenderer::wait_for_levels_of_detail() {
  Impl& I = *impl_;
  if (I.lod_builder) I.install_lods(I.lod_builder->wait_all());
  const GLenum err = glGetError();
  if (err != GL_NO_ERROR)
    return fail(RenderError::kGl,
                "GL error " + std::to_string(err) + " uploading levels of detail");
  if (!I.lod_failure.empty()) return fail(RenderError::kModel, I.lod_failure);
  return {};
}

RenderResult<LodState> OcclusionRenderer::lod_state(ModelId id) const {
  const Impl& I = *impl_;
  if (id >= I.models.size())
    return fail(RenderError::kInvalidArgument, "lod_state: unknown model id " + std::to_string(id) +
                                                   " (" + std::to_string(I.models.size()) +
                                                   " models)");
  bool pending = false, failed = false, levels = false;
  for (const GpuPart& part : I.models[id].parts) {
    pending |= part.lod_job != 0;
    failed |= part.lod_failed;
    levels |= part.lods.size() > 1;
  }
  return failed    ? LodState::kFailed
         : pending ? LodState::kPending
         : levels  ? LodState::kReady
                   : LodState::kNone;
}

RenderResult<void> OcclusionRenderer::render(const FrameInput& frame, const OutputSelection& select,
                                             FrameOutputs* out) {
  Impl& I = *impl_;
  const int W = I.projection.width_px, H = I.projection.height_px;  // camera image
  const int CW = I.canvas.width_px, CH = I.canvas.height_px;        // where the scene is drawn
  auto size_str = [](int w, int h) { return std::to_string(w) + "x" + std::to_string(h); };
  // --- validate -------------------------------------------------------------------------
  if (!frame.image.empty()) {
    if (frame.image.cols != W || frame.image.rows != H)
      return fail(RenderError::kInvalidArgument, "image is " + size_str(frame.image.cols, frame.image.rows) +
                                                     ", camera is " + size_str(W, H));
    if (frame.image.depth() != CV_8U || (frame.image.channels() != 1 && frame.image.channels() != 3 &&
                                         frame.image.channels() != 4))
      return fail(RenderError::kInvalidArgument, "image must be 8-bit with 1, 3 or 4 channels");
  }
  if (!frame.depth_m.empty()) {
    if (frame.depth_m.cols != W || frame.depth_m.rows != H)
      return fail(RenderError::kInvalidArgument, "depth map is " +
                                                     size_str(frame.depth_m.cols, frame.depth_m.rows) +
                                                     ", camera is " + size_str(W, H));
    if (frame.depth_m.type() != CV_32FC1)
      return fail(RenderError::kInvalidArgument, "depth map must be CV_32FC1 (metres)");
  }
  const auto& mesh = frame.depth_mesh;
  if (mesh.vertices_m.size() % 3 != 0 || mesh.indices.size() % 3 != 0)
    return fail(RenderError::kInvalidArgument, "depth mesh: vertices and indices must come in threes");
  {
    const size_t nv = mesh.vertices_m.size() / 3;
    for (auto i : mesh.indices)
      if (i >= nv)
        return fail(RenderError::kInvalidArgument, "depth mesh: index " + std::to_string(i) +
                                                       " out of range (" + std::to_string(nv) +
                                                       " vertices)");
  }
  for (const auto& o : frame.objects)
    if (o.model >= I.models.size())
      return fail(RenderError::kInvalidArgument, "virtual object: unknown model id " + std::to_string(o.model));
  for (const auto& p : frame.phantoms)
    if (p.model >= I.models.size())
      return fail(RenderError::kInvalidArgument, "phantom: unknown model id " + std::to_string(p.model));
  if (out == nullptr) return fail(RenderError::kInvalidArgument, "no FrameOutputs given");

  // Levels of detail that finished building since the last frame are used from this one.
  if (I.lod_builder) I.install_lods(I.lod_builder->take_finished());

  // --- where each virtual object can be seen; grouping by occlusion mode -------------------
  const glm::mat4 T_camera_world = to_glm(frame.T_camera_world);
  auto camera_pose = [&](const scene::Pose& T, ParentFrame parent) {
    const glm::mat4 m = to_glm(T);
    return parent == ParentFrame::kWorld ? T_camera_world * m : m;
  };
  const bool have_depth = !frame.depth_m.empty();
  const cv::Rect whole(0, 0, CW, CH);
  I.camera_from_object.resize(frame.objects.size());
  I.object_views.resize(frame.objects.size());
  bool any_in_view = false, depth_map_objects = false;
  for (size_t i = 0; i < frame.objects.size(); ++i) {
    const auto& o = frame.objects[i];
    I.camera_from_object[i] = camera_pose(o.T_parent_object, o.parent);
    ObjectView& view = I.object_views[i];
    // Without culling every object is drawn on the whole canvas: no need to look where.
    view = I.options.cull_objects ? I.view_of(I.models[o.model], I.camera_from_object[i])
                                  : ObjectView{true, whole};
    any_in_view |= view.in_view;
    depth_map_objects |= view.in_view && uses_depth_map(o.occlusion.value_or(I.options.mode));
  }

  // The depth map on the canvas (distortion: moved there from the camera's geometry).
  using DepthUpload = RendererOptions::DepthUpload;
  const cv::Mat* depth_m = &frame.depth_m;
  const bool need_depth = have_depth && depth_map_objects;
  if (need_depth && I.warp) {
    cv::remap(frame.depth_m, I.depth_canvas, I.warp->image_from_canvas, cv::noArray(),
              cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(std::nan("")));
    depth_m = &I.depth_canvas;
  }
  // Objects of depth-map modes entirely behind the real surface; the region to draw.
  out->stats = FrameStats{};
  cv::Rect region;
  I.rects.clear();
  bool present[5] = {false, false, false, false, false};
  for (size_t i = 0; i < frame.objects.size(); ++i) {
    const auto& o = frame.objects[i];
    ObjectView& view = I.object_views[i];
    const OcclusionMode m = o.occlusion.value_or(I.options.mode);
    if (view.in_view && need_depth && uses_depth_map(m) && I.options.cull_objects) {
      view.behind_depth_map = entirely_behind(*depth_m, view.rect, view.z_min_m);
      view.before_depth_map =
          !view.behind_depth_map && entirely_before(*depth_m, view.rect, view.z_max_m);
    }
    if (!view.in_view || view.behind_depth_map) {
      ++out->stats.objects_culled;
      continue;
    }
    present[int(m)] = true;
    region |= view.rect;
    I.rects.push_back(view.rect);
  }
  if (I.options.crop_to_objects) {
    merge_overlapping(&I.rects);
  } else {
    region = whole;
    I.rects = {whole};
  }
  std::vector<OcclusionMode> groups;
  for (int m = 0; m < 5; ++m)
    if (present[m]) groups.push_back(OcclusionMode(m));
  bool need_mesh = false;
  for (auto g : groups) need_mesh |= g == OcclusionMode::kMesh && !mesh.indices.empty();
  const bool draw = !groups.empty() || !I.options.crop_to_objects;

  // The framebuffer: the region rounded up to whole 64 px tiles (llvmpipe's), placed inside
  // the canvas; the viewport keeps canvas coordinates, so every pixel is drawn as on a
  // canvas-sized framebuffer.
  cv::Rect fb_rect;
  Impl::Target* target = nullptr;
  if (draw) {
    auto round_up = [](int v, int limit) { return std::min(limit, (v + 63) / 64 * 64); };
    fb_rect.width = round_up(region.width, CW);
    fb_rect.height = round_up(region.height, CH);
    fb_rect.x = std::min(region.x, CW - fb_rect.width);
    fb_rect.y = std::min(region.y, CH - fb_rect.height);
    auto t = I.target(fb_rect.width, fb_rect.height);
    if (!t) return unexpected(t.error());
    target = *t;
    out->stats.region_px = std::size_t(fb_rect.area());
  }

  // --- uploads: the depth map (metres, R32F) for the fragment test or the depth pass, under
  // the objects' rectangles only (no object fragment lands elsewhere), or as window depth for
  // the depth texture (kCpu), under the whole framebuffer; the camera image is never
  // uploaded --------------------------------------------------------------------------
  const bool upload_depth = draw && need_depth && !groups.empty();
  if (upload_depth && I.depth_path == DepthUpload::kCpu) {
    to_window_depth((*depth_m)(fb_rect), I.canvas, &I.window_depth);
  } else if (upload_depth) {
    for (const cv::Rect& r : I.rects)
      target->depth_m_tex.upload_rect(r.x - fb_rect.x, r.y - fb_rect.y, r.width, r.height, GL_RED,
                                      GL_FLOAT, depth_m->ptr<float>(r.y) + r.x,
                                      int(depth_m->step1()));
  }
  if (need_mesh) {
    if (!I.depth_mesh) I.depth_mesh = std::make_unique<gl::MeshBuffer>();
    I.depth_mesh->upload(mesh.vertices_m, {}, {}, mesh.indices, true);
  }

  // --- draw ------------------------------------------------------------------------------
  out->stats.passes = int(groups.size());
  I.stats = &out->stats;
  if (draw) {
    // The layer (B, G, R, mask as alpha), cleared to 0: black, nothing visible.
    target->fbo.bind();
    glViewport(-fb_rect.x, -fb_rect.y, CW, CH);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glDepthMask(GL_TRUE);
    glDisable(GL_SCISSOR_TEST);
    const float zero[4] = {0, 0, 0, 0};
    glClearBufferfv(GL_COLOR, 0, zero);
    if (I.options.cull_back_faces) glEnable(GL_CULL_FACE);
  }
  // Whether object i is drawn in the pass of group g (culled objects are not; one entirely
  // behind the depth map still hides other objects in passes without the depth map).
  auto drawn_in = [&](size_t i, OcclusionMode g) {
    const ObjectView& view = I.object_views[i];
    return view.in_view && !(view.behind_depth_map && uses_depth_map(g));
  };

  const glm::vec3 light = glm::normalize(glm::make_vec3(I.options.light_direction_camera.data()));
  for (size_t gi = 0; gi < groups.size(); ++gi) {
    const OcclusionMode g = groups[gi];
    glDepthMask(GL_TRUE);
    const bool depth_map = uses_depth_map(g) && have_depth;
    const bool fragment_test = depth_map && I.depth_path == DepthUpload::kFragmentTest;
    if (depth_map && I.depth_path == DepthUpload::kCpu) {
      target->depth_tex.upload(GL_DEPTH_COMPONENT, GL_FLOAT, I.window_depth.data);
    } else if (depth_map && I.depth_path == DepthUpload::kGpuPass) {
      // Every pixel is written: no clear needed.
      const float a = float(I.projection.far_m / (I.projection.far_m - I.projection.near_m));
      I.depth_pass.use();
      glUniform2f(I.dp_ab, a, a * float(I.projection.near_m));
      target->depth_m_tex.bind(1);
      glDisable(GL_CULL_FACE);
      glEnable(GL_DEPTH_TEST);
      glDepthFunc(GL_ALWAYS);
      glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
      glBindVertexArray(I.empty_vao);
      glDrawArrays(GL_TRIANGLES, 0, 3);
      glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      if (I.options.cull_back_faces) glEnable(GL_CULL_FACE);
    } else {
      glClearDepth(1.0);
      glClear(GL_DEPTH_BUFFER_BIT);
    }
    // Real occluders and the other groups' virtual objects, depth only.
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    I.depth_only.use();
    if (uses_phantoms(g)) {
      for (const auto& p : frame.phantoms)
        I.draw_object_depth(I.models[p.model], camera_pose(p.T_parent_object, p.parent));
    }
    if (g == OcclusionMode::kMesh && need_mesh) {
      glDisable(GL_CULL_FACE);
      glUniformMatrix4fv(I.do_clip, 1, GL_FALSE, glm::value_ptr(I.clip_from_camera));
      I.depth_mesh->draw();
      out->stats.triangles_drawn += I.depth_mesh->index_count() / 3;
      out->stats.triangles_full += I.depth_mesh->index_count() / 3;
      if (I.options.cull_back_faces) glEnable(GL_CULL_FACE);
    }
    for (size_t i = 0; i < frame.objects.size(); ++i) {
      if (frame.objects[i].occlusion.value_or(I.options.mode) == g || !drawn_in(i, g)) continue;
      I.draw_object_depth(I.models[frame.objects[i].model], I.camera_from_object[i]);
    }
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    // This group's virtual objects, shaded.
    glDepthFunc(GL_LEQUAL);
    const float a = float(I.canvas.far_m / (I.canvas.far_m - I.canvas.near_m));
    for (auto& by_texture : I.shaded) {
      for (int test = 0; test <= int(fragment_test); ++test) {
        const Impl::Shaded& sh = by_texture[test];
        const GLuint id = sh.program.id();
        glProgramUniform3f(id, sh.light, light.x, light.y, light.z);
        glProgramUniform2f(id, sh.ad, I.options.ambient, I.options.diffuse);
        if (test) glProgramUniform2f(id, sh.depth_ab, a, a * float(I.canvas.near_m));
      }
    }
    if (fragment_test) target->depth_m_tex.bind(1);
    I.shaded_current = nullptr;
    for (size_t i = 0; i < frame.objects.size(); ++i) {
      const auto& o = frame.objects[i];
      if (o.occlusion.value_or(I.options.mode) != g || !drawn_in(i, g)) continue;
      // An object before every known depth under it needs no depth map test (llvmpipe: the
      // texel fetch and compare per fragment).
      const bool before = I.object_views[i].before_depth_map;
      if (fragment_test && before) ++out->stats.objects_without_depth_test;
      I.draw_object_shaded(I.models[o.model], I.camera_from_object[i], o.color_rgba,
                           fragment_test && !before);
    }
  }

  glDisable(GL_CULL_FACE);
  I.set_winding(glm::mat4(1.0f));
  I.stats = nullptr;
  // --- read back the framebuffer into its place in the layer (distortion: the canvas layer,
  // then warped into the camera's geometry, bilinearly); composite, key and mask on the CPU,
  // the layer taken as empty outside what was read back -------------------------------------
  if (select.composite || select.key || select.mask) {
    // The objects' rectangles of the framebuffer into their places in the layer.
    auto read_rects = [&](cv::Mat& layer) {
      if (!draw) return;
      for (const cv::Rect& r : I.rects)
        target->fbo.read_rect(0, r.x - fb_rect.x, r.y - fb_rect.y, r.width, r.height, GL_RGBA,
                              GL_UNSIGNED_BYTE, layer.ptr(r.y, r.x), int(layer.step1() / 4));
    };
    std::span<const cv::Rect> valid;  // of key_bgra
    const cv::Rect image_rect(0, 0, W, H);
    if (I.warp) {
      I.canvas_layer.create(CH, CW, CV_8UC4);
      I.canvas_layer.setTo(cv::Scalar::all(0));
      read_rects(I.canvas_layer);
      cv::remap(I.canvas_layer, I.key_bgra, I.warp->canvas_from_image_fixed,
                I.warp->canvas_from_image_frac, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                cv::Scalar::all(0));
      valid = std::span<const cv::Rect>(&image_rect, 1);
    } else {
      I.key_bgra.create(H, W, CV_8UC4);
      read_rects(I.key_bgra);
      if (draw) valid = I.rects;
    }
    compose(frame.image, I.key_bgra, valid, select.composite ? &out->composite : nullptr,
            select.key ? &out->key : nullptr, select.mask ? &out->mask : nullptr);
  }
  const GLenum err = glGetError();
  if (err != GL_NO_ERROR) return fail(RenderError::kGl, "GL error " + std::to_string(err) + " in render()");
  return {};
}

RenderResult<void> OcclusionRenderer::make_current() { return impl_->context.make_current(); }
const ContextInfo& OcclusionRenderer::context_info() const { return impl_->context.info(); }
const PinholeProjection& OcclusionRenderer::projection() const { return impl_->projection; }
const RendererOptions& OcclusionRenderer::options() const { return impl_->options; }

}  // namespace argraph::render

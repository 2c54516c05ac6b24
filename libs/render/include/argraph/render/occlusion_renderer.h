#pragma once
// The occlusion renderer: draws virtual objects over a camera image so that real surfaces
// hide them (Breen et al. 1996), headless through EGL (see egl_context.h).
//
// Per frame the renderer takes the camera image, optionally a
// metric depth map and/or a depth mesh aligned with it, the registered real objects
// (phantoms) and the virtual objects with their poses, and produces
//   composite: the image with the visible parts of the virtual objects (CV_8UC3 BGR),
//   key:       the visible parts of the virtual objects on black (CV_8UC3 BGR), the
//              luminance-key signal of the paper,
//   mask:      255 where a virtual object is visible, else 0 (CV_8UC1).
// Occlusion modes (RendererOptions::mode, overridable per virtual object):
//   kNone     virtual over real (the paper's luminance-keying default): nothing real occludes;
//   kModel    phantoms (registered models of real objects) drawn depth-only first;
//   kZBuffer  the depth map written into the depth buffer by a full-screen pass (same
//             projection); unknown depth (NaN, inf, <= 0) never occludes; no depth map = all
//             unknown;
//   kMesh     the depth mesh (triangles of the depth map, camera frame) drawn depth-only;
//   kMixed    the depth map (static background) plus the phantoms (tracked real objects).
// Virtual objects of different modes in one frame are drawn mode by mode, each seeing the
// real occluders of its own mode and every other virtual object (depth-only) as occluders.
//
// Frames: the camera optical frame (x right, y down, z forward, metres), pixel (0, 0) the
// centre of the top-left pixel; objects and phantoms are posed in the camera frame
// (T_camera_object) or in the world frame (T_world_object, with FrameInput::T_camera_world).
// Alignment: virtual geometry projects exactly as cv::projectPoints with the camera's K
// (no distortion) or P (rectified); see projection.h. With Intrinsics::kDistorted and a
// camera with distortion, image, depth map and outputs are in the camera's own, distorted
// geometry: the scene is drawn with K on a larger ideal canvas and the virtual layer warped
// (on the CPU, bilinearly) into the camera's pixels (within 0.5 px of cv::projectPoints with the distortion; its
// edges are resampled bilinearly). The depth mesh, phantoms and objects stay in the camera
// frame as always.
//
// Thread-safety: not thread-safe. The renderer owns its EGL context, which is current on
// the thread that called create(); call every method from that thread (or call
// make_current() first on another one). Not copyable; movable. add_model may start one
// worker thread per renderer that builds levels of detail on the CPU (it never calls GL);
// the destructor stops it.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include <argraph/render/egl_context.h>
#include <argraph/render/error.h>
#include <argraph/render/model.h>
#include <argraph/render/projection.h>
#include <argraph/scene/camera_model.h>
#include <argraph/scene/pose.h>

namespace argraph::render {

enum class OcclusionMode { kNone, kModel, kZBuffer, kMesh, kMixed };

/// "none", "model", "zbuffer", "mesh", "mixed".
const char* to_string(OcclusionMode mode);
/// Parses the names above; fails with kInvalidArgument naming the text.
RenderResult<OcclusionMode> parse_occlusion_mode(std::string_view text);

struct RendererOptions {
  // The paper's central mode; depth maps are what the stereo node publishes.
  OcclusionMode mode = OcclusionMode::kZBuffer;
  // Clip range, metres along the optical axis. Near 5 cm keeps hand-held objects; the
  // float depth buffer keeps ~1e-5 m resolution at 2 m with these values.
  double near_m = 0.05;
  double far_m = 100.0;
  // K for undistorted images, P for rectified stereo images, kDistorted for images in the
  // camera's own geometry (the camera's distortion applied; same as K without distortion).
  Intrinsics intrinsics = Intrinsics::kK;
  // Lambert shading: colour * (ambient + diffuse * max(0, n . -light)). Ambient keeps faces
  // turned away from the light readable.
  float ambient = 0.3f;
  float diffuse = 0.7f;
  // Direction the light travels, camera frame (need not be unit): a headlight from the
  // upper left, so that box faces get distinct shades.
  std::array<float, 3> light_direction_camera{0.4f, 0.6f, 1.0f};
  // glibc trims and regrows its heap every frame under llvmpipe; raising the trim/mmap
  // thresholds (mallopt, process-wide) took 10 objects at 640x480 from 11.0 to 6.9 ms.
  bool tune_malloc = true;
  // Skip triangles facing away from the camera (counter-clockwise = front, seen from
  // outside, as in glTF and most OBJ/PLY files): halves the triangle work of closed models.
  // Turn off for open or inconsistently wound models, which would otherwise show holes. The
  // depth mesh is never culled.
  bool cull_back_faces = true;
  // Level of detail: a model part is drawn at the coarsest simplification (meshoptimizer,
  // built on upload, level_of_detail.h) whose measured error (an upper bound on the distance
  // between its surface and the full one, both ways) projects below this many pixels at the
  // part's nearest point, off-axis magnification included: silhouettes and depths of the
  // level are then within this of the full model's. llvmpipe pays per triangle (~50 ns), and
  // a 10k-triangle model 40 px wide has 8 triangles per pixel; 0.25 px keeps silhouettes
  // within the 0.5 px alignment budget. 0 always draws full detail (and builds no levels).
  float lod_max_error_px = 0.25f;
  // Build the levels (and measure their errors: ~0.4 s CPU per 10k triangles, ~4 s per 100k)
  // on a worker thread: add_model returns at once, a part is drawn at full detail until its
  // levels are ready, and render() switches to them at the first frame after they are
  // (which frame that is depends on timing; wait_for_levels_of_detail() makes it
  // deterministic). Off: add_model builds them before it returns.
  bool lod_in_background = true;
  // How the depth map occludes. kFragmentTest (kAuto): uploaded as metres (R32F) and
  // tested in the virtual objects' fragment shader (a fragment behind the real surface is
  // discarded), so only object pixels pay; the depth buffer is just cleared. kGpuPass: a
  // full-screen pass writes it into the depth buffer (gl_FragDepth; llvmpipe then runs late
  // depth on every pixel). kCpu: converted to window depth on the CPU and uploaded into the
  // depth texture (llvmpipe's depth-texture upload alone costs ~1.1 ms at 640x480).
  enum class DepthUpload { kAuto, kFragmentTest, kGpuPass, kCpu };
  DepthUpload depth_upload = DepthUpload::kAuto;
  // Skip virtual objects that cannot show: outside the view (bounding spheres against the
  // canvas and near/far) or, in zbuffer/mixed, entirely behind the depth map (known depth
  // nearer than the object's nearest point at every pixel it may cover). Such an object is
  // still drawn depth-only where it can hide objects of other modes. Likewise an object with
  // no known depth at or nearer than its farthest point under it is drawn without the depth
  // map's fragment test (it cannot fail it). Off: every object is drawn, every one with the
  // test (for comparison; the outputs are the same).
  bool cull_objects = true;
  // Draw only the part of the canvas the visible objects may cover (the union of their
  // conservative bounds, in whole 64 px tiles), and upload the depth map and read back the
  // layer only under each object's bounds; the rest of the outputs is the image. No visible
  // object: no GL work at all. Off: the whole canvas every frame (for comparison; the
  // outputs are the same up to rasterisation rounding, see test_culling.cpp).
  bool crop_to_objects = true;
  // EGL platform choice (GPU device when present, else Mesa surfaceless).
  EglOptions egl;
  bool IsValid(std::string* error) const;
};

/// Handle of an uploaded model (index in upload order).
using ModelId = std::uint32_t;

enum class ParentFrame {
  kCamera,  // pose is T_camera_object
  kWorld,   // pose is T_world_object; FrameInput::T_camera_world maps it to the camera
};

struct VirtualObject {
  ModelId model = 0;
  scene::Pose T_parent_object = scene::Pose::Identity();
  ParentFrame parent = ParentFrame::kCamera;
  std::optional<OcclusionMode> occlusion;         // empty: RendererOptions::mode
  std::optional<std::array<float, 4>> color_rgba;  // replaces the model's colours, 0..1
};

struct PhantomObject {
  ModelId model = 0;
  scene::Pose T_parent_object = scene::Pose::Identity();
  ParentFrame parent = ParentFrame::kCamera;
};

/// A triangle mesh of the depth map in the camera frame (not owned: valid during render()).
struct DepthMeshView {
  std::span<const float> vertices_m;          // x y z per vertex, metres, camera frame
  std::span<const std::uint32_t> indices;     // 3 per triangle
};

/// One frame's input; nothing is owned, everything must stay valid during render().
struct FrameInput {
  cv::Mat image;                 // CV_8UC3 BGR, CV_8UC4 BGRA or CV_8UC1, camera size; empty: black
  cv::Mat depth_m;               // CV_32FC1, camera size, metres along z; empty: unknown
  DepthMeshView depth_mesh;      // for kMesh
  scene::Pose T_camera_world = scene::Pose::Identity();
  std::span<const VirtualObject> objects;
  std::span<const PhantomObject> phantoms;
};

/// Which outputs to read back (each costs a glReadPixels).
struct OutputSelection {
  bool composite = true;
  bool key = false;
  bool mask = false;
};

/// What a frame cost.
struct FrameStats {
  std::size_t triangles_drawn = 0;  // all passes (phantoms, depth mesh, virtual objects)
  std::size_t triangles_full = 0;   // the same at full detail (without level of detail)
  int passes = 0;                   // occlusion-mode groups drawn
  std::size_t objects_culled = 0;   // virtual objects not drawn (RendererOptions::cull_objects)
  std::size_t region_px = 0;        // pixels of the framebuffer drawn (0: none drawn); only
                                    // the objects' rectangles of it are read back
  std::size_t objects_without_depth_test = 0;  // drawn without the depth map's fragment
                                               // test: no known depth at or before their
                                               // bounds under them (cull_objects)
  std::size_t parts_lod_pending = 0;  // parts drawn at full detail because their levels of
                                      // detail are still being built (lod_in_background)
};

/// Where a model's levels of detail are (OcclusionRenderer::lod_state).
enum class LodState {
  kNone,     // no coarser levels (every part small, < 512 triangles, or LOD off): full detail
  kPending,  // some part's levels are still being built; those parts draw full detail
  kReady,    // every part that gets levels has them; render() picks one per part
  kFailed,   // building some part's levels failed (wait_for_levels_of_detail() says why);
             // that part draws full detail
};

/// Outputs; Mats are reallocated only when the size changes (reuse one across frames).
struct FrameOutputs {
  cv::Mat composite;  // CV_8UC3 BGR
  cv::Mat key;        // CV_8UC3 BGR, virtual objects on black
  cv::Mat mask;       // CV_8UC1, 255 = virtual visible
  FrameStats stats;
};

class OcclusionRenderer {
 public:
  /// Creates the EGL context, the programs and a framebuffer of the camera's size. Fails
  /// with kInvalidArgument (options, camera), kNoDisplay/kNoContext (EGL) or kGl.
  static RenderResult<OcclusionRenderer> create(const scene::CameraModel& camera,
                                                const RendererOptions& options = {});
  OcclusionRenderer(OcclusionRenderer&&) noexcept;
  OcclusionRenderer& operator=(OcclusionRenderer&&) noexcept;
  ~OcclusionRenderer();

  /// Uploads a model (GPU copy; the Model may be dropped afterwards). The levels of detail of
  /// parts with >= 512 triangles are built on a worker thread (RendererOptions::
  /// lod_in_background; see bench_render's render_upload rows for the time), else before it
  /// returns. Fails with kModel for an empty model, inconsistent sizes, out-of-range indices
  /// or non-finite positions (all checked before it returns).
  RenderResult<ModelId> add_model(const Model& model);
  /// Blocks until the levels of detail of every model added so far are built and uploaded,
  /// so that the next frames draw the same whatever the timing (tests, offline rendering,
  /// lockstep replays). Fails with kModel naming the model and part whose build failed (that
  /// part keeps drawing full detail).
  RenderResult<void> wait_for_levels_of_detail();
  /// Where the levels of model `id` are; kInvalidArgument for an unknown id. Results that
  /// finished building are taken up by render() and wait_for_levels_of_detail() only.
  RenderResult<LodState> lod_state(ModelId id) const;
  /// Changes the camera (and the framebuffer size when the image size changes).
  RenderResult<void> set_camera(const scene::CameraModel& camera);
  void set_mode(OcclusionMode mode);

  /// Renders one frame and reads back the selected outputs. Fails with kInvalidArgument
  /// when an image/depth size or type does not match the camera, a model id is unknown or
  /// the mesh has out-of-range indices; nothing is drawn then.
  RenderResult<void> render(const FrameInput& frame, const OutputSelection& select,
                            FrameOutputs* out);

  RenderResult<void> make_current();
  const ContextInfo& context_info() const;
  const PinholeProjection& projection() const;
  const RendererOptions& options() const;

  struct Impl;

 private:
  explicit OcclusionRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::render

#pragma once
// A headless OpenGL 4.5 core context through EGL, without a window or surface.
//
// Platform choice (EglOptions::platform = kAuto): the EGL device platform
// (EGL_EXT_platform_device) on a hardware device when one is enumerated (a GPU: NVIDIA, or a
// DRM device of Mesa), else Mesa's surfaceless platform (EGL_MESA_platform_surfaceless),
// which renders with llvmpipe on the CPU. ContextInfo says which one was taken and the GL
// vendor/renderer/version strings; callers log it.
//
// Thread-safety: an EglContext is current on one thread at a time; make_current() binds it to
// the calling thread. Not copyable; movable. The destructor releases the context.

#include <memory>
#include <string>

#include <argraph/render/error.h>

namespace argraph::render {

enum class EglPlatform {
  kAuto,         // device platform on a hardware device, else surfaceless
  kDevice,       // EGL_EXT_platform_device only (fails when no hardware device works)
  kSurfaceless,  // EGL_MESA_platform_surfaceless only
};

struct EglOptions {
  // kAuto: take a GPU when there is one, and still run on CPU-only machines (llvmpipe).
  EglPlatform platform = EglPlatform::kAuto;
  // Debug contexts cost time on every call; keep them for diagnosing driver problems only.
  bool debug_context = false;
  // Rasteriser threads of Mesa's llvmpipe (software rendering only; a GPU ignores it).
  // llvmpipe reads the environment variable LP_NUM_THREADS once per process, when the first
  // surfaceless display initialises, so the first create() of the process decides; a later
  // one asking for a different count keeps the first one's and says so in ContextInfo.
  //   kAutoThreads   LP_NUM_THREADS from the environment when set; else 0 on machines with at
  //                  most 2 CPUs: llvmpipe then rasterises on the calling thread instead of
  //                  two rasteriser threads fighting the caller (and the pipeline's other
  //                  processes) for two cores. bench_render --loop (zbuffer 640x480, 10
  //                  objects) on the 2-core CI VM under other builds, 4 interleaved pairs:
  //                  2.8-3.0 ms (CPU 2.9-3.0) with 0 threads, 2.4-4.8 ms (CPU 2.4-5.2) with 2;
  //                  2 threads won only in the quietest pair (2.4 vs 2.8 ms). Else Mesa's
  //                  default (one thread per CPU).
  //   kMesaThreads   leave LP_NUM_THREADS as it is (Mesa's default when unset).
  //   0 .. 32        set LP_NUM_THREADS to this (overrides the environment); 0 = no threads.
  // Whatever is set is set with setenv() (process-wide; create() is then not safe against
  // getenv() in other threads) and reported in ContextInfo::llvmpipe_threads, never silently.
  static constexpr int kAutoThreads = -2;
  static constexpr int kMesaThreads = -1;
  int llvmpipe_threads = kAutoThreads;
  bool IsValid(std::string* error) const;
};

/// What was chosen, for the log.
struct ContextInfo {
  std::string platform;     // "device" or "surfaceless"
  std::string egl_vendor;   // EGL_VENDOR
  std::string gl_vendor;    // GL_VENDOR, e.g. "Mesa" or "NVIDIA Corporation"
  std::string gl_renderer;  // GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"
  std::string gl_version;   // GL_VERSION
  bool software = false;    // true for llvmpipe/softpipe/swrast
  // llvmpipe only (empty otherwise): how many rasteriser threads it runs and who chose it,
  // e.g. "LP_NUM_THREADS=0 set by argraph (EglOptions::llvmpipe_threads auto: 2 CPUs)".
  std::string llvmpipe_threads;
  /// One line: "EGL <platform> (<egl_vendor>): <gl_vendor> / <gl_renderer> / <gl_version>",
  /// followed by "; llvmpipe threads: <llvmpipe_threads>" for llvmpipe.
  std::string summary() const;
};

class EglContext {
 public:
  /// Creates a context and makes it current on the calling thread. Fails with kNoDisplay
  /// when no platform initialises and kNoContext when no 4.5 core context can be created.
  static RenderResult<EglContext> create(const EglOptions& options = {});

  EglContext(EglContext&&) noexcept;
  EglContext& operator=(EglContext&&) noexcept;
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;
  ~EglContext();

  /// Binds the context to the calling thread (surfaceless). Fails with kNoContext.
  RenderResult<void> make_current();
  const ContextInfo& info() const;

  struct Impl;

 private:
  explicit EglContext(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace argraph::render

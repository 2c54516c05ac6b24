// EGL platform code, kept apart from the renderer: display selection, context creation.
#include <argraph/render/egl_context.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <epoxy/egl.h>
#include <epoxy/gl.h>

namespace argraph::render {

struct EglContext::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  ContextInfo info;
  ~Impl() {
    if (context != EGL_NO_CONTEXT) {
      if (eglGetCurrentContext() == context) {
        eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      }
      eglDestroyContext(display, context);
    }
    // No eglTerminate: displays are shared per process and other contexts may live on.
  }
};

bool EglOptions::IsValid(std::string* error) const {
  if (llvmpipe_threads < kAutoThreads || llvmpipe_threads > 32) {
    if (error)
      *error = "EglOptions::llvmpipe_threads " + std::to_string(llvmpipe_threads) +
               ": expected 0 .. 32, kAutoThreads (-2) or kMesaThreads (-1)";
    return false;
  }
  return true;
}

std::string ContextInfo::summary() const {
  std::string s = "EGL " + platform + " (" + egl_vendor + "): " + gl_vendor + " / " + gl_renderer +
                  " / " + gl_version;
  if (!llvmpipe_threads.empty()) s += "; llvmpipe threads: " + llvmpipe_threads;
  return s;
}

namespace {

bool has_extension(const char* list, const char* name) {
  if (list == nullptr) return false;
  const size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

// A hardware EGL device (not Mesa's software device), initialised; EGL_NO_DISPLAY if none.
EGLDisplay open_device_display() {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!has_extension(client, "EGL_EXT_platform_device") ||
      !has_extension(client, "EGL_EXT_device_enumeration")) {
    return EGL_NO_DISPLAY;
  }
  EGLint count = 0;
  if (!eglQueryDevicesEXT(0, nullptr, &count) || count <= 0) return EGL_NO_DISPLAY;
  std::vector<EGLDeviceEXT> devices(static_cast<size_t>(count));
  if (!eglQueryDevicesEXT(count, devices.data(), &count)) return EGL_NO_DISPLAY;
  for (EGLint i = 0; i < count; ++i) {
    const char* ext = eglQueryDeviceStringEXT(devices[i], EGL_EXTENSIONS);
    if (has_extension(ext, "EGL_MESA_device_software")) continue;
    EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
    if (d == EGL_NO_DISPLAY) continue;
    EGLint major = 0, minor = 0;
    if (eglInitialize(d, &major, &minor)) return d;
  }
  return EGL_NO_DISPLAY;
}

EGLDisplay open_surfaceless_display() {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!has_extension(client, "EGL_MESA_platform_surfaceless")) return EGL_NO_DISPLAY;
  EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY,
                                          nullptr);
  if (d == EGL_NO_DISPLAY) return d;
  EGLint major = 0, minor = 0;
  return eglInitialize(d, &major, &minor) ? d : EGL_NO_DISPLAY;
}

// LP_NUM_THREADS as llvmpipe will read it: Mesa reads it once per process (the first
// surfaceless display; displays are shared and never terminated), so the first create()
// decides and this records what it decided. Process-wide like the variable it mirrors.
struct LlvmpipeThreads {
  std::mutex mutex;
  bool decided = false;
  std::optional<std::string> value;  // LP_NUM_THREADS in effect; empty: unset (Mesa's default)
  std::string note;                  // who chose it
};

LlvmpipeThreads& llvmpipe_threads_state() {
  static LlvmpipeThreads state;
  return state;
}

std::optional<std::string> env_threads() {
  const char* v = std::getenv("LP_NUM_THREADS");
  return v ? std::optional<std::string>(v) : std::nullopt;
}

// Applies EglOptions::llvmpipe_threads (on the first call of the process) and returns the
// ContextInfo::llvmpipe_threads line.
std::string apply_llvmpipe_threads(int requested) {
  const unsigned cpus = std::thread::hardware_concurrency();
  std::optional<std::string> want;  // what this request would set; empty: leave the env
  std::string why;
  if (requested >= 0) {
    want = std::to_string(requested);
    why = "set by argraph (EglOptions::llvmpipe_threads)";
  } else if (requested == EglOptions::kAutoThreads && !env_threads() && cpus > 0 && cpus <= 2) {
    want.emplace(std::to_string(0));
    // (appended, not "literal" + string: GCC 12 warns -Wrestrict on that falsely)
    why = "set by argraph (EglOptions::llvmpipe_threads auto: ";
    why += std::to_string(cpus);
    why += " CPUs, rasterising on the calling thread)";
  }
  LlvmpipeThreads& st = llvmpipe_threads_state();
  std::lock_guard<std::mutex> lock(st.mutex);
  if (!st.decided) {
    st.decided = true;
    if (want) {
      setenv("LP_NUM_THREADS", want->c_str(), 1);
      st.value = want;
      st.note = "LP_NUM_THREADS=" + *want + " " + why;
    } else {
      st.value = env_threads();
      st.note = st.value ? "LP_NUM_THREADS=" + *st.value + " from the environment"
                         : "Mesa's default, one per CPU (LP_NUM_THREADS unset)";
    }
    return st.note;
  }
  if (want && want != st.value)
    return st.note + "; the " + want.value() +
           " asked for now is not applied (llvmpipe reads LP_NUM_THREADS once per process)";
  return st.note;
}

std::string gl_string(GLenum name) {
  const auto* s = reinterpret_cast<const char*>(glGetString(name));
  return s ? s : "";
}

}  // namespace

RenderResult<EglContext> EglContext::create(const EglOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return fail(RenderError::kInvalidArgument, "EGL options: " + why);
  auto impl = std::make_unique<Impl>();
  // Before any display initialises (llvmpipe reads it then).
  const std::string threads_note = apply_llvmpipe_threads(options.llvmpipe_threads);
  if (options.platform != EglPlatform::kSurfaceless) {
    impl->display = open_device_display();
    impl->info.platform = "device";
  }
  if (impl->display == EGL_NO_DISPLAY && options.platform != EglPlatform::kDevice) {
    impl->display = open_surfaceless_display();
    impl->info.platform = "surfaceless";
  }
  if (impl->display == EGL_NO_DISPLAY) {
    return fail(RenderError::kNoDisplay,
                options.platform == EglPlatform::kDevice
                    ? "EGL: no hardware device initialises (EGL_EXT_platform_device)"
                    : "EGL: neither a device nor Mesa's surfaceless platform initialises "
                      "(install libegl-mesa0 and libgl1-mesa-dri)");
  }
  const char* vendor = eglQueryString(impl->display, EGL_VENDOR);
  impl->info.egl_vendor = vendor ? vendor : "";
  const char* dext = eglQueryString(impl->display, EGL_EXTENSIONS);
  if (!eglBindAPI(EGL_OPENGL_API)) {
    return fail(RenderError::kNoContext, "EGL: eglBindAPI(EGL_OPENGL_API) failed");
  }
  EGLConfig config = nullptr;
  if (!has_extension(dext, "EGL_KHR_no_config_context")) {
    const EGLint attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLint n = 0;
    if (!eglChooseConfig(impl->display, attribs, &config, 1, &n) || n < 1) {
      return fail(RenderError::kNoContext, "EGL: no config with EGL_OPENGL_BIT");
    }
  }
  const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 4,
                                EGL_CONTEXT_MINOR_VERSION, 5,
                                EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                EGL_CONTEXT_OPENGL_DEBUG,
                                options.debug_context ? EGL_TRUE : EGL_FALSE,
                                EGL_NONE};
  impl->context = eglCreateContext(impl->display, config, EGL_NO_CONTEXT, ctx_attribs);
  if (impl->context == EGL_NO_CONTEXT) {
    char code[16];
    std::snprintf(code, sizeof code, "0x%04x", static_cast<unsigned>(eglGetError()));
    return fail(RenderError::kNoContext,
                std::string("EGL: cannot create an OpenGL 4.5 core context (error ") + code + ")");
  }
  if (!eglMakeCurrent(impl->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl->context)) {
    return fail(RenderError::kNoContext, "EGL: eglMakeCurrent without surface failed");
  }
  impl->info.gl_vendor = gl_string(GL_VENDOR);
  impl->info.gl_renderer = gl_string(GL_RENDERER);
  impl->info.gl_version = gl_string(GL_VERSION);
  const std::string& r = impl->info.gl_renderer;
  impl->info.software = r.find("llvmpipe") != std::string::npos ||
                        r.find("softpipe") != std::string::npos ||
                        r.find("swrast") != std::string::npos;
  if (r.find("llvmpipe") != std::string::npos) impl->info.llvmpipe_threads = threads_note;
  return EglContext(std::move(impl));
}

EglContext::EglContext(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
EglContext::EglContext(EglContext&&) noexcept = default;
EglContext& EglContext::operator=(EglContext&&) noexcept = default;
EglContext::~EglContext() = default;

RenderResult<void> EglContext::make_current() {
  if (!eglMakeCurrent(impl_->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl_->context)) {
    return fail(RenderError::kNoContext, "EGL: eglMakeCurrent failed");
  }
  return {};
}

const ContextInfo& EglContext::info() const { return impl_->info; }

}  // namespace argraph::render

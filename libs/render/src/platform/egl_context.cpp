// EGL platform code, kept apart from the renderer: display selection, context creation.
#include <argraph/render/egl_context.h>

#include <cstdio>
#include <cstring>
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
  (void)error;
  return true;
}

std::string ContextInfo::summary() const {
  return "EGL " + platform + " (" + egl_vendor + "): " + gl_vendor + " / " + gl_renderer +
         " / " + gl_version;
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

std::string gl_string(GLenum name) {
  const auto* s = reinterpret_cast<const char*>(glGetString(name));
  return s ? s : "";
}

}  // namespace

RenderResult<EglContext> EglContext::create(const EglOptions& options) {
  auto impl = std::make_unique<Impl>();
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

/* Offscreen MuJoCo rendering without a window: an EGL display on Mesa's
 * surfaceless platform (software GL when there is no GPU; a GPU's EGL
 * driver where there is one), a GL context made current on the calling
 * thread, MuJoCo's offscreen framebuffer, and a scratch mjData the caller's
 * state is copied into (so the caller's simulation is only read).
 * The Rust side (src/lib.rs) owns the handle. The EGL display is never
 * terminated: it is shared by every renderer of the process (EGL counts no
 * references), and the process ends it. */
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <mujoco/mujoco.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct crl_renderer {
  EGLDisplay display;
  EGLContext context;
  mjvScene scene;
  mjvCamera camera;
  mjvOption option;
  mjrContext con;
  mjData* scratch;
  int width, height;
} crl_renderer;

static void set_err(char* err, int len, const char* what, EGLint code) {
  if (err && len > 0) snprintf(err, (size_t)len, "%s (EGL error 0x%x)", what, (unsigned)code);
}

static EGLDisplay open_display(void) {
  PFNEGLGETPLATFORMDISPLAYEXTPROC get_platform_display =
      (PFNEGLGETPLATFORMDISPLAYEXTPROC)eglGetProcAddress("eglGetPlatformDisplayEXT");
  EGLDisplay d = EGL_NO_DISPLAY;
  if (get_platform_display) d = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
  if (d == EGL_NO_DISPLAY) d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
  return d;
}

/* Returns 0 and *out, or -1 with a message in err. The offscreen buffer is
 * the model's (visual/global offwidth x offheight); width x height must fit. */
int crl_renderer_new(const mjModel* m, int width, int height, crl_renderer** out, char* err, int errlen) {
  *out = NULL;
  if (width <= 0 || height <= 0 || width > m->vis.global.offwidth || height > m->vis.global.offheight) {
    if (err) snprintf(err, (size_t)errlen, "frame %dx%d does not fit the model's offscreen buffer %dx%d (visual/global offwidth, offheight)",
                      width, height, m->vis.global.offwidth, m->vis.global.offheight);
    return -1;
  }
  EGLDisplay d = open_display();
  EGLint major = 0, minor = 0;
  if (d == EGL_NO_DISPLAY || !eglInitialize(d, &major, &minor)) {
    set_err(err, errlen, "no EGL display (install libegl1 and libegl-mesa0, or a GPU driver's EGL)", eglGetError());
    return -1;
  }
  const EGLint attributes[] = {EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8,
                               EGL_DEPTH_SIZE, 24, EGL_STENCIL_SIZE, 8, EGL_COLOR_BUFFER_TYPE, EGL_RGB_BUFFER,
                               EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config;
  EGLint n = 0;
  if (!eglChooseConfig(d, attributes, &config, 1, &n) || n < 1) {
    set_err(err, errlen, "no EGL config with 8-bit RGBA, 24-bit depth and desktop OpenGL", eglGetError());
    return -1;
  }
  if (!eglBindAPI(EGL_OPENGL_API)) {
    set_err(err, errlen, "EGL cannot bind desktop OpenGL", eglGetError());
    return -1;
  }
  EGLContext c = eglCreateContext(d, config, EGL_NO_CONTEXT, NULL);
  if (c == EGL_NO_CONTEXT) {
    set_err(err, errlen, "eglCreateContext failed", eglGetError());
    return -1;
  }
  if (!eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, c)) {
    set_err(err, errlen, "eglMakeCurrent failed (surfaceless contexts need EGL_KHR_surfaceless_context)", eglGetError());
    eglDestroyContext(d, c);
    return -1;
  }
  crl_renderer* r = (crl_renderer*)calloc(1, sizeof(crl_renderer));
  if (!r) {
    if (err) snprintf(err, (size_t)errlen, "out of memory");
    eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(d, c);
    return -1;
  }
  r->display = d;
  r->context = c;
  r->width = width;
  r->height = height;
  mjv_defaultScene(&r->scene);
  mjv_defaultCamera(&r->camera);
  mjv_defaultOption(&r->option);
  mjr_defaultContext(&r->con);
  mjv_makeScene(m, &r->scene, 2000);
  mjr_makeContext(m, &r->con, mjFONTSCALE_100);
  mjr_setBuffer(mjFB_OFFSCREEN, &r->con);
  if (r->con.currentBuffer != mjFB_OFFSCREEN) {
    if (err) snprintf(err, (size_t)errlen, "MuJoCo's offscreen framebuffer is not available in this GL context");
    mjr_freeContext(&r->con);
    mjv_freeScene(&r->scene);
    eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(d, c);
    free(r);
    return -1;
  }
  r->scratch = mj_makeData(m);
  eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  *out = r;
  return 0;
}

/* Renders `d`'s state of `m` into rgb (width*height*3 bytes, top row first).
 * camera_id >= 0: that fixed camera of the model; -1: a free camera at
 * lookat/distance/azimuth/elevation (degrees). Returns 0, or -1 when the GL
 * context cannot be made current on this thread. */
int crl_renderer_render(crl_renderer* r, const mjModel* m, const mjData* d, int camera_id, const double* lookat,
                        double distance, double azimuth, double elevation, unsigned char* rgb) {
  if (!eglMakeCurrent(r->display, EGL_NO_SURFACE, EGL_NO_SURFACE, r->context)) return -1;
  mj_copyData(r->scratch, m, d);
  if (camera_id >= 0) {
    r->camera.type = mjCAMERA_FIXED;
    r->camera.fixedcamid = camera_id;
  } else {
    r->camera.type = mjCAMERA_FREE;
    for (int i = 0; i < 3; i++) r->camera.lookat[i] = lookat[i];
    r->camera.distance = distance;
    r->camera.azimuth = azimuth;
    r->camera.elevation = elevation;
  }
  mjrRect viewport = {0, 0, r->width, r->height};
  mjv_updateScene(m, r->scratch, &r->option, NULL, &r->camera, mjCAT_ALL, &r->scene);
  mjr_setBuffer(mjFB_OFFSCREEN, &r->con);
  mjr_render(viewport, &r->scene, &r->con);
  size_t row = (size_t)r->width * 3;
  unsigned char* flipped = (unsigned char*)malloc(row * (size_t)r->height);
  if (!flipped) return -1;
  mjr_readPixels(flipped, NULL, viewport, &r->con);
  /* A fixed camera whose up axis points down (Meta-World's corner cameras
   * are defined so) would show the scene upside down: turn it by 180 degrees
   * so the world's up is up. cam_xmat's columns are the camera's axes in the
   * world frame; [7] is the z of its y (up) axis. */
  int turn = camera_id >= 0 && r->scratch->cam_xmat[9 * camera_id + 7] < 0;
  for (int y = 0; y < r->height; y++) {
    if (turn) {
      /* Rotated: row y is OpenGL's row y (bottom first), mirrored. */
      const unsigned char* src = flipped + (size_t)y * row;
      unsigned char* dst = rgb + (size_t)y * row;
      for (int x = 0; x < r->width; x++) memcpy(dst + 3 * (size_t)x, src + 3 * (size_t)(r->width - 1 - x), 3);
    } else {
      /* OpenGL's rows start at the bottom. */
      memcpy(rgb + (size_t)y * row, flipped + (size_t)(r->height - 1 - y) * row, row);
    }
  }
  free(flipped);
  /* Released, so the next frame may be drawn from another thread. */
  eglMakeCurrent(r->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  return 0;
}

void crl_renderer_free(crl_renderer* r) {
  if (!r) return;
  eglMakeCurrent(r->display, EGL_NO_SURFACE, EGL_NO_SURFACE, r->context);
  mj_deleteData(r->scratch);
  mjr_freeContext(&r->con);
  mjv_freeScene(&r->scene);
  eglMakeCurrent(r->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  eglDestroyContext(r->display, r->context);
  free(r);
}

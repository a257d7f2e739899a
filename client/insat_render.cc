// insat-render: a film strip of a solved plan (docs/plan-format.md), so that a reader sees the
// bracing. K states spread evenly over the plan (first and last included) are set with mj_forward
// (q, q̇, and the interval's torque u as ctrl, so that MuJoCo's contact forces are those of the
// plan), rendered offscreen with MuJoCo's own renderer (mjr_*), and written side by side (two rows
// beyond four frames) into one PNG. The contact surfaces the plan touches at a frame (plan.json
// `contact`) are drawn in green and the robot geoms touching them in orange, MuJoCo's active
// contacts as points with force arrows, and the time and the touched surfaces are written at the
// bottom of each frame.
//
// OpenGL comes from EGL without any window system (docs/ARCHITECTURE.md, "Rendering"): Mesa's
// surfaceless platform (software rasterizer llvmpipe when there is no GPU), else an EGL device,
// else EGL's default display. No X server and no display are needed.
//
// Exit codes: 0 strip written, 1 bad input (files, JSON, plan not solved, plan and scenario do not
// match, options), 2 no OpenGL context or a rendering failure, 3 the PNG could not be written.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <png.h>

#if defined(__SANITIZE_ADDRESS__)
#define INSAT_LEAK_CHECK_BEFORE_EGL_TERMINATE 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define INSAT_LEAK_CHECK_BEFORE_EGL_TERMINATE 1
#endif
#endif
#if defined(INSAT_LEAK_CHECK_BEFORE_EGL_TERMINATE)
#include <sanitizer/lsan_interface.h>
#endif

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "client/render_plan.h"
#include "core/dynamics/contact_dynamics.h"
#include "core/dynamics/mujoco_support.h"
#include "core/dynamics/scenario.h"

using namespace insat;

namespace {

constexpr int kExitBadInput = 1;
constexpr int kExitNoGl = 2;
constexpr int kExitWriteFailed = 3;
constexpr int kGapPixels = 4;  // white gap between frames of the strip
// Contact marks, far from the scenes' own colours (brown environment, blue arm, red payload): a
// touched surface green, the robot geoms touching it orange, MuJoCo's contact points and force arrows
// magenta.
constexpr std::array<float, 4> kTouchedSurfaceRgba = {0.45f, 0.78f, 0.45f, 1.0f};
constexpr std::array<float, 4> kTouchingRobotRgba = {1.0f, 0.55f, 0.1f, 1.0f};
constexpr std::array<float, 4> kContactRgba = {0.95f, 0.1f, 0.85f, 1.0f};

using render::Frame;
using render::InputError;
using render::PlanData;

struct GlError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct OutputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The free camera of MuJoCo (mjvCamera, type mjCAMERA_FREE): angles in degrees, distance [m].
struct CameraPose {
  double azimuth = 90.0, elevation = -15.0, distance = 3.0;
  std::array<double, 3> lookat{0.0, 0.0, 0.0};
  std::string Describe() const {
    return fmt::format("\"{:.4g} {:.4g} {:.4g} {:.4g} {:.4g} {:.4g}\"", azimuth, elevation, distance, lookat[0],
                       lookat[1], lookat[2]);
  }
};

CameraPose ParseCamera(const std::string& text) {
  std::istringstream in(text);
  std::array<double, 6> v{};
  for (double& x : v) {
    if (!(in >> x) || !std::isfinite(x)) {
      throw InputError(fmt::format("--camera \"{}\": expected six numbers \"azimuth elevation distance lookat_x "
                                   "lookat_y lookat_z\"", text));
    }
  }
  std::string rest;
  if (in >> rest) throw InputError(fmt::format("--camera \"{}\": more than six numbers", text));
  if (v[2] <= 0.0) throw InputError(fmt::format("--camera \"{}\": the distance must be > 0", text));
  return {v[0], v[1], v[2], {v[3], v[4], v[5]}};
}

// ---- OpenGL context from EGL, without a window system -----------------------------------------

bool HasExtension(const char* list, const std::string& name) {
  if (list == nullptr) return false;
  std::istringstream in(list);
  std::string ext;
  while (in >> ext) {
    if (ext == name) return true;
  }
  return false;
}

/// A current desktop-OpenGL (compatibility profile) context with no window. MuJoCo renders into its
/// own framebuffer object (mjFB_OFFSCREEN), so the context needs no surface of its own.
class EglContext {
 public:
  EglContext() {
    const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    auto get_platform_display =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    std::vector<std::string> failures;
    if (get_platform_display && HasExtension(client, "EGL_MESA_platform_surfaceless")) {
      if (TryDisplay(get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr),
                     "Mesa surfaceless", failures)) {
        return;
      }
    }
    auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    if (get_platform_display && query_devices && HasExtension(client, "EGL_EXT_platform_device")) {
      std::array<EGLDeviceEXT, 16> devices{};
      EGLint count = 0;
      if (query_devices(static_cast<EGLint>(devices.size()), devices.data(), &count)) {
        for (EGLint i = 0; i < count; ++i) {
          if (TryDisplay(get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr),
                         fmt::format("EGL device {}", i), failures)) {
            return;
          }
        }
      }
    }
    if (TryDisplay(eglGetDisplay(EGL_DEFAULT_DISPLAY), "EGL default display", failures)) return;
    throw GlError(fmt::format(
        "no OpenGL context: {} (EGL needs libegl1 and a vendor library, libegl-mesa0 with libgl1-mesa-dri for "
        "Mesa's software rasterizer: scripts/setup installs them)",
        failures.empty() ? std::string("no EGL platform available") : fmt::format("{}", fmt::join(failures, "; "))));
  }
  ~EglContext() {
    if (display_ != EGL_NO_DISPLAY) {
      eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      if (surface_ != EGL_NO_SURFACE) eglDestroySurface(display_, surface_);
      if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
#if defined(INSAT_LEAK_CHECK_BEFORE_EGL_TERMINATE)
      // Under ASan the leak check runs here, once, instead of at exit: eglTerminate unloads Mesa's
      // DRI driver (swrast_dri.so), whose globals still point at the ~240 bytes it keeps for the
      // process, so LeakSanitizer's exit-time scan would find them unreachable and report a leak that
      // is the driver's (none with the driver kept loaded). Everything of ours is freed or reachable
      // by now (the FrameRenderer is destroyed before this); only eglTerminate's own frees and the
      // static destructors after it go unchecked.
      __lsan_do_leak_check();
#endif
      eglTerminate(display_);
    }
  }
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  const std::string& description() const { return description_; }

 private:
  bool TryDisplay(EGLDisplay display, const std::string& name, std::vector<std::string>& failures) {
    auto fail = [&](const std::string& what) {
      failures.push_back(fmt::format("{}: {} (EGL error 0x{:04x})", name, what, eglGetError()));
      if (display != EGL_NO_DISPLAY) eglTerminate(display);
      return false;
    };
    if (display == EGL_NO_DISPLAY) return fail("no display");
    EGLint major = 0, minor = 0;
    if (!eglInitialize(display, &major, &minor)) return fail("eglInitialize failed");
    if (!eglBindAPI(EGL_OPENGL_API)) return fail("desktop OpenGL is not supported");
    const EGLint attributes[] = {EGL_RED_SIZE,        8, EGL_GREEN_SIZE,   8,
                                 EGL_BLUE_SIZE,       8, EGL_ALPHA_SIZE,   8,
                                 EGL_DEPTH_SIZE,      24, EGL_STENCIL_SIZE, 8,
                                 EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
                                 EGL_NONE};
    EGLConfig config = nullptr;
    EGLint configs = 0;
    if (!eglChooseConfig(display, attributes, &config, 1, &configs) || configs < 1) {
      return fail("no RGBA8/depth24/stencil8 OpenGL config");
    }
    EGLContext context = eglCreateContext(display, config, EGL_NO_CONTEXT, nullptr);
    if (context == EGL_NO_CONTEXT) return fail("eglCreateContext failed");
    EGLSurface surface = EGL_NO_SURFACE;
    if (!HasExtension(eglQueryString(display, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context")) {
      const EGLint pbuffer[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      surface = eglCreatePbufferSurface(display, config, pbuffer);
      if (surface == EGL_NO_SURFACE) {
        eglDestroyContext(display, context);
        return fail("neither surfaceless contexts nor a pbuffer");
      }
    }
    if (!eglMakeCurrent(display, surface, surface, context)) {
      if (surface != EGL_NO_SURFACE) eglDestroySurface(display, surface);
      eglDestroyContext(display, context);
      return fail("eglMakeCurrent failed");
    }
    display_ = display;
    context_ = context;
    surface_ = surface;
    const char* vendor = eglQueryString(display, EGL_VENDOR);
    description_ = fmt::format("{} (EGL {}.{}, {})", name, major, minor, vendor ? vendor : "unknown vendor");
    return true;
  }

  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  EGLSurface surface_ = EGL_NO_SURFACE;
  std::string description_;
};

// ---- Camera framing -----------------------------------------------------------------------------

struct Box {
  std::array<double, 3> lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  bool empty() const { return lo[0] > hi[0]; }
  void Add(const double c[3], const double half[3]) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], c[k] - half[k]);
      hi[k] = std::max(hi[k], c[k] + half[k]);
    }
  }
};

/// Adds geom g's world-aligned bounding box at the pose in `d` (planes, infinite, are skipped).
void AddGeom(const mjModel& m, const mjData& d, int g, Box& box) {
  const int type = m.geom_type[g];
  if (type == mjGEOM_PLANE) return;
  const mjtNum* s = m.geom_size + 3 * g;
  double local[3];
  switch (type) {
    case mjGEOM_SPHERE: local[0] = local[1] = local[2] = s[0]; break;
    case mjGEOM_CAPSULE: local[0] = local[1] = s[0], local[2] = s[0] + s[1]; break;
    case mjGEOM_CYLINDER: local[0] = local[1] = s[0], local[2] = s[1]; break;
    case mjGEOM_BOX:
    case mjGEOM_ELLIPSOID: local[0] = s[0], local[1] = s[1], local[2] = s[2]; break;
    default: local[0] = local[1] = local[2] = m.geom_rbound[g]; break;  // meshes, height fields
  }
  const mjtNum* R = d.geom_xmat + 9 * g;
  double half[3];
  for (int r = 0; r < 3; ++r) {
    half[r] = std::abs(R[3 * r]) * local[0] + std::abs(R[3 * r + 1]) * local[1] + std::abs(R[3 * r + 2]) * local[2];
  }
  box.Add(d.geom_xpos + 3 * g, half);
}

/// A free camera that frames the robot over every state of the plan, and the contact surfaces (so
/// it does not depend on the number of frames). A planar robot (every joint axis parallel) is seen
/// along its joint axis, from 20° above; any other with the model's own free-camera angles
/// (<visual><global azimuth elevation>).
CameraPose DefaultCamera(const Scenario& scenario, mjModel& m, mjData& d, const std::vector<std::vector<double>>& states,
                         double aspect) {
  CameraPose cam;
  cam.azimuth = m.vis.global.azimuth;
  cam.elevation = m.vis.global.elevation;
  Box box;
  for (size_t f = 0; f < states.size(); ++f) {
    mju_copy(d.qpos, states[f].data(), m.nq);
    mj_kinematics(&m, &d);
    if (f == 0) {
      bool planar = m.njnt > 0;
      const mjtNum* a0 = d.xaxis;
      for (int j = 1; j < m.njnt && planar; ++j) {
        mjtNum cross[3];
        mju_cross(cross, a0, d.xaxis + 3 * j);
        planar = mju_norm3(cross) < 1e-6;
      }
      if (planar) {
        // Look along the axis, choosing its sign so the camera sits on the -y side (MuJoCo's azimuth 90)
        // when the axis is horizontal-ish; a vertical axis (motion in a horizontal plane): from above.
        if (std::abs(a0[2]) > 0.9) {
          cam.azimuth = 90.0;
          cam.elevation = -89.0;
        } else {
          double ax = a0[0], ay = a0[1];
          if (ay < 0.0 || (ay == 0.0 && ax < 0.0)) ax = -ax, ay = -ay;
          cam.azimuth = std::atan2(ay, ax) * 180.0 / mjPI;
          cam.elevation = -20.0;
        }
      }
    }
    for (int g : scenario.robot_geoms()) AddGeom(m, d, g, box);
    for (int g : scenario.contact_surface_geoms()) AddGeom(m, d, g, box);
  }
  if (box.empty()) {  // nothing but planes: MuJoCo's own statistic
    cam.lookat = {m.stat.center[0], m.stat.center[1], m.stat.center[2]};
    cam.distance = 1.5 * m.stat.extent;
    return cam;
  }
  for (int k = 0; k < 3; ++k) cam.lookat[k] = 0.5 * (box.lo[k] + box.hi[k]);
  // The free camera's frame (as mjv_updateCamera builds it): every box corner must fall inside the
  // perspective frustum, |x| ≤ (D + z)·tan(fovy/2)·aspect and |y| ≤ (D + z)·tan(fovy/2).
  const double az = cam.azimuth * mjPI / 180.0, el = cam.elevation * mjPI / 180.0;
  const double forward[3] = {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
  const double up[3] = {-std::sin(el) * std::cos(az), -std::sin(el) * std::sin(az), std::cos(el)};
  double right[3];
  mju_cross(right, forward, up);
  const double tan_half = std::tan(0.5 * m.vis.global.fovy * mjPI / 180.0);
  double distance = 0.0;
  for (int c = 0; c < 8; ++c) {
    double p[3];
    for (int k = 0; k < 3; ++k) p[k] = ((c >> k) & 1 ? box.hi[k] : box.lo[k]) - cam.lookat[k];
    const double x = mju_dot3(p, right), y = mju_dot3(p, up), z = mju_dot3(p, forward);
    distance = std::max({distance, std::abs(y) / tan_half - z, std::abs(x) / (tan_half * aspect) - z});
  }
  cam.distance = 1.15 * std::max(distance, 1e-3);
  return cam;
}

// ---- Rendering ----------------------------------------------------------------------------------

/// MuJoCo's renderer on the current OpenGL context, into its offscreen buffer of width × height.
/// Owns a model copy: the offscreen size, the contact colours, the force arrows' scale and the
/// contact margins are set on the copy (margin − gap, gap 0: only the contacts that carry force are
/// drawn, not the near contacts the loader asks MuJoCo to report for the virtual contact model).
/// Which robot geoms touch a surface is measured as the planner does, on the scenario's own model:
/// a MuJoCo contact with dist ≤ ContactDynamicsOptions::touch_distance.
class FrameRenderer {
 public:
  FrameRenderer(const Scenario& scenario, int width, int height)
      : scenario_(scenario), model_(CopyModel(scenario.model())), width_(width), height_(height) {
    mjModel& m = *model_;
    for (int g = 0; g < m.ngeom; ++g) {
      m.geom_margin[g] -= m.geom_gap[g];
      m.geom_gap[g] = 0.0;
    }
    m.vis.global.offwidth = std::max(m.vis.global.offwidth, width);
    m.vis.global.offheight = std::max(m.vis.global.offheight, height);
    std::copy(kContactRgba.begin(), kContactRgba.end(), m.vis.rgba.contactpoint);
    std::copy(kContactRgba.begin(), kContactRgba.end(), m.vis.rgba.contactforce);
    data_ = MakeData(m);
    touch_data_ = MakeData(scenario.model());
    mjv_defaultOption(&option_);
    option_.flags[mjVIS_CONTACTPOINT] = 1;
    option_.flags[mjVIS_CONTACTFORCE] = 1;
    mjv_defaultScene(&scene_);
    mjv_makeScene(&m, &scene_, std::max(2000, 4 * m.ngeom + 1000));
    mjr_defaultContext(&context_);
    mjr_makeContext(&m, &context_, height >= 600 ? mjFONTSCALE_150 : mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &context_);
    if (context_.currentBuffer != mjFB_OFFSCREEN) {
      throw GlError("MuJoCo's offscreen framebuffer is not available on this OpenGL context");
    }
  }
  ~FrameRenderer() {
    mjr_freeContext(&context_);
    mjv_freeScene(&scene_);
  }
  FrameRenderer(const FrameRenderer&) = delete;
  FrameRenderer& operator=(const FrameRenderer&) = delete;

  mjModel& model() { return *model_; }
  mjData& data() { return *data_; }

  /// Scales the contact force arrows so that the robot's weight is `length` [m] long.
  void SetForceArrowLength(double length) {
    const double weight = model_->body_subtreemass[0] * mju_norm3(model_->opt.gravity);
    if (weight > 0.0) model_->vis.map.force = static_cast<float>(length / weight);
  }

  /// The frame's RGB pixels, top row first (width × height × 3).
  std::vector<unsigned char> Render(const Frame& frame, const CameraPose& pose) {
    mjModel& m = *model_;
    mjData& d = *data_;
    mj_resetData(&m, &d);
    mju_copy(d.qpos, frame.q.data(), m.nq);
    mju_copy(d.qvel, frame.qd.data(), m.nv);
    if (!frame.u.empty()) mju_copy(d.ctrl, frame.u.data(), m.nu);
    mj_forward(&m, &d);

    mjvCamera cam;
    mjv_defaultCamera(&cam);
    cam.type = mjCAMERA_FREE;
    cam.azimuth = pose.azimuth;
    cam.elevation = pose.elevation;
    cam.distance = pose.distance;
    for (int k = 0; k < 3; ++k) cam.lookat[k] = pose.lookat[k];
    mjv_updateScene(&m, &d, &option_, nullptr, &cam, mjCAT_ALL, &scene_);

    std::set<int> touched;
    for (const auto& name : frame.contact) touched.insert(mj_name2id(&m, mjOBJ_GEOM, name.c_str()));
    const std::set<int> touching = RobotGeomsTouching(frame, touched);
    for (int i = 0; i < scene_.ngeom; ++i) {
      mjvGeom& g = scene_.geoms[i];
      if (g.objtype != mjOBJ_GEOM) continue;
      const auto* rgba = touched.count(g.objid)    ? &kTouchedSurfaceRgba
                         : touching.count(g.objid) ? &kTouchingRobotRgba
                                                   : nullptr;
      if (rgba) {
        std::copy(rgba->begin(), rgba->end(), g.rgba);
        g.texid = -1;
      }
    }

    const mjrRect viewport{0, 0, width_, height_};
    mjr_render(viewport, &scene_, &context_);
    const std::string label = fmt::format("t = {:.2f} s", frame.t);
    const std::string surfaces = frame.contact.empty() ? std::string("free") : fmt::format("{}", fmt::join(frame.contact, " "));
    mjr_overlay(mjFONT_NORMAL, mjGRID_BOTTOMLEFT, viewport, label.c_str(), surfaces.c_str(), &context_);

    std::vector<unsigned char> bottom_up(static_cast<size_t>(width_) * height_ * 3);
    mjr_readPixels(bottom_up.data(), nullptr, viewport, &context_);
    std::vector<unsigned char> rgb(bottom_up.size());
    const size_t row = static_cast<size_t>(width_) * 3;
    for (int r = 0; r < height_; ++r) {
      std::copy_n(bottom_up.begin() + static_cast<std::ptrdiff_t>((height_ - 1 - r) * row), row,
                  rgb.begin() + static_cast<std::ptrdiff_t>(r * row));
    }
    return rgb;
  }

 private:
  /// Robot geoms within touch distance of one of the `surfaces` at the frame's configuration.
  std::set<int> RobotGeomsTouching(const Frame& frame, const std::set<int>& surfaces) {
    std::set<int> geoms;
    if (surfaces.empty()) return geoms;
    const mjModel& m = scenario_.model();
    mjData& d = *touch_data_;
    mju_copy(d.qpos, frame.q.data(), m.nq);
    mj_fwdPosition(&m, &d);
    const double touch = ContactDynamicsOptions{}.touch_distance;
    for (int i = 0; i < d.ncon; ++i) {
      const mjContact& c = d.contact[i];
      if (c.dist > touch) continue;
      if (surfaces.count(c.geom2) && scenario_.is_robot_geom(c.geom1)) geoms.insert(c.geom1);
      if (surfaces.count(c.geom1) && scenario_.is_robot_geom(c.geom2)) geoms.insert(c.geom2);
    }
    return geoms;
  }

  const Scenario& scenario_;
  MjModelPtr model_;
  MjDataPtr data_, touch_data_;
  int width_, height_;
  mjvOption option_{};
  mjvScene scene_{};
  mjrContext context_{};
};

/// Frames side by side, in two rows beyond four frames, kGapPixels of white between them.
struct Strip {
  int width = 0, height = 0, columns = 0, rows = 0;
  std::vector<unsigned char> rgb;
};

Strip MakeStrip(int frames, int width, int height) {
  Strip s;
  s.rows = frames > 4 ? 2 : 1;
  s.columns = (frames + s.rows - 1) / s.rows;
  s.width = s.columns * width + (s.columns - 1) * kGapPixels;
  s.height = s.rows * height + (s.rows - 1) * kGapPixels;
  s.rgb.assign(static_cast<size_t>(s.width) * s.height * 3, 255);
  return s;
}

void PlaceFrame(Strip& s, int k, const std::vector<unsigned char>& rgb, int width, int height) {
  const int x0 = (k % s.columns) * (width + kGapPixels), y0 = (k / s.columns) * (height + kGapPixels);
  for (int r = 0; r < height; ++r) {
    std::copy_n(rgb.begin() + static_cast<std::ptrdiff_t>(r) * width * 3, width * 3,
                s.rgb.begin() + (static_cast<std::ptrdiff_t>(y0 + r) * s.width + x0) * 3);
  }
}

void WritePng(const std::string& file, const Strip& s) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(s.width);
  image.height = static_cast<png_uint_32>(s.height);
  image.format = PNG_FORMAT_RGB;
  if (!png_image_write_to_file(&image, file.c_str(), 0, s.rgb.data(), 0, nullptr)) {
    throw OutputError(fmt::format("cannot write {}: {}", file, image.message));
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Render a solved plan (plan.json, docs/plan-format.md) as a film strip: K states spread evenly\n"
      "over the plan, first and last included, side by side in one PNG (two rows beyond 4 frames,\n"
      "4 px white gaps). Each state is set with mj_forward (q, q̇, and the interval's torque u as\n"
      "ctrl) and rendered offscreen with MuJoCo's renderer. Contact surfaces the plan touches at a\n"
      "frame (plan.json `contact`) are drawn green and the robot geoms within 2 mm of them orange;\n"
      "MuJoCo's active contacts are drawn as magenta points with force arrows (the robot's weight\n"
      "is a quarter of the view's height); the time and the touched surfaces ('free' for none) are\n"
      "written at the bottom of each frame.\n"
      "OpenGL comes from EGL without a window system (Mesa's surfaceless platform, else an EGL\n"
      "device, else EGL's default display): no X server or display is needed.\n"
      "Default camera: it frames the robot over all states of the plan and the contact surfaces; a planar robot\n"
      "is seen along its joint axis from 20 degrees above, any other from the model's own free-camera\n"
      "angles. The camera used is printed; --camera overrides it.\n"
      "Exit codes: 0 written, 1 bad input (missing file, bad JSON, plan not solved, plan and scenario\n"
      "do not match), 2 no OpenGL context or rendering failed, 3 the PNG could not be written."};
  std::string scenario_file, plan_file, out, camera_text;
  int frames = 6, width = 480, height = 360;
  std::optional<double> payload_mass;
  bool verbose = false;
  app.add_option("scenario", scenario_file, "scenario MJCF file the plan was made for (configs/scenarios/*.xml)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("plan", plan_file, "plan.json (status must be \"solved\")")->required()->check(CLI::ExistingFile);
  app.add_option("--out", out, "PNG file to write")->required();
  app.add_option("--frames", frames, "number of frames K (1: the final state only)")
      ->check(CLI::Range(1, 32))
      ->capture_default_str();
  app.add_option("--width", width, "width of one frame [px]")->check(CLI::Range(16, 4096))->capture_default_str();
  app.add_option("--height", height, "height of one frame [px]")->check(CLI::Range(16, 4096))->capture_default_str();
  app.add_option("--camera", camera_text,
                 "free camera \"azimuth elevation distance lookat_x lookat_y lookat_z\" (degrees, m; MuJoCo's "
                 "mjvCamera: azimuth 90 looks along +y, elevation < 0 looks down)");
  app.add_option("--payload-mass", payload_mass,
                 "payload mass [kg] (default: the plan's payload_mass if it has one, else the scenario's); "
                 "it changes the contact forces drawn, not the poses")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--verbose", verbose, "print the OpenGL context and the frames chosen");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitBadInput;  // --help: 0; a bad or missing argument or file: 1
  }

  try {
    InstallMujocoErrorHandlers();
    std::optional<CameraPose> camera_override;
    if (!camera_text.empty()) camera_override = ParseCamera(camera_text);
    PlanData plan = render::ReadPlan(plan_file);
    Scenario scenario = [&] {
      try {
        Scenario s = Scenario::Load(scenario_file);
        const std::optional<double> mass = payload_mass ? payload_mass : plan.payload_mass;
        if (mass && *mass != s.payload_mass()) s = s.WithPayloadMass(*mass);
        return s;
      } catch (const ScenarioError& e) {
        throw InputError(e.what());
      } catch (const MujocoError& e) {
        throw InputError(fmt::format("scenario {}: {}", scenario_file, e.what()));
      }
    }();
    if (!plan.scenario.empty() && plan.scenario != scenario.name()) {
      fmt::print(stderr, "insat-render: warning: plan {} was made for scenario '{}', rendering it in '{}' ({})\n",
                 plan_file, plan.scenario, scenario.name(), scenario_file);
    }
    render::CheckPlanMatchesScenario(plan, scenario, plan_file);
    for (const std::string& name : render::DropUnknownSurfaces(plan, scenario)) {
      fmt::print(stderr, "insat-render: warning: plan {} touches '{}', which is no contact surface of {}: not marked\n",
                 plan_file, name, scenario.source());
    }
    const std::vector<Frame> chosen = render::SelectFrames(plan, frames);

    std::optional<EglContext> gl;
    std::optional<FrameRenderer> renderer;
    try {
      gl.emplace();
      renderer.emplace(scenario, width, height);
    } catch (const MujocoError& e) {
      throw GlError(fmt::format("MuJoCo cannot render on this OpenGL context: {}", e.what()));
    }
    if (verbose) fmt::print("insat-render: OpenGL from {}\n", gl->description());
    const CameraPose camera = camera_override
                                  ? *camera_override
                                  : DefaultCamera(scenario, renderer->model(), renderer->data(), plan.q,
                                                  static_cast<double>(width) / height);
    // Force arrows: the robot's weight spans half the view's half-height at the lookat point.
    renderer->SetForceArrowLength(0.5 * camera.distance *
                                  std::tan(0.5 * renderer->model().vis.global.fovy * mjPI / 180.0));

    Strip strip = MakeStrip(static_cast<int>(chosen.size()), width, height);
    for (size_t k = 0; k < chosen.size(); ++k) {
      if (verbose) {
        fmt::print("insat-render: frame {}: state {} t = {:.3f} s contact [{}]\n", k, chosen[k].index, chosen[k].t,
                   fmt::join(chosen[k].contact, " "));
      }
      try {
        PlaceFrame(strip, static_cast<int>(k), renderer->Render(chosen[k], camera), width, height);
      } catch (const MujocoError& e) {
        throw GlError(fmt::format("rendering frame {} failed: {}", k, e.what()));
      }
    }
    WritePng(out, strip);
    fmt::print("insat-render: wrote {} ({} frame(s) of {}x{}, t = {:.2f} .. {:.2f} s, {}x{} px); camera {}\n", out,
               chosen.size(), width, height, chosen.front().t, chosen.back().t, strip.width, strip.height,
               camera.Describe());
    return 0;
  } catch (const InputError& e) {
    fmt::print(stderr, "insat-render: {}\n", e.what());
    return kExitBadInput;
  } catch (const GlError& e) {
    fmt::print(stderr, "insat-render: {}\n", e.what());
    return kExitNoGl;
  } catch (const OutputError& e) {
    fmt::print(stderr, "insat-render: {}\n", e.what());
    return kExitWriteFailed;
  } catch (const std::exception& e) {
    fmt::print(stderr, "insat-render: {}\n", e.what());
    return kExitNoGl;
  }
}

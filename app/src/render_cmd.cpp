#include "render_cmd.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "commands.h"
#include "render/exact_render.h"
#include "render/image_io.h"
#include "render/renderer.h"
#include "render/scene_io.h"

namespace app {

namespace {

int FailStatus(const gbuf::Status& s) { return Fail(s.ToString()); }

}  // namespace

std::string CheckRenderArgs(const RenderArgs& a) {
  if (a.outs.empty()) return "--out FILE is required (.exr, .pfm or .png)";
  for (const std::string& out : a.outs) {
    const auto dot = out.rfind('.');
    const std::string ext = dot == std::string::npos ? "" : out.substr(dot);
    if (ext != ".exr" && ext != ".pfm" && ext != ".png")
      return "--out " + out + ": the image type comes from the extension: .exr, .pfm or .png";
  }
  render::RenderSettings probe;
  if (!a.mode.empty())
    if (gbuf::Status s = render::ParseShadeMode(a.mode, probe); !s.ok()) return "--mode: " + s.message();
  if (!a.aa.empty())
    if (gbuf::Status s = render::ParseAntiAlias(a.aa, probe); !s.ok()) return "--aa: " + s.message();
  if (!a.filter.empty())
    if (gbuf::Status s = render::ParseFilter(a.filter, probe); !s.ok()) return "--filter: " + s.message();
  if (a.zoom && !(*a.zoom > 0 && *a.zoom <= 64)) return "--zoom must be a scale in (0, 64]";
  if (!a.crop.empty()) {
    double v[4];
    char tail = 0;
    if (std::sscanf(a.crop.c_str(), "%lf,%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &v[3], &tail) != 4 ||
        !(std::isfinite(v[0]) && std::isfinite(v[1]) && v[2] > 0 && v[3] > 0))
      return "--crop must be X,Y,W,H in the camera's pixels (W, H > 0), got '" + a.crop + "'";
  }
  if ((a.zoom || !a.crop.empty()) && a.aa != "" && a.aa != "exact") return "--zoom and --crop re-render from the cross scan buffer: they need --aa exact";
  if (a.exposure && !std::isfinite(*a.exposure)) return "--exposure must be a finite number of stops";
  return "";
}

int RenderAndWrite(render::Scene& scene, const RenderArgs& a, const std::string& what) {
  if (std::string e = CheckRenderArgs(a); !e.empty()) return Fail(e);
  if (!a.mode.empty()) render::ParseShadeMode(a.mode, scene.settings);
  if (!a.aa.empty()) render::ParseAntiAlias(a.aa, scene.settings);
  if (!a.filter.empty()) render::ParseFilter(a.filter, scene.settings);
  if (gbuf::Status v = render::ValidateScene(scene); !v.ok()) return FailStatus(v);
  if ((a.zoom || !a.crop.empty()) && scene.settings.antiAlias != render::AntiAlias::kExact)
    return Fail("--zoom and --crop re-render from the cross scan buffer: they need exact anti-aliasing (--aa exact)");
  if (a.exposure) scene.settings.exposureStops = *a.exposure;
  if (a.noBuffer) scene.settings.useBuffer = false;
  const bool tty = ::isatty(2) != 0;
  int lastPct = -1;
  render::Progress progress = [&](double f) {
    const int pct = static_cast<int>(100 * f);
    if (tty && pct != lastPct) {
      std::fprintf(stderr, "\r[gbcam] rendering %s ... %3d%%", what.c_str(), pct);
      lastPct = pct;
    }
  };
  render::RenderStats st;
  gbuf::Expected<render::Image> img = gbuf::Status{};
  if (a.zoom || !a.crop.empty()) {
    // One visibility pass at the camera's resolution; the window re-rendered from its buffer.
    render::FrameWindow win;
    win.scale = a.zoom ? *a.zoom : 1.0;
    if (!a.crop.empty()) {
      double v[4];
      std::sscanf(a.crop.c_str(), "%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2], &v[3]);
      win.origin = {v[0], v[1]};
      win.width = static_cast<int>(std::lround(v[2] * win.scale));
      win.height = static_cast<int>(std::lround(v[3] * win.scale));
    }
    auto ex = std::make_shared<render::ExactStats>();
    auto r = render::ExactRenderer::Create(scene, ex.get());
    if (!r) return FailStatus(r.status());
    img = r.value()->Render(win, progress, ex.get());
    st.exactStats = ex;
    st.pixels = img ? static_cast<int64_t>(img->width) * img->height : 0;
    st.prepareSeconds = ex->prepareSeconds + ex->lightSeconds;
    st.visibilitySeconds = ex->scanSeconds;
    st.shadeSeconds = ex->shadeSeconds;
    st.triangles = ex->eye.triangles;
    st.shade = ex->shade;
  } else {
    img = render::Render(scene, progress, &st);
  }
  if (tty) std::fprintf(stderr, "\n");
  if (!img) return FailStatus(img.status());
  for (const std::string& out : a.outs)
    if (gbuf::Status w = render::WriteImage(*img, out, scene.settings.exposureStops); !w.ok()) return FailStatus(w);
  const render::ShadeStats& sh = st.shade;
  const double pts = std::max<double>(1, static_cast<double>(sh.points));
  const bool mc = scene.settings.mode == render::ShadeMode::kMonteCarlo;
  std::string aaText;
  if (const render::ExactStats* ex = st.exactStats.get()) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "exact coverage (cross scan buffer, %s filter%s): %lld fragments (%.2f a pixel), %lld pieces, %lld edge "
                  "crossings, %lld depth splits, %lld back faces culled%s",
                  scene.settings.filter == render::PixelFilter::kTent ? "tent" : "box",
                  (a.zoom || !a.crop.empty()) ? ", re-rendered from the buffer" : "",
                  static_cast<long long>(ex->eye.fragments), ex->eye.fragments / std::max(1.0, static_cast<double>(st.pixels)),
                  static_cast<long long>(ex->eye.pieces), static_cast<long long>(ex->eye.crossings),
                  static_cast<long long>(ex->eye.splits), static_cast<long long>(ex->culled),
                  ex->hiddenPieces > 0 ? (", two-pass shadows: " + std::to_string(ex->hiddenPieces) + " hidden pieces").c_str() : "");
    aaText = buf;
  } else {
    aaText = std::to_string(scene.settings.aa * scene.settings.aa) + " sub-samples per pixel";
  }
  std::printf("render %d x %d, %s, %s: %.2f s (prepare %.2f, visibility %.2f, shading %.2f); "
              "%lld shaded point-lights, candidates per point %.1f of %lld polygons (cells listed %.1f), occluders %.1f, "
              "edges %.1f%s -> %s\n",
              img->width, img->height, aaText.c_str(),
              mc ? ("monte carlo " + std::to_string(scene.settings.samples) + " samples").c_str() : "exact",
              st.prepareSeconds + st.visibilitySeconds + st.shadeSeconds, st.prepareSeconds, st.visibilitySeconds,
              st.shadeSeconds, static_cast<long long>(sh.points), sh.clip.candidates / pts,
              static_cast<long long>(st.triangles), sh.listed / pts, sh.clip.occluders / pts, sh.clip.edges / pts,
              scene.settings.useBuffer ? "" : " (no buffer: every polygon tested)", a.outs.front().c_str());
  return 0;
}

int RunRender(const RenderArgs& a) {
  if (std::string e = CheckRenderArgs(a); !e.empty()) return Fail(e);  // before the scene's meshes load
  auto scene = render::ReadScene(a.scene);
  if (!scene) return FailStatus(scene.status());
  return RenderAndWrite(*scene, a, a.scene);
}

}  // namespace app

#include "render_cmd.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "commands.h"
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
  if (a.aa && (*a.aa < 1 || *a.aa > 16)) return "--aa must be 1..16 sub-samples per pixel side";
  if (a.exposure && !std::isfinite(*a.exposure)) return "--exposure must be a finite number of stops";
  return "";
}

int RenderAndWrite(render::Scene& scene, const RenderArgs& a, const std::string& what) {
  if (std::string e = CheckRenderArgs(a); !e.empty()) return Fail(e);
  if (!a.mode.empty()) render::ParseShadeMode(a.mode, scene.settings);
  if (a.aa) scene.settings.aa = *a.aa;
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
  auto img = render::Render(scene, progress, &st);
  if (tty) std::fprintf(stderr, "\n");
  if (!img) return FailStatus(img.status());
  for (const std::string& out : a.outs)
    if (gbuf::Status w = render::WriteImage(*img, out, scene.settings.exposureStops); !w.ok()) return FailStatus(w);
  const render::ShadeStats& sh = st.shade;
  const double pts = std::max<double>(1, static_cast<double>(sh.points));
  const bool mc = scene.settings.mode == render::ShadeMode::kMonteCarlo;
  std::printf("render %d x %d, %d x %d sub-samples per pixel, %s: %.2f s (prepare %.2f, visibility %.2f, shading %.2f); "
              "%lld shaded point-lights, candidates per point %.1f of %lld polygons (cells listed %.1f), occluders %.1f, "
              "edges %.1f%s -> %s\n",
              img->width, img->height, scene.settings.aa, scene.settings.aa,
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

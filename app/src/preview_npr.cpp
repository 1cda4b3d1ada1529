// gbcam preview --style npr: line drawings of a part (or of a job's part) from any view (issue 20).
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "preview_cmd.h"
#include "drawings_glue.h"
#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "jobs/job.h"
#include "jobs/part.h"
#include "postproc/gcode_reader.h"
#include "render/drawings.h"

namespace app {

namespace {

int FailStatus(const gbuf::Status& s) { return Fail(s.ToString()); }

std::string LowerExt(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

// The part to draw: a part file, or the part a job file places.
gbuf::Expected<jobs::Part> PreviewPart(const PreviewArgs& a, std::string& what) {
  if (LowerExt(a.part.path) == ".toml" && jobs::IsJobFile(a.part.path)) {
    auto job = jobs::LoadJob(a.part.path, "");
    if (!job) return job.status();
    what = "job " + job->name + " (" + std::to_string(job->ops.size()) + " operations): " + job->part.source;
    for (const auto& w : job->part.warnings) std::fprintf(stderr, "gbcam: warning: %s\n", w.c_str());
    return std::move(job->part);
  }
  const PartArgs& p = a.part;
  if (p.up != "z" && p.up != "y")
    return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "--up must be 'z' or 'y', got '" + p.up + "'");
  if (!std::isfinite(p.scale) || p.scale <= 0) return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "--scale must be > 0");
  if (!std::isfinite(p.fitMm) || p.fitMm < 0) return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "--fit must be >= 0 mm");
  auto part = jobs::LoadPart(p.path, p.Placement(), !p.keepHoles, p.iso);
  if (!part) return part.status();
  for (const auto& w : part->warnings) std::fprintf(stderr, "gbcam: warning: %s: %s\n", p.path.c_str(), w.c_str());
  what = part->source;
  return part;
}

}  // namespace

int RunPreviewNpr(const PreviewArgs& a) {
  if (a.render.outs.size() != 1) return Fail("--style npr writes one picture: give one --out FILE.png or FILE.svg");
  const std::string out = a.render.outs.front();
  const std::string ext = LowerExt(out);
  if (ext != ".png" && ext != ".svg") return Fail("--out must end in .png or .svg, got '" + out + "'");
  auto lines = render::ParseLineKinds(a.lines);
  if (!lines) return FailStatus(lines.status());
  render::NprStyle st;
  st.lines = *lines;
  if (a.fill == "toon") st.fill = render::Fill::kToon;
  else if (a.fill == "white") st.fill = render::Fill::kWhite;
  else if (a.fill == "tone") st.fill = render::Fill::kTone;
  else return Fail("--fill must be toon, white or tone, got '" + a.fill + "'");
  if (!(a.creaseDeg > 0 && a.creaseDeg < 180)) return Fail("--crease must be in (0, 180) degrees, got " + gbuf::FormatFixed(a.creaseDeg, 3));
  if (!(a.contourMm >= 0) || !std::isfinite(a.contourMm)) return Fail("--contour must be >= 0 mm (0: automatic)");
  if (!(a.hatchPx >= 1 && a.hatchPx <= 100)) return Fail("--hatch-spacing must be in [1, 100] pixels");
  for (const std::string& ls : a.lineStyles)
    if (auto s = render::ApplyLineStyle(ls, st.styles); !s.ok()) return FailStatus(s);
  st.edges.creaseAngleDeg = a.creaseDeg;
  st.contours.intervalMm = a.contourMm;
  st.hatch.spacingPx = a.hatchPx;
  auto camera = render::ParseView(a.view, a.fovDeg);
  if (!camera) return FailStatus(camera.status());

  Progress pr = Progress::ForTerminal();
  Stopwatch total;
  std::string what;
  pr.Stage("loading " + a.part.path);
  auto part = PreviewPart(a, what);
  if (!part) return FailStatus(part.status());
  pr.Done(total.Seconds());
  // A program to draw over the part.
  std::vector<render::PathPolyline> paths;
  if (!a.program.empty()) {
    auto text = gbuf::ReadFileBytes(a.program);
    if (!text) return FailStatus(text.status());
    postproc::ReaderOptions ro;
    auto tp = postproc::ReadGcode(*text, a.program, ro);
    if (!tp) return FailStatus(tp.status());
    paths = PathPolylines(tp->toolpath);
  }
  int widthPx = a.widthPx, heightPx = a.heightPx;
  if (!a.size.empty()) {
    char tail = 0;
    if (std::sscanf(a.size.c_str(), "%dx%d%c", &widthPx, &heightPx, &tail) != 2 || widthPx < 1 || heightPx < 1)
      return Fail("--size must be WIDTHxHEIGHT in pixels, got '" + a.size + "'");
  }
  auto view = render::FrameView(*camera, part->stats.bounds, widthPx, heightPx);
  if (!view) return FailStatus(view.status());
  render::ViewOptions vo;
  vo.smoothAngleDeg = a.creaseDeg;
  render::ViewStats vs;
  Stopwatch swv;
  pr.Stage("rendering the " + std::string(render::ViewKindName(camera->kind)) + " view " + std::to_string(view->grid.nx) + " x " +
           std::to_string(view->grid.ny));
  auto vb = render::RenderView({PartObject(*part)}, *view, vo, &vs);
  if (!vb) return FailStatus(vb.status());
  const double tView = swv.Seconds();
  pr.Done(tView);
  pr.Stage("drawing lines");
  render::Drawing d = render::DrawNpr(*vb, st, paths);
  d.title = "gbcam preview: " + what;
  pr.Done(d.timings.Operators() + d.timings.paths + d.timings.draw);
  gbuf::Status w = ext == ".svg" ? gbuf::WriteFileAtomic(out, d.ToSvg()) : gbuf::WriteRgbPng(d.image, out);
  if (!w.ok()) return FailStatus(w);
  int counts[render::kLineKinds] = {};
  for (const auto& l : d.lines) ++counts[static_cast<int>(l.kind)];
  std::printf("preview   %s, %s view (%s), %d x %d px, %lld of %lld pixels hit\n", what.c_str(), render::ViewKindName(camera->kind),
              view->rays.perspective ? ("perspective " + gbuf::FormatFixed(camera->fovDeg, 1) + " deg").c_str() : "orthographic",
              view->grid.nx, view->grid.ny, static_cast<long long>(vs.pixelsHit), static_cast<long long>(vs.pixels));
  std::printf("lines    ");
  for (int k = 0; k < render::kLineKinds; ++k)
    if (counts[k]) std::printf(" %s %d", render::LineKindName(static_cast<render::LineKind>(k)), counts[k]);
  if (d.contourIntervalMm > 0) std::printf(" (contours every %s mm)", gbuf::FormatFixed(d.contourIntervalMm, 4).c_str());
  const render::NprTimings& t = d.timings;
  std::printf("\ntime      view %.3f s, operators %.3f s (edges %.3f, chaining %.3f, contours %.3f, tone %.3f, hatching %.3f, fill %.3f), drawing %.3f s\n",
              tView, t.Operators(), t.edges, t.chain, t.contours, t.tone, t.hatch, t.fill, t.draw + t.paths);
  std::printf("wrote     %s\n", out.c_str());
  return 0;
}

}  // namespace app

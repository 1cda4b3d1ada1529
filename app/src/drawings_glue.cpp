#include "drawings_glue.h"

#include <algorithm>
#include <cmath>

#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "render/drawings.h"

namespace app {

namespace {

Eigen::Vector3d V(const toolpath::Point3& p) { return {p.x, p.y, p.z}; }

// Every k-th sample (nearest), so a drawing stays within maxPx along its longer side; the grid's
// pitch grows by k and its origin stays.
gbuf::Raster<double> Downsample(const gbuf::Raster<double>& z, int maxPx) {
  const gbuf::Grid& g = z.grid();
  const int k = std::max(1, static_cast<int>(std::ceil(std::max(g.nx, g.ny) / static_cast<double>(maxPx))));
  if (k == 1) return z.Clone();
  const gbuf::Grid d{g.x0, g.y0, g.h * k, (g.nx + k - 1) / k, (g.ny + k - 1) / k};
  gbuf::Raster<double> out(d, gbuf::kNoHit);
  for (int j = 0; j < d.ny; ++j)
    for (int i = 0; i < d.nx; ++i) out.at(i, j) = z.at(std::min(g.nx - 1, i * k + k / 2), std::min(g.ny - 1, j * k + k / 2));
  return out;
}

gbuf::Status WritePng(const gbuf::Raster<gbuf::Rgb8>& img, const std::string& path, const std::string& role, Outputs& outputs) {
  GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(img, path));
  outputs.Add(role, path);
  return {};
}

// The part from the iso view, rendered once per run: its drawings (with and without a path) are
// drawn on this buffer.
// Framed on the part and the cuts of `paths` (rapids up to the safe height left out), so the
// whole tool path shows on its sheet.
gbuf::Expected<render::ViewBuffer> PartIsoView(const jobs::Part& part, int widthPx,
                                               const std::vector<std::vector<render::PathPolyline>>& paths = {}) {
  render::CameraSpec cam;
  cam.kind = render::ViewKind::kIso;
  gbuf::Bbox3 b = part.stats.bounds;
  for (const auto& ps : paths)
    for (const auto& p : ps)
      if (p.kind != render::PathKind::kRapid)
        for (const auto& q : p.pts) b.Add(q);
  auto view = render::FrameView(cam, b, widthPx);
  if (!view) return view.status();
  return render::RenderView({PartObject(part)}, *view);
}

// Profile, crease and boundary lines and the part's contour lines (off its walls) over toon
// bands; with a tool path over it, the contours stay out of its way.
render::Drawing PartDrawing(const render::ViewBuffer& vb, const jobs::Part& part, const std::vector<render::PathPolyline>& paths) {
  render::NprStyle st;
  if (paths.empty()) st.lines |= render::Bit(render::LineKind::kContour);
  st.contours.maxSlopeDeg = 80;
  render::Drawing d = render::DrawNpr(vb, st, paths);
  d.title = "gbcam: " + part.source;
  return d;
}

std::string Range(double range) { return gbuf::FormatFixed(range, range < 0.01 ? 4 : 3); }

}  // namespace

std::vector<render::PathPolyline> PathPolylines(const toolpath::Toolpath& tp0) {
  const toolpath::Toolpath tp = tp0.HasCycles() ? tp0.ExpandCycles() : tp0;
  std::vector<render::PathPolyline> out;
  toolpath::Point3 cur = tp.start();
  bool haveCur = true;
  auto add = [&](render::PathKind kind, const std::vector<Eigen::Vector3d>& pts) {
    if (!out.empty() && out.back().kind == kind && !out.back().pts.empty() && out.back().pts.back() == pts.front()) {
      out.back().pts.insert(out.back().pts.end(), pts.begin() + 1, pts.end());
    } else {
      out.push_back({pts, kind});
    }
  };
  for (const toolpath::Move& m : tp.moves()) {
    if (!toolpath::IsMotion(m)) continue;
    const toolpath::Point3 end = toolpath::EndOf(m, cur);
    if (haveCur && !(end == cur)) {
      if (std::holds_alternative<toolpath::Rapid>(m)) {
        add(render::PathKind::kRapid, {V(cur), V(end)});
      } else if (const auto* a = std::get_if<toolpath::Arc>(&m)) {
        std::vector<Eigen::Vector3d> pts{V(cur)};
        for (const toolpath::Point3& p : toolpath::ArcPoints(cur, *a, 0.01, 1 << 16)) pts.push_back(V(p));
        if (pts.size() < 2 || !(pts.back() == V(end))) pts.push_back(V(end));
        add(render::PathKind::kCut, pts);
      } else {
        const bool plunge = end.z < cur.z && end.x == cur.x && end.y == cur.y;
        add(plunge ? render::PathKind::kPlunge : render::PathKind::kCut, {V(cur), V(end)});
      }
    }
    cur = end;
  }
  return out;
}

render::ViewObject PartObject(const jobs::Part& part, int32_t id) {
  render::ViewObject o;
  o.id = id;
  switch (part.kind) {
    case jobs::PartKind::kMesh: o.mesh = &part.mesh; break;
    case jobs::PartKind::kCsg: o.csg = part.csg.get(); break;
    case jobs::PartKind::kVolume: o.volume = part.volume.get(); break;
  }
  return o;
}

gbuf::Status WriteJobDrawings(const jobs::JobSpec& job, const jobs::JobResult& r, const std::string& dir, Outputs& files,
                              Progress& pr) {
  Stopwatch sw;
  pr.Stage("drawing the part, its contour map, the machined surface and a setup sheet per operation (NPR)");
  const jobs::Part& part = job.part;
  std::vector<std::vector<render::PathPolyline>> opPaths;
  for (const jobs::OperationResult& o : r.ops) opPaths.push_back(PathPolylines(o.toolpath));
  const std::vector<render::PathPolyline> paths = PathPolylines(r.toolpath);
  auto vb = PartIsoView(part, 1000, {paths});
  if (!vb) return vb.status();
  const render::Drawing iso = PartDrawing(*vb, part, {});
  GBUF_RETURN_IF_ERROR(WritePng(iso.image, dir + "/drawing-part-iso.png", "drawing_part_iso_png", files));
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(dir + "/drawing-part-iso.svg", iso.ToSvg()));
  files.Add("drawing_part_iso_svg", dir + "/drawing-part-iso.svg");
  const render::Drawing map = render::ContourMap(Downsample(r.partDepth, 1200), gbuf::kNoHit, 0, "part: topographic map");
  GBUF_RETURN_IF_ERROR(WritePng(map.image, dir + "/drawing-contours.png", "drawing_contours_png", files));
  if (!r.deviation.empty()) {
    const double rangeMm = r.deviationRangeMm > 0 ? r.deviationRangeMm : 0.05;
    const gbuf::Raster<double> m = Downsample(r.stock, 1000), dv = Downsample(r.deviation, 1000);
    auto dev = render::DeviationDrawing(m, dv, rangeMm, r.floorZ, paths, 1000, 0, "machined: deviation and tool path");
    if (!dev) return dev.status();
    // The drawings colour linearly: the legend says what they clip and the true extremes.
    gbuf::DeviationScale sc;
    sc.rangeMm = rangeMm;
    if (r.ops.back().deviation.pixels > 0) {
      sc.minMm = r.ops.back().deviation.maxGougeMm;
      sc.maxMm = r.ops.back().deviation.maxLeftoverMm;
    }
    const gbuf::Raster<gbuf::Rgb8> devImg = render::WithLegend(dev->image, sc, "deviation mm");
    GBUF_RETURN_IF_ERROR(WritePng(devImg, dir + "/drawing-deviation.png", "drawing_deviation_png", files));
    render::CameraSpec cam;
    cam.kind = render::ViewKind::kIso;
    auto mach = render::MachinedSurfaceDrawing(m, dv, rangeMm, r.floorZ, paths, cam, 1000, 0, "machined stock: deviation colours");
    if (!mach) return mach.status();
    GBUF_RETURN_IF_ERROR(WritePng(render::WithLegend(mach->image, sc, "deviation mm"), dir + "/drawing-machined-iso.png",
                                  "drawing_machined_iso_png", files));
    const render::Drawing withPath = PartDrawing(*vb, part, paths);
    const gbuf::Raster<gbuf::Rgb8> sheet = render::Sheet(
        {&withPath.image, &devImg}, {"part and tool path (cuts blue, plunges orange, rapids red)", "machined surface: deviation, contours"},
        {"gbcam setup sheet: " + part.source,
         std::to_string(r.stats.moves) + " moves, feed " + gbuf::FormatFixed(r.stats.feedLengthMm / 1000, 2) + " m, rapids " +
             gbuf::FormatFixed(r.stats.rapidLengthMm / 1000, 2) + " m; deviation colours +/- " + Range(rangeMm) + " mm"});
    GBUF_RETURN_IF_ERROR(WritePng(sheet, dir + "/sheet.png", "sheet_png", files));
  }
  // One setup sheet per operation, on the iso view framed on every operation's cuts.
  auto vbOps = PartIsoView(part, 1000, opPaths);
  if (!vbOps) return vbOps.status();
  for (size_t k = 0; k < r.ops.size(); ++k) {
    const jobs::OperationResult& o = r.ops[k];
    if (o.stockAfter.empty() || o.deviationMap.empty()) continue;
    const double range = o.deviationRangeMm > 0 ? o.deviationRangeMm : 0.05;
    const render::Drawing withPath = PartDrawing(*vbOps, part, opPaths[k]);
    auto d = render::DeviationDrawing(Downsample(o.stockAfter, 1000), Downsample(o.deviationMap, 1000), range, r.floorZ, opPaths[k], 900,
                                      0, "after " + o.name);
    if (!d) return d.status();
    gbuf::DeviationScale sc;
    sc.rangeMm = range;
    if (o.deviation.pixels > 0) {
      sc.minMm = o.deviation.maxGougeMm;
      sc.maxMm = o.deviation.maxLeftoverMm;
    }
    const gbuf::Raster<gbuf::Rgb8> devImg = render::WithLegend(d->image, sc, "deviation mm");
    const gbuf::Raster<gbuf::Rgb8> sheet = render::Sheet(
        {&withPath.image, &devImg}, {"part and tool path (cuts blue, plunges orange, rapids red)", "after the operation: deviation, contours"},
        {"operation " + std::to_string(k + 1) + ": " + o.name + " (" + jobs::StrategyName(o.strategy) + ", " + o.tool.Spec() + ")",
         std::to_string(o.stats.moves) + " moves, " + gbuf::FormatFixed(o.cycle.totalS, 1) + " s planned; max gouge " +
             gbuf::FormatFixed(o.deviation.maxGougeMm, 4) + " mm, leftover p95 " + gbuf::FormatFixed(o.deviation.p95LeftoverMm, 4) + " mm; " +
             (o.verdict.passed ? "passed" : "FAILED")});
    GBUF_RETURN_IF_ERROR(WritePng(sheet, dir + "/" + o.tag + "-sheet.png", o.tag + "-sheet_png", files));
  }
  pr.Done(sw.Seconds());
  return {};
}

}  // namespace app

#include "drawings_glue.h"

#include <algorithm>
#include <cmath>

#include "cam/verify.h"
#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "job.h"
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
  outputs.files[role] = path;
  return {};
}

// The part from the iso view, rendered once per run: its drawings (with and without a path) are
// drawn on this buffer.
// Framed on the part and the cuts of `paths` (rapids up to the safe height left out), so the
// whole tool path shows on its sheet.
gbuf::Expected<render::ViewBuffer> PartIsoView(const Part& part, int widthPx,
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
render::Drawing PartDrawing(const render::ViewBuffer& vb, const Part& part, const std::vector<render::PathPolyline>& paths) {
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

render::ViewObject PartObject(const Part& part, int32_t id) {
  render::ViewObject o;
  o.id = id;
  switch (part.kind) {
    case PartKind::kMesh: o.mesh = &part.mesh; break;
    case PartKind::kCsg: o.csg = part.csg.get(); break;
    case PartKind::kVolume: o.volume = part.volume.get(); break;
  }
  return o;
}

gbuf::Status WriteMillDrawings(const Part& part, const gbuf::Raster<double>& partDepth,
                               const gbuf::Raster<double>& machined, const gbuf::Raster<double>& deviation,
                               double rangeMm, double floorZ, const toolpath::Toolpath& tp,
                               const std::string& dir, Outputs& outputs, Progress& pr) {
  Stopwatch sw;
  pr.Stage("drawing the part, its contour map and the machined surface (NPR)");
  const std::vector<render::PathPolyline> paths = PathPolylines(tp);
  auto vb = PartIsoView(part, 1000, {paths});
  if (!vb) return vb.status();
  const render::Drawing iso = PartDrawing(*vb, part, {});
  GBUF_RETURN_IF_ERROR(WritePng(iso.image, dir + "/drawing-part-iso.png", "drawing_part_iso_png", outputs));
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(outputs.files["drawing_part_iso_svg"] = dir + "/drawing-part-iso.svg", iso.ToSvg()));
  const gbuf::Raster<double> depth = Downsample(partDepth, 1200);
  const render::Drawing map = render::ContourMap(depth, gbuf::kNoHit, 0, "part: topographic map");
  GBUF_RETURN_IF_ERROR(WritePng(map.image, dir + "/drawing-contours.png", "drawing_contours_png", outputs));
  const gbuf::Raster<double> m = Downsample(machined, 1000), dv = Downsample(deviation, 1000);
  auto dev = render::DeviationDrawing(m, dv, rangeMm, floorZ, paths, 1000, 0, "machined: deviation and tool path");
  if (!dev) return dev.status();
  const gbuf::Raster<gbuf::Rgb8> devImg = render::WithLegend(dev->image, rangeMm, "deviation mm");
  GBUF_RETURN_IF_ERROR(WritePng(devImg, dir + "/drawing-deviation.png", "drawing_deviation_png", outputs));
  render::CameraSpec cam;
  cam.kind = render::ViewKind::kIso;
  auto mach = render::MachinedSurfaceDrawing(m, dv, rangeMm, floorZ, paths, cam, 1000, 0, "machined stock: deviation colours");
  if (!mach) return mach.status();
  GBUF_RETURN_IF_ERROR(WritePng(render::WithLegend(mach->image, rangeMm, "deviation mm"), dir + "/drawing-machined-iso.png",
                                "drawing_machined_iso_png", outputs));
  const render::Drawing withPath = PartDrawing(*vb, part, paths);
  const auto& st = tp.Stats();
  const gbuf::Raster<gbuf::Rgb8> sheet = render::Sheet(
      {&withPath.image, &devImg}, {"part and tool path (cuts blue, plunges orange, rapids red)", "machined surface: deviation, contours"},
      {"gbcam setup sheet: " + part.source,
       std::to_string(st.moves) + " moves, feed " + gbuf::FormatFixed(st.feedLengthMm / 1000, 2) + " m, rapids " +
           gbuf::FormatFixed(st.rapidLengthMm / 1000, 2) + " m; deviation colours +/- " + Range(rangeMm) + " mm"});
  GBUF_RETURN_IF_ERROR(WritePng(sheet, dir + "/sheet.png", "sheet_png", outputs));
  pr.Done(sw.Seconds());
  return {};
}

gbuf::Status WriteJobDrawings(const JobSpec& job, JobOutcome& out, const gbuf::Raster<double>& partV,
                              const std::string& dir, Progress& pr) {
  Stopwatch sw;
  pr.Stage("drawing the part and a setup sheet per operation (NPR)");
  std::vector<std::vector<render::PathPolyline>> opPaths;
  for (const OperationOutcome& oo : out.ops) opPaths.push_back(PathPolylines(oo.toolpath));
  auto vb = PartIsoView(job.part, 1000, opPaths);
  if (!vb) return vb.status();
  const render::Drawing iso = PartDrawing(*vb, job.part, {});
  GBUF_RETURN_IF_ERROR(WritePng(iso.image, dir + "/drawing-part-iso.png", "drawing_part_iso_png", out.outputs));
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(out.outputs.files["drawing_part_iso_svg"] = dir + "/drawing-part-iso.svg", iso.ToSvg()));
  const render::Drawing map = render::ContourMap(Downsample(partV, 1200), gbuf::kNoHit, 0, "part: topographic map");
  GBUF_RETURN_IF_ERROR(WritePng(map.image, dir + "/drawing-contours.png", "drawing_contours_png", out.outputs));
  // The compared region: the stock's XY box, as the job measures it.
  const gbuf::Bbox3 bb = job.part.stats.bounds;
  cam::Region region{bb.min.x() - job.stockMarginMm, bb.min.y() - job.stockMarginMm, bb.max.x() + job.stockMarginMm,
                     bb.max.y() + job.stockMarginMm};
  if (job.stockBox) region = {(*job.stockBox)[0], (*job.stockBox)[1], (*job.stockBox)[3], (*job.stockBox)[4]};
  for (size_t k = 0; k < out.ops.size() && k < job.ops.size(); ++k) {
    const OperationOutcome& oo = out.ops[k];
    const OperationSpec& op = job.ops[k];
    if (oo.stockExr.empty()) continue;
    auto stock = gbuf::ReadPlaneExr(oo.stockExr, "stock");
    if (!stock) return stock.status();
    gbuf::Raster<double> dev;
    cam::MeasureDeviation(*stock, partV, region, out.gougeTolMm, &dev);
    const double range = oo.deviationRangeMm > 0 ? oo.deviationRangeMm : 0.05;
    const std::vector<render::PathPolyline>& paths = opPaths[k];
    const render::Drawing withPath = PartDrawing(*vb, job.part, paths);
    auto d = render::DeviationDrawing(Downsample(*stock, 1000), Downsample(dev, 1000), range, out.floorZ, paths, 900, 0,
                                      "after " + op.name);
    if (!d) return d.status();
    const gbuf::Raster<gbuf::Rgb8> devImg = render::WithLegend(d->image, range, "deviation mm");
    const std::string stem = oo.stockExr.substr(0, oo.stockExr.size() - std::string("-stock.exr").size());
    const gbuf::Raster<gbuf::Rgb8> sheet = render::Sheet(
        {&withPath.image, &devImg}, {"part and tool path (cuts blue, plunges orange, rapids red)", "after the operation: deviation, contours"},
        {"operation " + std::to_string(k + 1) + ": " + op.name + " (" + StrategyName(op.strategy) + ", " + op.tool.Spec() + ")",
         std::to_string(oo.stats.moves) + " moves, " + gbuf::FormatFixed(oo.cycle.totalS, 1) + " s planned; max gouge " +
             gbuf::FormatFixed(oo.deviation.maxGougeMm, 4) + " mm, leftover p95 " + gbuf::FormatFixed(oo.deviation.p95LeftoverMm, 4) + " mm"});
    const std::string tag = stem.substr(stem.find_last_of('/') + 1);
    GBUF_RETURN_IF_ERROR(WritePng(sheet, stem + "-sheet.png", tag + "-sheet_png", out.outputs));
  }
  pr.Done(sw.Seconds());
  return {};
}

}  // namespace app

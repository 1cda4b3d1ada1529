#include "job_outputs.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "gbuf/image_ops.h"
#include "drawings_glue.h"

namespace app {

std::string RoleOf(const Outputs& files, const std::string& role) {
  for (const auto& [r, p] : files.files)
    if (r == role) return p;
  return "";
}

gbuf::Status WriteJobOutputs(const jobs::JobSpec& job, const jobs::JobResult& r, const std::string& dir, double wallS,
                             Outputs& files, Progress* progress) {
  const std::string d = dir + "/";
  const std::string ext = std::filesystem::path(jobs::ProgramFileName(job.dialect)).extension().string();
  for (const jobs::OperationResult& o : r.ops) {
    if (!o.noCut) {
      GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(d + o.tag + ext, o.programText));
      files.Add(o.tag + "-program", d + o.tag + ext);
    }
    if (!o.deviationMap.empty()) {
      const gbuf::DeviationScale sc = jobs::HonestScale(o.deviationRangeMm, r.gougeTolMm, o.deviation);
      GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(
          gbuf::WithDeviationLegend(gbuf::ColorizeDeviation(o.deviationMap, sc, &o.stockAfter, gbuf::kNoHit), sc,
                                    "after " + o.name + " (mm)"),
          d + o.tag + "-deviation.png"));
      files.Add(o.tag + "-deviation_png", d + o.tag + "-deviation.png");
      GBUF_RETURN_IF_ERROR(gbuf::WritePlaneExr(o.stockAfter, "stock", d + o.tag + "-stock.exr"));
      files.Add(o.tag + "-stock_exr", d + o.tag + "-stock.exr");
    }
  }
  const std::string prog = d + jobs::ProgramFileName(job.dialect);
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(prog, r.programText));
  files.Add("program", prog);
  const gbuf::Bbox3& bb = job.part.stats.bounds;
  GBUF_RETURN_IF_ERROR(gbuf::WriteGBufferExr(r.gbuffer, d + "gbuffer.exr"));
  files.Add("gbuffer", d + "gbuffer.exr");
  GBUF_RETURN_IF_ERROR(gbuf::WriteDepthPng16(r.gbuffer.depth, bb.min.z(), bb.max.z(), gbuf::kNoHit, d + "depth.png"));
  files.Add("depth_png", d + "depth.png");
  GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(r.gbuffer.depth, gbuf::kNoHit), d + "part.png"));
  files.Add("part_png", d + "part.png");
  GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(r.stock, gbuf::kNoHit), d + "machined.png"));
  files.Add("machined_png", d + "machined.png");
  if (!r.deviation.empty()) {
    const gbuf::DeviationScale sc = jobs::HonestScale(r.deviationRangeMm, r.gougeTolMm, r.ops.back().deviation);
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(
        gbuf::WithDeviationLegend(gbuf::ColorizeDeviation(r.deviation, sc, &r.stock, gbuf::kNoHit), sc, "deviation mm"),
        d + "deviation.png"));
    files.Add("deviation_png", d + "deviation.png");
  }
  if (!r.deviationNormal.empty()) {
    const jobs::NormalDeviationStats& n = r.ops.back().normal;
    cam::DeviationStats as;
    as.pixels = n.pixels;
    as.maxGougeMm = n.maxGougeMm;
    as.maxLeftoverMm = n.maxLeftoverMm;
    const gbuf::DeviationScale sc = jobs::HonestScale(std::max({-n.maxGougeMm, n.p95LeftoverMm, 0.005}), r.gougeTolMm, as);
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(
        gbuf::WithDeviationLegend(gbuf::ColorizeDeviation(r.deviationNormal, sc, &r.stock, gbuf::kNoHit), sc, "normal deviation mm"),
        d + "deviation-normal.png"));
    files.Add("deviation_normal_png", d + "deviation-normal.png");
  }
  GBUF_RETURN_IF_ERROR(gbuf::WritePlaneExr(r.stock, "stock", d + "stock.exr"));
  files.Add("stock_exr", d + "stock.exr");
  Progress quiet(false);
  GBUF_RETURN_IF_ERROR(WriteJobDrawings(job, r, dir, files, progress ? *progress : quiet));
  files.Add("report_html", d + "report.html");
  files.Add("report", d + "report.json");
  LastReportJson() = JobReportJson(job, r, files, wallS);
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(d + "report.html", JobReportHtml(r, files, LastReportJson())));
  return gbuf::WriteFileAtomic(d + "report.json", LastReportJson());
}

gbuf::Expected<jobs::JobResult> RunJobInto(const jobs::JobSpec& job, const std::string& dir, Outputs& files, bool progress,
                                           int64_t memLimitBytes) {
  // The folder is made once there is something to write in it: a job that fails leaves none.
  Progress pr(progress);
  jobs::RunOptions ro;
  ro.keepMaps = true;
  ro.reporter = &pr;
  ro.memLimitBytes = memLimitBytes;
  Stopwatch sw;
  auto r = [&] {
    CooperativeInterrupt ctrlC;  // Ctrl-C stops between operations and their stages
    return jobs::RunJob(job, ro);
  }();
  if (!r) return r.status();
  GBUF_RETURN_IF_ERROR(EnsureDir(dir));
  GBUF_RETURN_IF_ERROR(WriteJobOutputs(job, *r, dir, sw.Seconds(), files, &pr));
  return r;
}

std::string StopsNote(const cam::CycleTime& t) {
  if (t.stops == 0 && t.optionalStops == 0) return "";
  std::string s = "; ";
  if (t.stops > 0) s += std::to_string(t.stops) + " program stop" + (t.stops == 1 ? "" : "s") + " (M0)";
  if (t.stops > 0 && t.optionalStops > 0) s += " and ";
  if (t.optionalStops > 0) s += std::to_string(t.optionalStops) + " optional stop" + (t.optionalStops == 1 ? "" : "s") + " (M1)";
  return s + " wait for the operator, not timed";
}

void PrintJobSummary(const jobs::JobSpec& job, const jobs::JobResult& r, const Outputs& files) {
  const gbuf::MeshStats& ps = job.part.stats;
  // A CSG tree or a volume has no triangles of its own: say what it is, not "0 triangles".
  const std::string what = job.part.kind == jobs::PartKind::kMesh ? std::to_string(ps.triangles) + " triangles"
                           : job.part.kind == jobs::PartKind::kCsg ? std::string("a CSG tree, rendered from its primitives")
                                                                   : std::string("a volume, rendered from its samples");
  std::printf("part      %s (%s): %s, bbox %s x %s x %s mm\n", job.part.source.c_str(), jobs::PartKindName(job.part.kind),
              what.c_str(), gbuf::FormatFixed(ps.bounds.size().x(), 2).c_str(),
              gbuf::FormatFixed(ps.bounds.size().y(), 2).c_str(), gbuf::FormatFixed(ps.bounds.size().z(), 2).c_str());
  std::printf("job       %s: %zu operations, grid %d x %d at %s mm, verified at %s mm, stock top %s mm\n", job.name.c_str(),
              job.ops.size(), r.grid.nx, r.grid.ny, gbuf::FormatFixed(r.grid.h, 3).c_str(),
              gbuf::FormatFixed(r.verifyGrid.h, 3).c_str(), gbuf::FormatFixed(r.stockTop, 3).c_str());
  for (size_t i = 0; i < r.ops.size(); ++i) {
    const auto& o = r.ops[i];
    const bool compared = o.deviation.pixels > 0;  // else no figure: the check had nothing to compare
    std::printf("op %zu     %-12s %-13s %-22s cl %-9s %7lld moves %8.1f s  gouge %s mm  leftover p95 %s mm  %s\n", i + 1,
                o.name.c_str(), jobs::StrategyName(o.strategy), o.tool.Spec().c_str(), cam::ClKindName(o.clKind),
                static_cast<long long>(o.stats.moves), o.cycle.totalS,
                compared ? gbuf::FormatFixed(o.deviation.maxGougeMm, 4).c_str() : "- (nothing compared)",
                compared ? gbuf::FormatFixed(o.deviation.p95LeftoverMm, 4).c_str() : "-", o.verdict.passed ? "passed" : "FAILED");
    for (const auto& h : o.holes)
      std::printf("  hole    (%s, %s) diameter %s mm, top z %s mm\n", gbuf::FormatFixed(h.x, 3).c_str(), gbuf::FormatFixed(h.y, 3).c_str(),
                  gbuf::FormatFixed(h.diameterMm, 3).c_str(), gbuf::FormatFixed(h.topZ, 3).c_str());
  }
  // The part's through holes (every one, round or not) and how many the job cut through; each one
  // left uncut on a line of its own, with why.
  size_t cut = 0;
  for (const auto& th : r.throughHoles) cut += th.cut;
  std::printf("holes     %zu through holes found in the part (%zu round): %zu cut through, %zu not; job verdict (holes cut through, flats within %s mm) %s\n",
              r.throughHoles.size(), r.holes.size(), cut, r.throughHoles.size() - cut, gbuf::FormatFixed(job.leaveToleranceMm, 3).c_str(),
              job.leaveToleranceMm < 0 ? "not checked" : r.verdict.passed ? "passed" : "FAILED");
  for (const auto& th : r.throughHoles)
    if (!th.cut)
      std::printf("  not cut (%s, %s) diameter %s mm: %s\n", gbuf::FormatFixed(th.region.ix, 3).c_str(), gbuf::FormatFixed(th.region.iy, 3).c_str(),
                  gbuf::FormatFixed(th.region.inscribedDiameterMm, 2).c_str(),
                  !th.toolFits  ? "no tool of this job fits it"
                  : th.narrowOnly ? (gbuf::FormatFixed(th.leftAreaMm2, 2) + " mm² of it narrower than every tool of this job left, " +
                                     gbuf::FormatFixed(th.leftMm, 3) + " mm above the floor").c_str()
                                  : (gbuf::FormatFixed(th.leftMm, 3) + " mm left above the floor: a tool of this job fits it, no operation cut it through").c_str());
  std::printf("total     %lld moves, %s mm cutting, %s s planned (%s s at programmed feed)%s\n", static_cast<long long>(r.stats.moves),
              gbuf::FormatFixed(r.stats.feedLengthMm, 1).c_str(), gbuf::FormatFixed(r.cycle.totalS, 1).c_str(),
              gbuf::FormatFixed(r.stats.naiveTimeS, 1).c_str(), StopsNote(r.cycle).c_str());
  if (r.oracleSamples > 0)
    std::printf("accuracy  %s CL vs exact drop-cutter (%d points): above by max %s / p99 %s mm, below by max %s mm\n",
                cam::ClKindName(r.ops.back().clKind), r.oracleSamples, gbuf::FormatFixed(r.clAboveMaxMm, 4).c_str(),
                gbuf::FormatFixed(r.clAboveP99Mm, 4).c_str(), gbuf::FormatFixed(r.clBelowMaxMm, 5).c_str());
  for (const auto& [role, path] : files.files) std::printf("wrote     %-22s %s\n", role.c_str(), path.c_str());
}

}  // namespace app

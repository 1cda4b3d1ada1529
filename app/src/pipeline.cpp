#include "pipeline.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "cam/drop_cutter.h"
#include "cam/inverse_offset.h"
#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "gbuf/image_ops.h"
#include "gbuf/rasterize.h"
#include "postproc/gcode_writer.h"

namespace app {

using gbuf::ErrorCode;
using gbuf::Status;

Progress Progress::ForTerminal() { return Progress(::isatty(2) != 0); }

void Progress::Stage(const std::string& what) {
  if (enabled_) std::fprintf(stderr, "[gbcam] %s ...", what.c_str());
}

void Progress::Done(double seconds) {
  if (enabled_) std::fprintf(stderr, " %.2f s\n", seconds);
}

namespace {

class Stopwatch {
 public:
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

 private:
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
};

// Runs one stage: progress line, timing entry.
template <class F>
auto Timed(MillOutcome& out, Progress& pr, const std::string& key, const std::string& what, F&& f) {
  pr.Stage(what);
  Stopwatch sw;
  auto r = f();
  const double s = sw.Seconds();
  pr.Done(s);
  out.timings.emplace_back(key, s);
  return r;
}

Status EnsureDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    return {ErrorCode::kFileWrite, "cannot create the output folder: " + ec.message(), {dir}};
  return {};
}

}  // namespace

Status ValidateMillJob(const MillJob& j) {
  auto positive = [](double v, const char* what) -> Status {
    if (!std::isfinite(v) || v <= 0)
      return {ErrorCode::kInvalidArgument, std::string(what) + " must be > 0, got " + std::to_string(v)};
    return {};
  };
  GBUF_RETURN_IF_ERROR(positive(j.pitchMm, "--pitch"));
  GBUF_RETURN_IF_ERROR(positive(j.stepoverMm, "--stepover"));
  GBUF_RETURN_IF_ERROR(positive(j.feedMmPerMin, "--feed"));
  GBUF_RETURN_IF_ERROR(positive(j.plungeMmPerMin, "--plunge-feed"));
  GBUF_RETURN_IF_ERROR(positive(j.spindleRpm, "--rpm"));
  GBUF_RETURN_IF_ERROR(positive(j.clearanceMm, "--clearance"));
  if (j.stepoverMm > j.tool.diameterMm)
    return {ErrorCode::kInvalidArgument,
            "--stepover " + std::to_string(j.stepoverMm) + " mm exceeds the tool diameter " +
                std::to_string(j.tool.diameterMm) + " mm: passes would leave uncut ridges"};
  if (j.pitchMm > j.tool.radius())
    return {ErrorCode::kInvalidArgument, "--pitch " + std::to_string(j.pitchMm) +
                                             " mm is coarser than the tool radius; the tool would "
                                             "miss features between samples"};
  if (!std::isfinite(j.stockToLeaveMm) || j.stockToLeaveMm < 0)
    return {ErrorCode::kInvalidArgument, "--stock-to-leave must be >= 0 mm"};
  if (!std::isfinite(j.stockAboveMm) || j.stockAboveMm < 0)
    return {ErrorCode::kInvalidArgument, "--stock-above must be >= 0 mm"};
  if (!(j.chordTolMm >= 0) || !(j.simplifyTolMm >= 0))
    return {ErrorCode::kInvalidArgument, "tolerances must be >= 0 mm"};
  if (!postproc::FindDialect(j.dialect))
    return {ErrorCode::kInvalidArgument, "unknown dialect '" + j.dialect + "' (grbl, linuxcnc)"};
  return {};
}

Part MakePart(gbuf::Mesh mesh, std::string source) {
  Part p;
  p.source = std::move(source);
  p.format = "built-in";
  p.stats = gbuf::AnalyzeMesh(mesh);
  p.mesh = std::move(mesh);
  return p;
}

gbuf::Expected<Part> LoadPart(const std::string& path, const gbuf::Placement& placement) {
  auto f = gbuf::ReadMesh(path);
  if (!f) return f.status();
  Part p;
  p.source = path;
  p.format = f->format;
  p.mesh = gbuf::Place(f->mesh, placement);
  p.stats = gbuf::AnalyzeMesh(p.mesh);
  p.warnings = f->warnings;
  if (p.stats.boundaryEdges > 0)
    p.warnings.push_back("open mesh: " + std::to_string(p.stats.boundaryEdges) +
                         " boundary edges (holes); the tool sees only the surface that is there");
  if (p.stats.nonManifoldEdges > 0)
    p.warnings.push_back(std::to_string(p.stats.nonManifoldEdges) + " non-manifold edges");
  return p;
}

gbuf::Expected<MillOutcome> RunMill(const MillJob& job, Progress& pr) {
  GBUF_RETURN_IF_ERROR(ValidateMillJob(job));
  GBUF_RETURN_IF_ERROR(EnsureDir(job.outDir));
  MillOutcome out;
  const gbuf::Mesh& mesh = job.part.mesh;
  const gbuf::Bbox3 bb = job.part.stats.bounds;
  const double h = job.pitchMm, R = job.tool.radius();
  // The grid covers the part plus the tool radius, so CL samples at the region's border see
  // everything the tool can touch there. Its pixel centres fall on the region's corner, so the
  // samples of a pass (pitch h from the corner) sit on pixel centres, and so do the passes when
  // the step-over is a multiple of h: there the point-sampled CL is exact against the samples.
  const int halo = static_cast<int>(std::ceil(R / h)) + 2;
  out.grid = gbuf::Grid::FromSampleOrigin(bb.min.x() - halo * h, bb.min.y() - halo * h, h,
                                          static_cast<int>(std::ceil(bb.size().x() / h)) + 2 * halo + 1,
                                          static_cast<int>(std::ceil(bb.size().y() / h)) + 2 * halo + 1);
  GBUF_RETURN_IF_ERROR(out.grid.Validate(int64_t{64} << 20));
  const std::string dir = job.outDir + "/";
  auto file = [&](const std::string& role, const std::string& name) {
    out.outputs.files[role] = dir + name;
    return dir + name;
  };

  gbuf::GBuffer gb = Timed(out, pr, "gbuffer", "rendering G-buffer " + std::to_string(out.grid.nx) +
                                                   " x " + std::to_string(out.grid.ny),
                           [&] { return gbuf::RenderMesh(mesh, out.grid, {}, &out.render); });

  const double floorZ = bb.min.z();
  const double stockTop = bb.max.z() + job.stockAboveMm;
  const cam::Profile cutProfile = job.tool.profile.Offset(job.stockToLeaveMm);
  const cam::DepthBufferSampler sampler(gb.depth, cutProfile, floorZ);

  cam::RasterFinishParams rp;
  rp.xMin = bb.min.x();
  rp.xMax = bb.max.x();
  rp.yMin = bb.min.y();
  rp.yMax = bb.max.y();
  rp.stepoverMm = job.stepoverMm;
  rp.sampling.pitchMm = h;
  rp.sampling.minPitchMm = h / 8;
  rp.sampling.chordTolMm = job.chordTolMm;
  rp.sampling.simplifyTolMm = job.simplifyTolMm;
  rp.safeZ = stockTop + job.clearanceMm;
  rp.feedMmPerMin = job.feedMmPerMin;
  rp.plungeMmPerMin = job.plungeMmPerMin;
  rp.spindleRpm = job.spindleRpm;
  rp.zigzag = job.zigzag;
  rp.toolDescription = job.tool.Spec();
  auto tp = Timed(out, pr, "toolpath", "raster finishing (CL by inverse offset)",
                  [&] { return cam::RasterFinishX(sampler, rp, &out.raster); });
  if (!tp) return tp.status();
  out.toolpath = tp->Stats();

  const postproc::Dialect& dialect = *postproc::FindDialect(job.dialect);
  postproc::PostOptions po;
  po.headerComments = {"gbcam " GBCAM_VERSION " raster finish, " + job.tool.Spec() + ", step-over " +
                           gbuf::FormatFixed(job.stepoverMm, 4) + " mm, stock to leave " +
                           gbuf::FormatFixed(job.stockToLeaveMm, 4) + " mm",
                       "part: " + job.part.source};
  auto prog = Timed(out, pr, "post", "writing " + dialect.name + " G-code",
                    [&] { return postproc::WriteProgram(*tp, dialect, po); });
  if (!prog) return prog.status();
  const std::string text = prog->Text();
  out.programLines = static_cast<int64_t>(prog->lines.size());
  out.programBytes = static_cast<int64_t>(text.size());
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(file("program", dialect.name == "grbl" ? "program.nc" : "program.ngc"), text));

  gbuf::Raster<double> stock = Timed(out, pr, "verify", "verifying (exact sweep on the stock)", [&] {
    gbuf::Raster<double> s = cam::BoxStock(out.grid, bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), stockTop);
    cam::SweepToolpath(s, *tp, job.tool.profile, {}, &out.sweep);
    return s;
  });
  // Numeric tolerance of "no gouge": the chord tolerance the path was sampled to, plus 1 nm of
  // rounding (values of a few hundred mm carry ~1e-13 mm of error per operation).
  out.gougeTolMm = job.chordTolMm + 1e-6;
  gbuf::Raster<double> dev;
  const cam::Region region{bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y()};
  out.deviation = cam::MeasureDeviation(stock, gb.depth, region, out.gougeTolMm, &dev);

  // The accuracy term the verification above cannot see: the depth buffer's point sampling.
  Timed(out, pr, "oracle", "checking CL sampling against exact drop-cutter", [&] {
    const cam::DropCutterOracle oracle(mesh, cutProfile);
    std::mt19937_64 rng(12345);
    std::uniform_real_distribution<double> ux(bb.min.x(), bb.max.x()), uy(bb.min.y(), bb.max.y());
    std::vector<double> err;
    for (int k = 0; k < job.oracleSamples; ++k) {
      const double x = ux(rng), y = uy(rng);
      err.push_back(std::fabs(oracle.At(x, y, floorZ).z - sampler.At(x, y)));
    }
    std::sort(err.begin(), err.end());
    out.oracleSamples = static_cast<int>(err.size());
    if (!err.empty()) {
      out.clErrMaxMm = err.back();
      out.clErrP99Mm = err[static_cast<size_t>(std::ceil(0.99 * static_cast<double>(err.size()))) - 1];
    }
    return 0;
  });

  Status written = Timed(out, pr, "pictures", "writing pictures", [&]() -> Status {
    GBUF_RETURN_IF_ERROR(gbuf::WriteGBufferExr(gb, file("gbuffer", "gbuffer.exr")));
    GBUF_RETURN_IF_ERROR(gbuf::WriteDepthPng16(gb.depth, bb.min.z(), bb.max.z(), gbuf::kNoHit,
                                               file("depth_png", "depth.png")));
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(gb.depth, gbuf::kNoHit),
                                           file("part_png", "part.png")));
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(stock, gbuf::kNoHit),
                                           file("machined_png", "machined.png")));
    const double range = std::max({-out.deviation.maxGougeMm, out.deviation.p95LeftoverMm, 0.005});
    GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ColorizeDeviation(dev, range, &stock, gbuf::kNoHit),
                                           file("deviation_png", "deviation.png")));
    out.deviationRangeMm = range;
    GBUF_RETURN_IF_ERROR(gbuf::WritePlaneExr(stock, "stock", file("stock_exr", "stock.exr")));
    return {};
  });
  GBUF_RETURN_IF_ERROR(written);
  file("report", "report.json");
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(out.outputs.files["report"], MillReportJson(job, out)));
  return out;
}

}  // namespace app

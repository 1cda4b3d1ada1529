#include "commands.h"

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <sstream>

#include "cam/drop_cutter.h"
#include "cam/exact_offset.h"
#include "cam/inverse_offset.h"
#include "demo_part.h"
#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "gbuf/csg.h"
#include "gbuf/csg_mesh.h"
#include "gbuf/mesh_io.h"
#include "gbuf/volume.h"
#include "gbuf/volume_io.h"
#include "gbuf/rasterize.h"
#include "job.h"
#include "pipeline.h"
#include "verify_job.h"
#include "machine_file.h"
#include "machines_cmds.h"
#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"

namespace app {

int Fail(const std::string& message) {
  std::fprintf(stderr, "gbcam: %s\n", message.c_str());
  return 1;
}

namespace {

int Fail(const gbuf::Status& s) { return app::Fail(s.ToString()); }

bool ParseNum(std::string_view s, double& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size() && std::isfinite(v);
}

// Pitch checks shared by the commands: > 0 and not absurdly fine.
std::string CheckPitch(double pitch, const char* name) {
  if (!std::isfinite(pitch) || pitch <= 0)
    return std::string(name) + " must be > 0 mm, got " + gbuf::FormatFixed(pitch, 6);
  if (pitch < 1e-4) return std::string(name) + " below 0.1 µm is not supported";
  return "";
}

gbuf::Status CheckPlacement(const PartArgs& a) {
  if (a.up != "z" && a.up != "y")
    return {gbuf::ErrorCode::kInvalidArgument, "--up must be 'z' or 'y', got '" + a.up + "'"};
  if (!std::isfinite(a.scale) || a.scale <= 0) return {gbuf::ErrorCode::kInvalidArgument, "--scale must be > 0"};
  if (!std::isfinite(a.fitMm) || a.fitMm < 0) return {gbuf::ErrorCode::kInvalidArgument, "--fit must be >= 0 mm"};
  return {};
}

gbuf::Expected<Part> Load(const PartArgs& a) {
  if (auto e = CheckPlacement(a); !e.ok()) return e;
  if (!std::isnan(a.iso) && !std::isfinite(a.iso)) return gbuf::Status{gbuf::ErrorCode::kInvalidArgument, "--iso must be a finite value"};
  auto p = LoadPart(a.path, a.Placement(), !a.keepHoles, a.iso);
  if (!p) return p;
  for (const auto& w : p->warnings) std::fprintf(stderr, "gbcam: warning: %s: %s\n", a.path.c_str(), w.c_str());
  return p;
}

// The grid of samples for gbuffer/cl: --grid, or the part's XY bounding box at the pitch.
gbuf::Grid SampleGrid(const GridArg& g, const gbuf::Bbox3& bb, double pitch) {
  if (g.given) return gbuf::Grid::FromSampleOrigin(g.x0, g.y0, pitch, g.nx, g.ny);
  return gbuf::Grid::Covering(bb.min.x(), bb.min.y(), bb.max.x(), bb.max.y(), pitch);
}

}  // namespace

gbuf::Placement PartArgs::Placement() const {
  gbuf::Placement p;
  p.up = up == "y" ? gbuf::UpAxis::kY : gbuf::UpAxis::kZ;
  p.scale = scale;
  p.fitMm = fitMm;
  return p;
}

std::string ParseGridArg(const std::string& s, GridArg& out) {
  std::vector<std::string> parts;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) parts.push_back(item);
  double v[4];
  if (parts.size() != 4 || !ParseNum(parts[0], v[0]) || !ParseNum(parts[1], v[1]) ||
      !ParseNum(parts[2], v[2]) || !ParseNum(parts[3], v[3]))
    return "--grid expects X0,Y0,NX,NY (mm, mm, count, count), got '" + s + "'";
  if (v[2] < 1 || v[3] < 1 || v[2] != std::floor(v[2]) || v[3] != std::floor(v[3]) || v[2] > 1e6 || v[3] > 1e6)
    return "--grid counts NX, NY must be whole numbers in [1, 1e6], got '" + s + "'";
  out = {true, v[0], v[1], static_cast<int>(v[2]), static_cast<int>(v[3])};
  return "";
}

int RunGbuffer(const GbufferArgs& a) {
  if (auto e = CheckPitch(a.pitchMm, "--pitch"); !e.empty()) return Fail(e);
  auto part = Load(a.part);
  if (!part) return Fail(part.status());
  const gbuf::Grid g = SampleGrid(a.grid, part->stats.bounds, a.pitchMm);
  if (auto s = g.Validate(int64_t{256} << 20); !s.ok()) return Fail(s);
  gbuf::RenderStats st;
  const gbuf::GBuffer buf = RenderPart(*part, g, &st);
  const std::string ext = a.out.size() >= 4 ? a.out.substr(a.out.size() - 4) : "";
  const gbuf::Status w = ext == ".png"
                             ? gbuf::WriteDepthPng16(buf.depth, st.zMin, st.zMax, gbuf::kNoHit, a.out)
                             : gbuf::WriteGBufferExr(buf, a.out);
  if (!w.ok()) return Fail(w);
  std::printf("gbuffer %d x %d at %s mm: %lld of %lld pixels hit, z %s .. %s mm -> %s\n", g.nx, g.ny,
              gbuf::FormatFixed(g.h, 6).c_str(), static_cast<long long>(st.pixelsHit),
              static_cast<long long>(st.pixels), gbuf::FormatFixed(st.zMin, 4).c_str(),
              gbuf::FormatFixed(st.zMax, 4).c_str(), a.out.c_str());
  return 0;
}

int RunCl(const ClArgs& a) {
  if (auto e = CheckPitch(a.pitchMm, "--pitch"); !e.empty()) return Fail(e);
  if (a.depthPitchMm && !(*a.depthPitchMm > 0)) return Fail("--depth-pitch must be > 0 mm");
  const double hd = a.depthPitchMm ? *a.depthPitchMm : a.pitchMm;
  if (auto e = CheckPitch(hd, "--depth-pitch"); !e.empty()) return Fail(e);
  if (a.out.empty() == a.csv.empty()) return Fail("give exactly one of --out FILE.exr or --csv FILE.csv");
  if (a.method != "fast" && a.method != "brute" && a.method != "exact")
    return Fail("--method must be 'fast', 'brute' or 'exact', got '" + a.method + "'");
  std::optional<ToolLibrary> lib;
  if (!a.toolLibrary.empty()) {
    auto l = LoadToolLibrary(a.toolLibrary);
    if (!l) return Fail(l.status());
    lib = std::move(*l);
  }
  auto tool = ResolveTool(a.tool, lib ? &*lib : nullptr);
  if (!tool) return Fail(tool.status());
  if (a.floorZ && !std::isfinite(*a.floorZ)) return Fail("--floor must be a finite height in mm");
  auto part = Load(a.part);
  if (!part) return Fail(part.status());
  const gbuf::Bbox3& bb = part->stats.bounds;
  const double floorZ = a.floorZ ? *a.floorZ : bb.min.z();
  const gbuf::Grid g = SampleGrid(a.grid, bb, a.pitchMm);
  if (auto s = g.Validate(int64_t{64} << 20); !s.ok()) return Fail(s);

  gbuf::Raster<double> cl, lo, hi;  // value and its certified interval [lo, hi]
  // Without triangles (CSG, volume) the CL is the dilation of the part's own G-buffer.
  std::string method = a.method;
  const bool mesh = part->kind == PartKind::kMesh;
  if (!mesh && method != "brute") {
    std::fprintf(stderr, "gbcam: note: a %s part has no triangles for --method %s: CL by inverse offset of its direct G-buffer (--method brute)\n",
                 PartKindName(part->kind), method.c_str());
    method = "brute";
  }
  if (!a.interval.empty() && !HasConservativePlane(*part))
    return Fail("--interval needs a conservative max plane: meshes, volumes and CSG trees without polyhedra have one, this part has none");
  // A depth grid over the CL grid plus a halo of `radius`, aligned so that CL samples fall on
  // depth pixel centres whenever the depth pitch divides the CL pitch.
  auto depthGrid = [&](double radius) {
    const int halo = static_cast<int>(std::ceil(radius / hd)) + 1;
    auto count = [&](int n) { return static_cast<int>(std::ceil((n - 1) * a.pitchMm / hd - 1e-9)) + 2 * halo + 1; };
    return gbuf::Grid::FromSampleOrigin(g.cx(0) - halo * hd, g.cy(0) - halo * hd, hd, count(g.nx), count(g.ny));
  };
  Progress pr = Progress::ForTerminal();
  const auto t0 = std::chrono::steady_clock::now();
  const char* what = method == "exact" ? "exact drop-cutter (per point)"
                     : method == "fast" ? "exact inverse offset (triangle-major)"
                                          : "brute-force inverse offset of the depth buffer";
  pr.Stage(std::string(what) + " on " + std::to_string(g.nx) + " x " + std::to_string(g.ny) + " samples");
  std::string note;
  if (method == "exact" || method == "fast") {
    if (method == "exact") {
      const cam::DropCutterOracle oracle(part->mesh, tool->profile);
      cl = cam::DropCutterGrid(oracle, g, floorZ);
    } else {
      cam::ExactOffsetStats st;
      cl = cam::InverseOffsetExact(part->mesh, tool->profile, g, floorZ, &st);
      note = "; kept " + std::to_string(st.facets) + " facets, " + std::to_string(st.edges) + " of " +
             std::to_string(st.edges + st.edgesSkipped) + " edges, " + std::to_string(st.vertices) +
             " vertices; " + std::to_string(st.facetEvals + st.edgeEvals + st.vertexEvals) + " evaluations; " +
             std::to_string(st.hidden) + " on the hidden side of closed shells and " + std::to_string(st.occluded) +
             " under higher samples skipped";
    }
    if (!a.interval.empty()) {
      // Both evaluate the same closed forms against the mesh: the interval is the rounding bound.
      const double e = cam::ExactOffsetRoundingBound(part->mesh, tool->profile);
      lo = cl.Clone();
      hi = cl.Clone();
      for (double& v : lo.values()) v = std::max(floorZ, v - e);
      for (double& v : hi.values()) v += e;
    }
  } else {
    // Depth buffer over the CL grid plus the tool radius, aligned so that CL samples fall on
    // depth pixel centres whenever the depth pitch divides the CL pitch. The point samples are
    // true surface points (cl_lo = the sampled CL, never above exact); the conservative max plane
    // with the tool widened by the cell's half diagonal never lets the tool below exact (cl_hi).
    const gbuf::Grid dg = depthGrid(tool->radius());
    if (auto s = dg.Validate(int64_t{256} << 20); !s.ok()) return Fail(s);
    gbuf::GBuffer buf = RenderPart(*part, dg);
    if (hd == a.pitchMm) {
      auto r = cam::InverseOffsetBruteForce(buf.depth, tool->profile, g, floorZ);
      if (!r) return Fail(r.status());
      cl = std::move(r).value();
    } else {
      cl = cam::InverseOffsetBruteForceAnyGrid(buf.depth, tool->profile, g, floorZ);
    }
    if (!a.interval.empty()) {
      lo = cl.Clone();
      RenderPartInto(*part, dg, buf, nullptr, true);
      const cam::Profile wide =
          tool->profile.Dilate(hd * std::sqrt(0.5) + 2 * gbuf::kConservativeSlackMm);
      hi = cam::InverseOffsetBruteForceAnyGrid(buf.depthHi, wide, g, floorZ);
    }
  }
  // Shank and holder rings, where wider than what is below them: flat discs lifted by their
  // heights (exact inverse offset whatever the method), so the tip never lets them touch.
  int64_t ringLimited = 0;
  {
    std::vector<std::pair<double, double>> rings;  // radius, lift
    double below = tool->radius();
    if (tool->HasShank() && tool->shankRadius() > below) {
      rings.emplace_back(tool->shankRadius(), tool->fluteLengthMm);
      below = tool->shankRadius();
    }
    if (tool->HasHolder() && 0.5 * tool->holderDiameterMm > below)
      rings.emplace_back(0.5 * tool->holderDiameterMm, tool->reachMm);
    for (const auto& [radius, lift] : rings) {
      gbuf::Raster<double> ring;
      if (mesh) {
        ring = cam::InverseOffsetExact(part->mesh, cam::Profile::Flat(radius), g, floorZ + lift);
      } else {
        // The flat ring over the part's G-buffer, with a halo of its radius.
        const gbuf::Grid rg = depthGrid(radius);
        if (auto s = rg.Validate(int64_t{256} << 20); !s.ok()) return Fail(s);
        ring = cam::InverseOffsetBruteForceAnyGrid(RenderPart(*part, rg).depth, cam::Profile::Flat(radius), g, floorZ + lift);
      }
      for (size_t k = 0; k < cl.values().size(); ++k) {
        const double z = ring.values()[k] - lift;
        if (z > cl.values()[k]) {
          ++ringLimited;
          cl.values()[k] = z;
        }
        if (!lo.empty()) lo.values()[k] = std::max(lo.values()[k], z);
        if (!hi.empty()) hi.values()[k] = std::max(hi.values()[k], z);
      }
    }
    if (!rings.empty())
      note += "; shank/holder raise " + std::to_string(ringLimited) + " samples";
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  pr.Done(seconds);

  gbuf::Status w;
  if (!a.csv.empty()) {
    std::string text = "x,y,z\n";
    text.reserve(static_cast<size_t>(g.size()) * 40);
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        text += gbuf::FormatFixed(g.cx(i), 9, false);
        text += ',';
        text += gbuf::FormatFixed(g.cy(j), 9, false);
        text += ',';
        text += gbuf::FormatFixed(cl.at(i, j), 9, false);
        text += '\n';
      }
    w = gbuf::WriteFileAtomic(a.csv, text);
  } else {
    w = gbuf::WritePlaneExr(cl, "cl", a.out);
  }
  if (!w.ok()) return Fail(w);
  std::string intervalNote;
  if (!a.interval.empty()) {
    // The certified interval as two planes, and its width's statistics.
    std::vector<double> ws(lo.values().size());
    for (size_t k = 0; k < ws.size(); ++k) ws[k] = hi.values()[k] - lo.values()[k];
    std::sort(ws.begin(), ws.end());
    if (auto s = gbuf::WritePlanesExr({{"cl_lo", &lo}, {"cl_hi", &hi}}, a.interval); !s.ok()) return Fail(s);
    intervalNote = "; interval width p50 " + gbuf::FormatFixed(ws[ws.size() / 2], 6) + " p99 " +
                   gbuf::FormatFixed(ws[std::min(ws.size() - 1, ws.size() * 99 / 100)], 6) + " max " +
                   gbuf::FormatFixed(ws.back(), 6) + " mm -> " + a.interval;
  }
  double zlo = cl.values().front(), zhi = zlo;
  for (double v : cl.values()) {
    zlo = std::min(zlo, v);
    zhi = std::max(zhi, v);
  }
  const std::string depthNote = a.method == "brute" ? ", depth pitch " + gbuf::FormatFixed(hd, 6) + " mm" : "";
  std::printf("cl %s %d x %d samples at %s mm (%s%s): tip z %s .. %s mm in %s s (%s samples/s%s%s) -> %s\n",
              tool->Spec().c_str(), g.nx, g.ny, gbuf::FormatFixed(a.pitchMm, 6).c_str(),
              a.method.c_str(), depthNote.c_str(), gbuf::FormatFixed(zlo, 4).c_str(),
              gbuf::FormatFixed(zhi, 4).c_str(), gbuf::FormatFixed(seconds, 3).c_str(),
              gbuf::FormatFixed(static_cast<double>(g.size()) / std::max(seconds, 1e-9), 0).c_str(),
              note.c_str(), intervalNote.c_str(), (a.csv.empty() ? a.out : a.csv).c_str());
  return 0;
}

namespace {

// The dialect to write and the machine to check against: --machine gives both, --dialect wins.
gbuf::Status ResolveTarget(const std::string& dialectArg, const std::string& machineArg, std::string& dialect,
                           std::optional<postproc::Machine>& machine) {
  machine.reset();
  if (!machineArg.empty()) {
    auto m = LoadMachine(machineArg);
    if (!m) return m.status();
    machine = *m;
  }
  dialect = !dialectArg.empty() ? dialectArg : machine ? machine->dialect : "linuxcnc";
  if (!postproc::FindDialect(dialect))
    return {gbuf::ErrorCode::kInvalidArgument, "unknown --dialect '" + dialect + "' (" + postproc::DialectList() + ")"};
  return {};
}

void PrintSummary(const MillJob& job, const MillOutcome& o) {
  std::printf("part      %s: %lld triangles, %lld boundary edges, bbox %s x %s x %s mm\n",
              job.part.source.c_str(), static_cast<long long>(job.part.stats.triangles),
              static_cast<long long>(job.part.stats.boundaryEdges),
              gbuf::FormatFixed(job.part.stats.bounds.size().x(), 2).c_str(),
              gbuf::FormatFixed(job.part.stats.bounds.size().y(), 2).c_str(),
              gbuf::FormatFixed(job.part.stats.bounds.size().z(), 2).c_str());
  std::printf("tool      %s, step-over %s mm (%d passes), pitch %s mm\n", job.tool.Spec().c_str(),
              gbuf::FormatFixed(o.raster.stepoverUsedMm, 4).c_str(), o.raster.passes,
              gbuf::FormatFixed(job.pitchMm, 4).c_str());
  std::printf("toolpath  %lld moves, %s mm cutting, %s mm rapid, %s s planned (%s s at programmed feed)\n",
              static_cast<long long>(o.stats.moves), gbuf::FormatFixed(o.stats.feedLengthMm, 1).c_str(),
              gbuf::FormatFixed(o.stats.rapidLengthMm, 1).c_str(), gbuf::FormatFixed(o.cycle.totalS, 1).c_str(),
              gbuf::FormatFixed(o.stats.naiveTimeS, 1).c_str());
  std::printf("verify    max gouge %s mm (tolerance %s), leftover max %s / p95 %s mm, %lld rapids into stock\n",
              gbuf::FormatFixed(o.deviation.maxGougeMm, 5).c_str(), gbuf::FormatFixed(o.gougeTolMm, 5).c_str(),
              gbuf::FormatFixed(o.deviation.maxLeftoverMm, 4).c_str(),
              gbuf::FormatFixed(o.deviation.p95LeftoverMm, 4).c_str(),
              static_cast<long long>(o.sweep.rapidsIntoStock.size()));
  std::printf("accuracy  %s CL vs exact drop-cutter (%d points): above by max %s / p99 %s mm, below by max %s mm\n",
              o.clModeName.c_str(), o.oracleSamples,
              gbuf::FormatFixed(o.clAboveMaxMm, 4).c_str(), gbuf::FormatFixed(o.clAboveP99Mm, 4).c_str(),
              gbuf::FormatFixed(o.clBelowMaxMm, 5).c_str());
  for (const auto& [role, path] : o.outputs.files) std::printf("wrote     %-13s %s\n", role.c_str(), path.c_str());
}

// Exit status 3: the program was written, but its own verification found a gouge beyond the
// tolerance or a rapid through material — it should not be run as it is.
int Mill(MillJob job) {
  Progress pr = Progress::ForTerminal();
  auto r = app::RunMill(job, pr);
  if (!r) return Fail(r.status());
  for (const auto& w : r->warnings) std::fprintf(stderr, "gbcam: warning: %s\n", w.c_str());
  PrintSummary(job, *r);
  if (r->VerificationFailed()) {
    std::fprintf(stderr, "gbcam: verification failed: max gouge %s mm at (%s, %s) beyond the %s mm tolerance on %lld pixels, %zu rapids through material; the program was written but should not be run\n",
                 gbuf::FormatFixed(r->deviation.maxGougeMm, 4).c_str(), gbuf::FormatFixed(r->deviation.gougeX, 3).c_str(),
                 gbuf::FormatFixed(r->deviation.gougeY, 3).c_str(), gbuf::FormatFixed(r->gougeTolMm, 4).c_str(),
                 static_cast<long long>(r->deviation.gougePixels), r->sweep.rapidsIntoStock.size());
    return 3;
  }
  return 0;
}

}  // namespace

// gbcam mill JOB.toml: the job's operations in order, each verified on the stock the earlier ones
// left. Exit 3 when an operation's verification fails (programs written, not to be run).
int MillJobFile(const MillArgs& a) {
  auto job = LoadJob(a.part.path, a.dialect);
  if (!job) return Fail(job.status());
  Progress pr = Progress::ForTerminal();
  auto r = RunJob(*job, a.out, pr);
  if (!r) return Fail(r.status());
  for (const auto& w : job->part.warnings) std::fprintf(stderr, "gbcam: warning: %s\n", w.c_str());
  for (const auto& w : r->warnings) std::fprintf(stderr, "gbcam: warning: %s\n", w.c_str());
  std::printf("job       %s: %s, %zu operations, grid %d x %d at %s mm, verified at %s mm\n", job->name.c_str(),
              job->part.source.c_str(), job->ops.size(), r->grid.nx, r->grid.ny, gbuf::FormatFixed(r->grid.h, 3).c_str(),
              gbuf::FormatFixed(r->verifyGrid.h, 3).c_str());
  bool failed = false;
  for (size_t i = 0; i < r->ops.size(); ++i) {
    const auto& op = job->ops[i];
    const auto& o = r->ops[i];
    const bool bad = o.Failed(r->gougeTolMm);
    failed = failed || bad;
    std::printf("op %zu     %-14s %-13s %-22s %7lld moves %8.1f s  gouge %s mm  leftover p95 %s mm  %s%s\n", i + 1, op.name.c_str(),
                StrategyName(op.strategy), op.tool.Spec().c_str(), static_cast<long long>(o.stats.moves), o.cycle.totalS,
                gbuf::FormatFixed(o.deviation.maxGougeMm, 4).c_str(), gbuf::FormatFixed(o.deviation.p95LeftoverMm, 4).c_str(),
                bad ? "FAILED" : "ok", o.collisions.empty() ? "" : (" (" + std::to_string(o.collisions.size()) + " collisions)").c_str());
  }
  std::printf("total     %lld moves, %s s planned\n", static_cast<long long>(r->stats.moves), gbuf::FormatFixed(r->cycle.totalS, 1).c_str());
  for (const auto& [role, path] : r->outputs.files) std::printf("wrote     %-22s %s\n", role.c_str(), path.c_str());
  if (failed) {
    std::fprintf(stderr, "gbcam: verification failed for an operation (see report.json); the programs were written but should not be run\n");
    return 3;
  }
  return 0;
}

int RunMill(const MillArgs& a) {
  if (a.out.empty()) return Fail("--out DIR is required");
  if (IsJobFile(a.part.path)) return MillJobFile(a);
  std::optional<ToolLibrary> lib;
  if (!a.toolLibrary.empty()) {
    auto l = LoadToolLibrary(a.toolLibrary);
    if (!l) return Fail(l.status());
    lib = std::move(*l);
  }
  auto tool = ResolveTool(a.tool, lib ? &*lib : nullptr);
  if (!tool) return Fail(tool.status());
  MillJob job;
  job.tool = *tool;
  job.pitchMm = a.pitchMm;
  job.stepoverMm = a.stepoverMm;
  job.stockToLeaveMm = a.stockToLeaveMm;
  job.feedMmPerMin = a.feed;
  job.plungeMmPerMin = a.plunge;
  job.spindleRpm = a.rpm;
  job.clearanceMm = a.clearance;
  job.stockAboveMm = a.stockAbove;
  job.chordTolMm = a.chordTol;
  job.simplifyTolMm = a.simplifyTol;
  job.zigzag = !a.oneWay;
  if (auto s = ResolveTarget(a.dialect, a.machine, job.dialect, job.machine); !s.ok()) return Fail(s);
  job.outDir = a.out;
  job.verifyPitchMm = a.verifyPitch;
  if (a.clMode != "certified" && a.clMode != "sampled" && a.clMode != "exact")
    return Fail("--cl must be 'certified', 'sampled' or 'exact', got '" + a.clMode + "'");
  job.clMode = a.clMode == "sampled" ? ClMode::kSampled : a.clMode == "exact" ? ClMode::kExact : ClMode::kCertified;
  if (!(a.exactFn >= 8 && a.exactFn <= 1024)) return Fail("--exact-fn must be in [8, 1024], got " + gbuf::FormatFixed(a.exactFn, 3));
  job.exactFn = a.exactFn;
  // Parameters first: a bad --stepover should not wait for a large mesh to load.
  if (auto s = ValidateMillJob(job); !s.ok()) return Fail(s);
  auto part = Load(a.part);
  if (!part) return Fail(part.status());
  job.part = std::move(part).value();
  return Mill(std::move(job));
}

int RunDemo(const DemoArgs& a) {
  std::string dialect;
  std::optional<postproc::Machine> machine;
  if (auto s = ResolveTarget(a.dialect, a.machine, dialect, machine); !s.ok()) return Fail(s);
  if (auto e = CheckPitch(a.pitchMm, "--pitch"); !e.empty()) return Fail(e);
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return Fail(a.out + ": cannot create the output folder: " + ec.message());
  MillJob job;
  job.part = MakePart(DemoPart(0.5), "built-in demo relief (90 x 60 mm plate)");
  const std::string stl = a.out + "/part.stl";
  if (auto s = gbuf::WriteStlBinary(job.part.mesh, stl); !s.ok()) return Fail(s);
  job.tool = cam::MakeBall(6);
  job.pitchMm = a.pitchMm;
  job.stepoverMm = 0.6;
  job.dialect = dialect;
  job.machine = machine;
  job.outDir = a.out;
  std::printf("gbcam demo: ball-end raster finish of a sculpted relief -> %s\n", a.out.c_str());
  int rc = Mill(std::move(job));
  if (rc == 0) std::printf("wrote     %-13s %s\n", "part_stl", stl.c_str());
  if (rc == 0) rc = StreamDemoProgram(a.out, a.out + "/program.ngc", dialect);
  return rc;
}

int RunPost(const PostArgs& a) {
  const postproc::Dialect* from = postproc::FindDialect(a.from);
  if (!from) return Fail("unknown --from dialect '" + a.from + "' (" + postproc::DialectList() + ")");
  std::string dialect;
  std::optional<postproc::Machine> machine;
  if (auto s = ResolveTarget(a.dialect, a.machine, dialect, machine); !s.ok()) return Fail(s);
  if (a.out.empty()) return Fail("--out FILE is required");
  auto text = gbuf::ReadFileBytes(a.program);
  if (!text) return Fail(text.status());
  postproc::ReaderOptions ro;
  ro.dialect = from;
  auto read = postproc::ReadGcode(*text, a.program, ro);
  if (!read) return Fail(read.status());
  for (const auto& w : read->warnings) std::fprintf(stderr, "gbcam: warning: %s: %s\n", a.program.c_str(), w.c_str());
  postproc::PostOptions po;
  po.inch = a.inch;
  po.machine = machine ? &*machine : nullptr;
  po.headerComments = {"gbcam " GBCAM_VERSION " post: " + a.program + " (" + from->name + ") for " + dialect};
  auto prog = postproc::WriteProgram(read->toolpath, *postproc::FindDialect(dialect), po);
  if (!prog) {
    // Name the program line the refused move came from.
    gbuf::Status s = prog.status();
    if (const int64_t k = s.move(); k >= 0 && static_cast<size_t>(k) < read->toolpath.size() &&
                                    read->toolpath.line(static_cast<size_t>(k)) > 0)
      s.SetLoc(gbuf::SourceLoc{a.program, read->toolpath.line(static_cast<size_t>(k)), 0});
    return Fail(s);
  }
  if (auto s = gbuf::WriteFileAtomic(a.out, prog->Text()); !s.ok()) return Fail(s);
  std::printf("post      read %d lines (%zu moves) of %s as %s; wrote %zu lines as %s%s -> %s\n", read->lines,
              read->toolpath.size(), a.program.c_str(), from->name.c_str(), prog->lines.size(), dialect.c_str(),
              machine ? (" for " + machine->name).c_str() : "", a.out.c_str());
  return 0;
}

int RunVerify(const VerifyArgs& a) {
  if (a.out.empty()) return Fail("--out DIR is required");
  VerifyJob job;
  job.programPath = a.program;
  if (!postproc::FindDialect(a.from)) return Fail("unknown --from dialect '" + a.from + "' (" + postproc::DialectList() + ")");
  job.from = a.from;
  auto stock = ParseStockSpec(a.stock);
  if (!stock) return Fail(stock.status());
  job.stock = *stock;
  job.stockFloorZ = a.stockFloor;
  std::optional<ToolLibrary> lib;
  if (!a.toolLibrary.empty()) {
    auto l = LoadToolLibrary(a.toolLibrary);
    if (!l) return Fail(l.status());
    lib = std::move(*l);
    job.tools.tools = lib->byNumber;  // every T number it holds; --tool N=... overrides
  }
  if (a.tools.empty() && !lib)
    return Fail("--tool SPEC or --tool-library FILE is required (repeat --tool N=SPEC for each tool number the program uses)");
  for (const std::string& t : a.tools)
    if (auto s = AddToolArg(t, job.tools, lib ? &*lib : nullptr); !s.ok()) return Fail(s);
  if (a.pitchMm != 0 || job.stock.kind != StockSpec::Kind::kSaved)
    if (auto e = CheckPitch(a.pitchMm, "--pitch"); !e.empty()) return Fail(e);
  job.pitchMm = a.pitchMm;
  if (!(a.gougeTol >= 0) || !std::isfinite(a.gougeTol)) return Fail("--gouge-tol must be >= 0 mm");
  job.gougeTolMm = a.gougeTol;
  std::optional<postproc::Machine> machine;
  if (auto s = ResolveTarget(a.dialect, a.machine, job.dialect, machine); !s.ok()) return Fail(s);
  job.machine = machine ? *machine : *postproc::FindMachine("generic");
  if (!a.start.empty()) {
    double v[3];
    std::string_view rest(a.start);
    for (int k = 0; k < 3; ++k) {
      const size_t c = rest.find(',');
      if ((k < 2) == (c == std::string_view::npos) || !ParseNum(rest.substr(0, c), v[k]))
        return Fail("--start '" + a.start + "': expected X,Y,Z in mm");
      if (c != std::string_view::npos) rest.remove_prefix(c + 1);
    }
    job.start = toolpath::Point3{v[0], v[1], v[2]};
  }
  if (!a.feedControl.empty()) {
    cam::FeedControlOptions fc;
    const size_t eq = a.feedControl.find('=');
    const std::string kind = a.feedControl.substr(0, eq);
    if (eq == std::string::npos || (kind != "mrr" && kind != "chip") ||
        !ParseNum(std::string_view(a.feedControl).substr(eq + 1), fc.value) || !(fc.value > 0))
      return Fail("--feed-control '" + a.feedControl + "': expected mrr=MM3_PER_MIN or chip=MM (> 0)");
    fc.target = kind == "mrr" ? cam::FeedTarget::kRemovalRate : cam::FeedTarget::kChipLoad;
    const double machineMax = std::isfinite(job.machine.maxFeedMmPerMin) ? job.machine.maxFeedMmPerMin : 5000;
    fc.maxFeedMmPerMin = a.maxFeed.value_or(machineMax);
    fc.minFeedMmPerMin = a.minFeed.value_or(std::min(10.0, fc.maxFeedMmPerMin));
    fc.airFeedMmPerMin = a.airFeed.value_or(0);
    fc.pieceMm = a.pieceMm;
    if (!(fc.minFeedMmPerMin > 0) || !(fc.maxFeedMmPerMin >= fc.minFeedMmPerMin))
      return Fail("--min-feed and --max-feed need 0 < min <= max");
    if (fc.maxFeedMmPerMin > job.machine.maxFeedMmPerMin || fc.airFeedMmPerMin > job.machine.maxFeedMmPerMin)
      return Fail("--max-feed/--air-feed exceed machine '" + job.machine.name + "' (" +
                  gbuf::FormatFixed(job.machine.maxFeedMmPerMin, 1) + " mm/min)");
    if (!(fc.pieceMm >= 0.05)) return Fail("--piece must be >= 0.05 mm");
    job.feedControl = fc;
  }
  if (!a.part.path.empty()) {
    auto part = Load(a.part);
    if (!part) return Fail(part.status());
    job.part = std::move(part).value();
  }
  job.outDir = a.out;
  Progress pr = Progress::ForTerminal();
  auto r = app::RunVerify(job, pr);
  if (!r) return Fail(r.status());
  const VerifyRun& v = r->program;
  for (const auto& w : v.warnings) std::fprintf(stderr, "gbcam: warning: %s: %s\n", a.program.c_str(), w.c_str());
  std::printf("program   %s: %d lines, %zu moves (read as %s)\n", a.program.c_str(), v.lines, v.toolpath.size(), a.from.c_str());
  std::printf("stock     %s on %d x %d px at %s mm; %s mm^3 removed\n", a.stock.c_str(), r->grid.nx, r->grid.ny,
              gbuf::FormatFixed(r->grid.h, 4).c_str(), gbuf::FormatFixed(v.sim.removedMm3, 1).c_str());
  if (v.hasPart)
    std::printf("deviation max gouge %s mm at (%s, %s) (%lld px beyond %s mm, %zu regions), leftover max %s / p95 %s mm\n",
                gbuf::FormatFixed(v.deviation.maxGougeMm, 4).c_str(), gbuf::FormatFixed(v.deviation.gougeX, 3).c_str(),
                gbuf::FormatFixed(v.deviation.gougeY, 3).c_str(), static_cast<long long>(v.deviation.gougePixels),
                gbuf::FormatFixed(job.gougeTolMm, 4).c_str(), v.gouges.size(),
                gbuf::FormatFixed(v.deviation.maxLeftoverMm, 4).c_str(), gbuf::FormatFixed(v.deviation.p95LeftoverMm, 4).c_str());
  if (!r->machineCheck.empty())
    std::printf("warning   machine '%s': %s\n", job.machine.name.c_str(), r->machineCheck.c_str());
  if (r->stockBelowPartPixels > 0)
    std::printf("warning   the stock lacks material the part needs on %lld px before any cut\n",
                static_cast<long long>(r->stockBelowPartPixels));
  std::printf("time      %s s planned (%s, %d-block look-ahead), %s s at length/feed\n",
              gbuf::FormatFixed(v.time.totalS, 1).c_str(), job.machine.name.c_str(), job.machine.lookaheadBlocks,
              gbuf::FormatFixed(v.time.naiveS, 1).c_str());
  for (size_t k = 0; k < v.sim.collisions.size() && k < 10; ++k) {
    const cam::Collision& c = v.sim.collisions[k];
    std::printf("collision %s: line %d (move %lld) at (%s, %s), %s mm %s\n", cam::CollisionKindName(c.kind),
                c.line, static_cast<long long>(c.move), gbuf::FormatFixed(c.x, 3).c_str(), gbuf::FormatFixed(c.y, 3).c_str(),
                gbuf::FormatFixed(c.depthMm, 4).c_str(),
                c.kind == cam::Collision::Kind::kFloor ? "below the stock's floor (into the fixture)" : "into material");
  }
  if (v.sim.collisions.size() > 10)
    std::printf("collision ... %zu more in report.json\n", v.sim.collisions.size() - 10);
  if (r->rescheduled) {
    const VerifyRun& w = *r->rescheduled;
    std::printf("feed      rescheduled -> %s: load within 15%% of target on %s%% of cutting time (as programmed %s%%); "
                "%s s planned\n",
                r->outputs.files.at("rescheduled").c_str(), gbuf::FormatFixed(100 * w.adherenceFine->Fraction(), 1).c_str(),
                gbuf::FormatFixed(100 * v.adherenceFine->Fraction(), 1).c_str(), gbuf::FormatFixed(w.time.totalS, 1).c_str());
  }
  for (const auto& [role, path] : r->outputs.files) std::printf("wrote     %-13s %s\n", role.c_str(), path.c_str());
  if (v.Failed()) {
    std::fprintf(stderr, "gbcam: verification failed: %zu collisions, %lld px gouged beyond %s mm\n", v.sim.collisions.size(),
                 static_cast<long long>(v.deviation.gougePixels), gbuf::FormatFixed(job.gougeTolMm, 4).c_str());
    return 3;
  }
  return 0;
}

int RunInfo(const PartArgs& a) {
  if (auto e = CheckPlacement(a); !e.ok()) return Fail(e);
  {
    std::string ext = std::filesystem::path(a.path).extension().string();
    for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (ext == ".csg" || ext == ".toml" || ext == ".nrrd" || ext == ".nhdr") {
      auto p = Load(a);
      if (!p) return Fail(p.status());
      const gbuf::Bbox3& b = p->stats.bounds;
      std::printf("file               %s (%s, %s part)\n", a.path.c_str(), p->format.c_str(), PartKindName(p->kind));
      if (p->csg) {
        std::function<int64_t(const gbuf::CsgNode&)> leaves = [&](const gbuf::CsgNode& n) -> int64_t {
          if (n.children.empty())
            return n.kind == gbuf::CsgNode::Kind::kUnion || n.kind == gbuf::CsgNode::Kind::kDifference ||
                           n.kind == gbuf::CsgNode::Kind::kIntersection
                       ? 0
                       : 1;
          int64_t k = 0;
          for (const auto& c : n.children) k += leaves(c);
          return k;
        };
        std::printf("primitives         %lld\n", static_cast<long long>(leaves(p->csg->root)));
        std::printf("tessellation bound %s mm (the most a mesh with the file's $fn/$fa/$fs may stray)\n",
                    gbuf::FormatFixed(gbuf::CsgTessellationBound(*p->csg), 6).c_str());
      }
      if (p->volume)
        std::printf("samples            %d x %d x %d, spacing %s x %s x %s mm, iso %s\n", p->volume->nx, p->volume->ny,
                    p->volume->nz, gbuf::FormatFixed(p->volume->spacing.x(), 4).c_str(),
                    gbuf::FormatFixed(p->volume->spacing.y(), 4).c_str(), gbuf::FormatFixed(p->volume->spacing.z(), 4).c_str(),
                    gbuf::FormatFixed(p->volume->iso, 6).c_str());
      std::printf("bbox               [%s, %s] x [%s, %s] x [%s, %s] mm\n", gbuf::FormatFixed(b.min.x(), 4).c_str(),
                  gbuf::FormatFixed(b.max.x(), 4).c_str(), gbuf::FormatFixed(b.min.y(), 4).c_str(),
                  gbuf::FormatFixed(b.max.y(), 4).c_str(), gbuf::FormatFixed(b.min.z(), 4).c_str(),
                  gbuf::FormatFixed(b.max.z(), 4).c_str());
      return 0;
    }
  }
  auto f = gbuf::ReadMesh(a.path);
  if (!f) return Fail(f.status());
  const gbuf::Mesh m = gbuf::Place(f->mesh, a.Placement());
  const gbuf::MeshStats s = gbuf::AnalyzeMesh(m);
  std::printf("file               %s (%s)\n", a.path.c_str(), f->format.c_str());
  std::printf("triangles          %lld\n", static_cast<long long>(s.triangles));
  std::printf("vertices           %lld (exactly equal coordinates welded)\n", static_cast<long long>(s.vertices));
  std::printf("boundary edges     %lld%s\n", static_cast<long long>(s.boundaryEdges),
              s.boundaryEdges ? " (open mesh)" : "");
  std::printf("non-manifold edges %lld\n", static_cast<long long>(s.nonManifoldEdges));
  std::printf("inconsistent edges %lld (neighbours wound the same way)\n", static_cast<long long>(s.inconsistentEdges));
  std::printf("degenerate         %lld\n", static_cast<long long>(s.degenerateTriangles));
  std::printf("bbox               [%s, %s] x [%s, %s] x [%s, %s] mm\n", gbuf::FormatFixed(s.bounds.min.x(), 4).c_str(),
              gbuf::FormatFixed(s.bounds.max.x(), 4).c_str(), gbuf::FormatFixed(s.bounds.min.y(), 4).c_str(),
              gbuf::FormatFixed(s.bounds.max.y(), 4).c_str(), gbuf::FormatFixed(s.bounds.min.z(), 4).c_str(),
              gbuf::FormatFixed(s.bounds.max.z(), 4).c_str());
  for (const auto& w : f->warnings) std::printf("warning            %s\n", w.c_str());
  return 0;
}

int RunPhantom(const PhantomArgs& a) {
  if (a.samples < 8 || a.samples > 1024) return Fail("--samples must be in [8, 1024], got " + std::to_string(a.samples));
  if (!(a.sizeMm > 0) || !std::isfinite(a.sizeMm)) return Fail("--size must be > 0 mm");
  const gbuf::Volume v = gbuf::MakeSkullPhantom(a.samples, a.sizeMm);
  if (auto s = gbuf::WriteNrrd(v, a.out, !a.raw); !s.ok()) return Fail(s);
  std::printf("phantom %d x %d x %d samples, spacing %s mm, iso 0 -> %s (mill it with --iso 0)\n", v.nx, v.ny, v.nz,
              gbuf::FormatFixed(v.spacing.x(), 4).c_str(), a.out.c_str());
  return 0;
}

int RunTessellate(const TessellateArgs& a) {
  if (a.fn < 0 || !std::isfinite(a.fn)) return Fail("--fn must be >= 0");
  auto part = Load(a.part);
  if (!part) return Fail(part.status());
  gbuf::Mesh mesh;
  std::string how;
  if (part->csg) {
    gbuf::CsgMeshOptions o;
    o.fn = a.fn;
    gbuf::CsgMeshStats st;
    auto m = gbuf::CsgToMesh(*part->csg, o, &st);
    if (!m) return Fail(m.status());
    mesh = std::move(m).value();
    how = std::to_string(st.booleans) + " booleans (CGAL corefinement) in " + gbuf::FormatFixed(st.seconds, 2) + " s";
  } else if (part->kind == PartKind::kMesh) {
    mesh = part->mesh;
    how = "the mesh as loaded";
  } else {
    return Fail("tessellate takes a CSG or mesh part; a volume has no boundary mesh here");
  }
  if (auto s = gbuf::WriteStlBinary(mesh, a.out); !s.ok()) return Fail(s);
  const gbuf::MeshStats ms = gbuf::AnalyzeMesh(mesh);
  std::printf("tessellated %s: %lld triangles, %s, %s -> %s\n", a.part.path.c_str(), static_cast<long long>(ms.triangles),
              ms.closed() ? "closed" : "NOT closed", how.c_str(), a.out.c_str());
  return 0;
}

int RunErrors() {
  std::printf("code  name               meaning\n");
#define GBUF_X(name, num, text) \
  std::printf("E%-4d %-18s %s\n", num, gbuf::ErrorCodeName(gbuf::ErrorCode::name).c_str(), text);
  GBUF_ERROR_CODES(GBUF_X)
#undef GBUF_X
  return 0;
}

}  // namespace app

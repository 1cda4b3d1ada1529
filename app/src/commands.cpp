#include "commands.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <sstream>

#include "gbuf/base/number_format.h"
#include "gbuf/csg.h"
#include "gbuf/csg_mesh.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "gbuf/image_ops.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"
#include "gbuf/volume.h"
#include "gbuf/volume_io.h"
#include "jobs/cl_map.h"
#include "jobs/cl_tiles.h"
#include "jobs/demo_part.h"
#include "jobs/job.h"
#include "jobs/machine_file.h"
#include "jobs/part.h"
#include "jobs/runner.h"
#include "jobs/tool_library.h"
#include "job_outputs.h"
#include "machines_cmds.h"
#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"
#include "progress.h"
#include "jobs/verify.h"

namespace app {

using jobs::LoadMachine;
using jobs::LoadToolLibrary;
using jobs::Part;
using jobs::PartKind;
using jobs::PartKindName;
using jobs::RenderPart;
using jobs::ResolveTool;
using jobs::ToolLibrary;

LastFailure& LastFailureRecord() {
  static LastFailure f;
  return f;
}

int Fail(const std::string& message) {
  std::fprintf(stderr, "gbcam: %s\n", message.c_str());
  if (LastFailureRecord().message.empty()) LastFailureRecord().message = message;
  return 1;
}

int FailWith(const gbuf::Status& s) {
  LastFailureRecord() = {s.ToString(), gbuf::ErrorCodeName(s.code()), static_cast<int>(s.code())};
  std::fprintf(stderr, "gbcam: %s\n", s.ToString().c_str());
  // Stopped by Ctrl-C at a boundary (progress.h): say what finished, end as the signal would.
  if (s.code() == gbuf::ErrorCode::kCancelled && CancelFlag().load()) gbuf::EndAfterCooperativeInterrupt();
  return 1;
}

namespace {

int Fail(const gbuf::Status& s) { return FailWith(s); }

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
  auto p = jobs::LoadPart(a.path, a.Placement(), !a.keepHoles, a.iso);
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

// The same placement a job file's [job] up/scale/fit gives (jobs::PartRef): --fit also moves the
// part to the origin, in every command.
gbuf::Placement PartArgs::Placement() const {
  jobs::PartRef r;
  r.up = up;
  r.scale = scale;
  r.fitMm = fitMm;
  return r.Placement();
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
  if (auto s = g.Validate(); !s.ok()) return Fail(s);
  // The one memory budget: depth, normal, object and face per pixel, and the picture written.
  if (auto s = jobs::CheckMemory("the G-buffer (" + std::to_string(g.nx) + " x " + std::to_string(g.ny) + " pixels)",
                                 (int64_t{64} << 20) + g.size() * 48, jobs::DefaultMemLimitBytes());
      !s.ok())
    return Fail(s);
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
  if (!(a.exactFn >= 8 && a.exactFn <= 1024)) return Fail("--exact-fn must be in [8, 1024], got " + gbuf::FormatFixed(a.exactFn, 3));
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
  jobs::ClMapRequest rq;
  rq.part = &*part;
  rq.tool = *tool;
  if (a.cl.empty()) {
    rq.kind = part->kind == PartKind::kVolume ? cam::ClKind::kCertified : cam::ClKind::kExact;
  } else {
    auto k = cam::ParseClKind(a.cl);
    if (!k) return Fail(gbuf::Status(k.status().code(), "--cl: " + k.status().message()));
    rq.kind = *k;
  }
  if (a.oracle && rq.kind != cam::ClKind::kExact) return Fail("--oracle computes the exact CL per point: use it with --cl exact");
  rq.depthPitchMm = hd;
  rq.exactFn = a.exactFn;
  rq.oracle = a.oracle;
  rq.interval = !a.interval.empty();
  const gbuf::Bbox3& bb = part->stats.bounds;
  rq.floorZ = a.floorZ ? *a.floorZ : bb.min.z();
  rq.grid = SampleGrid(a.grid, bb, a.pitchMm);
  // The memory budget decides whether the map goes in tiles (app/src/cl_tiles.cpp); the old size
  // cap stands only where tiles do not apply.
  if (int rc = RunClTiles(a, rq, *tool); rc >= 0) return rc;
  const gbuf::Grid& g = rq.grid;
  Progress pr = Progress::ForTerminal();
  Stopwatch sw;
  const char* what = rq.oracle ? "exact drop-cutter (per point, the reference)"
                     : rq.kind == cam::ClKind::kExact ? "exact inverse offset (triangle-major)"
                     : rq.kind == cam::ClKind::kCertified ? "certified inverse offset of the conservative depth plane"
                                                          : "inverse offset of the point-sampled depth (baseline)";
  pr.Stage(std::string(what) + " on " + std::to_string(g.nx) + " x " + std::to_string(g.ny) + " samples");
  auto res = jobs::ComputeClMap(rq);
  if (!res) return Fail(res->notes.empty() ? res.status() : res.status());
  const double seconds = sw.Seconds();
  pr.Done(seconds);
  const gbuf::Raster<double>& cl = res->cl;
  std::string note;
  if (rq.kind == cam::ClKind::kExact && !rq.oracle) {
    const cam::ExactOffsetStats& st = res->stats;
    note = "; kept " + std::to_string(st.facets) + " facets, " + std::to_string(st.edges) + " of " +
           std::to_string(st.edges + st.edgesSkipped) + " edges, " + std::to_string(st.vertices) +
           " vertices; " + std::to_string(st.facetEvals + st.edgeEvals + st.vertexEvals) + " evaluations; " +
           std::to_string(st.hidden) + " on the hidden side of closed shells and " + std::to_string(st.occluded) +
           " under higher samples skipped";
  }
  if (part->kind == PartKind::kCsg && res->meshTriangles > 0)
    note += "; on a CGAL mesh of the CSG part (" + std::to_string(res->meshTriangles) + " triangles), " +
            (res->meshDeltaMm > 0 ? "the tool held its tessellation bound " + gbuf::FormatFixed(res->meshDeltaMm, 4) + " mm off it"
                                  : std::string("exact: the part has no curved faces"));
  if (res->shankRing || res->holderRing) note += "; shank/holder raise " + std::to_string(res->ringRaised) + " samples";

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
    const gbuf::Raster<double>&lo = res->lo, &hi = res->hi;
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
  const std::string depthNote = rq.kind != cam::ClKind::kExact ? ", depth pitch " + gbuf::FormatFixed(hd, 6) + " mm" : "";
  std::printf("cl %s %d x %d samples at %s mm (%s%s%s): tip z %s .. %s mm in %s s (%s samples/s%s%s) -> %s\n",
              tool->Spec().c_str(), g.nx, g.ny, gbuf::FormatFixed(a.pitchMm, 6).c_str(), cam::ClKindName(rq.kind),
              rq.oracle ? ", per-point oracle" : "", depthNote.c_str(), gbuf::FormatFixed(zlo, 4).c_str(),
              gbuf::FormatFixed(zhi, 4).c_str(), gbuf::FormatFixed(seconds, 3).c_str(),
              gbuf::FormatFixed(static_cast<double>(g.size()) / std::max(seconds, 1e-9), 0).c_str(),
              note.c_str(), intervalNote.c_str(), (a.csv.empty() ? a.out : a.csv).c_str());
  std::printf("bound  %s (below by at most %s mm, above by at most %s mm)\n", res->bound.what.c_str(),
              std::isfinite(res->bound.belowMm) ? gbuf::FormatFixed(res->bound.belowMm, 9).c_str() : "unbounded",
              std::isfinite(res->bound.aboveMm) ? gbuf::FormatFixed(res->bound.aboveMm, 9).c_str() : "unbounded");
  std::printf("checksum %016llx (of the map's doubles, as tiled runs print it)\n",
              static_cast<unsigned long long>(jobs::MapChecksum(cl)));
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

// Runs a job and writes what it returns. Exit 3: the programs were written, but an operation's
// verification failed (a gouge beyond the tolerance or a collision): they should not be run.
int RunAndWrite(const jobs::JobSpec& job, const std::string& outDir, const std::string& banner,
                const std::string& memLimit = "") {
  for (const auto& w : job.part.warnings) std::fprintf(stderr, "gbcam: warning: %s: %s\n", job.part.source.c_str(), w.c_str());
  int64_t budget = 0;  // 0: jobs::DefaultMemLimitBytes()
  if (!memLimit.empty()) {
    auto m = jobs::ParseMemSize(memLimit);
    if (!m) return Fail(m.status());
    budget = *m;
  }
  Outputs files;
  auto r = RunJobInto(job, outDir, files, Progress::ForTerminal().enabled(), budget);
  if (!r) return Fail(r.status());
  if (!banner.empty()) std::printf("%s\n", banner.c_str());
  PrintJobSummary(job, *r, files);
  if (r->Failed()) {
    for (const auto& o : r->ops)
      for (const auto& why : o.verdict.why) std::fprintf(stderr, "gbcam: operation '%s' failed: %s\n", o.name.c_str(), why.c_str());
    for (const auto& why : r->verdict.why) std::fprintf(stderr, "gbcam: the job failed: %s\n", why.c_str());
    std::fprintf(stderr, "gbcam: verification failed (see report.json); the programs were written but should not be run\n");
    return 3;
  }
  return 0;
}

// The flags a job file would ignore (the job says them): an error, not silently dropped.
const char* kPartFlags[] = {"--tool", "--tool-library", "--stepover", "--pitch", "--cl", "--exact-fn", "--verify-pitch",
                            "--machine", "--stock-to-leave", "--feed", "--plunge-feed", "--rpm", "--clearance",
                            "--stock-above", "--stock-margin", "--chord-tol", "--simplify-tol", "--arc-tol", "--one-way",
                            "--no-rough", "--finish", "--rough-tool", "--rough-stepdown", "--rough-stepover", "--rough-allowance",
                            "--up", "--scale", "--fit", "--keep-holes", "--iso", "--work-offset", "--origin"};

}  // namespace

int RunMill(const MillArgs& a) {
  if (jobs::IsJobFile(a.part.path)) {
    for (const std::string& g : a.given)
      for (const char* f : kPartFlags)
        if (g == f) return Fail(g + " is not used with a job file (" + a.part.path + " says it); set it in the job");
    if (!a.printJob.empty()) return Fail("--print-job writes the job of a part and flags; " + a.part.path + " is a job already");
    if (a.out.empty()) return Fail("--out DIR is required");
    auto job = jobs::LoadJob(a.part.path, a.dialect);
    if (!job) return Fail(job.status());
    return RunAndWrite(*job, a.out, "", a.memLimit);
  }
  if (a.out.empty() && a.printJob.empty()) return Fail("--out DIR is required");
  if (auto e = CheckPlacement(a.part); !e.ok()) return Fail(e);
  jobs::MillOptions o;
  o.part.path = a.part.path;
  o.part.up = a.part.up;
  o.part.scale = a.part.scale;
  o.part.fitMm = a.part.fitMm;
  o.part.keepHoles = a.part.keepHoles;
  o.part.iso = a.part.iso;
  o.tool = a.tool;
  o.toolLibrary = a.toolLibrary;
  o.stepoverMm = a.stepoverMm;
  o.pitchMm = a.pitchMm;
  o.stockToLeaveMm = a.stockToLeaveMm;
  o.feed = a.feed;
  o.plunge = a.plunge;
  o.rpm = a.rpm;
  o.clearance = a.clearance;
  o.stockAbove = a.stockAbove;
  o.stockMargin = a.stockMargin;
  o.chordTol = a.chordTol;
  o.simplifyTol = a.simplifyTol;
  o.arcTol = a.arcTol;
  o.verifyPitch = a.verifyPitch;
  o.cl = a.clMode;
  o.exactFn = a.exactFn;
  o.oneWay = a.oneWay;
  o.rough = !a.noRough;
  o.finish = a.finish;
  for (const std::string& g : a.given) {
    o.rpmGiven = o.rpmGiven || g == "--rpm";
    o.feedGiven = o.feedGiven || g == "--feed";
    o.plungeGiven = o.plungeGiven || g == "--plunge-feed";
  }
  o.roughTool = a.roughTool;
  o.roughStepdownMm = a.roughStepdown;
  o.roughStepoverMm = a.roughStepover;
  o.roughAllowanceMm = a.roughAllowance;
  o.workOffset = a.workOffset;
  o.origin = a.origin;
  o.dialect = a.dialect;
  o.machine = a.machine;
  // The flags' own checks first (named as flags, in the ranges of the job keys they set): a bad
  // --stepover should not wait for a mesh, nor be reported as a line of a job file not written.
  auto given = [&a](const char* flag) { return std::find(a.given.begin(), a.given.end(), flag) != a.given.end(); };
  struct Range {
    double v;
    const char* flag;
    double lo, hi;
    bool check;
  };
  for (const Range& r : {Range{a.pitchMm, "--pitch", 0.005, 10, true}, {a.stepoverMm, "--stepover", 0.001, 1000, true},
                         {a.feed, "--feed", 1, 1e6, true}, {a.plunge, "--plunge-feed", 1, 1e6, true},
                         {a.rpm, "--rpm", 1, 1e6, true}, {a.clearance, "--clearance", 0.1, 1000, true},
                         {a.stockToLeaveMm, "--stock-to-leave", 0, 100, true}, {a.stockAbove, "--stock-above", 0, 1000, true},
                         {a.stockMargin, "--stock-margin", 0, 1000, true}, {a.chordTol, "--chord-tol", 0, 1, true},
                         {a.simplifyTol, "--simplify-tol", 0, 1, true}, {a.arcTol, "--arc-tol", 0, 1, true},
                         {a.verifyPitch, "--verify-pitch", 0.005, 10, given("--verify-pitch")},
                         {a.roughStepdown, "--rough-stepdown", 0.001, 1000, given("--rough-stepdown")},
                         {a.roughStepover, "--rough-stepover", 0.001, 1000, given("--rough-stepover")},
                         {a.roughAllowance, "--rough-allowance", 0, 100, true}})
    if (r.check && !(r.v >= r.lo && r.v <= r.hi))
      return Fail(std::string(r.flag) + " must be in [" + gbuf::FormatFixed(r.lo, 6) + ", " + gbuf::FormatFixed(r.hi, 6) +
                  "], got " + gbuf::FormatFixed(r.v, 6));
  if (!(a.exactFn >= 8 && a.exactFn <= 1024)) return Fail("--exact-fn must be in [8, 1024], got " + gbuf::FormatFixed(a.exactFn, 3));
  if (!a.clMode.empty())
    if (auto k = cam::ParseClKind(a.clMode); !k) return Fail("--cl: " + k.status().message());
  // The job, as the file --print-job writes; run from that text, so both give the same programs.
  const std::string printDir = a.printJob.empty() || a.printJob == "-" ? "" : std::filesystem::path(a.printJob).parent_path().string();
  auto text = jobs::MillJobToml(o, a.printJob.empty() || a.printJob == "-" ? "" : (printDir.empty() ? "." : printDir));
  if (!text) return Fail(text.status());
  if (!a.printJob.empty()) {
    if (a.printJob == "-") {
      std::fputs(text->c_str(), stdout);
    } else {
      if (auto s = gbuf::WriteFileAtomic(a.printJob, *text); !s.ok()) return Fail(s);
      std::printf("wrote     job           %s (gbcam mill %s --out DIR runs it)\n", a.printJob.c_str(), a.printJob.c_str());
    }
    if (a.out.empty()) return 0;
  }
  auto runText = a.printJob.empty() || a.printJob == "-" ? text : jobs::MillJobToml(o, "");
  if (!runText) return Fail(runText.status());
  auto job = jobs::ParseJob(*runText, "mill.job.toml", "");
  if (!job) return Fail(job.status());
  return RunAndWrite(*job, a.out, "", a.memLimit);
}

int RunDemo(const DemoArgs& a) {
  if (auto e = CheckPitch(a.pitchMm, "--pitch"); !e.empty()) return Fail(e);
  auto text = jobs::DemoJobToml(a.pitchMm, a.dialect, a.machine);
  if (!text) return Fail(text.status());
  auto job = jobs::ParseJob(*text, "demo.job.toml", "");
  if (!job) return Fail(job.status());
  // The run makes the folder (none is left when it fails); the part and the job go in after.
  int rc = RunAndWrite(*job, a.out, "gbcam demo: a sculpted relief from a block — roughing, then a ball-end raster finish -> " + a.out);
  const std::string stl = a.out + "/part.stl";
  if (rc == 0 || rc == 3) {
    if (auto s = gbuf::WriteStlBinary(job->part.mesh, stl); !s.ok()) return Fail(s);
    if (auto s = gbuf::WriteFileAtomic(a.out + "/job.toml", *text); !s.ok()) return Fail(s);
    std::printf("wrote     %-22s %s\n", "part_stl", stl.c_str());
    std::printf("wrote     %-22s %s\n", "job", (a.out + "/job.toml").c_str());
  }
  if (rc == 0) rc = StreamDemoProgram(a.out, a.out + "/" + jobs::ProgramFileName(job->dialect), job->dialect);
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
  // A move to a machine position (G28, G30, G53) has no place in program coordinates without
  // the controller's offsets: written as a program move it would go somewhere else entirely.
  // At the end (a park: no cut after it) it is dropped and the dialect's own park written.
  bool park = false;
  if (read->machineMoveLine > 0) {
    toolpath::Toolpath kept(read->toolpath.start());
    bool cutAfter = false;
    for (size_t k = 0; k < read->toolpath.size(); ++k) {
      const toolpath::Move& m = read->toolpath.moves()[k];
      const bool after = read->toolpath.line(k) >= read->machineMoveLine;
      if (after && (std::holds_alternative<toolpath::Feed>(m) || std::holds_alternative<toolpath::Arc>(m) ||
                    std::holds_alternative<toolpath::Drill>(m)))
        cutAfter = true;
      if (!(after && std::holds_alternative<toolpath::Rapid>(m))) kept.Add(m, read->toolpath.line(k), read->toolpath.operation(k));
    }
    if (cutAfter)
      return Fail(gbuf::Status(gbuf::ErrorCode::kUnsupported,
                               "a move to a machine position (G28, G30 or G53) before the cutting ends cannot be rewritten "
                               "without the controller's work offsets; remove it",
                               gbuf::SourceLoc{a.program, read->machineMoveLine, 1}));
    read->toolpath = std::move(kept);
    park = true;
  }
  postproc::PostOptions po;
  po.park = park;  // the program parked at its end: so does the rewritten one, the dialect's way
  po.inch = a.inch;
  po.machine = machine ? &*machine : nullptr;
  po.headerComments = {"gbcam " GBCAM_VERSION " post: " + a.program + " (" + from->name + ") for " + dialect};
  // What the program said is kept: its work offset (G54..G59), and a header with its tools and
  // time; it parks where it parked (no park is added).
  po.workOffset = read->workOffset;
  po.summary = true;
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
  using jobs::AddToolArg;
  using jobs::ParseStockSpec;
  using jobs::StockSpec;
  using jobs::VerifyRun;
  if (a.out.empty()) return Fail("--out DIR is required");
  jobs::VerifyJob job;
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
  job.origin = a.origin;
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
  job.memLimitBytes = jobs::DefaultMemLimitBytes();
  if (!a.memLimit.empty()) {
    auto m = jobs::ParseMemSize(a.memLimit);
    if (!m) return Fail(m.status());
    job.memLimitBytes = *m;
  }
  job.stockExrPath = a.out + "/stock.exr";
  job.deviationExrPath = a.out + "/deviation.exr";
  // In strips the stock and the deviation are written during the run: the folder must exist
  // then, and is removed again if the run fails and it was made for it.
  const bool madeOut = !std::filesystem::exists(a.out);
  if (auto s = EnsureDir(a.out); !s.ok()) return Fail(s);
  Progress pr = Progress::ForTerminal();
  auto r = jobs::RunVerify(job, [&](const std::string& stage, bool done, double seconds) {
    if (done) pr.Done(seconds);
    else pr.Stage(stage);
  });
  if (!r) {
    std::error_code ec;
    if (madeOut) std::filesystem::remove(a.out, ec);  // a failed run leaves no folder (empty: nothing was renamed in)
    return Fail(r.status());
  }
  // What the verification returned, written.
  Outputs files;
  {
    const std::string d = a.out + "/";
    auto write = [&](const std::string& role, const std::string& name, const std::string& text) {
      files.Add(role, d + name);
      return gbuf::WriteFileAtomic(d + name, text);
    };
    gbuf::Status w;
    // In strips the stock and the deviation were written a strip at a time, with their pictures.
    const bool strips = r->strips > 1;
    if (!r->rescheduledText.empty()) w = write("rescheduled", r->rescheduledName, r->rescheduledText);
    if (w.ok()) {
      files.Add("machined_png", d + "machined.png");
      if (!strips) r->machinedPicture = gbuf::ShadeHeightfield(r->machined, gbuf::kNoHit);
      w = gbuf::WriteRgbPng(r->machinedPicture, d + "machined.png");
    }
    if (w.ok()) {
      files.Add("stock_exr", d + "stock.exr");
      if (!strips) w = gbuf::WritePlaneExr(r->machined, "stock", d + "stock.exr");
    }
    if (w.ok() && r->program.hasPart) {
      const gbuf::DeviationScale sc = jobs::HonestScale(r->deviationRangeMm, job.gougeTolMm, r->program.deviation);
      files.Add("deviation_png", d + "deviation.png");
      if (!strips) r->deviationPicture = gbuf::ColorizeDeviation(r->deviation, sc, &r->machined, gbuf::kNoHit);
      w = gbuf::WriteRgbPng(gbuf::WithDeviationLegend(r->deviationPicture, sc, "deviation mm"),
                            d + "deviation.png");
      if (w.ok()) {
        files.Add("deviation_exr", d + "deviation.exr");
        if (!strips) w = gbuf::WritePlaneExr(r->deviation, "deviation", d + "deviation.exr");
      }
    }
    if (w.ok()) w = write("loads_csv", "loads.csv", r->loadsCsv);
    if (w.ok()) w = write("load_svg", "load.svg", r->loadSvg);
    if (w.ok()) {
      files.Add("report", d + "report.json");
      LastReportJson() = VerifyReportJson(job, *r, files);
      w = gbuf::WriteFileAtomic(d + "report.json", LastReportJson());
    }
    if (!w.ok()) return Fail(w);
  }
  const VerifyRun& v = r->program;
  for (const auto& w : v.warnings) std::fprintf(stderr, "gbcam: warning: %s: %s\n", a.program.c_str(), w.c_str());
  std::printf("program   %s: %d lines, %zu moves (read as %s)\n", a.program.c_str(), v.lines, v.toolpath.size(), a.from.c_str());
  std::printf("stock     %s on %d x %d px at %s mm; %s mm^3 removed\n", a.stock.c_str(), r->grid.nx, r->grid.ny,
              gbuf::FormatFixed(r->grid.h, 4).c_str(), gbuf::FormatFixed(v.sim.removedMm3, 1).c_str());
  if (r->strips > 1)
    std::printf("memory    in %d strips of %d rows (halo %d rows): about %lld MiB held, --mem-limit %lld MiB\n", r->strips,
                r->stripRows, r->haloRows, static_cast<long long>(r->estimatedBytes >> 20),
                static_cast<long long>(r->budgetBytes >> 20));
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
  std::printf("time      %s s planned (%s, %d-block look-ahead), %s s at length/feed%s\n",
              gbuf::FormatFixed(v.time.totalS, 1).c_str(), job.machine.name.c_str(), job.machine.lookaheadBlocks,
              gbuf::FormatFixed(v.time.naiveS, 1).c_str(), app::StopsNote(v.time).c_str());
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
                RoleOf(files, "rescheduled").c_str(), gbuf::FormatFixed(100 * w.adherenceFine->Fraction(), 1).c_str(),
                gbuf::FormatFixed(100 * v.adherenceFine->Fraction(), 1).c_str(), gbuf::FormatFixed(w.time.totalS, 1).c_str());
  }
  for (const auto& [role, path] : files.files) std::printf("wrote     %-13s %s\n", role.c_str(), path.c_str());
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
  } else if (part->kind == jobs::PartKind::kMesh) {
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

const std::vector<ExitCode>& ExitCodes() {
  // Stable: scripts test these numbers. A new status gets a new number, never a reused one.
  static const std::vector<ExitCode> kCodes = {
      {0, "ok", "the command did what it was asked"},
      {1, "failed", "bad input or a failure: one line on stderr names the file, line, value or step (with --json: \"error\")"},
      {2, "usage", "the command line does not parse (unknown option, missing argument)"},
      {3, "verification_failed", "mill, demo, verify: the programs were written but their verification failed (a gouge, a collision, flats left): do not run them"},
      {4, "stopped", "send, spindle: the controller or drive stopped the job (error, alarm, fault); the message names the line and where to resume"},
      {130, "interrupted", "ended by SIGINT (Ctrl-C): 128 + 2 to a shell; stderr names the outputs that finished, no partial file is left"},
      {143, "terminated", "ended by SIGTERM: 128 + 15; as above"},
      {129, "hangup", "ended by SIGHUP: 128 + 1; as above"},
  };
  return kCodes;
}

int RunErrors() {
  std::printf("exit  name                 meaning\n");
  for (const ExitCode& e : ExitCodes()) std::printf("%-5d %-20s %s\n", e.status, e.name, e.meaning);
  std::printf("\ncode  name               meaning (the error codes a failure names; --json gives them as error.code)\n");
#define GBUF_X(name, num, text) \
  std::printf("E%-4d %-18s %s\n", num, gbuf::ErrorCodeName(gbuf::ErrorCode::name).c_str(), text);
  GBUF_ERROR_CODES(GBUF_X)
#undef GBUF_X
  return 0;
}

}  // namespace app

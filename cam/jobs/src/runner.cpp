// The runner: operations in order on one verification stock (runner.h).
#include "jobs/runner.h"
#include "jobs/cl_tiles.h"
#include "jobs/helix_fit.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <optional>
#include <cmath>
#include <map>
#include <memory>
#include <random>

#include "cam/drop_cutter.h"
#include "cam/ops2d.h"
#include "gbuf/base/number_format.h"
#include "gbuf/contours.h"
#include "gbuf/rasterize.h"
#include "postproc/dialect.h"
#include "postproc/gcode_writer.h"

namespace jobs {

using gbuf::ErrorCode;
using gbuf::Status;

cam::Kinematics KinematicsOf(const postproc::Machine& m) {
  cam::Kinematics k;
  const double rate = std::isfinite(m.rapidMmPerMin) ? m.rapidMmPerMin : 5000;
  for (int i = 0; i < 3; ++i) {
    k.maxRateMmPerMin[i] = rate;
    k.accelMmPerS2[i] = m.accelMmPerS2;
  }
  if (m.accelZMmPerS2 > 0) k.accelMmPerS2[2] = m.accelZMmPerS2;
  k.junctionDeviationMm = m.junctionDeviationMm;
  k.arcToleranceMm = m.arcToleranceMm;
  k.lookahead = m.lookaheadBlocks;
  k.toolChangeS = m.toolChangeS;
  return k;
}

std::string ProgramFileName(const std::string& dialect) {
  if (dialect == "linuxcnc") return "program.ngc";
  if (dialect == "marlin") return "program.gcode";
  return "program.nc";
}

namespace {

class Clock {
 public:
  double Seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }

 private:
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
};

// The verification's chords of arcs in a vertical plane: their error in z (see SimOptions).
constexpr double kVerifyArcChordMm = 1e-4;

// The rest criterion's scale (issue 5: < 0.02 mm where the earlier tool left > 0.5 mm).
constexpr double kRestTargetMm = 0.02;

// The smallest horizontal distance d ≤ dmax (to 1 µm, over 64 directions) at which the part
// stands at least z high, or dmax.
double WallDistance(const PartTopProbe& top, double x, double y, double z, double dmax) {
  double best = dmax;
  for (int k = 0; k < 64; ++k) {
    const double t = 2 * M_PI * k / 64, ux = std::cos(t), uy = std::sin(t);
    if (!(top.At(x + best * ux, y + best * uy) >= z)) continue;
    double lo = 0, hi = best;  // the part is as high at hi; find the first such distance
    for (int it = 0; it < 20 && hi - lo > 1e-6; ++it) {
      const double m = 0.5 * (lo + hi);
      (top.At(x + m * ux, y + m * uy) >= z ? hi : lo) = m;
    }
    best = hi;
  }
  return best;
}

std::string Slug(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) ? static_cast<char>(std::tolower(static_cast<unsigned char>(c))) : '-';
  return o;
}

// The best CL kind a part supports: exact for meshes and CSG parts, certified for volumes.
cam::ClKind DefaultKind(const Part& part) { return part.kind == PartKind::kVolume ? cam::ClKind::kCertified : cam::ClKind::kExact; }

// `tp` with every move in one new operation named `name`.
toolpath::Toolpath InOperation(const toolpath::Toolpath& tp, const std::string& name) {
  toolpath::Toolpath out(tp.start());
  out.BeginOperation(name);
  for (size_t k = 0; k < tp.size(); ++k) out.Add(tp.moves()[k], tp.line(k));
  return out;
}

// `tp` with coolant on after its spindle starts and off before it stops ("off": unchanged).
toolpath::Toolpath WithCoolant(const toolpath::Toolpath& tp, const std::string& coolant) {
  if (coolant.empty() || coolant == "off") return tp;
  const toolpath::CoolantMode mode = coolant == "mist" ? toolpath::CoolantMode::kMist : toolpath::CoolantMode::kFlood;
  size_t lastOff = tp.size();
  for (size_t k = 0; k < tp.size(); ++k)
    if (auto* sp = std::get_if<toolpath::Spindle>(&tp.moves()[k]); sp && sp->dir == toolpath::SpindleDir::kOff) lastOff = k;
  toolpath::Toolpath out(tp.start());
  bool on = false;
  for (size_t k = 0; k < tp.size(); ++k) {
    if (k == lastOff && on) out.Add(toolpath::Coolant{toolpath::CoolantMode::kOff}, tp.line(k), tp.operation(k));
    out.Add(tp.moves()[k], tp.line(k), tp.operation(k));
    if (auto* sp = std::get_if<toolpath::Spindle>(&tp.moves()[k]); sp && sp->dir != toolpath::SpindleDir::kOff && !on) {
      out.Add(toolpath::Coolant{mode}, tp.line(k), tp.operation(k));
      on = true;
    }
  }
  if (on && lastOff == tp.size()) out.Add(toolpath::Coolant{toolpath::CoolantMode::kOff});
  return out;
}

}  // namespace

namespace {

// Squared distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5: the
// closest point by the Voronoi region of p).
double PointTriangleDist2(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return ap.squaredNorm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return bp.squaredNorm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (ap - ab * (d1 / (d1 - d3))).squaredNorm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return cp.squaredNorm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (ap - ac * (d2 / (d2 - d6))).squaredNorm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return (bp - (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))).squaredNorm();
  const double den = 1 / (va + vb + vc);
  return (ap - ab * (vb * den) - ac * (vc * den)).squaredNorm();
}

}  // namespace

gbuf::Raster<double> NormalDeviation(const gbuf::Raster<double>& vertical, const gbuf::Raster<double>& stock,
                                     const gbuf::Raster<double>& part, int maxWindowPx, NormalDeviationStats* stats) {
  const gbuf::Grid& g = vertical.grid();
  const double h = g.h;
  gbuf::Raster<double> out(g, std::nan(""));
  NormalDeviationStats st;
  st.measured = true;
  std::vector<double> left;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double d = vertical.at(i, j);
      if (std::isnan(d)) continue;
      // Coordinates relative to the pixel, so the sums stay small.
      const Eigen::Vector3d p(0, 0, stock.at(i, j));
      const int need = static_cast<int>(std::ceil(std::fabs(d) / h));
      const int w = std::min(need, maxWindowPx);
      double best2 = d * d;
      // The part's surface: the samples joined into two triangles per cell (a wall becomes a
      // facet one pitch wide).
      for (int jj = std::max(0, j - w); jj < std::min(g.ny - 1, j + w); ++jj)
        for (int ii = std::max(0, i - w); ii < std::min(g.nx - 1, i + w); ++ii) {
          const double z00 = part.at(ii, jj), z10 = part.at(ii + 1, jj), z01 = part.at(ii, jj + 1), z11 = part.at(ii + 1, jj + 1);
          if (!std::isfinite(z00) || !std::isfinite(z10) || !std::isfinite(z01) || !std::isfinite(z11)) continue;
          const double x0 = (ii - i) * h, y0 = (jj - j) * h;
          const Eigen::Vector3d a(x0, y0, z00), b(x0 + h, y0, z10), c(x0, y0 + h, z01), e(x0 + h, y0 + h, z11);
          best2 = std::min({best2, PointTriangleDist2(p, a, b, e), PointTriangleDist2(p, a, e, c)});
        }
      const double best = std::sqrt(best2);
      const double n = d < 0 ? -best : best;
      out.at(i, j) = n;
      ++st.pixels;
      st.cappedPixels += need > maxWindowPx;
      st.maxGougeMm = std::min(st.maxGougeMm, n);
      if (n > 0) left.push_back(n);
      st.maxLeftoverMm = std::max(st.maxLeftoverMm, n);
    }
  if (!left.empty()) {
    std::sort(left.begin(), left.end());
    st.p95LeftoverMm = left[static_cast<size_t>(0.95 * static_cast<double>(left.size() - 1))];
  }
  if (stats) *stats = st;
  return out;
}

gbuf::Expected<JobResult> RunJob(const JobSpec& job, const RunOptions& opt) {
  JobResult out;
  gbuf::Progress& rep = opt.reporter ? *opt.reporter : gbuf::NoProgress();
  auto progress = [&](const std::string& s, bool done, double sec) {
    if (opt.progress) opt.progress(s, done, sec);
    if (done) rep.EndStep(sec);
    else rep.Step(s);
  };
  // Ctrl-C (the reporter's cancel flag): checked between an operation's stages and between
  // operations; the operations before have finished, nothing of this one is kept.
  auto cancelled = [&](size_t oi, const std::string& during) {
    std::string done;
    for (const auto& o : out.ops) done += (done.empty() ? "" : ", ") + o.name;
    return Status(ErrorCode::kCancelled, "stopped by the user " + during + " of operation " + std::to_string(oi + 1) + " (" +
                                             job.ops[oi].name + "); operations finished before it: " + (done.empty() ? "none" : done));
  };
  if (job.ops.empty()) return Status(ErrorCode::kInvalidArgument, "the job has no operation");
  const gbuf::Bbox3 bb = job.part.stats.bounds;
  double sx0, sy0, sz0, sx1, sy1, sz1;
  if (job.stockBox) {
    const auto& b = *job.stockBox;
    sx0 = b[0], sy0 = b[1], sz0 = b[2], sx1 = b[3], sy1 = b[4], sz1 = b[5];
  } else {
    sx0 = bb.min.x() - job.stockMarginMm, sy0 = bb.min.y() - job.stockMarginMm, sz0 = bb.min.z();
    sx1 = bb.max.x() + job.stockMarginMm, sy1 = bb.max.y() + job.stockMarginMm, sz1 = bb.max.z() + job.stockAboveMm;
  }
  out.stockTop = sz1;
  out.floorZ = sz0;
  // Program zero (the [setup]'s origin) in the part's coordinates: the post writes every
  // coordinate relative to it; the runner and its verification stay in the part's.
  auto origin = OriginPoint(job.setup.origin, {sx0, sy0, sz0, sx1, sy1, sz1},
                            {bb.min.x(), bb.min.y(), bb.min.z(), bb.max.x(), bb.max.y(), bb.max.z()});
  if (!origin) return origin.status();
  out.originMm = *origin;
  auto setPost = [&](postproc::PostOptions& po, double cycleS) {
    po.workOffset = job.setup.workOffset;
    po.originMm = {(*origin)[0], (*origin)[1], (*origin)[2]};
    po.summary = true;
    po.cycleTimeS = cycleS;
    po.park = job.setup.park;
    po.headerComments.push_back("work offset G" + std::to_string(53 + job.setup.workOffset) + ": program zero at the " +
                                (job.setup.origin == "model" ? std::string("part file's origin") : job.setup.origin) + " (part X" +
                                gbuf::FormatFixed((*origin)[0], 3) + " Y" + gbuf::FormatFixed((*origin)[1], 3) + " Z" +
                                gbuf::FormatFixed((*origin)[2], 3) + ")");
  };
  out.safeZ = sz1 + job.clearanceMm;
  // The tools as run: an auto reach long enough for this stock.
  std::vector<cam::Cutter> tools;
  double Rmax = 0;
  for (const auto& o : job.ops) {
    tools.push_back(cam::WithReach(o.tool, sz1 - sz0, job.clearanceMm));
    Rmax = std::max(Rmax, o.tool.radius() + o.stockToLeaveMm);
  }
  const double h = job.pitchMm;
  out.grid = gbuf::Grid::Covering(sx0, sy0, sx1, sy1, h, Rmax + 2 * h);
  GBUF_RETURN_IF_ERROR(out.grid.Validate());
  // The verification grid is independent of every CL grid: its own pitch, and centres offset from
  // the CL samples, so a gouge between the samples a path was built on cannot hide.
  const double hv = job.verifyPitchMm > 0 ? job.verifyPitchMm : h;
  out.verifyGrid = gbuf::Grid::Covering(sx0, sy0, sx1, sy1, hv, hv);
  out.verifyGrid.x0 += 0.37 * hv;
  out.verifyGrid.y0 += 0.37 * hv;
  GBUF_RETURN_IF_ERROR(out.verifyGrid.Validate());
  // The one memory budget, before any grid is allocated.
  GBUF_RETURN_IF_ERROR(CheckMemory("the job's grids (" + std::to_string(out.grid.nx) + " x " + std::to_string(out.grid.ny) +
                                       " CL and " + std::to_string(out.verifyGrid.nx) + " x " + std::to_string(out.verifyGrid.ny) +
                                       " verification pixels)",
                                   kJobFixedBytes + (out.grid.size() + out.verifyGrid.size()) * kJobBytesPerPixel,
                                   opt.memLimitBytes > 0 ? opt.memLimitBytes : DefaultMemLimitBytes()));
  // Numeric tolerance of "no gouge": the chord tolerance the paths were certified to, plus 1 nm
  // of rounding (values of a few hundred mm carry ~1e-13 mm of error per operation).
  out.gougeTolMm = job.chordTolMm + 1e-6;
  // The moves are checked 10 nm tighter than the tolerance the verification holds them to: the
  // move check's search for a chord's deepest cut against the mesh (golden section under a
  // concave bound) can stop that close below the true deepest point (the relief's 30° raster:
  // a chord accepted at 0.002 cut 0.0020042 on the verification grid).
  const double checkTolMm = std::max(0.0, job.chordTolMm - 1e-5);
  const bool conservative = HasConservativePlane(job.part);

  // The part on the job's grid (pictures and the default CL models) and on the verification grid.
  std::string st = "rendering G-buffer " + std::to_string(out.grid.nx) + " x " + std::to_string(out.grid.ny) +
                   " and the verification grid " + std::to_string(out.verifyGrid.nx) + " x " + std::to_string(out.verifyGrid.ny);
  progress(st, false, 0);
  Clock c0;
  RenderPartInto(job.part, out.grid, out.gbuffer, &out.render, conservative);
  out.partDepth = std::move(RenderPart(job.part, out.verifyGrid).depth);
  const gbuf::Raster<double> slopeV = [&] {
    gbuf::GBuffer g = RenderPart(job.part, out.verifyGrid);
    return cam::SlopeDegrees(g);
  }();
  gbuf::Raster<double> stock = cam::BoxStock(out.verifyGrid, sx0, sy0, sx1, sy1, sz1);
  // Holes count in the deviation (issue 24, item 4): where the part encloses no-part pixels (a
  // through hole seen from above), the part's surface is the stock's floor, so material left
  // there is leftover, and an undrilled hole shows. Below the floor is the spoilboard: the
  // stock there compares as the floor.
  const gbuf::Mask holeMaskV = cam::Enclosed(cam::Silhouette(out.partDepth));
  out.holes = cam::FindHoles(out.partDepth);
  gbuf::Raster<double> partForDev = out.partDepth.Clone();
  for (size_t k = 0; k < partForDev.values().size(); ++k)
    if (holeMaskV.values()[k]) partForDev.values()[k] = sz0;
  gbuf::Mask excludedV(out.verifyGrid, 0);  // engraved grooves: cut below the part on purpose
  // The job's verdict on flats: per verification pixel, the least any operation whose tool could
  // stand on the face there allows (+inf: none could).
  gbuf::Raster<double> jobAllowed(out.verifyGrid, std::numeric_limits<double>::infinity());
  out.timings.emplace_back("gbuffer", c0.Seconds());
  progress(st, true, c0.Seconds());

  // The exact model's mesh: the part's own, or the CSG tree's at exact_fn.
  ExactMesh exactMesh;
  bool exactTried = false;
  Status exactStatus;
  auto needExact = [&]() -> Status {
    if (exactTried) return exactStatus;
    exactTried = true;
    Clock cm;
    const bool csg = job.part.kind == PartKind::kCsg;
    if (csg) progress("meshing the CSG part for the exact CL (" + gbuf::FormatFixed(job.exactFn, 0) + " fragments per circle, CGAL)", false, 0);
    exactStatus = MakeExactMesh(job.part, job.exactFn, exactMesh);
    if (csg) {
      progress("meshing the CSG part", true, cm.Seconds());
      out.timings.emplace_back("csg_mesh", cm.Seconds());
    }
    return exactStatus;
  };
  // CL models' planes by pitch: the job's grid's own G-buffer, or one rendered at an operation's pitch.
  struct Plane {
    gbuf::Grid grid;
    gbuf::GBuffer gb;
    gbuf::Raster<double> slope;
  };
  std::map<double, std::unique_ptr<Plane>> planes;
  auto planeFor = [&](double pitch) -> gbuf::Expected<const Plane*> {
    auto& p = planes[pitch];
    if (p) return p.get();
    p = std::make_unique<Plane>();
    if (pitch == h) {
      p->grid = out.grid;
      p->gb = gbuf::GBuffer{};
      RenderPartInto(job.part, p->grid, p->gb, nullptr, conservative);
    } else {
      p->grid = gbuf::Grid::Covering(sx0, sy0, sx1, sy1, pitch, Rmax + 2 * pitch);
      GBUF_RETURN_IF_ERROR(p->grid.Validate());
      // An operation at its own pitch holds its maps on this grid beside the job's.
      GBUF_RETURN_IF_ERROR(CheckMemory("an operation's grid at pitch " + gbuf::FormatFixed(pitch, 4) + " mm (" +
                                           std::to_string(p->grid.nx) + " x " + std::to_string(p->grid.ny) + " pixels)",
                                       kJobFixedBytes + (out.grid.size() + out.verifyGrid.size() + p->grid.size()) * kJobBytesPerPixel,
                                       opt.memLimitBytes > 0 ? opt.memLimitBytes : DefaultMemLimitBytes()));
      RenderPartInto(job.part, p->grid, p->gb, nullptr, conservative);
    }
    p->slope = cam::SlopeDegrees(p->gb);
    return p.get();
  };

  const cam::Bounds2 region{sx0, sy0, sx1, sy1};
  const cam::Region vregion{sx0, sy0, sx1, sy1};
  const postproc::Dialect& dialect = *postproc::FindDialect(job.dialect);
  cam::ToolTable table;
  gbuf::Raster<double> prevDev;  // the deviation the previous operation left
  const postproc::Machine& machine = job.machine ? *job.machine : *postproc::FindMachine("generic");
  const cam::Kinematics kin = KinematicsOf(machine);
  std::unique_ptr<cam::ToolClModel> lastModel;  // of the last operation that cut
  std::unique_ptr<PartTopProbe> probe;          // rest figures: the part's top at any point
  size_t lastOp = 0;

  double roughAllowanceMm = 0;  // the most any roughing before this operation left
  for (size_t oi = 0; oi < job.ops.size(); ++oi) {
    const OperationSpec& op = job.ops[oi];
    const cam::Cutter& tool = tools[oi];
    OperationResult oo;
    oo.name = op.name;
    oo.strategy = op.strategy;
    oo.tool = tool;
    oo.toolNumber = op.toolNumber;
    oo.tag = (oi + 1 < 10 ? "0" : "") + std::to_string(oi + 1) + "-" + Slug(op.name);
    const std::string what = "operation " + std::to_string(oi + 1) + "/" + std::to_string(job.ops.size()) + " " + op.name + " (" +
                             StrategyName(op.strategy) + ", " + tool.Spec() + ")";
    if (rep.Cancelled()) return cancelled(oi, "at the start");
    progress(what, false, 0);
    Clock opClock;
    // The stages of an operation (CL map, tool path, link, post, verification) as its progress.
    constexpr int kStages = 5;
    int stagesDone = 0;
    auto timed = [&](const char* key, auto&& f) {
      Clock c;
      auto r = f();
      oo.timings.emplace_back(key, c.Seconds());
      rep.Detail(std::string(key) + " " + gbuf::FormatFixed(c.Seconds(), 2) + " s");
      rep.Advance(std::min(++stagesDone, kStages), kStages, "stages");
      return r;
    };
    auto fail = [&](const Status& s) { return Status(s.code(), "operation '" + op.name + "': " + s.message(), s.loc()); };

    // The CL model: finishing tools offset by a sphere of the stock to leave; roughing widened by
    // the radial allowance and its tip raised by the axial one.
    const bool rough = op.strategy == Strategy::kRoughing || op.strategy == Strategy::kPocket;
    if (rough) roughAllowanceMm = std::max({roughAllowanceMm, op.stockToLeaveMm, op.stockToLeaveAxialMm});
    // Roughing: the profile widened by the radial allowance, its tip raised by the axial one —
    // or, for a ball leaving the same both ways, the ball offset by a sphere of it (the same
    // allowance along every normal, and a ball again: the closed forms apply).
    double r0 = 0, tc0 = 0;
    const bool roughBall = rough && op.stockToLeaveMm == op.stockToLeaveAxialMm && tool.profile.IsAxisArc(&r0, &tc0);
    const cam::Profile cut = rough && !roughBall ? tool.profile.Dilate(op.stockToLeaveMm) : tool.profile.Offset(op.stockToLeaveMm);
    const double raise = rough && !roughBall ? op.stockToLeaveAxialMm : 0;
    cam::ClKind kind = op.cl ? *op.cl : DefaultKind(job.part);
    if (kind == cam::ClKind::kExact) {
      const Status es = needExact();
      if (!es.ok()) {
        if (op.cl) return fail(es);
        // The part's best cannot be had (CGAL could not mesh the tree): the certified plane
        // where there is one, else the point samples, and the report says so.
        kind = conservative ? cam::ClKind::kCertified : cam::ClKind::kSampled;
        oo.notes.push_back(std::string("no exact CL (") + es.message() + "): " + cam::ClKindName(kind) + " instead");
      }
    }
    if (kind == cam::ClKind::kCertified && !conservative) {
      if (op.cl) return fail(Status(ErrorCode::kInvalidArgument, "cl = \"certified\" needs a conservative plane; this CSG tree (a polyhedron or an imported mesh) has none: use exact"));
      kind = cam::ClKind::kSampled;
    }
    const double hp = op.pitchMm > 0 ? op.pitchMm : h;
    oo.pitchMm = hp;
    auto pl = planeFor(hp);
    if (!pl) return fail(pl.status());
    const Plane& P = **pl;
    const gbuf::Grid& grid = P.grid;
    // The operation's boundary (issue 24, item 3) as the tip positions it allows on its grid.
    const bool bounded = !op.boundaryKind.empty();
    gbuf::Mask tipMask;
    if (bounded) {
      gbuf::Mask reg;
      if (op.boundaryKind == "silhouette") reg = cam::FillEnclosed(cam::Silhouette(P.gb.depth));
      else if (op.boundaryKind == "heights") reg = cam::HeightBand(P.gb.depth, op.boundaryZLo, op.boundaryZHi);
      else if (op.boundaryKind == "holes") reg = cam::Enclosed(cam::Silhouette(P.gb.depth));
      else {
        std::vector<Eigen::Vector2d> poly;
        for (const auto& q : op.boundaryPolygon) poly.emplace_back(q[0], q[1]);
        reg = cam::PolygonMask(grid, poly);
      }
      tipMask = cam::BoundaryTips(reg, op.boundaryOffsetMm, op.containment, tool.radius());
      int64_t n = 0;
      for (uint8_t v : tipMask.values()) n += v;
      if (n == 0) return fail(Status(ErrorCode::kEmptyRegion, "the boundary (" + op.boundaryKind + ", containment " + cam::ContainmentName(op.containment) + ") leaves the tool no position"));
      oo.notes.push_back("boundary " + op.boundaryKind + " (offset " + gbuf::FormatFixed(op.boundaryOffsetMm, 3) + " mm, containment " +
                         cam::ContainmentName(op.containment) + "): " + gbuf::FormatFixed(static_cast<double>(n) * hp * hp, 1) + " mm² of tip positions");
    }
    std::vector<std::unique_ptr<gbuf::Mask>> masks;  // combined masks the strategies point at
    auto withBoundary = [&](const gbuf::Mask* m) -> const gbuf::Mask* {
      if (!bounded) return m;
      if (!m) return &tipMask;
      auto c = std::make_unique<gbuf::Mask>(m->Clone());
      for (size_t k = 0; k < c->values().size(); ++k) c->values()[k] &= tipMask.values()[k];
      masks.push_back(std::move(c));
      return masks.back().get();
    };
    // The deepest the tip goes: the stock's floor, or a pocket's z or break-through below it (a
    // pocket of through holes cut into the spoilboard, so no skin is left at the floor and a
    // ball's or bull's full diameter reaches below it). The CL model's floor follows it: where
    // the tool touches nothing, its tip may go that deep.
    const double opFloorZ = op.strategy != Strategy::kPocket ? sz0 : !std::isnan(op.zMm) ? op.zMm : sz0 - std::max(0.0, op.breakthroughMm);
    cam::ClSource src;
    src.floorZ = std::min(sz0, opFloorZ);
    src.topZ = bb.max.z();
    if (kind == cam::ClKind::kExact) {
      src.mesh = exactMesh.mesh;
      src.meshDeltaMm = exactMesh.delta;
    }
    if (conservative) src.depthHi = &P.gb.depthHi;
    src.depth = &P.gb.depth;
    auto made = cam::MakeToolClModel(src, kind, tool, cut, raise);
    if (!made) return fail(made.status());
    auto tm = std::make_unique<cam::ToolClModel>(std::move(made).value());
    oo.clKind = tm->model().kind();
    oo.clBound = tm->model().bound();
    if (kind == cam::ClKind::kSampled)
      oo.notes.push_back("CL point-sampled at " + gbuf::FormatFixed(hp, 4) + " mm: it may gouge between samples; the verification measures it");
    if (kind == cam::ClKind::kExact && exactMesh.delta > 0)
      oo.notes.push_back("exact CL on a mesh of the CSG part (" + std::to_string(exactMesh.mesh->triangles.size()) + " triangles at " +
                         gbuf::FormatFixed(job.exactFn, 0) + " fragments per circle), the tool held its tessellation bound " +
                         gbuf::FormatFixed(exactMesh.delta, 4) + " mm off it");
    if (tm->holderRing) oo.notes.push_back("the holder is kept off the part (reach " + gbuf::FormatFixed(tool.reachMm, 2) + " mm)");
    if (tm->shankRing) oo.notes.push_back("the shank is kept off the part (wider than the cutter)");
    // What carries the cutter must not enter the stock the earlier operations left either (the
    // part model knows the part only): where the tool could reach deeper than its flutes below
    // the stock's top (a through hole under uncut stock), a shank wider than the cutter and the
    // holder as flat rings on the current stock, widened by a verification pixel's half
    // diagonal (the stock is known at pixel centres), lifted by the flute length and the reach.
    // A shank as wide as the cutter continues its cylinder: what it meets — the stock a wall's
    // allowance leaves above the flutes — the verification reports move by move; a tool whose
    // flutes are shorter than the walls it finishes wants a neck, as samples/bracket and
    // samples/mould use. (A ring on the stock before the operation would hold such a tool off
    // every wall an earlier tool left cusps on, though its flutes clear them level by level.)
    double stockTopNow = sz0;
    for (double v : stock.values())
      if (v != gbuf::kNoHit) stockTopNow = std::max(stockTopNow, v);
    std::vector<std::unique_ptr<cam::ClModel>> stockRings;
    std::vector<const cam::ClModel*> withStock{&tm->model()};
    const double hd = out.verifyGrid.h * std::sqrt(0.5);
    auto stockRing = [&](double radius, double lift) {
      stockRings.push_back(std::make_unique<cam::DepthClModel>(stock, cam::Profile::Flat(radius), sz0, cam::ClKind::kCertified, hd));
      stockRings.push_back(std::make_unique<cam::LiftedClModel>(*stockRings.back(), lift));
      withStock.push_back(stockRings.back().get());
    };
    if (tool.HasShank() && tool.shankRadius() > tool.radius() && stockTopNow - sz0 > tool.fluteLengthMm)
      stockRing(tool.shankRadius(), tool.fluteLengthMm);
    if (tool.HasHolder() && stockTopNow - sz0 > tool.reachMm) stockRing(0.5 * tool.holderDiameterMm, tool.reachMm);
    const cam::MaxClModel clWithStock(withStock);
    const cam::ClModel& cl = stockRings.empty() ? tm->model() : static_cast<const cam::ClModel&>(clWithStock);
    if (!stockRings.empty())
      oo.notes.push_back("the tool can reach deeper than its flutes below the stock: its " + std::string(stockRings.size() > 2 ? "shank and holder" : "holder or shank") +
                         " kept out of the stock the earlier operations left");

    cam::PassSampling ps;
    ps.pitchMm = hp;
    ps.minPitchMm = hp / 8;
    ps.chordTolMm = checkTolMm;
    ps.simplifyTolMm = job.simplifyTolMm;
    std::vector<cam::Run> runs;
    auto add = [&](gbuf::Expected<std::vector<cam::Run>> r, int groupOffset) -> Status {
      if (!r) return r.status();
      for (auto& x : *r) {
        x.group += groupOffset;
        runs.push_back(std::move(x));
      }
      return {};
    };
    gbuf::Raster<double> clMap;
    const gbuf::Mask* mapWhere = nullptr;  // rest: the CL map only where the operation may cut
    gbuf::Mask mapMask;
    auto needMap = [&] {
      if (clMap.empty()) clMap = timed("cl_map", [&] { return cl.Map(grid, mapWhere); });
    };
    auto raster = [&](const gbuf::Mask* mask, int group) -> Status {
      cam::RasterParams rp;
      rp.region = region;
      rp.angleDeg = op.angleDeg;
      rp.stepoverMm = op.stepoverMm;
      rp.zigzag = op.zigzag;
      rp.climb = op.climb;
      rp.sampling = ps;
      rp.mask = withBoundary(mask);
      if (op.scallopMm > 0) {
        rp.scallopMm = op.scallopMm;
        // With a steep/shallow split the waterline takes the steep areas: the raster holds the
        // scallop on faces up to 10° beyond the split (its overlap), else up to 80°.
        if (mask) rp.scallopMaxSlopeDeg = std::min(80.0, op.steepAngleDeg + 10);
        rp.scallopRadiusMm = tool.kind == cam::CutterKind::kBull ? tool.cornerRadiusMm : tool.radius();
        rp.slope = &P.slope;
      }
      // Passes along X read their samples off the CL map (the exact inverse offset).
      if (std::fmod(op.angleDeg, 360.0) == 0 && kind == cam::ClKind::kExact) {
        needMap();
        rp.clMap = &clMap;
      }
      return add(timed("toolpath", [&] { return cam::RasterPasses(cl, rp, &oo.raster); }), group);
    };
    auto waterline = [&](const gbuf::Mask* mask, int group) -> Status {
      needMap();
      cam::WaterlineParams wp;
      wp.region = region;
      wp.topZ = bb.max.z();
      wp.bottomZ = bb.min.z();
      wp.stepdownMm = op.stepdownMm;
      wp.climb = op.climb;
      wp.chordTolMm = checkTolMm;
      wp.floorStepoverMm = op.floors ? op.stepoverMm : 0;
      // The part's top is a flat too, at most the CL model's bound above it.
      if (std::isfinite(oo.clBound.aboveMm)) wp.flatAboveTopMm = std::max(wp.flatAboveTopMm, oo.clBound.aboveMm + 1e-3);
      wp.mask = withBoundary(mask);
      wp.minLoopMm = 2 * hp;
      return add(timed("toolpath", [&] { return cam::Waterline(cl, clMap, wp, &oo.waterline); }), group);
    };
    // Steep and shallow areas of the part, widened by the overlap (steep also by the tool
    // radius: the tip stands that far from the wall it touches).
    auto split = [&](const gbuf::Mask* within, gbuf::Mask& shallow, gbuf::Mask& steep) {
      gbuf::Mask sh(grid, 0), stp(grid, 0);
      for (size_t k = 0; k < sh.values().size(); ++k) {
        const double a = P.slope.values()[k];
        sh.values()[k] = std::isnan(a) || a <= op.steepAngleDeg;
        stp.values()[k] = !std::isnan(a) && a > op.steepAngleDeg;
      }
      shallow = gbuf::DilateDisc(sh, op.overlapMm);
      steep = gbuf::DilateDisc(stp, op.overlapMm + tool.radius());
      if (within)
        for (size_t k = 0; k < sh.values().size(); ++k) {
          shallow.values()[k] &= within->values()[k];
          steep.values()[k] &= within->values()[k];
        }
    };
    // The CL map closed (+inf) outside the boundary, for z-level clearing.
    gbuf::Raster<double> closedMap;
    auto closedOutside = [&]() -> const gbuf::Raster<double>& {
      closedMap = clMap.Clone();
      for (size_t k = 0; k < closedMap.values().size(); ++k)
        if (!tipMask.values()[k]) closedMap.values()[k] = std::numeric_limits<double>::infinity();
      return closedMap;
    };
    std::optional<toolpath::Toolpath> direct;  // drilling: the cycles, not linked runs
    Status madeRuns;
    switch (op.strategy) {
      case Strategy::kRaster: madeRuns = raster(nullptr, 0); break;
      case Strategy::kWaterline: madeRuns = waterline(nullptr, 0); break;
      case Strategy::kSteepShallow: {
        // The steep walls first, level by level from the top (the flutes clear what the roughing
        // left on a wall before the shank comes down beside it), then the shallow areas.
        gbuf::Mask shallow, steep;
        split(nullptr, shallow, steep);
        madeRuns = waterline(&steep, 0);
        if (madeRuns.ok()) madeRuns = raster(&shallow, 1);
        break;
      }
      case Strategy::kRoughing:
      case Strategy::kPocket: {
        // Z-level clearing. A pocket clears inside its boundary (the CL map closed, +inf, where the
        // boundary keeps the tool out, so every level's free region lies within it) down to its z.
        needMap();
        cam::RoughingParams rp;
        // The tip may stand beyond the stock by almost the tool radius, so the flank clears the
        // stock's outer edges (the CL grid reaches Rmax + 2h beyond it).
        const double grow = tool.radius() - 0.5 * hp;
        rp.region = {sx0 - grow, sy0 - grow, sx1 + grow, sy1 + grow};
        rp.topZ = stockTopNow;
        rp.bottomZ = opFloorZ;
        if (op.strategy == Strategy::kPocket && !(rp.topZ > rp.bottomZ))
          return fail(Status(ErrorCode::kEmptyRegion, "pocket: the stock's top is not above its depth z"));
        rp.stepdownMm = op.stepdownMm;
        rp.stepoverMm = op.stepoverMm;
        rp.climb = op.climb;
        rp.entry = op.entry;
        rp.rampAngleDeg = op.rampAngleDeg;
        rp.helixRadiusMm = op.helixRadiusMm;
        rp.toolPlunges = op.toolPlunges;
        rp.toolRadiusMm = tool.radius();
        rp.chordTolMm = checkTolMm;
        rp.stock = &stock;
        madeRuns = add(timed("toolpath", [&] { return cam::Roughing(cl, bounded ? closedOutside() : clMap, rp, &oo.roughing); }), 0);
        break;
      }
      case Strategy::kFacing: {
        // Zig-zag passes at each level from the stock's top down to the face, on the part's CL
        // raised to the level (max(part, plane): the passes ride over what stands above the face).
        needMap();
        const double faceZ = std::isnan(op.zMm) ? bb.max.z() : op.zMm;
        if (!(stockTopNow > faceZ + 1e-6)) return fail(Status(ErrorCode::kEmptyRegion, "facing: no stock above the face z " + gbuf::FormatFixed(faceZ, 4)));
        std::vector<double> levels;
        for (double z = stockTopNow - op.stepdownMm; z > faceZ + 1e-6; z -= op.stepdownMm) levels.push_back(z);
        levels.push_back(faceZ);
        const gbuf::Raster<double> partMap = clMap.Clone();
        int group = 0;
        for (double z : levels) {
          const cam::PlaneClModel plane(z);
          const cam::MaxClModel both({&cl, &plane});
          gbuf::Raster<double> levelMap = partMap.Clone();
          for (double& v : levelMap.values()) v = std::max(v, z);
          cam::RasterParams rp;
          const double grow = tool.radius() - 0.5 * hp;
          rp.region = {sx0 - grow, sy0 - grow, sx1 + grow, sy1 + grow};
          rp.angleDeg = op.angleDeg;
          rp.stepoverMm = op.stepoverMm;
          rp.zigzag = op.zigzag;
          rp.climb = op.climb;
          rp.sampling = ps;
          rp.mask = withBoundary(nullptr);
          if (std::fmod(op.angleDeg, 360.0) == 0) rp.clMap = &levelMap;
          madeRuns = add(timed("toolpath", [&] { return cam::RasterPasses(both, rp, &oo.raster); }), group++);
          if (!madeRuns.ok()) break;
          clMap = std::move(levelMap);  // the last level's map: the flats the facing claims
        }
        break;
      }
      case Strategy::kContour: {
        // The waterline of the part's CL map outside (or inside) the part's silhouette, level by
        // level from the stock's top down to the depth, tabs lifted on the levels below their top.
        needMap();
        const double depthZ = std::isnan(op.zMm) ? sz0 : op.zMm;
        if (!(stockTopNow > depthZ)) return fail(Status(ErrorCode::kEmptyRegion, "contour: the stock's top is not above its depth z"));
        const gbuf::Mask sil = cam::FillEnclosed(cam::Silhouette(P.gb.depth));
        auto m = std::make_unique<gbuf::Mask>(grid, 0);
        if (op.side == "outside") {
          const gbuf::Mask near = gbuf::DilateDisc(sil, 0.5 * tool.radius());
          for (size_t k = 0; k < m->values().size(); ++k) m->values()[k] = !near.values()[k];
        } else {
          *m = gbuf::ErodeDisc(sil, 0.5 * tool.radius());
        }
        masks.push_back(std::move(m));
        cam::WaterlineParams wp;
        wp.region = region;
        const double grow = tool.radius() - 0.5 * hp;
        wp.region = {sx0 - grow, sy0 - grow, sx1 + grow, sy1 + grow};
        wp.topZ = stockTopNow;
        wp.bottomZ = depthZ;
        wp.stepdownMm = op.stepdownMm;
        wp.climb = op.climb;
        wp.chordTolMm = checkTolMm;
        wp.floorStepoverMm = 0;
        wp.mask = withBoundary(masks.back().get());
        wp.minLoopMm = 2 * hp;
        std::vector<cam::Run> rs;
        auto w = timed("toolpath", [&] { return cam::Waterline(cl, clMap, wp, &oo.waterline); });
        if (!w) return fail(w.status());
        rs = std::move(*w);
        if (op.tabs > 0) {
          cam::TabParams tp;
          tp.count = op.tabs;
          tp.widthMm = op.tabWidthMm;
          tp.topZ = depthZ + op.tabHeightMm;
          tp.toolRadiusMm = tool.radius();
          oo.tabCentres = cam::AddTabs(rs, tp);
          oo.notes.push_back(std::to_string(oo.tabCentres.size()) + " tabs, " + gbuf::FormatFixed(op.tabWidthMm, 2) + " mm wide, " +
                             gbuf::FormatFixed(op.tabHeightMm, 2) + " mm high");
        }
        cam::AddLeads(rs, cl, op.leadRadiusMm, checkTolMm);
        madeRuns = add(std::move(rs), 0);
        break;
      }
      case Strategy::kChamfer: {
        // One waterline of the V cutter's CL map: the tip (chamfer_width + extra_depth)/tan(half
        // angle) below the edge, where the flank lies on the chamfer face the part carries.
        needMap();
        const double edgeZ = std::isnan(op.edgeZMm) ? bb.max.z() : op.edgeZMm;
        const double tanHalf = std::tan(0.5 * tool.angleDeg * M_PI / 180);
        const double level = edgeZ - (op.chamferWidthMm + op.extraDepthMm) / tanHalf;
        if (tool.radius() <= op.chamferWidthMm + op.extraDepthMm)
          return fail(Status(ErrorCode::kInvalidArgument, "chamfer: the V tool's radius must exceed chamfer_width + extra_depth"));
        cam::WaterlineParams wp;
        wp.region = region;
        wp.topZ = level + 1;
        wp.bottomZ = level;
        wp.stepdownMm = 10;
        wp.climb = op.climb;
        wp.chordTolMm = checkTolMm;
        wp.floorStepoverMm = 0;
        wp.mask = withBoundary(nullptr);
        wp.minLoopMm = 2 * hp;
        madeRuns = add(timed("toolpath", [&] { return cam::Waterline(cl, clMap, wp, &oo.waterline); }), 0);
        break;
      }
      case Strategy::kEngrave: {
        std::vector<Eigen::Vector2d> pl;
        for (const auto& q : op.path) pl.emplace_back(q[0], q[1]);
        auto r = cam::EngraveRun(P.gb.depth, pl, op.zMm, 0.5 * hp);
        if (!r) return fail(r.status());
        std::vector<cam::Run> rs{std::move(*r)};
        madeRuns = add(std::move(rs), 0);
        break;
      }
      case Strategy::kDrill: {
        // Holes found in the part's G-buffer (regions of no-part pixels the part encloses that
        // fit a circle), those of the diameters this drill takes and inside the boundary.
        cam::HoleSearch hs;
        hs.minDiameterMm = op.holeMinMm;
        hs.maxDiameterMm = op.holeMaxMm;
        std::vector<Eigen::Vector3d> targets;
        for (const cam::Hole& hl : cam::FindHoles(P.gb.depth, hs)) {
          if (bounded) {
            const int i = static_cast<int>(std::floor((hl.x - grid.x0) / grid.h)), j = static_cast<int>(std::floor((hl.y - grid.y0) / grid.h));
            if (!grid.contains(i, j) || !tipMask.at(i, j)) continue;
          }
          const double bottom = op.drillCycle == cam::DrillKind::kSpot ? hl.topZ - op.spotDepthMm : sz0 - op.breakthroughMm;
          targets.emplace_back(hl.x, hl.y, bottom);
          oo.holes.push_back(hl);
          oo.notes.push_back("hole at (" + gbuf::FormatFixed(hl.x, 3) + ", " + gbuf::FormatFixed(hl.y, 3) + ") diameter " +
                             gbuf::FormatFixed(hl.diameterMm, 3) + " mm (round within " + gbuf::FormatFixed(hl.roundnessMm, 3) + "), top z " +
                             gbuf::FormatFixed(hl.topZ, 3) + ": " + cam::DrillKindName(op.drillCycle) + " to z " + gbuf::FormatFixed(targets.back().z(), 3));
        }
        if (targets.empty())
          return fail(Status(ErrorCode::kEmptyRegion, "no through hole of diameter " + gbuf::FormatFixed(op.holeMinMm, 3) + " .. " +
                                                          gbuf::FormatFixed(op.holeMaxMm, 3) + " mm found in the part (" +
                                                          std::to_string(out.holes.size()) + " holes of any size)"));
        cam::DrillParams dp;
        dp.kind = op.drillCycle;
        dp.safeZ = out.safeZ;
        dp.retractZ = stockTopNow + 1;
        dp.feedMmPerMin = op.plunge;
        dp.peckMm = op.peckMm;
        dp.dwellS = op.dwellS;
        dp.spindleRpm = op.rpm;
        dp.toolNumber = op.toolNumber;
        dp.toolDescription = tool.Spec();
        dp.comments = {"operation " + std::to_string(oi + 1) + ": " + op.name + " (drill, " + cam::DrillKindName(op.drillCycle) + "), " + tool.Spec()};
        auto d = cam::DrillProgram(targets, dp);
        if (!d) return fail(d.status());
        direct = std::move(*d);
        madeRuns = {};
        break;
      }
      case Strategy::kRest: {
        // What the earlier operations left: material more than `threshold` above the part,
        // closed over pinholes, widened by this tool's radius (the tip stands off the contact).
        const gbuf::Mask rest = cam::RestRegion(stock, out.partDepth, op.restThresholdMm, 2 * hv);
        for (uint8_t v : rest.values()) oo.restPixels += v;
        const gbuf::Mask tip = cam::ResampleMask(gbuf::DilateDisc(rest, tool.radius() + 2 * hp), grid);
        mapMask = gbuf::DilateDisc(tip, 3 * hp);
        mapWhere = &mapMask;
        gbuf::Mask shallow, steep;
        split(&tip, shallow, steep);
        madeRuns = waterline(&steep, 0);
        if (madeRuns.ok()) madeRuns = raster(&shallow, 1);
        if (madeRuns.ok() && op.pencil) {
          needMap();
          cam::PencilParams pp;
          pp.region = region;
          pp.minKinkDeg = op.pencilKinkDeg;
          pp.chordTolMm = checkTolMm;
          pp.mask = &tip;
          madeRuns = add(timed("toolpath", [&] { return cam::Pencil(cl, clMap, pp, &oo.pencil); }), 1000000);
        }
        break;
      }
      case Strategy::kPencil: {
        needMap();
        cam::PencilParams pp;
        pp.region = region;
        pp.minKinkDeg = op.pencilKinkDeg;
        pp.chordTolMm = checkTolMm;
        madeRuns = add(timed("toolpath", [&] { return cam::Pencil(cl, clMap, pp, &oo.pencil); }), 0);
        break;
      }
    }
    if (!madeRuns.ok()) return fail(madeRuns);

    // The flats the operation claims and the most it left on them (OperationResult::flatPixels).
    auto checkFlats = [&](const gbuf::Raster<double>& dev) {
      const bool claims = op.strategy == Strategy::kRaster || op.strategy == Strategy::kSteepShallow ||
                          op.strategy == Strategy::kRoughing || (op.strategy == Strategy::kWaterline && op.floors) ||
                          op.strategy == Strategy::kFacing || op.strategy == Strategy::kPocket;
      // Every operation whose tool could stand on a flat tells the job's verdict what it would
      // allow there (issue 24: a flat no operation cut fails the job); drilling, chamfering and
      // engraving stand on no flat.
      if (op.strategy == Strategy::kDrill || op.strategy == Strategy::kChamfer || op.strategy == Strategy::kEngrave) return;
      if (kind == cam::ClKind::kSampled || !std::isfinite(oo.clBound.aboveMm)) return;
      // The cusp a step-over s leaves on a flat: the corner arc's, beyond the flat bottom's width.
      const double R = tool.radius();
      double rc = 0;
      if (tool.kind == cam::CutterKind::kBall) rc = R;
      else if (tool.kind == cam::CutterKind::kBull) rc = tool.cornerRadiusMm;
      else if (tool.kind != cam::CutterKind::kFlat) return;
      // Rings (roughing, waterline floors) are offsets of the free region: where it has a concave
      // corner, successive rings lie up to step / sin(θ/2) apart along its bisector (√2 × at
      // 90°); twice the step covers corners down to 60°. Raster passes are the step apart.
      const bool rings = op.strategy != Strategy::kRaster && op.strategy != Strategy::kSteepShallow && op.strategy != Strategy::kFacing;
      const double step = rings ? 2 * op.stepoverMm + hp : op.stepoverMm;
      double cusp = cam::ScallopHeight(rc, std::max(0.0, step - 2 * (R - rc)), 0);
      if (op.scallopMm > 0 && !rough) cusp = std::min(cusp, op.scallopMm);
      const double allowance = rough && !roughBall ? op.stockToLeaveAxialMm : op.stockToLeaveMm;
      const double above = oo.clBound.aboveMm + 1e-3;
      oo.flatAllowedMm = allowance + cusp + job.chordTolMm + job.simplifyTolMm + job.arcTolMm + above;
      needMap();
      const gbuf::Grid& vg = dev.grid();
      gbuf::Mask flat(vg, 0);
      for (int j = 0; j < vg.ny; ++j)
        for (int i = 0; i < vg.nx; ++i) {
          const double a = slopeV.at(i, j), d = dev.at(i, j), zp = out.partDepth.at(i, j);
          if (std::isnan(d) || std::isnan(a) || a > 0.5 || zp == gbuf::kNoHit) continue;
          // The CL samples of the cell around the pixel: all on the face (plus the allowance).
          const double u = (vg.cx(i) - grid.x0) / grid.h - 0.5, v = (vg.cy(j) - grid.y0) / grid.h - 0.5;
          const int i0 = static_cast<int>(std::floor(u)), j0 = static_cast<int>(std::floor(v));
          bool on = true;
          for (int dj = 0; dj <= 1 && on; ++dj)
            for (int di = 0; di <= 1 && on; ++di)
              on = grid.contains(i0 + di, j0 + dj) && clMap.at(i0 + di, j0 + dj) <= zp + allowance + above;
          flat.at(i, j) = on;
        }
      // At least 1 mm across (the flat levels need 1 mm² of area), the tool's rim off its edges.
      const gbuf::Mask core = gbuf::ErodeDisc(flat, std::max(0.5, 2 * vg.h));
      for (size_t k = 0; k < core.values().size(); ++k)
        if (core.values()[k] && flat.values()[k]) jobAllowed.values()[k] = std::min(jobAllowed.values()[k], oo.flatAllowedMm);
      if (!claims) return;
      // The operation claims the flats within its boundary only.
      const gbuf::Mask inside = bounded ? cam::ResampleMask(tipMask, vg) : gbuf::Mask();
      for (int j = 0; j < vg.ny; ++j)
        for (int i = 0; i < vg.nx; ++i) {
          if (!core.at(i, j) || !flat.at(i, j)) continue;
          if (bounded && !inside.at(i, j)) continue;
          ++oo.flatPixels;
          const double d = dev.at(i, j);
          if (d > oo.flatMaxLeftoverMm) oo.flatMaxLeftoverMm = d, oo.flatX = vg.cx(i), oo.flatY = vg.cy(j);
        }
    };

    // What a 2-D operation claims (OperationResult::claimPixels), measured on the verification stock.
    auto checkClaims = [&](const gbuf::Raster<double>& dev) {
      const gbuf::Grid& vg = dev.grid();
      const double tolSum = job.chordTolMm + job.simplifyTolMm + job.arcTolMm + 1e-3 +
                            (std::isfinite(oo.clBound.aboveMm) ? oo.clBound.aboveMm : 0);
      auto claim = [&](int i, int j, double left) {
        ++oo.claimPixels;
        if (left > oo.claimMaxLeftoverMm || oo.claimPixels == 1) oo.claimMaxLeftoverMm = left, oo.claimX = vg.cx(i), oo.claimY = vg.cy(j);
      };
      const gbuf::Mask inside = bounded ? cam::ResampleMask(gbuf::DilateDisc(tipMask, tool.radius()), vg) : gbuf::Mask();
      if (op.strategy == Strategy::kContour && op.side == "outside") {
        // The band around the part that the tool sweeps down to the depth: from two pixels off the
        // silhouette to two pixels short of the tool's far side, away from the tabs.
        const double depthZ = std::isnan(op.zMm) ? sz0 : op.zMm;
        oo.claimWhat = "the band around the part";
        oo.claimAllowedMm = op.stockToLeaveAxialMm + tolSum;
        const gbuf::Raster<double> dist = gbuf::DistanceToOutside(
            [&] {
              gbuf::Mask m = cam::FillEnclosed(cam::Silhouette(out.partDepth));
              for (auto& v : m.values()) v = !v;
              return m;
            }(),
            false);
        const double tabReach = 0.5 * op.tabWidthMm + 2 * tool.radius();
        for (int j = 0; j < vg.ny; ++j)
          for (int i = 0; i < vg.nx; ++i) {
            const double d = dist.at(i, j);
            if (!(d >= 2 * vg.h && d <= tool.diameterMm - 2 * vg.h) || stock.at(i, j) == gbuf::kNoHit) continue;
            if (bounded && !inside.at(i, j)) continue;
            bool nearTab = false;
            for (const auto& c : oo.tabCentres) nearTab |= std::hypot(vg.cx(i) - c.x(), vg.cy(j) - c.y()) < tabReach;
            if (nearTab) continue;
            claim(i, j, std::max(0.0, stock.at(i, j) - depthZ));
          }
      } else if (op.strategy == Strategy::kDrill && op.drillCycle != cam::DrillKind::kSpot) {
        oo.claimWhat = "a drilled hole";
        oo.claimAllowedMm = job.leaveToleranceMm >= 0 ? job.leaveToleranceMm : 0.05;
        for (const cam::Hole& hl : oo.holes) {
          const double r = std::min(0.5 * hl.diameterMm, tool.radius()) - 1.5 * vg.h;
          for (int j = 0; j < vg.ny; ++j)
            for (int i = 0; i < vg.nx; ++i)
              if (std::hypot(vg.cx(i) - hl.x, vg.cy(j) - hl.y) <= r && stock.at(i, j) != gbuf::kNoHit) claim(i, j, std::max(0.0, stock.at(i, j) - sz0));
        }
      } else if (op.strategy == Strategy::kChamfer) {
        // The chamfer faces: slope within 3° of the V's flank, between the chamfer's foot and the
        // edge (a pixel in from each), where the tool went.
        const double edgeZ = std::isnan(op.edgeZMm) ? bb.max.z() : op.edgeZMm;
        const double flank = 90 - 0.5 * tool.angleDeg, tanHalf = std::tan(0.5 * tool.angleDeg * M_PI / 180);
        oo.claimWhat = "the chamfer faces";
        oo.claimAllowedMm = op.stockToLeaveMm + tolSum;
        for (int j = 0; j < vg.ny; ++j)
          for (int i = 0; i < vg.nx; ++i) {
            const double zp = out.partDepth.at(i, j), a = slopeV.at(i, j);
            if (zp == gbuf::kNoHit || std::isnan(a) || std::abs(a - flank) > 3) continue;
            if (!(zp > edgeZ - op.chamferWidthMm / tanHalf + vg.h && zp < edgeZ - vg.h)) continue;
            if (bounded && !inside.at(i, j)) continue;
            if (!std::isnan(dev.at(i, j))) claim(i, j, std::max(0.0, dev.at(i, j)));
          }
      } else if (op.strategy == Strategy::kEngrave) {
        // The groove's bottom: within a third of the tool radius of the path, cut to the depth.
        std::vector<Eigen::Vector2d> pl;
        for (const auto& q : op.path) pl.emplace_back(q[0], q[1]);
        oo.claimWhat = "the engraved groove";
        oo.claimAllowedMm = tolSum;
        const double halfW = tool.kind == cam::CutterKind::kVee ? 0 : tool.radius() / 3;
        for (int j = 0; j < vg.ny; ++j)
          for (int i = 0; i < vg.nx; ++i) {
            const double zp = out.partDepth.at(i, j);
            if (zp == gbuf::kNoHit || stock.at(i, j) == gbuf::kNoHit) continue;
            const double d = cam::PolylineDistance(pl, vg.cx(i), vg.cy(j));
            if (d > std::max(halfW, 0.75 * vg.h)) continue;
            // The groove's bottom at the tool's centre line: the surface minus the depth, plus the
            // profile's height at this distance (0 on a flat's bottom).
            claim(i, j, std::max(0.0, stock.at(i, j) - (zp - op.zMm + tool.profile.Height(d))));
          }
      }
    };

    // Deviation after this operation: statistics, the map; for rest operations, how the region
    // the earlier operations left thick (> 0.5 mm) came out.
    auto measure = [&]() {
      gbuf::Raster<double> dev;
      // Holes at the floor (the spoilboard below it compares as the floor); engraved grooves out.
      gbuf::Raster<double> machined = stock.Clone();
      for (size_t k = 0; k < machined.values().size(); ++k) {
        double& v = machined.values()[k];
        if (holeMaskV.values()[k] && v != gbuf::kNoHit) v = std::max(v, sz0);
        if (excludedV.values()[k]) v = gbuf::kNoHit;
      }
      oo.deviation = cam::MeasureDeviation(machined, partForDev, vregion, out.gougeTolMm, &dev);
      checkClaims(dev);
      // What the operation was to achieve on the flats it claims (see OperationResult).
      checkFlats(dev);
      oo.deviationRangeMm = std::max({-oo.deviation.maxGougeMm, oo.deviation.p95LeftoverMm, 0.005});
      if (op.strategy == Strategy::kRest && !prevDev.empty()) {
        // Along the surface normal: the vertical deviation × cos slope, or against a wall the
        // horizontal distance to the nearest pixel where the part stands as high as the stock
        // there (an upper bound of the leftover's thickness: the wall is no farther).
        const gbuf::Grid& vg = dev.grid();
        std::vector<double> normal;
        for (int j = 0; j < dev.ny(); ++j)
          for (int i = 0; i < dev.nx(); ++i) {
            const double b = prevDev.at(i, j), a = dev.at(i, j);
            if (!(b > 0.5) || std::isnan(a)) continue;
            double a0 = slopeV.at(i, j);
            if (std::isnan(a0)) a0 = 0;
            double n = std::max(0.0, a) * std::cos(a0 * M_PI / 180);
            if (n > 0.5 * kRestTargetMm) {
              // Probed only where a pixel within n (plus one) stands that high: else no wall is
              // near enough to matter and n stands.
              const double slab = 0.25 * kRestTargetMm, z = stock.at(i, j) - slab;
              const int w = static_cast<int>(std::ceil(n / vg.h)) + 1;
              bool near = false;
              for (int jj = std::max(0, j - w); jj <= std::min(dev.ny() - 1, j + w) && !near; ++jj)
                for (int ii = std::max(0, i - w); ii <= std::min(dev.nx() - 1, i + w) && !near; ++ii)
                  near = out.partDepth.at(ii, jj) >= z;
              if (near) {
                if (!probe) probe = std::make_unique<PartTopProbe>(job.part);
                n = std::min(n, std::max(slab, WallDistance(*probe, vg.cx(i), vg.cy(j), z, n)));
              }
            }
            normal.push_back(n);
            oo.restAfterMaxVerticalMm = std::max(oo.restAfterMaxVerticalMm, a);
          }
        oo.restThickPixels = static_cast<int64_t>(normal.size());
        if (!normal.empty()) {
          std::sort(normal.begin(), normal.end());
          oo.restAfterMaxNormalMm = normal.back();
          oo.restAfterP99NormalMm = normal[static_cast<size_t>(0.99 * static_cast<double>(normal.size() - 1))];
        }
      }
      if (job.deviationNormal) {
        // 8 pixels: exact for deviations up to 8 pitches, an upper bound (counted) beyond.
        out.deviationNormal = NormalDeviation(dev, stock, out.partDepth, 8, &oo.normal);
      }
      prevDev = dev.Clone();
      out.deviation = dev.Clone();
      out.deviationRangeMm = oo.deviationRangeMm;
      if (opt.keepMaps) {
        oo.deviationMap = std::move(dev);
        oo.stockAfter = stock.Clone();
      }
      // The verdict: a gouge beyond the tolerance fails the operation, and so does a collision,
      // and so does material left on a flat the operation claims beyond what it allows.
      if (oo.flatPixels > 0 && oo.flatMaxLeftoverMm > oo.flatAllowedMm)
        oo.verdict.why.push_back("flats left " + gbuf::FormatFixed(oo.flatMaxLeftoverMm, 4) + " mm at (" + gbuf::FormatFixed(oo.flatX, 3) + ", " +
                                 gbuf::FormatFixed(oo.flatY, 3) + "), more than the " + gbuf::FormatFixed(oo.flatAllowedMm, 4) +
                                 " mm the operation allows there (allowance, cusp, tolerances)");
      if (oo.claimPixels > 0 && oo.claimMaxLeftoverMm > oo.claimAllowedMm)
        oo.verdict.why.push_back(oo.claimWhat + " left " + gbuf::FormatFixed(oo.claimMaxLeftoverMm, 4) + " mm at (" + gbuf::FormatFixed(oo.claimX, 3) +
                                 ", " + gbuf::FormatFixed(oo.claimY, 3) + "), more than the " + gbuf::FormatFixed(oo.claimAllowedMm, 4) +
                                 " mm the operation allows there");
      if (oo.deviation.gougePixels > 0)
        oo.verdict.why.push_back("gouge: " + gbuf::FormatFixed(-oo.deviation.maxGougeMm, 6) + " mm below the part at (" +
                                 gbuf::FormatFixed(oo.deviation.gougeX, 3) + ", " + gbuf::FormatFixed(oo.deviation.gougeY, 3) +
                                 "), beyond the tolerance " + gbuf::FormatFixed(out.gougeTolMm, 6) + " mm");
      // Collisions by kind: how many moves, and the deepest.
      std::map<int, std::pair<int64_t, const cam::Collision*>> byKind;
      for (const auto& c : oo.collisions) {
        auto& e = byKind[static_cast<int>(c.kind)];
        ++e.first;
        if (!e.second || c.depthMm > e.second->depthMm) e.second = &c;
      }
      for (const auto& [k, e] : byKind) {
        const cam::Collision& c = *e.second;
        oo.verdict.why.push_back(std::string(cam::CollisionKindName(c.kind)) + " collision in " + std::to_string(e.first) +
                                 " move" + (e.first > 1 ? "s" : "") + ", deepest " + gbuf::FormatFixed(c.depthMm, 4) + " mm at move " +
                                 std::to_string(c.move) + " (" + gbuf::FormatFixed(c.x, 3) + ", " + gbuf::FormatFixed(c.y, 3) + ")");
      }
      oo.verdict.passed = oo.verdict.why.empty();
    };

    size_t cuts = direct ? 1 : 0;
    for (const auto& r : runs) cuts += r.pts.size() >= 2;
    if (op.strategy == Strategy::kEngrave) {
      // The groove is cut below the part on purpose: its band (the tool's radius and a pixel around
      // the path) leaves the deviation of this and every later operation.
      std::vector<Eigen::Vector2d> pl;
      for (const auto& q : op.path) pl.emplace_back(q[0], q[1]);
      const gbuf::Grid& vg = out.verifyGrid;
      for (int j = 0; j < vg.ny; ++j)
        for (int i = 0; i < vg.nx; ++i)
          if (cam::PolylineDistance(pl, vg.cx(i), vg.cy(j)) <= tool.radius() + 2 * vg.h) excludedV.at(i, j) = 1;
    }
    if (cuts == 0) {
      if (op.strategy != Strategy::kRest && op.strategy != Strategy::kPencil)
        return fail(Status(ErrorCode::kEmptyRegion, std::string("the ") + StrategyName(op.strategy) + " makes no cut: nothing of the part lies in its region"));
      // Rest and pencil may legitimately find nothing left: say so, write no program.
      oo.notes.push_back(op.strategy == Strategy::kRest ? "nothing left above the threshold: no cut" : "no crease found: no cut");
      oo.noCut = true;
      measure();
      out.ops.push_back(std::move(oo));
      progress(what, true, opClock.Seconds());
      continue;
    }
    cam::LinkParams lp;
    lp.safeZ = out.safeZ;
    lp.retractClearanceMm = job.setup.retractMm;
    lp.feedMmPerMin = op.feed;
    lp.plungeMmPerMin = op.plunge;
    lp.spindleRpm = op.rpm;
    lp.toolNumber = op.toolNumber;
    lp.toolDescription = tool.Spec();
    lp.chordTolMm = checkTolMm;
    lp.stock = &stock;
    lp.profile = tool.profile;
    lp.stayDownMaxMm = rough ? 4 * op.stepoverMm + tool.diameterMm : std::max(2 * op.stepoverMm, 4 * hp) + 1;
    lp.stayDownMaxCutMm = rough ? 0.05 : std::max(0.05, op.stockToLeaveMm + 0.05);
    // Finishing after roughing: a link may cut what the roughing left (its allowance), no more —
    // where the roughing tool could not go (a hole narrower than it) the stock is full height,
    // and a link across it would bury the shank.
    if (!rough && oi > 0) lp.stayDownMaxCutMm = std::max(lp.stayDownMaxCutMm, roughAllowanceMm + 0.05);
    lp.arcs.tolMm = job.arcTolMm;
    // A V cutter's exact chord checks run a golden section per triangle in reach: arc fitting a
    // chamfer's circles tried so many candidate arcs that linking took two minutes (issue 24
    // sample); its few short loops stay straight moves.
    if (op.strategy == Strategy::kChamfer) lp.arcs.tolMm = 0;
    lp.comments = {"operation " + std::to_string(oi + 1) + ": " + op.name + " (" + StrategyName(op.strategy) + "), " + tool.Spec()};
    if (rep.Cancelled()) return cancelled(oi, "after the tool path");
    toolpath::Toolpath unfitted;
    auto tp = direct ? gbuf::Expected<toolpath::Toolpath>(std::move(*direct))
                     : timed("link", [&] { return cam::LinkRuns(std::move(runs), cl, lp, &oo.link, lp.arcs.tolMm > 0 ? &unfitted : nullptr); });
    if (!tp) return fail(tp.status());
    // Sampled helices (roughing's helix entries) as G2/G3 with Z, within the arc tolerance.
    if (job.setup.helicalArcs && job.arcTolMm > 0) *tp = FitHelices(*tp, job.arcTolMm);
    oo.toolpath = InOperation(WithCoolant(*tp, op.coolant.empty() ? job.setup.coolant : op.coolant), op.name);
    oo.stats = oo.toolpath.Stats(machine.rapidMmPerMin);
    oo.cycle = cam::PlanCycleTime(oo.toolpath, kin);
    postproc::PostOptions po;
    if (job.machine) po.machine = &*job.machine;
    po.headerComments = {"gbcam " GBCAM_VERSION " job " + job.name + ", operation " + std::to_string(oi + 1) + " " + op.name,
                         "part: " + job.part.source};
    setPost(po, oo.cycle.totalS);
    auto prog = timed("post", [&] { return postproc::WriteProgram(oo.toolpath, dialect, po); });
    if (!prog) return fail(prog.status());
    oo.program = std::move(prog).value();
    oo.programText = oo.program.Text();
    // What arc fitting saved: the same program with every run as straight moves.
    if (!unfitted.empty()) {
      auto raw = postproc::WriteProgram(unfitted, dialect, po);
      if (raw) {
        oo.unfittedBytes = static_cast<int64_t>(raw->Text().size());
        oo.unfittedMoves = unfitted.Stats(5000).moves;
      }
    }

    if (rep.Cancelled()) return cancelled(oi, "before the verification");
    // Verification: this operation on the stock the earlier ones left.
    table.tools[op.toolNumber] = tool;
    cam::SimOptions so;
    // A through drill goes its breakthrough below the floor, into the spoilboard (the job says so).
    // So does a pocket below the floor (its break-through).
    so.floorZ = op.strategy == Strategy::kDrill ? sz0 - op.breakthroughMm - 1e-6 : opFloorZ < sz0 ? opFloorZ - 1e-6 : sz0;
    so.part = &out.partDepth;
    so.region = vregion;
    so.gougeTolMm = out.gougeTolMm;
    so.trackOwner = false;
    so.rapidMmPerMin = machine.rapidMmPerMin;
    // Arcs in a vertical plane are swept as chords whose error in z stays under this (level arcs
    // are exact): well under the chord tolerance the paths are certified to, so the verdict
    // judges the path, not the sweep's approximation of it.
    so.arcChordTolMm = kVerifyArcChordMm;
    auto sim = timed("verify", [&] { return cam::Simulate(stock, oo.toolpath, table, so); });
    if (!sim) return fail(sim.status());
    oo.removedMm3 = sim->removedMm3;
    oo.collisions = sim->collisions;
    oo.loads = std::move(sim->moves);
    measure();
    out.toolpath.Append(oo.toolpath);
    lastModel = std::move(tm);
    lastOp = oi;
    out.ops.push_back(std::move(oo));
    progress(what, true, opClock.Seconds());
  }
  // The job's verdict: every through hole cut through, every flat some tool could stand on left
  // within what its operations allow plus leave_tolerance.
  {
    const gbuf::Grid& vg = out.verifyGrid;
    const std::vector<cam::HoleRegion> regions = cam::ThroughHoleRegions(out.partDepth);
    const gbuf::Regions parents = gbuf::LabelRegions(holeMaskV);  // the same labels (index = label)
    // Measured a pixel and a half in from the rim: the rim pixels straddle the wall.
    const gbuf::Mask inner = gbuf::ErodeDisc(holeMaskV, 1.5 * vg.h);
    // The job's tools that can cut down through a hole (a chamfer or an engraving cannot), the
    // smallest named when none fits.
    std::string smallest;
    double smallestD = std::numeric_limits<double>::infinity();
    for (const OperationSpec& op : job.ops) {
      if (op.strategy == Strategy::kChamfer || op.strategy == Strategy::kEngrave) continue;
      if (op.tool.diameterMm < smallestD) smallestD = op.tool.diameterMm, smallest = op.tool.Spec();
    }
    const double tolCut = job.leaveToleranceMm >= 0 ? job.leaveToleranceMm : 0.05;
    // Where the smallest tool surely reaches inside the holes: the discs of its radius that fit
    // in them (their centres a radius from the rim), less the band a clearing leaves at the edge
    // of its reach (its outermost ring runs a CL pitch inside the tip's free region) and a pixel
    // and a half of the verification grid. Material left only outside it lies where the hole is
    // narrower than every tool (a keyway, a corner), or within that band of such a place.
    const double bandMm = 2 * job.pitchMm + 1.5 * vg.h;
    const gbuf::Mask reachable = std::isfinite(smallestD)
                                     ? gbuf::DilateDisc(gbuf::ErodeDisc(holeMaskV, 0.5 * smallestD), std::max(0.0, 0.5 * smallestD - bandMm))
                                     : gbuf::Mask(vg, 0);
    std::vector<double> left(regions.size(), 0);
    std::vector<Eigen::Vector2d> at(regions.size(), Eigen::Vector2d(0, 0));
    std::vector<int64_t> n(regions.size(), 0), leftN(regions.size(), 0), leftReachN(regions.size(), 0);
    for (int j = 0; j < vg.ny; ++j)
      for (int i = 0; i < vg.nx; ++i) {
        const int l = parents.label.at(i, j);
        if (l < 0 || !inner.at(i, j) || stock.at(i, j) == gbuf::kNoHit) continue;
        const size_t L = static_cast<size_t>(l);
        if (n[L]++ == 0) at[L] = {vg.cx(i), vg.cy(j)};
        const double d = stock.at(i, j) - sz0;
        if (d > left[L]) left[L] = d, at[L] = {vg.cx(i), vg.cy(j)};
        if (d > tolCut) ++leftN[L], leftReachN[L] += reachable.at(i, j);
      }
    for (size_t L = 0; L < regions.size(); ++L) {
      if (n[L] == 0) continue;  // under 3 pixels across: not measured
      JobResult::ThroughHole th;
      th.region = regions[L];
      th.leftMm = left[L], th.leftX = at[L].x(), th.leftY = at[L].y();
      th.cut = left[L] <= tolCut;
      th.leftAreaMm2 = static_cast<double>(leftN[L]) * vg.h * vg.h;
      for (const OperationSpec& op : job.ops) {
        if (op.strategy == Strategy::kChamfer || op.strategy == Strategy::kEngrave) continue;
        th.toolFits |= op.strategy == Strategy::kDrill ? th.region.inscribedDiameterMm >= op.tool.diameterMm - 0.25 - vg.h
                                                       : cam::ToolFitsHole(th.region, op.tool.diameterMm, op.pitchMm > 0 ? op.pitchMm : job.pitchMm);
      }
      // Every reason starts the same way (where the most is left), then says why.
      const std::string head = "a through hole is not cut through: " + gbuf::FormatFixed(left[L], 4) + " mm of material above the floor at (" +
                               gbuf::FormatFixed(at[L].x(), 3) + ", " + gbuf::FormatFixed(at[L].y(), 3) + ") (a hole of diameter " +
                               gbuf::FormatFixed(th.region.inscribedDiameterMm, 2) + " mm, its largest inside circle, about (" +
                               gbuf::FormatFixed(th.region.ix, 3) + ", " + gbuf::FormatFixed(th.region.iy, 3) + "); " +
                               gbuf::FormatFixed(th.region.areaMm2, 2) + " mm² of hole)";
      if (th.cut) {
      } else if (!th.toolFits) {
        th.why = head + ": no tool of this job fits a hole of diameter " + gbuf::FormatFixed(th.region.inscribedDiameterMm, 2) + " mm (the smallest, " +
                 smallest + ", needs its " + gbuf::FormatFixed(smallestD, 2) + " mm and 4 pitches of " + gbuf::FormatFixed(job.pitchMm, 3) + " mm)";
      } else if (leftReachN[L] == 0) {
        th.narrowOnly = true;
        th.why = head + ": left only where it is narrower than every tool of this job (the smallest, " + smallest + "): " +
                 gbuf::FormatFixed(th.leftAreaMm2, 2) + " mm² of it";
      } else {
        th.why = head + ": a tool of this job fits it, but no operation cuts it through";
      }
      out.throughHoles.push_back(th);
    }
  }
  if (job.leaveToleranceMm >= 0) {
    const gbuf::Grid& vg = out.verifyGrid;
    for (const JobResult::ThroughHole& th : out.throughHoles)
      if (!th.cut) out.verdict.why.push_back(th.why);
    double worst = 0;
    Eigen::Vector2d worstAt(0, 0);
    double worstAllowed = 0;
    int64_t over = 0;
    for (int j = 0; j < vg.ny; ++j)
      for (int i = 0; i < vg.nx; ++i) {
        const double a = jobAllowed.at(i, j);
        if (!std::isfinite(a) || stock.at(i, j) == gbuf::kNoHit || out.partDepth.at(i, j) == gbuf::kNoHit || excludedV.at(i, j)) continue;
        ++out.flatPixels;
        const double excess = stock.at(i, j) - out.partDepth.at(i, j) - a - job.leaveToleranceMm;
        if (excess > 0) ++over;
        if (excess > worst) worst = excess, worstAt = {vg.cx(i), vg.cy(j)}, worstAllowed = a;
      }
    out.flatMaxExcessMm = worst;
    if (over > 0)
      out.verdict.why.push_back("flat faces left uncut: " + gbuf::FormatFixed(worst + worstAllowed + job.leaveToleranceMm, 4) + " mm above the part at (" +
                                gbuf::FormatFixed(worstAt.x(), 3) + ", " + gbuf::FormatFixed(worstAt.y(), 3) + "), where the operations allow " +
                                gbuf::FormatFixed(worstAllowed, 4) + " mm and the job " + gbuf::FormatFixed(job.leaveToleranceMm, 4) + " more (" +
                                std::to_string(over) + " pixels of " + std::to_string(out.flatPixels) + " on flats)");
    out.verdict.passed = out.verdict.why.empty();
  }
  out.stock = std::move(stock);
  if (opt.keepMaps) out.slope = slopeV.Clone();
  out.stats = out.toolpath.Stats(machine.rapidMmPerMin);
  out.cycle = cam::PlanCycleTime(out.toolpath, kin);
  postproc::PostOptions po;
  if (job.machine) po.machine = &*job.machine;
  po.headerComments = {"gbcam " GBCAM_VERSION " job " + job.name + ": all operations", "part: " + job.part.source};
  setPost(po, out.cycle.totalS);
  auto prog = postproc::WriteProgram(out.toolpath, dialect, po);
  if (!prog) return prog.status();
  out.program = std::move(prog).value();
  out.programText = out.program.Text();

  // The last model against exact drop-cutter at random points: the CL term the verification sees
  // only as a whole (certified: how far above exact; sampled: how far below). Needs triangles.
  if (lastModel && job.part.kind == PartKind::kMesh && !job.part.mesh.triangles.empty()) {
    Clock co;
    const OperationSpec& op = job.ops[lastOp];
    double r0 = 0, tc0 = 0;
    const bool roughBall = op.strategy == Strategy::kRoughing && op.stockToLeaveMm == op.stockToLeaveAxialMm &&
                           tools[lastOp].profile.IsAxisArc(&r0, &tc0);
    const cam::Profile cut = op.strategy == Strategy::kRoughing && !roughBall ? tools[lastOp].profile.Dilate(op.stockToLeaveMm)
                                                                             : tools[lastOp].profile.Offset(op.stockToLeaveMm);
    const cam::DropCutterOracle oracle(job.part.mesh, cut);
    std::mt19937_64 rng(12345);
    std::uniform_real_distribution<double> ux(bb.min.x(), bb.max.x()), uy(bb.min.y(), bb.max.y());
    std::vector<double> above, below;
    for (int k = 0; k < 400; ++k) {
      const double x = ux(rng), y = uy(rng);
      // The cutter's own model (the tool's first part, before any axial raise), against exact
      // drop-cutter with the same profile.
      const double d = lastModel->owned.front()->At(x, y) - oracle.At(x, y, sz0).z;
      above.push_back(std::max(0.0, d));
      below.push_back(std::max(0.0, -d));
    }
    out.oracleSamples = static_cast<int>(above.size());
    auto stat = [](std::vector<double>& v, double& mx, double& p99) {
      if (v.empty()) return;
      std::sort(v.begin(), v.end());
      mx = v.back();
      p99 = v[static_cast<size_t>(std::ceil(0.99 * static_cast<double>(v.size()))) - 1];
    };
    stat(above, out.clAboveMaxMm, out.clAboveP99Mm);
    stat(below, out.clBelowMaxMm, out.clBelowP99Mm);
    out.timings.emplace_back("oracle", co.Seconds());
  }
  return out;
}

}  // namespace jobs

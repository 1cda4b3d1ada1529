// The runner: operations in order on one verification stock (runner.h).
#include "jobs/runner.h"
#include "jobs/helix_fit.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <random>

#include "cam/drop_cutter.h"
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
  GBUF_RETURN_IF_ERROR(out.grid.Validate(int64_t{64} << 20));
  // The verification grid is independent of every CL grid: its own pitch, and centres offset from
  // the CL samples, so a gouge between the samples a path was built on cannot hide.
  const double hv = job.verifyPitchMm > 0 ? job.verifyPitchMm : h;
  out.verifyGrid = gbuf::Grid::Covering(sx0, sy0, sx1, sy1, hv, hv);
  out.verifyGrid.x0 += 0.37 * hv;
  out.verifyGrid.y0 += 0.37 * hv;
  GBUF_RETURN_IF_ERROR(out.verifyGrid.Validate(int64_t{64} << 20));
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
      GBUF_RETURN_IF_ERROR(p->grid.Validate(int64_t{64} << 20));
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
    const bool rough = op.strategy == Strategy::kRoughing;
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
    cam::ClSource src;
    src.floorZ = sz0;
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
      rp.mask = mask;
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
      wp.mask = mask;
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
      case Strategy::kRoughing: {
        needMap();
        cam::RoughingParams rp;
        // The tip may stand beyond the stock by almost the tool radius, so the flank clears the
        // stock's outer edges (the CL grid reaches Rmax + 2h beyond it).
        const double grow = tool.radius() - 0.5 * hp;
        rp.region = {sx0 - grow, sy0 - grow, sx1 + grow, sy1 + grow};
        rp.topZ = stockTopNow;
        rp.bottomZ = sz0;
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
        madeRuns = add(timed("toolpath", [&] { return cam::Roughing(cl, clMap, rp, &oo.roughing); }), 0);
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
                          op.strategy == Strategy::kRoughing || (op.strategy == Strategy::kWaterline && op.floors);
      if (!claims || kind == cam::ClKind::kSampled || !std::isfinite(oo.clBound.aboveMm)) return;
      // The cusp a step-over s leaves on a flat: the corner arc's, beyond the flat bottom's width.
      const double R = tool.radius();
      double rc = 0;
      if (tool.kind == cam::CutterKind::kBall) rc = R;
      else if (tool.kind == cam::CutterKind::kBull) rc = tool.cornerRadiusMm;
      else if (tool.kind != cam::CutterKind::kFlat) return;
      // Rings (roughing, waterline floors) are offsets of the free region: where it has a concave
      // corner, successive rings lie up to step / sin(θ/2) apart along its bisector (√2 × at
      // 90°); twice the step covers corners down to 60°. Raster passes are the step apart.
      const bool rings = op.strategy == Strategy::kRoughing || op.strategy == Strategy::kWaterline;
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
      for (int j = 0; j < vg.ny; ++j)
        for (int i = 0; i < vg.nx; ++i) {
          if (!core.at(i, j) || !flat.at(i, j)) continue;
          ++oo.flatPixels;
          const double d = dev.at(i, j);
          if (d > oo.flatMaxLeftoverMm) oo.flatMaxLeftoverMm = d, oo.flatX = vg.cx(i), oo.flatY = vg.cy(j);
        }
    };

    // Deviation after this operation: statistics, the map; for rest operations, how the region
    // the earlier operations left thick (> 0.5 mm) came out.
    auto measure = [&]() {
      gbuf::Raster<double> dev;
      oo.deviation = cam::MeasureDeviation(stock, out.partDepth, vregion, out.gougeTolMm, &dev);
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

    size_t cuts = 0;
    for (const auto& r : runs) cuts += r.pts.size() >= 2;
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
    lp.comments = {"operation " + std::to_string(oi + 1) + ": " + op.name + " (" + StrategyName(op.strategy) + "), " + tool.Spec()};
    if (rep.Cancelled()) return cancelled(oi, "after the tool path");
    toolpath::Toolpath unfitted;
    auto tp = timed("link", [&] { return cam::LinkRuns(std::move(runs), cl, lp, &oo.link, lp.arcs.tolMm > 0 ? &unfitted : nullptr); });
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
    so.floorZ = sz0;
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

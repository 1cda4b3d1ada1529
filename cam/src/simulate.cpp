#include "cam/simulate.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>

#include "cam/envelope.h"
#include "gbuf/base/number_format.h"

namespace cam {

using toolpath::Arc;
using toolpath::ArcLength;
using toolpath::ArcPoints;
using toolpath::ArcSweep;
using toolpath::Drill;
using toolpath::Dwell;
using toolpath::EndOf;
using toolpath::ExpandDrill;
using toolpath::Feed;
using toolpath::IsMotion;
using toolpath::Move;
using toolpath::PlaneCoords;
using toolpath::Point3;
using toolpath::Rapid;
using toolpath::Spindle;
using toolpath::SpindleDir;
using toolpath::ToPlane;
using toolpath::ToolChange;
using toolpath::Toolpath;

using gbuf::ErrorCode;
using gbuf::Grid;
using gbuf::kNoHit;
using gbuf::Raster;
using gbuf::Status;

const Cutter* ToolTable::Find(int number) const {
  if (auto it = tools.find(number); it != tools.end()) return &it->second;
  return fallback ? &*fallback : nullptr;
}

const char* CollisionKindName(Collision::Kind k) {
  switch (k) {
    case Collision::Kind::kRapid: return "rapid";
    case Collision::Kind::kShank: return "shank";
    case Collision::Kind::kHolder: return "holder";
    case Collision::Kind::kSpindleOff: return "spindle_off";
    case Collision::Kind::kFloor: return "floor";
  }
  return "?";
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kBand = kSimBandRows;
constexpr int kMaxArcChords = 1 << 20;

struct Seg {
  Eigen::Vector3d a, b;
  int32_t load;  // index into SimResult::moves
  bool rapid;
  bool spindleOff;
  // A level arc in XY (a.z == b.z) from a to b about (cx, cy): swept exactly, since the tool's
  // lowest point over a pixel is then z + t(distance from the pixel to the arc). Its angles:
  // from a0 through `sweep` radians (> 0 counter-clockwise, < 0 clockwise).
  bool arc = false;
  double cx = 0, cy = 0, r = 0, a0 = 0, sweep = 0;
};

// Whether the direction v from an arc's centre lies within the arc (by cross products: no
// angles per pixel). A clockwise arc from a to b is the counter-clockwise one from b to a.
bool InArc(const Seg& s, double vx, double vy) {
  double ux = s.a.x() - s.cx, uy = s.a.y() - s.cy, wx = s.b.x() - s.cx, wy = s.b.y() - s.cy;
  if (s.sweep < 0) {
    std::swap(ux, wx);
    std::swap(uy, wy);
  }
  auto cr = [](double ax, double ay, double bx, double by) { return ax * by - ay * bx; };
  if (std::fabs(s.sweep) <= M_PI) return cr(ux, uy, vx, vy) >= 0 && cr(vx, vy, wx, wy) >= 0;
  return !(cr(wx, wy, vx, vy) > 0 && cr(vx, vy, ux, uy) > 0);  // not inside the complement (< π)
}

// Distance in XY from p to a level arc segment, and the arc parameter (0 at a, 1 at b) of the
// nearest point (only whether it is an end or inside: 0, 1 or 0.5).
double ArcDistance(const Seg& s, double px, double py, double* t = nullptr) {
  const double dx = px - s.cx, dy = py - s.cy;
  if ((dx != 0 || dy != 0) && InArc(s, dx, dy)) {
    if (t) *t = 0.5;
    return std::fabs(std::sqrt(dx * dx + dy * dy) - s.r);
  }
  const double ax = px - s.a.x(), ay = py - s.a.y(), bx = px - s.b.x(), by = py - s.b.y();
  const double da = ax * ax + ay * ay, db = bx * bx + by * by;
  if (t) *t = da <= db ? 0 : 1;
  return std::sqrt(std::min(da, db));
}

// The segment's XY bounding box (an arc's: its ends and the circle's axis extremes it passes).
void SegBox(const Seg& s, double& x0, double& y0, double& x1, double& y1) {
  x0 = std::min(s.a.x(), s.b.x()), x1 = std::max(s.a.x(), s.b.x());
  y0 = std::min(s.a.y(), s.b.y()), y1 = std::max(s.a.y(), s.b.y());
  if (!s.arc) return;
  for (int k = 0; k < 4; ++k) {
    const double ang = k * 0.5 * M_PI;
    double rel = s.sweep < 0 ? s.a0 - ang : ang - s.a0;
    rel = std::fmod(rel, 2 * M_PI);
    if (rel < 0) rel += 2 * M_PI;
    if (rel > std::fabs(s.sweep)) continue;
    const double x = s.cx + s.r * std::cos(ang), y = s.cy + s.r * std::sin(ang);
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
}

// What one band saw of one segment.
struct Rec {
  int32_t seg;
  double vol, depth, offMin, offMax;
  int32_t band = 0;  // of the whole grid: sums over bands run in band order, whatever the strips
};
struct ColRec {
  int32_t seg;
  Collision::Kind kind;
  double depth, x, y;
};

// A flat disc of `prof` carried `offset` above the tip: the bottom of a shank or a holder.
struct Disc {
  bool on = false;
  Profile prof;
  double offset = 0;
};

struct ToolGeom {
  const Cutter* cutter = nullptr;
  Disc shank, holder;
};

ToolGeom GeomOf(const Cutter& c) {
  ToolGeom t;
  t.cutter = &c;
  if (c.HasShank()) t.shank = {true, Profile::Flat(c.shankRadius()), c.fluteLengthMm};
  if (c.HasHolder()) t.holder = {true, Profile::Flat(0.5 * c.holderDiameterMm), c.reachMm};
  return t;
}

// Pixel index range [lo, hi] covering [a, b] on one axis (lo > hi when empty).
void Span(double a, double b, double origin, double h, int lim0, int lim1, int& lo, int& hi) {
  lo = gbuf::ClampIndex(std::floor((a - origin) / h - 0.5), lim0, lim1);
  hi = gbuf::ClampIndex(std::ceil((b - origin) / h - 0.5), lim0 - 1, lim1);
}

// The highest tip z along s while pixel p is within r of the tool's axis; −∞ if never.
double HighestWithin(const Seg& s, double px, double py, double r) {
  if (s.arc) return ArcDistance(s, px, py) <= r ? s.a.z() : -kInf;
  const double dx = s.b.x() - s.a.x(), dy = s.b.y() - s.a.y(), ex = s.a.x() - px, ey = s.a.y() - py;
  const double A = dx * dx + dy * dy, B = dx * ex + dy * ey, C = ex * ex + ey * ey - r * r;
  if (A == 0) return C <= 0 ? std::max(s.a.z(), s.b.z()) : -kInf;
  const double disc = B * B - A * C;
  if (disc < 0) return -kInf;
  const double sq = std::sqrt(disc);
  const double s0 = std::max(0.0, (-B - sq) / A), s1 = std::min(1.0, (-B + sq) / A);
  if (s0 > s1) return -kInf;
  return std::max(s.a.z() + s0 * (s.b.z() - s.a.z()), s.a.z() + s1 * (s.b.z() - s.a.z()));
}

// Material the disc (shank or holder bottom) swept along s runs into, within rows [ja, jb]: at a
// pixel, material above the highest point the flutes reach there during the move (they clear
// what they pass through first: a plunge cuts its own way) and above the disc's lowest point.
void CheckDisc(const Raster<double>& stock, const Grid& g, int row0, const Seg& s, const Disc& d, double cutRadius,
               double fluteLength, int ja, int jb, double tol, Collision::Kind kind, int32_t segIndex,
               std::vector<ColRec>& out) {
  const double r = d.prof.radius();
  int i0, i1, j0, j1;
  double bx0, by0, bx1, by1;
  SegBox(s, bx0, by0, bx1, by1);
  Span(bx0 - r, bx1 + r, g.x0, g.h, 0, g.nx - 1, i0, i1);
  Span(by0 - r, by1 + r, g.y0, g.h, ja + row0, jb + row0, j0, j1);
  j0 -= row0;
  j1 -= row0;
  const double zLow = std::min(s.a.z(), s.b.z()) + d.offset;
  ColRec best{segIndex, kind, tol, 0, 0};
  bool any = false;
  for (int j = j0; j <= j1; ++j) {
    const double* row = stock.row(j);
    const double py = g.cy(row0 + j);
    for (int i = i0; i <= i1; ++i) {
      if (row[i] - zLow <= best.depth) continue;  // cannot beat the best (nor the tolerance)
      if (row[i] <= HighestWithin(s, g.cx(i), py, cutRadius) + fluteLength + tol) continue;
      double env;
      if (s.arc) {
        const double rho = ArcDistance(s, g.cx(i), py);
        env = rho <= r ? s.a.z() + d.prof.Height(rho) + d.offset : kInf;
      } else {
        env = SegmentLowerEnvelope(d.prof, g.cx(i), py, s.a, s.b).value + d.offset;
      }
      if (row[i] - env > best.depth) {
        best.depth = row[i] - env;
        best.x = g.cx(i);
        best.y = py;
        any = true;
      }
    }
  }
  if (any) out.push_back(best);
}

// Sweeps one operation's segments (one tool) over the stock, band by band in parallel, each band
// taking the segments in order.
void SweepBands(Raster<double>& stock, Raster<int32_t>* owner, const Grid& whole, int row0,
                const std::vector<Seg>& segs, const std::vector<int64_t>& loadMove, const ToolGeom& tg,
                const SimOptions& opt, int coreLo, int coreHi, std::vector<Rec>& recs, std::vector<ColRec>& cols,
                int64_t& updates) {
  const Grid& g = stock.grid();  // the strip's extent; its coordinates are the whole grid's
  const Profile& prof = tg.cutter->profile;
  const double R = prof.radius();
  const double reach = std::max({R, tg.shank.on ? tg.shank.prof.radius() : 0.0,
                                 tg.holder.on ? tg.holder.prof.radius() : 0.0});
  const int nb = (g.ny + kBand - 1) / kBand;
  std::vector<std::vector<int32_t>> bins(static_cast<size_t>(nb));
  for (size_t k = 0; k < segs.size(); ++k) {
    const Seg& s = segs[k];
    int jlo, jhi;
    double bx0, by0, bx1, by1;
    SegBox(s, bx0, by0, bx1, by1);
    const double ylo = by0 - reach, yhi = by1 + reach;
    if (!(yhi >= whole.y0 + row0 * whole.h) || !(ylo <= whole.y0 + (row0 + g.ny) * whole.h)) continue;  // off, or NaN
    Span(ylo, yhi, whole.y0, whole.h, row0, row0 + g.ny - 1, jlo, jhi);
    jlo -= row0;
    jhi -= row0;
    if (jhi < jlo) continue;
    for (int b = jlo / kBand; b <= jhi / kBand; ++b) bins[static_cast<size_t>(b)].push_back(static_cast<int32_t>(k));
  }
  std::vector<std::vector<Rec>> bandRecs(static_cast<size_t>(nb));
  std::vector<std::vector<ColRec>> bandCols(static_cast<size_t>(nb));
  std::atomic<int64_t> total{0};
  tbb::parallel_for(0, nb, [&](int b) {
    const int jb0 = b * kBand, jb1 = std::min(g.ny, jb0 + kBand) - 1;
    // Highest material in the band at the start: stock only goes down, so it bounds every later
    // state and lets the shank and holder checks skip bands they cannot touch.
    double bandMax = kNoHit;
    for (int j = jb0; j <= jb1; ++j)
      for (int i = 0; i < g.nx; ++i) bandMax = std::max(bandMax, stock.at(i, j));
    int64_t local = 0;
    auto& myRecs = bandRecs[static_cast<size_t>(b)];
    auto& myCols = bandCols[static_cast<size_t>(b)];
    for (int32_t k : bins[static_cast<size_t>(b)]) {
      const Seg& s = segs[static_cast<size_t>(k)];
      const double zLow = std::min(s.a.z(), s.b.z());
      if (tg.shank.on && bandMax > zLow + tg.shank.offset + opt.collisionTolMm)
        CheckDisc(stock, whole, row0, s, tg.shank, R, tg.cutter->fluteLengthMm, jb0, jb1, opt.collisionTolMm,
                  Collision::Kind::kShank, k, myCols);
      if (tg.holder.on && bandMax > zLow + tg.holder.offset + opt.collisionTolMm)
        CheckDisc(stock, whole, row0, s, tg.holder, R, tg.cutter->fluteLengthMm, jb0, jb1, opt.collisionTolMm,
                  Collision::Kind::kHolder, k, myCols);
      int i0, i1, ja, jb;
      double bx0, by0, bx1, by1;
      SegBox(s, bx0, by0, bx1, by1);
      Span(bx0 - R, bx1 + R, whole.x0, whole.h, 0, g.nx - 1, i0, i1);
      Span(by0 - R, by1 + R, whole.y0, whole.h, jb0 + row0, jb1 + row0, ja, jb);
      ja -= row0;
      jb -= row0;
      const double dx = s.b.x() - s.a.x(), dy = s.b.y() - s.a.y(), L2 = dx * dx + dy * dy;
      const double L = std::sqrt(L2);
      const double nx = L > 0 ? -dy / L : 0, ny = L > 0 ? dx / L : 0;  // unit normal, left of travel
      Rec rec{k, 0, 0, kInf, -kInf, (row0 + jb0) / kBand};
      ColRec rapid{k, s.spindleOff && !s.rapid ? Collision::Kind::kSpindleOff : Collision::Kind::kRapid,
                   opt.collisionTolMm, 0, 0};
      ColRec floorCol{k, Collision::Kind::kFloor, opt.collisionTolMm, 0, 0};
      bool crash = false, throughFloor = false;
      const int32_t mv = static_cast<int32_t>(loadMove[static_cast<size_t>(s.load)]);
      for (int j = ja; j <= jb; ++j) {
        double* row = stock.row(j);
        int32_t* own = owner ? owner->row(j) : nullptr;
        const double py = whole.cy(row0 + j);
        for (int i = i0; i <= i1; ++i) {
          if (row[i] == kNoHit) continue;
          // The swept tool is nowhere above this pixel lower than the move's low end plus the
          // profile at the pixel's distance from the move: material already below that stays.
          const double px = whole.cx(i);
          double t = 0, rho;
          if (s.arc) {
            rho = ArcDistance(s, px, py, &t);
          } else {
            t = L2 > 0 ? std::clamp(((px - s.a.x()) * dx + (py - s.a.y()) * dy) / L2, 0.0, 1.0) : 0.0;
            const double qx = px - s.a.x() - t * dx, qy = py - s.a.y() - t * dy;
            rho = std::sqrt(qx * qx + qy * qy);
          }
          if (rho > R || row[i] <= zLow + prof.Height(rho)) continue;
          // A level arc: the lowest point of the tool over the pixel is exact in closed form.
          const double env = s.arc ? s.a.z() + prof.Height(rho) : SegmentLowerEnvelope(prof, px, py, s.a, s.b).value;
          ++local;
          const double d = row[i] - env;
          if (!(d > 0)) continue;
          row[i] = env;
          if (own) own[i] = mv;
          // Material is counted above the stock's floor only; below it is the fixture.
          const double dm = std::max(0.0, std::max(env + d, opt.floorZ) - std::max(env, opt.floorZ));
          rec.vol += dm;
          if (opt.floorZ - env > floorCol.depth) {
            floorCol.depth = opt.floorZ - env;
            floorCol.x = px;
            floorCol.y = py;
            throughFloor = true;
          }
          if (d > opt.cutTolMm) {
            // Across the travel (left of it positive): an arc's radial offset, turned to its side.
            const double off = s.arc ? (s.sweep > 0 ? 1.0 : -1.0) * (s.r - std::hypot(px - s.cx, py - s.cy))
                                     : (px - s.a.x()) * nx + (py - s.a.y()) * ny;
            rec.offMin = std::min(rec.offMin, off);
            rec.offMax = std::max(rec.offMax, off);
            // Axial depth: the column goes from the envelope up to where the material was; its
            // top above the tip there (the lower end for a plunge) is how deep the tool engages,
            // not read off the pixel centres beside a ball's lowest point.
            const double zTip = L2 > 0 ? s.a.z() + t * (s.b.z() - s.a.z()) : zLow;
            rec.depth = std::max({rec.depth, dm, env + d - std::max(zTip, opt.floorZ)});
          }
          if ((s.rapid || s.spindleOff) && dm > rapid.depth) {
            rapid.depth = dm;
            rapid.x = px;
            rapid.y = py;
            crash = true;
          }
        }
      }
      if (rec.vol > 0) myRecs.push_back(rec);
      if (crash) myCols.push_back(rapid);
      if (throughFloor) myCols.push_back(floorCol);
    }
    if (jb0 >= coreLo && jb0 < coreHi) total += local;
  });
  updates += total.load();
  // What the bands of the strip's own rows saw (a halo band is swept for the state it leaves, and
  // counted by the strip that owns it).
  for (int b = 0; b < nb; ++b) {
    if (b * kBand < coreLo || b * kBand >= coreHi) continue;
    recs.insert(recs.end(), bandRecs[static_cast<size_t>(b)].begin(), bandRecs[static_cast<size_t>(b)].end());
    cols.insert(cols.end(), bandCols[static_cast<size_t>(b)].begin(), bandCols[static_cast<size_t>(b)].end());
  }
}

// Slope of the profile at ρ (+∞ at and beyond the rim, where the side is vertical).
double ProfileSlope(const Profile& p, double rho) {
  if (rho >= p.radius()) return kInf;
  for (const ProfileSegment& s : p.segments())
    if (rho < s.rho1) return s.Slope(std::max(rho, s.rho0));
  return kInf;
}

void FinishLoad(MoveLoad& L, const Cutter& c, double widthMm) {
  const Profile& p = c.profile;
  const double D = c.diameterMm;
  if (L.timeS > 0) L.mrrMm3PerMin = L.removedMm3 / (L.timeS / 60.0);
  if (L.removedMm3 <= 0) return;
  const double rho = p.RhoAtHeight(p.TipHeight() + L.axialDepthMm);
  L.effectiveDiameterMm = std::min(D, 2 * rho);
  L.radialWidthMm = std::clamp(widthMm, 0.0, L.effectiveDiameterMm);
  const double deff = L.effectiveDiameterMm;
  const double phi = deff > 0 ? std::acos(std::clamp(1 - 2 * L.radialWidthMm / deff, -1.0, 1.0)) : 0;
  L.engagementDeg = phi * 180 / 3.14159265358979323846;
  if (L.rpm > 0 && c.flutes > 0 && L.feedMmPerMin > 0 && !L.rapid) {
    const double fz = L.feedMmPerMin / (L.rpm * c.flutes);
    const double k = ProfileSlope(p, rho);
    const double sinKappa = std::isinf(k) ? 1.0 : k / std::sqrt(1 + k * k);
    const double radial = phi < 0.5 * 3.14159265358979323846 ? std::sin(phi) : 1.0;
    L.chipThicknessMm = fz * sinKappa * radial;
  }
}

}  // namespace

// One operation of the plan: its tool, its segments, its loads [firstLoad, endLoad), and what the
// strips swept so far recorded of each segment.
struct PlannedOp {
  Operation op;
  const Cutter* cutter = nullptr;
  std::vector<Seg> segs;
  size_t firstLoad = 0, endLoad = 0;
  std::vector<Rec> recs;  // what each band of each strip saw of each segment
  std::vector<ColRec> cols;
  std::optional<DeviationAccumulator> deviation;
};

struct TiledSimulation::Impl {
  SimOptions opt;
  SimResult res;  // moves (nominal figures), segments, maxSagittaMm; the rest filled by Finish
  std::vector<int64_t> loadMove;
  std::vector<PlannedOp> ops;
  double h = 0;
};

TiledSimulation::TiledSimulation() : impl_(std::make_unique<Impl>()) {}
TiledSimulation::~TiledSimulation() = default;

gbuf::Expected<std::unique_ptr<TiledSimulation>> TiledSimulation::Plan(const Toolpath& program, const ToolTable& tools,
                                                                       const SimOptions& opt) {
  std::unique_ptr<TiledSimulation> sim(new TiledSimulation());
  Impl& P = *sim->impl_;
  P.opt = opt;
  SimResult& res = P.res;
  const auto& moves = program.moves();

  // The tool before the first change: the fallback, else the first change's tool.
  int firstTool = 0;
  const Cutter* cutter = tools.fallback ? &*tools.fallback : nullptr;
  if (!cutter) {
    for (size_t k = 0; k < moves.size(); ++k)
      if (auto* tc = std::get_if<ToolChange>(&moves[k])) {
        cutter = tools.Find(tc->number);
        firstTool = tc->number;
        if (!cutter)
          return Status(ErrorCode::kUnknownTool, "program line " + std::to_string(program.line(k)) + ": tool T" +
                                                     std::to_string(tc->number) + " is not described (give --tool " +
                                                     std::to_string(tc->number) + "=SPEC)");
        break;
      }
  }
  // Motions and drilling cycles move the tool (IsMotion leaves cycles out: they expand here).
  auto moves_tool = [](const Move& m) { return IsMotion(m) || std::holds_alternative<Drill>(m); };
  bool anyMotion = false;
  for (const Move& m : moves) anyMotion = anyMotion || moves_tool(m);
  if (!cutter && anyMotion) return Status(ErrorCode::kUnknownTool, "no tool given for the program's moves");

  double rpm = 0;
  bool spindleOn = false;
  Point3 cur = program.start();
  std::vector<Seg> segs;
  size_t opFirstLoad = 0;
  Operation op;
  op.tool = firstTool;
  op.toolSpec = cutter ? cutter->Spec() : "";
  op.firstMove = 0;

  auto flush = [&](int64_t endMove) -> void {
    op.endMove = endMove;
    res.segments += static_cast<int64_t>(segs.size());
    if (res.moves.size() > opFirstLoad) {  // operations that move the tool
      PlannedOp po;
      po.op = op;
      po.cutter = cutter;
      po.firstLoad = opFirstLoad;
      po.endLoad = res.moves.size();
      po.segs = std::move(segs);
      const size_t n = po.segs.size();
      if (cutter) {
        const ToolGeom tg = GeomOf(*cutter);
        res.shankChecked = res.shankChecked || (tg.shank.on && n > 0);
        res.holderChecked = res.holderChecked || (tg.holder.on && n > 0);
      }
      P.ops.push_back(std::move(po));
    }
    segs.clear();
    opFirstLoad = res.moves.size();
  };

  auto addSeg = [&](const Point3& a, const Point3& b, int32_t load, bool rapid) {
    segs.push_back({{a.x, a.y, a.z}, {b.x, b.y, b.z}, load, rapid, !spindleOn});
  };
  for (size_t k = 0; k < moves.size(); ++k) {
    const Move& m = moves[k];
    if (auto* sp = std::get_if<Spindle>(&m)) {
      spindleOn = sp->dir != SpindleDir::kOff;
      if (sp->rpm > 0) rpm = sp->rpm;
      continue;
    }
    if (auto* tc = std::get_if<ToolChange>(&m)) {
      flush(static_cast<int64_t>(k));
      cutter = tools.Find(tc->number);
      if (!cutter)
        return Status(ErrorCode::kUnknownTool, "program line " + std::to_string(program.line(k)) + ": tool T" +
                                                   std::to_string(tc->number) + " is not described (give --tool " +
                                                   std::to_string(tc->number) + "=SPEC)");
      op = Operation{};
      op.tool = tc->number;
      op.toolSpec = cutter->Spec();
      op.firstMove = static_cast<int64_t>(k);
      op.firstLine = program.line(k);
      continue;
    }
    if (!moves_tool(m)) continue;
    if (op.firstLine < 0) op.firstLine = program.line(k);
    MoveLoad L;
    L.move = static_cast<int64_t>(k);
    L.line = program.line(k);
    L.op = static_cast<int32_t>(P.ops.size());
    L.rpm = spindleOn ? rpm : 0;
    const int32_t load = static_cast<int32_t>(res.moves.size());
    if (auto* r = std::get_if<Rapid>(&m)) {
      L.rapid = true;
      L.lengthMm = Distance(cur, r->to);
      L.feedMmPerMin = opt.rapidMmPerMin;
      addSeg(cur, r->to, load, true);
    } else if (auto* f = std::get_if<Feed>(&m)) {
      L.lengthMm = Distance(cur, f->to);
      L.feedMmPerMin = f->feedMmPerMin;
      addSeg(cur, f->to, load, false);
    } else if (auto* a = std::get_if<Arc>(&m)) {
      L.lengthMm = ArcLength(cur, *a);
      L.feedMmPerMin = a->feedMmPerMin;
      const PlaneCoords s = ToPlane(cur, a->plane), c = ToPlane(a->center, a->plane);
      const double r = std::hypot(s.u - c.u, s.v - c.v);
      if (a->plane == toolpath::Plane::kXY && a->turns == 1 && a->to.z == cur.z && r > 0) {
        // A level arc: one exact segment.
        Seg sg;
        sg.a = {cur.x, cur.y, cur.z};
        sg.b = {a->to.x, a->to.y, a->to.z};
        sg.load = load;
        sg.rapid = false;
        sg.spindleOff = !spindleOn;
        sg.arc = true;
        sg.cx = a->center.x;
        sg.cy = a->center.y;
        sg.r = r;
        sg.a0 = std::atan2(cur.y - a->center.y, cur.x - a->center.x);
        sg.sweep = (a->clockwise ? -1 : 1) * ArcSweep(cur, *a);
        segs.push_back(sg);
        res.moves.push_back(L);
        P.loadMove.push_back(L.move);
        if (L.feedMmPerMin > 0) res.moves.back().timeS = L.lengthMm / L.feedMmPerMin * 60;
        cur = EndOf(m, cur);
        continue;
      }
      // Other arcs (helical, or in a vertical plane) as chords. Chords stand inside the arc by
      // their sagitta along its normal; on an arc in a vertical plane (G18/G19) that is
      // sagitta / cos(slope) in z, so a steep arc beside a wall would show a gouge the arc never
      // cuts. The sagitta is cut by the cosine of the steepest tangent (at an end, or vertical
      // where the arc passes level with its centre).
      std::vector<Point3> pts = ArcPoints(cur, *a, opt.arcChordTolMm, kMaxArcChords);
      if (a->plane != toolpath::Plane::kXY && r > 0) {
        // The arc's lowest |z − z_centre| over its chord points (each within the sagitta of the
        // arc): where the tangent is steepest.
        const double zc = a->center.z;
        double mz = std::fabs(cur.z - zc), prev = cur.z - zc;
        for (const Point3& q : pts) {
          const double d = q.z - zc;
          mz = (d < 0) != (prev < 0) ? 0.0 : std::min(mz, std::fabs(d));
          prev = d;
        }
        mz = std::max(0.0, mz - opt.arcChordTolMm);
        const double sag = opt.arcChordTolMm * std::max(mz / r, 1e-3);
        if (sag < opt.arcChordTolMm) pts = ArcPoints(cur, *a, sag, kMaxArcChords);
      }
      const double step = ArcSweep(cur, *a) / static_cast<double>(pts.size());
      res.maxSagittaMm = std::max(res.maxSagittaMm, r * (1 - std::cos(0.5 * std::min(step, 3.14159265358979323846))));
      Point3 p = cur;
      for (const Point3& q : pts) {
        addSeg(p, q, load, false);
        p = q;
      }
    } else if (auto* d = std::get_if<Drill>(&m)) {
      Point3 p = cur;
      double t = 0;
      for (const Move& e : ExpandDrill(cur, *d)) {
        if (auto* er = std::get_if<Rapid>(&e)) {
          t += Distance(p, er->to) / opt.rapidMmPerMin * 60;
          addSeg(p, er->to, load, true);
        } else if (auto* ef = std::get_if<Feed>(&e)) {
          const double l = Distance(p, ef->to);
          L.lengthMm += l;
          if (ef->feedMmPerMin > 0) t += l / ef->feedMmPerMin * 60;
          addSeg(p, ef->to, load, false);
        } else if (auto* dw = std::get_if<Dwell>(&e)) {
          t += dw->seconds;
        }
        p = EndOf(e, p);
      }
      L.feedMmPerMin = d->feedMmPerMin;
      L.timeS = t;
    }
    if (!std::holds_alternative<Drill>(m) && L.feedMmPerMin > 0) L.timeS = L.lengthMm / L.feedMmPerMin * 60;
    res.moves.push_back(L);
    P.loadMove.push_back(L.move);
    cur = EndOf(m, cur);
  }
  flush(static_cast<int64_t>(moves.size()));
  return sim;
}

void TiledSimulation::Sweep(Raster<double>& stock, Raster<int32_t>* owner, const Grid& whole, int row0, int coreLo,
                            int coreHi, const Raster<double>* part) {
  Impl& P = *impl_;
  P.h = stock.grid().h;
  for (PlannedOp& po : P.ops) {
    if (po.cutter && !po.segs.empty()) {
      SweepBands(stock, owner, whole, row0, po.segs, P.loadMove, GeomOf(*po.cutter), P.opt, coreLo, coreHi, po.recs,
                 po.cols, P.res.pixelUpdates);
    }
    if (part) {
      if (!po.deviation) po.deviation.emplace(P.opt.gougeTolMm);
      po.deviation->Add(stock, *part, P.opt.region, coreLo, coreHi, whole, row0);
    }
  }
}

SimResult TiledSimulation::Finish() {
  Impl& P = *impl_;
  SimResult res = std::move(P.res);
  const double h2 = P.h * P.h;
  for (PlannedOp& po : P.ops) {
    Operation op = po.op;
    const std::vector<Seg>& segs = po.segs;
    if (po.cutter && !segs.empty()) {
      // Per segment over the bands (in band order), then per move.
      std::stable_sort(po.recs.begin(), po.recs.end(),
                       [](const Rec& a, const Rec& b) { return a.seg != b.seg ? a.seg < b.seg : a.band < b.band; });
      std::vector<double> vol(segs.size(), 0), depth(segs.size(), 0), omin(segs.size(), kInf), omax(segs.size(), -kInf);
      for (const Rec& r : po.recs) {
        const size_t k = static_cast<size_t>(r.seg);
        vol[k] += r.vol;
        depth[k] = std::max(depth[k], r.depth);
        omin[k] = std::min(omin[k], r.offMin);
        omax[k] = std::max(omax[k], r.offMax);
      }
      std::vector<double> width(po.endLoad - po.firstLoad, 0);
      for (size_t k = 0; k < segs.size(); ++k) {
        MoveLoad& L = res.moves[static_cast<size_t>(segs[k].load)];
        L.removedMm3 += vol[k] * h2;
        L.axialDepthMm = std::max(L.axialDepthMm, depth[k]);
        const bool vertical = segs[k].a.x() == segs[k].b.x() && segs[k].a.y() == segs[k].b.y();
        // Across the travel: from the first to the last lowered pixel cell (centres ± h/2).
        double w = omax[k] >= omin[k] ? omax[k] - omin[k] + P.h : 0;
        if (vertical && vol[k] > 0) w = kInf;  // a plunge engages all around: the cutting diameter
        double& wl = width[static_cast<size_t>(segs[k].load) - po.firstLoad];
        wl = std::max(wl, w);
      }
      for (size_t l = po.firstLoad; l < po.endLoad; ++l) {
        MoveLoad& L = res.moves[l];
        FinishLoad(L, *po.cutter, width[l - po.firstLoad]);
        op.removedMm3 += L.removedMm3;
        if (L.removedMm3 > 0) op.cuttingTimeS += L.timeS;
        op.maxMrrMm3PerMin = std::max(op.maxMrrMm3PerMin, L.mrrMm3PerMin);
      }
      // Collisions: the deepest per move and kind (of equal depths, the lowest y, then x: the
      // same whichever strips found them).
      std::vector<ColRec>& cols = po.cols;
      std::sort(cols.begin(), cols.end(), [&](const ColRec& a, const ColRec& b) {
        const int32_t la = segs[static_cast<size_t>(a.seg)].load, lb = segs[static_cast<size_t>(b.seg)].load;
        if (la != lb) return la < lb;
        if (a.kind != b.kind) return a.kind < b.kind;
        if (a.depth != b.depth) return a.depth > b.depth;
        return a.y != b.y ? a.y < b.y : a.x < b.x;
      });
      for (size_t c = 0; c < cols.size(); ++c) {
        const int32_t load = segs[static_cast<size_t>(cols[c].seg)].load;
        if (c > 0 && segs[static_cast<size_t>(cols[c - 1].seg)].load == load && cols[c - 1].kind == cols[c].kind) continue;
        const MoveLoad& L = res.moves[static_cast<size_t>(load)];
        res.collisions.push_back({cols[c].kind, L.move, L.line, cols[c].x, cols[c].y, cols[c].depth});
      }
    }
    for (size_t l = po.firstLoad; l < po.endLoad; ++l)
      if (!res.moves[l].rapid) op.feedTimeS += res.moves[l].timeS;
    res.removedMm3 += op.removedMm3;
    if (po.deviation) op.deviation = po.deviation->Finish();
    res.operations.push_back(op);
  }
  P.ops.clear();
  return res;
}

gbuf::Expected<SimResult> Simulate(Raster<double>& stock, const Toolpath& program, const ToolTable& tools,
                                   const SimOptions& opt) {
  auto plan = TiledSimulation::Plan(program, tools, opt);
  if (!plan) return plan.status();
  Raster<int32_t> owner;
  if (opt.trackOwner) owner = Raster<int32_t>(stock.grid(), -1);
  (*plan)->Sweep(stock, opt.trackOwner ? &owner : nullptr, stock.grid(), 0, 0, stock.grid().ny, opt.part);
  SimResult res = (*plan)->Finish();
  res.owner = std::move(owner);
  return res;
}

void AppendGougePixels(const Raster<double>& dev, const Raster<int32_t>* owner, int rowLo, int rowHi, const Grid& g,
                       int row0, double tolMm, std::vector<GougePixel>& out) {
  for (int j = rowLo; j < rowHi; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double d = dev.at(i, j);
      if (!(d < -tolMm)) continue;
      out.push_back({(static_cast<int64_t>(row0) + j) * g.nx + i, -d, owner && !owner->empty() ? owner->at(i, j) : -1,
                     g.cx(i), g.cy(row0 + j)});
    }
}

std::vector<Gouge> GougeRegions(std::vector<GougePixel> px, int64_t gridNx, size_t maxCount) {
  std::sort(px.begin(), px.end(), [](const GougePixel& a, const GougePixel& b) { return a.index < b.index; });
  const size_t n = px.size();
  std::vector<size_t> parent(n);
  for (size_t k = 0; k < n; ++k) parent[k] = k;
  auto find = [&](size_t k) {
    while (parent[k] != k) k = parent[k] = parent[parent[k]];
    return k;
  };
  auto at = [&](int64_t index) -> size_t {  // position of a pixel by its index, n if absent
    auto it = std::lower_bound(px.begin(), px.end(), index, [](const GougePixel& a, int64_t v) { return a.index < v; });
    return it != px.end() && it->index == index ? static_cast<size_t>(it - px.begin()) : n;
  };
  // 8-connected: join each pixel with its neighbours already seen (left, and the three below).
  for (size_t k = 0; k < n; ++k) {
    const int64_t i = px[k].index % gridNx, j = px[k].index / gridNx;
    const int64_t nb[4][2] = {{i - 1, j}, {i - 1, j - 1}, {i, j - 1}, {i + 1, j - 1}};
    for (const auto& q : nb) {
      if (q[0] < 0 || q[0] >= gridNx || q[1] < 0) continue;
      const size_t m = at(q[1] * gridNx + q[0]);
      if (m == n) continue;
      const size_t a = find(k), b = find(m);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);  // the root is the region's first pixel
    }
  }
  std::vector<Gouge> out;
  std::vector<size_t> slot(n, SIZE_MAX);
  std::vector<int64_t> first;
  for (size_t k = 0; k < n; ++k) {  // in row-major order: of equal depths the first is kept
    const size_t r = find(k);
    if (slot[r] == SIZE_MAX) {
      slot[r] = out.size();
      Gouge gg;
      gg.x0 = gg.x1 = px[k].x;
      gg.y0 = gg.y1 = px[k].y;
      out.push_back(gg);
      first.push_back(px[k].index);
    }
    Gouge& gg = out[slot[r]];
    ++gg.pixels;
    gg.x0 = std::min(gg.x0, px[k].x);
    gg.x1 = std::max(gg.x1, px[k].x);
    gg.y0 = std::min(gg.y0, px[k].y);
    gg.y1 = std::max(gg.y1, px[k].y);
    if (px[k].depthMm > gg.depthMm) {
      gg.depthMm = px[k].depthMm;
      gg.x = px[k].x;
      gg.y = px[k].y;
      gg.move = px[k].move;
    }
  }
  std::vector<size_t> order(out.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return out[a].depthMm != out[b].depthMm ? out[a].depthMm > out[b].depthMm : first[a] < first[b];
  });
  std::vector<Gouge> sorted;
  for (size_t k = 0; k < order.size() && k < maxCount; ++k) sorted.push_back(out[order[k]]);
  return sorted;
}

std::vector<Gouge> FindGouges(const Raster<double>& dev, const Raster<int32_t>* owner, double tolMm,
                              size_t maxCount) {
  std::vector<GougePixel> px;
  AppendGougePixels(dev, owner, 0, dev.grid().ny, dev.grid(), 0, tolMm, px);
  return GougeRegions(std::move(px), dev.grid().nx, maxCount);
}

}  // namespace cam

#include "cam/simulate.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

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
constexpr int kBand = 16;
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
void CheckDisc(const Raster<double>& stock, const Seg& s, const Disc& d, double cutRadius, double fluteLength,
               int ja, int jb, double tol, Collision::Kind kind, int32_t segIndex, std::vector<ColRec>& out) {
  const Grid& g = stock.grid();
  const double r = d.prof.radius();
  int i0, i1, j0, j1;
  double bx0, by0, bx1, by1;
  SegBox(s, bx0, by0, bx1, by1);
  Span(bx0 - r, bx1 + r, g.x0, g.h, 0, g.nx - 1, i0, i1);
  Span(by0 - r, by1 + r, g.y0, g.h, ja, jb, j0, j1);
  const double zLow = std::min(s.a.z(), s.b.z()) + d.offset;
  ColRec best{segIndex, kind, tol, 0, 0};
  bool any = false;
  for (int j = j0; j <= j1; ++j) {
    const double* row = stock.row(j);
    for (int i = i0; i <= i1; ++i) {
      if (row[i] - zLow <= best.depth) continue;  // cannot beat the best (nor the tolerance)
      if (row[i] <= HighestWithin(s, g.cx(i), g.cy(j), cutRadius) + fluteLength + tol) continue;
      double env;
      if (s.arc) {
        const double rho = ArcDistance(s, g.cx(i), g.cy(j));
        env = rho <= r ? s.a.z() + d.prof.Height(rho) + d.offset : kInf;
      } else {
        env = SegmentLowerEnvelope(d.prof, g.cx(i), g.cy(j), s.a, s.b).value + d.offset;
      }
      if (row[i] - env > best.depth) {
        best.depth = row[i] - env;
        best.x = g.cx(i);
        best.y = g.cy(j);
        any = true;
      }
    }
  }
  if (any) out.push_back(best);
}

// Sweeps one operation's segments (one tool) over the stock, band by band in parallel, each band
// taking the segments in order.
void SweepBands(Raster<double>& stock, Raster<int32_t>* owner, const std::vector<Seg>& segs,
                const std::vector<int64_t>& loadMove, const ToolGeom& tg, const SimOptions& opt,
                std::vector<Rec>& recs, std::vector<ColRec>& cols, int64_t& updates) {
  const Grid& g = stock.grid();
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
    if (!(yhi >= g.y0) || !(ylo <= g.y0 + g.ny * g.h)) continue;  // off the grid, or NaN
    Span(ylo, yhi, g.y0, g.h, 0, g.ny - 1, jlo, jhi);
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
        CheckDisc(stock, s, tg.shank, R, tg.cutter->fluteLengthMm, jb0, jb1, opt.collisionTolMm,
                  Collision::Kind::kShank, k, myCols);
      if (tg.holder.on && bandMax > zLow + tg.holder.offset + opt.collisionTolMm)
        CheckDisc(stock, s, tg.holder, R, tg.cutter->fluteLengthMm, jb0, jb1, opt.collisionTolMm,
                  Collision::Kind::kHolder, k, myCols);
      int i0, i1, ja, jb;
      double bx0, by0, bx1, by1;
      SegBox(s, bx0, by0, bx1, by1);
      Span(bx0 - R, bx1 + R, g.x0, g.h, 0, g.nx - 1, i0, i1);
      Span(by0 - R, by1 + R, g.y0, g.h, jb0, jb1, ja, jb);
      const double dx = s.b.x() - s.a.x(), dy = s.b.y() - s.a.y(), L2 = dx * dx + dy * dy;
      const double L = std::sqrt(L2);
      const double nx = L > 0 ? -dy / L : 0, ny = L > 0 ? dx / L : 0;  // unit normal, left of travel
      Rec rec{k, 0, 0, kInf, -kInf};
      ColRec rapid{k, s.spindleOff && !s.rapid ? Collision::Kind::kSpindleOff : Collision::Kind::kRapid,
                   opt.collisionTolMm, 0, 0};
      ColRec floorCol{k, Collision::Kind::kFloor, opt.collisionTolMm, 0, 0};
      bool crash = false, throughFloor = false;
      const int32_t mv = static_cast<int32_t>(loadMove[static_cast<size_t>(s.load)]);
      for (int j = ja; j <= jb; ++j) {
        double* row = stock.row(j);
        int32_t* own = owner ? owner->row(j) : nullptr;
        const double py = g.cy(j);
        for (int i = i0; i <= i1; ++i) {
          if (row[i] == kNoHit) continue;
          // The swept tool is nowhere above this pixel lower than the move's low end plus the
          // profile at the pixel's distance from the move: material already below that stays.
          const double px = g.cx(i);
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
    total += local;
  });
  updates += total.load();
  for (auto& v : bandRecs) recs.insert(recs.end(), v.begin(), v.end());
  for (auto& v : bandCols) cols.insert(cols.end(), v.begin(), v.end());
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

gbuf::Expected<SimResult> Simulate(Raster<double>& stock, const Toolpath& program, const ToolTable& tools,
                                   const SimOptions& opt) {
  const Grid& g = stock.grid();
  SimResult res;
  if (opt.trackOwner) res.owner = Raster<int32_t>(g, -1);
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
  std::vector<int64_t> loadMove;  // per load: its program move (for the owner raster)
  size_t opFirstLoad = 0;
  Operation op;
  op.tool = firstTool;
  op.toolSpec = cutter ? cutter->Spec() : "";
  op.firstMove = 0;

  auto flush = [&](int64_t endMove) -> void {
    op.endMove = endMove;
    res.segments += static_cast<int64_t>(segs.size());
    if (cutter && !segs.empty()) {
      const ToolGeom tg = GeomOf(*cutter);
      res.shankChecked = res.shankChecked || tg.shank.on;
      res.holderChecked = res.holderChecked || tg.holder.on;
      std::vector<Rec> recs;
      std::vector<ColRec> cols;
      SweepBands(stock, opt.trackOwner ? &res.owner : nullptr, segs, loadMove, tg, opt, recs, cols, res.pixelUpdates);
      // Per segment over the bands, then per move.
      std::vector<double> vol(segs.size(), 0), depth(segs.size(), 0), omin(segs.size(), kInf), omax(segs.size(), -kInf);
      for (const Rec& r : recs) {
        const size_t k = static_cast<size_t>(r.seg);
        vol[k] += r.vol;
        depth[k] = std::max(depth[k], r.depth);
        omin[k] = std::min(omin[k], r.offMin);
        omax[k] = std::max(omax[k], r.offMax);
      }
      const double h2 = g.h * g.h;
      std::vector<double> width(res.moves.size() - opFirstLoad, 0);
      for (size_t k = 0; k < segs.size(); ++k) {
        MoveLoad& L = res.moves[static_cast<size_t>(segs[k].load)];
        L.removedMm3 += vol[k] * h2;
        L.axialDepthMm = std::max(L.axialDepthMm, depth[k]);
        const bool vertical = segs[k].a.x() == segs[k].b.x() && segs[k].a.y() == segs[k].b.y();
        // Across the travel: from the first to the last lowered pixel cell (centres ± h/2).
        double w = omax[k] >= omin[k] ? omax[k] - omin[k] + g.h : 0;
        if (vertical && vol[k] > 0) w = kInf;  // a plunge engages all around: the cutting diameter
        double& wl = width[static_cast<size_t>(segs[k].load) - opFirstLoad];
        wl = std::max(wl, w);
      }
      for (size_t l = opFirstLoad; l < res.moves.size(); ++l) {
        MoveLoad& L = res.moves[l];
        FinishLoad(L, *cutter, width[l - opFirstLoad]);
        op.removedMm3 += L.removedMm3;
        if (L.removedMm3 > 0) op.cuttingTimeS += L.timeS;
        op.maxMrrMm3PerMin = std::max(op.maxMrrMm3PerMin, L.mrrMm3PerMin);
      }
      // Collisions: the deepest per move and kind.
      std::sort(cols.begin(), cols.end(), [&](const ColRec& a, const ColRec& b) {
        const int32_t la = segs[static_cast<size_t>(a.seg)].load, lb = segs[static_cast<size_t>(b.seg)].load;
        return la != lb ? la < lb : a.kind != b.kind ? a.kind < b.kind : a.depth > b.depth;
      });
      for (size_t c = 0; c < cols.size(); ++c) {
        const int32_t load = segs[static_cast<size_t>(cols[c].seg)].load;
        if (c > 0 && segs[static_cast<size_t>(cols[c - 1].seg)].load == load && cols[c - 1].kind == cols[c].kind) continue;
        const MoveLoad& L = res.moves[static_cast<size_t>(load)];
        res.collisions.push_back({cols[c].kind, L.move, L.line, cols[c].x, cols[c].y, cols[c].depth});
      }
    }
    for (size_t l = opFirstLoad; l < res.moves.size(); ++l)
      if (!res.moves[l].rapid) op.feedTimeS += res.moves[l].timeS;
    res.removedMm3 += op.removedMm3;
    if (opt.part) op.deviation = MeasureDeviation(stock, *opt.part, opt.region, opt.gougeTolMm);
    if (res.moves.size() > opFirstLoad) res.operations.push_back(op);  // operations that move the tool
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
    L.op = static_cast<int32_t>(res.operations.size());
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
        loadMove.push_back(L.move);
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
    loadMove.push_back(L.move);
    cur = EndOf(m, cur);
  }
  flush(static_cast<int64_t>(moves.size()));
  return res;
}

std::vector<Gouge> FindGouges(const Raster<double>& dev, const Raster<int32_t>* owner, double tolMm,
                              size_t maxCount) {
  const Grid& g = dev.grid();
  std::vector<Gouge> out;
  Raster<uint8_t> seen(g, 0);
  std::vector<std::pair<int, int>> stack;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      if (seen.at(i, j) || !(dev.at(i, j) < -tolMm)) continue;
      Gouge gg;
      gg.x0 = gg.x1 = g.cx(i);
      gg.y0 = gg.y1 = g.cy(j);
      stack.assign(1, {i, j});
      seen.at(i, j) = 1;
      while (!stack.empty()) {
        const auto [a, b] = stack.back();
        stack.pop_back();
        ++gg.pixels;
        const double d = -dev.at(a, b);
        gg.x0 = std::min(gg.x0, g.cx(a));
        gg.x1 = std::max(gg.x1, g.cx(a));
        gg.y0 = std::min(gg.y0, g.cy(b));
        gg.y1 = std::max(gg.y1, g.cy(b));
        if (d > gg.depthMm) {
          gg.depthMm = d;
          gg.x = g.cx(a);
          gg.y = g.cy(b);
          gg.move = owner && !owner->empty() ? owner->at(a, b) : -1;
        }
        for (int nb = -1; nb <= 1; ++nb)
          for (int na = -1; na <= 1; ++na) {
            const int u = a + na, v = b + nb;
            if (u < 0 || v < 0 || u >= g.nx || v >= g.ny || seen.at(u, v) || !(dev.at(u, v) < -tolMm)) continue;
            seen.at(u, v) = 1;
            stack.push_back({u, v});
          }
      }
      out.push_back(gg);
    }
  std::sort(out.begin(), out.end(), [](const Gouge& a, const Gouge& b) { return a.depthMm > b.depthMm; });
  if (out.size() > maxCount) out.resize(maxCount);
  return out;
}

}  // namespace cam

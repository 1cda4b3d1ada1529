#include "cam/cycle_time.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cam {

using toolpath::Arc;
using toolpath::ArcPointsN;
using toolpath::ArcSweep;
using toolpath::Coolant;
using toolpath::Drill;
using toolpath::Dwell;
using toolpath::EndOf;
using toolpath::ExpandDrill;
using toolpath::Feed;
using toolpath::Move;
using toolpath::PlaneCoords;
using toolpath::Point3;
using toolpath::Rapid;
using toolpath::Spindle;
using toolpath::SpindleDir;
using toolpath::ToPlane;
using toolpath::ToolChange;
using toolpath::Toolpath;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Block {
  double L = 0;
  double u[3] = {0, 0, 0};
  double vn = 0;        // nominal speed, mm/s
  double a = 0;         // acceleration along the block, mm/s²
  double entryMax = 0;  // junction limit on the entry speed
  bool stopBefore = false;
  size_t move = 0;
};

// grbl's limit_value_by_axis_maximum: the largest value along `u` no axis exceeds its limit in.
double AlongAxes(const double limit[3], const double u[3]) {
  double v = kInf;
  for (int i = 0; i < 3; ++i)
    if (u[i] != 0) v = std::min(v, limit[i] / std::fabs(u[i]));
  return v;
}

}  // namespace

double TrapezoidTime(double L, double vi, double vn, double vo, double a) {
  if (!(L > 0)) return 0;
  if (!(vn > 0)) return kInf;
  if (!(a > 0) || std::isinf(a)) return L / vn;
  vi = std::min(vi, vn);
  vo = std::min(vo, vn);
  const double accel = (vn * vn - vi * vi) / (2 * a), decel = (vn * vn - vo * vo) / (2 * a);
  if (accel + decel <= L) return (vn - vi) / a + (vn - vo) / a + (L - accel - decel) / vn;
  const double vp = std::max({std::sqrt(std::max(0.0, (2 * a * L + vi * vi + vo * vo) / 2)), vi, vo});
  return (vp - vi) / a + (vp - vo) / a;
}

CycleTime PlanCycleTime(const Toolpath& tp, const Kinematics& k) {
  CycleTime out;
  const auto& moves = tp.moves();
  out.moveS.assign(moves.size(), 0);
  std::vector<Block> blocks;
  bool stopNext = true;  // the program starts at rest
  double rapid[3];
  for (int i = 0; i < 3; ++i) rapid[i] = k.maxRateMmPerMin[i] / 60.0;

  auto addBlock = [&](const Point3& a, const Point3& b, double feedMmPerMin, bool isRapid, size_t move) {
    Block bl;
    const double d[3] = {b.x - a.x, b.y - a.y, b.z - a.z};
    bl.L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(bl.L > 0)) return;
    for (int i = 0; i < 3; ++i) bl.u[i] = d[i] / bl.L;
    const double axisCap = AlongAxes(rapid, bl.u);
    bl.vn = isRapid || !(feedMmPerMin > 0) ? axisCap : std::min(feedMmPerMin / 60.0, axisCap);
    bl.a = AlongAxes(k.accelMmPerS2, bl.u);
    bl.move = move;
    bl.stopBefore = stopNext;
    stopNext = false;
    out.naiveS += bl.L / bl.vn;
    blocks.push_back(bl);
  };
  auto sync = [&]() { stopNext = true; };

  Point3 cur = tp.start();
  std::vector<double> extraS(moves.size(), 0);  // dwells, tool changes, spindle starts
  bool spindleOn = false;
  for (size_t m = 0; m < moves.size(); ++m) {
    const Move& mv = moves[m];
    if (auto* r = std::get_if<Rapid>(&mv)) {
      addBlock(cur, r->to, 0, true, m);
    } else if (auto* f = std::get_if<Feed>(&mv)) {
      addBlock(cur, f->to, f->feedMmPerMin, false, m);
    } else if (auto* a = std::get_if<Arc>(&mv)) {
      Point3 p = cur;
      // As grbl's mc_arc cuts it: floor(½·|θ|·r / √(tol·(2r − tol))) segments (one at least).
      const PlaneCoords ps = ToPlane(cur, a->plane), pc = ToPlane(a->center, a->plane);
      const double r = std::hypot(ps.u - pc.u, ps.v - pc.v), tol = k.arcToleranceMm;
      const double seg = r > 0.5 * tol ? std::floor(0.5 * ArcSweep(cur, *a) * r / std::sqrt(tol * (2 * r - tol))) : 1;
      const int n = static_cast<int>(std::clamp(seg, 1.0, static_cast<double>(1 << 20)));
      for (const Point3& q : ArcPointsN(cur, *a, n)) {
        addBlock(p, q, a->feedMmPerMin, false, m);
        p = q;
      }
    } else if (auto* d = std::get_if<Drill>(&mv)) {
      Point3 p = cur;
      for (const Move& e : ExpandDrill(cur, *d)) {
        if (auto* er = std::get_if<Rapid>(&e)) addBlock(p, er->to, 0, true, m);
        if (auto* ef = std::get_if<Feed>(&e)) addBlock(p, ef->to, ef->feedMmPerMin, false, m);
        if (auto* dw = std::get_if<Dwell>(&e)) {
          sync();
          extraS[m] += dw->seconds;
        }
        p = EndOf(e, p);
      }
    } else if (auto* dw = std::get_if<Dwell>(&mv)) {
      sync();
      extraS[m] += dw->seconds;
    } else if (auto* sp = std::get_if<Spindle>(&mv)) {
      sync();
      const bool on = sp->dir != SpindleDir::kOff;
      if (on && !spindleOn) extraS[m] += k.spindleStartS;
      spindleOn = on;
    } else if (std::holds_alternative<ToolChange>(mv)) {
      sync();
      extraS[m] += k.toolChangeS;
    } else if (std::holds_alternative<Coolant>(mv)) {
      sync();
    } else if (auto* st = std::get_if<toolpath::Stop>(&mv)) {
      sync();  // the machine comes to rest
      ++(st->optional ? out.optionalStops : out.stops);
    }
    cur = EndOf(mv, cur);
  }

  // Junction limits (grbl 1.1 planner.c).
  for (size_t b = 0; b < blocks.size(); ++b) {
    Block& cb = blocks[b];
    if (cb.stopBefore || b == 0) {
      cb.entryMax = 0;
      continue;
    }
    const Block& pb = blocks[b - 1];
    const double cosTheta = -(pb.u[0] * cb.u[0] + pb.u[1] * cb.u[1] + pb.u[2] * cb.u[2]);
    double vj;
    if (cosTheta > 0.999999) {
      vj = 0;  // reversal
    } else if (cosTheta < -0.999999) {
      vj = kInf;  // straight on
    } else {
      double ju[3] = {cb.u[0] - pb.u[0], cb.u[1] - pb.u[1], cb.u[2] - pb.u[2]};
      const double n = std::sqrt(ju[0] * ju[0] + ju[1] * ju[1] + ju[2] * ju[2]);
      for (double& c : ju) c /= n;
      const double aj = AlongAxes(k.accelMmPerS2, ju);
      const double s = std::sqrt(0.5 * (1 - cosTheta));
      vj = std::sqrt(aj * k.junctionDeviationMm * s / (1 - s));
    }
    cb.entryMax = std::min({vj, pb.vn, cb.vn});
  }

  // Windowed plan: block b sees blocks b .. b + N − 1 (up to the next stop); the last must end at rest.
  // Blocks farther than the longest stopping distance vmax²/(2·amin) cannot bind: the window is
  // cut there too (exact, and it keeps deep look-ahead on fine blocks affordable).
  const size_t N = static_cast<size_t>(std::max(1, k.lookahead));
  double vmax = 0, amin = kInf;
  for (const Block& bl : blocks) {
    vmax = std::max(vmax, bl.vn);
    amin = std::min(amin, bl.a);
  }
  const double reach = amin > 0 && std::isfinite(amin) ? vmax * vmax / (2 * amin) : kInf;
  out.exitMmPerS.resize(blocks.size());
  double entry = 0;
  for (size_t b = 0; b < blocks.size(); ++b) {
    const Block& cb = blocks[b];
    if (cb.stopBefore) entry = 0;
    size_t last = std::min(b + N - 1, blocks.size() - 1);
    double ahead = 0;
    for (size_t j = b + 1; j <= last; ++j) {
      if (blocks[j].stopBefore) {
        last = j - 1;
        break;
      }
      ahead += blocks[j].L;
      if (ahead > reach) {
        last = j;
        break;
      }
    }
    double v = 0;
    for (size_t j = last; j > b; --j) v = std::min(blocks[j].entryMax, std::sqrt(v * v + 2 * blocks[j].a * blocks[j].L));
    const double exit = std::min({v, std::sqrt(entry * entry + 2 * cb.a * cb.L), cb.vn});
    const double t = TrapezoidTime(cb.L, entry, cb.vn, exit, cb.a);
    out.moveS[cb.move] += t;
    out.totalS += t;
    out.exitMmPerS[b] = exit;
    // The peak: cruise if reached, else the triangle's apex.
    const double vp = std::sqrt(std::max(0.0, (2 * cb.a * cb.L + entry * entry + exit * exit) / 2));
    out.peakMmPerS = std::max(out.peakMmPerS, std::min(cb.vn, vp));
    entry = exit;
  }
  for (size_t m = 0; m < moves.size(); ++m) {
    out.moveS[m] += extraS[m];
    out.totalS += extraS[m];
    out.naiveS += extraS[m];
  }
  out.blocks = static_cast<int64_t>(blocks.size());
  out.moveBlocks.assign(moves.size(), 0);
  for (const Block& bl : blocks) ++out.moveBlocks[bl.move];
  return out;
}

}  // namespace cam

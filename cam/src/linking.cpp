// Ordering and linking of runs into a program, with arc fitting (strategies.h).
#include <algorithm>
#include <cmath>
#include <limits>

#include "cam/strategies.h"

namespace cam {

using toolpath::Arc;
using toolpath::ArcPoints;
using toolpath::Comment;
using toolpath::Feed;
using toolpath::Move;
using toolpath::Plane;
using toolpath::Point3;
using toolpath::Rapid;
using toolpath::Spindle;
using toolpath::SpindleDir;
using toolpath::ToolChange;
using toolpath::Toolpath;
using toolpath::kAxisZ;

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

Point3 P(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// The highest stock within r of the segment a→b (xy), or −inf.
double StockMaxAlong(const gbuf::Raster<double>& s, const Eigen::Vector2d& a, const Eigen::Vector2d& b, double r) {
  const gbuf::Grid& g = s.grid();
  const double x0 = std::min(a.x(), b.x()) - r - g.h, x1 = std::max(a.x(), b.x()) + r + g.h;
  const double y0 = std::min(a.y(), b.y()) - r - g.h, y1 = std::max(a.y(), b.y()) + r + g.h;
  const int i0 = std::max(0, static_cast<int>(std::floor((x0 - g.x0) / g.h))), i1 = std::min(g.nx - 1, static_cast<int>(std::floor((x1 - g.x0) / g.h)));
  const int j0 = std::max(0, static_cast<int>(std::floor((y0 - g.y0) / g.h))), j1 = std::min(g.ny - 1, static_cast<int>(std::floor((y1 - g.y0) / g.h)));
  const Eigen::Vector2d d = b - a;
  const double L2 = d.squaredNorm();
  double mx = -std::numeric_limits<double>::infinity();
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const double v = s.at(i, j);
      if (v <= mx) continue;
      const Eigen::Vector2d q(g.cx(i), g.cy(j));
      const double t = L2 > 0 ? std::clamp((q - a).dot(d) / L2, 0.0, 1.0) : 0.0;
      if ((q - a - t * d).norm() <= r + g.h) mx = v;
    }
  return mx;
}

// Maximal sub-chains [i, j] of a run that lie in one plane (XZ, YZ or XY), in order.
struct Piece {
  size_t i, j;
  bool planar;
  Plane plane;
};
std::vector<Piece> PlanarPieces(const std::vector<Eigen::Vector3d>& pts) {
  std::vector<Piece> out;
  constexpr double kEps = 1e-9;
  size_t i = 0;
  while (i + 1 < pts.size()) {
    bool sy = true, sx = true, sz = true;
    size_t j = i;
    while (j + 1 < pts.size()) {
      const Eigen::Vector3d& q = pts[j + 1];
      const bool ny = sy && std::abs(q.y() - pts[i].y()) <= kEps, nx = sx && std::abs(q.x() - pts[i].x()) <= kEps,
                 nz = sz && std::abs(q.z() - pts[i].z()) <= kEps;
      if (!ny && !nx && !nz) break;
      sy = ny, sx = nx, sz = nz;
      ++j;
    }
    if (j == i) {  // no plane holds even two points (cannot happen: any two share one)
      out.push_back({i, i + 1, false, Plane::kXY});
      i = i + 1;
      continue;
    }
    out.push_back({i, j, j - i >= 2, sy ? Plane::kXZ : sx ? Plane::kYZ : Plane::kXY});
    i = j;
  }
  return out;
}

}  // namespace

gbuf::Expected<Toolpath> LinkRuns(std::vector<Run> runs, const ClSampler& cl, const LinkParams& p, LinkStats* st,
                                  Toolpath* unfitted) {
  for (double v : {p.safeZ, p.retractClearanceMm, p.feedMmPerMin, p.plungeMmPerMin})
    if (!std::isfinite(v)) return Status(ErrorCode::kNonFinite, "linking parameters are not finite");
  if (!(p.feedMmPerMin > 0) || !(p.plungeMmPerMin > 0)) return Status(ErrorCode::kInvalidArgument, "feeds must be > 0");
  runs.erase(std::remove_if(runs.begin(), runs.end(), [](const Run& r) { return r.pts.size() < 2; }), runs.end());
  LinkStats ls;
  ls.runs = static_cast<int64_t>(runs.size());
  if (runs.empty()) return Status(ErrorCode::kEmptyRegion, "the operation made no cut (nothing to machine in its region)");
  double top = -std::numeric_limits<double>::infinity();
  for (const Run& r : runs)
    for (const auto& q : r.pts) top = std::max(top, q.z());
  if (p.safeZ <= top)
    return Status(ErrorCode::kInvalidArgument, "safe Z " + std::to_string(p.safeZ) + " mm does not clear the path's highest tip position " +
                                                   std::to_string(top) + " mm");

  // Order: groups ascending; within a group, the nearest start next (either end of a reversible
  // run, any vertex of a loop).
  std::stable_sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.group < b.group; });
  std::vector<Run> ordered;
  ordered.reserve(runs.size());
  if (!p.order) {
    ordered = std::move(runs);
  } else {
    Eigen::Vector3d at = runs.front().pts.front();
    size_t g0 = 0;
    while (g0 < runs.size()) {
      size_t g1 = g0;
      while (g1 < runs.size() && runs[g1].group == runs[g0].group) ++g1;
      std::vector<uint8_t> used(g1 - g0, 0);
      for (size_t n = g0; n < g1; ++n) {
        double best = std::numeric_limits<double>::infinity();
        size_t bi = 0, bv = 0;
        bool brev = false;
        for (size_t k = g0; k < g1; ++k) {
          if (used[k - g0]) continue;
          const Run& r = runs[k];
          auto consider = [&](size_t v, bool rev) {
            const double d = (r.pts[v] - at).squaredNorm();
            if (d < best) best = d, bi = k, bv = v, brev = rev;
          };
          if (r.closed) {
            for (size_t v = 0; v + 1 < r.pts.size(); ++v) consider(v, false);
          } else {
            consider(0, false);
            if (r.reversible) consider(r.pts.size() - 1, true);
          }
        }
        used[bi - g0] = 1;
        Run r = std::move(runs[bi]);
        if (r.closed && bv > 0) {
          std::vector<Eigen::Vector3d> q(r.pts.begin() + static_cast<long>(bv), r.pts.end() - 1);
          q.insert(q.end(), r.pts.begin(), r.pts.begin() + static_cast<long>(bv) + 1);
          r.pts = std::move(q);
        }
        if (brev) std::reverse(r.pts.begin(), r.pts.end());
        at = r.pts.back();
        ordered.push_back(std::move(r));
      }
      g0 = g1;
    }
  }

  const Eigen::Vector3d& first = ordered.front().pts.front();
  Toolpath tp(Point3{first.x(), first.y(), p.safeZ});
  Toolpath raw(Point3{first.x(), first.y(), p.safeZ});
  // Every move but the fitted runs goes to both programs.
  struct Both {
    Toolpath& a;
    Toolpath* b;
    void Add(Move m) {
      if (b) b->Add(m);
      a.Add(std::move(m));
    }
  } both{tp, unfitted ? &raw : nullptr};
  for (const auto& c : p.comments) both.Add(Comment{c});
  both.Add(ToolChange{p.toolNumber, p.toolDescription});
  both.Add(Rapid{{first.x(), first.y(), p.safeZ}, kAxisZ});
  both.Add(Spindle{SpindleDir::kCw, p.spindleRpm});
  // Over the first run's start at the safe height before going down, as its own move: the
  // machine comes from wherever the last program or operation left it (at the safe height, after
  // the Z-only retract above), and a descent written with X and Y would cut diagonally across the
  // part from there (it did, from one operation of a job to the next).
  both.Add(Rapid{{first.x(), first.y(), p.safeZ}});
  const double R = p.profile.radius();
  // Down to a run's start from height zr over it: rapid to just above the stock there, then feed.
  auto descend = [&](const Eigen::Vector3d& s, double zr) {
    double approach = s.z();
    if (p.stock) approach = std::max(approach, StockMaxAlong(*p.stock, s.head<2>(), s.head<2>(), R) + p.retractClearanceMm);
    else approach = zr;
    approach = std::min(approach, zr);
    if (approach > s.z() && approach < zr) both.Add(Rapid{{s.x(), s.y(), approach}});
    both.Add(Feed{P(s), p.plungeMmPerMin});
  };
  Eigen::Vector3d cur(first.x(), first.y(), p.safeZ);
  bool started = false;
  for (const Run& r : ordered) {
    const Eigen::Vector3d& s = r.pts.front();
    if (!started) {
      descend(s, p.safeZ);
      started = true;
    } else {
      const double len = (s - cur).norm();
      bool stay = len <= p.stayDownMaxMm && cl.ChordGouge(cur, s) <= p.chordTolMm;
      if (stay && p.stock) stay = ChordGougeOnDepth(*p.stock, p.profile, cur, s) <= p.stayDownMaxCutMm;
      if (stay) {
        ++ls.stayDown;
        ls.airMm += len;
        both.Add(Feed{P(s), s.z() < cur.z() && s.head<2>() == cur.head<2>() ? p.plungeMmPerMin : p.feedMmPerMin});
      } else {
        ++ls.retracts;
        double zr = p.safeZ;
        if (p.stock)
          zr = std::min(p.safeZ, std::max({cur.z(), s.z(), StockMaxAlong(*p.stock, cur.head<2>(), s.head<2>(), R)}) + p.retractClearanceMm);
        zr = std::max(zr, std::max(cur.z(), s.z()));
        both.Add(Rapid{{cur.x(), cur.y(), zr}});
        both.Add(Rapid{{s.x(), s.y(), zr}});
        ls.airMm += (zr - cur.z()) + (s.head<2>() - cur.head<2>()).norm() + (zr - s.z());
        descend(s, zr);
      }
    }
    // The run, fitted with arcs plane by plane.
    ls.movesBeforeArcs += static_cast<int64_t>(r.pts.size()) - 1;
    auto emitLine = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      const bool down = b.z() < a.z() && b.x() == a.x() && b.y() == a.y();
      tp.Add(Feed{P(b), down ? p.plungeMmPerMin : p.feedMmPerMin});
    };
    auto emitRaw = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      const bool down = b.z() < a.z() && b.x() == a.x() && b.y() == a.y();
      raw.Add(Feed{P(b), down ? p.plungeMmPerMin : p.feedMmPerMin});
    };
    if (unfitted)
      for (size_t k = 1; k < r.pts.size(); ++k) emitRaw(r.pts[k - 1], r.pts[k]);
    for (const Piece& pc : PlanarPieces(r.pts)) {
      if (!pc.planar || !(p.arcs.tolMm > 0)) {
        for (size_t k = pc.i + 1; k <= pc.j; ++k) emitLine(r.pts[k - 1], r.pts[k]);
        continue;
      }
      std::vector<Eigen::Vector3d> chain(r.pts.begin() + static_cast<long>(pc.i), r.pts.begin() + static_cast<long>(pc.j) + 1);
      ArcFitOptions ao = p.arcs;
      if (pc.plane == Plane::kXY && !ao.accept) {
        // The arc as chords of sagitta 1e-6 mm, each checked against the model: the arc bulges
        // past its chords by at most that, which on a wall as steep as 84° moves the cut by
        // under 1e-5 mm (the margin the runner keeps below the tolerance it verifies). At 1e-4
        // a level arc on the relief's steep flank cut 4e-6 mm beyond the tolerance.
        ao.accept = [&](const Point3& from, const Arc& arc) {
          Point3 a = from;
          for (const Point3& q : ArcPoints(from, arc, 1e-6, 1 << 16)) {
            if (cl.ChordGouge({a.x, a.y, a.z}, {q.x, q.y, q.z}) > p.chordTolMm) return false;
            a = q;
          }
          return true;
        };
      }
      ArcFitStats as;
      std::vector<Move> mv = FitArcs(chain, pc.plane, p.feedMmPerMin, ao, &as);
      ls.arcs.movesIn += as.movesIn;
      ls.arcs.movesOut += as.movesOut;
      ls.arcs.arcs += as.arcs;
      ls.arcs.maxDeviationMm = std::max(ls.arcs.maxDeviationMm, as.maxDeviationMm);
      Eigen::Vector3d prev = chain.front();
      for (Move& m : mv) {
        if (auto* f = std::get_if<Feed>(&m)) {
          const Eigen::Vector3d b(f->to.x, f->to.y, f->to.z);
          if (b.z() < prev.z() && b.x() == prev.x() && b.y() == prev.y()) f->feedMmPerMin = p.plungeMmPerMin;
          prev = b;
        } else if (auto* a = std::get_if<Arc>(&m)) {
          prev = {a->to.x, a->to.y, a->to.z};
        }
        tp.Add(std::move(m));
      }
    }
    cur = r.pts.back();
  }
  both.Add(Rapid{{cur.x(), cur.y(), p.safeZ}, kAxisZ});
  ls.airMm += p.safeZ - cur.z();
  both.Add(Spindle{SpindleDir::kOff, 0});
  if (unfitted) *unfitted = std::move(raw);
  if (st) *st = ls;
  return tp;
}

}  // namespace cam

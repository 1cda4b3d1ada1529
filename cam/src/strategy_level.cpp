// Constant-z strategies: waterline (with flat floors) and z-level roughing (strategies.h).
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>

#include "cam/strategies.h"
#include "strategy_common.h"

namespace cam {

using gbuf::Contour;
using gbuf::DilateDisc;
using gbuf::DistanceToOutside;
using gbuf::IsoContours;
using gbuf::LabelRegions;
using gbuf::Mask;
using gbuf::Regions;

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

using detail::MaskAt;
using detail::Positive;

bool InBounds(const Bounds2& b, double x, double y) { return x >= b.x0 && x <= b.x1 && y >= b.y0 && y <= b.y1; }

// A chain at constant z made safe against `cl`: chords that cut more than tol are split at their
// midpoint (pushed to the free side, the left of travel, until the tip is clear) up to 5 times;
// what still cuts ends the piece. Points the tip cannot stand on are dropped.
struct SafeStats {
  int64_t refinements = 0, unresolved = 0;
};

bool TipClear(const ClSampler& cl, const Eigen::Vector2d& p, double z, double tol) { return cl.At(p.x(), p.y()) <= z + tol; }

void SafeSegment(const ClSampler& cl, const Eigen::Vector2d& a, const Eigen::Vector2d& b, double z, double tol,
                 int depth, std::vector<Eigen::Vector2d>& out, bool& broken, SafeStats& st) {
  if (cl.ChordGouge({a.x(), a.y(), z}, {b.x(), b.y(), z}) <= tol) {
    out.push_back(b);
    return;
  }
  const Eigen::Vector2d d = b - a;
  const double L = d.norm();
  if (depth >= 5 || L < 1e-6) {
    broken = true;
    ++st.unresolved;
    return;
  }
  ++st.refinements;
  const Eigen::Vector2d left(-d.y() / L, d.x() / L);
  Eigen::Vector2d m = 0.5 * (a + b);
  double push = 0.05 * L;
  int k = 0;
  while (!TipClear(cl, m, z, 0) && k < 8) m += push * left, push *= 1.6, ++k;
  if (k == 8) {
    broken = true;
    ++st.unresolved;
    return;
  }
  SafeSegment(cl, a, m, z, tol, depth + 1, out, broken, st);
  if (broken) return;
  SafeSegment(cl, m, b, z, tol, depth + 1, out, broken, st);
}

// Splits a closed or open chain (xy at height z) into safe pieces.
std::vector<std::vector<Eigen::Vector2d>> SafePieces(const ClSampler& cl, std::vector<Eigen::Vector2d> pts, bool closed,
                                                     double z, double tol, SafeStats& st) {
  std::vector<std::vector<Eigen::Vector2d>> pieces;
  if (pts.size() < 2) return pieces;
  if (closed) pts.push_back(pts.front());
  std::vector<Eigen::Vector2d> cur;
  for (size_t k = 0; k < pts.size(); ++k) {
    if (!TipClear(cl, pts[k], z, tol)) {
      if (cur.size() >= 2) pieces.push_back(std::move(cur));
      cur.clear();
      ++st.unresolved;
      continue;
    }
    if (cur.empty()) {
      cur.push_back(pts[k]);
      continue;
    }
    bool broken = false;
    std::vector<Eigen::Vector2d> add;
    SafeSegment(cl, cur.back(), pts[k], z, tol, 0, add, broken, st);
    if (broken) {
      if (cur.size() >= 2) pieces.push_back(std::move(cur));
      cur.assign(1, pts[k]);
    } else {
      cur.insert(cur.end(), add.begin(), add.end());
    }
  }
  if (cur.size() >= 2) pieces.push_back(std::move(cur));
  // A loop that survived whole and was cut at its seam only: join the last piece to the first.
  if (closed && pieces.size() >= 2 && (pieces.back().back() - pieces.front().front()).norm() < 1e-12) {
    auto& last = pieces.back();
    last.insert(last.end(), pieces.front().begin() + 1, pieces.front().end());
    pieces.front() = std::move(last);
    pieces.pop_back();
  }
  return pieces;
}

// Moves a contour point, which lies on a cell edge between a pixel centre below the level and
// one at or above it, to the free end's side of the crossing of the exact CL (bisection).
Eigen::Vector2d RefineOnEdge(const ClSampler& cl, const gbuf::Raster<double>& f, const Eigen::Vector2d& p, double z) {
  const gbuf::Grid& g = f.grid();
  const double u = (p.x() - g.x0) / g.h - 0.5, v = (p.y() - g.y0) / g.h - 0.5;
  const double ur = std::round(u), vr = std::round(v);
  Eigen::Vector2d A, B;
  if (std::abs(u - ur) < 1e-7) {
    const int i = static_cast<int>(ur), j = static_cast<int>(std::floor(v));
    if (!g.contains(i, j) || !g.contains(i, j + 1)) return p;
    A = {g.cx(i), g.cy(j)}, B = {g.cx(i), g.cy(j + 1)};
    if (f.at(i, j) >= z) std::swap(A, B);
  } else if (std::abs(v - vr) < 1e-7) {
    const int j = static_cast<int>(vr), i = static_cast<int>(std::floor(u));
    if (!g.contains(i, j) || !g.contains(i + 1, j)) return p;
    A = {g.cx(i), g.cy(j)}, B = {g.cx(i + 1), g.cy(j)};
    if (f.at(i, j) >= z) std::swap(A, B);
  } else {
    return p;
  }
  // A free (f < z), B blocked. The marching-squares point interpolates the CL map; the exact
  // crossing lies between it and B where the exact CL says it is clear, else between A and it:
  // bisect that part to 1/128 of the pitch, keeping the clear end.
  Eigen::Vector2d lo = A, hi = p;
  if (cl.At(p.x(), p.y()) <= z) lo = p, hi = B;
  for (int it = 0; it < 7; ++it) {
    const Eigen::Vector2d m = 0.5 * (lo + hi);
    (cl.At(m.x(), m.y()) <= z ? lo : hi) = m;
  }
  return lo;
}

std::vector<Eigen::Vector3d> Lift(const std::vector<Eigen::Vector2d>& xy, double z) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(xy.size());
  for (const auto& p : xy) out.emplace_back(p.x(), p.y(), z);
  return out;
}

// Cuts a polyline where the mask forbids its points (open pieces of ≥ 2 points).
std::vector<std::vector<Eigen::Vector2d>> MaskPieces(const std::vector<Eigen::Vector2d>& pts, bool closed, const Mask* mask,
                                                     const Bounds2& region) {
  std::vector<std::vector<Eigen::Vector2d>> out;
  std::vector<Eigen::Vector2d> cur;
  bool all = true;
  for (const auto& p : pts) {
    const bool ok = InBounds(region, p.x(), p.y()) && (!mask || MaskAt(*mask, p.x(), p.y()));
    if (ok) {
      cur.push_back(p);
    } else {
      all = false;
      if (cur.size() >= 2) out.push_back(std::move(cur));
      cur.clear();
    }
  }
  if (all) {
    out.push_back(pts);
    return out;  // whole (the caller keeps it closed)
  }
  if (cur.size() >= 2) out.push_back(std::move(cur));
  // The piece that runs through the seam of a loop.
  if (closed && out.size() >= 2 && InBounds(region, pts.front().x(), pts.front().y()) &&
      (!mask || MaskAt(*mask, pts.front().x(), pts.front().y())) && out.front().front() == pts.front() &&
      out.back().back() == pts.back()) {
    auto& last = out.back();
    last.insert(last.end(), out.front().begin(), out.front().end());
    out.front() = std::move(last);
    out.pop_back();
  }
  return out;
}

// The stretches of closed ring `pts` whose points lie where `reach` is set (the tool touches
// material there), each with whether it is the whole ring (still closed). Without a stock
// (`clip` false) the ring is one closed stretch.
std::vector<std::pair<std::vector<Eigen::Vector2d>, bool>> ReachPieces(const std::vector<Eigen::Vector2d>& pts,
                                                                         const Mask& reach, bool clip) {
  std::vector<std::pair<std::vector<Eigen::Vector2d>, bool>> out;
  if (!clip) {
    out.emplace_back(pts, true);
    return out;
  }
  const gbuf::Grid& g = reach.grid();
  auto in = [&](const Eigen::Vector2d& q) {
    const int i = std::clamp(static_cast<int>(std::floor((q.x() - g.x0) / g.h)), 0, g.nx - 1);
    const int j = std::clamp(static_cast<int>(std::floor((q.y() - g.y0) / g.h)), 0, g.ny - 1);
    return reach.at(i, j) != 0;
  };
  const size_t n = pts.size();
  size_t start = n;  // a point out of reach, where the stretches begin
  for (size_t k = 0; k < n; ++k)
    if (!in(pts[k])) {
      start = k;
      break;
    }
  if (start == n) {
    out.emplace_back(pts, true);
    return out;
  }
  std::vector<Eigen::Vector2d> cur;
  for (size_t m = 1; m <= n; ++m) {
    const Eigen::Vector2d& q = pts[(start + m) % n];
    if (in(q)) {
      // The stretch starts and ends one point out of reach, so the cut covers its whole span.
      if (cur.empty()) cur.push_back(pts[(start + m - 1) % n]);
      cur.push_back(q);
    } else if (!cur.empty()) {
      cur.push_back(q);
      out.emplace_back(std::move(cur), false);
      cur.clear();
    }
  }
  if (!cur.empty()) out.emplace_back(std::move(cur), false);
  return out;
}

// True when no stock stands above z within r of xy (the tool would enter air).
bool StockBelow(const gbuf::Raster<double>* stock, const Eigen::Vector2d& c, double R, double z) {
  if (!stock) return false;
  const gbuf::Grid& sg = stock->grid();
  const int i0 = std::max(0, static_cast<int>(std::floor((c.x() - R - sg.x0) / sg.h)) - 1);
  const int j0 = std::max(0, static_cast<int>(std::floor((c.y() - R - sg.y0) / sg.h)) - 1);
  for (int j = j0; j < sg.ny && sg.cy(j) <= c.y() + R + sg.h; ++j)
    for (int i = i0; i < sg.nx && sg.cx(i) <= c.x() + R + sg.h; ++i)
      if (std::hypot(sg.cx(i) - c.x(), sg.cy(j) - c.y()) <= R + sg.h && stock->at(i, j) > z + 1e-3) return false;
  return true;
}

// A descent from zFrom to zTo along `path` at slope tanA (round a closed path as often as
// needed; back and forth along an open one), then back to path[0] at zTo along the path.
std::vector<Eigen::Vector3d> RampAlong(const std::vector<Eigen::Vector2d>& path, bool closed, double zFrom, double zTo,
                                       double tanA) {
  std::vector<Eigen::Vector3d> out;
  out.emplace_back(path[0].x(), path[0].y(), zFrom);
  if (path.size() < 2) {
    out.emplace_back(path[0].x(), path[0].y(), zTo);
    return out;
  }
  // The walk as a sequence of indices.
  std::vector<size_t> walk;
  const size_t n = path.size();
  double z = zFrom;
  size_t at = 0;
  int dir = 1;
  std::vector<size_t> visited{0};
  for (int guard = 0; z > zTo && guard < 1000000; ++guard) {
    size_t next;
    if (closed) {
      next = (at + 1) % n;
    } else {
      if ((dir > 0 && at + 1 >= n) || (dir < 0 && at == 0)) dir = -dir;
      next = dir > 0 ? at + 1 : at - 1;
    }
    z = std::max(zTo, z - (path[next] - path[at]).norm() * tanA);
    out.emplace_back(path[next].x(), path[next].y(), z);
    at = next;
    visited.push_back(at);
  }
  // Back to the start at the level: closed paths go on round, open ones retrace.
  if (closed) {
    while (at != 0) {
      at = (at + 1) % n;
      out.emplace_back(path[at].x(), path[at].y(), zTo);
    }
  } else if (at != 0) {
    for (size_t k = visited.size() - 1; k-- > 0;) {
      if (visited[k] == visited[k + 1]) continue;
      out.emplace_back(path[visited[k]].x(), path[visited[k]].y(), zTo);
      if (visited[k] == 0) break;
    }
  }
  out.pop_back();  // path[0] at zTo comes with the run itself
  return out;
}

}  // namespace

std::vector<Contour> OffsetRings(const Mask& free, double firstOffsetMm, double stepoverMm, bool climb) {
  return OffsetRings(DistanceToOutside(free, true), firstOffsetMm, stepoverMm, climb);
}

std::vector<Contour> OffsetRings(const gbuf::Raster<double>& D, double firstOffsetMm, double stepoverMm, bool climb) {
  double maxD = 0;
  for (double v : D.values())
    if (std::isfinite(v)) maxD = std::max(maxD, v);
  gbuf::Raster<double> neg(D.grid(), 0.0);
  for (size_t k = 0; k < D.values().size(); ++k) neg.values()[k] = -D.values()[k];
  std::vector<Contour> rings;
  std::vector<double> levels;
  for (double d = firstOffsetMm; d < maxD; d += stepoverMm) levels.push_back(d);
  for (auto it = levels.rbegin(); it != levels.rend(); ++it) {
    // −D < −d: deeper than d, on the left: the wall (outside) is on the right = climb.
    auto cs = IsoContours(neg, -*it, true, 0);
    for (auto& c : cs) {
      if (!c.closed || c.pts.size() < 3) continue;
      if (!climb) std::reverse(c.pts.begin(), c.pts.end());
      rings.push_back(std::move(c));
    }
  }
  return rings;
}

std::vector<double> FlatHeights(const gbuf::Raster<double>& clMap, const Bounds2& region, double bottomZ, double topZ,
                                double minAreaMm2) {
  const gbuf::Grid& g = clMap.grid();
  std::map<int64_t, std::pair<int64_t, double>> hist;  // 1 µm buckets: count, highest value
  for (int j = 1; j + 1 < g.ny; ++j)
    for (int i = 1; i + 1 < g.nx; ++i) {
      const double v = clMap.at(i, j);
      // The bottom itself is the floor around the part (the fixture), not a flat of it.
      if (!std::isfinite(v) || v < bottomZ || v > topZ) continue;
      if (!InBounds(region, g.cx(i), g.cy(j))) continue;
      if (std::abs(clMap.at(i + 1, j) - v) > 1e-5 || std::abs(clMap.at(i - 1, j) - v) > 1e-5 ||
          std::abs(clMap.at(i, j + 1) - v) > 1e-5 || std::abs(clMap.at(i, j - 1) - v) > 1e-5)
        continue;
      auto& e = hist[static_cast<int64_t>(std::floor(v * 1000))];
      ++e.first;
      e.second = e.first == 1 ? v : std::max(e.second, v);
    }
  const int64_t need = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(minAreaMm2 / (g.h * g.h))));
  std::vector<double> out;
  for (auto it = hist.begin(); it != hist.end(); ++it) {
    int64_t c = it->second.first;
    double hi = it->second.second;
    auto nx = std::next(it);  // a flat straddling two buckets
    const bool pair = nx != hist.end() && nx->first == it->first + 1;
    if (pair) c += nx->second.first, hi = std::max(hi, nx->second.second);
    if (c >= need) {
      out.push_back(hi);
      if (pair) ++it;
    }
  }
  return out;
}

gbuf::Expected<std::vector<Run>> Waterline(const ClSampler& cl, const gbuf::Raster<double>& clMap,
                                           const WaterlineParams& p, WaterlineStats* st) {
  GBUF_RETURN_IF_ERROR(Positive(p.stepdownMm, "waterline step-down"));
  if (!std::isfinite(p.topZ) || !std::isfinite(p.bottomZ) || !(p.topZ >= p.bottomZ))
    return Status(ErrorCode::kInvalidArgument, "waterline levels need finite top >= bottom");
  if ((p.topZ - p.bottomZ) / p.stepdownMm > 100000) return Status(ErrorCode::kTooLarge, "more than 1e5 waterline levels");
  const gbuf::Grid& g = clMap.grid();
  WaterlineStats ws;

  // Levels: bottom + k·step-down below the top, and the flat levels of the CL map (pocket floors,
  // the part's own flats), each just above its flat so the tool stands on it.
  struct Level {
    double z;
    bool flat;
  };
  std::vector<Level> levels;
  for (double z = p.bottomZ + 1e-9; z < p.topZ - 1e-9; z += p.stepdownMm) levels.push_back({z, false});
  if (p.floorStepoverMm > 0)
    for (double v : FlatHeights(clMap, p.region, p.bottomZ + 1e-6, p.topZ + p.flatAboveTopMm, p.flatMinAreaMm2)) {
      const double z = v + 1e-9;
      bool dup = false;
      for (const Level& l : levels)
        if (l.flat && std::abs(l.z - z) < 2e-3) dup = true;
      if (!dup) levels.push_back({z, true});
    }
  std::sort(levels.begin(), levels.end(), [](const Level& a, const Level& b) { return a.z > b.z; });

  std::vector<Run> runs;
  int group = 0;
  for (const Level& L : levels) {
    ++ws.levels;
    if (L.flat) ++ws.flatLevels;
    const double z = L.z;
    std::vector<Contour> cs = IsoContours(clMap, z, false, p.minLoopMm);
    if (!p.climb)
      for (auto& c : cs) std::reverse(c.pts.begin(), c.pts.end());
    // Flat level: the floor's rings too, from the wall inward, where the CL map is at the flat.
    std::vector<Contour> floorRings;
    if (L.flat) {
      Mask free(g, 0), onFlat(g, 0);
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          const double v = clMap.at(i, j);
          free.at(i, j) = v <= z && InBounds(p.region, g.cx(i), g.cy(j));
          onFlat.at(i, j) = v <= z && v >= z - 2e-3;
        }
      const Mask near = DilateDisc(onFlat, 0.5 * p.floorStepoverMm + g.h);
      for (auto& r : OffsetRings(free, g.h, p.floorStepoverMm, p.climb)) {
        Contour kept;
        // Rings only where they pass over the flat (a floor, not the lower land around it).
        for (auto& piece : MaskPieces(r.pts, true, &near, p.region)) {
          Contour c;
          c.pts = std::move(piece);
          c.closed = false;
          floorRings.push_back(std::move(c));
        }
      }
    }
    std::vector<std::vector<Run>> per(cs.size() + floorRings.size());
    SafeStats total;
    std::vector<SafeStats> sst(per.size());
    tbb::parallel_for(size_t{0}, per.size(), [&](size_t k) {
      const bool isFloor = k >= cs.size();
      const Contour& c = isFloor ? floorRings[k - cs.size()] : cs[k];
      const std::vector<Eigen::Vector2d>& pts = c.pts;
      for (auto& piece : MaskPieces(pts, c.closed, isFloor ? nullptr : p.mask, p.region)) {
        const bool whole = c.closed && piece.size() == pts.size();
        if (!isFloor)
          for (auto& q : piece) q = RefineOnEdge(cl, clMap, q, z);
        for (auto& safe : SafePieces(cl, piece, whole, z, p.chordTolMm, sst[k])) {
          Run r;
          r.pts = Lift(safe, z);
          r.closed = whole && (safe.front() - safe.back()).norm() < 1e-12;
          r.kind = isFloor ? "floor" : "contour";
          per[k].push_back(std::move(r));
        }
      }
    });
    for (size_t k = 0; k < per.size(); ++k) {
      total.refinements += sst[k].refinements;
      total.unresolved += sst[k].unresolved;
      for (auto& r : per[k]) {
        ws.points += static_cast<int64_t>(r.pts.size());
        r.group = group;
        runs.push_back(std::move(r));
      }
    }
    ws.contours += static_cast<int64_t>(cs.size());
    ws.refinements += total.refinements;
    ws.unresolved += total.unresolved;
    ++group;
  }
  if (st) *st = ws;
  return runs;
}

gbuf::Expected<std::vector<Run>> Roughing(const ClSampler& cl, const gbuf::Raster<double>& clMap,
                                          const RoughingParams& p, RoughingStats* st) {
  GBUF_RETURN_IF_ERROR(Positive(p.stepdownMm, "roughing step-down"));
  GBUF_RETURN_IF_ERROR(Positive(p.stepoverMm, "roughing step-over"));
  GBUF_RETURN_IF_ERROR(Positive(p.toolRadiusMm, "roughing tool radius"));
  GBUF_RETURN_IF_ERROR(Positive(p.rampAngleDeg, "ramp angle"));
  if (p.rampAngleDeg > 90) return Status(ErrorCode::kInvalidArgument, "ramp angle must be <= 90 degrees");
  if (!std::isfinite(p.topZ) || !std::isfinite(p.bottomZ))
    return Status(ErrorCode::kNonFinite, "roughing levels are not finite");
  if (!(p.topZ > p.bottomZ)) return Status(ErrorCode::kEmptyRegion, "roughing: the stock top is not above the bottom");
  if ((p.topZ - p.bottomZ) / p.stepdownMm > 10000) return Status(ErrorCode::kTooLarge, "more than 1e4 roughing levels");
  const gbuf::Grid& g = clMap.grid();
  RoughingStats rs;
  double clMin = std::numeric_limits<double>::infinity();
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      if (InBounds(p.region, g.cx(i), g.cy(j))) clMin = std::min(clMin, clMap.at(i, j));
  const double bottom = std::max(p.bottomZ, clMin);
  std::vector<double> levels;
  for (double z = p.topZ - p.stepdownMm; z > bottom + 1e-9; z -= p.stepdownMm) levels.push_back(z);
  levels.push_back(bottom + 1e-9);
  if (p.flatMinAreaMm2 > 0) {
    // A level on each flat below the stock top (1e-9 above it, so the tool stands on the flat), in
    // place of a step-down level within 1e-3 mm of it.
    for (double v : FlatHeights(clMap, p.region, bottom + 1e-6, p.topZ - 1e-3, p.flatMinAreaMm2)) {
      const double z = v + 1e-9;
      bool dup = false;
      for (double& l : levels)
        if (std::abs(l - z) < 1e-3) l = std::max(l, z), dup = true;
      if (!dup) levels.push_back(z), ++rs.flatLevels;
    }
    std::sort(levels.begin(), levels.end(), std::greater<>());
  }
  const double tanA = std::tan(p.rampAngleDeg * M_PI / 180.0);

  std::vector<Run> runs;
  double zAbove = p.topZ;  // the level above (cleared), where an entry starts
  int group = 0;
  for (double z : levels) {
    ++rs.levels;
    Mask free(g, 0);
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) free.at(i, j) = clMap.at(i, j) <= z && InBounds(p.region, g.cx(i), g.cy(j));
    // Material at this level within the tool's reach.
    Mask reach(g, 1);
    if (p.stock) {
      Mask mat(p.stock->grid(), 0);
      for (size_t k = 0; k < mat.values().size(); ++k) mat.values()[k] = p.stock->values()[k] > z + 1e-3;
      // Dilated on the CL grid, which reaches beyond the stock's own grid by the tool radius:
      // a ring outside the stock that clears its edge must see the material it reaches.
      // (Grown first on the stock's grid, so a sliver of material between the CL grid's pixel
      // centres still lands on one.)
      const double hs = p.stock->grid().h;
      reach = DilateDisc(ResampleMask(DilateDisc(mat, 0.75 * g.h + hs), g), p.toolRadiusMm + hs + g.h);
    }
    bool any = false;
    for (size_t k = 0; k < free.values().size() && !any; ++k) any = free.values()[k] && reach.values()[k];
    if (!any) {
      zAbove = z;
      continue;
    }
    const Regions reg = LabelRegions(free);
    const gbuf::Raster<double> D = DistanceToOutside(free, true);
    std::vector<Contour> rings = OffsetRings(D, g.h, p.stepoverMm, p.climb);
    // Rings by region, innermost first (OffsetRings' order).
    std::vector<std::vector<const Contour*>> byRegion(static_cast<size_t>(reg.count));
    for (const Contour& c : rings) {
      const Eigen::Vector2d& q = c.pts.front();
      int best = -1;
      double bd = 1e300;
      // The nearest free pixel's label (the ring runs inside its region).
      const int i0 = static_cast<int>(std::floor((q.x() - g.x0) / g.h - 0.5)), j0 = static_cast<int>(std::floor((q.y() - g.y0) / g.h - 0.5));
      for (int dj = -1; dj <= 2; ++dj)
        for (int di = -1; di <= 2; ++di) {
          const int i = i0 + di, j = j0 + dj;
          if (!g.contains(i, j) || reg.label.at(i, j) < 0) continue;
          const double dd = std::hypot(g.cx(i) - q.x(), g.cy(j) - q.y());
          if (dd < bd) bd = dd, best = reg.label.at(i, j);
        }
      if (best >= 0) byRegion[static_cast<size_t>(best)].push_back(&c);
    }
    // Region centres: the deepest pixel of the distance field, and whether material is in reach.
    std::vector<double> cD(static_cast<size_t>(reg.count), -1);
    std::vector<Eigen::Vector2d> cP(static_cast<size_t>(reg.count));
    std::vector<uint8_t> hasMat(static_cast<size_t>(reg.count), 0);
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const int l = reg.label.at(i, j);
        if (l < 0) continue;
        if (reach.at(i, j)) hasMat[static_cast<size_t>(l)] = 1;
        if (D.at(i, j) > cD[static_cast<size_t>(l)]) cD[static_cast<size_t>(l)] = D.at(i, j), cP[static_cast<size_t>(l)] = {g.cx(i), g.cy(j)};
      }
    for (int l = 0; l < reg.count; ++l) {
      const auto& rl = byRegion[static_cast<size_t>(l)];
      if (!hasMat[static_cast<size_t>(l)] || rl.empty()) continue;
      Run run;
      run.kind = "ring";
      run.group = group;
      const double zs = zAbove + 0.5;  // entries start half a millimetre above the cleared level
      // Entry at xy: plunge where no material stands above the level within the tool's reach (or
      // the tool may plunge), else a helix around xy (room: rh), else a ramp along `path`.
      auto enter = [&](const Eigen::Vector2d& xy, double room, const std::vector<Eigen::Vector2d>& path, bool closedPath,
                       Run& into) -> Status {
        ++rs.entries;
        if (p.toolPlunges || StockBelow(p.stock, xy, p.toolRadiusMm, z)) {
          ++rs.plungeEntries;
          into.pts.emplace_back(path.front().x(), path.front().y(), z);
          return {};
        }
        if (p.entry == Entry::kPlunge)
          return Status(ErrorCode::kInvalidArgument, "roughing: entry = \"plunge\" into material at z " + std::to_string(z) +
                                                         " needs a tool that may plunge (plunge = true in its tool entry)");
        const double rh = std::min(p.helixRadiusMm > 0 ? p.helixRadiusMm : 0.4 * p.toolRadiusMm, room);
        if (p.entry == Entry::kHelix && rh >= 0.1 * p.toolRadiusMm) {
          ++rs.helixEntries;
          const double perTurn = 2 * M_PI * rh * tanA;
          const int turns = std::max(1, static_cast<int>(std::ceil((zs - z) / perTurn)));
          const int per = 48;
          for (int k = 0; k <= turns * per; ++k) {
            const double a = 2 * M_PI * k / per;
            into.pts.emplace_back(xy.x() + rh * std::cos(a), xy.y() + rh * std::sin(a), zs - (zs - z) * k / (turns * per));
          }
          for (int k = 1; k <= per; ++k) {  // one more turn at the level clears the helix's floor
            const double a = 2 * M_PI * k / per;
            into.pts.emplace_back(xy.x() + rh * std::cos(a), xy.y() + rh * std::sin(a), z);
          }
          return {};
        }
        ++rs.rampEntries;
        const auto ramp = RampAlong(path, closedPath, zs, z, tanA);
        into.pts.insert(into.pts.end(), ramp.begin(), ramp.end());
        return {};
      };
      const Eigen::Vector2d c = cP[static_cast<size_t>(l)];
      const std::vector<Eigen::Vector2d>& firstRing = rl.front()->pts;
      std::vector<Eigen::Vector2d> toFirst{c, firstRing.front()};
      GBUF_RETURN_IF_ERROR(enter(c, cD[static_cast<size_t>(l)] - 1.5 * g.h, p.entry == Entry::kHelix ? toFirst : firstRing,
                                 p.entry != Entry::kHelix, run));
      // Rings, innermost first, each joined to the next by a straight move at the level where
      // the move is safe; elsewhere a new run starts with an entry of its own (ramp on itself).
      for (const Contour* r : rl) {
        ++rs.rings;
        SafeStats ss;
        // With the stock known, only the stretches of the ring where the tool reaches material
        // are cut (rest roughing: a smaller tool after a larger one cuts what the larger left,
        // not air around the whole part).
        std::vector<std::vector<Eigen::Vector2d>> pieces;
        bool wholeRing = false;  // one piece that is the whole ring, still closed
        for (auto& inReach : ReachPieces(r->pts, reach, p.stock != nullptr)) {
          const bool closedIn = inReach.second;
          auto safe = SafePieces(cl, std::move(inReach.first), closedIn, z, p.chordTolMm, ss);
          // SafePieces closes a loop that survived whole (its last point is its first); a ring cut
          // once comes back as one open piece, and a ramp along it must not close it.
          wholeRing = closedIn && safe.size() == 1 && (safe.front().front() - safe.front().back()).norm() < 1e-9;
          for (auto& q : safe) pieces.push_back(std::move(q));
        }
        for (auto& piece : pieces) {
          const Eigen::Vector3d s(piece.front().x(), piece.front().y(), z);
          const bool joinable = cl.ChordGouge(run.pts.back(), s) <= p.chordTolMm &&
                                (run.pts.back().head<2>() - piece.front()).norm() <= 2 * p.stepoverMm + 2 * g.h;
          if (!joinable) {
            if (run.pts.size() >= 2) runs.push_back(std::move(run));
            run = Run{};
            run.kind = "ring";
            run.group = group;
            const bool closedPiece = wholeRing && pieces.size() == 1;
            GBUF_RETURN_IF_ERROR(enter(piece.front(), 0, piece, closedPiece, run));
          }
          for (const auto& q : piece) run.pts.emplace_back(q.x(), q.y(), z);
        }
      }
      if (run.pts.size() >= 2) runs.push_back(std::move(run));
    }
    zAbove = z;
    ++group;
  }
  if (st) *st = rs;
  return runs;
}

}  // namespace cam

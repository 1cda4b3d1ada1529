// 2-D and drilling operations: boundaries, holes, tabs, leads, drilling cycles (ops2d.h).
#include "cam/ops2d.h"

#include <algorithm>
#include <cmath>
#include <limits>


namespace cam {

using gbuf::ErrorCode;
using gbuf::Grid;
using gbuf::kNoHit;
using gbuf::Mask;
using gbuf::Status;

Mask Silhouette(const gbuf::Raster<double>& depth) {
  Mask m(depth.grid(), 0);
  for (size_t k = 0; k < m.values().size(); ++k) m.values()[k] = depth.values()[k] != kNoHit;
  return m;
}

Mask Enclosed(const Mask& m) {
  const Grid& g = m.grid();
  Mask inv(g, 0);
  for (size_t k = 0; k < inv.values().size(); ++k) inv.values()[k] = !m.values()[k];
  const gbuf::Regions reg = gbuf::LabelRegions(inv);
  std::vector<uint8_t> touches(static_cast<size_t>(reg.count), 0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int l = reg.label.at(i, j);
      if (l >= 0 && (i == 0 || j == 0 || i == g.nx - 1 || j == g.ny - 1)) touches[static_cast<size_t>(l)] = 1;
    }
  Mask out(g, 0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int l = reg.label.at(i, j);
      out.at(i, j) = l >= 0 && !touches[static_cast<size_t>(l)];
    }
  return out;
}

Mask FillEnclosed(const Mask& m) {
  Mask out = Enclosed(m);
  for (size_t k = 0; k < out.values().size(); ++k) out.values()[k] |= m.values()[k];
  return out;
}

Mask HeightBand(const gbuf::Raster<double>& depth, double zLo, double zHi) {
  Mask m(depth.grid(), 0);
  for (size_t k = 0; k < m.values().size(); ++k) {
    const double z = depth.values()[k];
    m.values()[k] = z != kNoHit && z >= zLo && z <= zHi;
  }
  return m;
}

Mask PolygonMask(const Grid& g, const std::vector<Eigen::Vector2d>& poly) {
  Mask m(g, 0);
  const size_t n = poly.size();
  if (n < 3) return m;
  std::vector<double> xs;
  for (int j = 0; j < g.ny; ++j) {
    const double y = g.cy(j);
    // Crossings of the row with the edges (half-open in y, so a vertex counts once).
    xs.clear();
    for (size_t k = 0; k < n; ++k) {
      const Eigen::Vector2d& a = poly[k];
      const Eigen::Vector2d& b = poly[(k + 1) % n];
      if ((a.y() <= y) == (b.y() <= y)) continue;
      xs.push_back(a.x() + (y - a.y()) * (b.x() - a.x()) / (b.y() - a.y()));
    }
    std::sort(xs.begin(), xs.end());
    for (size_t k = 0; k + 1 < xs.size(); k += 2)
      for (int i = 0; i < g.nx; ++i) {
        const double x = g.cx(i);
        if (x >= xs[k] && x < xs[k + 1]) m.at(i, j) = 1;
      }
  }
  return m;
}

const char* ContainmentName(Containment c) {
  switch (c) {
    case Containment::kCenter: return "center";
    case Containment::kInside: return "inside";
    case Containment::kOutside: return "outside";
  }
  return "?";
}

Mask BoundaryTips(const Mask& region, double offsetMm, Containment c, double toolRadiusMm) {
  Mask grown = offsetMm > 0 ? gbuf::DilateDisc(region, offsetMm) : offsetMm < 0 ? gbuf::ErodeDisc(region, -offsetMm) : region.Clone();
  switch (c) {
    case Containment::kCenter: return grown;
    case Containment::kInside: return gbuf::ErodeDisc(grown, toolRadiusMm);
    case Containment::kOutside: return gbuf::DilateDisc(grown, toolRadiusMm);
  }
  return grown;
}

std::vector<HoleRegion> ThroughHoleRegions(const gbuf::Raster<double>& depth) {
  const Grid& g = depth.grid();
  const Mask holes = Enclosed(Silhouette(depth));
  const gbuf::Regions reg = gbuf::LabelRegions(holes);
  // Distance to the part (the enclosed regions never touch the grid's border, so it does not count).
  const gbuf::Raster<double> dist = gbuf::DistanceToOutside(holes, false);
  std::vector<HoleRegion> out(static_cast<size_t>(reg.count));
  std::vector<double> sx(out.size(), 0), sy(out.size(), 0), deep(out.size(), -1);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int l = reg.label.at(i, j);
      if (l < 0) continue;
      const size_t L = static_cast<size_t>(l);
      sx[L] += g.cx(i), sy[L] += g.cy(j), ++out[L].pixels;
      if (dist.at(i, j) > deep[L]) deep[L] = dist.at(i, j), out[L].ix = g.cx(i), out[L].iy = g.cy(j);
    }
  for (size_t L = 0; L < out.size(); ++L) {
    HoleRegion& h = out[L];
    const double n = static_cast<double>(h.pixels);
    h.x = sx[L] / n, h.y = sy[L] / n;
    h.areaMm2 = n * g.h * g.h;
    h.inscribedDiameterMm = std::max(0.0, 2 * (deep[L] - 0.5 * g.h));
  }
  return out;
}

bool ToolFitsHole(const HoleRegion& hole, double toolDiameterMm, double pitchMm) {
  return hole.inscribedDiameterMm >= toolDiameterMm + 4 * pitchMm;
}

std::vector<Hole> FindHoles(const gbuf::Raster<double>& depth, const HoleSearch& s) {
  const Grid& g = depth.grid();
  const Mask holes = Enclosed(Silhouette(depth));
  const gbuf::Regions reg = gbuf::LabelRegions(holes);
  struct Acc {
    double sx = 0, sy = 0;
    int64_t n = 0;
  };
  std::vector<Acc> acc(static_cast<size_t>(reg.count));
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int l = reg.label.at(i, j);
      if (l < 0) continue;
      Acc& a = acc[static_cast<size_t>(l)];
      a.sx += g.cx(i), a.sy += g.cy(j), ++a.n;
    }
  const double tol = s.roundTolMm > 0 ? s.roundTolMm : g.h;
  std::vector<Hole> out;
  std::vector<double> lo(acc.size(), 1e300), hi(acc.size(), -1e300), top(acc.size(), -std::numeric_limits<double>::infinity());
  std::vector<Hole> cand(acc.size());
  for (size_t l = 0; l < acc.size(); ++l) {
    cand[l].pixels = acc[l].n;
    cand[l].x = acc[l].sx / static_cast<double>(acc[l].n);
    cand[l].y = acc[l].sy / static_cast<double>(acc[l].n);
    cand[l].diameterMm = 2 * std::sqrt(static_cast<double>(acc[l].n) * g.h * g.h / M_PI);
  }
  const int w = 2;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int l = reg.label.at(i, j);
      if (l < 0) continue;
      const size_t L = static_cast<size_t>(l);
      bool rim = false;
      for (int d = 0; d < 4; ++d) {
        const int ii = i + (d == 0) - (d == 1), jj = j + (d == 2) - (d == 3);
        if (!g.contains(ii, jj) || reg.label.at(ii, jj) != l) rim = true;
      }
      if (rim) {
        const double r = std::hypot(g.cx(i) - cand[L].x, g.cy(j) - cand[L].y);
        lo[L] = std::min(lo[L], r), hi[L] = std::max(hi[L], r);
        for (int jj = std::max(0, j - w); jj <= std::min(g.ny - 1, j + w); ++jj)
          for (int ii = std::max(0, i - w); ii <= std::min(g.nx - 1, i + w); ++ii)
            if (depth.at(ii, jj) != kNoHit) top[L] = std::max(top[L], depth.at(ii, jj));
      }
    }
  for (size_t l = 0; l < acc.size(); ++l) {
    Hole h = cand[l];
    const double r = 0.5 * h.diameterMm;
    h.topZ = top[l];
    h.roundnessMm = std::max(hi[l] - r, (r - std::sqrt(2.0) * g.h) - lo[l]);
    if (h.diameterMm < s.minDiameterMm || h.diameterMm > s.maxDiameterMm) continue;
    if (hi[l] > r + tol || lo[l] < r - std::sqrt(2.0) * g.h - tol) continue;
    out.push_back(h);
  }
  return out;
}

const char* DrillKindName(DrillKind k) {
  switch (k) {
    case DrillKind::kDrill: return "drill";
    case DrillKind::kSpot: return "spot";
    case DrillKind::kPeck: return "peck";
  }
  return "?";
}

gbuf::Expected<toolpath::Toolpath> DrillProgram(const std::vector<Eigen::Vector3d>& holes, const DrillParams& p) {
  if (holes.empty()) return Status(ErrorCode::kEmptyRegion, "no hole to drill");
  for (double v : {p.safeZ, p.retractZ, p.feedMmPerMin, p.peckMm, p.dwellS, p.spindleRpm})
    if (!std::isfinite(v)) return Status(ErrorCode::kNonFinite, "drilling parameter is not finite");
  if (!(p.feedMmPerMin > 0)) return Status(ErrorCode::kInvalidArgument, "drilling feed must be > 0");
  if (p.kind == DrillKind::kPeck && !(p.peckMm > 0)) return Status(ErrorCode::kInvalidArgument, "peck depth must be > 0");
  if (!(p.safeZ >= p.retractZ)) return Status(ErrorCode::kInvalidArgument, "drilling: safe Z below the R plane");
  // Nearest hole next, from the first.
  std::vector<Eigen::Vector3d> rest = holes, order;
  order.push_back(rest.front());
  rest.erase(rest.begin());
  while (!rest.empty()) {
    size_t best = 0;
    double bd = 1e300;
    for (size_t k = 0; k < rest.size(); ++k) {
      const double d = (rest[k].head<2>() - order.back().head<2>()).norm();
      if (d < bd) bd = d, best = k;
    }
    order.push_back(rest[best]);
    rest.erase(rest.begin() + static_cast<std::ptrdiff_t>(best));
  }
  for (const auto& h : order)
    if (!(h.z() < p.retractZ)) return Status(ErrorCode::kInvalidArgument, "a hole's bottom is not below the R plane");
  using toolpath::Point3;
  toolpath::Toolpath tp(Point3{order.front().x(), order.front().y(), p.safeZ});
  for (const auto& c : p.comments) tp.Add(toolpath::Comment{c});
  tp.Add(toolpath::ToolChange{p.toolNumber, p.toolDescription});
  tp.Add(toolpath::Rapid{{order.front().x(), order.front().y(), p.safeZ}, toolpath::kAxisZ});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, p.spindleRpm});
  tp.Add(toolpath::Rapid{{order.front().x(), order.front().y(), p.safeZ}});
  for (size_t k = 0; k < order.size(); ++k) {
    toolpath::Drill d;
    d.cycle = p.kind == DrillKind::kPeck ? toolpath::DrillCycle::kPeck
            : p.kind == DrillKind::kSpot ? toolpath::DrillCycle::kDwell : toolpath::DrillCycle::kDrill;
    d.x = order[k].x(), d.y = order[k].y();
    d.bottomZ = order[k].z();
    d.retractZ = p.retractZ;
    d.peckMm = p.kind == DrillKind::kPeck ? p.peckMm : 0;
    d.dwellS = p.kind == DrillKind::kSpot ? p.dwellS : 0;
    d.feedMmPerMin = p.feedMmPerMin;
    d.returnToInitial = true;
    d.initialZ = p.safeZ;
    tp.Add(d);
  }
  tp.Add(toolpath::Rapid{{order.back().x(), order.back().y(), p.safeZ}, toolpath::kAxisZ});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kOff, 0});
  return tp;
}

namespace {

// Cumulative arc length of a polyline (closed runs repeat their first point at the end).
std::vector<double> ArcLengths(const std::vector<Eigen::Vector3d>& pts) {
  std::vector<double> s(pts.size(), 0);
  for (size_t k = 1; k < pts.size(); ++k) s[k] = s[k - 1] + (pts[k].head<2>() - pts[k - 1].head<2>()).norm();
  return s;
}

}  // namespace

std::vector<Eigen::Vector2d> AddTabs(std::vector<Run>& runs, const TabParams& p) {
  std::vector<Eigen::Vector2d> centres;
  if (p.count <= 0) return centres;
  const double half = 0.5 * p.widthMm + p.toolRadiusMm;
  for (Run& r : runs) {
    if (!r.closed || r.pts.size() < 3) continue;
    const double z = r.pts.front().z();
    if (!(z < p.topZ)) continue;
    const std::vector<double> s = ArcLengths(r.pts);
    const double L = s.back();
    if (!(L > 2 * half * p.count)) continue;  // too short for its tabs
    if (centres.empty()) {
      // Evenly along the first contour that gets tabs.
      for (int k = 0; k < p.count; ++k) {
        const double sk = L * (k + 0.5) / p.count;
        const size_t at = static_cast<size_t>(std::lower_bound(s.begin(), s.end(), sk) - s.begin());
        centres.push_back(r.pts[std::min(at, r.pts.size() - 1)].head<2>());
      }
    }
    // Each centre's arc length on this contour: its nearest point.
    std::vector<double> sc;
    for (const auto& c : centres) {
      size_t best = 0;
      double bd = 1e300;
      for (size_t k = 0; k < r.pts.size(); ++k) {
        const double d = (r.pts[k].head<2>() - c).norm();
        if (d < bd) bd = d, best = k;
      }
      sc.push_back(s[best]);
    }
    auto inTab = [&](double sv) {
      for (double c : sc) {
        double d = std::fmod(sv - c + 1.5 * L, L) - 0.5 * L;
        if (std::abs(d) < half) return true;
      }
      return false;
    };
    // Split every segment at the tabs' ends; points in a tab stand at the tab's top.
    std::vector<double> cuts;
    for (double c : sc)
      for (double e : {c - half, c + half}) cuts.push_back(std::fmod(e + 2 * L, L));
    std::sort(cuts.begin(), cuts.end());
    std::vector<Eigen::Vector3d> out;
    auto put = [&](Eigen::Vector3d q, double sv) {
      q.z() = inTab(sv) ? std::max(q.z(), p.topZ) : q.z();
      if (!out.empty() && (out.back() - q).norm() < 1e-12) return;
      out.push_back(q);
    };
    put(r.pts.front(), 0);
    for (size_t k = 1; k < r.pts.size(); ++k) {
      const Eigen::Vector3d a = r.pts[k - 1], b = r.pts[k];
      for (double c : cuts) {
        if (!(c > s[k - 1] && c < s[k])) continue;
        const double t = (c - s[k - 1]) / (s[k] - s[k - 1]);
        const Eigen::Vector3d q = a + t * (b - a);
        // Both sides of the step: just before and just after the tab's end.
        put(q, c - 1e-9);
        put(q, c + 1e-9);
      }
      put(b, s[k]);
    }
    r.pts = std::move(out);
  }
  return centres;
}

void AddLeads(std::vector<Run>& runs, const ClSampler& cl, double radiusMm, double chordTolMm) {
  if (!(radiusMm > 0)) return;
  for (Run& r : runs) {
    if (!r.closed || r.pts.size() < 3) continue;
    const Eigen::Vector3d p0 = r.pts.front();
    Eigen::Vector2d t = r.pts[1].head<2>() - p0.head<2>();
    Eigen::Vector2d te = p0.head<2>() - r.pts[r.pts.size() - 2].head<2>();
    if (t.norm() < 1e-9 || te.norm() < 1e-9) continue;
    t.normalize(), te.normalize();
    const double z = p0.z();
    // The side away from the part: where the tool stands lower (free) at one radius off.
    const Eigen::Vector2d nl(-t.y(), t.x());
    const double zl = cl.At(p0.x() + radiusMm * nl.x(), p0.y() + radiusMm * nl.y());
    const double zr = cl.At(p0.x() - radiusMm * nl.x(), p0.y() - radiusMm * nl.y());
    const double sgn = zl <= zr ? 1 : -1;
    const Eigen::Vector2d n = sgn * nl, ne = sgn * Eigen::Vector2d(-te.y(), te.x());
    std::vector<Eigen::Vector3d> in, outPts;
    const int seg = 12;
    const Eigen::Vector2d c = p0.head<2>() + radiusMm * n, ce = p0.head<2>() + radiusMm * ne;
    for (int k = seg; k >= 1; --k) {
      const double th = 0.5 * M_PI * k / seg;
      const Eigen::Vector2d q = c + radiusMm * (-n * std::cos(th) - t * std::sin(th));
      in.emplace_back(q.x(), q.y(), z);
    }
    for (int k = 1; k <= seg; ++k) {
      const double th = 0.5 * M_PI * k / seg;
      const Eigen::Vector2d q = ce + radiusMm * (-ne * std::cos(th) + te * std::sin(th));
      outPts.emplace_back(q.x(), q.y(), z);
    }
    auto safe = [&](const std::vector<Eigen::Vector3d>& path, const Eigen::Vector3d& join, bool joinFirst) {
      Eigen::Vector3d prev = joinFirst ? join : path.front();
      for (size_t k = joinFirst ? 0 : 1; k < path.size(); ++k) {
        if (!cl.ChordWithin(prev, path[k], chordTolMm)) return false;
        prev = path[k];
      }
      return joinFirst || cl.ChordWithin(path.back(), join, chordTolMm);
    };
    const bool inOk = safe(in, p0, false), outOk = safe(outPts, p0, true);
    std::vector<Eigen::Vector3d> pts;
    if (inOk) pts = in;
    pts.insert(pts.end(), r.pts.begin(), r.pts.end());
    if (outOk) pts.insert(pts.end(), outPts.begin(), outPts.end());
    if (inOk || outOk) {
      r.pts = std::move(pts);
      r.closed = false;
      r.reversible = false;
    }
  }
}

double PlaneClModel::ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  return std::max(0.0, z_ - std::min(a.z(), b.z()));
}

double PolylineDistance(const std::vector<Eigen::Vector2d>& pl, double x, double y) {
  const Eigen::Vector2d q(x, y);
  double best = pl.empty() ? 1e300 : (pl.front() - q).norm();
  for (size_t k = 1; k < pl.size(); ++k) {
    const Eigen::Vector2d a = pl[k - 1], d = pl[k] - a;
    const double L2 = d.squaredNorm();
    const double t = L2 > 0 ? std::clamp((q - a).dot(d) / L2, 0.0, 1.0) : 0.0;
    best = std::min(best, (a + t * d - q).norm());
  }
  return best;
}

gbuf::Expected<Run> EngraveRun(const gbuf::Raster<double>& depth, const std::vector<Eigen::Vector2d>& pl, double depthMm,
                               double stepMm) {
  if (pl.size() < 2) return Status(ErrorCode::kInvalidArgument, "an engraving path needs at least two points");
  if (!(stepMm > 0) || !std::isfinite(depthMm)) return Status(ErrorCode::kInvalidArgument, "engraving step and depth must be finite, step > 0");
  const Grid& g = depth.grid();
  // The part's top at (x, y): the highest of the four pixel centres around it (never below it).
  auto top = [&](double x, double y, double& z) {
    const int i0 = static_cast<int>(std::floor((x - g.x0) / g.h - 0.5)), j0 = static_cast<int>(std::floor((y - g.y0) / g.h - 0.5));
    z = -std::numeric_limits<double>::infinity();
    for (int dj = 0; dj <= 1; ++dj)
      for (int di = 0; di <= 1; ++di)
        if (g.contains(i0 + di, j0 + dj) && depth.at(i0 + di, j0 + dj) != kNoHit) z = std::max(z, depth.at(i0 + di, j0 + dj));
    return std::isfinite(z);
  };
  Run r;
  r.kind = "engrave";
  for (size_t k = 1; k < pl.size(); ++k) {
    const Eigen::Vector2d a = pl[k - 1], b = pl[k];
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / stepMm)));
    for (int s = k == 1 ? 0 : 1; s <= n; ++s) {
      const Eigen::Vector2d q = a + (b - a) * (static_cast<double>(s) / n);
      double z = 0;
      if (!top(q.x(), q.y(), z))
        return Status(ErrorCode::kEmptyRegion, "the engraving path leaves the part at (" + std::to_string(q.x()) + ", " + std::to_string(q.y()) + ")");
      r.pts.emplace_back(q.x(), q.y(), z - depthMm);
    }
  }
  return r;
}

}  // namespace cam

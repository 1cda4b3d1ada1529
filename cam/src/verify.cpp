#include "cam/verify.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>

#include "cam/envelope.h"

namespace cam {

using gbuf::Grid;
using gbuf::kNoHit;
using gbuf::Raster;

gbuf::Raster<double> BoxStock(const Grid& g, double x0, double y0, double x1, double y1,
                              double zTop) {
  Raster<double> s(g, kNoHit);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      if (g.cx(i) >= x0 && g.cx(i) <= x1 && g.cy(j) >= y0 && g.cy(j) <= y1) s.at(i, j) = zTop;
  return s;
}

namespace {

struct Seg {
  Eigen::Vector3d a, b;
  int64_t move;
  bool rapid;
};

Eigen::Vector3d ToEigen(const Point3& p) { return {p.x, p.y, p.z}; }


// Chords of an arc with sagitta ≤ tol: the chord of angle θ on radius r sags r(1 − cos(θ/2)).
void SplitArc(const Point3& from, const Arc& arc, double tol, int64_t move,
              std::vector<Seg>& out) {
  const double sweep = ArcSweep(from, arc);
  const PlaneCoords s = ToPlane(from, arc.plane), e = ToPlane(arc.to, arc.plane),
                    c = ToPlane(arc.center, arc.plane);
  const double r = std::hypot(s.u - c.u, s.v - c.v);
  const double maxStep = r > tol ? 2 * std::acos(1 - tol / r) : sweep;
  const int n = std::max(1, static_cast<int>(std::ceil(sweep / std::max(maxStep, 1e-6))));
  const double a0 = std::atan2(s.v - c.v, s.u - c.u);
  const double dir = arc.clockwise ? -1 : 1;
  Eigen::Vector3d prev(from.x, from.y, from.z);
  for (int k = 1; k <= n; ++k) {
    const double t = static_cast<double>(k) / n;
    const double ang = a0 + dir * sweep * t;
    Eigen::Vector3d q = k == n ? Eigen::Vector3d(arc.to.x, arc.to.y, arc.to.z)
                               : ToEigen(FromPlane(c.u + r * std::cos(ang), c.v + r * std::sin(ang),
                                                   s.w + (e.w - s.w) * t, arc.plane));
    out.push_back({prev, q, move, false});
    prev = q;
  }
}

}  // namespace

void SweepToolpath(Raster<double>& stock, const Toolpath& program, const Profile& prof,
                   const SweepOptions& opt, SweepStats* stats) {
  const Grid& g = stock.grid();
  // Segments of every motion; a drilling cycle contributes its expanded moves under its own
  // move index, so a crash inside a cycle names the cycle.
  std::vector<Seg> segs;
  Point3 cur = program.start();
  auto add = [&](const Move& m, int64_t k) {
    if (auto* r = std::get_if<Rapid>(&m)) {
      segs.push_back({{cur.x, cur.y, cur.z}, {r->to.x, r->to.y, r->to.z}, k, true});
    } else if (auto* f = std::get_if<Feed>(&m)) {
      segs.push_back({{cur.x, cur.y, cur.z}, {f->to.x, f->to.y, f->to.z}, k, false});
    } else if (auto* a = std::get_if<Arc>(&m)) {
      SplitArc(cur, *a, opt.arcChordTolMm, k, segs);
    }
    cur = EndOf(m, cur);
  };
  for (size_t k = 0; k < program.moves().size(); ++k) {
    const Move& m = program.moves()[k];
    if (auto* d = std::get_if<Drill>(&m)) {
      for (const Move& e : ExpandDrill(cur, *d)) add(e, static_cast<int64_t>(k));
    } else {
      add(m, static_cast<int64_t>(k));
    }
  }

  constexpr int kBand = 16;
  const int nb = (g.ny + kBand - 1) / kBand;
  const double R = prof.radius();
  std::vector<std::vector<int32_t>> bins(static_cast<size_t>(nb));
  for (size_t k = 0; k < segs.size(); ++k) {
    const double ylo = std::min(segs[k].a.y(), segs[k].b.y()) - R, yhi = std::max(segs[k].a.y(), segs[k].b.y()) + R;
    const double jlo = std::floor((ylo - g.y0) / g.h - 0.5), jhi = std::ceil((yhi - g.y0) / g.h - 0.5);
    if (!(jhi >= 0) || !(jlo <= g.ny - 1)) continue;  // outside the grid, or NaN
    const int b0 = gbuf::ClampIndex(jlo, 0, g.ny - 1) / kBand;
    const int b1 = gbuf::ClampIndex(jhi, 0, g.ny - 1) / kBand;
    for (int b = b0; b <= b1; ++b) bins[static_cast<size_t>(b)].push_back(static_cast<int32_t>(k));
  }
  std::atomic<int64_t> updates{0};
  std::mutex mu;
  std::vector<int64_t> crashes;
  tbb::parallel_for(0, nb, [&](int b) {
    const int j0 = b * kBand, j1 = std::min(g.ny, j0 + kBand);
    int64_t local = 0;
    std::vector<int64_t> localCrashes;
    for (int32_t k : bins[static_cast<size_t>(b)]) {
      const Seg& s = segs[static_cast<size_t>(k)];
      const double xlo = std::min(s.a.x(), s.b.x()) - R, xhi = std::max(s.a.x(), s.b.x()) + R;
      const double ylo = std::min(s.a.y(), s.b.y()) - R, yhi = std::max(s.a.y(), s.b.y()) + R;
      const int i0 = gbuf::ClampIndex(std::floor((xlo - g.x0) / g.h - 0.5), 0, g.nx - 1);
      const int i1 = gbuf::ClampIndex(std::ceil((xhi - g.x0) / g.h - 0.5), -1, g.nx - 1);
      const int ja = gbuf::ClampIndex(std::floor((ylo - g.y0) / g.h - 0.5), j0, j1 - 1);
      const int jb = gbuf::ClampIndex(std::ceil((yhi - g.y0) / g.h - 0.5), j0 - 1, j1 - 1);
      bool crashed = false;
      const double zLow = std::min(s.a.z(), s.b.z());
      const double dx = s.b.x() - s.a.x(), dy = s.b.y() - s.a.y(), L2 = dx * dx + dy * dy;
      for (int j = ja; j <= jb; ++j) {
        double* row = stock.row(j);
        const double py = g.cy(j);
        for (int i = i0; i <= i1; ++i) {
          if (row[i] == kNoHit) continue;
          // The swept tool is nowhere above this pixel lower than the move's low end plus the
          // profile at the pixel's distance from the move: material already below that stays.
          const double px = g.cx(i);
          const double t = L2 > 0 ? std::clamp(((px - s.a.x()) * dx + (py - s.a.y()) * dy) / L2, 0.0, 1.0) : 0.0;
          const double rho = std::hypot(px - s.a.x() - t * dx, py - s.a.y() - t * dy);
          if (rho > R || row[i] <= zLow + prof.Height(rho)) continue;
          const double env = SegmentLowerEnvelope(prof, px, py, s.a, s.b).value;
          ++local;
          if (env < row[i]) {
            row[i] = env;
            crashed = crashed || s.rapid;
          }
        }
      }
      if (crashed) localCrashes.push_back(s.move);
    }
    updates += local;
    if (!localCrashes.empty()) {
      std::lock_guard<std::mutex> lock(mu);
      crashes.insert(crashes.end(), localCrashes.begin(), localCrashes.end());
    }
  });
  if (stats) {
    stats->segments = static_cast<int64_t>(segs.size());
    stats->pixelUpdates = updates.load();
    std::sort(crashes.begin(), crashes.end());
    crashes.erase(std::unique(crashes.begin(), crashes.end()), crashes.end());
    stats->rapidsIntoStock = std::move(crashes);
  }
}

DeviationStats MeasureDeviation(const Raster<double>& machined, const Raster<double>& part,
                                const Region& region, double gougeTolMm, Raster<double>* deviation) {
  const Grid& g = part.grid();
  DeviationStats st;
  if (deviation) *deviation = Raster<double>(g, std::numeric_limits<double>::quiet_NaN());
  std::vector<double> left;
  left.reserve(static_cast<size_t>(g.size()));
  double sum = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double zp = part.at(i, j), zm = machined.at(i, j);
      if (zp == kNoHit || zm == kNoHit || !region.Contains(g.cx(i), g.cy(j))) continue;
      const double d = zm - zp;
      if (deviation) deviation->at(i, j) = d;
      ++st.pixels;
      if (d < st.maxGougeMm) {
        st.maxGougeMm = d;
        st.gougeX = g.cx(i);
        st.gougeY = g.cy(j);
      }
      if (d < -gougeTolMm) ++st.gougePixels;
      const double l = std::max(0.0, d);
      left.push_back(l);
      sum += l;
      st.maxLeftoverMm = std::max(st.maxLeftoverMm, l);
    }
  if (!left.empty()) {
    // p95 as the nearest-rank percentile: the smallest value with ≥ 95% of samples at or below.
    const size_t rank = static_cast<size_t>(std::ceil(0.95 * static_cast<double>(left.size()))) - 1;
    std::nth_element(left.begin(), left.begin() + static_cast<std::ptrdiff_t>(rank), left.end());
    st.p95LeftoverMm = left[rank];
    st.meanLeftoverMm = sum / static_cast<double>(left.size());
  }
  return st;
}

}  // namespace cam

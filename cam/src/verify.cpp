#include "cam/verify.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>

#include "cam/simulate.h"

namespace cam {

using toolpath::Toolpath;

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

void SweepToolpath(Raster<double>& stock, const Toolpath& program, const Profile& prof,
                   const SweepOptions& opt, SweepStats* stats) {
  ToolTable tools;
  tools.fallback = Cutter{};
  tools.fallback->profile = prof;
  tools.fallback->diameterMm = 2 * prof.radius();
  SimOptions so;
  so.arcChordTolMm = opt.arcChordTolMm;
  so.trackOwner = false;
  so.collisionTolMm = 0;  // any material a rapid takes is a crash
  auto r = Simulate(stock, program, tools, so);  // cannot fail: the fallback serves every tool
  if (!stats || !r) return;
  stats->segments = r->segments;
  stats->pixelUpdates = r->pixelUpdates;
  stats->rapidsIntoStock.clear();
  for (const Collision& c : r->collisions)
    if (c.kind == Collision::Kind::kRapid) stats->rapidsIntoStock.push_back(c.move);
}

DeviationStats MeasureDeviation(const Raster<double>& machined, const Raster<double>& part,
                                const Region& region, double gougeTolMm, Raster<double>* deviation,
                                const Raster<int32_t>* cutBy) {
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
      if (cutBy && !cutBy->empty() && cutBy->at(i, j) < 0) continue;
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

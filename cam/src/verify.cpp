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

Raster<double> BoxStockRows(const Grid& whole, int row0, int rows, double x0, double y0, double x1, double y1,
                            double zTop) {
  Raster<double> s(whole.Sub(0, row0, whole.nx, rows), kNoHit);
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < whole.nx; ++i)
      if (whole.cx(i) >= x0 && whole.cx(i) <= x1 && whole.cy(row0 + j) >= y0 && whole.cy(row0 + j) <= y1)
        s.at(i, j) = zTop;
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

void DeviationAccumulator::Add(const Raster<double>& machined, const Raster<double>& part, const Region& region,
                               int rowLo, int rowHi, const Grid& g, int row0, Raster<double>* deviation,
                               const Raster<int32_t>* cutBy) {
  if (rowSum_.size() < static_cast<size_t>(row0 + rowHi)) rowSum_.resize(static_cast<size_t>(row0 + rowHi), 0.0);
  for (int j = rowLo; j < rowHi; ++j) {
    double& sum = rowSum_[static_cast<size_t>(row0 + j)];
    for (int i = 0; i < g.nx; ++i) {
      const double zp = part.at(i, j), zm = machined.at(i, j);
      if (zp == kNoHit || zm == kNoHit || !region.Contains(g.cx(i), g.cy(row0 + j))) continue;
      if (cutBy && !cutBy->empty() && cutBy->at(i, j) < 0) continue;
      const double d = zm - zp;
      if (deviation) deviation->at(i, j) = d;
      ++st_.pixels;
      const int64_t index = (static_cast<int64_t>(row0) + j) * g.nx + i;
      if (d < st_.maxGougeMm || (d == st_.maxGougeMm && d < 0 && index < gougeIndex_)) {
        st_.maxGougeMm = d;
        st_.gougeX = g.cx(i);
        st_.gougeY = g.cy(row0 + j);
        gougeIndex_ = index;
      }
      if (d < -gougeTolMm_) ++st_.gougePixels;
      const double l = std::max(0.0, d);
      left_.push_back(l);
      sum += l;
      st_.maxLeftoverMm = std::max(st_.maxLeftoverMm, l);
    }
  }
}

DeviationStats DeviationAccumulator::Finish() {
  DeviationStats st = st_;
  if (!left_.empty()) {
    // p95 as the nearest-rank percentile: the smallest value with ≥ 95% of samples at or below.
    const size_t rank = static_cast<size_t>(std::ceil(0.95 * static_cast<double>(left_.size()))) - 1;
    std::nth_element(left_.begin(), left_.begin() + static_cast<std::ptrdiff_t>(rank), left_.end());
    st.p95LeftoverMm = left_[rank];
    double sum = 0;  // rows in order, whatever order the strips came in
    for (double r : rowSum_) sum += r;
    st.meanLeftoverMm = sum / static_cast<double>(left_.size());
  }
  std::vector<double>().swap(left_);
  return st;
}

DeviationStats MeasureDeviation(const Raster<double>& machined, const Raster<double>& part,
                                const Region& region, double gougeTolMm, Raster<double>* deviation,
                                const Raster<int32_t>* cutBy) {
  const Grid& g = part.grid();
  if (deviation) *deviation = Raster<double>(g, std::numeric_limits<double>::quiet_NaN());
  DeviationAccumulator acc(gougeTolMm);
  acc.Reserve(g.size());
  acc.Add(machined, part, region, 0, g.ny, g, 0, deviation, cutBy);
  return acc.Finish();
}

}  // namespace cam

// Verification: simulate a program on a stock height field and compare with the part.
//
// The stock is the top of material at pixel centres (kNoHit where there is none). Each motion
// lowers it to the lowest point of the tool swept along the move, computed exactly at every pixel
// centre (SegmentLowerEnvelope: a capsule for a ball, a clipped disc for a flat). Arcs are split
// into chords whose sagitta is at most `arcChordTolMm` (stated in the result).
// Deviation = machined − part: negative is a gouge, positive is material left.
//
// Threads: bands of rows run in parallel; the result does not depend on the schedule (min is
// order-independent).
#pragma once

#include <cstdint>
#include <vector>

#include "cam/cutter.h"
#include "toolpath/toolpath.h"
#include "gbuf/gbuffer.h"

namespace cam {

gbuf::Raster<double> BoxStock(const gbuf::Grid& g, double x0, double y0, double x1, double y1,
                              double zTop);
// Rows [row0, row0 + rows) of BoxStock(whole, …), pixel centres the whole grid's.
gbuf::Raster<double> BoxStockRows(const gbuf::Grid& whole, int row0, int rows, double x0, double y0, double x1,
                                  double y1, double zTop);

struct SweepOptions {
  double arcChordTolMm = 0.001;
};

struct SweepStats {
  int64_t segments = 0;
  int64_t pixelUpdates = 0;  // envelope evaluations
  std::vector<int64_t> rapidsIntoStock;  // indices of rapid moves that cut material (crashes)
};

void SweepToolpath(gbuf::Raster<double>& stock, const toolpath::Toolpath& tp, const Profile& prof,
                   const SweepOptions& opt = {}, SweepStats* stats = nullptr);

struct Region {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool Contains(double x, double y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
};

struct DeviationStats {
  int64_t pixels = 0;           // pixels compared (part present, inside the region)
  double maxGougeMm = 0;        // most negative deviation, ≤ 0
  double gougeX = 0, gougeY = 0;  // where it is
  int64_t gougePixels = 0;      // deviation < −gougeTolMm
  double maxLeftoverMm = 0;
  double p95LeftoverMm = 0;
  double meanLeftoverMm = 0;
};

// The statistics gathered strip by strip (a verification in tiles): Add each strip's rows, in
// any order of strips, then Finish. The maximum gouge's place is the first of equal depths in
// row-major order of the whole grid, whatever the strip order; the mean sums each row, then the
// rows in order (the same whatever the strip order); the 95th percentile keeps every
// compared pixel's leftover (8 bytes a pixel) so it is exact, not estimated.
class DeviationAccumulator {
 public:
  explicit DeviationAccumulator(double gougeTolMm) : gougeTolMm_(gougeTolMm) {}
  // Rows [rowLo, rowHi) of `machined` and `part` (a strip of whole rows whose row 0 is row
  // `row0` of `whole`: pixel centres are the whole grid's). With `deviation`, writes d there (NaN
  // where not compared); with `cutBy`, only pixels some move cut count.
  void Add(const gbuf::Raster<double>& machined, const gbuf::Raster<double>& part, const Region& region, int rowLo,
           int rowHi, const gbuf::Grid& whole, int row0, gbuf::Raster<double>* deviation = nullptr,
           const gbuf::Raster<int32_t>* cutBy = nullptr);
  DeviationStats Finish();
  void Reserve(int64_t pixels) { left_.reserve(static_cast<size_t>(pixels)); }
  // Bytes held per compared pixel (the leftovers for the exact percentile).
  static constexpr int64_t kBytesPerPixel = 8;

 private:
  double gougeTolMm_;
  DeviationStats st_;
  int64_t gougeIndex_ = -1;  // row-major index of the maximum gouge in the whole grid
  std::vector<double> left_;
  std::vector<double> rowSum_;  // per row of the whole grid, summed left to right
};

// Deviation plane (NaN outside the compared pixels) and its statistics.
// With `cutBy` (a plane of move indices, −1 where no move cut), only the pixels some move cut
// count: the leftover there is the scallop (and the cusps the tool leaves), not uncut stock.
DeviationStats MeasureDeviation(const gbuf::Raster<double>& machined,
                                const gbuf::Raster<double>& part, const Region& region,
                                double gougeTolMm, gbuf::Raster<double>* deviation = nullptr,
                                const gbuf::Raster<int32_t>* cutBy = nullptr);

}  // namespace cam

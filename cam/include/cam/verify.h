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

// Deviation plane (NaN outside the compared pixels) and its statistics.
// With `cutBy` (a plane of move indices, −1 where no move cut), only the pixels some move cut
// count: the leftover there is the scallop (and the cusps the tool leaves), not uncut stock.
DeviationStats MeasureDeviation(const gbuf::Raster<double>& machined,
                                const gbuf::Raster<double>& part, const Region& region,
                                double gougeTolMm, gbuf::Raster<double>* deviation = nullptr,
                                const gbuf::Raster<int32_t>* cutBy = nullptr);

}  // namespace cam

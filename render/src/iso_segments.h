// Marching squares on the cells between pixel centres, one level at a time, and the chaining of
// the segments into polylines (contour and hatch lines). Private to render/.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gbuf/large_alloc.h"

namespace render::detail {

struct Chain {
  std::vector<Eigen::Vector2f> pts;  // image coordinates (pixel (i, j)'s centre at (i + ½, j + ½))
  bool closed = false;
  int64_t level = 0;
};

class IsoSegments {
 public:
  explicit IsoSegments(int nx) : nx_(nx) {}

  // Cell (i, j) with corner values c = {(i, j), (i+1, j), (i+1, j+1), (i, j+1)}: the segments of
  // the iso-line at `value` (a corner at or above it counts as above; the saddle by the mean of
  // the corners), tagged with `level` for chaining (the same value gives the same level).
  void Cell(int i, int j, const double c[4], double value, int64_t level);

  // The segments chained through their shared edge crossings, in the order first met.
  std::vector<Chain> Chains();

 private:
  struct Seg {
    uint64_t ka, kb;
    Eigen::Vector2f a, b;
    int64_t level;
  };
  // Crossing key: the cell edge (horizontal edges 2·index, vertical 2·index + 1) and the level.
  uint64_t Key(int edge, int i, int j, int64_t level) const;
  int nx_;
  gbuf::LargeVector<Seg> segs_;
};

}  // namespace render::detail

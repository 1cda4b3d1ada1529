// Grid: the sampling lattice of every plane. Units: mm.
//
// Pixel (i, j) covers the cell [x0 + i·h, x0 + (i+1)·h] × [y0 + j·h, y0 + (j+1)·h] and is sampled
// at its centre (x0 + (i+½)h, y0 + (j+½)h). i runs along +X, j along +Y; rows are stored j-major.
// A tile is a sub-grid: same pitch, origin shifted by whole pixels, so planes of tiles compose.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include "gbuf/base/status.h"

namespace gbuf {

// An index from a double, clamped in double before the cast: a coordinate far outside a grid,
// or NaN, gives the nearest end instead of undefined behaviour (NaN gives `lo`).
inline int ClampIndex(double v, int lo, int hi) {
  if (!(v >= lo)) return lo;
  if (v > hi) return hi;
  return static_cast<int>(v);
}

struct Grid {
  double x0 = 0, y0 = 0;  // corner of pixel (0, 0), mm
  double h = 1;           // pitch, mm (> 0)
  int nx = 0, ny = 0;     // pixel counts

  // A grid whose pixel (0, 0) is *centred* at (cx0, cy0): the `--grid X0,Y0,NX,NY` form, where
  // sample (i, j) lies at (X0 + i·pitch, Y0 + j·pitch).
  static Grid FromSampleOrigin(double cx0, double cy0, double pitch, int nx, int ny) {
    return Grid{cx0 - 0.5 * pitch, cy0 - 0.5 * pitch, pitch, nx, ny};
  }

  // The smallest grid of pitch h that covers [xmin, xmax] × [ymin, ymax] plus `margin` on every
  // side, with pixel corners on multiples of h (so grids of the same pitch align).
  static Grid Covering(double xmin, double ymin, double xmax, double ymax, double h,
                       double margin = 0) {
    const double ax = std::floor((xmin - margin) / h) * h;
    const double ay = std::floor((ymin - margin) / h) * h;
    return Grid{ax, ay, h, Count((xmax + margin - ax) / h), Count((ymax + margin - ay) / h)};
  }

  // A pixel count from a double: ceil, at least 1, clamped to INT_MAX before the cast (so an
  // absurd request reaches Validate as "too large" instead of wrapping around).
  static int Count(double cells) {
    if (!(cells >= 1)) return 1;  // also NaN
    if (cells >= 2147483647.0) return 2147483647;
    return static_cast<int>(std::ceil(cells));
  }

  int64_t size() const { return static_cast<int64_t>(nx) * ny; }
  bool empty() const { return nx <= 0 || ny <= 0; }
  double cx(int i) const { return x0 + (i + 0.5) * h; }
  double cy(int j) const { return y0 + (j + 0.5) * h; }
  double x1() const { return x0 + nx * h; }
  double y1() const { return y0 + ny * h; }
  int64_t index(int i, int j) const { return static_cast<int64_t>(j) * nx + i; }
  bool contains(int i, int j) const { return i >= 0 && j >= 0 && i < nx && j < ny; }

  // Sub-grid of pixels [i0, i0+w) × [j0, j0+hgt) (may extend outside this grid: halos).
  Grid Sub(int i0, int j0, int w, int hgt) const {
    return Grid{x0 + i0 * h, y0 + j0 * h, h, w, hgt};
  }

  // Checks what every consumer relies on: finite origin, pitch > 0, counts within limits.
  Status Validate(int64_t maxPixels = int64_t{1} << 31) const {
    if (!std::isfinite(x0) || !std::isfinite(y0))
      return {ErrorCode::kNonFinite, "grid origin is not finite"};
    if (!(h > 0) || !std::isfinite(h))
      return {ErrorCode::kInvalidArgument, "grid pitch must be > 0 mm, got " + std::to_string(h)};
    if (nx <= 0 || ny <= 0)
      return {ErrorCode::kEmptyRegion, "grid has no pixel (" + std::to_string(nx) + " x " +
                                           std::to_string(ny) + ")"};
    // Pixel centres must be distinct doubles: far from the origin a double's spacing grows
    // (0.125 at 1e15), so the pitch must stay well above it.
    const double far = std::max({std::fabs(x0), std::fabs(y0), std::fabs(x1()), std::fabs(y1()), 1.0});
    if (h < far * 0x1p-40)
      return {ErrorCode::kInvalidArgument, "grid pitch " + std::to_string(h) +
                                               " mm is too fine for coordinates near " + std::to_string(far) +
                                               " mm (doubles are spaced " + std::to_string(far * 0x1p-52) + " mm there)"};
    if (size() > maxPixels)
      return {ErrorCode::kTooLarge, "grid of " + std::to_string(nx) + " x " + std::to_string(ny) +
                                        " pixels exceeds the limit of " +
                                        std::to_string(maxPixels)};
    return {};
  }
};

}  // namespace gbuf

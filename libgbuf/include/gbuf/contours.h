// Image operations on planes (tool-path strategies, previews): exact Euclidean distance transforms,
// binary morphology by discs, connected regions and iso-contours (marching squares).
//
// Conventions: a Mask is 1 inside, 0 outside, on a Grid (values at pixel centres). Pixels
// beyond the grid are outside unless a function says otherwise. Distances and radii are in mm.
// Contour points are in world coordinates (mm).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gbuf/raster.h"

namespace gbuf {

using Mask = Raster<uint8_t>;

// Exact Euclidean distance (mm) from every pixel centre to the nearest centre of a pixel where
// `m` is 0 (0 on those pixels). With `borderIsOutside`, the centres just beyond the grid (one row
// and column around it) count as outside too. Felzenszwalb–Huttenlocher, O(n), rows then columns
// in parallel. Where no outside pixel exists: +inf.
Raster<double> DistanceToOutside(const Mask& m, bool borderIsOutside);

// Binary morphology by a disc of radius r (mm), exact on pixel centres:
//   Dilate: 1 where some 1-pixel centre lies within r;  Erode: 1 where every centre within r is 1
//   (beyond the grid counts as 1 for Erode: it shrinks only from the mask's own 0s).
// "Within r" is distance ≤ r + 1e-9·h, so a centre at exactly r is within. r < 0 acts as 0.
Mask DilateDisc(const Mask& m, double radiusMm);
Mask ErodeDisc(const Mask& m, double radiusMm);
// Closing (dilate then erode) and opening (erode then dilate).
Mask CloseDisc(const Mask& m, double radiusMm);
Mask OpenDisc(const Mask& m, double radiusMm);

// 8-connected regions of 1-pixels: label per pixel (−1 outside), labels 0..count−1 in scan order.
struct Regions {
  Raster<int32_t> label;
  int count = 0;
  std::vector<int64_t> pixels;  // per label
};
Regions LabelRegions(const Mask& m);

// A polyline in XY. Closed: the last point is not repeated (the segment back to the first is
// implied).
struct Contour {
  std::vector<Eigen::Vector2d> pts;
  bool closed = false;
};

// Iso-lines f = level by marching squares on the cells between pixel centres, each crossing
// linearly interpolated on its cell edge. Values that are NaN or −inf count as below the level;
// with `outsideAbove`, the centres beyond the grid count as above it (so every region below the
// level is bounded by closed loops). Saddle cells are resolved by the mean of the four corners.
// Orientation: the region f < level lies to the LEFT of the direction of travel (loops around a
// low region run counter-clockwise; around a high island inside it, clockwise).
// Loops shorter than `minLengthMm` are dropped. Every point lies on a cell edge with one end
// below and the other at or above the level.
//
// Details: the crossing is at t = (level − f_low)/(f_high − f_low) from the low end, clamped to
// the edge; where either end is not finite (NaN, ±inf, a centre beyond the grid) it is at the
// edge's midpoint (so a region touching the border with `outsideAbove` is closed along the grid's
// boundary x0 / x1() / y0 / y1()). A saddle whose corners are all non-finite counts its centre
// as below. No point repeats its predecessor (distance < 1e-12), nor does a loop's last repeat its
// first; loops left with fewer than 3 points are dropped. Open chains (only without
// `outsideAbove`) start and end on edges of the outermost cells. Order: open chains, then loops,
// each in scan order of their first crossing (deterministic). A non-finite level gives no contour.
std::vector<Contour> IsoContours(const Raster<double>& f, double level, bool outsideAbove,
                                 double minLengthMm = 0);

// Signed area (mm², > 0 counter-clockwise; an open contour is treated as closed) and length
// (mm; the closing segment counts only when `closed`).
double SignedArea(const Contour& c);
double Length(const Contour& c);

}  // namespace gbuf

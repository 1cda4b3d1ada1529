// SIMD lanes of the exact inverse offset (private): the branch-free row kernels of the ball
// path (facet rows, edge rows, vertex spheres, tile minima), each compiled for four lanes (AVX2)
// and two (SSE2) and picked by the CPU (GBCAM_NO_AVX2 set picks two), and the inline bodies the
// other phases share.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "context.h"

namespace cam::exact {

// Vertex spheres of a ball-like tool along one row: row[i] = max(row[i], base + √(r2 − d²)) where
// d² = (x0 + (i + hx)h − vx)² + dy2 < lim (inside the rim; the rim band is the caller's). Branch-free
// so it vectorizes; an AVX2 clone where the CPU has it.
inline __attribute__((always_inline)) void SphereRowBody(double* row, int lo, int hi, double x0, double h, double hx,
                                                         double vx, double dy2, double base, double r2, double lim) {
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  for (int i = lo; i <= hi; ++i) {
    const double dx = x0 + (static_cast<double>(i) + hx) * h - vx;
    const double d2 = dx * dx + dy2;
    double m = r2 - d2;
    m = m > 0 ? m : 0;
    double v = base + std::sqrt(m);
    v = d2 < lim ? v : kNegInf;
    const double o = row[i];
    row[i] = v > o ? v : o;
  }
}
void SphereRowWide(double* row, int lo, int hi, double x0, double h, double hx, double vx, double dy2, double base,
                   double r2, double lim);
// Short spans inline (a call and the vector loop's set-up cost more than they save there).
inline void SphereRow(double* row, int lo, int hi, double x0, double h, double hx, double vx,
                      double dy2, double base, double r2, double lim) {
  (hi - lo < 8) ? SphereRowBody(row, lo, hi, x0, h, hx, vx, dy2, base, r2, lim)
                : SphereRowWide(row, lo, hi, x0, h, hx, vx, dy2, base, r2, lim);
}

// An edge over rows j0..j1 of a band (fewer than 32; row j at rows[j·stride], nx samples): each
// row's columns from its two slabs (u = X·ux + Y·uy ∈ [u0, u1], w = Y·ux − X·uy ∈ [w0, w1];
// reciprocals are rounded: the columns carry a margin, the masks decide), then as BallEdgeRowBody
// L::N columns at a time, masked (lanes past the span but within the row are read and written
// back unchanged; the row is this band's). Returns the rows (bit j − j0) whose samples meet the
// rim band, with their columns in lo/hi; adds the samples evaluated to *count. Lanes L::N: four
// with AVX2, two with SSE2.
struct EdgeGrid {
  double* rows;
  ptrdiff_t stride;
  int nx;
  double gx0, gy0, h, c0x, invh;  // the whole grid's origin, pitch, first column's x and 1/h
  double r2, tc, lim, limHi, tiny;
  const Lattice* lat;  // the window: di + ½, dj + ½ and the column clamps
};
uint32_t BallEdgeRows(const EdgeGrid& G, const BallEdge& E, int j0, int j1, int* lo, int* hi, int64_t* count);

// Where a facet's contact (x, y) lies: 1 more than eps inside every edge, −1 more than eps outside
// one, 0 near an edge (the watertight test decides).
inline __attribute__((always_inline)) int FacetSide(const Facet& F, double x, double y) {
  const double e0 = F.ex[0] * (y - F.a.y()) - F.ey[0] * (x - F.a.x());
  const double e1 = F.ex[1] * (y - F.b.y()) - F.ey[1] * (x - F.b.x());
  const double e2 = F.ex[2] * (y - F.c.y()) - F.ey[2] * (x - F.c.x());
  const bool in = (e0 > F.dl[0]) & (e1 > F.dl[1]) & (e2 > F.dl[2]);
  const bool out = (e0 < -F.dl[0]) | (e1 < -F.dl[1]) | (e2 < -F.dl[2]);
  return in ? 1 : (out ? -1 : 0);
}
// The facet's value at sample x of a row whose plane height at x − ox − a_x = 0 is A (as FacetRows).
inline double FacetPlane(const Facet& F, double A, double x) {
  return std::clamp(A + F.B * (x - (F.f.ox + F.a.x())), F.f.zlo, F.f.zhi) - F.f.tr;
}

// A facet over rows j0..j1 (fewer than 32), columns [i0, i1] of the samples (row j at
// rows[j·stride], nx samples): row[i] = max(row[i], clamp(A_j + B·(x_i − ox − a_x), zlo, zhi) − tr)
// where the contact lies clearly inside (FacetSide 1). Returns the rows (bit j − j0) holding a
// contact near an edge. L::N columns at a time, masked (lanes past i1 but within the row are read
// and written back unchanged; the row is this band's): four with AVX2, two with SSE2.
uint32_t FacetRows(double* rows, ptrdiff_t stride, int nx, double gx0, double gy0, double h, double hx, double hy,
                   const Facet& F, int j0, int j1, int i0, int i1);

// tm[tx] = min(tm[tx], min of row over columns [tx·kTile, (tx + 1)·kTile)) for every tile of a row of
// nx samples.
void TileMinRow(const double* row, int nx, double* tm);

// One vertex sphere over rows j0..j1 of a band, columns [blo, bhi] (row j at rows[j·stride]),
// centre (vx, vy, vz − tc): each row first against the sphere's highest value there (bdx: the
// box's nearest column to the vertex), then by the root-free test, then evaluated; `rim(ctx, j)`
// for a row with samples in the rim band. One call per vertex and band, in AVX2 where the CPU has
// it (per-row calls cost more than these rows' work). Returns the samples tested.
struct SphereRows {
  double* rows;
  ptrdiff_t stride;
  double x0, y0, h, tc, r2, lim, limHi, tiny;  // the whole grid's origin, pitch; tool and tolerances
  double hx, hy;                                // the window's di + ½, dj + ½
};
int64_t SphereRowsOf(const SphereRows& S, double vx, double vy, double vz, int j0, int j1, int blo, int bhi,
                     double bdx, void (*rim)(void*, int), void* ctx);

// The lanes of the kernels BallEdgeRows and FacetRows pick on this CPU: 4 (AVX2) or 2.
int LaneCount();

}  // namespace cam::exact

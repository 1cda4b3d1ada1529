// The full-ball path's kernels per band of rows: the facet, edge and vertex cases (see ball.h),
// each through the SIMD row kernels of lanes.h, with the samples near an edge or the rim through
// the oracle's own tests.
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "ball.h"
#include "cam/drop_cutter.h"
#include "cam/envelope.h"
#include "lanes.h"
#include "regions.h"

namespace cam::exact {

// The band's tile minima from its samples now.
void BallPath::RefreshTiles(int band) {
  const int jb0 = band * kBandRows, jb1 = std::min(grid.ny, jb0 + kBandRows) - 1;
  double* tm = &tileMin[static_cast<size_t>(band) * static_cast<size_t>(ntx)];
  for (int tx = 0; tx < ntx; ++tx) tm[tx] = kInf;
  for (int j = jb0; j <= jb1; ++j) TileMinRow(out.row(j), grid.nx, tm);
}

// The rows of [ylo, yhi] within the band's rows [jb0, jb1].
void BallPath::BandRows(int jb0, int jb1, double ylo, double yhi, int& j0, int& j1) const {
  RowsF(ylo, yhi, j0, j1);
  j0 = std::max(j0, jb0);
  j1 = std::min(j1, jb1);
}

// Facets: the samples clearly inside in one branch-free pass (FacetRows), those near an edge
// (the rows it flags) through the watertight inside test. A narrow box in one call; a wide one
// (a long slanted sliver: the box far exceeds the triangle) row by row over the span of the
// triangle grown by eps (PolySpan: every sample the inside test admits lies within it).
void BallPath::RasterFacet(const Facet& F, int jb0, int jb1, int64_t& cf) {
  int j0, j1, i0, i1;
  BandRows(jb0, jb1, F.y0, F.y1, j0, j1);
  ColsF(F.x0, F.x1, i0, i1);
  if (j0 > j1 || i0 > i1) return;
  const Vector3d &fa = F.a, &fbv = F.b, &fc = F.c;
  const FacetContact& f = F.f;
  auto scan = [&](int ja, int jb, int ia, int ib) {
    cf += static_cast<int64_t>(jb - ja + 1) * (ib - ia + 1);
    uint32_t near = FacetRows(out.row(0), grid.nx, grid.nx, grid.x0, grid.y0, h, grid.hx, grid.hy, F, ja, jb, ia, ib);
    while (near) {
      const int j = ja + __builtin_ctz(near);
      near &= near - 1;
      double* row = out.row(j);
      const double cy = grid.cy(j) - f.oy;
      const double A = fa.z() + F.Ay * (cy - fa.y());
      for (int i = ia; i <= ib; ++i) {
        const double cx = grid.cx(i) - f.ox;
        const int side = FacetSide(F, cx, cy);
        if (side < 0) continue;
        double val;
        if (side > 0) {  // inside, as FacetRows has it (again here: a max, harmless)
          val = FacetPlane(F, A, grid.cx(i));
        } else {
          if (!InsideTriangleXY(cx, cy, fa, fbv, fc)) continue;
          const double zc = fa.z() - (f.n.x() * (cx - fa.x()) + f.n.y() * (cy - fa.y())) / f.n.z();
          val = std::clamp(zc, f.zlo, f.zhi) - f.tr;
        }
        if (val > row[i]) row[i] = val;
      }
    }
  };
  if (i1 - i0 < kWideFacet) {
    scan(j0, j1, i0, i1);
    return;
  }
  const Vector2d tri[3] = {{fa.x(), fa.y()}, {fbv.x(), fbv.y()}, {fc.x(), fc.y()}};
  for (int j = j0; j <= j1; ++j) {
    double xlo, xhi;
    if (!PolySpan(tri, 3, pad, grid.cy(j) - f.oy, xlo, xhi)) continue;
    int ia, ib;
    ColsF(xlo + f.ox, xhi + f.ox, ia, ib);
    ia = std::max(ia, i0);
    ib = std::min(ib, i1);
    if (ia <= ib) scan(j, j, ia, ib);
  }
}

// Edges: two slabs per row, the closed form in one branch-free pass (BallEdgeRows), the rim
// band through the oracle's own envelope.
void BallPath::RasterEdge(const BallEdge& E, const EdgeGrid& edgeGrid, int jb0, int jb1, int64_t& ce) {
  int j0, j1;
  BandRows(jb0, jb1, E.y0, E.y1, j0, j1);
  if (j0 > j1) return;
  int lo[32], hi[32];
  uint32_t rims = BallEdgeRows(edgeGrid, E, j0, j1, lo, hi, &ce);
  if (!rims) return;
  const Vector3d& a = mesh.vertices[static_cast<size_t>(E.ia)];
  const Vector3d& b = mesh.vertices[static_cast<size_t>(E.ib)];
  const Vector3d na(a.x(), a.y(), -a.z()), nbv(b.x(), b.y(), -b.z());
  while (rims) {
    const int q = __builtin_ctz(rims);
    rims &= rims - 1;
    const int j = j0 + q;
    double* row = out.row(j);
    const double py = grid.cy(j), Y = py - E.ay;
    for (int i = lo[q]; i <= hi[q]; ++i) {
      const double w = Y * E.ux - (grid.cx(i) - E.ax) * E.uy, w2 = w * w;
      if (w2 < lim || w2 > limHi) continue;
      const double val = -SegmentLowerEnvelope(prof, grid.cx(i), py, na, nbv).value;
      if (val > row[i]) row[i] = val;
    }
  }
}

// Vertices (last in a band, when most samples hold their final value): culled by the band's tile
// minima tm, then by rows (SphereRowsOf).
void BallPath::RasterVertex(const BallVertex& V, const double* tm, const SphereRows& sphereRows, int jb0, int jb1,
                            int64_t& cv) {
  int j0, j1;
  BandRows(jb0, jb1, V.y0, V.y1, j0, j1);
  int blo, bhi;
  ColsF(V.x0, V.x1, blo, bhi);
  if (j0 > j1 || blo > bhi) return;
  {
    // The sphere's highest value over its box in this band against the band's tile minima.
    const double yl = grid.cy(j0), yr = grid.cy(j1), xl = grid.cx(blo), xr = grid.cx(bhi);
    const double dy = V.y < yl ? yl - V.y : (V.y > yr ? V.y - yr : 0.0);
    const double dx = V.x < xl ? xl - V.x : (V.x > xr ? V.x - xr : 0.0);
    const double top = V.z - tc + std::sqrt(std::max(0.0, r2 - dy * dy - dx * dx)) + tiny;
    bool low = true;
    for (int tx = blo / kTile; tx <= bhi / kTile && low; ++tx) low = tm[tx] >= top;
    if (low) return;
  }
  // The box's columns (the sphere masks what lies beyond its rim); the box's nearest column to
  // the vertex bounds the sphere's height on every row.
  const double bxl = grid.cx(blo), bxr = grid.cx(bhi);
  const double bdx = V.x < bxl ? bxl - V.x : (V.x > bxr ? V.x - bxr : 0.0);
  // At the rim itself: reach as the oracle decides it, through the end points of the incident
  // edges (the same rounding), not by this distance.
  auto rim = [&](int j) {
    double* row = out.row(j);
    const double py = grid.cy(j), dy = py - V.y, dy2 = dy * dy;
    for (int i = blo; i <= bhi; ++i) {
      const double px = grid.cx(i);
      const double ddx = px - V.x, d2 = ddx * ddx + dy2;
      if (d2 < lim || d2 > limHi) continue;
      const Vector3d nvx(V.x, V.y, -V.z);
      for (int32_t q = V.nbr0; q < V.nbr1; ++q) {
        const Vector3d& w = mesh.vertices[static_cast<size_t>(nlist[static_cast<size_t>(q)])];
        const double val = -SegmentLowerEnvelope(prof, px, py, nvx, Vector3d(w.x(), w.y(), -w.z())).value;
        if (val > row[i]) row[i] = val;
      }
    }
  };
  cv += SphereRowsOf(sphereRows, V.x, V.y, V.z, j0, j1, blo, bhi, bdx,
                     [](void* c, int j) { (*static_cast<decltype(rim)*>(c))(j); }, &rim);
}

void BallPath::RasterBand(int band, bool occlusion, const Vec<Facet>& facets, const BandLists& fb,
                          const Vec<BallEdge>& edges, const BandLists& eb, const Vec<BallVertex>& verts,
                          const BandLists& vb) {
  const int jb0 = band * kBandRows, jb1 = std::min(grid.ny, jb0 + kBandRows) - 1;
  if (!occlusion)  // the first pass: the band's rows start at the floor
    for (int j = jb0; j <= jb1; ++j) std::fill(out.row(j), out.row(j) + grid.nx, floorZ);
  int64_t cf = 0, ce = 0, cv = 0;
  for (int32_t k = fb.first[static_cast<size_t>(band)]; k < fb.first[static_cast<size_t>(band) + 1]; ++k)
    RasterFacet(facets[static_cast<size_t>(fb.second[static_cast<size_t>(k)])], jb0, jb1, cf);
  const EdgeGrid edgeGrid{out.row(0), grid.nx, grid.nx, grid.x0, grid.y0, h, c0x, invh, r2, tc, lim, limHi, tiny, &grid};
  for (int32_t k = eb.first[static_cast<size_t>(band)]; k < eb.first[static_cast<size_t>(band) + 1]; ++k)
    RasterEdge(edges[static_cast<size_t>(eb.second[static_cast<size_t>(k)])], edgeGrid, jb0, jb1, ce);
  // Vertices last, when most samples hold their final value: culled by the tiles, then by rows.
  RefreshTiles(band);
  const double* tm = &tileMin[static_cast<size_t>(band) * static_cast<size_t>(ntx)];
  const SphereRows sphereRows{out.row(0), grid.nx, grid.x0, grid.y0, h, tc, r2, lim, limHi, tiny, grid.hx, grid.hy};
  for (int32_t k = vb.first[static_cast<size_t>(band)]; k < vb.first[static_cast<size_t>(band) + 1]; ++k)
    RasterVertex(verts[static_cast<size_t>(vb.second[static_cast<size_t>(k)])], tm, sphereRows, jb0, jb1, cv);
  if (!occlusion) RefreshTiles(band);  // for the second pass
  nFacet += cf;
  nEdge += ce;
  nVertex += cv;
}

}  // namespace cam::exact

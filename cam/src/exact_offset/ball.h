// The full-ball path of the exact inverse offset (private): a ball (one arc centred on the axis,
// no kink) has every offset primitive in closed form and every region cheap to bound without
// hulls or sampled arcs:
//   * facet: the plane translated by r·n̂ (as in the general path);
//   * edge: with u along and w across the edge's horizontal direction (from end a), the centre
//     at horizontal offset w from the edge line touches the line at r' = √(r² − w²) and
//     the tip's height is  a.z + m·u_c + r'/S − t_c,  m the edge's slope, S = √(1 + m²),
//     u_c = u + (m/S)·r' the contact's position along the edge (valid for u_c in [0, L_xy];
//     beyond, the end vertex is the contact). The contact normal at angle θ about the edge
//     puts the centre at w = r·sin θ, so the feasible wedge of normals (no adjacent triangle
//     above the tangent plane) is an interval of w, and u_c ∈ [0, L_xy] bounds u: the region is
//     an oriented rectangle, two slabs per row;
//   * vertex: the feasible slope polygon maps by m ↦ r·m/√(1 + |m|²) (the centre's horizontal
//     offset); its box is exact from the polygon's vertices and one stationary point per edge
//     and axis, intersected with the disc per row.
// Any primitive evaluated outside its region is still a real contact (never above exact), so
// the regions only need to contain the true ones; padding costs samples, not accuracy.
//
// ball.cpp sets the primitives up and runs the two passes (the side facing up first, then the
// rest where the tile minima say it can still raise a sample); ball_raster.cpp rasterizes a band.
#pragma once

#include <atomic>
#include <cstdint>
#include <utility>

#include "context.h"

namespace cam::exact {

struct EdgeGrid;
struct SphereRows;

// Items listed per band of rows (CSR, as BinBands makes them): band b's items are
// second[first[b] .. first[b + 1]).
using BandLists = std::pair<Vec<int32_t>, Vec<int32_t>>;

// The ball path of one call: the context's inputs and topology (references), the tool's closed
// form, each primitive's class, the tile minima of the samples, and the counters. Built and run
// by BallOffset; the bands of a pass run in parallel, each writing only its rows of `out`.
struct BallPath {
  BallPath(Context& ctx, gbuf::Raster<double>& out);
  void Run();

  Context& ctx;
  gbuf::Raster<double>& out;  // the CL samples (each band fills its rows with floorZ in pass 1)
  // From the context.
  const gbuf::Mesh& mesh;
  const Profile& prof;
  const Lattice& grid;
  const double floorZ, scale, pad, flatTol;
  const Vec<int32_t>& tris;
  const Vec<Half>& halves;
  const Vec<int32_t>& groups;
  const Vec<int32_t>& nstart;
  const Vec<int32_t>& nlist;
  const Hidden& hidden;
  // The tool (mm): the ball's radius r and its centre's height tc above the tip; the reach R.
  double r = 0, tc = 0, R = 0, r2 = 0, R2 = 0, tip = 0, h = 0;
  int nv = 0, ne = 0;
  size_t ntri = 0;
  double mu = 0;              // padding of the edge regions (mm)
  double lim = 0, limHi = 0;  // the rim band of squared distances R²(1 ∓ 1e-9): the oracle's rounding decides there
  double tiny = 0;            // 1e-12·scale: margins far above the rounding of the bounds
  int nb = 0, ntx = 0;        // bands of kBandRows rows; tiles of kTile columns across a band
  double c0x = 0, invh = 0, c0y = 0;  // the whole grid's first sample's x and y, 1/h
  // Which way each primitive faces, and the flat ties (Classify). "Up": every triangle it
  // belongs to runs counter-clockwise seen from above.
  Vec<char> triUp, vertexNeeded, vertUp;
  Vec<char> edgeCls;  // 0: no candidate, 1: first pass, 2: second
  // Tile minima of the samples: tiles of one band's rows by kTile columns (nb × ntx), and a
  // coarse level of kCoarse × kCoarse tiles (ncy × ncx). Samples only grow, so a minimum taken
  // earlier stays a lower bound.
  static constexpr int kCoarse = 4;
  Vec<double> tileMin;
  int ncx = 0, ncy = 0;
  Vec<double> coarseMin;
  // Counters: samples evaluated (all bands), primitives kept and culled, stage times (s).
  std::atomic<int64_t> nFacet{0}, nEdge{0}, nVertex{0};
  int64_t nEdges = 0, nVerts = 0, occluded = 0;
  double setupE = 0, setupV = 0, bins = 0, raster = 0;

  // Columns (rows) of [lo, hi] by a multiplication (every caller's range carries a margin far
  // above its rounding).
  void ColsF(double xlo, double xhi, int& i0, int& i1) const {
    i0 = grid.CeilCol((xlo - c0x) * invh);
    i1 = grid.FloorCol((xhi - c0x) * invh);
  }
  void RowsF(double ylo, double yhi, int& j0, int& j1) const {
    j0 = grid.CeilRow((ylo - c0y) * invh);
    j1 = grid.FloorRow((yhi - c0y) * invh);
  }

  // ---- ball.cpp ----
  void Classify();
  bool EdgeCandidate(int g, bool flat) const;
  void EdgeXRange(const BallEdge& E, double& xlo, double& xhi) const;
  bool MakeBallEdge(int g, BallEdge& E) const;
  bool MakeBallVertex(int v, BallVertex& V) const;
  bool VertexCandidate(int v) const;
  void BuildCoarse();
  // Whether no sample in the box [x0, x1] × [y0, y1] can be raised by a value of at most `top`.
  bool Occluded(double x0, double x1, double y0, double y1, double top) const;
  void Pass(bool occlusion, const Vec<int32_t>& facetIdx, const Vec<int32_t>& edgeIdx, const Vec<int32_t>& vertIdx);

  // ---- ball_raster.cpp ----
  void RefreshTiles(int band);
  void BandRows(int jb0, int jb1, double ylo, double yhi, int& j0, int& j1) const;
  // The facet, edge and vertex cases over the band's rows [jb0, jb1] (adding the samples
  // evaluated to the band's counter).
  void RasterFacet(const Facet& F, int jb0, int jb1, int64_t& cf);
  void RasterEdge(const BallEdge& E, const EdgeGrid& edgeGrid, int jb0, int jb1, int64_t& ce);
  void RasterVertex(const BallVertex& V, const double* tm, const SphereRows& sphereRows, int jb0, int jb1, int64_t& cv);
  // One band of rows: its facets, edges and vertices (the first pass starts its rows at the floor).
  void RasterBand(int band, bool occlusion, const Vec<Facet>& facets, const BandLists& fb, const Vec<BallEdge>& edges,
                  const BandLists& eb, const Vec<BallVertex>& verts, const BandLists& vb);
};

}  // namespace cam::exact

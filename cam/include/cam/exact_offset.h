// Exact inverse offset of a mesh, fast: the CL at every grid sample equals exact drop-cutter
// against the triangles (drop_cutter.h), computed triangle-major by rasterizing each offset
// primitive into a max buffer over the region where it can be the contact — not over the whole
// tool footprint.
//
// CL(p) = max over the surface of z(q) − t(|q − p|). At the maximizer q* the first-order
// condition holds in every triangle incident to q*: with m = (u, v, 1) the contact normal
// (the slope vector (u, v) of the tool at the contact, |(u, v)| = g a subgradient of t at
// ρ = |p − q*|), m·w ≤ 0 for every direction w from q* into an incident triangle. So
//   * a facet is the contact only where m is its own normal: p in the triangle translated by
//     ρ*(slope)·n̂_xy (one z-buffered triangle per facet);
//   * an edge only where m ⊥ the edge and m·(apex − a) ≤ 0 for each adjacent triangle: a
//     segment of slope vectors (empty for valley and flat edges), hence p in the edge swept by
//     the displacements ρ(g)·m̂ of those slopes;
//   * a vertex only where m·(neighbour − v) ≤ 0 for every neighbour: a convex polygon of slope
//     vectors (empty at saddles and valleys), and on the circles of the profile's kinks.
// Displacements: for ball-like profiles r times the unit normal's XY part, so a polygon of slopes
// (a spherical polygon of normals) maps into the hull of its arcs' points, cut finely enough that
// the arcs' sagitta (added as a margin) stays under a quarter pitch; for other profiles boxes of
// annular sectors over narrow angular slices. Each region is a convex polygon scanned by rows.
// Each primitive is evaluated with the oracle's own formulas (facet contact, segment lower
// envelope, vertex), so the result equals the oracle up to rounding, at a cost close to the
// number of samples times the primitives that really compete there. Exactly horizontal interior
// edges and vertices of flat regions are skipped: their contacts are ties that the facets and the
// region's boundary already give (the facet inside test is watertight on shared edges).
// The feasible sets are relaxed by 1e-9 (relative) so rounding never drops a real contact: each
// constraint by one slack along its whole line, so the computed slope polygon contains the true
// one. Its corners are crossings of lines (never interpolated between the ±1e12 corners of an
// unbounded set) and its distances to slope 0 come from its edges' lines: the contact radius
// jumps where the profile is straight (a flat bottom at slope 0, a cone's flank at its slope),
// so a slope polygon rounded by 1e-4 — what interpolation gave — moved a flat cutter's contact
// at a plateau's corner from the bottom to the rim (4.9 mm low on a CAD export; tests in
// tests/cam/cad_meshes_test.cpp).
//
// Skipped work, exactly:
//   * the hidden side of closed solids: where the mesh is closed and consistently oriented (every
//     edge has two triangles running it in opposite directions) and each shell encloses a
//     positive volume, a downward-facing triangle (and an edge or vertex with only such
//     triangles, the vertex's star winding once around it) has its shell's interior just above
//     any contact, so raising the tool out of the shell meets a higher contact: it is never the
//     CL. (The shells are taken as valid solids: not self-intersecting.)
//   * occluded primitives (the ball path): no primitive rises above its highest point or reaches
//     beyond its box grown by the tool radius, so where the samples already computed in every tile
//     of that box stand higher (tile minima only grow), it cannot change a sample.
//
// Full balls take a dedicated path: every primitive in closed form (the edge cylinder as
// a.z + m·u_c + r'/S − t_c) over regions without hulls (an edge's feasible wedge of normals is an
// interval across it: two slabs per row; a vertex's region box is exact from its slope polygon's
// great-circle arcs), in two passes: the side facing up first, then the rest only where the
// tile minima say it can still raise a sample (a downward facet is not even built where its
// triangle is culled). A facet is scanned over its box by edge functions with eps margins (the
// samples near an edge through the watertight inside test), an edge row by row between its slabs,
// each in one call per band, several columns at a time (four lanes with AVX2, else two).
// Vertices go last in each band, culled by tiles, by rows and by a root-free test of each row's
// samples against the samples already there.
//
// The set-up (bands, edges, neighbours, candidate lists, band lists) runs as parallel counting
// sorts over fixed chunks, each keeping its items' order. The result does not depend on the
// threads: every sample is a max, whatever order the primitives reach it in.
//
// Threads: bands of rows in parallel (oneTBB); each band owns its rows.
#pragma once

#include <cstdint>

#include "cam/cutter.h"
#include "gbuf/mesh.h"
#include "gbuf/raster.h"

namespace cam {

struct ExactOffsetStats {
  int64_t facets = 0, edges = 0, vertices = 0;           // primitives kept (feasible regions)
  int64_t edgesSkipped = 0, verticesSkipped = 0;         // empty or tie-only regions
  int64_t hidden = 0;    // facets, edges and vertices on the hidden side of closed solids (skipped)
  int64_t occluded = 0;  // primitives skipped where every sample in their reach already stood higher
  int64_t facetEvals = 0, edgeEvals = 0, vertexEvals = 0;  // per-sample evaluations
  int lanes = 0;  // the ball path's facet and edge kernels: 4 lanes (AVX2) or 2 (SSE2, or GBCAM_NO_AVX2 set)
  // Wall time of the stages, s: set-up of facets (incl. the edge sort and the hidden side),
  // edges, vertices, the band lists, and the rasterization.
  double facetSetupS = 0, edgeSetupS = 0, vertexSetupS = 0, binSetupS = 0, rasterS = 0;
};

// CL at every sample of `grid` (pixel centres), never below floorZ.
gbuf::Raster<double> InverseOffsetExact(const gbuf::Mesh& mesh, const Profile& prof,
                                        const gbuf::Grid& grid, double floorZ,
                                        ExactOffsetStats* stats = nullptr);

// Columns [i0, i0 + nx) and rows [j0, j0 + ny) of a grid: a tile of a map computed in pieces.
struct GridWindow {
  int i0 = 0, j0 = 0, nx = 0, ny = 0;
};

// The samples of `win` (a window inside `grid`) as InverseOffsetExact(mesh, prof, grid, …) gives
// them, to the last bit: every coordinate is the whole grid's (x0 + (i0 + i + ½)·h), every index
// range is found in the whole grid's indices, and each sample is the max over the primitives that
// reach it, whatever else the call computes. Only the triangles within the tool's reach of the
// window are set up (so the work and memory follow the window: O(window samples + triangles in
// reach), plus a pass over `mesh`). Pass the whole mesh: the set-up's tolerances follow its largest
// |coordinate|, and the hidden side of closed shells is culled only when every triangle is in
// reach (culling changes the work, not the values; tests hold windows to the whole map). The
// raster's grid is grid.Sub(i0, j0, nx, ny): its origin is rounded, its values are at the whole
// grid's sample coordinates.
gbuf::Raster<double> InverseOffsetExactWindow(const gbuf::Mesh& mesh, const Profile& prof, const gbuf::Grid& grid,
                                              const GridWindow& win, double floorZ,
                                              ExactOffsetStats* stats = nullptr);

// The rounding bound of a CL value from InverseOffsetExact or the oracle, mm: both evaluate the
// same closed forms on coordinates of magnitude up to `scale` (the mesh's largest |coordinate|
// plus the tool radius). The certified interval of the exact method is [cl − e, cl + e].
double ExactOffsetRoundingBound(const gbuf::Mesh& mesh, const Profile& prof);

}  // namespace cam

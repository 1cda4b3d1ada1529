// The cross scan buffer (issue 22): the exact visible region of every triangle of a screen-space
// scene within every pixel, as convex pieces, kept between hidden-surface removal and shading.
//
// Input (XsScene): triangles in the pixel coordinates of a window [0, width] × [0, height]
// (x right, y down: pixel (x, y) is the unit square [x, x + 1] × [y, y + 1], row 0 at the top),
// each with an affine depth d(x, y) = a·x + b·y + c, larger is nearer (a perspective camera's
// 1/z and an ortho camera's −z are both affine over a screen triangle). Triangles of zero area
// (exactly, by the orientation predicate) cover nothing and are counted.
//
// Algorithm (cross scanlines). Scanlines at the row boundaries y = r cut the scene into bands,
// and scanlines at the column boundaries x = c cut a band into pixel cells. Inside a cell the
// x-events — vertices, the crossings of edges with the band's two lines and the proper
// crossings of two edges — cut it into slabs. Inside a slab no two boundaries cross, so each
// triangle's lower and upper boundary (the max / min of the supporting lines of its lower /
// upper edges, clamped to the band: exact for a convex polygon) is one straight segment, and
// all of them keep one order: the span between two consecutive boundaries is a trapezoid
// (vertical sides) covered by a fixed set of triangles. Its visible triangle is the one nearest
// at all four corners (depth is affine, so it is then nearest over the whole trapezoid). Where
// none is — interpenetrating triangles, whose intersection line crosses the span — the span is
// cut by the half-planes d_a ≥ d_b into the convex region where each triangle is nearest (the
// intersection lines become piece edges; exact depth ties go to the lower triangle index).
// Consecutive spans with the same visible triangle are merged; a cell with one triangle gives
// that triangle's clipped polygon as one piece, and so does (as the whole cell) a cell whose
// nearest triangle covers it all (strictly nearest at its four corners; not in a view that
// records hidden parts). Triangles that cover the whole cell take no part in a slab's sort
// (their bounds are the band's lines). The pieces of one triangle in one pixel form
// its fragment (area and centroid: the shading point).
//
// Robustness. Topology is decided with exact predicates (gbuf::Orient2dSign) on the input
// points: which side of an edge a triangle lies on, and whether two edges cross properly (edges
// that share an endpoint, or are collinear, never do: shared edges and T-junctions make no
// events). Every value along an edge is computed from the edge alone, with its endpoints in one
// canonical order (y = p.y + (x − p.x)·slope, p the left end), so two triangles sharing an edge
// see bit-identical boundary values, and the spans on its two sides meet without a gap or an
// overlap: abutting triangles of one colour leave no seam. The spans of a slab share their
// boundary values, so the areas of a slab's pieces add up to the slab's covered area.
// Error bound: each boundary value and event carries a relative error of a few ulps of the
// window's coordinates, so the area of a piece is within 8·ε·M of the region it stands for
// (ε = 2^-53, M the largest coordinate magnitude in pixels, taken ≥ 1: 1.5e-11 of a pixel at
// M = 16384), and a missed crossing within rounding of a slab's side misplaces at most the
// rounding squared over the edges' angle. Slivers under 0.1 px are no special case.
//
// Threads: CrossScan runs its bands of rows in parallel (oneTBB); the result does not depend on
// the schedule. Buffers are plain values; reading them from several threads is safe.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "render/geometry.h"

namespace render {

struct XsScene {
  int width = 0, height = 0;  // the window, pixels
  std::vector<Vec2> vertices;  // pixel coordinates; shared vertices make shared edges
  std::vector<std::array<int32_t, 3>> triangles;
  std::vector<std::array<double, 3>> depth;  // per triangle: (a, b, c) of d = a·x + b·y + c
};

// One visible piece: a convex polygon (counter-clockwise in x-right / y-down pixel coordinates
// seen as a math frame, i.e. positive shoelace area) of `count` points from `first`.
struct XsPiece {
  int64_t first = 0;
  int32_t count = 0;
  int32_t triangle = -1;
};

// The visible part of one triangle within one pixel: its pieces, area (pixels²) and centroid.
struct XsFragment {
  int32_t triangle = -1;
  int32_t pieceCount = 0;
  int64_t firstPiece = 0;
  double area = 0;
  Vec2 centroid;
};

struct CrossScanBuffer {
  int width = 0;             // pixels per row
  int rowBegin = 0, rows = 0;  // the rows held: [rowBegin, rowBegin + rows) of the window
  std::vector<int64_t> pixelStart;  // (rows · width + 1): fragments of pixel (x, y) are
                                    // [pixelStart[i], pixelStart[i + 1]), i = (y − rowBegin)·width + x
  std::vector<XsFragment> fragments;  // per pixel by triangle index
  std::vector<XsPiece> pieces;
  std::vector<Vec2> points;
  // Only with XsOptions::recordHidden: the parts of triangles that lie under a nearer one (as
  // seen from this view), as convex pieces; they tile, with the visible pieces, the part of each
  // triangle inside the window. The two-pass shadows' light view uses them.
  std::vector<XsPiece> hidden;

  size_t PixelIndex(int x, int y) const { return static_cast<size_t>(y - rowBegin) * width + x; }
  double Coverage(int x, int y) const;  // Σ fragment areas of the pixel, in [0, 1] up to rounding
};

struct XsOptions {
  bool recordHidden = false;
  // false: fragments only (area and centroid, exactly the sums over the pieces they stand for;
  // pieceCount 0, no points), the visible pieces are not kept. For shading that needs no more
  // (the box filter, no texture, no shadow cuts); hidden pieces are kept all the same.
  bool pieces = true;
  // With pieces = false: when set, each pixel's fragments (in triangle order, n ≥ 1) are handed
  // to it as the scan finds them, instead of being kept in the buffer (which then holds none).
  // Called from the scan's worker threads, once per pixel with fragments, pixels in any order.
  using PixelFn = std::function<void(int x, int y, const XsFragment* fragments, int n)>;
  PixelFn onPixel;
  int rowBegin = 0, rowEnd = -1;  // the rows to scan (−1: to the window's last)
};

struct XsStats {
  int64_t triangles = 0, degenerate = 0;  // input, and of those with zero area
  int64_t cells = 0, sharedCells = 0;     // cells reached; of those, with two triangles or more
  int64_t slabs = 0, crossings = 0, splits = 0;  // slabs swept, edge crossings, spans cut by depth
  int64_t pieces = 0, fragments = 0;
};

CrossScanBuffer CrossScan(const XsScene& scene, const XsOptions& options = {}, XsStats* stats = nullptr);

// The same visible pieces cut at another grid: new pixel coordinates are (p − origin) · scale, a
// window of width × height new pixels (so scale 8 with origin (x0, y0) re-renders the region from
// source pixel (x0, y0) at 8 × 8 new pixels per old one; scale < 1 coarsens). No visibility is
// redone: the result is exact coverage at the new scale, as far as the source's pieces are.
// scale must be > 0 and finite; pieces outside the window are dropped.
CrossScanBuffer Resample(const CrossScanBuffer& buffer, double scale, Vec2 origin, int width, int height);

// Convex-polygon helpers shared by the buffer's users (shadows, texture, filters).
// Shoelace area (positive counter-clockwise) and the first moments ∫x, ∫y over the polygon.
double PolygonArea(const Vec2* p, int n);
void PolygonMoments(const Vec2* p, int n, double& area, double& mx, double& my);
// ∫ 1, x, y, x·y over the polygon (for bilinear weights), coordinates taken relative to `o`.
void PolygonBilinearMoments(const Vec2* p, int n, Vec2 o, double m[4]);
// Keeps the part of a convex polygon where a·x + b·y + c ≥ 0 (`out` must not alias `in`).
void ClipHalfPlane(const std::vector<Vec2>& in, double a, double b, double c, std::vector<Vec2>& out);
// The convex hull of points (exact orientation tests; collinear points dropped), counter-
// clockwise. A polygon that is convex only up to rounding (its points mapped through a
// projection) becomes exactly convex, so each edge's line bounds it: clipping by a tiny edge of a
// slightly reflex polygon would cut it.
void ConvexHull(const Vec2* p, int n, std::vector<Vec2>& out);
// The intersection of two convex polygons (either orientation; `out` counter-clockwise). b must
// be convex exactly (ConvexHull) for the result to be exact to rounding.
void IntersectConvex(const Vec2* a, int na, const Vec2* b, int nb, std::vector<Vec2>& out,
                     std::vector<Vec2>& scratch);
// The parts of a convex polygon in the unit cells [ix, ix + 1] × [iy, iy + 1] it overlaps with
// positive area: appended to `parts`, their points to `points` (first indexes `points`).
struct CellPart {
  int64_t ix = 0, iy = 0;
  int32_t first = 0, count = 0;
};
void SplitToCells(const Vec2* p, int n, std::vector<CellPart>& parts, std::vector<Vec2>& points,
                  std::vector<Vec2>& scratch1, std::vector<Vec2>& scratch2);

}  // namespace render

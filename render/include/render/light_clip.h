// Light clipping: for one shaded point, the exact part of a light that no occluder hides.
//
// Area lights. The light polygon is taken into a 2-D frame on its plane, centred on the foot of
// the shaded point p, and clipped to p's horizon (the half-plane where N·ω ≥ 0). Each candidate
// triangle is clipped in 3-D to the pyramid from p over the clipped light's bounding box and to
// the near side of the light plane (only that part can hide light), then projected centrally
// from p onto the light plane. (Not to p's horizon as well: cuts along the horizon would run
// within rounding of the light's own horizon edge, and what lies below it projects outside the
// clipped light anyway.) The visible region is
//     V = { points of the clipped light covered by no projected occluder },
// found as an arrangement of segments: every light and occluder edge is split where another
// crosses it, and each piece is kept where V lies on exactly one side of it. Which side is
// decided by winding numbers (crossings of an axis-parallel ray from the piece's middle into its
// right side, within 60° of its normal), so overlapping shadows fuse without building a polygon
// union, and no loop needs to be traced: the integrals of light_integrals.h are sums over the
// kept pieces. The light's edges within rounding of an axis of its frame are made exactly
// axis-parallel, and occluder vertices cut by the pyramid's sides are snapped onto them.
//
// Polygon and edge reduction: on a closed, consistently wound mesh only the faces p sees from
// behind are used (every ray from p that crosses the solid leaves it through one of them), and
// a run of such faces is projected as its outline only: the piece of an edge shared by two of
// them facing p the same way cancels and is never projected (both cut it at bit-identical
// points), so what remains is the run's silhouette as seen from p and its cut by the pyramid;
// for open meshes both sides are used and an edge shared by faces facing p oppositely (a
// silhouette edge as seen from p) is kept. ClipStats::edges counts what was projected.
//
// Cost: the arrangement is bucketed in a uniform grid over the light's box (about n cells for
// n edges), so splits and crossing counts visit the edges near a piece and along its ray only;
// for a convex light with no occluder edge reaching into it, one winding number decides between
// full light and umbra.
//
// Robustness (choice: floating point with exact predicates, no integer snapping). Topology is
// decided with the exact orientation predicate (gbuf::Orient2dSign) on the projected points;
// shared vertices project to bit-identical points, so shared and overlapping edges are exactly
// collinear and are handled by a symbolic rule (a piece lying on several collinear edges is
// decided once, by the lowest-numbered one, with the winding on each side counted from the
// directions of all of them). Intersection points are rounded, but each is computed once per
// pair (by a formula that does not depend on which edge asks) and both edges end their pieces
// at that same point, so the kept pieces always close up; where an occluder edge runs within
// rounding of another edge without being bit-identical (vertices cut by the pyramid's sides are
// snapped exactly onto them), both see each other on consistent sides (exact predicates on
// their ends) and the pieces kept on either side enclose a sliver of that width, so the error
// stays at the rounding of the coordinates. A triangle whose plane passes through p within the
// rounding bound of the orientation test is seen edge-on and skipped; points computed on a
// surface are lifted off it by the caller first (Shader::Shade), so a neighbour they touch is
// never seen from behind by rounding. Measured: a brute-force quadrature of the visible light
// agrees to 1e-17 where it converges (tests/render/light_test.cpp).
// Clipper 1 (integer coordinates) was not used: scaling to 2^62 would still round every
// projected vertex, and its per-call allocations cost more than the whole arrangement here.
//
// Linear lights. The segment is clipped to p's horizon; each candidate triangle is cut by the
// plane through p and the light, the cut clipped to the triangle p–A–B, and its central
// projection from p onto the light is an interval; the visible part is the segment minus the
// union of the intervals (sorted and merged: exact up to rounding of the interval ends).
//
// Threads: the functions are reentrant; each thread passes its own ClipScratch.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "render/geometry.h"
#include "render/light_integrals.h"

namespace render {

// A planar area light in its own frame: normal points to the emitting side, polygon CCW about it.
struct AreaLightFrame {
  Vec3 origin, e1, e2, normal;
  std::vector<Vec2> polygon;  // (e1, e2) coordinates relative to origin, counter-clockwise
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0;  // bounding box of the polygon
  double area = 0;
  bool convex = false;  // every turn left (exactly): enables the all-or-nothing shortcut
  Rgb radiance{0, 0, 0};
};

// Fails (kInvalidArgument) for fewer than 3 vertices, zero area, a non-planar polygon (a vertex
// farther than 1e-9 of its size from the plane) or a self-intersecting one.
gbuf::Expected<AreaLightFrame> MakeAreaLightFrame(const Light& light);

struct LinearLightFrame {
  Vec3 a, u;       // start and unit direction
  double length = 0;
  Rgb intensity{0, 0, 0};
};

gbuf::Expected<LinearLightFrame> MakeLinearLightFrame(const Light& light);

// A shaded point: position, unit normal (the side that is lit), and the triangle it lies on
// (−1: none), which is never its own occluder.
struct ShadePoint {
  Vec3 p{0, 0, 0};
  Vec3 n{0, 0, 1};
  int32_t ownTriangle = -1;
};

struct ClipStats {
  int64_t candidates = 0;  // triangles handed in
  int64_t occluders = 0;   // of those, the ones that reach the pyramid (clipped and projected)
  int64_t edges = 0;       // occluder edges projected after polygon and edge reduction
  int64_t pieces = 0;      // boundary pieces of the visible region
};

// Per-thread scratch space. Sized for one geometry (triangle marks); reuse it for every point.
struct ClipScratch {
  explicit ClipScratch(int32_t triangles = 0) : mark(static_cast<size_t>(triangles), 0) {}
  std::vector<uint32_t> mark;  // per triangle: stamp << 1 | facing bit of an inside triangle
  uint32_t stamp = 0;
  // Internal buffers (reused between calls).
  std::vector<Vec2> poly, poly2;
  struct Seg {
    Vec2 a, b;
    int32_t light;  // 1: a light edge, 0: an occluder edge
  };
  std::vector<Seg> segs, out;
  struct Split {
    double t;  // along the edge
    Vec2 p;    // the point itself: shared, bit for bit, by the two edges that meet there
  };
  std::vector<Split> splits;
  struct Poly {
    int32_t tri;
    int32_t facing;  // +1: projects counter-clockwise, −1 clockwise
    int32_t first, count;  // into verts / labels
  };
  std::vector<Poly> polys;
  std::vector<Vec2> verts;
  std::vector<int8_t> labels;  // per vertex, the edge that starts there: 0..2 the triangle's, 3 + j plane j
  std::vector<int32_t> cellStart, cellItems;  // the arrangement's uniform grid
  struct VertexCache {  // per vertex and point: offset from p, plane values, projection
    uint32_t stamp = 0;
    int8_t projected = 0;  // 0 not yet, 1 ok, −1 not projectable
    Vec3 d;
    double f[6];
    Vec2 q;
  };
  std::vector<VertexCache> vcache;
  uint32_t vstamp = 0;
  std::vector<uint32_t> seen;
  uint32_t seenStamp = 0;
  struct Coll {
    int32_t j, dir;
    double lo, hi;
  };
  std::vector<Coll> coll;
  std::vector<uint32_t> skip;
  uint32_t skipStamp = 0;
  std::vector<std::array<double, 2>> intervals;
  std::vector<double> work;
};

// The visible part of an area light from q.p as edges (the boundary of V, counter-clockwise as
// seen from p, ready for light_integrals.h), and `foot`, the vector from p to its foot on the
// light plane. Empty when p is behind the light or the light is below p's horizon or hidden.
// `unoccluded` (optional) receives the horizon-clipped light itself, unshadowed.
void VisibleArea(const AreaLightFrame& light, const SceneGeometry& geom,
                 std::span<const int32_t> candidates, const ShadePoint& q, ClipScratch& scratch,
                 std::vector<EdgeRay>& visible, Vec3& foot, ClipStats* stats = nullptr,
                 std::vector<EdgeRay>* unoccluded = nullptr);

// Keeps the part of a region (edges as VisibleArea gives them, all on the light plane) where
// w·ω ≥ 0: the pieces inside the half-space plus the stretches of the dividing line inside the
// region, so the result is again a closed boundary. Used for the Phong lobe's hemisphere.
void ClipRegionToHemisphere(const std::vector<EdgeRay>& in, const Vec3& w, const Vec3& foot,
                            std::vector<EdgeRay>& out);

// The visible parts of a linear light from q.p as parameter intervals [t0, t1] along it
// (t in length units from light.a), sorted and disjoint, within p's horizon.
void VisibleSegment(const LinearLightFrame& light, const SceneGeometry& geom,
                    std::span<const int32_t> candidates, const ShadePoint& q, ClipScratch& scratch,
                    std::vector<std::array<double, 2>>& visible, ClipStats* stats = nullptr);

// Does the open segment from p to p + d cross triangle t (Möller–Trumbore in double, the segment
// parameter in (1e-9, 1 − 1e-9))? The shadow test of the Monte Carlo mode and the point light.
bool SegmentHitsTriangle(const SceneGeometry& geom, int32_t t, const Vec3& p, const Vec3& d);

}  // namespace render

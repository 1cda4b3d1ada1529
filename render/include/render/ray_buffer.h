// The ray-oriented buffer: space around a light divided into cells by the rays the light sends,
// each cell listing the polygons whose shadow volume may cross it, so that a shaded point tests
// only the polygons of its cell instead of the whole scene.
//
// Linear light A→B (length L). A point x has cylindrical coordinates about the light's line: the
// angle φ about it, and in the half-plane at that angle the two ray angles α (at A, from the
// direction A→B) and β (at B, from B→A). The rays from x to the light fill the triangle x–A–B
// of that half-plane, which is exactly the set {φ = φ(x), α ≤ α(x), β ≤ β(x)}. So a polygon T
// can hide part of the light from p only if T reaches p's half-plane and has points with α ≤ α(p)
// and β ≤ β(p): T's shadow volume lies in the region φ ∈ Φ(T), α ≥ α_min(T), β ≥ β_min(T).
// The buffer is 2-D radial sectors (φ) divided into radial sub-sectors (α × β); each polygon is
// scan-converted cylindrically into the sectors its φ-range crosses (the range is exact: the
// vertices' angles, unless the line pierces the polygon's shadow, when it is every sector) and,
// within a sector, stored at the sub-sector of (α_min, β_min); a query visits the sub-sectors
// with α ≤ α(p), β ≤ β(p) (a 64-bit occupancy mask per row makes that a few word operations).
// α_min, β_min are lower bounds from the polygon's cylindrical bounding box (r the distance to
// the line, exact for the triangle; s along it).
//
// Area light (planar polygon inside a rectangle [x0, x1] × [y0, y1] of its plane, z the height
// above it). Coupled scan conversion: seen along the rectangle's x axis the light is the segment
// y ∈ [y0, y1] and the pyramid from p over the rectangle projects into the triangle p–y0–y1, i.e.
// the ray angles α_u, β_u at its ends are at most p's; seen along y, likewise α_v, β_v. The
// pyramid is the intersection of the two wedges, so x can hide light from p only if all four
// angles of x are at most p's. Each polygon (clipped to z ≥ 0) is scan-converted into both
// views at once and stored at the cell of its four minima (exact: angles of a convex polygon
// seen from a point outside it are extreme at vertices); the buffer is (α_u, β_u, α_v) with
// α_u, β_u the row and α_v the occupancy mask (bins at the quantiles of the stored bounds), and
// each cell is sorted by β_v so a query reads only its entries with β_v at most the point's.
//
// Point light: directions about the light (φ about an axis perpendicular to the scene's
// direction, θ from it), each polygon in every cell of its angular box; a query reads one cell.
//
// Polygon reduction: polygons of closed, consistently wound meshes that face away from the
// whole light are never stored (a ray from a point to the light that crosses the solid leaves
// it through a face that faces that light point), nor polygons behind the light's plane (area),
// nor degenerate ones. Every candidate list is conservative: each polygon that hides any part of
// the light from p is in it (held against a brute-force oracle in tests/render).
//
// Every entry also keeps its exact bounds, so a query returns the polygons whose conservative
// shadow volume contains p (`listed`: the entries the query read to find them). Threads: built once,
// then queried concurrently (const).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "render/geometry.h"
#include "render/light_clip.h"

namespace render {

class RayBuffer {
 public:
  virtual ~RayBuffer() = default;
  // Appends the candidate occluders of point p to `out` (cleared first); `listed` (optional)
  // receives how many entries the visited cells held.
  virtual void Candidates(const Vec3& p, std::vector<int32_t>& out, int64_t* listed) const = 0;
  virtual int64_t Entries() const = 0;  // stored entries (memory figure)
  virtual int64_t Stored() const = 0;   // polygons kept after polygon reduction
};

std::unique_ptr<RayBuffer> BuildAreaBuffer(const AreaLightFrame& light, const SceneGeometry& geom);
std::unique_ptr<RayBuffer> BuildLinearBuffer(const LinearLightFrame& light, const SceneGeometry& geom);
std::unique_ptr<RayBuffer> BuildPointBuffer(const Vec3& position, const SceneGeometry& geom);
// The baseline: every non-degenerate polygon is a candidate for every point.
std::unique_ptr<RayBuffer> BuildAllPolygons(const SceneGeometry& geom);

}  // namespace render

// Closed-form integrals of light over the directions a polygon or a segment subtends at a point.
//
// Polygons. A region on a plane is given by its boundary as oriented edges, each as the two
// vectors from the shaded point p to its ends (any lengths > 0, all ends on the region's plane,
// which must not contain p). The edges form closed cycles, oriented counter-clockwise as seen
// from p (the region on the left of each edge when p looks at the plane); holes run the other
// way; cycles and edges may come in any order and pieces of one straight edge may be split, so
// the output of the light clipper (light_clip.h) is used as it is. The integrals are sums over
// edges (Stokes' theorem on the sphere of directions):
//   CosineIntegral  = ∫_A (N·ω) dω = −½ Σ Θ_e (N·m_e)      (Lambert's formula; form factor / π)
//   PhongCosine     = ∫_A (R·ω)^n (N·ω) dω                  (Arvo's double-axis moment)
// with Θ_e the angle the edge subtends and m_e = normalize(a × b). The Phong moment uses
//   (k+1) τ^k = (k−1) τ^(k−2) − Σ_e (R·m_e) ∫_e (R·u)^(k−1) ds        (single-axis moments)
//   (n+2) τ^(n,1) = n (R·N) τ^(n−1) − Σ_e (N·m_e) ∫_e (R·u)^n ds,
// derived from the surface divergence of g^k ∇h on the sphere (g = R·u, h = N·u; J. Arvo,
// "Applications of irradiance tensors to the simulation of non-Lambertian phenomena",
// SIGGRAPH 1995), with τ^0 the solid angle (Van Oosterom–Strackee per edge) and the arc integrals
// ∫ cos^k by their two-term recurrence. Every term is a closed form; the cost is O(n) per edge.
// Both recurrences have factors (k−1)/(k+1) ≤ 1, so rounding errors do not grow with n.
// The region must lie in N's hemisphere (CosineIntegral, PhongCosine) and in R's (PhongCosine):
// the polynomial integrands are not clamped; the clipper clips the light to them first.
//
// Segments. A line A + t·û (û unit, t in length units) seen from p; over t ∈ [t0, t1]:
//   SegmentCosine      = ∫ (N·ω) / r² dt                  (diffuse term of a linear light)
//   SegmentPhongCosine = ∫ max(0, R·ω)^n (N·ω) / r² dt    (its Phong term; clamped here)
// in closed form through the angle γ in the plane of p and the line (dt / r² = dγ / h, h the
// distance from p to the line). The interval must lie in N's hemisphere (N·ω ≥ 0).
//
// All functions are pure and thread-safe.
#pragma once

#include <vector>

#include "render/scene.h"

namespace render {

struct EdgeRay {
  Vec3 a, b;  // from the shaded point to the edge's start and end
};

double CosineIntegral(const std::vector<EdgeRay>& edges, const Vec3& n);

// Solid angle of the region (sr). `foot`: the vector from p to any point of the region's plane
// (the triangles foot–a–b are summed, so it need not lie inside the region).
double SolidAngle(const std::vector<EdgeRay>& edges, const Vec3& foot);

// ∫_A (R·ω)^n (N·ω) dω; R, N unit, n ≥ 0. `foot` as for SolidAngle (needed for odd... even n−1).
// `work` is scratch space (resized as needed) so a caller in a loop does not allocate.
double PhongCosine(const std::vector<EdgeRay>& edges, const Vec3& r, const Vec3& n, int exponent,
                   const Vec3& foot, std::vector<double>& work);

double SegmentCosine(const Vec3& p, const Vec3& a, const Vec3& u, double t0, double t1, const Vec3& n);

double SegmentPhongCosine(const Vec3& p, const Vec3& a, const Vec3& u, double t0, double t1,
                          const Vec3& r, const Vec3& n, int exponent);

}  // namespace render

// Contact regions of the exact inverse offset (private): feasible sets of slope vectors as
// convex polygons (each edge on its own line), the displacement boxes they map to, the hulls a
// primitive's regions are kept as, and the general path's edge and vertex regions.
#pragma once

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <initializer_list>
#include <vector>

#include "context.h"

namespace cam::exact {

// A half-plane a·u + b·v ≤ c of slope vectors.
struct HalfPlane {
  double a = 0, b = 0, c = 0;
};

// The half-plane left of the directed line P → Q (the interior of a counter-clockwise polygon).
inline HalfPlane LeftOf(const Vector2d& P, const Vector2d& Q) {
  const double dx = Q.x() - P.x(), dy = Q.y() - P.y();
  return {dy, -dx, dy * P.x() - dx * P.y()};
}

// Slope vectors (u, v) of a feasible contact as a convex polygon (a segment or a point allowed),
// in a fixed buffer: each clip adds at most one vertex, and past the capacity clipping stops
// (the polygon stays a superset: conservative). Each edge keeps the line it lies on (edge i runs
// from v[i] to v[i + 1] on line ln[i]), so a clip computes its new corners as the crossing of two
// lines, not by interpolating between corners: the corners of an unbounded set lie at ±1e12, and
// interpolating between them puts a crossing near the origin off by ~1e-4 in slope — more than
// the slope of a near-level sliver at a plateau's edge (CL-model issue: a flat cutter 4.9 mm low).
struct Poly {
  static constexpr size_t kCap = 48;
  std::array<Vector2d, kCap> v;
  std::array<HalfPlane, kCap> ln;
  size_t n = 0;
  Poly() = default;
  // A counter-clockwise polygon from its corners (edge lines through consecutive corners).
  Poly(std::initializer_list<Vector2d> pts) {
    for (const Vector2d& q : pts) v[n++] = q;
    for (size_t i = 0; i < n; ++i) ln[i] = LeftOf(v[i], v[(i + 1) % n]);
  }
  // The segment m0–m1 lying on the line a·u + b·v = c.
  static Poly Segment(const Vector2d& m0, const Vector2d& m1, double a, double b, double c) {
    Poly p;
    p.n = 2;
    p.v[0] = m0;
    p.v[1] = m1;
    p.ln[0] = {a, b, c};
    p.ln[1] = {-a, -b, -c};
    return p;
  }
  // Copies only the points in use (the buffer is large, the polygons small).
  Poly(const Poly& o) : n(o.n) {
    std::copy(o.v.begin(), o.v.begin() + static_cast<std::ptrdiff_t>(n), v.begin());
    std::copy(o.ln.begin(), o.ln.begin() + static_cast<std::ptrdiff_t>(n), ln.begin());
  }
  Poly& operator=(const Poly& o) {
    n = o.n;
    std::copy(o.v.begin(), o.v.begin() + static_cast<std::ptrdiff_t>(n), v.begin());
    std::copy(o.ln.begin(), o.ln.begin() + static_cast<std::ptrdiff_t>(n), ln.begin());
    return *this;
  }
  size_t size() const { return n; }
  bool empty() const { return n == 0; }
  const Vector2d& operator[](size_t i) const { return v[i]; }
  void push_back(const Vector2d& q, const HalfPlane& line) {
    v[n] = q;
    ln[n++] = line;
  }
  const Vector2d* begin() const { return v.data(); }
  const Vector2d* end() const { return v.data() + n; }
};

// The slack of the constraint a·u + b·v ≤ c: the same everywhere along its line (so the relaxed
// set is a half-plane and the clipped polygon contains the true set), relative to the constraint's
// own numbers — kRelax covers the rounding of a, b, c (coordinate differences) for slopes up to
// ~1e7, beyond which a profile's contact radius no longer moves.
inline double Slack(double a, double b, double c) {
  return kRelax * (std::fabs(c) + std::fabs(a) + std::fabs(b));
}

// Where the edge P → Q on line e crosses line k (f values: k's at P and Q). Cramer's rule on the
// two lines when they meet at a fair angle (accurate near the origin whatever the corners'
// magnitude); along the edge by its parameter when they are nearly parallel (where the crossing
// is ill-conditioned on the lines but its place on the edge is not).
inline Vector2d Crossing(const Vector2d& P, const Vector2d& Q, double fp, double fq, const HalfPlane& e,
                         const HalfPlane& k) {
  const double det = e.a * k.b - k.a * e.b;
  const double ne = std::fabs(e.a) + std::fabs(e.b), nk = std::fabs(k.a) + std::fabs(k.b);
  if (std::fabs(det) > 1e-3 * ne * nk) {
    Vector2d x((e.c * k.b - k.c * e.b) / det, (e.a * k.c - k.a * e.c) / det);
    // Rounding may put it a hair beyond the edge's ends: keep it on the edge's box.
    x.x() = std::clamp(x.x(), std::min(P.x(), Q.x()), std::max(P.x(), Q.x()));
    x.y() = std::clamp(x.y(), std::min(P.y(), Q.y()), std::max(P.y(), Q.y()));
    return x;
  }
  const double s = fp / (fp - fq);
  return P + s * (Q - P);
}

// Keeps the part of `p` where a·u + b·v ≤ c (with slack), Sutherland–Hodgman on a convex polygon.
Poly Clip(const Poly& p, double a, double b, double c);

// The displacements of contacts with slope vectors in P, as boxes over angular slices narrow
// enough that each box is a few samples wide at the rim (a thin polygon through the origin —
// a crease from a gentle face to a steep one — maps to a thin radial strip, not to a disc).
void DisplacementBoxes(const Profile& prof, const Poly& P, double h, std::vector<Box2>& out);


// The regions of one primitive while they are built, appended to its thread's arena.
struct LocalRegions {
  Arena& A;
  int32_t r0;
  double ylo = kInf, yhi = -kInf;
  explicit LocalRegions(Arena& a) : A(a), r0(static_cast<int32_t>(a.regions.size())) {}
  bool empty() const { return static_cast<int32_t>(A.regions.size()) == r0; }
  int32_t r1() const { return static_cast<int32_t>(A.regions.size()); }
  void AddHull(std::vector<Vector2d>& in, double e);
};

// The x-extent at height y of a convex polygon grown by e: the polygon's extent within the strip
// [y − e, y + e], widened by e (contains the grown polygon's row; exact for e = 0).
inline bool PolySpan(const Vector2d* p, int n, double e, double y, double& xlo, double& xhi) {
  const double ya = y - e, yb = y + e;
  double lo = kInf, hi = -kInf;
  for (int k = 0; k < n; ++k) {
    const Vector2d& P = p[k];
    const Vector2d& Q = p[k + 1 < n ? k + 1 : 0];
    if (P.y() >= ya && P.y() <= yb) {
      lo = std::min(lo, P.x());
      hi = std::max(hi, P.x());
    }
    for (double yc : {ya, yb})
      if ((P.y() < yc && Q.y() > yc) || (P.y() > yc && Q.y() < yc)) {
        const double x = P.x() + (yc - P.y()) * (Q.x() - P.x()) / (Q.y() - P.y());
        lo = std::min(lo, x);
        hi = std::max(hi, x);
      }
  }
  if (!(lo <= hi)) return false;
  xlo = lo - e;
  xhi = hi + e;
  return true;
}

// ---- The general path's regions (any profile; the ball path has its own in ball.cpp) ----
using Arenas = tbb::enumerable_thread_specific<Arena>;

// Ball-like profiles (one arc r on the axis): the tip-to-contact displacement of slope vector m
// is r·m/√(1 + |m|²), r times the unit normal's XY part, so a segment of slopes (a great-circle
// arc of normals) maps into its chord grown by the arc's sagitta r(1 − cos(φ/2)). Arcs are cut
// into pieces of at most phiMax, whose sagitta is at most a quarter pitch.
struct ArcPoints {
  double arcR, phiMax;
  // Appends the displacements along the arc of normals from slope m0 to m1 (m1 excluded unless
  // `last`), displaced by `at`; returns the sagitta left between consecutive points.
  double operator()(const Vector2d& m0, const Vector2d& m1, const Vector2d& at, bool last,
                    std::vector<Vector2d>& q) const;
};

// The edge case: edge g's regions (the swept segment of its feasible slopes) and its record in
// this thread's arena, unless it is hidden, vertical, below the floor or without a feasible slope;
// edgeFlat[g] says whether it is an interior edge of a flat region.
// axisArc: the profile is one arc on the axis (arcs cuts its arcs of normals).
void GeneralEdgeRegion(const Context& ctx, bool axisArc, const ArcPoints& arcs, Arenas& arenas,
                       std::vector<char>& edgeFlat, int g);
// The vertex case: vertex v's regions (its slope polygon's displacements) and its record, when
// some non-flat edge needs it; with kinks in the profile also a vertex without a smooth region.
// kinks: prof.Kinks(), the radii of the profile's kinks.
void GeneralVertexRegion(const Context& ctx, bool axisArc, const std::vector<double>& kinks, const ArcPoints& arcs,
                         Arenas& arenas, const std::vector<char>& vertexNeeded, int v);

}  // namespace cam::exact

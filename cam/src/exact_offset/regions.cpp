// Contact regions of the exact inverse offset: see regions.h (and cam/exact_offset.h for the
// first-order conditions they come from).
#include "regions.h"

#include <tbb/enumerable_thread_specific.h>

#include "cam/cutter.h"

namespace cam::exact {

namespace {

// The bounding box of the annular sector {r·(cos θ, sin θ) : r ∈ [r0, r1], θ ∈ [t0, t1]}.
Box2 SectorBox(double r0, double r1, double t0, double t1) {
  Box2 b;
  if (t1 - t0 >= 2 * M_PI) {
    b.Add(-r1, -r1);
    b.Add(r1, r1);
    return b;
  }
  for (double r : {r0, r1})
    for (double t : {t0, t1}) b.Add(r * std::cos(t), r * std::sin(t));
  // Axis directions inside the angular range reach r1.
  for (int k = -4; k <= 8; ++k) {
    const double a = k * 0.5 * M_PI;
    if (a >= t0 && a <= t1) b.Add(r1 * std::cos(a), r1 * std::sin(a));
  }
  return b;
}


// Distance from the origin to a convex polygon (0 when it contains the origin), its farthest
// vertex, and the angular range it covers seen from the origin (full when it holds the origin).
struct PolyReach {
  double gmin = 0, gmax = 0, t0 = 0, t1 = 2 * M_PI;
};
PolyReach Reach(const Poly& p) {
  PolyReach r;
  for (const Vector2d& q : p) r.gmax = std::max(r.gmax, q.norm());
  const size_t n = p.size();
  if (n == 0) return r;
  // Distances from the origin come from each edge's own line (|c| / |(a, b)|), not from its
  // corners: an unbounded set has corners at ±1e12, and projecting the origin onto an edge
  // through one of them loses ~1e-4 in slope — it made near-level slopes look like slope 0
  // (and dropped the directions of the corners near the origin).
  auto segDist = [&](size_t i) {
    const Vector2d& P = p[i];
    const Vector2d& Q = p[(i + 1) % n];
    double d = std::min(P.norm(), Q.norm());
    const Vector2d pq = Q - P;
    const double L2 = pq.squaredNorm();
    const HalfPlane& l = p.ln[i];
    const double ab2 = l.a * l.a + l.b * l.b;
    if (L2 > 0 && ab2 > 0) {
      const Vector2d foot = (l.c / ab2) * Vector2d(l.a, l.b);
      const double t = (foot - P).dot(pq);
      if (t >= 0 && t <= L2) d = std::min(d, std::fabs(l.c) / std::sqrt(ab2));
    }
    return d;
  };
  // The origin inside (every edge's line has it on its inner side) and how deep: a polygon that
  // only touches the origin (a level neighbour: slope 0 on its boundary) holds it within its
  // slack, ~kRelax; deeper than kInside it holds every direction around it.
  constexpr double kInside = 8 * kRelax;
  bool inside = n >= 3, strictly = n >= 3;
  for (size_t i = 0; i < n && inside; ++i) {
    const HalfPlane& l = p.ln[i];
    const double ab = std::sqrt(l.a * l.a + l.b * l.b);
    if (!(ab > 0)) continue;  // a corner repeated by a clip through it: no edge
    const double dist = l.c / ab;
    if (dist < 0) inside = false;
    if (!(dist > kInside)) strictly = false;
  }
  if (strictly) return r;  // gmin 0, every direction
  double dmin = 0;
  if (!inside) {
    dmin = kInf;
    if (n == 1) dmin = p[0].norm();
    for (size_t i = 0; i + (n == 2 ? 1 : 0) < n && n >= 2; ++i) dmin = std::min(dmin, segDist(i));
  }
  r.gmin = dmin;
  // The origin is outside or on the boundary: the polygon lies in a half-plane through it, and
  // its directions span at most π around the mean direction of its corners (a corner at the
  // origin itself has none).
  constexpr double kAtOrigin = 1e-15;
  Vector2d c(0, 0);
  int far = 0;
  for (const Vector2d& q : p)
    if (q.norm() > kAtOrigin) {
      c += q / q.norm();
      ++far;
    }
  if (far == 0 || c.norm() < 1e-9) return PolyReach{r.gmin, r.gmax, 0, 2 * M_PI};
  const double base = std::atan2(c.y(), c.x());
  double lo = 0, hi = 0;
  for (const Vector2d& q : p) {
    if (q.norm() <= kAtOrigin) continue;
    const double a = std::atan2(c.x() * q.y() - c.y() * q.x(), c.dot(q));
    lo = std::min(lo, a);
    hi = std::max(hi, a);
  }
  if (hi - lo >= M_PI - 1e-6) return PolyReach{r.gmin, r.gmax, 0, 2 * M_PI};  // a half-plane: ambiguous side
  const double slack = 1e-9;
  r.t0 = base + lo - slack;
  r.t1 = base + hi + slack;
  return r;
}

// The displacement box for contacts whose slope vectors lie in polygon P, seen within the
// angular range [t0, t1].
Box2 DisplacementBox(const Profile& prof, const Poly& P, double t0, double t1) {
  const PolyReach r = Reach(P);
  const double rho0 = prof.RhoAtSlope(r.gmin);
  const double rho1 = std::min(prof.radius(), prof.RhoAtSlopeMax(r.gmax));
  if (rho0 > rho1 + 1e-12 * (1 + prof.radius())) return Box2{};
  if (r.t1 - r.t0 < 2 * M_PI) {  // the tighter of the two angular ranges
    t0 = std::max(t0, r.t0);
    t1 = std::min(t1, r.t1);
    if (t0 > t1) {
      t0 = r.t0;
      t1 = r.t1;
    }
  }
  return SectorBox(rho0, std::max(rho0, rho1), t0, t1);
}

// The region of an edge a→b swept by displacement box d.
void SweptBox(LocalRegions& L, const Vector3d& a, const Vector3d& b, const Box2& d, double e) {
  std::vector<Vector2d>& q = L.A.q;
  q.clear();
  for (const Vector3d* v : {&a, &b})
    for (double x : {d.x0, d.x1})
      for (double y : {d.y0, d.y1}) q.emplace_back(v->x() + x, v->y() + y);
  L.AddHull(q, e);
}

}  // namespace

// Keeps the part of `p` where a·u + b·v ≤ c (with slack), Sutherland–Hodgman on a convex polygon.
Poly Clip(const Poly& p, double a, double b, double c) {
  if (p.size() + 1 > Poly::kCap) return p;
  Poly out;
  const size_t n = p.size();
  if (n == 0) return out;
  const HalfPlane k{a, b, c + Slack(a, b, c)};
  std::array<double, Poly::kCap> fv;
  for (size_t i = 0; i < n; ++i) fv[i] = k.a * p[i].x() + k.b * p[i].y() - k.c;
  for (size_t i = 0; i < n; ++i) {
    const size_t j = (i + 1) % n;
    const double fp = fv[i], fq = fv[j];
    // A polygon that rounding left slightly non-convex can cross the line more than twice (a
    // CGAL mesh of a cone frustum cut from a plate did, issue 24): past the buffer's capacity
    // keep `p` unclipped, the superset the capacity rule above already accepts.
    if (out.size() + 2 > Poly::kCap) return p;
    if (fp <= 0) out.push_back(p[i], p.ln[i]);
    if ((fp <= 0) != (fq <= 0) && n > 1) {
      // Leaving (in → out): the new edge runs along k; entering: along the old edge's line.
      out.push_back(Crossing(p[i], p[j], fp, fq, p.ln[i], k), fp <= 0 ? k : p.ln[i]);
    }
  }
  return out;
}

// The displacements of contacts with slope vectors in P, as boxes over angular slices narrow
// enough that each box is a few samples wide at the rim (a thin polygon through the origin —
// a crease from a gentle face to a steep one — maps to a thin radial strip, not to a disc).
void DisplacementBoxes(const Profile& prof, const Poly& P, double h, std::vector<Box2>& out) {
  out.clear();
  if (P.empty()) return;
  const PolyReach r = Reach(P);
  const double rho1 = std::min(prof.radius(), prof.RhoAtSlopeMax(r.gmax));
  // Slope 0 has no direction: where the tool's bottom is flat (ρ ≤ RhoAtSlopeMax(0)) a
  // horizontal contact may lie in any direction.
  // Where the origin is only on the polygon's boundary (a horizontal neighbour), directions
  // outside the polygon's own range reach a tied contact on that neighbour's edge: the range
  // suffices.
  if (r.gmin == 0 && prof.RhoAtSlopeMax(0) > 0) out.push_back(SectorBox(0, prof.RhoAtSlopeMax(0), r.t0, r.t1));
  const double span = r.t1 - r.t0;
  const int slices = std::clamp(static_cast<int>(std::ceil(span * rho1 / (6 * h))), 1, 32);
  if (slices == 1) {
    const Box2 b = DisplacementBox(prof, P, r.t0, r.t1);
    if (!b.empty()) out.push_back(b);
    return;
  }
  const double step = span / slices;
  for (int k = 0; k < slices; ++k) {
    const double a = r.t0 + k * step, b = a + step;
    const Vector2d da(std::cos(a), std::sin(a)), db(std::cos(b), std::sin(b));
    // cross(da, m) ≥ 0 and cross(m, db) ≥ 0: the wedge of directions [a, b] (step < π).
    Poly s = Clip(P, da.y(), -da.x(), 0);
    s = Clip(s, -db.y(), db.x(), 0);
    if (s.empty()) continue;
    const Box2 bx = DisplacementBox(prof, s, a - 1e-9, b + 1e-9);
    if (!bx.empty()) out.push_back(bx);
  }
}

void LocalRegions::AddHull(std::vector<Vector2d>& in, double e) {
  std::sort(in.begin(), in.end(), [](const Vector2d& a, const Vector2d& b) {
    return a.x() != b.x() ? a.x() < b.x() : a.y() < b.y();
  });
  std::vector<Vector2d>& pts = A.pts;
  const size_t start = pts.size();
  auto cross = [](const Vector2d& o, const Vector2d& a, const Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  for (int pass = 0; pass < 2; ++pass) {
    const size_t base = pts.size();
    for (size_t k = 0; k < in.size(); ++k) {
      const Vector2d& q = pass == 0 ? in[k] : in[in.size() - 1 - k];
      while (pts.size() >= base + 2 && cross(pts[pts.size() - 2], pts.back(), q) <= 0) pts.pop_back();
      pts.push_back(q);
    }
    pts.pop_back();  // each chain's last point starts the other
  }
  if (pts.size() == start) pts.push_back(in.front());  // all points equal
  for (size_t k = start; k < pts.size(); ++k) {
    ylo = std::min(ylo, pts[k].y() - e);
    yhi = std::max(yhi, pts[k].y() + e);
  }
  A.regions.push_back({static_cast<int32_t>(start), static_cast<int32_t>(pts.size()), e});
}

double ArcPoints::operator()(const Vector2d& m0, const Vector2d& m1, const Vector2d& at, bool last,
                             std::vector<Vector2d>& q) const {
  const Eigen::Vector3d u0 = Eigen::Vector3d(m0.x(), m0.y(), 1).normalized();
  const Eigen::Vector3d u1 = Eigen::Vector3d(m1.x(), m1.y(), 1).normalized();
  const double phi = std::atan2(u0.cross(u1).norm(), u0.dot(u1));
  const int k = phi > phiMax ? std::min(64, static_cast<int>(std::ceil(phi / phiMax))) : 1;
  for (int i = 0; i < k + (last ? 1 : 0); ++i) {
    const double s = static_cast<double>(i) / k;
    // Slerp from u0 to u1.
    const Eigen::Vector3d u = phi > 1e-12 ? ((std::sin((1 - s) * phi) * u0 + std::sin(s * phi) * u1) / std::sin(phi)).eval()
                                          : u0;
    q.push_back(at + arcR * Vector2d(u.x(), u.y()));
  }
  return arcR * (1 - std::cos(0.5 * phi / k));
}

void GeneralEdgeRegion(const Context& ctx, bool axisArc, const ArcPoints& arcPoints, Arenas& arenas,
                       std::vector<char>& edgeFlat, int g) {
  const gbuf::Mesh& mesh = ctx.mesh;
  const Profile& prof = ctx.prof;
  const Vec<Half>& halves = ctx.halves;
  const Vec<int32_t>& groups = ctx.groups;
  const Hidden& hidden = ctx.hidden;
  const double R = ctx.R, tip = ctx.tip, h = ctx.h, pad = ctx.pad, flatTol = ctx.flatTol, floorZ = ctx.floorZ;
  const size_t s = static_cast<size_t>(groups[g]), e = static_cast<size_t>(groups[g + 1]);
  const int32_t ia = halves[s].lo, ib = halves[s].hi;
  const Vector3d& a = mesh.vertices[static_cast<size_t>(ia)];
  const Vector3d& b = mesh.vertices[static_cast<size_t>(ib)];
  const Vector3d ed = b - a;
  const double exy2 = ed.x() * ed.x() + ed.y() * ed.y();
  // Interior edge of an exactly horizontal flat region: a tie (see the header).
  // "Horizontal" within flatTol: a face placed by a translation carries z noise of a few ulps
  // (1e-17 mm on a gearwheel moved to the origin); the skipped tie then differs from exact by
  // at most that noise.
  const bool flatInterior = FlatInterior(mesh, halves, s, e, a, b, flatTol);
  edgeFlat[static_cast<size_t>(g)] = flatInterior;
  if (hidden.Edge(halves, s)) return;
  const double zmax = std::max(a.z(), b.z());
  // Vertical edges: their top end point (a vertex) dominates every interior contact.
  if (flatInterior || exy2 == 0 || !(zmax - tip > floorZ)) return;
  // Slope vectors m_xy with m = (u, v, 1) ⊥ the edge: the line m_xy·e_xy = −e_z,
  // m_xy = p0 + λ·d.
  const double exy = std::sqrt(exy2);
  const Vector2d d(-ed.y() / exy, ed.x() / exy);
  const Vector2d p0 = (-ed.z() / exy2) * Vector2d(ed.x(), ed.y());
  Arena& A = arenas.local();
  LocalRegions L(A);
  std::vector<Box2>& boxes = A.boxes;
  boxes.clear();
  if (ed.z() != 0) {
    double l0 = -kInf, l1 = kInf;
    for (size_t k = s; k < e; ++k) {
      const Vector3d w = mesh.vertices[static_cast<size_t>(halves[k].apex)] - a;
      const double al = d.x() * w.x() + d.y() * w.y();
      const double be = p0.x() * w.x() + p0.y() * w.y() + w.z();
      const double tol = kRelax * w.norm() * (1 + p0.norm());
      if (al > 0) l1 = std::min(l1, (tol - be) / al);
      else if (al < 0) l0 = std::max(l0, (tol - be) / al);
      else if (be > tol) l0 = kInf;
    }
    const double lim = 1e12 * (1 + p0.norm());
    l0 = std::max(l0 - kRelax * (1 + std::fabs(l0)), -lim);
    l1 = std::min(l1 + kRelax * (1 + std::fabs(l1)), lim);
    if (l0 <= l1) {
      const Vector2d m0 = p0 + l0 * d, m1 = p0 + l1 * d;
      if (axisArc) {
        std::vector<Vector2d>& q = A.q;
        q.clear();
        arcPoints(m0, m1, Vector2d(a.x(), a.y()), true, q);
        const double sag = arcPoints(m0, m1, Vector2d(b.x(), b.y()), true, q);
        L.AddHull(q, sag + pad);
      } else {
        DisplacementBoxes(prof, Poly::Segment(m0, m1, ed.x(), ed.y(), -ed.z()), h, boxes);
      }
    }
  } else {
    // A horizontal edge: the line passes through the origin; on each side σ the slope
    // g = |λ| may differ per triangle at a kink, so bound g from below by the largest lower
    // limit A and from above by the smallest upper limit B.
    for (int side : {1, -1}) {
      double A = 0, B = kInf;
      bool ok = true;
      for (size_t k = s; k < e && ok; ++k) {
        const Vector3d w = mesh.vertices[static_cast<size_t>(halves[k].apex)] - a;
        const double al = side * (d.x() * w.x() + d.y() * w.y());
        const double cc = -w.z() + kRelax * w.norm();
        if (al > 0) B = std::min(B, cc / al);
        else if (al < 0) A = std::max(A, cc / al);
        else if (cc < 0) ok = false;
      }
      if (!ok || B < 0) continue;
      A = std::max(0.0, A - kRelax * (1 + A));
      B = B + kRelax * (1 + B);
      const double rho0 = prof.RhoAtSlope(A);
      const double rho1 = std::min(R, prof.RhoAtSlopeMax(B));
      if (rho0 > rho1 + 1e-12 * (1 + R)) continue;
      Box2 bx;
      bx.Add(side * rho0 * d.x(), side * rho0 * d.y());
      bx.Add(side * rho1 * d.x(), side * rho1 * d.y());
      boxes.push_back(bx);
    }
  }
  for (const Box2& bx : boxes) SweptBox(L, a, b, bx, pad);
  if (L.empty()) return;
  Edge E;
  E.na = Vector3d(a.x(), a.y(), -a.z());
  E.nb = Vector3d(b.x(), b.y(), -b.z());
  E.ar = &A;
  E.reg0 = L.r0;
  E.reg1 = L.r1();
  E.zmax = zmax;
  E.y0 = L.ylo;
  E.y1 = L.yhi;
  A.edges.push_back(E);
}

void GeneralVertexRegion(const Context& ctx, bool axisArc, const std::vector<double>& kinks,
                         const ArcPoints& arcPoints, Arenas& arenas, const std::vector<char>& vertexNeeded, int v) {
  const gbuf::Mesh& mesh = ctx.mesh;
  const Profile& prof = ctx.prof;
  const Vec<int32_t>& nstart = ctx.nstart;
  const Vec<int32_t>& nlist = ctx.nlist;
  const Hidden& hidden = ctx.hidden;
  const double tip = ctx.tip, h = ctx.h, pad = ctx.pad, floorZ = ctx.floorZ;
  const double big = 1e12;
  const int32_t n0 = nstart[static_cast<size_t>(v)], n1 = nstart[static_cast<size_t>(v) + 1];
  if (!vertexNeeded[static_cast<size_t>(v)] || n0 == n1) return;
  if (hidden.cull && hidden.vertex[static_cast<size_t>(v)]) return;
  const Vector3d& p = mesh.vertices[static_cast<size_t>(v)];
  if (!(p.z() - tip > floorZ)) return;
  Poly P{{-big, -big}, {big, -big}, {big, big}, {-big, big}};
  for (int32_t k = n0; k < n1 && !P.empty(); ++k) {
    const Vector3d w = mesh.vertices[static_cast<size_t>(nlist[static_cast<size_t>(k)])] - p;
    P = Clip(P, w.x(), w.y(), -w.z());  // m·w ≤ 0 with m = (u, v, 1)
  }
  Arena& A = arenas.local();
  LocalRegions L(A);
  if (axisArc) {
    if (!P.empty()) {
      std::vector<Vector2d>& q = A.q;
      q.clear();
      double sag = 0;
      for (size_t k = 0; k < P.size(); ++k)
        sag = std::max(sag, arcPoints(P[k], P[(k + 1) % P.size()], Vector2d(p.x(), p.y()), P.size() == 1, q));
      L.AddHull(q, sag + pad);
    }
  } else {
    std::vector<Box2>& boxes = A.boxes;
    DisplacementBoxes(prof, P, h, boxes);
    for (const Box2& d : boxes) {
      A.q.assign({{p.x() + d.x0, p.y() + d.y0}, {p.x() + d.x1, p.y() + d.y0},
                  {p.x() + d.x1, p.y() + d.y1}, {p.x() + d.x0, p.y() + d.y1}});
      L.AddHull(A.q, pad);
    }
  }
  if (L.empty() && kinks.empty()) return;
  Vertex V;
  V.p = p;
  V.ar = &A;
  V.reg0 = L.r0;
  V.reg1 = L.r1();
  V.nbr0 = n0;
  V.nbr1 = n1;
  V.kinks = !kinks.empty();
  double ylo = L.ylo, yhi = L.yhi;
  if (V.kinks) {
    ylo = std::min(ylo, p.y() - kinks.back() - pad);
    yhi = std::max(yhi, p.y() + kinks.back() + pad);
  }
  V.y0 = ylo;
  V.y1 = yhi;
  A.verts.push_back(V);
}

}  // namespace cam::exact

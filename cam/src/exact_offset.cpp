#include "cam/exact_offset.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <vector>

#include "cam/drop_cutter.h"
#include "cam/envelope.h"
#include "gbuf/large_alloc.h"
#include "gbuf/predicates.h"

namespace cam {

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRelax = 1e-9;  // relative slack of every feasibility test
constexpr int kBandRows = 24;
constexpr int kTile = 8;  // columns per tile of the ball path's culling minima
// A facet box this many columns wide or more is scanned row by row over the triangle's span.
constexpr int kWideFacet = 16;
static_assert(kBandRows <= 32, "row masks of one band are 32 bits");
constexpr int32_t kDeferred = -2;  // a facet's triangle id: built later (the ball path's second pass)

// Scratch arrays of the set-up: big ones in huge-page mappings (large_alloc.h).
template <class T>
using Vec = gbuf::LargeVector<T>;

// A counting sort in parallel: item i (of n) files the values each(i, emit) emits, emit(key, value),
// under their keys (< nkeys); returns the start of every key's run in `out` (CSR). Items are cut
// into a fixed number of chunks, each counted and scattered by one task, so the order within a
// key is the items' order whatever the threads: the same result as the serial sort.
template <class T, class Each>
Vec<int32_t> ParallelBuckets(size_t n, size_t nkeys, Vec<T>& out, Each each) {
  const size_t nc = std::clamp<size_t>(n / 16384, 1, 8);
  Vec<int32_t> cnt(nc * nkeys), start(nkeys + 1);
  tbb::parallel_for(size_t{0}, nc, [&](size_t c) {
    int32_t* C = cnt.data() + c * nkeys;
    std::fill(C, C + nkeys, 0);
    for (size_t i = c * n / nc, e = (c + 1) * n / nc; i < e; ++i) each(i, [&](size_t key, const T&) { ++C[key]; });
  });
  // Totals per key, then each chunk's first slot per key.
  start[0] = 0;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nkeys, 8192), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t k = rg.begin(); k < rg.end(); ++k) {
      int32_t t = 0;
      for (size_t c = 0; c < nc; ++c) t += cnt[c * nkeys + k];
      start[k + 1] = t;
    }
  });
  for (size_t k = 1; k <= nkeys; ++k) start[k] += start[k - 1];
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nkeys, 8192), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t k = rg.begin(); k < rg.end(); ++k) {
      int32_t run = start[k];
      for (size_t c = 0; c < nc; ++c) {
        const int32_t t = cnt[c * nkeys + k];
        cnt[c * nkeys + k] = run;
        run += t;
      }
    }
  });
  out.resize(static_cast<size_t>(start[nkeys]));
  tbb::parallel_for(size_t{0}, nc, [&](size_t c) {
    int32_t* C = cnt.data() + c * nkeys;
    for (size_t i = c * n / nc, e = (c + 1) * n / nc; i < e; ++i)
      each(i, [&](size_t key, const T& v) { out[static_cast<size_t>(C[key]++)] = v; });
  });
  return start;
}

// Indices i < n in two lists, in index order: cls(i) = 1 files i in `a`, 2 in `b`, 0 in neither.
// Fixed chunks, each classified (once per item) and written by one task.
template <class Cls>
void ParallelSplit(size_t n, Cls cls, Vec<int32_t>& a, Vec<int32_t>& b) {
  const size_t nc = std::clamp<size_t>(n / 8192, 1, 16);
  Vec<char> c(n);
  std::vector<std::array<size_t, 2>> cnt(nc + 1, {0, 0});
  tbb::parallel_for(size_t{0}, nc, [&](size_t k) {
    size_t na = 0, nb = 0;
    for (size_t i = k * n / nc, e = (k + 1) * n / nc; i < e; ++i) {
      const char x = static_cast<char>(cls(i));
      c[i] = x;
      na += x == 1;
      nb += x == 2;
    }
    cnt[k + 1] = {na, nb};
  });
  for (size_t k = 1; k <= nc; ++k) cnt[k] = {cnt[k][0] + cnt[k - 1][0], cnt[k][1] + cnt[k - 1][1]};
  a.resize(cnt[nc][0]);
  b.resize(cnt[nc][1]);
  tbb::parallel_for(size_t{0}, nc, [&](size_t k) {
    size_t pa = cnt[k][0], pb = cnt[k][1];
    for (size_t i = k * n / nc, e = (k + 1) * n / nc; i < e; ++i) {
      if (c[i] == 1) a[pa++] = static_cast<int32_t>(i);
      else if (c[i] == 2) b[pb++] = static_cast<int32_t>(i);
    }
  });
}

// An axis-aligned box of displacements p − q (mm).
struct Box2 {
  double x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
  void Add(double x, double y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
  bool empty() const { return !(x0 <= x1 && y0 <= y1); }
};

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

// A half-plane a·u + b·v ≤ c of slope vectors.
struct HalfPlane {
  double a = 0, b = 0, c = 0;
};

// The half-plane left of the directed line P → Q (the interior of a counter-clockwise polygon).
HalfPlane LeftOf(const Vector2d& P, const Vector2d& Q) {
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
    if (fp <= 0) out.push_back(p[i], p.ln[i]);
    if ((fp <= 0) != (fq <= 0) && n > 1) {
      // Leaving (in → out): the new edge runs along k; entering: along the old edge's line.
      out.push_back(Crossing(p[i], p[j], fp, fq, p.ln[i], k), fp <= 0 ? k : p.ln[i]);
    }
  }
  return out;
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

// The triangle translated to where the tool touches its plane.
struct FacetContact {
  Vector3d n;
  double ox, oy, tr, zlo, zhi;
};
FacetContact ContactOf(const Profile& prof, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  Vector3d n = (b - a).cross(c - a);
  if (n.z() < 0) n = -n;
  double arcR, arcTc;
  if (prof.IsAxisArc(&arcR, &arcTc) && arcR <= prof.radius()) {
    // A full ball: ρ* = r·|n_xy|/|n| (RhoAtSlope), t(ρ*) = t_c − r·n_z/|n| (Height), in closed form.
    const double k = arcR / n.norm();
    return {n, k * n.x(), k * n.y(), arcTc - k * n.z(), std::min({a.z(), b.z(), c.z()}), std::max({a.z(), b.z(), c.z()})};
  }
  const double nxy = std::sqrt(n.x() * n.x() + n.y() * n.y());
  const double rho = prof.RhoAtSlope(nxy / n.z());
  return {n, nxy > 0 ? rho * n.x() / nxy : 0, nxy > 0 ? rho * n.y() / nxy : 0, prof.Height(rho),
          std::min({a.z(), b.z(), c.z()}), std::max({a.z(), b.z(), c.z()})};
}

// A facet: its triangle, its contact and its rows (samples whose contact can fall in the triangle).
struct Facet {
  int32_t t;
  double y0, y1;
  FacetContact f;
  Vector3d a, b, c;  // the triangle (a copy: the raster reads facets in band order, not mesh order)
  // For the ball path: the plane's slopes z = … + B·x + Ay·y; the edge functions of the contact
  // (x, y), E_k = ex_k·(y − y_k) − ey_k·(x − x_k) from corner k to corner k + 1 (a, b, c),
  // oriented so the inside is where all three are ≥ 0, with their margins (see FacetRows); the
  // columns' range in x (samples, not contacts).
  double B, Ay, ex[3], ey[3], dl[3], x0, x1;
};

// A region of samples: a convex polygon (absolute XY, points [p0, p1) of its arena) grown by e
// (mm).
struct Region {
  int32_t p0, p1;
  double e;
};

struct Arena;

struct Edge {
  Vector3d na, nb;  // end points with z negated (the envelope's convention)
  const Arena* ar = nullptr;   // where its regions are
  int32_t reg0 = 0, reg1 = 0;  // regions [reg0, reg1) of ar
  double zmax;
  double y0, y1;  // region rows
};

struct Vertex {
  Vector3d p;
  const Arena* ar = nullptr;
  int32_t reg0 = 0, reg1 = 0;  // regions of the smooth contacts (may be none), in ar
  int32_t nbr0 = 0, nbr1 = 0;  // neighbours in the CSR list
  bool kinks = false;          // also the kink circles
  double y0, y1;
};

// What one thread builds: region polygons (points [p0, p1) of pts), the primitives that own
// them, and its scratch buffers. Nothing is copied into a shared list: the primitives point at
// their arena (tbb::enumerable_thread_specific keeps the arenas in place).
struct Arena {
  std::vector<Vector2d> pts;
  std::vector<Region> regions;
  std::vector<Edge> edges;
  std::vector<Vertex> verts;
  std::vector<Vector2d> q;  // scratch: points of a region before its hull
  std::vector<Box2> boxes;  // scratch: displacement boxes
};

// The regions of one primitive while they are built, appended to its thread's arena.
struct LocalRegions {
  Arena& A;
  int32_t r0;
  double ylo = kInf, yhi = -kInf;
  explicit LocalRegions(Arena& a) : A(a), r0(static_cast<int32_t>(a.regions.size())) {}
  bool empty() const { return static_cast<int32_t>(A.regions.size()) == r0; }
  int32_t r1() const { return static_cast<int32_t>(A.regions.size()); }
  // Appends the convex hull of `in` (monotone chain; `in` is sorted in place) grown by e.
  void AddHull(std::vector<Vector2d>& in, double e) {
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
};

// The x-extent at height y of a convex polygon grown by e: the polygon's extent within the strip
// [y − e, y + e], widened by e (contains the grown polygon's row; exact for e = 0).
bool PolySpan(const Vector2d* p, int n, double e, double y, double& xlo, double& xhi) {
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

// ⌈t⌉ clamped to [lo, hi] and ⌊t⌋ clamped to [lo, hi] (NaN gives lo), clamped in double before
// the cast as gbuf::ClampIndex does, without a libm call.
inline int CeilClamped(double t, int lo, int hi) {
  if (!(t > lo - 1)) return lo;
  if (t > hi) return hi;
  const int i = static_cast<int>(t);  // truncation: t ∈ (lo − 1, hi]
  return i + (i < t);
}
inline int FloorClamped(double t, int lo, int hi) {
  if (!(t >= lo)) return lo;
  if (t >= hi + 1) return hi;
  const int i = static_cast<int>(t);
  return i - (i > t);
}

// The samples one call computes: columns [0, nx) and rows [0, ny) of its output are columns
// [di, di + nx) and rows [dj, dj + ny) of the whole grid (x0, y0, h) — a window, for tiles. Every
// coordinate is the whole grid's, x0 + (di + i + ½)·h (di + ½ is exact, so it equals Grid::cx of the
// whole grid to the last bit), and every index range is found in the whole grid's indices and then
// shifted, so a window's samples get the values the whole map gives them.
struct Lattice {
  double x0 = 0, y0 = 0, h = 1;  // the whole grid: corner of its pixel (0, 0), pitch
  int nx = 0, ny = 0;            // the window's size
  int di = 0, dj = 0;            // the window's first column and row in the whole grid
  double hx = 0.5, hy = 0.5;     // di + ½, dj + ½
  Lattice(const gbuf::Grid& g, int i0, int j0, int w, int hgt)
      : x0(g.x0), y0(g.y0), h(g.h), nx(w), ny(hgt), di(i0), dj(j0), hx(i0 + 0.5), hy(j0 + 0.5) {}
  bool empty() const { return nx <= 0 || ny <= 0; }
  double cx(int i) const { return x0 + (static_cast<double>(i) + hx) * h; }
  double cy(int j) const { return y0 + (static_cast<double>(j) + hy) * h; }
  // The whole grid's first sample (Grid::cx(0), Grid::cy(0)): where index ranges are measured from.
  double c0x() const { return x0 + (0 + 0.5) * h; }
  double c0y() const { return y0 + (0 + 0.5) * h; }
  // ⌈t⌉ / ⌊t⌋ of a whole-grid index t as a window column or row, clamped as for the whole grid.
  int CeilCol(double t) const { return CeilClamped(t, di, di + nx) - di; }
  int FloorCol(double t) const { return FloorClamped(t, di - 1, di + nx - 1) - di; }
  int CeilRow(double t) const { return CeilClamped(t, dj, dj + ny) - dj; }
  int FloorRow(double t) const { return FloorClamped(t, dj - 1, dj + ny - 1) - dj; }
};

// Pixel index range [i0, i1] of sample x-coordinates in [xlo, xhi].
inline void Cols(const Lattice& g, double xlo, double xhi, int& i0, int& i1) {
  const double c0 = g.c0x();
  i0 = g.CeilCol((xlo - c0) / g.h);
  i1 = g.FloorCol((xhi - c0) / g.h);
}
inline void Rows(const Lattice& g, double ylo, double yhi, int& j0, int& j1) {
  const double c0 = g.c0y();
  j0 = g.CeilRow((ylo - c0) / g.h);
  j1 = g.FloorRow((yhi - c0) / g.h);
}

// Lanes of doubles and their masks (GCC vector extensions): four for AVX2, two for SSE2. The
// kernels below are templates over these, compiled once for each and picked by the CPU.
struct Lanes4 {
  typedef double V __attribute__((vector_size(32)));
  typedef int64_t M __attribute__((vector_size(32)));
  static constexpr int N = 4;
};
struct Lanes2 {
  typedef double V __attribute__((vector_size(16)));
  typedef int64_t M __attribute__((vector_size(16)));
  static constexpr int N = 2;
};
#define GBCAM_SPLAT(x) (V{} + (x))  // x in every lane (a macro: a function returning V changes the ABI)
// p[k] = v[k] where take[k] and v[k] > p[k], for the lanes of V (the others written back as they are).
template <class V, class M>
inline __attribute__((always_inline)) void StoreMax(double* p, const M& take, const V& v) {
  V o;
  __builtin_memcpy(&o, p, sizeof o);
  const V nv = (take & (v > o)) ? v : o;
  __builtin_memcpy(p, &nv, sizeof nv);
}
// Whether any lane of a mask is set.
template <int N, class M>
inline __attribute__((always_inline)) bool AnyLane(const M& m) {
  bool any = false;
  for (int k = 0; k < N; ++k) any |= m[k] != 0;
  return any;
}
// GBCAM_NO_AVX2 set in the environment picks the two-lane kernels anyway (their tests run so).
bool UseAvx2() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && !std::getenv("GBCAM_NO_AVX2");
}
const bool kAvx2 = UseAvx2();

// Vertex spheres of a ball-like tool along one row: row[i] = max(row[i], base + √(r2 − d²)) where
// d² = (x0 + (i + ½)h − vx)² + dy2 < lim (inside the rim; the rim band is the caller's). Branch-free
// so it vectorizes; an AVX2 clone where the CPU has it.
inline __attribute__((always_inline)) void SphereRowBody(double* row, int lo, int hi, double x0, double h, double hx, double vx,
                                                                  double dy2, double base, double r2, double lim) {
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
__attribute__((target_clones("avx2", "default"))) void SphereRowWide(double* row, int lo, int hi, double x0, double h, double hx, double vx,
                                                                  double dy2, double base, double r2, double lim) {
  SphereRowBody(row, lo, hi, x0, h, hx, vx, dy2, base, r2, lim);
}
// Short spans inline (a call and the vector loop's set-up cost more than they save there).
inline void SphereRow(double* row, int lo, int hi, double x0, double h, double hx, double vx,
                                                                  double dy2, double base, double r2, double lim) {
  (hi - lo < 8) ? SphereRowBody(row, lo, hi, x0, h, hx, vx, dy2, base, r2, lim) : SphereRowWide(row, lo, hi, x0, h, hx, vx, dy2, base, r2, lim);
}


// ---- Ball fast path -------------------------------------------------------------------------
// For a full ball (one arc centred on the axis, no kink) every offset primitive has a closed
// form, and every region is cheap to bound without hulls or sampled arcs:
//   * facet: the plane translated by r·n̂ (as in the generic path);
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

struct Half {
  int32_t lo, hi, apex, tri;
  bool fwd;  // the triangle runs lo → hi
};

// The hidden side of a solid. Where the mesh is closed and consistently oriented (every edge has
// exactly two triangles running it in opposite directions) and each shell encloses a positive
// volume, a tool touching a downward-facing triangle (outward normal z < 0) has points of that
// shell's interior just above the contact inside it: raised, it leaves the shell through a
// contact that is no higher-facing triangle's interior, so the contact's value is below the
// CL there and some kept primitive reaches the CL. The same holds for an edge whose two
// triangles face down, and for a vertex whose star faces down and projects once around it (the
// shell's interior lies just above it). Those are skipped. Any tool of revolution qualifies (its
// body lies above its profile). Windows (triangles left out) and open or unoriented meshes keep
// everything.
struct Hidden {
  bool cull = false;
  std::vector<char> facet, vertex;  // per mesh triangle / vertex, when cull
  int64_t edges = 0, vertices = 0;   // how many of each are hidden
  // Whether edge group [s, s + 2) is hidden (both triangles face down).
  bool Edge(const Vec<Half>& halves, size_t s) const {
    return cull && facet[static_cast<size_t>(halves[s].tri)] && facet[static_cast<size_t>(halves[s + 1].tri)];
  }
};

Hidden FindHidden(const gbuf::Mesh& mesh, const Vec<int32_t>& tris, const Vec<Half>& halves,
                  const Vec<int32_t>& groups) {
  Hidden H;
  const size_t ntri = mesh.triangles.size();
  if (tris.size() != ntri || ntri == 0) return H;
  const int ne = static_cast<int>(groups.size()) - 1;
  const bool paired = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, ne, 8192), true,
      [&](const tbb::blocked_range<int>& rg, bool ok) {
        for (int g = rg.begin(); g < rg.end() && ok; ++g) {
          const size_t s = static_cast<size_t>(groups[g]);
          ok = groups[g + 1] - groups[g] == 2 && halves[s].fwd != halves[s + 1].fwd;
        }
        return ok;
      },
      [](bool x, bool y) { return x && y; });
  if (!paired) return H;
  // Which way each triangle faces, and its signed volume about the box centre (for rounding).
  const gbuf::Bbox3 bb = mesh.Bounds();
  const Vector3d o = 0.5 * (bb.min + bb.max);
  Vec<double> det(ntri);
  H.facet.assign(ntri, 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t t = rg.begin(); t < rg.end(); ++t) {
      const Vector3d a = mesh.v(static_cast<int32_t>(t), 0) - o, b = mesh.v(static_cast<int32_t>(t), 1) - o,
                     c = mesh.v(static_cast<int32_t>(t), 2) - o;
      det[t] = a.dot(b.cross(c));
      H.facet[t] = (b - a).cross(c - a).z() < 0;
    }
  });
  // Shells: triangles joined across their edges (union–find), each with its signed volume.
  Vec<int32_t> parent(ntri);
  for (size_t t = 0; t < ntri; ++t) parent[t] = static_cast<int32_t>(t);
  auto find = [&](int32_t x) {
    while (parent[static_cast<size_t>(x)] != x) {
      parent[static_cast<size_t>(x)] = parent[static_cast<size_t>(parent[static_cast<size_t>(x)])];
      x = parent[static_cast<size_t>(x)];
    }
    return x;
  };
  Vec<int32_t> size(ntri, 1);
  for (int g = 0; g < ne; ++g) {
    const size_t s = static_cast<size_t>(groups[g]);
    int32_t a = find(halves[s].tri), b = find(halves[s + 1].tri);
    if (a == b) continue;
    if (size[static_cast<size_t>(a)] < size[static_cast<size_t>(b)]) std::swap(a, b);  // by size
    parent[static_cast<size_t>(b)] = a;
    size[static_cast<size_t>(a)] += size[static_cast<size_t>(b)];
  }
  Vec<double> vol(ntri, 0);
  for (size_t t = 0; t < ntri; ++t) vol[static_cast<size_t>(find(static_cast<int32_t>(t)))] += det[t];
  for (size_t t = 0; t < ntri; ++t)
    if (parent[t] == static_cast<int32_t>(t) && !(vol[t] > 0)) return Hidden{};
  // Vertices: every star triangle faces down, and the star winds once around the vertex (counted
  // on the ray +x; a star edge on that ray leaves the vertex kept). Per thread, then merged.
  const size_t nv = mesh.vertices.size();
  struct Star {
    std::vector<int8_t> down, count;
  };
  tbb::enumerable_thread_specific<Star> stars([&] { return Star{std::vector<int8_t>(nv, 1), std::vector<int8_t>(nv, 0)}; });
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
    Star& S = stars.local();
    for (size_t t = rg.begin(); t < rg.end(); ++t) {
      const auto& T = mesh.triangles[t];
      for (int k = 0; k < 3; ++k) {
        const size_t v = static_cast<size_t>(T[k]);
        if (!H.facet[t]) {
          S.down[v] = 0;
          continue;
        }
        const Vector3d& pv = mesh.vertices[v];
        const Vector3d e1 = mesh.vertices[static_cast<size_t>(T[(k + 1) % 3])] - pv;
        const Vector3d e2 = mesh.vertices[static_cast<size_t>(T[(k + 2) % 3])] - pv;
        if ((e1.y() == 0 && e1.x() >= 0) || (e2.y() == 0 && e2.x() >= 0)) S.down[v] = 0;  // on the ray
        if (e1.y() > 0 && e2.y() < 0 && S.count[v] < 100) ++S.count[v];
      }
    }
  });
  H.vertex.assign(nv, 0);
  for (size_t v = 0; v < nv; ++v) {
    bool down = true;
    int count = 0;
    for (const Star& S : stars) {
      down = down && S.down[v];
      count += S.count[v];
    }
    H.vertex[v] = down && count == 1;
    H.vertices += H.vertex[v];
  }
  H.cull = true;
  H.edges = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, ne, 8192), int64_t{0},
      [&](const tbb::blocked_range<int>& rg, int64_t n) {
        for (int g = rg.begin(); g < rg.end(); ++g) n += H.Edge(halves, static_cast<size_t>(groups[g]));
        return n;
      },
      [](int64_t x, int64_t y) { return x + y; });
  return H;
}

struct BallEdge {
  double ax, ay, az;  // end a
  double ux, uy;      // unit horizontal direction a → b
  double lxy;         // horizontal length
  double m, mS, invS; // slope dz/dxy, m/S and 1/S with S = √(1 + m²)
  double w0, w1;      // across interval of the centres (mm, padded)
  double u0, u1;      // along interval of the centres (mm, padded)
  double y0, y1;      // region rows
  double iux, iuy;    // 1/ux, 1/uy (0 where those are 0)
  int32_t ia, ib;
};

struct BallVertex {
  double x, y, z;
  double x0, x1, y0, y1;  // region box (absolute XY, padded)
  int32_t nbr0, nbr1;
};

// row[i] = max(row[i], a.z + m·u_c + r'/S − t_c) over [lo, hi] where the edge is the contact
// strictly inside the rim (w² < lim); the rim band is the caller's. Branch-free.
inline __attribute__((always_inline)) bool BallEdgeRowBody(double* row, int lo, int hi, double x0, double h, double hx,
                                                                    double Y, const BallEdge& E, double r2, double tc,
                                                                    double lim, double limHi) {
  int rim = 0;
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  const double ux = E.ux, uy = E.uy, ax = E.ax, az = E.az, m = E.m, mS = E.mS, invS = E.invS, lxy = E.lxy;
  const double uY = Y * uy, wY = Y * ux;
  for (int i = lo; i <= hi; ++i) {
    const double X = (x0 + (static_cast<double>(i) + hx) * h) - ax;
    const double u = X * ux + uY, w = wY - X * uy;
    const double w2 = w * w;
    double q = r2 - w2;
    q = q > 0 ? q : 0;
    const double rp = std::sqrt(q);
    const double uc = u + mS * rp;
    double v = az + m * uc + rp * invS - tc;
    const bool ok = (w2 < lim) & (uc >= 0) & (uc <= lxy);
    v = ok ? v : kNegInf;
    rim |= (w2 >= lim) & (w2 <= limHi);
    const double o = row[i];
    row[i] = v > o ? v : o;
  }
  return rim != 0;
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
template <class L>
inline __attribute__((always_inline)) uint32_t BallEdgeRowsT(const EdgeGrid& G, const BallEdge& E, int j0, int j1,
                                                             int* lo, int* hi, int64_t* count) {
  using V = typename L::V;
  using M = typename L::M;
  constexpr int N = L::N;
  const double ux = E.ux, uy = E.uy, ax = E.ax, lxy = E.lxy;
  V lane;
  M step;
  for (int k = 0; k < N; ++k) lane[k] = k + G.lat->hx, step[k] = k;
  uint32_t rims = 0;
  int64_t n = 0;
  for (int j = j0; j <= j1; ++j) {
    const double Y = G.gy0 + (static_cast<double>(j) + G.lat->hy) * G.h - E.ay;  // as grid.cy(j) − ay
    double xlo = -kInf, xhi = kInf;
    if (ux != 0) {
      double a = (E.u0 - Y * uy) * E.iux, b = (E.u1 - Y * uy) * E.iux;
      if (a > b) std::swap(a, b);
      xlo = a;
      xhi = b;
    } else if (!(E.u0 <= Y * uy && Y * uy <= E.u1)) {
      continue;
    }
    if (uy != 0) {
      double a = (Y * ux - E.w1) * E.iuy, b = (Y * ux - E.w0) * E.iuy;
      if (a > b) std::swap(a, b);
      xlo = std::max(xlo, a);
      xhi = std::min(xhi, b);
    } else if (!(E.w0 <= Y * ux && Y * ux <= E.w1)) {
      continue;
    }
    if (!(xlo <= xhi)) continue;
    const int i0 = G.lat->CeilCol((ax + xlo - G.tiny - G.c0x) * G.invh);
    const int i1 = G.lat->FloorCol((ax + xhi + G.tiny - G.c0x) * G.invh);
    if (i0 > i1) continue;
    n += i1 - i0 + 1;
    double* row = G.rows + j * G.stride;
    const double uY = Y * uy, wY = Y * ux;
    M rim = {};
    int i = i0;
    for (; i <= i1 && i + N - 1 < G.nx; i += N) {
      const M valid = (step + static_cast<int64_t>(i)) <= static_cast<int64_t>(i1);
      const V X = (GBCAM_SPLAT(G.gx0) + (GBCAM_SPLAT(static_cast<double>(i)) + lane) * G.h) - ax;
      const V u = X * ux + uY, w = wY - X * uy;
      const V w2 = w * w;
      V q = G.r2 - w2;
      q = q > 0.0 ? q : GBCAM_SPLAT(0.0);
      V rp;
      for (int k = 0; k < N; ++k) rp[k] = std::sqrt(q[k]);
      const V uc = u + E.mS * rp;
      const V v = E.az + E.m * uc + rp * E.invS - G.tc;
      const M ok = (w2 < G.lim) & (uc >= 0.0) & (uc <= lxy) & valid;
      rim |= (w2 >= G.lim) & (w2 <= G.limHi) & valid;
      StoreMax(row + i, ok, v);
    }
    int rims1 = AnyLane<N>(rim);
    if (i <= i1) rims1 |= BallEdgeRowBody(row, i, i1, G.gx0, G.h, G.lat->hx, Y, E, G.r2, G.tc, G.lim, G.limHi);  // the row's end
    if (rims1) {
      rims |= 1u << (j - j0);
      lo[j - j0] = i0;
      hi[j - j0] = i1;
    }
  }
  *count += n;
  return rims;
}
__attribute__((target("avx2"))) uint32_t BallEdgeRowsAvx2(const EdgeGrid& G, const BallEdge& E, int j0, int j1,
                                                          int* lo, int* hi, int64_t* count) {
  return BallEdgeRowsT<Lanes4>(G, E, j0, j1, lo, hi, count);
}
uint32_t BallEdgeRowsSse2(const EdgeGrid& G, const BallEdge& E, int j0, int j1, int* lo, int* hi, int64_t* count) {
  return BallEdgeRowsT<Lanes2>(G, E, j0, j1, lo, hi, count);
}
inline uint32_t BallEdgeRows(const EdgeGrid& G, const BallEdge& E, int j0, int j1, int* lo, int* hi, int64_t* count) {
  return kAvx2 ? BallEdgeRowsAvx2(G, E, j0, j1, lo, hi, count) : BallEdgeRowsSse2(G, E, j0, j1, lo, hi, count);
}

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
template <class L>
inline __attribute__((always_inline)) uint32_t FacetRowsT(double* rows, ptrdiff_t stride, int nx, double gx0,
                                                          double gy0, double h, double hx, double hy, const Facet& F,
                                                          int j0, int j1, int i0, int i1) {
  using V = typename L::V;
  using M = typename L::M;
  constexpr int N = L::N;
  const double ox = F.f.ox, oy = F.f.oy, shift = ox + F.a.x(), B = F.B;
  const V zlo = GBCAM_SPLAT(F.f.zlo), zhi = GBCAM_SPLAT(F.f.zhi), tr = GBCAM_SPLAT(F.f.tr);
  const V ax = GBCAM_SPLAT(F.a.x()), bx = GBCAM_SPLAT(F.b.x()), cx = GBCAM_SPLAT(F.c.x());
  const V ey0 = GBCAM_SPLAT(F.ey[0]), ey1 = GBCAM_SPLAT(F.ey[1]), ey2 = GBCAM_SPLAT(F.ey[2]);
  const V d0 = GBCAM_SPLAT(F.dl[0]), d1 = GBCAM_SPLAT(F.dl[1]), d2 = GBCAM_SPLAT(F.dl[2]);
  V lane;
  M step;
  for (int k = 0; k < N; ++k) lane[k] = k + hx, step[k] = k;
  uint32_t near = 0;
  for (int j = j0; j <= j1; ++j) {
    const double y = gy0 + (static_cast<double>(j) + hy) * h - oy;  // the contact's y (as grid.cy(j) − oy)
    const V A = GBCAM_SPLAT(F.a.z() + F.Ay * (y - F.a.y()));
    const V r0 = GBCAM_SPLAT(F.ex[0] * (y - F.a.y())), r1 = GBCAM_SPLAT(F.ex[1] * (y - F.b.y())), r2 = GBCAM_SPLAT(F.ex[2] * (y - F.c.y()));
    double* row = rows + j * stride;
    M amb = {};
    int i = i0;
    for (; i <= i1 && i + N - 1 < nx; i += N) {
      const M valid = (step + static_cast<int64_t>(i)) <= static_cast<int64_t>(i1);
      const V x = GBCAM_SPLAT(gx0) + (GBCAM_SPLAT(static_cast<double>(i)) + lane) * GBCAM_SPLAT(h);  // as grid.cx
      const V c = x - GBCAM_SPLAT(ox);
      const V e0 = r0 - ey0 * (c - ax), e1 = r1 - ey1 * (c - bx), e2 = r2 - ey2 * (c - cx);
      const M in = (e0 > d0) & (e1 > d1) & (e2 > d2) & valid;
      const M out = (e0 < -d0) | (e1 < -d1) | (e2 < -d2);
      amb |= ~(in | out) & valid;
      V z = A + GBCAM_SPLAT(B) * (x - GBCAM_SPLAT(shift));
      z = z < zlo ? zlo : z;
      z = z > zhi ? zhi : z;
      z -= tr;
      StoreMax(row + i, in, z);
    }
    int ambs = AnyLane<N>(amb);
    for (; i <= i1; ++i) {  // the row's last columns
      const double x = gx0 + (static_cast<double>(i) + hx) * h;
      const int side = FacetSide(F, x - ox, y);
      ambs |= side == 0;
      if (side > 0) row[i] = std::max(row[i], FacetPlane(F, A[0], x));
    }
    near |= static_cast<uint32_t>(ambs) << (j - j0);
  }
  return near;
}
__attribute__((target("avx2"))) uint32_t FacetRowsAvx2(double* rows, ptrdiff_t stride, int nx, double gx0,
                                                       double gy0, double h, double hx, double hy, const Facet& F,
                                                       int j0, int j1, int i0, int i1) {
  return FacetRowsT<Lanes4>(rows, stride, nx, gx0, gy0, h, hx, hy, F, j0, j1, i0, i1);
}
uint32_t FacetRowsSse2(double* rows, ptrdiff_t stride, int nx, double gx0, double gy0, double h, double hx, double hy,
                       const Facet& F, int j0, int j1, int i0, int i1) {
  return FacetRowsT<Lanes2>(rows, stride, nx, gx0, gy0, h, hx, hy, F, j0, j1, i0, i1);
}
inline uint32_t FacetRows(double* rows, ptrdiff_t stride, int nx, double gx0, double gy0, double h, double hx, double hy,
                          const Facet& F, int j0, int j1, int i0, int i1) {
  return kAvx2 ? FacetRowsAvx2(rows, stride, nx, gx0, gy0, h, hx, hy, F, j0, j1, i0, i1)
               : FacetRowsSse2(rows, stride, nx, gx0, gy0, h, hx, hy, F, j0, j1, i0, i1);
}

// min(row[lo..hi]). Branch-free, in four independent minima (a single running minimum is one
// chain of dependent instructions the compiler may not reorder: it does not vectorize).
inline __attribute__((always_inline)) double RowMinBody(const double* row, int lo, int hi) {
  constexpr double kInfD = std::numeric_limits<double>::infinity();
  double m0 = kInfD, m1 = kInfD, m2 = kInfD, m3 = kInfD;
  int i = lo;
  for (; i + 3 <= hi; i += 4) {
    m0 = row[i] < m0 ? row[i] : m0;
    m1 = row[i + 1] < m1 ? row[i + 1] : m1;
    m2 = row[i + 2] < m2 ? row[i + 2] : m2;
    m3 = row[i + 3] < m3 ? row[i + 3] : m3;
  }
  for (; i <= hi; ++i) m0 = row[i] < m0 ? row[i] : m0;
  m0 = m1 < m0 ? m1 : m0;
  m2 = m3 < m2 ? m3 : m2;
  return m2 < m0 ? m2 : m0;
}

// tm[tx] = min(tm[tx], min of row over columns [tx·kTile, (tx + 1)·kTile)) for every tile of a row of
// nx samples.
__attribute__((target_clones("avx2", "default"))) void TileMinRow(const double* row, int nx, double* tm) {
  const int full = nx / kTile;
  for (int tx = 0; tx < full; ++tx) {
    const double* p = row + tx * kTile;
    double m = tm[tx];
    for (int k = 0; k < kTile; ++k) m = p[k] < m ? p[k] : m;
    tm[tx] = m;
  }
  if (full * kTile < nx) {
    double m = tm[full];
    for (int i = full * kTile; i < nx; ++i) m = row[i] < m ? row[i] : m;
    tm[full] = m;
  }
}

// The test before SphereRow, without its roots: bit 0 when some sample of the span inside the rim
// (d² < lim) could rise, base + √(r2 − d²) > row[i] − slack, by √(r2 − d²) > t ⟺ t < 0 or
// t² < r2 − d²; bit 1 when some sample lies in the rim band d² ∈ [lim, limHi]. The slack (far above
// the rounding of t and of the squares) makes a span without bit 0 one that SphereRow leaves as it is.
inline __attribute__((always_inline)) int SphereRowTestBody(const double* row, int lo, int hi, double x0, double h, double hx,
                                                            double vx, double dy2, double base, double r2, double lim,
                                                            double limHi, double slack) {
  int up = 0, rim = 0;
  const double b = base + slack;
  for (int i = lo; i <= hi; ++i) {
    const double dx = x0 + (static_cast<double>(i) + hx) * h - vx;
    const double d2 = dx * dx + dy2;
    const double t = row[i] - b;
    up |= (d2 < lim) & ((t < 0) | (t * t < r2 - d2));
    rim |= (d2 >= lim) & (d2 <= limHi);
  }
  return up | (rim << 1);
}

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
__attribute__((target_clones("avx2", "default"))) int64_t SphereRowsOf(const SphereRows& S, double vx, double vy,
                                                                        double vz, int j0, int j1, int blo, int bhi,
                                                                        double bdx, void (*rim)(void*, int),
                                                                        void* ctx) {
  int64_t cv = 0;
  const double base = vz - S.tc;
  for (int j = j0; j <= j1; ++j) {
    const double py = S.y0 + (static_cast<double>(j) + S.hy) * S.h;  // as grid.cy(j)
    const double dy = py - vy, dy2 = dy * dy;
    if (dy2 > S.limHi) continue;
    double* row = S.rows + j * S.stride;
    // A row where the sphere's highest value is no higher than every sample it covers.
    const double top = base + std::sqrt(std::max(0.0, S.r2 - dy2 - bdx * bdx)) + S.tiny;
    if (RowMinBody(row, blo, bhi) >= top) continue;
    cv += bhi - blo + 1;
    // Most rows that pass hold no sample the sphere raises: the root-free test first.
    const int test = SphereRowTestBody(row, blo, bhi, S.x0, S.h, S.hx, vx, dy2, base, S.r2, S.lim, S.limHi, S.tiny);
    if (test & 1) SphereRowBody(row, blo, bhi, S.x0, S.h, S.hx, vx, dy2, base, S.r2, S.lim);
    if (test & 2) rim(ctx, j);
  }
  return cv;
}

// flags[k] = v where several threads may set the same flag (a plain byte store on x86).
inline void SetFlag(Vec<char>& flags, size_t k, char v) {
  std::atomic_ref<char>(flags[k]).store(v, std::memory_order_relaxed);
}

// Whether an edge's triangles all lie in one exactly horizontal plane on both of its sides
// (an interior edge of a flat region: its contacts are ties the facets give).
bool FlatInterior(const gbuf::Mesh& mesh, const Vec<Half>& halves, size_t s, size_t e,
                  const Vector3d& a, const Vector3d& b, double flatTol) {
  const Vector3d ed = b - a;
  if (!(std::fabs(a.z() - b.z()) <= flatTol)) return false;
  bool left = false, right = false;
  for (size_t k = s; k < e; ++k) {
    const Vector3d& c = mesh.vertices[static_cast<size_t>(halves[k].apex)];
    if (std::fabs(c.z() - a.z()) > flatTol) return false;
    const double o = ed.x() * (c.y() - a.y()) - ed.y() * (c.x() - a.x());
    if (o > 0) left = true;
    if (o < 0) right = true;
  }
  return left && right;
}

// Items listed in the bands of rows their y-range meets (CSR).
template <class Items, class YRange>
std::pair<Vec<int32_t>, Vec<int32_t>> BinBands(const Lattice& grid, int nb, const Items& items,
                                                                YRange yrange, const Vec<int32_t>* only = nullptr) {
  // `only`: the items to list (by index), instead of all (or all kept).
  const double c0 = grid.c0y(), inv = 1 / grid.h;  // padded ranges: a rounded reciprocal is fine
  auto bandsOf = [&](double ylo, double yhi, int& b0, int& b1) {
    const int j0 = grid.CeilRow((ylo - c0) * inv), j1 = grid.FloorRow((yhi - c0) * inv);
    b0 = j0 / kBandRows;
    b1 = j1 < 0 ? -1 : j1 / kBandRows;
  };
  const size_t n = only ? only->size() : items.size();
  auto item = [&](size_t q) { return only ? static_cast<size_t>((*only)[q]) : q; };
  Vec<int32_t> list;
  Vec<int32_t> start = ParallelBuckets(n, static_cast<size_t>(nb), list, [&](size_t q, auto&& emit) {
    const size_t i = item(q);
    int b0, b1;
    double ylo, yhi;
    yrange(items[i], ylo, yhi);
    bandsOf(ylo, yhi, b0, b1);
    for (int b = b0; b <= b1; ++b) emit(static_cast<size_t>(b), static_cast<int32_t>(i));
  });
  return std::make_pair(std::move(start), std::move(list));
}

// The items of `srcs`, reordered by the first band of rows they meet (a counting sort), so the
// items a band visits lie together in memory.
template <class T, class YRange>
Vec<T> GatherByBand(const Lattice& grid, int nb, const std::vector<const Vec<T>*>& srcs, YRange yrange) {
  const double c0 = grid.c0y(), inv = 1 / grid.h;  // padded ranges: a rounded reciprocal is fine
  auto firstBand = [&](const T& it) {
    double ylo, yhi;
    yrange(it, ylo, yhi);
    const int j0 = grid.CeilRow((ylo - c0) * inv), j1 = grid.FloorRow((yhi - c0) * inv);
    return j0 > j1 ? nb : j0 / kBandRows;
  };
  // Item q of the sources taken as one list.
  std::vector<size_t> first(srcs.size() + 1, 0);
  for (size_t k = 0; k < srcs.size(); ++k) first[k + 1] = first[k] + srcs[k]->size();
  auto at = [&](size_t q) -> const T& {
    size_t k = 0;
    while (q >= first[k + 1]) ++k;
    return (*srcs[k])[q - first[k]];
  };
  Vec<T> out;
  ParallelBuckets(first.back(), static_cast<size_t>(nb) + 1, out, [&](size_t q, auto&& emit) {
    const T& it = at(q);
    emit(static_cast<size_t>(firstBand(it)), it);
  });
  return out;
}

// The ball path of InverseOffsetExact from the topology on: edges, vertices, bands, raster.
void BallOffset(const gbuf::Mesh& mesh, const Profile& prof, const Lattice& grid, double floorZ,
                // facetsIn/facetT hold kDeferred facets that buildFacet(k) fills in place (pass 2).
                const Vec<Facet>& facetsIn, const Vec<int32_t>& facetT, const Vec<std::array<double, 2>>& facetYR,
                const std::function<void(int)>& buildFacet,
                const Vec<int32_t>& tris, const Vec<Half>& halves, const Vec<int32_t>& groups,
                const Vec<int32_t>& nstart, const Vec<int32_t>& nlist, const Hidden& hidden, double scale, double pad,
                double flatTol, ExactOffsetStats& st, gbuf::Raster<double>& out) {
  auto Since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  double r = 0, tc = 0;
  prof.IsAxisArc(&r, &tc);
  const double R = prof.radius();
  const double r2 = r * r, R2 = R * R;
  const double tip = prof.TipHeight();
  const double h = grid.h;
  const int nv = static_cast<int>(mesh.vertices.size());
  const int ne = static_cast<int>(groups.size()) - 1;
  const size_t ntri = mesh.triangles.size();
  const double mu = pad + kRelax * r;  // padding of the edge regions (mm)
  const double lim = R2 * (1 - 1e-9), limHi = R2 * (1 + 1e-9);
  const double tiny = 1e-12 * scale;
  const int nb = (grid.ny + kBandRows - 1) / kBandRows;
  const int ntx = (grid.nx + kTile - 1) / kTile;
  // Columns of [xlo, xhi] by a multiplication (every caller's range carries a margin far above
  // its rounding).
  const double c0x = grid.c0x(), invh = 1 / h;
  auto ColsF = [&](double xlo, double xhi, int& i0, int& i1) {
    i0 = grid.CeilCol((xlo - c0x) * invh);
    i1 = grid.FloorCol((xhi - c0x) * invh);
  };
  const double c0y = grid.c0y();
  auto RowsF = [&](double ylo, double yhi, int& j0, int& j1) {
    j0 = grid.CeilRow((ylo - c0y) * invh);
    j1 = grid.FloorRow((yhi - c0y) * invh);
  };

  // ---- Which way each primitive faces, and the flat ties. ----
  // "Up": every triangle it belongs to runs counter-clockwise seen from above (the outward normal
  // points up on an outward-oriented mesh). The up side is rasterized first; the rest only where
  // it can still raise a sample (see Occluded). Only the amount of work depends on this split.
  Vec<char> triUp(ntri, 0);
  Vec<char> vertexNeeded(static_cast<size_t>(nv), 0), vertUp(static_cast<size_t>(nv), 1);
  Vec<char> edgeCls(static_cast<size_t>(ne));  // 0: no candidate, 1: first pass, 2: second
  // Edges that can be a contact at all (not flat ties, not vertical: there the top end dominates,
  // not hidden, not below the floor).
  auto EdgeCandidate = [&](int g, bool flat) {
    const size_t s = static_cast<size_t>(groups[g]);
    if (flat || hidden.Edge(halves, s)) return false;
    const Vector3d& a = mesh.vertices[static_cast<size_t>(halves[s].lo)];
    const Vector3d& b = mesh.vertices[static_cast<size_t>(halves[s].hi)];
    return !(a.x() == b.x() && a.y() == b.y()) && std::max(a.z(), b.z()) - tip > floorZ;
  };
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t t = rg.begin(); t < rg.end(); ++t) {
      const int32_t ti = static_cast<int32_t>(t);
      triUp[t] = (mesh.v(ti, 1) - mesh.v(ti, 0)).cross(mesh.v(ti, 2) - mesh.v(ti, 0)).z() > 0;
    }
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, ne, 4096), [&](const tbb::blocked_range<int>& rg) {
    for (int g = rg.begin(); g < rg.end(); ++g) {
      const size_t s = static_cast<size_t>(groups[g]), e = static_cast<size_t>(groups[g + 1]);
      const bool flat = FlatInterior(mesh, halves, s, e, mesh.vertices[static_cast<size_t>(halves[s].lo)],
                                     mesh.vertices[static_cast<size_t>(halves[s].hi)], flatTol);
      bool up = true;
      for (size_t k = s; k < e; ++k) up = up && triUp[static_cast<size_t>(halves[k].tri)];
      edgeCls[static_cast<size_t>(g)] = EdgeCandidate(g, flat) ? (up ? 1 : 2) : 0;
      // A vertex is needed by a non-flat edge and is up when all its edges are (edges of one
      // vertex run on several threads: each sets the same value, atomically).
      const size_t lo = static_cast<size_t>(halves[s].lo), hi = static_cast<size_t>(halves[s].hi);
      if (!flat) SetFlag(vertexNeeded, lo, 1), SetFlag(vertexNeeded, hi, 1);
      if (!up) SetFlag(vertUp, lo, 0), SetFlag(vertUp, hi, 0);
    }
  });

  // ---- Edge regions. ----
  // The edge's region box in x (its rows are E.y0..E.y1): corners of its oriented rectangle.
  auto EdgeXRange = [&](const BallEdge& E, double& xlo, double& xhi) {
    xlo = kInf;
    xhi = -kInf;
    for (double u : {E.u0, E.u1})
      for (double w : {E.w0, E.w1}) {
        const double x = E.ax + u * E.ux - w * E.uy;
        xlo = std::min(xlo, x);
        xhi = std::max(xhi, x);
      }
    xlo -= pad;
    xhi += pad;
  };
  auto MakeEdge = [&](int g, BallEdge& E) {
    const size_t s = static_cast<size_t>(groups[g]), e = static_cast<size_t>(groups[g + 1]);
    const int32_t ia = halves[s].lo, ib = halves[s].hi;
    const Vector3d& a = mesh.vertices[static_cast<size_t>(ia)];
    const Vector3d& b = mesh.vertices[static_cast<size_t>(ib)];
    const Vector3d ed = b - a;
    const double exy2 = ed.x() * ed.x() + ed.y() * ed.y();
    E.lxy = std::sqrt(exy2);
    E.ax = a.x();
    E.ay = a.y();
    E.az = a.z();
    E.ux = ed.x() / E.lxy;
    E.uy = ed.y() / E.lxy;
    E.m = ed.z() / E.lxy;
    const double S = std::sqrt(1 + E.m * E.m);
    E.mS = E.m / S;
    E.invS = 1 / S;
    E.ia = ia;
    E.ib = ib;
    // The wedge of contact normals n(θ) = cos θ·v + sin θ·h (v ⊥ edge, up; h horizontal, ⊥ edge)
    // with n·(apex − a) ≤ 0 for every adjacent triangle, as an interval of w = r·sin θ.
    const Vector3d vv(-E.mS * E.ux, -E.mS * E.uy, E.invS);
    double wlo = -r, whi = r;
    for (size_t k = s; k < e; ++k) {
      const Vector3d w = mesh.vertices[static_cast<size_t>(halves[k].apex)] - a;
      const double al = vv.dot(w), be = -E.uy * w.x() + E.ux * w.y();
      const double hyp = std::sqrt(al * al + be * be);
      if (!(hyp > 0)) continue;  // an apex on the edge's line: no constraint
      if (be > 0) whi = std::min(whi, -r * al / hyp);
      else if (be < 0) wlo = std::max(wlo, r * al / hyp);
      else if (al > kRelax * w.norm()) wlo = kInf;  // only θ = ±π/2 or nothing
    }
    if (!(wlo <= whi + 2 * mu)) return false;
    E.w0 = std::max(wlo, -r) - mu;
    E.w1 = std::min(whi, r) + mu;
    // Centres along the edge: u = u_c − (m/S)·r' with u_c ∈ [0, L_xy], r' = √(r² − w²).
    const double wa = std::min(std::fabs(E.w0), std::fabs(E.w1)), wb = std::max(std::fabs(E.w0), std::fabs(E.w1));
    const double rpMax = E.w0 <= 0 && E.w1 >= 0 ? r : std::sqrt(std::max(0.0, r2 - wa * wa));
    const double rpMin = std::sqrt(std::max(0.0, r2 - wb * wb));
    E.u0 = -std::max(E.mS * rpMin, E.mS * rpMax) - mu;
    E.u1 = E.lxy - std::min(E.mS * rpMin, E.mS * rpMax) + mu;
    double ylo = kInf, yhi = -kInf;
    for (double u : {E.u0, E.u1})
      for (double w : {E.w0, E.w1}) {
        const double y = E.ay + u * E.uy + w * E.ux;
        ylo = std::min(ylo, y);
        yhi = std::max(yhi, y);
      }
    E.y0 = ylo - pad;
    E.y1 = yhi + pad;
    E.iux = E.ux != 0 ? 1 / E.ux : 0;
    E.iuy = E.uy != 0 ? 1 / E.uy : 0;
    return true;
  };
  // ---- Vertex regions: the box of the centres' offsets r·m/√(1 + |m|²) over the slope polygon. ----
  const double big = 1e12;
  auto MakeVertex = [&](int v, BallVertex& V) {
    const int32_t n0 = nstart[static_cast<size_t>(v)], n1 = nstart[static_cast<size_t>(v) + 1];
    const Vector3d& p = mesh.vertices[static_cast<size_t>(v)];
    // The slope polygon {m : m·(w − p)_xy ≤ −(w − p)_z for every neighbour w}, clipped from a huge
    // box (Clip: corners as crossings of lines, one slack per line; past the capacity a
    // constraint is left out: a superset, conservative).
    constexpr int kMax = 32;
    Poly P{{-big, -big}, {big, -big}, {big, big}, {-big, big}};
    for (int32_t k = n0; k < n1 && !P.empty(); ++k) {
      if (P.size() + 2 > static_cast<size_t>(kMax)) break;
      const Vector3d w = mesh.vertices[static_cast<size_t>(nlist[static_cast<size_t>(k)])] - p;
      const double a = w.x(), b = w.y(), c = -w.z();
      const double cr = c + Slack(a, b, c);
      int inside = 0;
      for (size_t i = 0; i < P.size(); ++i) inside += a * P[i].x() + b * P[i].y() - cr <= 0;
      if (inside == static_cast<int>(P.size())) continue;  // the constraint does not cut
      if (inside == 0) return false;
      P = Clip(P, a, b, c);
    }
    const int n = static_cast<int>(P.size());
    if (n == 0) return false;
    const Poly& Q = P;
    // In unit normals n = (m, 1)/|(m, 1)| the offset is r·n_xy and each polygon edge is a minor
    // great-circle arc; an arc's extreme x (or y) is at a polygon vertex or at the circle's own
    // extreme ±ĉ, ĉ = e_x minus its component along the circle's axis k, where ±ĉ lies on the arc.
    // (Unit vectors stay well conditioned for the far vertices of unbounded polygons.)
    double bx0 = kInf, bx1 = -kInf, by0 = kInf, by1 = -kInf;
    auto add = [&](const Vector3d& u) {
      bx0 = std::min(bx0, r * u.x());
      bx1 = std::max(bx1, r * u.x());
      by0 = std::min(by0, r * u.y());
      by1 = std::max(by1, r * u.y());
    };
    std::array<Vector3d, 2 * kMax> un;
    for (int k = 0; k < n; ++k) {
      const double qx = Q[static_cast<size_t>(k)].x(), qy = Q[static_cast<size_t>(k)].y();
      const double s = 1 / std::sqrt(1 + qx * qx + qy * qy);
      un[static_cast<size_t>(k)] = Vector3d(s * qx, s * qy, s);
      add(un[static_cast<size_t>(k)]);
    }
    // A short arc stays within its sagitta r(1 − cos(φ/2)) of its chord, whose projection lies in
    // the box of its ends: such arcs only grow the box by that much (cheaper than the extremes).
    double sag = 0;
    for (int k = 0; k + (n == 2 ? 1 : 0) < n && n >= 2; ++k) {
      const Vector3d &u0 = un[static_cast<size_t>(k)], &u1 = un[static_cast<size_t>(k + 1 == n ? 0 : k + 1)];
      const double sk = r * (1 - std::sqrt(std::max(0.0, 0.5 * (1 + u0.dot(u1)))));
      if (sk <= 0.25 * h) {
        sag = std::max(sag, sk);
        continue;
      }
      const Vector3d kk = u0.cross(u1);
      const double k2 = kk.squaredNorm();
      if (!(k2 > 0)) continue;
      // ±ĉ lies on the arc when (u0 × ĉ)·k ≥ 0 and (ĉ × u1)·k ≥ 0, that is ĉ·t0 ≥ 0 and ĉ·t1 ≥ 0
      // with t0 = k × u0, t1 = u1 × k; as t0, t1 ⊥ k, ĉ·t0 has the sign of t0's own component on
      // the axis (ĉ ∝ e_ax − (k_ax/|k|²)·k), and so for t1.
      const Vector3d t0 = kk.cross(u0), t1 = u1.cross(kk);
      for (int ax = 0; ax < 2; ++ax) {
        const bool plus = t0[ax] >= 0 && t1[ax] >= 0, minus = t0[ax] <= 0 && t1[ax] <= 0;
        if (!plus && !minus) continue;
        Vector3d c = -(kk[ax] / k2) * kk;
        c[ax] += 1;
        const double cn = c.norm();
        if (!(cn > 0)) continue;
        if (plus) add(c / cn);
        if (minus) add(-c / cn);
      }
    }
    V.x = p.x();
    V.y = p.y();
    V.z = p.z();
    V.x0 = p.x() + bx0 - sag - pad;
    V.x1 = p.x() + bx1 + sag + pad;
    V.y0 = p.y() + by0 - sag - pad;
    V.y1 = p.y() + by1 + sag + pad;
    V.nbr0 = n0;
    V.nbr1 = n1;
    return true;
  };
  auto VertexCandidate = [&](int v) {
    return vertexNeeded[static_cast<size_t>(v)] && nstart[static_cast<size_t>(v)] != nstart[static_cast<size_t>(v) + 1] &&
           !(hidden.cull && hidden.vertex[static_cast<size_t>(v)]) &&
           mesh.vertices[static_cast<size_t>(v)].z() - tip > floorZ;
  };

  // ---- Tile minima of the samples: tiles of one band's rows by kTile columns. Samples only grow,
  // so a minimum taken earlier stays a lower bound: a primitive whose highest value over its box
  // is no higher than the minimum of every tile the box meets cannot raise a sample there. ----
  Vec<double> tileMin(static_cast<size_t>(nb) * static_cast<size_t>(ntx), -kInf);
  auto RefreshTiles = [&](int band) {
    const int jb0 = band * kBandRows, jb1 = std::min(grid.ny, jb0 + kBandRows) - 1;
    double* tm = &tileMin[static_cast<size_t>(band) * static_cast<size_t>(ntx)];
    for (int tx = 0; tx < ntx; ++tx) tm[tx] = kInf;
    for (int j = jb0; j <= jb1; ++j) TileMinRow(out.row(j), grid.nx, tm);
  };
  // A coarse level (kCoarse × kCoarse tiles) answers most tests of the second pass in a few reads.
  constexpr int kCoarse = 4;
  const int ncx = (ntx + kCoarse - 1) / kCoarse, ncy = (nb + kCoarse - 1) / kCoarse;
  Vec<double> coarseMin(static_cast<size_t>(ncx) * static_cast<size_t>(ncy), -kInf);
  auto BuildCoarse = [&] {
    for (double& v : coarseMin) v = kInf;
    for (int b = 0; b < nb; ++b)
      for (int tx = 0; tx < ntx; ++tx) {
        double& c = coarseMin[static_cast<size_t>(b / kCoarse) * static_cast<size_t>(ncx) + static_cast<size_t>(tx / kCoarse)];
        c = std::min(c, tileMin[static_cast<size_t>(b) * static_cast<size_t>(ntx) + static_cast<size_t>(tx)]);
      }
  };
  auto Occluded = [&](double x0, double x1, double y0, double y1, double top) {
    int j0, j1, i0, i1;
    RowsF(y0, y1, j0, j1);
    ColsF(x0, x1, i0, i1);
    if (j0 > j1 || i0 > i1) return true;  // no sample in reach
    bool coarse = true;
    for (int cb = j0 / kBandRows / kCoarse; cb <= j1 / kBandRows / kCoarse && coarse; ++cb)
      for (int cx = i0 / kTile / kCoarse; cx <= i1 / kTile / kCoarse && coarse; ++cx)
        coarse = coarseMin[static_cast<size_t>(cb) * static_cast<size_t>(ncx) + static_cast<size_t>(cx)] >= top;
    if (coarse) return true;
    for (int b = j0 / kBandRows; b <= j1 / kBandRows; ++b) {
      const double* tm = &tileMin[static_cast<size_t>(b) * static_cast<size_t>(ntx)];
      for (int tx = i0 / kTile; tx <= i1 / kTile; ++tx)
        if (tm[tx] < top) return false;
    }
    return true;
  };

  // ---- Rasterization of one band. ----
  std::atomic<int64_t> nFacet{0}, nEdge{0}, nVertex{0};
  auto RasterBand = [&](int band, bool occlusion, const Vec<Facet>& facets, const std::pair<Vec<int32_t>, Vec<int32_t>>& fb,
                        const Vec<BallEdge>& edges, const std::pair<Vec<int32_t>, Vec<int32_t>>& eb,
                        const Vec<BallVertex>& verts, const std::pair<Vec<int32_t>, Vec<int32_t>>& vb) {
    const int jb0 = band * kBandRows, jb1 = std::min(grid.ny, jb0 + kBandRows) - 1;
    if (!occlusion)  // the first pass: the band's rows start at the floor
      for (int j = jb0; j <= jb1; ++j) std::fill(out.row(j), out.row(j) + grid.nx, floorZ);
    auto BandRows = [&](double ylo, double yhi, int& j0, int& j1) {
      RowsF(ylo, yhi, j0, j1);
      j0 = std::max(j0, jb0);
      j1 = std::min(j1, jb1);
    };
    int64_t cf = 0, ce = 0, cv = 0;
    // Facets: the samples clearly inside in one branch-free pass (FacetRows), those near an edge
    // (the rows it flags) through the watertight inside test. A narrow box in one call; a wide one
    // (a long slanted sliver: the box far exceeds the triangle) row by row over the span of the
    // triangle grown by eps (PolySpan: every sample the inside test admits lies within it).
    for (int32_t k = fb.first[static_cast<size_t>(band)]; k < fb.first[static_cast<size_t>(band) + 1]; ++k) {
      const Facet& F = facets[static_cast<size_t>(fb.second[static_cast<size_t>(k)])];
      int j0, j1, i0, i1;
      BandRows(F.y0, F.y1, j0, j1);
      ColsF(F.x0, F.x1, i0, i1);
      if (j0 > j1 || i0 > i1) continue;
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
        continue;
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
    const EdgeGrid edgeGrid{out.row(0), grid.nx, grid.nx, grid.x0, grid.y0, h, c0x, invh, r2, tc, lim, limHi, tiny, &grid};
    for (int32_t k = eb.first[static_cast<size_t>(band)]; k < eb.first[static_cast<size_t>(band) + 1]; ++k) {
      const BallEdge& E = edges[static_cast<size_t>(eb.second[static_cast<size_t>(k)])];
      int j0, j1;
      BandRows(E.y0, E.y1, j0, j1);
      if (j0 > j1) continue;
      int lo[32], hi[32];
      uint32_t rims = BallEdgeRows(edgeGrid, E, j0, j1, lo, hi, &ce);
      if (!rims) continue;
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
    // Vertices last, when most samples hold their final value: culled by the tiles, then by rows.
    RefreshTiles(band);
    const double* tm = &tileMin[static_cast<size_t>(band) * static_cast<size_t>(ntx)];
    const SphereRows sphereRows{out.row(0), grid.nx, grid.x0, grid.y0, h, tc, r2, lim, limHi, tiny, grid.hx, grid.hy};
    for (int32_t k = vb.first[static_cast<size_t>(band)]; k < vb.first[static_cast<size_t>(band) + 1]; ++k) {
      const BallVertex& V = verts[static_cast<size_t>(vb.second[static_cast<size_t>(k)])];
      int j0, j1;
      BandRows(V.y0, V.y1, j0, j1);
      int blo, bhi;
      ColsF(V.x0, V.x1, blo, bhi);
      if (j0 > j1 || blo > bhi) continue;
      {
        // The sphere's highest value over its box in this band against the band's tile minima.
        const double yl = grid.cy(j0), yr = grid.cy(j1), xl = grid.cx(blo), xr = grid.cx(bhi);
        const double dy = V.y < yl ? yl - V.y : (V.y > yr ? V.y - yr : 0.0);
        const double dx = V.x < xl ? xl - V.x : (V.x > xr ? V.x - xr : 0.0);
        const double top = V.z - tc + std::sqrt(std::max(0.0, r2 - dy * dy - dx * dx)) + tiny;
        bool low = true;
        for (int tx = blo / kTile; tx <= bhi / kTile && low; ++tx) low = tm[tx] >= top;
        if (low) continue;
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
    if (!occlusion) RefreshTiles(band);  // for the second pass
    nFacet += cf;
    nEdge += ce;
    nVertex += cv;
  };

  auto facetY = [](const std::array<double, 2>& f, double& a, double& b) {  // facetYR: F.y0, F.y1
    a = f[0];
    b = f[1];
  };
  auto edgeY = [](const BallEdge& e, double& a, double& b) {
    a = e.y0;
    b = e.y1;
  };
  auto vertY = [](const BallVertex& v, double& a, double& b) {
    a = v.y0;
    b = v.y1;
  };
  // One pass over the given candidates: the given facets (already set up and picked), the set-up
  // of every edge and vertex whose region is not empty (with `occlusion`, only where that region
  // can still raise a sample), each kind reordered by band and listed per band, and the raster of
  // every band.
  int64_t nEdges = 0, nVerts = 0, occluded = 0;
  double setupE = 0, setupV = 0, bins = 0, raster = 0;
  auto Pass = [&](bool occlusion, const Vec<int32_t>& facetIdx, const Vec<int32_t>& edgeIdx,
                  const Vec<int32_t>& vertIdx) {
    auto t = std::chrono::steady_clock::now();
    // Reserved address space (pages are touched as the lists fill): no regrowth copies.
    tbb::enumerable_thread_specific<Vec<BallEdge>> edgeLists([&] {
      Vec<BallEdge> v;
      v.reserve(static_cast<size_t>(ne));
      return v;
    });
    tbb::enumerable_thread_specific<int64_t> culled(0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, edgeIdx.size(), 512), [&](const tbb::blocked_range<size_t>& rg) {
      Vec<BallEdge>& L = edgeLists.local();
      int64_t& c = culled.local();
      for (size_t q = rg.begin(); q < rg.end(); ++q) {
        const int g = edgeIdx[q];
        BallEdge E;
        if (!MakeEdge(g, E)) continue;
        double ex0, ex1;
        if (occlusion) EdgeXRange(E, ex0, ex1);
        if (occlusion && Occluded(ex0, ex1, E.y0, E.y1, std::max(E.az, E.az + E.m * E.lxy) - tc + r + tiny)) {
          ++c;
          continue;
        }
        L.push_back(E);
      }
    });
    setupE += Since(t);
    t = std::chrono::steady_clock::now();
    tbb::enumerable_thread_specific<Vec<BallVertex>> vertLists([&] {
      Vec<BallVertex> v;
      v.reserve(static_cast<size_t>(nv));
      return v;
    });
    tbb::parallel_for(tbb::blocked_range<size_t>(0, vertIdx.size(), 512), [&](const tbb::blocked_range<size_t>& rg) {
      Vec<BallVertex>& L = vertLists.local();
      int64_t& c = culled.local();
      for (size_t q = rg.begin(); q < rg.end(); ++q) {
        const int v = vertIdx[q];
        BallVertex V;
        if (!MakeVertex(v, V)) continue;
        if (occlusion && Occluded(V.x0, V.x1, V.y0, V.y1, V.z - tc + r + tiny)) {
          ++c;
          continue;
        }
        L.push_back(V);
      }
    });
    setupV += Since(t);
    t = std::chrono::steady_clock::now();
    Vec<BallEdge> edges;
    Vec<BallVertex> verts;
    std::pair<Vec<int32_t>, Vec<int32_t>> fb, eb, vb;
    tbb::parallel_invoke(
        [&] { fb = BinBands(grid, nb, facetYR, facetY, &facetIdx); },  // facetsIn is in band order (see tris)
        [&] {
          std::vector<const Vec<BallEdge>*> src;
          for (const auto& L : edgeLists) src.push_back(&L);
          edges = GatherByBand(grid, nb, src, edgeY);
          eb = BinBands(grid, nb, edges, edgeY);
        },
        [&] {
          std::vector<const Vec<BallVertex>*> src;
          for (const auto& L : vertLists) src.push_back(&L);
          verts = GatherByBand(grid, nb, src, vertY);
          vb = BinBands(grid, nb, verts, vertY);
        });
    nEdges += static_cast<int64_t>(edges.size());
    nVerts += static_cast<int64_t>(verts.size());
    for (int64_t c : culled) occluded += c;
    bins += Since(t);
    t = std::chrono::steady_clock::now();
    tbb::parallel_for(0, nb, [&](int band) { RasterBand(band, occlusion, facetsIn, fb, edges, eb, verts, vb); });
    if (!occlusion) BuildCoarse();
    raster += Since(t);
  };
  // Pass 1: the up side, everything it holds.
  // The candidates of each pass.
  Vec<int32_t> facets1, facets2, edges1, edges2, verts1, verts2;
  ParallelSplit(
      facetsIn.size(),
      [&](size_t k) {
        const int32_t t = facetT[k];  // −1: dropped (cannot touch); kDeferred: downward, built in pass 2
        return t == kDeferred ? 2 : (t < 0 ? 0 : (triUp[static_cast<size_t>(t)] ? 1 : 2));
      },
      facets1, facets2);
  const int64_t nFacets = static_cast<int64_t>(facets1.size() + facets2.size());
  ParallelSplit(
      static_cast<size_t>(ne),
      [&](size_t g) { return edgeCls[g]; }, edges1, edges2);
  ParallelSplit(
      static_cast<size_t>(nv),
      [&](size_t v) { return VertexCandidate(static_cast<int>(v)) ? (vertUp[v] ? 1 : 2) : 0; }, verts1, verts2);
  Pass(false, facets1, edges1, verts1);
  // Pass 2: the rest, each only where its highest value can still raise a sample. First per
  // triangle: no facet, edge or vertex of a triangle rises above the triangle's top or reaches
  // beyond its box grown by R, so where that box's tiles all stand higher the triangle's facet, its
  // edges and its vertices are all out (an edge or vertex is out as soon as one of its triangles
  // is). Then each survivor by its own region. (A test of an edge's or a vertex's own reach, the
  // box of its ends grown by R, before its region is made, dropped 0.3% of the survivors on the
  // bunny: not worth its cost.)
  {
    Vec<char> triOcc(ntri, 0), vertOcc(static_cast<size_t>(nv), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 2048), [&](const tbb::blocked_range<size_t>& rg) {
      for (size_t t = rg.begin(); t < rg.end(); ++t) {
        // Up triangles were drawn; hidden ones (closed shells) are no one's contact: left 0 (an
        // edge or vertex they share with the up side is tested on its own below).
        if (triUp[t] || (hidden.cull && hidden.facet[t])) continue;
        const int32_t ti = static_cast<int32_t>(t);
        const Vector3d &a = mesh.v(ti, 0), &b = mesh.v(ti, 1), &c = mesh.v(ti, 2);
        triOcc[t] = Occluded(std::min({a.x(), b.x(), c.x()}) - R - pad, std::max({a.x(), b.x(), c.x()}) + R + pad,
                             std::min({a.y(), b.y(), c.y()}) - R - pad, std::max({a.y(), b.y(), c.y()}) + R + pad,
                             std::max({a.z(), b.z(), c.z()}) - tc + r + tiny);
        if (triOcc[t])
          for (int k = 0; k < 3; ++k) SetFlag(vertOcc, static_cast<size_t>(mesh.triangles[t][k]), 1);
      }
    });
    auto keepIf = [](Vec<int32_t>& v, auto out) {  // drops the items `out` names; returns how many
      Vec<int32_t> kept, none;
      ParallelSplit(v.size(), [&](size_t q) { return out(v[q]) ? 0 : 1; }, kept, none);
      for (int32_t& q : kept) q = v[static_cast<size_t>(q)];
      const int64_t dropped = static_cast<int64_t>(v.size() - kept.size());
      v.swap(kept);
      return dropped;
    };
    occluded += keepIf(facets2, [&](int32_t k) { return static_cast<bool>(triOcc[static_cast<size_t>(tris[static_cast<size_t>(k)])]); });
    occluded += keepIf(edges2, [&](int32_t g) {
      for (int32_t s = groups[g]; s < groups[g + 1]; ++s)
        if (triOcc[static_cast<size_t>(halves[static_cast<size_t>(s)].tri)]) return true;
      return false;
    });
    occluded += keepIf(verts2, [&](int32_t v) { return static_cast<bool>(vertOcc[static_cast<size_t>(v)]); });
    // The downward facets left, built now; those that cannot touch drop out, and so do those
    // whose region cannot raise a sample (tested here, in parallel: the pass picks every facet).
    Vec<char> facetOut(facetsIn.size());  // per facet of facets2: it drops out
    tbb::enumerable_thread_specific<int64_t> facetsOccluded(0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, facets2.size(), 512), [&](const tbb::blocked_range<size_t>& rg) {
      int64_t& c = facetsOccluded.local();
      for (size_t q = rg.begin(); q < rg.end(); ++q) {
        const size_t k = static_cast<size_t>(facets2[q]);
        if (facetT[k] == kDeferred) buildFacet(facets2[q]);
        facetOut[k] = facetT[k] < 0;
        if (facetOut[k]) continue;
        const Facet& F = facetsIn[k];
        facetOut[k] = Occluded(F.x0, F.x1, F.y0, F.y1, F.f.zhi - F.f.tr + tiny);
        c += facetOut[k];
      }
    });
    for (int64_t c : facetsOccluded) occluded += c;
    keepIf(facets2, [&](int32_t k) { return static_cast<bool>(facetOut[static_cast<size_t>(k)]); });
  }
  if (!facets2.empty() || !edges2.empty() || !verts2.empty()) Pass(true, facets2, edges2, verts2);

  int64_t withNeighbours = 0;
  for (int v = 0; v < nv; ++v) withNeighbours += nstart[static_cast<size_t>(v)] != nstart[static_cast<size_t>(v) + 1];
  st.edgesSkipped = ne - nEdges;
  st.verticesSkipped = withNeighbours - nVerts;
  st.facets = nFacets;
  st.edges = nEdges;
  st.vertices = nVerts;
  st.occluded = occluded;
  st.edgeSetupS = setupE;
  st.vertexSetupS = setupV;
  st.binSetupS = bins;
  st.rasterS = raster;
  st.facetEvals = nFacet;
  st.lanes = kAvx2 ? Lanes4::N : Lanes2::N;
  st.edgeEvals = nEdge;
  st.vertexEvals = nVertex;
}

}  // namespace

double ExactOffsetRoundingBound(const gbuf::Mesh& mesh, const Profile& prof) {
  const gbuf::Bbox3 bb = mesh.Bounds();
  double scale = prof.radius();
  if (!bb.empty)
    scale += std::max({bb.min.cwiseAbs().maxCoeff(), bb.max.cwiseAbs().maxCoeff()});
  const bool closed = prof.IsFlat() || prof.IsAxisArc();
  return (closed ? 1e-10 : 1e-8) * (1 + scale);
}

gbuf::Raster<double> InverseOffsetExact(const gbuf::Mesh& mesh, const Profile& prof,
                                        const gbuf::Grid& grid, double floorZ,
                                        ExactOffsetStats* stats) {
  return InverseOffsetExactWindow(mesh, prof, grid, GridWindow{0, 0, grid.nx, grid.ny}, floorZ, stats);
}

gbuf::Raster<double> InverseOffsetExactWindow(const gbuf::Mesh& mesh, const Profile& prof, const gbuf::Grid& whole,
                                              const GridWindow& win, double floorZ, ExactOffsetStats* stats) {
  const Lattice grid(whole, win.i0, win.j0, win.nx, win.ny);
  // Filled with floorZ where first touched: by the ball path's bands, else here.
  gbuf::Raster<double> out(whole.Sub(win.i0, win.j0, win.nx, win.ny), gbuf::Raster<double>::NoFill{});
  const bool ballPath = prof.IsAxisArc() && prof.Kinks().empty();  // a full ball: BallOffset
  if (!ballPath || grid.empty() || mesh.triangles.empty())
    tbb::parallel_for(0, grid.ny, [&](int j) { std::fill(out.row(j), out.row(j) + grid.nx, floorZ); });
  if (grid.empty() || mesh.triangles.empty()) return out;
  const double R = prof.radius();
  const double tip = prof.TipHeight();
  const double h = grid.h;
  // The largest coordinate of a used vertex (as of mesh.Bounds(), in parallel).
  const double maxAbs = tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, mesh.triangles.size(), 8192), 0.0,
      [&](const tbb::blocked_range<size_t>& rg, double m) {
        for (size_t t = rg.begin(); t < rg.end(); ++t)
          for (int k = 0; k < 3; ++k) m = std::max(m, mesh.v(static_cast<int32_t>(t), k).cwiseAbs().maxCoeff());
        return m;
      },
      [](double a, double b) { return std::max(a, b); });
  const double scale = 1 + R + maxAbs;
  const double pad = 1e-9 * scale;  // region padding against rounding of spans
  const double flatTol = 1e-13 * scale;
  const std::vector<double> kinks = prof.Kinks();
  const int nv = static_cast<int>(mesh.vertices.size());
  // Only triangles within the tool's reach of the grid can touch a sample. (A star or an edge
  // left with fewer triangles has fewer constraints: its region only grows, still exact.)
  // In bands of grid rows by their lowest y (a counting sort): the facets, made in this order, are
  // read band by band from one stretch of memory. Each triangle's band is found once, in
  // parallel; −1 marks a triangle out of the tool's reach of the grid.
  Vec<int32_t> tris;
  {
    const size_t ntri = mesh.triangles.size();
    const int nbt = (grid.ny + kBandRows - 1) / kBandRows;
    const double gx0 = grid.cx(0) - R - pad, gx1 = grid.cx(grid.nx - 1) + R + pad;
    const double gy0 = grid.cy(0) - R - pad, gy1 = grid.cy(grid.ny - 1) + R + pad;
    const double c0 = grid.c0y(), inv = 1 / grid.h;
    Vec<int32_t> band(ntri);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
      for (size_t k = rg.begin(); k < rg.end(); ++k) {
        const int32_t t = static_cast<int32_t>(k);
        const Vector3d &a = mesh.v(t, 0), &b = mesh.v(t, 1), &c = mesh.v(t, 2);
        const double ylo = std::min({a.y(), b.y(), c.y()});
        if (std::max({a.x(), b.x(), c.x()}) < gx0 || std::min({a.x(), b.x(), c.x()}) > gx1 ||
            std::max({a.y(), b.y(), c.y()}) < gy0 || ylo > gy1) {
          band[k] = -1;
          continue;
        }
        band[k] = std::clamp(grid.CeilRow((ylo - c0) * inv) / kBandRows, 0, nbt - 1);
      }
    });
    ParallelBuckets(ntri, static_cast<size_t>(nbt), tris, [&](size_t k, auto&& emit) {
      if (band[k] >= 0) emit(static_cast<size_t>(band[k]), static_cast<int32_t>(k));
    });
  }
  const int nt = static_cast<int>(tris.size());
  ExactOffsetStats st;
  const auto t0 = std::chrono::steady_clock::now();
  auto Since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };

  // ---- Edges: unique vertex pairs with their apexes. ----
  // Half-edges grouped by their lower vertex (a counting sort), then sorted within each vertex's
  // few: the same order as a full sort by (lo, hi, apex), in linear time.
  Vec<Half> halves;
  const Vec<int32_t> hstart = ParallelBuckets(tris.size(), static_cast<size_t>(nv), halves, [&](size_t q, auto&& emit) {
    const int32_t t = tris[q];
    const auto& T = mesh.triangles[static_cast<size_t>(t)];
    for (int k = 0; k < 3; ++k) {
      const int32_t i = T[k], j = T[(k + 1) % 3], ap = T[(k + 2) % 3];
      if (i != j) emit(static_cast<size_t>(std::min(i, j)), Half{std::min(i, j), std::max(i, j), ap, t, i < j});
    }
  });
  // Unique edges: counted per vertex, then listed (start of each in `halves`).
  // Half-edge s of vertex v starts an edge: v's first, or a new upper vertex.
  auto startsEdge = [&](int v, int32_t s) {
    return s == hstart[static_cast<size_t>(v)] || halves[static_cast<size_t>(s)].hi != halves[static_cast<size_t>(s) - 1].hi;
  };
  Vec<int32_t> gstart(static_cast<size_t>(nv) + 1);
  gstart[0] = 0;
  tbb::parallel_for(tbb::blocked_range<int>(0, nv, 4096), [&](const tbb::blocked_range<int>& rg) {
    for (int v = rg.begin(); v < rg.end(); ++v) {
      // A vertex has a handful of half-edges: insertion sort, then its edges counted.
      Half* b = halves.data() + hstart[static_cast<size_t>(v)];
      Half* e = halves.data() + hstart[static_cast<size_t>(v) + 1];
      for (Half* i = b + 1; i < e; ++i) {
        const Half x = *i;
        Half* j = i;
        for (; j > b && (j[-1].hi > x.hi || (j[-1].hi == x.hi && j[-1].apex > x.apex)); --j) *j = j[-1];
        *j = x;
      }
      int32_t c = 0;
      for (int32_t s = hstart[static_cast<size_t>(v)]; s < hstart[static_cast<size_t>(v) + 1]; ++s) c += startsEdge(v, s);
      gstart[static_cast<size_t>(v) + 1] = c;
    }
  });
  for (size_t k = 1; k < gstart.size(); ++k) gstart[k] += gstart[k - 1];
  const int ne = gstart.back();
  Vec<int32_t> groups(static_cast<size_t>(ne) + 1);
  tbb::parallel_for(tbb::blocked_range<int>(0, nv, 4096), [&](const tbb::blocked_range<int>& rg) {
    for (int v = rg.begin(); v < rg.end(); ++v) {
      int32_t* g = &groups[static_cast<size_t>(gstart[static_cast<size_t>(v)])];
      for (int32_t s = hstart[static_cast<size_t>(v)]; s < hstart[static_cast<size_t>(v) + 1]; ++s)
        if (startsEdge(v, s)) *g++ = s;
    }
  });
  groups[static_cast<size_t>(ne)] = static_cast<int32_t>(halves.size());
  // Neighbours per vertex (CSR), in edge order.
  Vec<int32_t> nlist;
  const Vec<int32_t> nstart = ParallelBuckets(static_cast<size_t>(ne), static_cast<size_t>(nv), nlist, [&](size_t g, auto&& emit) {
    const Half& H = halves[static_cast<size_t>(groups[g])];
    emit(static_cast<size_t>(H.lo), H.hi);
    emit(static_cast<size_t>(H.hi), H.lo);
  });
  const Hidden hidden = FindHidden(mesh, tris, halves, groups);
  st.hidden = hidden.edges + hidden.vertices;
  // ---- Facets: the triangle translated to where the tool touches its plane. ----
  Vec<Facet> facets;
  facets.resize(static_cast<size_t>(nt));
  Vec<int32_t> facetT(static_cast<size_t>(nt));  // each facet's triangle (< 0: dropped), compact
  // Each facet's rows (F.y0, F.y1) apart from its 200-byte record: the band lists read only these.
  Vec<std::array<double, 2>> facetYR(static_cast<size_t>(nt));
  // Facet k; with `defer` (the ball path), a downward one only marked (kDeferred) until its pass.
  auto makeFacet = [&](int k, bool defer) {
    const int32_t t = tris[static_cast<size_t>(k)];
    Facet& F = facets[static_cast<size_t>(k)];
    F.t = facetT[static_cast<size_t>(k)] = -1;  // dropped unless it can touch
    const Vector3d &a = mesh.v(t, 0), &b = mesh.v(t, 1), &c = mesh.v(t, 2);
    if (!((b - a).cross(c - a).z() != 0)) return;
    if (hidden.cull && hidden.facet[static_cast<size_t>(t)]) return;
    if (defer && (b - a).cross(c - a).z() < 0) {
      F.t = facetT[static_cast<size_t>(k)] = kDeferred;
      return;
    }
    F.f = ContactOf(prof, a, b, c);
    if (!(F.f.zhi - F.f.tr > floorZ)) return;
    F.t = facetT[static_cast<size_t>(k)] = t;
    F.a = a;
    F.b = b;
    F.c = c;
    F.B = -F.f.n.x() / F.f.n.z();
    F.Ay = -F.f.n.y() / F.f.n.z();
    if (ballPath) {  // the ball path's edge functions (FacetRows)
      const Vector3d* v[3] = {&a, &b, &c};
      // The orientation in XY, exactly (a needle's rounded cross product can have the wrong
      // sign); where it is 0 every sample is left to the watertight test (margins infinite).
      const int orient = gbuf::Orient2dSign(a.x(), a.y(), b.x(), b.y(), c.x(), c.y());
      const double sgn = orient < 0 ? -1 : 1;
      for (int q = 0; q < 3; ++q) {
        F.ex[q] = sgn * (v[(q + 1) % 3]->x() - v[q]->x());
        F.ey[q] = sgn * (v[(q + 1) % 3]->y() - v[q]->y());
        // eps times a bound of the edge's length: a sample with E_k above it lies more than eps
        // inside that edge's line (far above the rounding of E_k), one below −dl_k as far out.
        F.dl[q] = orient == 0 ? kInf : pad * (std::fabs(F.ex[q]) + std::fabs(F.ey[q]));
      }
    }
    F.x0 = std::min({a.x(), b.x(), c.x()}) + F.f.ox - pad;
    F.x1 = std::max({a.x(), b.x(), c.x()}) + F.f.ox + pad;
    F.y0 = std::min({a.y(), b.y(), c.y()}) + F.f.oy - pad;
    F.y1 = std::max({a.y(), b.y(), c.y()}) + F.f.oy + pad;
    facetYR[static_cast<size_t>(k)] = {F.y0, F.y1};
  };
  tbb::parallel_for(tbb::blocked_range<int>(0, nt, 1024), [&](const tbb::blocked_range<int>& rg) {
    for (int k = rg.begin(); k < rg.end(); ++k) makeFacet(k, ballPath);
  });
  if (hidden.cull)
    for (const int32_t t : tris) st.hidden += hidden.facet[static_cast<size_t>(t)];
  // The ball path skips the dropped facets (t < 0) where they lie; the generic path compacts.
  if (!ballPath)
    facets.erase(std::remove_if(facets.begin(), facets.end(), [](const Facet& F) { return F.t < 0; }), facets.end());

  st.facetSetupS = Since(t0);
  if (ballPath) {
    BallOffset(mesh, prof, grid, floorZ, facets, facetT, facetYR, [&](int k) { makeFacet(k, false); }, tris, halves, groups,
               nstart, nlist, hidden, scale, pad, flatTol, st, out);
    if (stats) *stats = st;
    return out;
  }
  std::vector<char> vertexNeeded(static_cast<size_t>(nv), 0);
  std::vector<char> edgeFlat(static_cast<size_t>(ne), 0);
  // Each thread's arena reserves room for every primitive (address space only: pages are touched
  // as they fill), so its vectors never grow and copy.
  const size_t nePrims = static_cast<size_t>(ne), nvPrims = static_cast<size_t>(nv);
  tbb::enumerable_thread_specific<Arena> arenas([&] {
    Arena A;
    A.edges.reserve(nePrims);
    A.verts.reserve(nvPrims);
    A.regions.reserve(2 * nePrims + 4 * nvPrims);
    A.pts.reserve(16 * nePrims + 24 * nvPrims);
    return A;
  });
  double arcR = 0, arcTc = 0;
  const bool axisArc = prof.IsAxisArc(&arcR, &arcTc);
  // Ball-like profiles: the tip-to-contact displacement of slope vector m is r·m/√(1 + |m|²),
  // r times the unit normal's XY part, so a segment of slopes (a great-circle arc of normals)
  // maps into its chord grown by the arc's sagitta r(1 − cos(φ/2)).
  // Arcs are cut into pieces of at most phiMax, whose sagitta is at most a quarter pitch.
  const double phiMax = axisArc ? 2 * std::acos(std::max(0.0, 1 - 0.25 * h / std::max(arcR, 1e-300))) : 0;
  // Appends the displacements along the arc of normals from slope m0 to m1 (m1 excluded unless
  // `last`), displaced by `at`; returns the sagitta left between consecutive points.
  auto arcPoints = [&](const Vector2d& m0, const Vector2d& m1, const Vector2d& at, bool last,
                       std::vector<Vector2d>& q) {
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
  };
  // The region of an edge a→b swept by displacement box d.
  auto sweptBox = [](LocalRegions& L, const Vector3d& a, const Vector3d& b, const Box2& d, double e) {
    std::vector<Vector2d>& q = L.A.q;
    q.clear();
    for (const Vector3d* v : {&a, &b})
      for (double x : {d.x0, d.x1})
        for (double y : {d.y0, d.y1}) q.emplace_back(v->x() + x, v->y() + y);
    L.AddHull(q, e);
  };
  tbb::parallel_for(0, ne, [&](int g) {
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
    for (const Box2& bx : boxes) sweptBox(L, a, b, bx, pad);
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
  });
  for (int g = 0; g < ne; ++g)
    if (!edgeFlat[static_cast<size_t>(g)]) {
      const Half& H = halves[static_cast<size_t>(groups[g])];
      vertexNeeded[static_cast<size_t>(H.lo)] = vertexNeeded[static_cast<size_t>(H.hi)] = 1;
    }
  std::vector<const Edge*> edges;
  for (const Arena& A : arenas)
    for (const Edge& E : A.edges) edges.push_back(&E);
  st.edgesSkipped = ne - static_cast<int64_t>(edges.size());

  st.edgeSetupS = Since(t0) - st.facetSetupS;
  // ---- Vertices: the polygon of slope vectors no neighbour rises above. ----
  const double big = 1e12;
  tbb::parallel_for(0, nv, [&](int v) {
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
  });
  std::vector<const Vertex*> verts;
  for (const Arena& A : arenas)
    for (const Vertex& V : A.verts) verts.push_back(&V);
  int64_t withNeighbours = 0;
  for (int v = 0; v < nv; ++v) withNeighbours += nstart[static_cast<size_t>(v)] != nstart[static_cast<size_t>(v) + 1];
  st.verticesSkipped = withNeighbours - static_cast<int64_t>(verts.size());
  st.vertexSetupS = Since(t0) - st.facetSetupS - st.edgeSetupS;
  st.facets = static_cast<int64_t>(facets.size());
  st.edges = static_cast<int64_t>(edges.size());
  st.vertices = static_cast<int64_t>(verts.size());

  // ---- Bands: each primitive listed in the bands of rows its region meets. ----
  const int nb = (grid.ny + kBandRows - 1) / kBandRows;
  const auto fb = BinBands(grid, nb, facets, [](const Facet& f, double& a, double& b) { a = f.y0; b = f.y1; });
  const auto eb = BinBands(grid, nb, edges, [](const Edge* e, double& a, double& b) { a = e->y0; b = e->y1; });
  const auto vb = BinBands(grid, nb, verts, [](const Vertex* v, double& a, double& b) { a = v->y0; b = v->y1; });

  const double tBins = Since(t0);
  st.binSetupS = tBins - st.facetSetupS - st.edgeSetupS - st.vertexSetupS;
  std::atomic<int64_t> nFacet{0}, nEdge{0}, nVertex{0};
  tbb::parallel_for(0, nb, [&](int band) {
    const int jb0 = band * kBandRows, jb1 = std::min(grid.ny, jb0 + kBandRows) - 1;
    // The rows of [ylo, yhi] within this band.
    auto BandRows = [&](double ylo, double yhi, int& j0, int& j1) {
      Rows(grid, ylo, yhi, j0, j1);
      j0 = std::max(j0, jb0);
      j1 = std::min(j1, jb1);
    };
    int64_t cf = 0, ce = 0, cv = 0;
    // Facets.
    for (int32_t k = fb.first[static_cast<size_t>(band)]; k < fb.first[static_cast<size_t>(band) + 1]; ++k) {
      const Facet& F = facets[static_cast<size_t>(fb.second[static_cast<size_t>(k)])];
      int j0, j1;
      BandRows(F.y0, F.y1, j0, j1);
      if (j0 > j1) continue;
      const Vector3d &fa = F.a, &fbv = F.b, &fc = F.c;
      const FacetContact& f = F.f;
      // The translated triangle's row spans (grown by the padding; the inside test decides).
      const Vector2d tri[3] = {{fa.x() + f.ox, fa.y() + f.oy}, {fbv.x() + f.ox, fbv.y() + f.oy},
                               {fc.x() + f.ox, fc.y() + f.oy}};
      for (int j = j0; j <= j1; ++j) {
        const double py = grid.cy(j);
        double xlo, xhi;
        if (!PolySpan(tri, 3, pad + 1e-12 * scale, py, xlo, xhi)) continue;
        int i0, i1;
        Cols(grid, xlo, xhi, i0, i1);
        double* row = out.row(j);
        // The triangle's own span at the contact's y: samples well inside it skip the (watertight,
        // slower) inside test, samples well outside are dropped, the few near its ends take it.
        const double cy = py - f.oy;
        double sl = kInf, sr = -kInf;
        const Vector3d* tv[3] = {&fa, &fbv, &fc};
        for (int e = 0; e < 3; ++e) {
          const Vector3d &P = *tv[e], &Q = *tv[(e + 1) % 3];
          if (!((P.y() <= cy && cy <= Q.y()) || (Q.y() <= cy && cy <= P.y()))) continue;
          if (P.y() == Q.y()) {
            sl = std::min({sl, P.x(), Q.x()});
            sr = std::max({sr, P.x(), Q.x()});
            continue;
          }
          const double x = std::clamp(P.x() + (cy - P.y()) * (Q.x() - P.x()) / (Q.y() - P.y()), std::min(P.x(), Q.x()),
                                      std::max(P.x(), Q.x()));
          sl = std::min(sl, x);
          sr = std::max(sr, x);
        }
        const bool span = sl <= sr;
        const double eps = 1e-9 * scale;
        for (int i = i0; i <= i1; ++i) {
          const double px = grid.cx(i);
          const double cx = px - f.ox;
          ++cf;
          if (span && (cx < sl - eps || cx > sr + eps)) continue;
          if (!(span && cx > sl + eps && cx < sr - eps) && !InsideTriangleXY(cx, cy, fa, fbv, fc)) continue;
          const double zc = fa.z() - (f.n.x() * (cx - fa.x()) + f.n.y() * (cy - fa.y())) / f.n.z();
          const double val = std::clamp(zc, f.zlo, f.zhi) - f.tr;
          if (val > row[i]) row[i] = val;
        }
      }
    }
    const double R2 = R * R;
    // Vertices: the smooth region and the kink circles.
    for (int32_t k = vb.first[static_cast<size_t>(band)]; k < vb.first[static_cast<size_t>(band) + 1]; ++k) {
      const Vertex& V = *verts[static_cast<size_t>(vb.second[static_cast<size_t>(k)])];
      int j0, j1;
      BandRows(V.y0, V.y1, j0, j1);
      auto eval = [&](int i, int j, double* row) {
        const double px = grid.cx(i), py = grid.cy(j);
        const double dx = px - V.p.x(), dy = py - V.p.y(), d2 = dx * dx + dy * dy;
        ++cv;
        if (std::fabs(d2 - R2) <= 1e-9 * R2) {
          // At the rim itself: decide reach as the oracle does, through the end points of the
          // incident edges (the same rounding), not by this distance.
          const Vector3d nv(V.p.x(), V.p.y(), -V.p.z());
          for (int32_t q = V.nbr0; q < V.nbr1; ++q) {
            const Vector3d& w = mesh.vertices[static_cast<size_t>(nlist[static_cast<size_t>(q)])];
            const double val = -SegmentLowerEnvelope(prof, px, py, nv, Vector3d(w.x(), w.y(), -w.z())).value;
            if (val > row[i]) row[i] = val;
          }
          return;
        }
        if (d2 > R2) return;
        const double val = V.p.z() - (axisArc ? arcTc - std::sqrt(std::max(0.0, arcR * arcR - d2))
                                              : prof.Height(std::sqrt(d2)));
        if (val > row[i]) row[i] = val;
      };
      // Ball-like tools: the sphere is cheap next to a row's polygon span, so each row takes the
      // region's whole x-extent (a vertex evaluated beyond its region is still a real contact,
      // never above exact).
      int blo = 0, bhi = -1;
      if (axisArc && V.reg1 > V.reg0) {
        double x0 = kInf, x1 = -kInf;
        for (int32_t b = V.reg0; b < V.reg1; ++b) {
          const Region& rg = V.ar->regions[static_cast<size_t>(b)];
          for (int32_t q = rg.p0; q < rg.p1; ++q) {
            x0 = std::min(x0, V.ar->pts[static_cast<size_t>(q)].x() - rg.e);
            x1 = std::max(x1, V.ar->pts[static_cast<size_t>(q)].x() + rg.e);
          }
        }
        Cols(grid, x0, x1, blo, bhi);
      }
      for (int j = j0; j <= j1; ++j) {
        double* row = out.row(j);
        const double py = grid.cy(j);
        const double dy = py - V.p.y(), dy2 = dy * dy;
        for (int32_t b = V.reg0; b < V.reg1; ++b) {
          int lo = blo, hi = bhi;
          if (!axisArc) {
            const Region& rg = V.ar->regions[static_cast<size_t>(b)];
            double xlo, xhi;
            if (!PolySpan(&V.ar->pts[static_cast<size_t>(rg.p0)], rg.p1 - rg.p0, rg.e, py, xlo, xhi)) continue;
            Cols(grid, xlo, xhi, lo, hi);
          } else if (b > V.reg0) {
            break;  // one box covers all its regions
          }
          if (lo > hi) continue;
          if (!axisArc) {
            for (int i = lo; i <= hi; ++i) eval(i, j, row);
            continue;
          }
          // Ball-like: the interior in one branch-free pass, the rim band (where the oracle's own
          // rounding decides reach) through eval.
          cv += hi - lo + 1;
          SphereRow(row, lo, hi, grid.x0, h, grid.hx, V.p.x(), dy2, V.p.z() - arcTc, arcR * arcR, R2 * (1 - 1e-9));
          if (dy2 > R2 * (1 + 1e-9)) continue;
          const double xa = std::sqrt(std::max(0.0, R2 * (1 - 1e-9) - dy2)) * (1 - 1e-12);
          const double xb = std::sqrt(R2 * (1 + 1e-9) - dy2) * (1 + 1e-12) + 1e-12 * (1 + std::fabs(V.p.x()));
          for (int side : {-1, 1}) {
            int a0, a1;
            Cols(grid, side > 0 ? V.p.x() + xa : V.p.x() - xb, side > 0 ? V.p.x() + xb : V.p.x() - xa, a0, a1);
            a0 = std::max(a0, lo);
            a1 = std::min(a1, hi);
            for (int i = a0; i <= a1; ++i) {
              const double dx = grid.cx(i) - V.p.x(), d2 = dx * dx + dy2;
              if (d2 >= R2 * (1 - 1e-9)) {
                eval(i, j, row);
                --cv;  // counted above
              }
            }
          }
        }
        if (V.kinks) {
          const double dy = py - V.p.y();
          for (double rk : kinks) {
            // Samples within `pad` of the circle of radius rk: two short runs per row.
            const double ro = rk + pad, ri = std::max(0.0, rk - pad);
            if (std::fabs(dy) > ro) continue;
            const double xo = std::sqrt(std::max(0.0, ro * ro - dy * dy));
            const double xi = std::fabs(dy) < ri ? std::sqrt(ri * ri - dy * dy) : 0.0;
            for (int side : {-1, 1}) {
              int a0, a1;
              const double u0 = side > 0 ? V.p.x() + xi : V.p.x() - xo;
              const double u1 = side > 0 ? V.p.x() + xo : V.p.x() - xi;
              Cols(grid, u0, u1, a0, a1);
              for (int i = a0; i <= a1; ++i) eval(i, j, row);
            }
          }
        }
      }
    }
    // Edges last: by now most samples hold their final value and the cheap bound rejects.
    for (int32_t k = eb.first[static_cast<size_t>(band)]; k < eb.first[static_cast<size_t>(band) + 1]; ++k) {
      const Edge& E = *edges[static_cast<size_t>(eb.second[static_cast<size_t>(k)])];
      int j0, j1;
      BandRows(E.y0, E.y1, j0, j1);
      const double Eax = E.na.x(), Eay = E.na.y(), Eex = E.nb.x() - E.na.x(), Eey = E.nb.y() - E.na.y();
      const double L2 = Eex * Eex + Eey * Eey;
      for (int j = j0; j <= j1; ++j) {
        const double py = grid.cy(j);
        double* row = out.row(j);
        for (int32_t bi = E.reg0; bi < E.reg1; ++bi) {
        const Region& rg = E.ar->regions[static_cast<size_t>(bi)];
        double xlo, xhi;
        if (!PolySpan(&E.ar->pts[static_cast<size_t>(rg.p0)], rg.p1 - rg.p0, rg.e, py, xlo, xhi)) continue;
        int i0, i1;
        Cols(grid, xlo, xhi, i0, i1);
        for (int i = i0; i <= i1; ++i) {
          const double px = grid.cx(i);
          const double s = std::clamp(((px - Eax) * Eex + (py - Eay) * Eey) / L2, 0.0, 1.0);
          const double qx = Eax + s * Eex - px, qy = Eay + s * Eey - py;
          const double d2 = qx * qx + qy * qy;
          // The envelope decides reach at the rim itself (its own rounding): pre-test with slack.
          if (d2 > R2 * (1 + 1e-9)) continue;
          const double tAt = axisArc ? arcTc - std::sqrt(std::max(0.0, arcR * arcR - std::min(d2, R2)))
                                     : prof.Height(std::min(std::sqrt(d2), R));
          if (E.zmax - tAt <= row[i]) continue;
          ++ce;
          const EnvelopeHit hit = SegmentLowerEnvelope(prof, px, py, E.na, E.nb);
          if (-hit.value > row[i]) row[i] = -hit.value;
        }
        }
      }
    }
    nFacet += cf;
    nEdge += ce;
    nVertex += cv;
  });
  st.facetEvals = nFacet;
  st.edgeEvals = nEdge;
  st.vertexEvals = nVertex;
  st.rasterS = Since(t0) - tBins;
  if (stats) *stats = st;
  return out;
}

}  // namespace cam

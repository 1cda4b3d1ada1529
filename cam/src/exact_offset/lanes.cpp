// SIMD lanes of the exact inverse offset: see lanes.h. The kernels are templates over the lane
// types, instantiated once with target("avx2") and once for the baseline; the caller's CPU picks.
#include "lanes.h"

#include <algorithm>
#include <cstdlib>

namespace cam::exact {

namespace {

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

}  // namespace

__attribute__((target_clones("avx2", "default"))) void SphereRowWide(double* row, int lo, int hi, double x0, double h, double hx,
                                                                  double vx, double dy2, double base, double r2,
                                                                  double lim) {
  SphereRowBody(row, lo, hi, x0, h, hx, vx, dy2, base, r2, lim);
}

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
uint32_t BallEdgeRows(const EdgeGrid& G, const BallEdge& E, int j0, int j1, int* lo, int* hi, int64_t* count) {
  return kAvx2 ? BallEdgeRowsAvx2(G, E, j0, j1, lo, hi, count) : BallEdgeRowsSse2(G, E, j0, j1, lo, hi, count);
}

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
uint32_t FacetRows(double* rows, ptrdiff_t stride, int nx, double gx0, double gy0, double h, double hx, double hy,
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
inline __attribute__((always_inline)) int SphereRowTestBody(const double* row, int lo, int hi, double x0, double h,
                                                            double hx, double vx, double dy2, double base, double r2, double lim,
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

int LaneCount() { return kAvx2 ? Lanes4::N : Lanes2::N; }

}  // namespace cam::exact

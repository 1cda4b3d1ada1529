// Exact geometric predicates on doubles.
//
// Orient2dSign(a, b, c) is the exact sign of (b − a) × (c − a): +1 when c lies left of the
// directed line a→b, −1 right, 0 exactly on it. A floating-point filter decides almost every call;
// only when the rounded determinant is within its proven error bound is it recomputed exactly
// with floating-point expansions (Shewchuk's technique: sums of non-overlapping doubles).
// Exactness is what makes the rasterizer watertight: every pixel centre on a shared edge is
// classified the same way by both triangles.
#pragma once

#include <cmath>
#include <limits>

namespace gbuf {

namespace detail {

// x + y = a + b exactly.
inline void TwoSum(double a, double b, double& x, double& y) {
  x = a + b;
  const double bv = x - a;
  const double av = x - bv;
  y = (a - av) + (b - bv);
}

// x + y = a · b exactly (explicit FMA: the build uses -ffp-contract=off).
inline void TwoProd(double a, double b, double& x, double& y) {
  x = a * b;
  y = std::fma(a, b, -x);
}

// Adds b to the non-overlapping expansion e[0..n) (increasing magnitude); result in e, n + 1.
inline int Grow(double* e, int n, double b) {
  double q = b;
  for (int i = 0; i < n; ++i) {
    double hi, lo;
    TwoSum(q, e[i], hi, lo);
    e[i] = lo;
    q = hi;
  }
  e[n] = q;
  return n + 1;
}

inline int ExpansionSign(const double* e, int n) {
  for (int i = n - 1; i >= 0; --i) {
    if (e[i] > 0) return 1;
    if (e[i] < 0) return -1;
  }
  return 0;
}

inline int Orient2dExact(double ax, double ay, double bx, double by, double cx, double cy) {
  // (b − a) × (c − a) = (bx−ax)(cy−ay) − (by−ay)(cx−ax); each difference is a 2-term expansion.
  double d[4][2];
  TwoSum(bx, -ax, d[0][0], d[0][1]);
  TwoSum(cy, -ay, d[1][0], d[1][1]);
  TwoSum(by, -ay, d[2][0], d[2][1]);
  TwoSum(cx, -ax, d[3][0], d[3][1]);
  double e[17];
  int n = 0;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      double p, q;
      TwoProd(d[0][i], d[1][j], p, q);
      n = Grow(e, n, q);
      n = Grow(e, n, p);
      TwoProd(d[2][i], d[3][j], p, q);
      n = Grow(e, n, -q);
      n = Grow(e, n, -p);
    }
  return ExpansionSign(e, n);
}

}  // namespace detail

inline int Orient2dSign(double ax, double ay, double bx, double by, double cx, double cy) {
  const double l = (bx - ax) * (cy - ay);
  const double r = (by - ay) * (cx - ax);
  const double det = l - r;
  // Error bound of the rounded determinant (Shewchuk's ccwerrboundA, widened for the rounding
  // of the differences): |det − exact| ≤ (3 + 16ε)ε (|l| + |r|).
  constexpr double kEps = std::numeric_limits<double>::epsilon() * 0.5;
  constexpr double kBound = (3.0 + 16.0 * kEps) * kEps;
  const double bound = kBound * (std::fabs(l) + std::fabs(r));
  if (det > bound) return 1;
  if (-det > bound) return -1;
  return detail::Orient2dExact(ax, ay, bx, by, cx, cy);
}

}  // namespace gbuf

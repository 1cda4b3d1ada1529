// Independent references for the renderer's tests: Gauss–Legendre quadrature, an adaptive
// Gauss–Kronrod integrator, a ray–triangle test and polygon clipping, written here from the
// textbook definitions and sharing no code with render/ (so a bug there cannot hide in both).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <numbers>
#include <vector>

namespace refq {

using V3 = Eigen::Vector3d;

// Gauss–Legendre nodes and weights on [−1, 1] by Newton's iteration on P_n (Golub–Welsch is not
// needed at these orders; the iteration converges to machine precision).
inline void GaussLegendre(int n, std::vector<double>& x, std::vector<double>& w) {
  x.assign(static_cast<size_t>(n), 0);
  w.assign(static_cast<size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double dp = 0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1, p1 = z;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      const double pn = n == 1 ? z : p1, pm = n == 1 ? 1 : p0;
      dp = n * (z * pn - pm) / (z * z - 1);
      const double dz = pn / dp;
      z -= dz;
      if (std::fabs(dz) < 1e-16) break;
    }
    x[static_cast<size_t>(i)] = z;
    w[static_cast<size_t>(i)] = 2 / ((1 - z * z) * dp * dp);
  }
}

// ∫_a^b f by n-point Gauss–Legendre.
inline double Gauss(const std::function<double(double)>& f, double a, double b, int n = 24) {
  static thread_local std::vector<double> x, w;
  static thread_local int cached = 0;
  if (cached != n) {
    GaussLegendre(n, x, w);
    cached = n;
  }
  double s = 0;
  for (int i = 0; i < n; ++i) s += w[static_cast<size_t>(i)] * f(0.5 * (a + b) + 0.5 * (b - a) * x[static_cast<size_t>(i)]);
  return 0.5 * (b - a) * s;
}

// Adaptive Gauss–Kronrod 7–15 with absolute tolerance (bisects where the two rules disagree, so
// kinks — the integrand of a penumbra is continuous with jumps in its slope — are resolved).
inline double Adaptive(const std::function<double(double)>& f, double a, double b, double tol, int depth = 0) {
  static const double xk[8] = {0.991455371120812639, 0.949107912342758525, 0.864864423359769073, 0.741531185599394440,
                               0.586087235467691130, 0.405845151377397167, 0.207784955007898468, 0.0};
  static const double wk[8] = {0.022935322010529225, 0.063092092629978553, 0.104790010322250184, 0.140653259715525919,
                               0.169004726639267903, 0.190350578064785410, 0.204432940075298892, 0.209482141084727828};
  static const double wg[4] = {0.129484966168869693, 0.279705391489276668, 0.381830050505118945, 0.417959183673469388};
  const double c = 0.5 * (a + b), h = 0.5 * (b - a);
  double k = wk[7] * f(c), g = wg[3] * f(c);
  for (int i = 0; i < 7; ++i) {
    const double fp = f(c + h * xk[i]), fm = f(c - h * xk[i]);
    k += wk[i] * (fp + fm);
    if (i % 2 == 1) g += wg[i / 2] * (fp + fm);
  }
  k *= h;
  g *= h;
  if (std::fabs(k - g) <= tol || depth > 40) return k;
  return Adaptive(f, a, b - h, 0.5 * tol, depth + 1) + Adaptive(f, c, b, 0.5 * tol, depth + 1);
}

// ∫ over triangle (a, b, c) of f dA by the Duffy (collapsed square) map and n × n Gauss points.
inline double TriangleIntegral(const std::function<double(const V3&)>& f, const V3& a, const V3& b, const V3& c, int n = 40) {
  const double jac = (b - a).cross(c - b).norm();
  return Gauss([&](double u) {
    return Gauss([&](double v) { return f(a + u * ((b - a) + v * (c - b))) * u * jac; }, 0, 1, n);
  }, 0, 1, n);
}

// Keeps the part of a convex polygon with g(x) ≥ 0 (g affine).
inline std::vector<V3> ClipConvex(const std::vector<V3>& poly, const std::function<double(const V3&)>& g) {
  std::vector<V3> out;
  for (size_t i = 0; i < poly.size(); ++i) {
    const V3& a = poly[i];
    const V3& b = poly[(i + 1) % poly.size()];
    const double ga = g(a), gb = g(b);
    if (ga >= 0) out.push_back(a);
    if ((ga >= 0) != (gb >= 0)) out.push_back(a + (ga / (ga - gb)) * (b - a));
  }
  return out;
}

// ∫ over a convex polygon (fan triangulation).
inline double ConvexIntegral(const std::function<double(const V3&)>& f, const std::vector<V3>& poly, int n = 40) {
  double s = 0;
  for (size_t i = 1; i + 1 < poly.size(); ++i) s += TriangleIntegral(f, poly[0], poly[i], poly[i + 1], n);
  return s;
}

struct Tri {
  V3 a, b, c;
};

// Does the open segment p → q cross triangle t? (The textbook barycentric solve by Cramer's rule.)
inline bool Hits(const Tri& t, const V3& p, const V3& q) {
  const V3 d = q - p;
  Eigen::Matrix3d m;
  m.col(0) = t.b - t.a;
  m.col(1) = t.c - t.a;
  m.col(2) = -d;
  const double det = m.determinant();
  if (det == 0) return false;
  const V3 x = m.inverse() * (p - t.a);  // (β, γ, s): p + s d = a + β(b − a) + γ(c − a)
  return x[0] >= 0 && x[1] >= 0 && x[0] + x[1] <= 1 && x[2] > 1e-12 && x[2] < 1 - 1e-12;
}

inline bool Visible(const std::vector<Tri>& occ, const V3& p, const V3& q) {
  for (const Tri& t : occ)
    if (Hits(t, p, q)) return false;
  return true;
}

// Brute-force ∫ over a planar light polygon L (origin o, unit in-plane axes eu, ev; the polygon
// given by its (u, v) chords) of V(p, l) · f(l) dA. Outer: adaptive Gauss–Kronrod in u (split at
// uBreaks). Inner, at each u: the chord's v-intervals are cut at every v where the ray from p
// crosses the plane through p and an occluder edge (visibility can change only there), at the
// ends of f's support (`cuts(u)`, e.g. the horizon); each piece is visible or hidden as a whole
// (one ray cast at its middle decides) and visible pieces are integrated by 24-point Gauss.
// No scan step: slivers of any width are found.
struct LightChart {
  V3 o, eu, ev;
  std::vector<double> uBreaks;  // increasing: u range and every u where the chords jump
  std::function<std::vector<std::array<double, 2>>(double u)> chords;  // v-intervals of the polygon at u
};

// Parameters t where the line q0 + t·dq crosses the plane through p and each occluder edge, and
// each occluder's own plane (where a light point passes through an occluder that reaches the
// light's plane, the segment to it starts or stops being hit).
inline void EdgePlaneCrossings(const std::vector<Tri>& occ, const V3& p, const V3& q0, const V3& dq,
                               std::vector<double>& out) {
  for (const Tri& t : occ) {
    const V3 v[3] = {t.a, t.b, t.c};
    const V3 tn = (t.b - t.a).cross(t.c - t.a);
    if (tn.dot(dq) != 0) out.push_back(-tn.dot(q0 - t.a) / tn.dot(dq));
    for (int k = 0; k < 3; ++k) {
      const V3 nrm = (v[k] - p).cross(v[(k + 1) % 3] - p);
      const double den = nrm.dot(dq);
      if (den != 0) out.push_back(-nrm.dot(q0 - p) / den);
    }
  }
}

inline double BruteForce(const LightChart& L, const std::vector<Tri>& occ, const V3& p,
                         const std::function<double(const V3&)>& f,
                         const std::function<std::vector<double>(double u)>& cuts, double tol) {
  auto inner = [&](double u) {
    double total = 0;
    const V3 q0 = L.o + u * L.eu;
    std::vector<double> all = cuts(u);
    EdgePlaneCrossings(occ, p, q0, L.ev, all);
    for (const auto& ch : L.chords(u)) {
      std::vector<double> bps{ch[0], ch[1]};
      for (double c : all)
        if (c > ch[0] && c < ch[1]) bps.push_back(c);
      std::sort(bps.begin(), bps.end());
      for (size_t k = 0; k + 1 < bps.size(); ++k) {
        const double a = bps[k], b = bps[k + 1];
        if (!(b > a) || !Visible(occ, p, q0 + 0.5 * (a + b) * L.ev)) continue;
        total += Gauss([&](double v) { return f(q0 + v * L.ev); }, a, b, 24);
      }
    }
    return total;
  };
  // Each span starts as 16 pieces: a single Gauss–Kronrod pair can agree by chance across
  // several kinks (measured: misses of 3e-6 and 6e-9 from one and 16 starting pieces, 1e-17 from 112).
  double total = 0;
  constexpr int kStart = 64;
  for (size_t k = 0; k + 1 < L.uBreaks.size(); ++k)
    for (int i = 0; i < kStart; ++i) {
      const double a = L.uBreaks[k] + (L.uBreaks[k + 1] - L.uBreaks[k]) * i / kStart;
      const double b = L.uBreaks[k] + (L.uBreaks[k + 1] - L.uBreaks[k]) * (i + 1) / kStart;
      total += Adaptive(inner, a, b, tol / kStart);
    }
  return total;
}

// Form factor integrand from p with normal n to a light point l with the light's unit normal nl
// (toward p): cos⁺θ_p cos⁺θ_l / (π r²).
inline double FormFactorKernel(const V3& p, const V3& n, const V3& nl, const V3& l) {
  const V3 w = l - p;
  const double r2 = w.squaredNorm(), r = std::sqrt(r2);
  const double cp = n.dot(w) / r, cl = -nl.dot(w) / r;
  if (cp <= 0 || cl <= 0) return 0;
  return cp * cl / (std::numbers::pi * r2);
}

// Form factor from a point to the rectangle [0, a] × [0, b] on a parallel plane at distance h,
// one corner above the point (the classical closed form), extended oddly to signed a, b.
inline double CornerRectangle(double a, double b, double h) {
  const double sa = a < 0 ? -1 : 1, sb = b < 0 ? -1 : 1;
  const double A = std::fabs(a) / h, B = std::fabs(b) / h;
  const double f = (A / std::sqrt(1 + A * A) * std::atan(B / std::sqrt(1 + A * A)) +
                    B / std::sqrt(1 + B * B) * std::atan(A / std::sqrt(1 + B * B))) / (2 * std::numbers::pi);
  return sa * sb * f;
}

// Parallel rectangle [x0, x1] × [y0, y1] at distance h, coordinates relative to the point's foot.
inline double ParallelRectangle(double x0, double x1, double y0, double y1, double h) {
  return CornerRectangle(x1, y1, h) - CornerRectangle(x0, y1, h) - CornerRectangle(x1, y0, h) + CornerRectangle(x0, y0, h);
}

}  // namespace refq

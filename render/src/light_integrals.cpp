#include "render/light_integrals.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace render {

namespace {

// The per-edge frame of the great arc from a to b: unit start u, unit tangent t at u toward b,
// the arc's angle and the outward conormal m (see the header for the orientation).
struct Arc {
  Vec3 u, t, m;
  double theta = 0;
  bool valid = false;
};

Arc MakeArc(const Vec3& a, const Vec3& b) {
  Arc arc;
  const Vec3 c = a.cross(b);
  const double s = c.norm();
  const double la = a.norm(), lb = b.norm();
  if (!(s > 0) || !(la > 0) || !(lb > 0)) return arc;  // zero length or through p: no area
  arc.u = a / la;
  arc.m = c / s;
  arc.t = arc.m.cross(arc.u);
  // atan2 of |a×b| and a·b is accurate for every angle (acos of the dot loses digits near 0, π).
  arc.theta = std::atan2(s, a.dot(b));
  arc.valid = true;
  return arc;
}

}  // namespace

double CosineIntegral(const std::vector<EdgeRay>& edges, const Vec3& n) {
  double sum = 0;
  for (const EdgeRay& e : edges) {
    const Vec3 c = e.a.cross(e.b);
    const double s = c.norm();
    if (!(s > 0)) continue;
    sum += std::atan2(s, e.a.dot(e.b)) * (n.dot(c) / s);
  }
  return -0.5 * sum;
}

double SolidAngle(const std::vector<EdgeRay>& edges, const Vec3& foot) {
  // Van Oosterom & Strackee: tan(Ω/2) = f·(a×b) / (|f||a||b| + (f·a)|b| + (f·b)|a| + (a·b)|f|)
  // for the triangle foot–a–b; the signed sum over a closed cycle is the region's solid angle.
  const double lf = foot.norm();
  double sum = 0;
  for (const EdgeRay& e : edges) {
    const double la = e.a.norm(), lb = e.b.norm();
    const double num = foot.dot(e.a.cross(e.b));
    const double den = lf * la * lb + foot.dot(e.a) * lb + foot.dot(e.b) * la + e.a.dot(e.b) * lf;
    sum += 2.0 * std::atan2(num, den);
  }
  // Counter-clockwise as seen from p is clockwise about the outward directions: negative here.
  return -sum;
}

double PhongCosine(const std::vector<EdgeRay>& edges, const Vec3& r, const Vec3& n, int exponent,
                   const Vec3& foot, std::vector<double>& work) {
  const int k = std::max(exponent, 0);
  if (k == 0) return CosineIntegral(edges, n);
  // work[0 .. k-1]: S_j = Σ_e (R·m_e) I_j(e) for j = 0 .. k-2 (the single-axis sums); I below.
  work.assign(static_cast<size_t>(2 * (k + 1)), 0.0);
  double* sums = work.data();
  double* arcI = work.data() + (k + 1);
  double last = 0;  // Σ_e (N·m_e) I_k(e)
  for (const EdgeRay& e : edges) {
    const Arc arc = MakeArc(e.a, e.b);
    if (!arc.valid) continue;
    const double ga = r.dot(arc.u), bt = r.dot(arc.t);
    const double c2 = ga * ga + bt * bt;
    const double cs = std::cos(arc.theta), sn = std::sin(arc.theta);
    const Vec3 ub = cs * arc.u + sn * arc.t;
    const Vec3 tb = -sn * arc.u + cs * arc.t;
    const double gb = r.dot(ub);
    const double sa = -bt, sb = -r.dot(tb);
    // I_j = ∫_0^Θ (R·u(φ))^j dφ: I_0 = Θ, I_1 = s_b − s_a,
    // I_j = (g_b^(j−1) s_b − g_a^(j−1) s_a) / j + (j−1)/j · c² · I_(j−2).
    arcI[0] = arc.theta;
    if (k >= 1) arcI[1] = sb - sa;
    double pa = 1, pb = 1;  // g_a^(j-1), g_b^(j-1)
    for (int j = 2; j <= k; ++j) {
      pa *= ga;
      pb *= gb;
      arcI[j] = (pb * sb - pa * sa) / j + (static_cast<double>(j - 1) / j) * c2 * arcI[j - 2];
    }
    const double rm = r.dot(arc.m);
    for (int j = 0; j <= k - 2; ++j) sums[j] += rm * arcI[j];
    last += n.dot(arc.m) * arcI[k];
  }
  // τ^(k−1) from τ^0 (solid angle) or τ^1 by (j+1) τ^j = (j−1) τ^(j−2) − S_(j−1).
  const int top = k - 1;
  double tau;
  if (top % 2 == 0) {
    tau = SolidAngle(edges, foot);
    for (int j = 2; j <= top; j += 2) tau = ((j - 1) * tau - sums[j - 1]) / (j + 1);
  } else {
    tau = -0.5 * sums[0];
    for (int j = 3; j <= top; j += 2) tau = ((j - 1) * tau - sums[j - 1]) / (j + 1);
  }
  return (k * r.dot(n) * tau - last) / (k + 2);
}

namespace {

// The plane of p and the line: h = distance, w = unit vector from p to the nearest point of the
// line, tStar = that point's parameter.
struct LineFrame {
  double h = 0, tStar = 0;
  Vec3 w;
};

LineFrame MakeLineFrame(const Vec3& p, const Vec3& a, const Vec3& u) {
  LineFrame f;
  f.tStar = (p - a).dot(u);
  const Vec3 foot = a + f.tStar * u - p;
  f.h = foot.norm();
  f.w = f.h > 0 ? Vec3(foot / f.h) : Vec3::Zero();
  return f;
}

// J_m = ∫_{x0}^{x1} cos^m x dx for m = 0..k+1 into j[].
void CosPowerIntegrals(double x0, double x1, int k, std::vector<double>& j) {
  j.assign(static_cast<size_t>(k + 2), 0.0);
  const double c0 = std::cos(x0), s0 = std::sin(x0), c1 = std::cos(x1), s1 = std::sin(x1);
  j[0] = x1 - x0;
  if (k + 1 >= 1) j[1] = s1 - s0;
  double p0 = 1, p1 = 1;
  for (int m = 2; m <= k + 1; ++m) {
    p0 *= c0;
    p1 *= c1;
    j[m] = (p1 * s1 - p0 * s0) / m + (static_cast<double>(m - 1) / m) * j[m - 2];
  }
}

}  // namespace

double SegmentCosine(const Vec3& p, const Vec3& a, const Vec3& u, double t0, double t1, const Vec3& n) {
  if (!(t1 > t0)) return 0;
  const LineFrame f = MakeLineFrame(p, a, u);
  if (!(f.h > 0)) {
    // p on the line: ω = ±û, r = |t − t*|; ∫ (N·ω)/r² dt in closed form (p outside [t0, t1]).
    const double q0 = t0 - f.tStar, q1 = t1 - f.tStar;
    if (q0 > 0) return n.dot(u) * (1 / q0 - 1 / q1);
    if (q1 < 0) return -n.dot(u) * (1 / q0 - 1 / q1);
    return 0;
  }
  // ω(γ) = cos γ ŵ + sin γ û, γ = atan((t − t*)/h): ∫ (N·ω) dγ / h = [a' sin γ − b' cos γ] / h.
  const double g0 = std::atan2(t0 - f.tStar, f.h), g1 = std::atan2(t1 - f.tStar, f.h);
  const double aw = n.dot(f.w), bu = n.dot(u);
  return (aw * (std::sin(g1) - std::sin(g0)) - bu * (std::cos(g1) - std::cos(g0))) / f.h;
}

double SegmentPhongCosine(const Vec3& p, const Vec3& a, const Vec3& u, double t0, double t1,
                          const Vec3& r, const Vec3& n, int exponent) {
  const int k = std::max(exponent, 0);
  if (k == 0) return SegmentCosine(p, a, u, t0, t1, n);
  if (!(t1 > t0)) return 0;
  const LineFrame f = MakeLineFrame(p, a, u);
  if (!(f.h > 0)) return 0;  // p on the light's line: a measure-zero set of directions
  const double g0 = std::atan2(t0 - f.tStar, f.h), g1 = std::atan2(t1 - f.tStar, f.h);
  // R·ω = c cos(γ − γ0); N·ω = P cos x + Q sin x with x = γ − γ0.
  const double ra = r.dot(f.w), rb = r.dot(u);
  const double c = std::hypot(ra, rb);
  if (!(c > 0)) return 0;
  const double gam0 = std::atan2(rb, ra);
  const double na = n.dot(f.w), nb = n.dot(u);
  const double cg = std::cos(gam0), sg = std::sin(gam0);
  const double pc = na * cg + nb * sg, qs = nb * cg - na * sg;
  // max(0, ·): only x in [−π/2, π/2] (γ ∈ (−π/2, π/2) and γ0 ∈ (−π, π], so that is the one window).
  const double x0 = std::max(g0 - gam0, -0.5 * std::numbers::pi);
  const double x1 = std::min(g1 - gam0, 0.5 * std::numbers::pi);
  if (!(x1 > x0)) return 0;
  thread_local std::vector<double> j;
  CosPowerIntegrals(x0, x1, k, j);
  const double ck = std::pow(c, k);
  const double c0 = std::cos(x0), c1 = std::cos(x1);
  const double cosTerm = j[static_cast<size_t>(k + 1)];
  const double sinTerm = (std::pow(c0, k + 1) - std::pow(c1, k + 1)) / (k + 1);
  return ck * (pc * cosTerm + qs * sinTerm) / f.h;
}

}  // namespace render

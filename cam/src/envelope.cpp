#include "cam/envelope.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cam {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Setup {
  double dx, dy, dz, ex, ey;  // segment direction, a − p
  double A;                   // |d_xy|²
  double s0, s1;              // reachable parameter interval (ρ ≤ R) ∩ [0, 1]
  bool reach;
};

Setup Prepare(const Profile& prof, double px, double py, const Eigen::Vector3d& a,
              const Eigen::Vector3d& b) {
  Setup u{};
  u.dx = b.x() - a.x();
  u.dy = b.y() - a.y();
  u.dz = b.z() - a.z();
  u.ex = a.x() - px;
  u.ey = a.y() - py;
  const double R = prof.radius();
  u.A = u.dx * u.dx + u.dy * u.dy;
  const double B = u.dx * u.ex + u.dy * u.ey;
  const double C = u.ex * u.ex + u.ey * u.ey - R * R;
  if (u.A == 0) {  // vertical segment or a point: ρ is constant
    u.reach = C <= 0;
    u.s0 = 0;
    u.s1 = 1;
    return u;
  }
  const double disc = B * B - u.A * C;
  if (disc < 0) {
    u.reach = false;
    return u;
  }
  // Stable roots of A s² + 2B s + C = 0.
  const double sq = std::sqrt(disc);
  const double q = -(B + std::copysign(sq, B));
  double r0 = q / u.A, r1 = q != 0 ? C / q : r0;
  if (r0 > r1) std::swap(r0, r1);
  u.s0 = std::max(0.0, r0);
  u.s1 = std::min(1.0, r1);
  u.reach = u.s0 <= u.s1;
  return u;
}

// z(s) + t(ρ(s)), with ρ clamped to R: at the ends of the reachable interval rounding may put ρ
// a hair beyond R, where the profile would answer +∞.
double Eval(const Profile& prof, const Setup& u, double az, double s) {
  const double x = u.ex + s * u.dx, y = u.ey + s * u.dy;
  const double rho = std::min(std::sqrt(x * x + y * y), prof.radius());
  return az + s * u.dz + prof.Height(rho);
}

EnvelopeHit Best(const Profile& prof, const Setup& u, double az, double s) {
  EnvelopeHit h{Eval(prof, u, az, s), s};
  for (double e : {u.s0, u.s1}) {
    const double v = Eval(prof, u, az, e);
    if (v < h.value) h = {v, e};
  }
  return h;
}

EnvelopeHit Golden(const Profile& prof, const Setup& u, double az) {
  constexpr double kPhi = 0.6180339887498949;
  double lo = u.s0, hi = u.s1;
  double x1 = hi - kPhi * (hi - lo), x2 = lo + kPhi * (hi - lo);
  double f1 = Eval(prof, u, az, x1), f2 = Eval(prof, u, az, x2);
  // 1e-10 of the segment: the value then errs by at most 1e-10·|ab|·(slope + t'), nanometres.
  for (int it = 0; it < 200 && hi - lo > 1e-10; ++it) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - kPhi * (hi - lo);
      f1 = Eval(prof, u, az, x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + kPhi * (hi - lo);
      f2 = Eval(prof, u, az, x2);
    }
  }
  return Best(prof, u, az, f1 <= f2 ? x1 : x2);
}

}  // namespace

EnvelopeHit SegmentLowerEnvelopeGeneric(const Profile& prof, double px, double py,
                                        const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Setup u = Prepare(prof, px, py, a, b);
  if (!u.reach) return {kInf, 0};
  if (u.A == 0) return Best(prof, u, a.z(), u.dz >= 0 ? 0.0 : 1.0);
  return Golden(prof, u, a.z());
}

namespace {
EnvelopeHit SegmentLowerEnvelopeOrdered(const Profile& prof, double px, double py,
                                        const Eigen::Vector3d& a, const Eigen::Vector3d& b);
}  // namespace

EnvelopeHit SegmentLowerEnvelope(const Profile& prof, double px, double py,
                                 const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  // The same answer for a→b and b→a, to the last bit: the end points are taken in a fixed
  // (lexicographic) order, so a part edge met from either triangle, or a tangent exactly at the
  // rim, is decided once.
  const bool swap = b.x() < a.x() || (b.x() == a.x() && (b.y() < a.y() || (b.y() == a.y() && b.z() < a.z())));
  if (!swap) return SegmentLowerEnvelopeOrdered(prof, px, py, a, b);
  EnvelopeHit h = SegmentLowerEnvelopeOrdered(prof, px, py, b, a);
  h.s = 1 - h.s;
  return h;
}

namespace {
EnvelopeHit SegmentLowerEnvelopeOrdered(const Profile& prof, double px, double py,
                                        const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Setup u = Prepare(prof, px, py, a, b);
  if (!u.reach) return {kInf, 0};
  // Vertical move (or point): ρ is constant, the lower end is lowest.
  if (u.A == 0) return Best(prof, u, a.z(), u.dz >= 0 ? 0.0 : 1.0);
  // Flat: t is constant, z(s) is linear: an end of the reachable interval.
  if (prof.IsFlat()) return Best(prof, u, a.z(), u.dz >= 0 ? u.s0 : u.s1);
  double r = 0, tc = 0;
  if (prof.IsAxisArc(&r, &tc)) {
    // In the vertical plane of the segment: u = signed horizontal distance from the foot of p,
    // z = z_f + m·u, t = tc − √(r'² − u²) with r'² = r² − d0². Stationary point of z + t:
    // m + u/√(r'² − u²) = 0  ⇒  u* = −m·r'/√(1 + m²).
    const double L = std::sqrt(u.A);
    const double sf = -(u.dx * u.ex + u.dy * u.ey) / u.A;  // foot of the perpendicular from p
    const double fx = u.ex + sf * u.dx, fy = u.ey + sf * u.dy;
    const double rp2 = std::max(0.0, r * r - (fx * fx + fy * fy));
    const double m = u.dz / L;
    const double ustar = -m * std::sqrt(rp2) / std::sqrt(1 + m * m);
    const double s = std::clamp(sf + ustar / L, u.s0, u.s1);
    return Best(prof, u, a.z(), s);
  }
  return Golden(prof, u, a.z());
}
}  // namespace

}  // namespace cam

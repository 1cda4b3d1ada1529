// Independent references for the cutters: tool shapes, drop-cutter and the swept tool, written
// from the tools' nominal dimensions alone. Nothing here includes or calls cam/: no
// cam::Profile, Height, RhoAtSlope, SegmentLowerEnvelope or golden-section search. The tool
// solid is sampled as points, the part is a list of triangles.
//
// Why it is independent: every cam engine (the drop-cutter oracle, the exact inverse offset, the
// mesh sampler, the verification sweep) evaluates the same cam::Profile, so a wrong corner-radius
// formula would move all of them together. Here the shape is derived again, differently where it
// can be (the tapered ball's join is found by bisection, not by its closed form; the vee is a
// max of a plane and a cone), and the contact is found by sampling, not by solving for it.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include <Eigen/Core>

#include "gbuf/mesh.h"

namespace ref {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A cutter by its nominal dimensions (mm, radians).
struct Tool {
  enum class Kind { kFlat, kBall, kBull, kVee, kTaperBall } kind = Kind::kFlat;
  double radius = 0;    // R: half the cutting diameter
  double corner = 0;    // bull: corner radius
  double tipFlat = 0;   // vee: radius of the flat tip
  double coneRise = 0;  // vee, tapered ball: height gained per mm of radius on the cone
  double ball = 0;      // ball, tapered ball: radius of the ball tip
  double joinRho = 0, joinT = 0;  // tapered ball: where the ball meets the cone

  // Radii where the surface is not smooth (kinks and joins), for sampling them exactly.
  std::vector<double> Specials() const {
    std::vector<double> s{0.0, radius};
    if (kind == Kind::kBull) s.push_back(radius - corner);
    if (kind == Kind::kVee) s.push_back(tipFlat);
    if (kind == Kind::kTaperBall) s.push_back(joinRho);
    return s;
  }

  // Height of the cutting surface above the tip at radius rho ≤ R.
  double Height(double rho) const {
    switch (kind) {
      case Kind::kFlat: return 0;
      case Kind::kBall: return ball - std::sqrt(std::max(0.0, ball * ball - rho * rho));
      case Kind::kBull: {
        const double d = rho - (radius - corner);  // distance past the flat bottom
        if (d <= 0) return 0;
        return corner - std::sqrt(std::max(0.0, corner * corner - d * d));
      }
      case Kind::kVee: return std::max(0.0, (rho - tipFlat) * coneRise);
      case Kind::kTaperBall:
        if (rho <= joinRho) return ball - std::sqrt(std::max(0.0, ball * ball - rho * rho));
        return joinT + coneRise * (rho - joinRho);
    }
    return kInf;
  }
};

inline Tool Flat(double r) { return {Tool::Kind::kFlat, r}; }
inline Tool Ball(double r) {
  Tool t{Tool::Kind::kBall, r};
  t.ball = r;
  return t;
}
inline Tool Bull(double r, double corner) {
  Tool t{Tool::Kind::kBull, r};
  t.corner = corner;
  return t;
}
// includedDeg: the angle between opposite sides of the cone (90 for a 90° V-bit).
inline Tool Vee(double r, double includedDeg, double tipFlat) {
  Tool t{Tool::Kind::kVee, r};
  t.tipFlat = tipFlat;
  // The side makes half the included angle with the axis: per mm of height it gains
  // tan(half) mm of radius.
  t.coneRise = 1.0 / std::tan(0.5 * includedDeg * std::numbers::pi / 180);
  return t;
}
// halfDeg: the taper per side (angle between side and axis); ballR: radius of the ball tip.
inline Tool TaperBall(double r, double halfDeg, double ballR) {
  Tool t{Tool::Kind::kTaperBall, r};
  t.ball = ballR;
  t.coneRise = 1.0 / std::tan(halfDeg * std::numbers::pi / 180);
  // The cone is tangent to the ball where the ball's slope ρ/√(b² − ρ²) reaches the cone's:
  // found by bisection (the slope grows with ρ), not by the closed form.
  double lo = 0, hi = ballR;
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (lo + hi);
    (mid / std::sqrt(ballR * ballR - mid * mid) < t.coneRise ? lo : hi) = mid;
  }
  t.joinRho = 0.5 * (lo + hi);
  t.joinT = ballR - std::sqrt(ballR * ballR - t.joinRho * t.joinRho);
  return t;
}

// The part as triangles, binned by their XY boxes for the lookups below.
class Part {
 public:
  Part(const gbuf::Mesh& m, double cell) : cell_(cell) {
    for (const auto& t : m.triangles) tris_.push_back({m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]});
    const gbuf::Bbox3 b = m.Bounds();
    x0_ = b.min.x() - cell;
    y0_ = b.min.y() - cell;
    nx_ = static_cast<int>((b.max.x() - x0_) / cell) + 2;
    ny_ = static_cast<int>((b.max.y() - y0_) / cell) + 2;
    bins_.resize(static_cast<size_t>(nx_) * ny_);
    for (size_t k = 0; k < tris_.size(); ++k) {
      const auto& T = tris_[k];
      int i0, i1, j0, j1;
      Cells(std::min({T[0].x(), T[1].x(), T[2].x()}), std::min({T[0].y(), T[1].y(), T[2].y()}),
            std::max({T[0].x(), T[1].x(), T[2].x()}), std::max({T[0].y(), T[1].y(), T[2].y()}), i0, i1, j0, j1);
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) bins_[static_cast<size_t>(j) * nx_ + i].push_back(static_cast<int>(k));
    }
  }

  // The highest point of the part above (x, y) on a non-vertical triangle (−∞ if none).
  // Barycentric coordinates with a 1e-12 slack: a point on a shared edge is in both triangles.
  double TopAt(double x, double y) const {
    const int i = static_cast<int>(std::floor((x - x0_) / cell_)), j = static_cast<int>(std::floor((y - y0_) / cell_));
    if (i < 0 || j < 0 || i >= nx_ || j >= ny_) return -kInf;
    double best = -kInf;
    for (int k : bins_[static_cast<size_t>(j) * nx_ + i]) {
      const auto& T = tris_[k];
      const double ux = T[1].x() - T[0].x(), uy = T[1].y() - T[0].y();
      const double vx = T[2].x() - T[0].x(), vy = T[2].y() - T[0].y();
      const double det = ux * vy - uy * vx;
      if (std::abs(det) < 1e-14) continue;  // vertical: its top edge is sampled as an edge
      const double wx = x - T[0].x(), wy = y - T[0].y();
      const double b1 = (wx * vy - wy * vx) / det, b2 = (ux * wy - uy * wx) / det;
      if (b1 < -1e-12 || b2 < -1e-12 || b1 + b2 > 1 + 1e-12) continue;
      best = std::max(best, T[0].z() + b1 * (T[1].z() - T[0].z()) + b2 * (T[2].z() - T[0].z()));
    }
    return best;
  }

  // The triangles whose XY box comes within r of (x, y) (each once).
  std::vector<int> Near(double x, double y, double r) const {
    int i0, i1, j0, j1;
    Cells(x - r, y - r, x + r, y + r, i0, i1, j0, j1);
    std::vector<int> out;
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i)
        for (int k : bins_[static_cast<size_t>(j) * nx_ + i]) out.push_back(k);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  }

  const std::vector<std::array<Eigen::Vector3d, 3>>& triangles() const { return tris_; }

 private:
  void Cells(double bx0, double by0, double bx1, double by1, int& i0, int& i1, int& j0, int& j1) const {
    i0 = std::clamp(static_cast<int>(std::floor((bx0 - x0_) / cell_)), 0, nx_ - 1);
    i1 = std::clamp(static_cast<int>(std::floor((bx1 - x0_) / cell_)), 0, nx_ - 1);
    j0 = std::clamp(static_cast<int>(std::floor((by0 - y0_) / cell_)), 0, ny_ - 1);
    j1 = std::clamp(static_cast<int>(std::floor((by1 - y0_) / cell_)), 0, ny_ - 1);
  }

  double cell_, x0_ = 0, y0_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<std::array<Eigen::Vector3d, 3>> tris_;
  std::vector<std::vector<int>> bins_;
};

// Parameters u ∈ [0, 1] of the segment a → b (XY) where it comes closest to p, and where its
// distance to p crosses each radius in `radii`: the places where the tool's height along the
// segment is not smooth. `u0`, `u1` receive the piece within the largest radius (u0 > u1: none).
inline std::vector<double> SpecialParams(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double px, double py,
                                         const std::vector<double>& radii, double& u0, double& u1) {
  std::vector<double> us;
  u0 = 1;
  u1 = 0;
  const double dx = b.x() - a.x(), dy = b.y() - a.y(), fx = a.x() - px, fy = a.y() - py;
  const double A = dx * dx + dy * dy;
  if (A < 1e-24) return us;  // vertical: only its ends matter
  const double B = 2 * (fx * dx + fy * dy), C0 = fx * fx + fy * fy;
  us.push_back(std::clamp(-B / (2 * A), 0.0, 1.0));
  const double rMax = *std::max_element(radii.begin(), radii.end());
  for (double rho : radii) {
    const double disc = B * B - 4 * A * (C0 - rho * rho);
    if (disc < 0) continue;
    const double r1 = (-B - std::sqrt(disc)) / (2 * A), r2 = (-B + std::sqrt(disc)) / (2 * A);
    for (double u : {r1, r2})
      if (u >= 0 && u <= 1) us.push_back(u);
    if (rho == rMax) {
      u0 = std::max(0.0, r1);
      u1 = std::min(1.0, r2);
    }
  }
  return us;
}

// A point at distance rho from the axis is on the tool when rho ≤ R, allowing the rounding of
// a rim point computed from the circle's equation (1e-12 relative).
inline bool OnTool(const Tool& t, double& rho) {
  if (rho > t.radius * (1 + 1e-12)) return false;
  rho = std::min(rho, t.radius);
  return true;
}

struct Sampling {
  int rings = 160;    // radii between the special radii
  int spokes = 720;   // directions
  int edgeSamples = 600;  // per edge piece within reach
};

// Drop-cutter by sampling: the tool at tip height h above (px, py) occupies
// {z ≥ h + t(|q − p|), |q − p| ≤ R}, so every point q of the part within R gives a height the tip
// cannot go below: z(q) − t(|q − p|). The answer is the largest over
//   * the tool's surface points (rings × spokes, the special radii included) dropped onto the
//     triangles (facet contacts),
//   * points along every edge within reach (its piece inside the disc, with the piece's ends, the
//     point closest to p and the crossings of the special radii),
//   * every vertex within reach,
// and the floor. Each candidate is a real contact, so the result is never above the true CL
// (exactly, up to rounding); it approaches it from below as the sampling refines.
inline double DropCutter(const Tool& tool, const Part& part, double px, double py, double floorZ,
                         const Sampling& s = {}) {
  const double R = tool.radius;
  double best = floorZ;
  // Facets: the tool's surface points onto the triangles.
  std::vector<double> radii;
  std::vector<double> sp = tool.Specials();
  std::sort(sp.begin(), sp.end());
  for (size_t k = 0; k + 1 < sp.size(); ++k) {
    const int n = std::max(2, static_cast<int>(std::ceil(s.rings * (sp[k + 1] - sp[k]) / R)));
    for (int i = 0; i < n; ++i) radii.push_back(sp[k] + (sp[k + 1] - sp[k]) * i / n);
  }
  radii.push_back(R);
  double bestRho = -1, bestTh = 0;
  for (double rho : radii) {
    const double t = tool.Height(rho);
    const int spokes = rho == 0 ? 1 : s.spokes;
    for (int j = 0; j < spokes; ++j) {
      const double th = 2 * std::numbers::pi * j / spokes;
      const double z = part.TopAt(px + rho * std::cos(th), py + rho * std::sin(th));
      if (z > -kInf && z - t > best) {
        best = z - t;
        bestRho = rho;
        bestTh = th;
      }
    }
  }
  // Refinement around the best tool point: two levels of 21 × 21 samples, each a tenth of the
  // step before (still only real contacts: the result stays a lower bound).
  if (bestRho >= 0) {
    double dr = R / s.rings, dth = 2 * std::numbers::pi / s.spokes;
    for (int level = 0; level < 2; ++level) {
      const double r0 = bestRho, th0 = bestTh;
      for (int a = -10; a <= 10; ++a)
        for (int b = -10; b <= 10; ++b) {
          const double rho = std::clamp(r0 + a * dr / 10, 0.0, R), th = th0 + b * dth / 10;
          const double z = part.TopAt(px + rho * std::cos(th), py + rho * std::sin(th));
          if (z > -kInf && z - tool.Height(rho) > best) {
            best = z - tool.Height(rho);
            bestRho = rho;
            bestTh = th;
          }
        }
      dr /= 10;
      dth /= 10;
    }
  }
  // Edges and vertices.
  auto value = [&](const Eigen::Vector3d& q) {
    double rho = std::hypot(q.x() - px, q.y() - py);
    return OnTool(tool, rho) ? q.z() - tool.Height(rho) : -kInf;
  };
  for (int k : part.Near(px, py, R)) {
    const auto& T = part.triangles()[k];
    for (int e = 0; e < 3; ++e) {
      const Eigen::Vector3d a = T[e], b = T[(e + 1) % 3];
      best = std::max(best, value(a));
      double u0, u1;
      std::vector<double> us = SpecialParams(a, b, px, py, sp, u0, u1);
      if (u0 > u1) continue;
      for (int i = 0; i <= s.edgeSamples; ++i) us.push_back(u0 + (u1 - u0) * i / s.edgeSamples);
      double bu = -1, bv = -kInf;
      for (double u : us) {
        const double v = value(a + u * (b - a));
        if (v > bv) bv = v, bu = u;
      }
      // Refine around this edge's best sample, two levels of a tenth.
      double du = (u1 - u0) / s.edgeSamples;
      for (int level = 0; level < 2 && bu >= 0; ++level) {
        const double c = bu;
        for (int i = -10; i <= 10; ++i) {
          const double u = std::clamp(c + i * du / 10, u0, u1);
          const double v = value(a + u * (b - a));
          if (v > bv) bv = v, bu = u;
        }
        du /= 10;
      }
      best = std::max(best, bv);
    }
  }
  return best;
}

// The swept tool's lowest point above (px, py) for a straight move a → b of the tip, by stamping
// the tool at `stamps` + 1 evenly spaced positions of the piece in reach, at the special places
// (closest approach, crossings of the kink radii and the rim) and around the lowest stamp: never
// below the exact envelope (each stamp is a real position of the tool).
inline double SweptLowest(const Tool& tool, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double px,
                          double py, int stamps) {
  double best = kInf;
  auto stamp = [&](double u) {
    const Eigen::Vector3d c = a + u * (b - a);
    double rho = std::hypot(px - c.x(), py - c.y());
    const double v = OnTool(tool, rho) ? c.z() + tool.Height(rho) : kInf;
    best = std::min(best, v);
    return v;
  };
  // The special places (closest approach, crossings of the kink radii and the rim), then even
  // stamps over the piece in reach, then two levels of refinement around the lowest.
  double u0, u1;
  std::vector<double> us = SpecialParams(a, b, px, py, tool.Specials(), u0, u1);
  if (us.empty()) {  // a vertical move: its lowest stamp is its lower end
    stamp(0);
    stamp(1);
    return best;
  }
  if (u0 > u1) return best;
  for (int i = 0; i <= stamps; ++i) us.push_back(u0 + (u1 - u0) * i / stamps);
  double bu = -1, bv = kInf;
  for (double u : us) {
    const double v = stamp(u);
    if (v < bv) bv = v, bu = u;
  }
  double du = (u1 - u0) / stamps;
  for (int level = 0; level < 2 && bu >= 0; ++level) {
    const double c = bu;
    for (int i = -10; i <= 10; ++i) {
      const double u = std::clamp(c + i * du / 10, u0, u1);
      const double v = stamp(u);
      if (v < bv) bv = v, bu = u;
    }
    du /= 10;
  }
  return best;
}

}  // namespace ref

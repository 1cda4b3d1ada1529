#include "cam/mesh_sampler.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "cam/drop_cutter.h"
#include "gbuf/grid.h"

namespace cam {

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPhi = 0.6180339887498949;  // (√5 − 1) / 2

// Distance between two axis-aligned boxes (0 when they overlap).
double BoxDistance(double ax0, double ay0, double ax1, double ay1, double bx0, double by0, double bx1,
                   double by1) {
  const double dx = std::max({0.0, bx0 - ax1, ax0 - bx1});
  const double dy = std::max({0.0, by0 - ay1, ay0 - by1});
  return std::hypot(dx, dy);
}

// {s : lo ≤ α s + β ≤ hi} intersected into [s0, s1].
void Slab(double alpha, double beta, double lo, double hi, double& s0, double& s1) {
  if (alpha == 0) {
    if (beta < lo || beta > hi) s0 = kInf, s1 = -kInf;
    return;
  }
  double u = (lo - beta) / alpha, v = (hi - beta) / alpha;
  if (u > v) std::swap(u, v);
  s0 = std::max(s0, u);
  s1 = std::min(s1, v);
}

// The parameter interval where A + s·D comes within R of triangle abc (XY), as the union of the
// pieces of the triangle grown by a disc: the triangle, each edge's strip, each vertex's disc.
// Empty (s0 > s1) when it never does.
void ReachInterval(const Vector2d& A, const Vector2d& D, const Vector3d* v[3], double R, double& s0,
                   double& s1) {
  s0 = kInf;
  s1 = -kInf;
  auto unite = [&](double a, double b) {
    if (a <= b) {
      s0 = std::min(s0, a);
      s1 = std::max(s1, b);
    }
  };
  const double dd = D.squaredNorm();
  // Discs.
  for (int k = 0; k < 3; ++k) {
    const Vector2d w = A - Vector2d(v[k]->x(), v[k]->y());
    const double b = D.dot(w), c = w.squaredNorm() - R * R;
    const double disc = b * b - dd * c;
    if (disc < 0) continue;
    const double r = std::sqrt(disc);
    unite((-b - r) / dd, (-b + r) / dd);
  }
  // Edge strips: 0 ≤ u·(P − p) ≤ L, |n·(P − p)| ≤ R.
  double orient = 0;
  for (int k = 0; k < 3; ++k) {
    const Vector2d p(v[k]->x(), v[k]->y()), q(v[(k + 1) % 3]->x(), v[(k + 1) % 3]->y());
    const Vector2d e = q - p;
    const double L = e.norm();
    if (!(L > 0)) continue;
    const Vector2d u = e / L, n(-u.y(), u.x());
    double a = -kInf, b = kInf;
    Slab(u.dot(D), u.dot(A - p), 0, L, a, b);
    Slab(n.dot(D), n.dot(A - p), -R, R, a, b);
    unite(a, b);
    orient += p.x() * q.y() - p.y() * q.x();
  }
  // The triangle: on the inner side of every edge.
  if (orient != 0) {
    const double sg = orient > 0 ? 1 : -1;
    double a = -kInf, b = kInf;
    for (int k = 0; k < 3; ++k) {
      const Vector2d p(v[k]->x(), v[k]->y()), q(v[(k + 1) % 3]->x(), v[(k + 1) % 3]->y());
      const Vector2d e = q - p;
      // sg · cross(e, P − p) ≥ 0
      const double alpha = sg * (e.x() * D.y() - e.y() * D.x());
      const double beta = sg * (e.x() * (A.y() - p.y()) - e.y() * (A.x() - p.x()));
      Slab(alpha, beta, 0, kInf, a, b);
    }
    unite(a, b);
  }
}

// An upper bound of a concave function on [p0, p3] from its values at p0 < p1 < p2 < p3: outside
// [p1, p2] below the secant through p1, p2; inside it below each outer secant. An end value of −∞
// (out of reach by rounding) only removes its secant.
double ConcaveBound(double p0, double v0, double p1, double v1, double p2, double v2, double p3, double v3) {
  if (!(std::isfinite(v1) && std::isfinite(v2))) return kInf;
  const double m12 = (v2 - v1) / (p2 - p1);
  double U = std::max({v1, v2, v1 + m12 * (p0 - p1), v2 + m12 * (p3 - p2)});
  const bool l = std::isfinite(v0), r = std::isfinite(v3);
  if (!l && !r) return kInf;
  const double m01 = l ? (v1 - v0) / (p1 - p0) : 0, m23 = r ? (v3 - v2) / (p3 - p2) : 0;
  auto inner = [&](double x) {
    return std::min(l ? v1 + m01 * (x - p1) : kInf, r ? v2 + m23 * (x - p2) : kInf);
  };
  U = std::max({U, inner(p1), inner(p2)});
  if (l && r && m01 != m23) {
    const double x = (v2 - m23 * p2 - v1 + m01 * p1) / (m01 - m23);
    if (x > p1 && x < p2) U = std::max(U, inner(x));
  }
  return U;
}

}  // namespace

MeshSampler::MeshSampler(const gbuf::Mesh& mesh, Profile prof, double floorZ)
    : mesh_(mesh), prof_(std::move(prof)), floor_(floorZ) {
  const gbuf::Bbox3 bb = mesh.Bounds();
  if (bb.empty) return;
  tris_.reserve(mesh.triangles.size());
  for (int t = 0; t < static_cast<int>(mesh.triangles.size()); ++t) {
    const Vector3d &a = mesh.v(t, 0), &b = mesh.v(t, 1), &c = mesh.v(t, 2);
    tris_.push_back({a, b, c, std::min({a.x(), b.x(), c.x()}), std::min({a.y(), b.y(), c.y()}),
                     std::max({a.x(), b.x(), c.x()}), std::max({a.y(), b.y(), c.y()}),
                     std::max({a.z(), b.z(), c.z()})});
  }
  // Cells of half the tool radius, capped so the table stays small; in each, the highest first.
  bins_.Build(mesh, 0.5 * prof_.radius(), 1024);
  for (size_t c = 0; c + 1 < bins_.start.size(); ++c)
    std::sort(bins_.items.begin() + bins_.start[c], bins_.items.begin() + bins_.start[c + 1], [&](int32_t p, int32_t q) {
      return tris_[static_cast<size_t>(p)].zmax > tris_[static_cast<size_t>(q)].zmax;
    });
}

double MeshSampler::At(double x, double y) const {
  double best = floor_;
  const double R = prof_.radius();
  // A point beyond the bins by more than R (or NaN) touches nothing.
  if (bins_.empty() || !bins_.Meets(x, y, x, y, R)) return best;
  const double tip = prof_.TipHeight();
  int i0, i1, j0, j1;
  bins_.Range(x, y, x, y, R, i0, i1, j0, j1);
  auto scan = [&](size_t cell) {
    for (int32_t k = bins_.start[cell]; k < bins_.start[cell + 1]; ++k) {
      const Tri& t = tris_[static_cast<size_t>(bins_.items[static_cast<size_t>(k)])];
      if (t.zmax - tip <= best) break;  // the rest of the cell is lower still
      const double d = BoxDistance(x, y, x, y, t.x0, t.y0, t.x1, t.y1);
      if (d > R || t.zmax - prof_.Height(d) <= best) continue;
      best = std::max(best, DropOnTriangle(prof_, x, y, t.a, t.b, t.c).z);
    }
  };
  // The cell under the point first: its contacts are the likely highest, so the bound prunes the
  // rest early.
  const int ic = gbuf::ClampIndex((x - bins_.x0) / bins_.cell, i0, i1), jc = gbuf::ClampIndex((y - bins_.y0) / bins_.cell, j0, j1);
  scan(bins_.Index(ic, jc));
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      if (i != ic || j != jc) scan(bins_.Index(i, j));
  return best;
}

double MeshSampler::TriangleGouge(const Tri& t, const Vector3d& a, const Vector3d& b, double best) const {
  const Vector2d A(a.x(), a.y()), D(b.x() - a.x(), b.y() - a.y());
  const double dz = b.z() - a.z();
  auto g = [&](double s) {
    return DropOnTriangle(prof_, A.x() + s * D.x(), A.y() + s * D.y(), t.a, t.b, t.c).z - (a.z() + s * dz);
  };
  if (!(D.squaredNorm() > 0)) return std::max(best, DropOnTriangle(prof_, a.x(), a.y(), t.a, t.b, t.c).z - std::min(a.z(), b.z()));
  const Vector3d* v[3] = {&t.a, &t.b, &t.c};
  double lo, hi;
  ReachInterval(A, D, v, prof_.radius(), lo, hi);
  lo = std::max(lo, 0.0);
  hi = std::min(hi, 1.0);
  if (!(lo <= hi)) return best;
  double glo = g(lo), ghi = g(hi);
  best = std::max({best, glo, ghi});
  // Stop once the bracket is below a nanometre along the move.
  const double minWidth = 1e-9 / std::sqrt(D.squaredNorm() + dz * dz);
  if (hi - lo <= minWidth) return best;
  double x1 = hi - kPhi * (hi - lo), x2 = lo + kPhi * (hi - lo);
  double g1 = g(x1), g2 = g(x2);
  for (int it = 0; it < 100; ++it) {
    best = std::max({best, g1, g2});
    if (ConcaveBound(lo, glo, x1, g1, x2, g2, hi, ghi) <= best + kGougeTolMm) break;
    if (hi - lo <= minWidth) break;
    if (g1 < g2) {
      lo = x1;
      glo = g1;
      x1 = x2;
      g1 = g2;
      x2 = lo + kPhi * (hi - lo);
      g2 = g(x2);
    } else {
      hi = x2;
      ghi = g2;
      x2 = x1;
      g2 = g1;
      x1 = hi - kPhi * (hi - lo);
      g1 = g(x1);
    }
  }
  return best;
}

std::vector<std::pair<double, int32_t>>& MeshSampler::Candidates(const Vector3d& a, const Vector3d& b, double over) const {
  thread_local std::vector<std::pair<double, int32_t>> cand;
  cand.clear();
  const double R = prof_.radius();
  const double x0 = std::min(a.x(), b.x()), x1 = std::max(a.x(), b.x());
  const double y0 = std::min(a.y(), b.y()), y1 = std::max(a.y(), b.y());
  const double zlo = std::min(a.z(), b.z());
  if (bins_.empty() || !bins_.Meets(x0, y0, x1, y1, R)) return cand;
  const double tip = prof_.TipHeight();
  int i0, i1, j0, j1;
  bins_.Range(x0, y0, x1, y1, R, i0, i1, j0, j1);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const size_t cell = bins_.Index(i, j);
      for (int32_t k = bins_.start[cell]; k < bins_.start[cell + 1]; ++k) {
        const int32_t idx = bins_.items[static_cast<size_t>(k)];
        const Tri& t = tris_[static_cast<size_t>(idx)];
        if (t.zmax - tip - zlo <= over) break;  // the rest of the cell is lower still
        const double d = BoxDistance(x0, y0, x1, y1, t.x0, t.y0, t.x1, t.y1);
        if (d > R) continue;
        const double U = t.zmax - prof_.Height(d) - zlo;
        if (U > over) cand.emplace_back(U, idx);
      }
    }
  std::sort(cand.begin(), cand.end(), [](const auto& p, const auto& q) {
    return p.first != q.first ? p.first > q.first : p.second < q.second;
  });
  return cand;
}

bool MeshSampler::TriangleExceeds(const Tri& t, const Vector3d& a, const Vector3d& b, double tol) const {
  const Vector2d A(a.x(), a.y()), D(b.x() - a.x(), b.y() - a.y());
  const double dz = b.z() - a.z();
  auto g = [&](double s) {
    return DropOnTriangle(prof_, A.x() + s * D.x(), A.y() + s * D.y(), t.a, t.b, t.c).z - (a.z() + s * dz);
  };
  if (!(D.squaredNorm() > 0)) return DropOnTriangle(prof_, a.x(), a.y(), t.a, t.b, t.c).z - std::min(a.z(), b.z()) > tol;
  const Vector3d* v[3] = {&t.a, &t.b, &t.c};
  double lo, hi;
  ReachInterval(A, D, v, prof_.radius(), lo, hi);
  lo = std::max(lo, 0.0);
  hi = std::min(hi, 1.0);
  if (!(lo <= hi)) return false;
  double r = 0, tc = 0;
  if (lo == 0 && hi == 1 && prof_.IsAxisArc(&r, &tc)) {
    // A ball in reach all along: the cut g(s) is concave, and the tool's drop on the triangle is
    // differentiable where its contact (unique: t is strictly convex) lies inside the rim, with
    // gradient −t'(ρ)·(p − q)/ρ, t'(ρ) = ρ/√(r² − ρ²). The tangents of g at both ends bound it
    // from above; when their meeting is under tol the triangle is cleared with two drops.
    const DropResult d0 = DropOnTriangle(prof_, a.x(), a.y(), t.a, t.b, t.c);
    const DropResult d1 = DropOnTriangle(prof_, b.x(), b.y(), t.a, t.b, t.c);
    const double g0 = d0.z - a.z(), g1 = d1.z - b.z();
    if (g0 > tol || g1 > tol) return true;
    auto slope = [&](const DropResult& d, double px, double py, double& out) {
      const double ex = px - d.cx, ey = py - d.cy, rho2 = ex * ex + ey * ey;
      if (!(rho2 < r * r * (1 - 1e-6))) return false;  // at the rim: no tangent
      const double k = 1 / std::sqrt(r * r - rho2);   // t'(ρ)/ρ
      out = -k * (ex * D.x() + ey * D.y()) - dz;       // dg/ds: the drop's rise minus the chord's
      return true;
    };
    double s0, s1;
    if (std::isfinite(g0) && std::isfinite(g1) && slope(d0, a.x(), a.y(), s0) && slope(d1, b.x(), b.y(), s1)) {
      // max over s ∈ [0, 1] of min(g0 + s0·s, g1 + s1·(s − 1)); a margin of 1e-9 mm for rounding.
      double bound;
      if (s0 <= 0) bound = g0;
      else if (s1 >= 0) bound = g1;
      else {
        const double x = std::clamp((g1 - s1 - g0) / (s0 - s1), 0.0, 1.0);
        bound = g0 + s0 * x;
      }
      if (bound + 1e-9 <= tol) return false;
    }
  }
  double glo = g(lo), ghi = g(hi);
  if (glo > tol || ghi > tol) return true;
  // As TriangleGouge, down to the same nanometre bracket; cleared as soon as the concave bound
  // of the cut is under tol.
  const double minWidth = 1e-9 / std::sqrt(D.squaredNorm() + dz * dz);
  if (hi - lo <= minWidth) return false;
  double x1 = hi - kPhi * (hi - lo), x2 = lo + kPhi * (hi - lo);
  double g1 = g(x1), g2 = g(x2);
  for (int it = 0; it < 100; ++it) {
    if (g1 > tol || g2 > tol) return true;
    if (ConcaveBound(lo, glo, x1, g1, x2, g2, hi, ghi) <= tol) return false;
    if (hi - lo <= minWidth) break;
    if (g1 < g2) {
      lo = x1;
      glo = g1;
      x1 = x2;
      g1 = g2;
      x2 = lo + kPhi * (hi - lo);
      g2 = g(x2);
    } else {
      hi = x2;
      ghi = g2;
      x2 = x1;
      g2 = g1;
      x1 = hi - kPhi * (hi - lo);
      g1 = g(x1);
    }
  }
  return false;  // converged with every value found at most tol (as ChordGouge's best ≤ tol)
}

bool MeshSampler::ChordWithin(const Vector3d& a, const Vector3d& b, double tolMm) const {
  int32_t last = -1;
  for (const auto& [U, idx] : Candidates(a, b, tolMm)) {
    (void)U;
    if (idx == last) continue;  // the same triangle from another cell
    last = idx;
    if (TriangleExceeds(tris_[static_cast<size_t>(idx)], a, b, tolMm)) return false;
  }
  return true;
}

double MeshSampler::ChordGouge(const Vector3d& a, const Vector3d& b) const {
  double best = 0;
  int32_t last = -1;
  for (const auto& [U, idx] : Candidates(a, b, 0)) {
    if (U <= best + kGougeTolMm) break;
    if (idx == last) continue;  // the same triangle from another cell
    last = idx;
    best = TriangleGouge(tris_[static_cast<size_t>(idx)], a, b, best);
  }
  return best;
}

}  // namespace cam

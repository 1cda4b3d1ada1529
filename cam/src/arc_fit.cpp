#include "cam/arc_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cam {

using toolpath::Arc;
using toolpath::Feed;
using toolpath::FromPlane;
using toolpath::Move;
using toolpath::Plane;
using toolpath::PlaneCoords;
using toolpath::Point3;
using toolpath::ToPlane;

namespace {

using V2 = Eigen::Vector2d;

constexpr double kInf = std::numeric_limits<double>::infinity();
// A point leaves the plane, or a step is vertical or of zero length, at this distance (the
// header's 1e-9 mm: SamplePass writes verticals and the pass's constant coordinate exactly).
constexpr double kPlaneTolMm = 1e-9;
// Rounding slack of "on or above" and "at most tol": arcs are evaluated in double from values of
// a few hundred mm (radii up to 1e4 mm: ~1e-12 mm), so 1e-9 mm leaves a wide margin and is the
// slack SimplifyOneSided allows — far below any machining tolerance.
constexpr double kSlackMm = 1e-9;

double Cross(const V2& a, const V2& b) { return a.x() * b.y() - a.y() * b.x(); }

// Bulge b = tan(sweep / 4) of the arc from 0 through p to c, signed: > 0 counter-clockwise (the
// arc bulges to the right of the chord 0 → c), < 0 clockwise. Circles through 0 and c are nested
// on each side of the chord, so a point moved to the right raises the bulge of the circle through
// it. The turning angle φ at p is half the sweep, and tan(φ/2) = sin φ / (1 + cos φ).
double Bulge(const V2& p, const V2& c) {
  const V2 w = c - p;
  const double den = p.norm() * w.norm() + p.dot(w);
  return den > 0 ? Cross(p, w) / den : std::numeric_limits<double>::quiet_NaN();
}

// The circle through 0 and c with bulge b ≠ 0: centre on the perpendicular bisector (so both
// radii agree to rounding), the arc's middle point, the radius.
struct Circle {
  V2 centre = V2::Zero(), mid = V2::Zero();
  double r = 0;
};
Circle CircleOf(const V2& c, double b) {
  const double len = c.norm(), h = 0.5 * len;
  const V2 d = c / len, right(d.y(), -d.x()), m = 0.5 * c;
  // Centre at offset t along `right`: r = |b·h − t| and r² = h² + t² give t = h(b² − 1)/(2b).
  return {m + right * (h * (b * b - 1) / (2 * b)), m + right * (b * h), h * (1 + b * b) / (2 * std::fabs(b))};
}

// Smallest |b| with radius ≤ maxR and largest with radius ≥ minR, for half chord h; r(b) =
// h(1 + b²)/(2|b|) falls as |b| rises to 1 (a half circle). The root is written in the stable
// form h / (R + √(R² − h²)).
double BulgeForRadius(double h, double radius) { return h / (radius + std::sqrt(radius * radius - h * h)); }

struct Fit {
  enum Kind { kNone, kLine, kArc } kind = kNone;
  Circle circle;  // local coordinates relative to the span's first point
  double dev = 0;
};

// A maximal run of fittable points, in local 2-D coordinates: XY as (u, v); one-sided planes as
// (σ·s, z) with s the horizontal in-plane coordinate and σ its direction, so the run goes to +x
// and "above" is +y.
class RunFitter {
 public:
  RunFitter(const std::vector<Eigen::Vector3d>& pts, size_t r0, size_t r1, Plane plane, const ArcFitOptions& opt,
            double feed)
      : pts_(pts), r0_(r0), plane_(plane), opt_(opt), feed_(feed), oneSided_(plane != Plane::kXY) {
    const PlaneCoords a = Coords(r0), b = Coords(r0 + 1);
    sigma_ = Horizontal(b) > Horizontal(a) ? 1 : -1;
    loc_.reserve(r1 - r0 + 1);
    for (size_t k = r0; k <= r1; ++k) loc_.push_back(Local(Coords(k)));
  }

  // The moves for points r0 + 1 .. r1.
  void Emit(std::vector<Move>& out, ArcFitStats& st) {
    const size_t n = loc_.size() - 1;  // last local index
    const size_t minSpan = static_cast<size_t>(std::max(2, opt_.minPoints - 1));
    size_t i = 0;
    while (i < n) {
      Fit best;
      size_t good = 0;
      auto feasible = [&](size_t j) {
        Fit f = Try(i, j);
        const bool ok = f.kind == Fit::kLine || (f.kind == Fit::kArc && j - i >= minSpan);
        if (ok) {
          best = f;
          good = j;
        }
        return ok;
      };
      if (n - i < 2 || !feasible(std::min(n, i + minSpan))) {
        out.push_back(FeedTo(i + 1));
        ++i;
        continue;
      }
      // Exponential search for an infeasible end, then binary search between (feasibility is not
      // monotone in the end, so this finds a long span, not always the longest).
      size_t bad = 0, step = 1;
      while (good < n) {
        const size_t next = std::min(n, good + step);
        if (!feasible(next)) {
          bad = next;
          break;
        }
        step *= 2;
      }
      while (bad > good + 1) {
        const size_t mid = good + (bad - good) / 2;
        if (!feasible(mid)) bad = mid;
      }
      if (best.kind == Fit::kLine) {
        out.push_back(FeedTo(good));
        ++st.lines;
      } else {
        out.push_back(MakeArc(i, good, best.circle));
        ++st.arcs;
      }
      st.maxDeviationMm = std::max(st.maxDeviationMm, best.dev);
      i = good;
    }
  }

 private:
  PlaneCoords Coords(size_t k) const {
    const Eigen::Vector3d& p = pts_[k];
    return ToPlane(Point3{p.x(), p.y(), p.z()}, plane_);
  }
  // XZ: (u, v) = (z, x), the pass runs along x = v. YZ: (u, v) = (y, z), along y = u.
  double Horizontal(const PlaneCoords& c) const { return plane_ == Plane::kXZ ? c.v : c.u; }
  V2 Local(const PlaneCoords& c) const {
    switch (plane_) {
      case Plane::kXY: return {c.u, c.v};
      case Plane::kXZ: return {sigma_ * c.v, c.u};
      case Plane::kYZ: return {sigma_ * c.u, c.v};
    }
    return {c.u, c.v};
  }
  V2 PlaneUv(const V2& l) const {
    switch (plane_) {
      case Plane::kXY: return l;
      case Plane::kXZ: return {l.y(), sigma_ * l.x()};
      case Plane::kYZ: return {sigma_ * l.x(), l.y()};
    }
    return l;
  }

  Move FeedTo(size_t k) const {
    const Eigen::Vector3d& p = pts_[r0_ + k];
    return Feed{{p.x(), p.y(), p.z()}, feed_};
  }

  Arc MakeArc(size_t i, size_t j, const Circle& c) const {
    const V2 a = PlaneUv(loc_[i]), mid = PlaneUv(loc_[i] + c.mid), b = PlaneUv(loc_[j]),
             centre = PlaneUv(loc_[i] + c.centre);
    const Eigen::Vector3d& to = pts_[r0_ + j];
    Arc arc;
    arc.to = {to.x(), to.y(), to.z()};
    arc.center = FromPlane(centre.x(), centre.y(), Coords(i + r0_).w, plane_);
    arc.plane = plane_;
    // Traversed a → mid → b: the triangle's orientation is the arc's (any sweep < 360°).
    arc.clockwise = Cross(mid - a, b - mid) < 0;
    arc.feedMmPerMin = feed_;
    return arc;
  }
  Fit Try(size_t i, size_t j) const { return oneSided_ ? TryOneSided(i, j) : TryXY(i, j); }

  // Radius limits as a bulge range for half chord h: [lo, hi] on |b|; false if none.
  bool BulgeLimits(double h, double* lo, double* hi) const {
    if (opt_.maxRadiusMm < h) return false;
    *lo = BulgeForRadius(h, opt_.maxRadiusMm);
    *hi = opt_.minRadiusMm > h ? BulgeForRadius(h, opt_.minRadiusMm) : 1.0;
    return *lo <= *hi;
  }

  // One-sided: bulge bounds from the points (b ≤ b(P): on or above P; b ≥ b(P + tol·y): at most
  // tol above it), the line if it passes, else the best arc, checked exactly.
  Fit TryOneSided(size_t i, size_t j) const {
    const V2 a = loc_[i], c = loc_[j] - a;
    const double tol = opt_.tolMm;
    double bLo = -kInf, bHi = kInf, lineMin = kInf, lineMax = -kInf;
    const double slope = c.y() / c.x();
    for (size_t k = i + 1; k < j; ++k) {
      const V2 p = loc_[k] - a;
      const double gap = slope * p.x() - p.y();  // chord above the point
      lineMin = std::min(lineMin, gap);
      lineMax = std::max(lineMax, gap);
      bHi = std::min(bHi, Bulge(p, c));
      bLo = std::max(bLo, Bulge(p + V2(0, tol), c));
      if (!(bLo <= bHi) && !(lineMin >= -kSlackMm && lineMax <= tol)) return {};
    }
    Fit f;
    if (lineMin >= -kSlackMm && lineMax <= tol) {
      if (!opt_.mergeLines) return {};
      f.kind = Fit::kLine;
      f.dev = std::max(0.0, lineMax);
      return f;
    }
    if (!(bLo <= bHi) || (bLo <= 0 && bHi >= 0)) return {};
    double rLo = 0, rHi = 0;
    if (!BulgeLimits(0.5 * c.norm(), &rLo, &rHi)) return {};
    const bool hill = bHi < 0;
    // Hill: the lowest arc above all points (b = bHi), raised to the largest radius allowed.
    // Valley: the highest arc within tol (b = bLo), likewise lowered.
    double b = hill ? std::min(bHi, -rLo) : std::max(bLo, rLo);
    if (b < bLo || b > bHi || std::fabs(b) > rHi) return {};
    f.circle = CircleOf(c, b);
    const V2& o = f.circle.centre;
    const double r = f.circle.r, sg = hill ? 1 : -1;
    // A graph over the pass: both ends on the arc's half of the circle (above the centre for a
    // hill, below for a valley), so no tangent inside the span is vertical.
    if (!(sg * (0 - o.y()) > 0 && sg * (c.y() - o.y()) > 0)) return {};
    auto arcAt = [&](double x) {
      const double dx = x - o.x();
      return o.y() + sg * std::sqrt(std::max(0.0, r * r - dx * dx));
    };
    double dMin = 0, dMax = 0;
    for (size_t k = i; k < j; ++k) {
      const V2 p0 = loc_[k] - a, p1 = loc_[k + 1] - a;
      if (k > i) {
        const double d = arcAt(p0.x()) - p0.y();
        dMin = std::min(dMin, d);
        dMax = std::max(dMax, d);
      }
      // arc − segment is concave on a hill (its maximum inside), convex on a valley (its minimum
      // inside): the extremum is where the arc's slope is the segment's, at the point of the
      // circle whose normal is the segment's normal.
      const double m = (p1.y() - p0.y()) / (p1.x() - p0.x()), q = 1 / std::sqrt(1 + m * m);
      const V2 e = o + sg * r * V2(-m * q, q);
      if (e.x() > p0.x() && e.x() < p1.x()) {
        const double d = e.y() - (p0.y() + m * (e.x() - p0.x()));
        dMin = std::min(dMin, d);
        dMax = std::max(dMax, d);
      }
    }
    if (dMin < -kSlackMm || dMax > tol + kSlackMm) return {};
    f.kind = Fit::kArc;
    f.dev = dMax;
    return f;
  }

  // XY: bulge bounds from each point moved by ±tol along its radius from the circle through the
  // ends and the middle point; the middle of the range; checked exactly, then `accept`.
  Fit TryXY(size_t i, size_t j) const {
    const V2 a = loc_[i], c = loc_[j] - a;
    const double len = c.norm(), tol = opt_.tolMm;
    if (!(len > kPlaneTolMm)) return {};
    const V2 right(c.y() / len, -c.x() / len);
    const double bMid = Bulge(loc_[(i + j) / 2] - a, c);
    if (!std::isfinite(bMid)) return {};
    const bool straight = std::fabs(bMid) < 1e-12;
    const V2 refCentre = straight ? V2::Zero() : CircleOf(c, bMid).centre;
    double bLo = -kInf, bHi = kInf;
    for (size_t k = i + 1; k < j; ++k) {
      const V2 p = loc_[k] - a;
      V2 rho = straight ? right : V2(p - refCentre);
      if (!straight) rho.normalize();
      if (rho.dot(right) < 0) rho = -rho;
      const double lo = Bulge(p - tol * rho, c), hi = Bulge(p + tol * rho, c);
      if (!std::isfinite(lo) || !std::isfinite(hi)) return {};
      bLo = std::max(bLo, std::min(lo, hi));
      bHi = std::min(bHi, std::max(lo, hi));
      if (!(bLo <= bHi)) return {};
    }
    double rLo = 0, rHi = 0;
    if (!BulgeLimits(0.5 * len, &rLo, &rHi)) return {};
    double b = 0.5 * (bLo + bHi);
    const double sign = b != 0 ? (b > 0 ? 1 : -1) : (bMid >= 0 ? 1 : -1);
    b = sign * std::clamp(std::fabs(b), rLo, rHi);
    if (b < bLo || b > bHi) return {};
    Fit f;
    f.circle = CircleOf(c, b);
    const V2& o = f.circle.centre;
    const double r = f.circle.r;
    // Radial deviation at the points; inside, the segment's closest approach to the centre (its
    // distance from the centre is convex, so outward it is largest at the points); the points'
    // angles advance in the arc's direction and add up to its sweep, so the chain covers the
    // arc once and every arc point is within tol of the chain too.
    const double sweep = 4 * std::atan(std::fabs(b)), dir = b > 0 ? 1 : -1;
    double turned = 0, dev = 0;
    for (size_t k = i; k < j; ++k) {
      const V2 p0 = loc_[k] - a - o, p1 = loc_[k + 1] - a - o, s = p1 - p0;
      const double step = dir * std::atan2(Cross(p0, p1), p0.dot(p1));
      if (!(step > 0)) return {};
      turned += step;
      if (k > i) dev = std::max(dev, std::fabs(p0.norm() - r));
      const double t = std::clamp(-p0.dot(s) / s.squaredNorm(), 0.0, 1.0);
      dev = std::max(dev, r - (p0 + t * s).norm());
      if (dev > tol + kSlackMm) return {};
    }
    if (std::fabs(turned - sweep) > 1e-9 * (1 + sweep)) return {};
    if (opt_.accept) {
      const Eigen::Vector3d& from = pts_[r0_ + i];
      if (!opt_.accept(Point3{from.x(), from.y(), from.z()}, MakeArc(i, j, f.circle))) return {};
    }
    f.kind = Fit::kArc;
    f.dev = dev;
    return f;
  }

  const std::vector<Eigen::Vector3d>& pts_;
  size_t r0_;
  Plane plane_;
  const ArcFitOptions& opt_;
  double feed_;
  bool oneSided_;
  double sigma_ = 1;
  std::vector<V2> loc_;
};

bool Finite(const Eigen::Vector3d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

bool ValidOptions(const ArcFitOptions& o) {
  return std::isfinite(o.tolMm) && o.tolMm >= 0 && std::isfinite(o.minRadiusMm) && o.minRadiusMm > 0 &&
         std::isfinite(o.maxRadiusMm) && o.maxRadiusMm >= o.minRadiusMm;
}

}  // namespace

std::vector<Move> FitArcs(const std::vector<Eigen::Vector3d>& pts, Plane plane, double feedMmPerMin,
                          const ArcFitOptions& opt, ArcFitStats* stats) {
  std::vector<Move> out;
  ArcFitStats st;
  const size_t n = pts.size();
  st.movesIn = n > 0 ? static_cast<int64_t>(n - 1) : 0;
  out.reserve(n);
  const bool valid = ValidOptions(opt);
  auto coords = [&](size_t k) { return ToPlane(Point3{pts[k].x(), pts[k].y(), pts[k].z()}, plane); };
  auto horizontal = [&](const PlaneCoords& c) { return plane == Plane::kXZ ? c.v : c.u; };
  size_t k = 0;
  while (k + 1 < n) {
    // The run from k: each step stays in k's plane, is not of zero length, and (one-sided) goes
    // the same way along the pass as the first (a vertical or a turn back ends it).
    size_t e = k;
    if (valid && Finite(pts[k])) {
      const PlaneCoords c0 = coords(k);
      double dirSign = 0;
      while (e + 1 < n && Finite(pts[e + 1])) {
        const PlaneCoords p = coords(e), q = coords(e + 1);
        if (std::fabs(q.w - c0.w) > kPlaneTolMm) break;
        if (std::hypot(q.u - p.u, q.v - p.v) <= kPlaneTolMm) break;
        if (plane != Plane::kXY) {
          const double ds = horizontal(q) - horizontal(p);
          if (std::fabs(ds) <= kPlaneTolMm) break;
          const double sgn = ds > 0 ? 1 : -1;
          if (dirSign != 0 && sgn != dirSign) break;
          dirSign = sgn;
        }
        ++e;
      }
    }
    if (e < k + 2) {  // fewer than three points: nothing to replace
      out.push_back(Feed{{pts[k + 1].x(), pts[k + 1].y(), pts[k + 1].z()}, feedMmPerMin});
      ++k;
      continue;
    }
    RunFitter(pts, k, e, plane, opt, feedMmPerMin).Emit(out, st);
    k = e;
  }
  st.movesOut = static_cast<int64_t>(out.size());
  if (stats) *stats = st;
  return out;
}

bool ChainPlane(const std::vector<Eigen::Vector3d>& pts, Plane* plane) {
  for (const auto& p : pts)
    if (!Finite(p)) return false;
  auto same = [&](int axis) {
    for (const auto& p : pts)
      if (std::fabs(p[axis] - pts.front()[axis]) > kPlaneTolMm) return false;
    return true;
  };
  if (pts.size() < 2 || same(1)) {
    *plane = Plane::kXZ;
    return true;
  }
  if (same(0)) {
    *plane = Plane::kYZ;
    return true;
  }
  if (same(2)) {
    *plane = Plane::kXY;
    return true;
  }
  return false;
}

}  // namespace cam

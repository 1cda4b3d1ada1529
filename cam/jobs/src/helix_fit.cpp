#include "jobs/helix_fit.h"

#include <cmath>
#include <numbers>
#include <vector>

namespace jobs {

namespace {

using toolpath::Point3;

constexpr double kOnCircleMm = 1e-6;

struct Circle {
  double cx = 0, cy = 0, r = 0;
  bool ok = false;
};

// The circle through three points in XY.
Circle Through(const Point3& a, const Point3& b, const Point3& c) {
  const double d = 2 * (a.x * (b.y - c.y) + b.x * (c.y - a.y) + c.x * (a.y - b.y));
  Circle k;
  if (std::fabs(d) < 1e-12) return k;
  const double a2 = a.x * a.x + a.y * a.y, b2 = b.x * b.x + b.y * b.y, c2 = c.x * c.x + c.y * c.y;
  k.cx = (a2 * (b.y - c.y) + b2 * (c.y - a.y) + c2 * (a.y - b.y)) / d;
  k.cy = (a2 * (c.x - b.x) + b2 * (a.x - c.x) + c2 * (b.x - a.x)) / d;
  k.r = std::hypot(a.x - k.cx, a.y - k.cy);
  k.ok = std::isfinite(k.r) && k.r > 0;
  return k;
}

// Signed angle from p to q about the centre.
double Step(const Circle& c, const Point3& p, const Point3& q) {
  const double ux = p.x - c.cx, uy = p.y - c.cy, vx = q.x - c.cx, vy = q.y - c.cy;
  return std::atan2(ux * vy - uy * vx, ux * vx + uy * vy);
}

}  // namespace

toolpath::Toolpath FitHelices(const toolpath::Toolpath& tp, double maxSagittaMm, int64_t* replaced) {
  toolpath::Toolpath out(tp.start());
  const std::vector<toolpath::Move>& mv = tp.moves();
  Point3 cur = tp.start();
  int64_t count = 0;
  auto feedAt = [&](size_t k) { return std::get_if<toolpath::Feed>(&mv[k]); };
  size_t k = 0;
  while (k < mv.size()) {
    const toolpath::Feed* f0 = feedAt(k);
    if (f0 && f0->axes == toolpath::kAxesXYZ && k + 2 < mv.size() && feedAt(k + 1) && feedAt(k + 2)) {
      // Points: cur, then each feed's end, while every condition holds.
      const Circle c = Through(cur, f0->to, feedAt(k + 1)->to);
      size_t end = k;  // last feed in the helix
      double sweep = 0, dzPerRad = 0, step0 = 0;
      bool any = false;
      if (c.ok && maxSagittaMm > 0) {
        Point3 p = cur;
        for (size_t j = k; j < mv.size(); ++j) {
          const toolpath::Feed* f = feedAt(j);
          if (!f || f->axes != toolpath::kAxesXYZ || f->feedMmPerMin != f0->feedMmPerMin) break;
          const double s = Step(c, p, f->to);
          if (std::fabs(std::hypot(f->to.x - c.cx, f->to.y - c.cy) - c.r) > kOnCircleMm) break;
          if (!any) {
            step0 = s;
            dzPerRad = (f->to.z - p.z) / s;
          }
          // One way round, under 90° a step, within the sagitta, Z with the angle, ≤ 180° in all.
          if (s == 0 || (s > 0) != (step0 > 0) || std::fabs(s) >= std::numbers::pi / 2) break;
          if (c.r * (1 - std::cos(s / 2)) > maxSagittaMm) break;
          if (std::fabs((f->to.z - p.z) - dzPerRad * s) > kOnCircleMm) break;
          if (std::fabs(sweep + s) > std::numbers::pi + 1e-9) break;
          sweep += s;
          any = true;
          end = j;
          p = f->to;
        }
      }
      // Helices only (level arcs are arc fitting's), of at least three feeds.
      if (any && end >= k + 2 && dzPerRad != 0) {
        toolpath::Arc a;
        a.to = feedAt(end)->to;
        a.center = {c.cx, c.cy, 0};
        a.clockwise = step0 < 0;
        a.feedMmPerMin = f0->feedMmPerMin;
        out.Add(a, tp.line(k), tp.operation(k));
        count += static_cast<int64_t>(end - k + 1);
        cur = a.to;
        k = end + 1;
        continue;
      }
    }
    out.Add(mv[k], tp.line(k), tp.operation(k));
    cur = toolpath::EndOf(mv[k], cur);
    ++k;
  }
  if (replaced) *replaced = count;
  return out;
}

}  // namespace jobs

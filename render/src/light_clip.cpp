#include "render/light_clip.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "gbuf/predicates.h"

namespace render {

namespace {

using gbuf::ErrorCode;
using gbuf::Status;

constexpr double kHalfEps = std::numeric_limits<double>::epsilon() * 0.5;

int Orient(const Vec2& a, const Vec2& b, const Vec2& c) {
  // Three points on one axis-parallel line are exactly collinear: the light's box edges and the
  // occluder vertices snapped onto them are the common case, and skip the exact fallback.
  if ((a.x == b.x && b.x == c.x) || (a.y == b.y && b.y == c.y)) return 0;
  // A repeated point (edges of one outline share their ends) is collinear too; without these
  // tests every neighbouring pair would take the exact fallback.
  if ((c.x == a.x && c.y == a.y) || (c.x == b.x && c.y == b.y) || (a.x == b.x && a.y == b.y)) return 0;
  return gbuf::Orient2dSign(a.x, a.y, b.x, b.y, c.x, c.y);
}

// Sign of d0·(d1×d2) with d_k = x_k − p, i.e. which side of the triangle's plane p lies on, with
// Shewchuk's orient3d filter bound for once-rounded differences ((7 + 56ε)ε times the permanent):
// 0 when the rounded value cannot decide, which the callers treat as "p on the plane".
int TripleSign(const Vec3& d0, const Vec3& d1, const Vec3& d2) {
  const double det = d0.dot(d1.cross(d2));
  const double perm =
      (std::fabs(d1.y() * d2.z()) + std::fabs(d1.z() * d2.y())) * std::fabs(d0.x()) +
      (std::fabs(d1.z() * d2.x()) + std::fabs(d1.x() * d2.z())) * std::fabs(d0.y()) +
      (std::fabs(d1.x() * d2.y()) + std::fabs(d1.y() * d2.x())) * std::fabs(d0.z());
  const double bound = (7.0 + 56.0 * kHalfEps) * kHalfEps * perm;
  if (det > bound) return 1;
  if (-det > bound) return -1;
  return 0;
}

bool IsZero(const Vec3& v) { return v.x() == 0 && v.y() == 0 && v.z() == 0; }

bool SegmentsTouch(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const int o1 = Orient(a, b, c), o2 = Orient(a, b, d), o3 = Orient(c, d, a), o4 = Orient(c, d, b);
  if (o1 * o2 > 0 || o3 * o4 > 0) return false;
  if (o1 == 0 && o2 == 0) {  // collinear: overlap of the boxes
    return std::max(std::min(a.x, b.x), std::min(c.x, d.x)) <= std::min(std::max(a.x, b.x), std::max(c.x, d.x)) &&
           std::max(std::min(a.y, b.y), std::min(c.y, d.y)) <= std::min(std::max(a.y, b.y), std::max(c.y, d.y));
  }
  return true;
}

std::string Fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

}  // namespace

gbuf::Expected<AreaLightFrame> MakeAreaLightFrame(const Light& light) {
  const auto& v = light.vertices;
  const size_t n = v.size();
  if (n < 3)
    return Status{ErrorCode::kInvalidArgument,
                  "an area light needs at least 3 vertices, got " + std::to_string(n)};
  for (const Vec3& p : v)
    if (!p.allFinite()) return Status{ErrorCode::kNonFinite, "an area light vertex is not finite"};
  Vec3 c = Vec3::Zero();
  for (const Vec3& p : v) c += p;
  c /= static_cast<double>(n);
  // Newell's normal about the centroid: twice the area times the right-hand normal of the order.
  Vec3 nn = Vec3::Zero();
  double size = 0;
  size_t longest = 0;
  double longestLen = 0;
  for (size_t i = 0; i < n; ++i) {
    const Vec3& a = v[i];
    const Vec3& b = v[(i + 1) % n];
    nn += (a - c).cross(b - c);
    size = std::max(size, (a - c).norm());
    const double len = (b - a).norm();
    if (len > longestLen) {
      longestLen = len;
      longest = i;
    }
  }
  const double twiceArea = nn.norm();
  if (!(twiceArea > 1e-12 * size * size))
    return Status{ErrorCode::kInvalidArgument, "the area light's polygon has zero area"};
  AreaLightFrame f;
  f.normal = nn / twiceArea;
  f.origin = c;
  // Planarity: every vertex within 1e-9 of the polygon's size from the plane (the closed forms
  // integrate over a planar polygon; a warped one has no single answer).
  for (size_t i = 0; i < n; ++i) {
    const double off = std::fabs(f.normal.dot(v[i] - c));
    if (off > 1e-9 * size)
      return Status{ErrorCode::kInvalidArgument, "the area light's polygon is not planar: vertex " +
                                                     std::to_string(i + 1) + " lies " + Fmt(off) +
                                                     " off its plane"};
  }
  const Vec3 edge = v[(longest + 1) % n] - v[longest];
  f.e1 = (edge - f.normal * f.normal.dot(edge)).normalized();
  f.e2 = f.normal.cross(f.e1);
  f.polygon.reserve(n);
  for (const Vec3& p : v) f.polygon.push_back({f.e1.dot(p - c), f.e2.dot(p - c)});
  // Edges parallel to e1 or e2 up to rounding are made exactly so (a rectangle's sides come
  // out of the frame transform a few ulps off axis): the pyramid's sides are cut along the
  // axes, and occluder vertices snapped onto them are then exactly collinear with the light's
  // edges instead of an ulp away.
  for (size_t i = 0; i < n; ++i) {
    Vec2& a = f.polygon[i];
    Vec2& b = f.polygon[(i + 1) % n];
    if (std::fabs(b.y - a.y) <= 1e-12 * size) {
      b.y = a.y;
    } else if (std::fabs(b.x - a.x) <= 1e-12 * size) {
      b.x = a.x;
    }
  }
  double a2 = 0;
  for (size_t i = 0; i < n; ++i) {
    const Vec2& a = f.polygon[i];
    const Vec2& b = f.polygon[(i + 1) % n];
    a2 += a.x * b.y - a.y * b.x;
  }
  f.area = 0.5 * a2;
  // Simple polygon: no two edges meet except neighbours at their shared vertex.
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) {
      const bool adjacent = j == i + 1 || (i == 0 && j == n - 1);
      const Vec2 &a = f.polygon[i], &b = f.polygon[(i + 1) % n], &c2 = f.polygon[j], &d = f.polygon[(j + 1) % n];
      if (adjacent) {
        // Neighbours may only share their vertex: not fold back along each other.
        const Vec2& shared = (j == i + 1) ? b : a;
        const Vec2& other1 = (j == i + 1) ? a : b;
        const Vec2& other2 = (j == i + 1) ? d : c2;
        if (Orient(other1, shared, other2) == 0 &&
            ((other1.x - shared.x) * (other2.x - shared.x) + (other1.y - shared.y) * (other2.y - shared.y)) > 0)
          return Status{ErrorCode::kInvalidArgument, "the area light's polygon folds back at vertex " +
                                                         std::to_string((j == i + 1 ? j : i) + 1)};
        continue;
      }
      if (SegmentsTouch(a, b, c2, d))
        return Status{ErrorCode::kInvalidArgument, "the area light's polygon is not simple: edges " +
                                                       std::to_string(i + 1) + " and " +
                                                       std::to_string(j + 1) + " meet"};
    }
  if (!(f.area > 0))
    return Status{ErrorCode::kInvalidArgument, "the area light's polygon has zero area"};
  f.convex = true;
  for (size_t i = 0; i < n; ++i)
    if (Orient(f.polygon[i], f.polygon[(i + 1) % n], f.polygon[(i + 2) % n]) < 0) f.convex = false;
  f.x0 = f.x1 = f.polygon[0].x;
  f.y0 = f.y1 = f.polygon[0].y;
  for (const Vec2& p : f.polygon) {
    f.x0 = std::min(f.x0, p.x);
    f.x1 = std::max(f.x1, p.x);
    f.y0 = std::min(f.y0, p.y);
    f.y1 = std::max(f.y1, p.y);
  }
  f.radiance = light.radiance;
  return f;
}

gbuf::Expected<LinearLightFrame> MakeLinearLightFrame(const Light& light) {
  if (!light.a.allFinite() || !light.b.allFinite())
    return Status{ErrorCode::kNonFinite, "a linear light's end is not finite"};
  const Vec3 d = light.b - light.a;
  const double len = d.norm();
  if (!(len > 1e-12 * std::max(light.a.norm(), light.b.norm())) || !(len > 0))
    return Status{ErrorCode::kInvalidArgument, "a linear light has zero length (a == b)"};
  LinearLightFrame f;
  f.a = light.a;
  f.u = d / len;
  f.length = len;
  f.intensity = light.intensity;
  return f;
}

namespace {

// Splits every segment where another crosses it and keeps the pieces with the visible region V
// (inside the light, outside every occluder) on exactly one side; see the header. All segments
// lie in the box [bx0, bx1] × [by0, by1] (up to rounding), which a uniform grid buckets.
void VisibleBoundary(ClipScratch& s, double bx0, double bx1, double by0, double by1) {
  auto& segs = s.segs;
  auto& out = s.out;
  out.clear();
  const int n = static_cast<int>(segs.size());
  if (s.skip.size() < static_cast<size_t>(n)) s.skip.assign(static_cast<size_t>(n), 0);
  if (s.seen.size() < static_cast<size_t>(n)) s.seen.assign(static_cast<size_t>(n), 0);
  // Grid: ~n cells (one cell below 32 edges: plain pairwise tests).
  int gn = n <= 32 ? 1 : std::clamp(static_cast<int>(std::sqrt(1.0 * n)), 2, 128);
  const double cw = (bx1 - bx0) / gn, ch = (by1 - by0) / gn;
  if (!(cw > 0) || !(ch > 0)) gn = 1;
  auto colOf = [&](double x) { return gn == 1 ? 0 : std::clamp(static_cast<int>(std::floor((x - bx0) / cw)), 0, gn - 1); };
  auto rowOf = [&](double y) { return gn == 1 ? 0 : std::clamp(static_cast<int>(std::floor((y - by0) / ch)), 0, gn - 1); };
  auto& start = s.cellStart;
  auto& items = s.cellItems;
  start.assign(static_cast<size_t>(gn * gn + 1), 0);
  for (int pass = 0; pass < 2; ++pass) {
    for (int j = 0; j < n; ++j) {
      const ClipScratch::Seg& f = segs[j];
      const int c0 = colOf(std::min(f.a.x, f.b.x)), c1 = colOf(std::max(f.a.x, f.b.x));
      const int r0 = rowOf(std::min(f.a.y, f.b.y)), r1 = rowOf(std::max(f.a.y, f.b.y));
      for (int r = r0; r <= r1; ++r)
        for (int c = c0; c <= c1; ++c) {
          const size_t cell = static_cast<size_t>(r * gn + c);
          if (pass == 0) {
            ++start[cell + 1];
          } else {
            items[static_cast<size_t>(start[cell]++)] = j;
          }
        }
    }
    if (pass == 0) {
      for (size_t c = 0; c + 1 < start.size(); ++c) start[c + 1] += start[c];
      items.resize(static_cast<size_t>(start.back()));
    } else {
      for (size_t c = start.size() - 1; c > 0; --c) start[c] = start[c - 1];  // undo the fill's shift
      start[0] = 0;
    }
  }
  auto nextStamp = [](std::vector<uint32_t>& marks, uint32_t& stamp) {
    if (++stamp == 0) {
      std::fill(marks.begin(), marks.end(), 0);
      stamp = 1;
    }
    return stamp;
  };
  // Visits each edge in the cells [c0, c1] × [r0, r1] once (per stamp).
  auto forCells = [&](int c0, int c1, int r0, int r1, uint32_t stamp, auto&& fn) {
    c0 = std::max(c0, 0);
    r0 = std::max(r0, 0);
    c1 = std::min(c1, gn - 1);
    r1 = std::min(r1, gn - 1);
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        const size_t cell = static_cast<size_t>(r * gn + c);
        for (int32_t k = start[cell]; k < start[cell + 1]; ++k) {
          const int32_t j = items[static_cast<size_t>(k)];
          if (s.seen[static_cast<size_t>(j)] == stamp) continue;
          s.seen[static_cast<size_t>(j)] = stamp;
          fn(j);
        }
      }
  };
  for (int i = 0; i < n; ++i) {
    const ClipScratch::Seg e = segs[i];
    const double ex = e.b.x - e.a.x, ey = e.b.y - e.a.y;
    if (ex == 0 && ey == 0) continue;
    const double len2 = ex * ex + ey * ey;
    const double exmin = std::min(e.a.x, e.b.x), exmax = std::max(e.a.x, e.b.x);
    const double eymin = std::min(e.a.y, e.b.y), eymax = std::max(e.a.y, e.b.y);
    auto param = [&](const Vec2& q) { return ((q.x - e.a.x) * ex + (q.y - e.a.y) * ey) / len2; };
    auto& splits = s.splits;
    splits.clear();
    splits.push_back({0, e.a});
    splits.push_back({1, e.b});
    s.coll.clear();
    // Two edges that meet share the cell of their meeting point (the cell of a point is a
    // monotone function of it, and both boxes hold it), so e's own cells suffice.
    forCells(colOf(exmin), colOf(exmax), rowOf(eymin), rowOf(eymax), nextStamp(s.seen, s.seenStamp), [&](int32_t j) {
      if (j == i) return;
      const ClipScratch::Seg& f = segs[j];
      if (std::max(f.a.x, f.b.x) < exmin || std::min(f.a.x, f.b.x) > exmax ||
          std::max(f.a.y, f.b.y) < eymin || std::min(f.a.y, f.b.y) > eymax)
        return;
      const int o1 = Orient(e.a, e.b, f.a), o2 = Orient(e.a, e.b, f.b);
      if (o1 == 0 && o2 == 0) {
        const double fx = f.b.x - f.a.x, fy = f.b.y - f.a.y;
        if (fx == 0 && fy == 0) return;
        const double ta = param(f.a), tb = param(f.b);
        const double lo = std::min(ta, tb), hi = std::max(ta, tb);
        if (hi <= 0 || lo >= 1) return;
        if (ta > 0 && ta < 1) splits.push_back({ta, f.a});
        if (tb > 0 && tb < 1) splits.push_back({tb, f.b});
        s.coll.push_back({j, (fx * ex + fy * ey) > 0 ? 1 : -1, lo, hi});
        return;
      }
      if (o1 * o2 > 0) return;
      const int o3 = Orient(f.a, f.b, e.a), o4 = Orient(f.a, f.b, e.b);
      if (o3 * o4 > 0) return;
      Vec2 x;
      if (o1 == 0) {
        x = f.a;
      } else if (o2 == 0) {
        x = f.b;
      } else if (o3 == 0 || o4 == 0) {
        return;  // f passes through an end of e: no split of e
      } else {
        // A proper crossing: the point from the lower-numbered edge's own parametrization, so
        // f, when it is the one asking, gets the same bits.
        const ClipScratch::Seg& g0 = segs[std::min(i, j)];
        const ClipScratch::Seg& g1 = segs[std::max(i, j)];
        const double ax = g0.b.x - g0.a.x, ay = g0.b.y - g0.a.y, bx = g1.b.x - g1.a.x, by = g1.b.y - g1.a.y;
        const double u = ((g1.a.x - g0.a.x) * by - (g1.a.y - g0.a.y) * bx) / (ax * by - ay * bx);
        x = Vec2{g0.a.x + u * ax, g0.a.y + u * ay};
      }
      const double t = param(x);
      if (t > 0 && t < 1) splits.push_back({t, x});
    });
    std::sort(splits.begin(), splits.end(), [](const ClipScratch::Split& a, const ClipScratch::Split& b) { return a.t < b.t; });
    splits.erase(std::unique(splits.begin(), splits.end(), [](const ClipScratch::Split& a, const ClipScratch::Split& b) { return a.t == b.t; }), splits.end());
    for (size_t k = 0; k + 1 < splits.size(); ++k) {
      const double t0 = splits[k].t, t1 = splits[k + 1].t;
      const double tm = 0.5 * (t0 + t1);
      int dl = e.light, dw = 1 - e.light;
      bool representative = true;
      const uint32_t skipStamp = nextStamp(s.skip, s.skipStamp);
      s.skip[static_cast<size_t>(i)] = skipStamp;
      for (const auto& c : s.coll) {
        if (!(tm > c.lo && tm < c.hi)) continue;
        if (c.j < i) {
          representative = false;
          break;
        }
        s.skip[static_cast<size_t>(c.j)] = skipStamp;
        if (segs[c.j].light) {
          dl += c.dir;
        } else {
          dw += c.dir;
        }
      }
      if (!representative) continue;
      const Vec2 m{0.5 * (splits[k].p.x + splits[k + 1].p.x), 0.5 * (splits[k].p.y + splits[k + 1].p.y)};
      // Winding numbers just right of the piece: crossings of an axis-parallel ray from m into
      // e's right half-plane (the axis closest to e's right normal (ey, −ex)). Its line meets e's
      // line only at m, so a crossing lies on the ray exactly when it lies right of e, and that is
      // decided exactly from the orientation of the crossing edge's ends against e (no edge
      // crosses e inside the piece, or it would have split it): two nearly coincident edges see
      // each other on consistent sides and leave at most a sliver. Which edges straddle the ray's
      // line is a half-open comparison of one coordinate, the same bits for edges sharing an end.
      // Only the grid row (or column) of m, from m on, can hold such edges.
      // Any axis direction d with d·(ey, −ex) > 0 points into e's right half-plane; of those
      // within 60° of the normal (one or two: the nearest axis is within 45°) take the one with
      // fewer grid cells to the box's edge. A ray nearly along e would meet an edge that crosses
      // e's line just beyond the piece almost where it meets e's line, and the two parameters
      // that decide its side would then differ by rounding only.
      const int r0 = rowOf(m.y), c0 = colOf(m.x);
      int bestCells = std::numeric_limits<int>::max();
      bool alongX = true;
      double rs = 1;
      auto consider = [&](bool ax, double sgn) {
        const int cells = ax ? (sgn > 0 ? gn - c0 : c0 + 1) : (sgn > 0 ? gn - r0 : r0 + 1);
        if (cells < bestCells) {
          bestCells = cells;
          alongX = ax;
          rs = sgn;
        }
      };
      if (2 * std::fabs(ey) >= std::fabs(ex)) consider(true, ey > 0 ? 1 : -1);
      if (2 * std::fabs(ex) >= std::fabs(ey)) consider(false, -ex > 0 ? 1 : -1);
      const double mc = alongX ? m.y : m.x;  // the ray's line: that coordinate = mc
      int lr = 0, wr = 0;
      auto crossing = [&](int32_t j) {
        if (s.skip[static_cast<size_t>(j)] == skipStamp) return;
        const ClipScratch::Seg& f = segs[j];
        const double ca = alongX ? f.a.y : f.a.x, cb = alongX ? f.b.y : f.b.x;
        int dir;  // +1 when f crosses the line upward (in the ray's frame, which is right-handed)
        if (ca <= mc && cb > mc) {
          dir = 1;
        } else if (cb <= mc && ca > mc) {
          dir = -1;
        } else {
          return;
        }
        // The frames (+x, +y) and (−y, +x), (−x, −y), (+y, −x) are right-handed: for a ray along
        // +x an upward edge counts +1; along +y the "up" coordinate is −x, so the sign flips.
        if (!alongX) dir = -dir;
        if (rs < 0) dir = -dir;
        const int oa = Orient(e.a, e.b, f.a), ob = Orient(e.a, e.b, f.b);
        int side;
        if (oa <= 0 && ob <= 0) {
          side = -1;
        } else if (oa >= 0 && ob >= 0) {
          side = 1;
        } else {
          // f crosses e's line at λy and the ray's line at λx (parameters along f): the crossing
          // with the ray's line is on the side of f.a exactly when it comes before λy.
          const double fx = f.b.x - f.a.x, fy = f.b.y - f.a.y;
          const double ly = ((e.a.x - f.a.x) * ey - (e.a.y - f.a.y) * ex) / (fx * ey - fy * ex);
          const double lx = (mc - ca) / (cb - ca);
          side = lx < ly ? oa : ob;
        }
        if (side < 0) {
          if (f.light) {
            lr += dir;
          } else {
            wr += dir;
          }
        }
      };
      const uint32_t rayStamp = nextStamp(s.seen, s.seenStamp);
      if (gn == 1) {
        forCells(0, 0, 0, 0, rayStamp, crossing);
      } else if (alongX) {
        if (rs > 0) {
          forCells(c0, gn - 1, r0, r0, rayStamp, crossing);
        } else {
          forCells(0, c0, r0, r0, rayStamp, crossing);
        }
      } else {
        if (rs > 0) {
          forCells(c0, c0, r0, gn - 1, rayStamp, crossing);
        } else {
          forCells(c0, c0, 0, r0, rayStamp, crossing);
        }
      }
      const int ll = lr + dl, wl = wr + dw;
      const bool vl = ll > 0 && wl <= 0, vr = lr > 0 && wr <= 0;
      if (vl == vr) continue;
      const Vec2 pa = splits[k].p, pb = splits[k + 1].p;
      if (vl) {
        out.push_back({pa, pb, e.light});
      } else {
        out.push_back({pb, pa, e.light});
      }
    }
  }
}

struct ClipVertex {
  Vec3 d;
  uint8_t on;    // bit j: lies on side plane j of the pyramid (0: x ≥ x0, 1: x ≤ x1, 2: y ≥ y0, 3: y ≤ y1)
  int8_t label;  // the edge that starts here: 0..2 the triangle's edge k, 3 + j a cut by plane j
};

// Winding number of the occluder edges (segs[from..]) about q, by crossings of the ray +x with the
// half-open rule and exact side tests (q must lie on no edge).
int WindingAt(const std::vector<ClipScratch::Seg>& segs, size_t from, const Vec2& q) {
  int w = 0;
  for (size_t k = from; k < segs.size(); ++k) {
    const Vec2& a = segs[k].a;
    const Vec2& b = segs[k].b;
    if (a.y <= q.y && b.y > q.y) {
      if (Orient(a, b, q) > 0) ++w;
    } else if (b.y <= q.y && a.y > q.y) {
      if (Orient(a, b, q) < 0) --w;
    }
  }
  return w;
}

}  // namespace

void VisibleArea(const AreaLightFrame& light, const SceneGeometry& geom,
                 std::span<const int32_t> candidates, const ShadePoint& q, ClipScratch& s,
                 std::vector<EdgeRay>& visible, Vec3& foot, ClipStats* stats,
                 std::vector<EdgeRay>* unoccluded) {
  visible.clear();
  if (unoccluded) unoccluded->clear();
  const Vec3 dp = q.p - light.origin;
  const double h = light.normal.dot(dp);
  foot = -h * light.normal;
  if (stats) stats->candidates += static_cast<int64_t>(candidates.size());
  if (!(h > 0)) return;  // behind the light (or on its plane)
  const double px = light.e1.dot(dp), py = light.e2.dot(dp);
  // The light relative to p's foot, clipped to the horizon N·ω ≥ 0, i.e. gx x + gy y ≥ c.
  const double gx = q.n.dot(light.e1), gy = q.n.dot(light.e2), gc = h * q.n.dot(light.normal);
  auto& poly = s.poly;
  poly.clear();
  const size_t nv = light.polygon.size();
  for (size_t i = 0; i < nv; ++i) {
    const Vec2 a{light.polygon[i].x - px, light.polygon[i].y - py};
    const Vec2 b{light.polygon[(i + 1) % nv].x - px, light.polygon[(i + 1) % nv].y - py};
    const double fa = gx * a.x + gy * a.y - gc, fb = gx * b.x + gy * b.y - gc;
    if (fa >= 0) poly.push_back(a);
    if ((fa >= 0) != (fb >= 0)) {
      const double t = fa / (fa - fb);
      poly.push_back({a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)});
    }
  }
  if (poly.size() < 3) return;
  auto lift = [&](const Vec2& v) -> Vec3 { return v.x * light.e1 + v.y * light.e2 + foot; };
  if (unoccluded)
    for (size_t i = 0; i < poly.size(); ++i) unoccluded->push_back({lift(poly[i]), lift(poly[(i + 1) % poly.size()])});
  double bx0 = poly[0].x, bx1 = poly[0].x, by0 = poly[0].y, by1 = poly[0].y;
  for (const Vec2& v : poly) {
    bx0 = std::min(bx0, v.x);
    bx1 = std::max(bx1, v.x);
    by0 = std::min(by0, v.y);
    by1 = std::max(by1, v.y);
  }
  auto& segs = s.segs;
  segs.clear();
  for (size_t i = 0; i < poly.size(); ++i) segs.push_back({poly[i], poly[(i + 1) % poly.size()], 1});
  const size_t lightSegs = segs.size();

  // Half-spaces m·d + off ≥ 0 (d = x − p) of the region where an occluder can hide light:
  // the pyramid from p over the box (its four sides also imply "toward the light") and the near
  // side of the light plane.
  const Vec3& nl = light.normal;
  constexpr int kPlanes = 5;
  const Vec3 planeM[kPlanes] = {h * light.e1 + bx0 * nl, -h * light.e1 - bx1 * nl, h * light.e2 + by0 * nl,
                                -h * light.e2 - by1 * nl, nl};
  const double planeOff[kPlanes] = {0, 0, 0, 0, h};
  auto project = [&](const Vec3& d, uint8_t on, bool& ok) -> Vec2 {
    const double a = -nl.dot(d);
    if (!(a > 0)) {
      ok = false;
      return {};
    }
    const double k = h / a;
    Vec2 r{k * light.e1.dot(d), k * light.e2.dot(d)};
    // A vertex cut by a side plane lies on the box's edge: put it there exactly.
    if (on & 1) r.x = bx0;
    if (on & 2) r.x = bx1;
    if (on & 4) r.y = by0;
    if (on & 8) r.y = by1;
    return r;
  };

  uint32_t stamp = ++s.stamp;
  if (stamp >= (1u << 31)) {
    std::fill(s.mark.begin(), s.mark.end(), 0);
    s.stamp = stamp = 1;
  }
  s.polys.clear();
  s.verts.clear();
  s.labels.clear();
  int64_t occluders = 0;
  ClipVertex bufA[12], bufB[12];
  // Each vertex is offset, tested and projected once per point (about six triangles share it).
  if (s.vcache.size() < geom.vertices.size()) s.vcache.resize(geom.vertices.size());
  if (++s.vstamp == 0) {
    for (auto& c : s.vcache) c.stamp = 0;
    s.vstamp = 1;
  }
  const uint32_t vstamp = s.vstamp;
  auto vertex = [&](int32_t vi) -> ClipScratch::VertexCache& {
    ClipScratch::VertexCache& c = s.vcache[static_cast<size_t>(vi)];
    if (c.stamp != vstamp) {
      c.stamp = vstamp;
      c.projected = 0;
      c.d = geom.vertices[static_cast<size_t>(vi)] - q.p;
      for (int j = 0; j < kPlanes; ++j) c.f[j] = planeM[j].dot(c.d) + planeOff[j];
    }
    return c;
  };
  for (const int32_t t : candidates) {
    if (t == q.ownTriangle) continue;
    if (IsZero(geom.normals[static_cast<size_t>(t)])) continue;
    const auto& tri = geom.triangles[static_cast<size_t>(t)];
    ClipScratch::VertexCache* vc[3] = {&vertex(tri[0]), &vertex(tri[1]), &vertex(tri[2])};
    bool out = false, allIn = true;
    for (int j = 0; j < kPlanes && !out; ++j) {
      const double f0 = vc[0]->f[j], f1 = vc[1]->f[j], f2 = vc[2]->f[j];
      if (f0 <= 0 && f1 <= 0 && f2 <= 0) out = true;
      if (f0 <= 0 || f1 <= 0 || f2 <= 0) allIn = false;
    }
    if (out) continue;
    const Vec3 d[3] = {vc[0]->d, vc[1]->d, vc[2]->d};
    const int side = TripleSign(d[0], d[1], d[2]);
    if (side == 0) continue;                                        // edge-on from p
    if (geom.closed[static_cast<size_t>(t)] && side < 0) continue;  // faces p: not an exit face
    const int facing = -side;  // orientation of the projection (see the derivation in the notes)
    if (allIn) {  // wholly inside: its own three vertices, projected once per point
      bool ok = true;
      for (int k = 0; k < 3 && ok; ++k) {
        if (vc[k]->projected == 0) {
          bool pok = true;
          vc[k]->q = project(vc[k]->d, 0, pok);
          vc[k]->projected = pok ? 1 : -1;
        }
        ok = vc[k]->projected > 0;
      }
      if (!ok) continue;
      ++occluders;
      s.polys.push_back({t, facing, static_cast<int32_t>(s.verts.size()), 3});
      for (int k = 0; k < 3; ++k) {
        s.verts.push_back(vc[k]->q);
        s.labels.push_back(static_cast<int8_t>(k));
      }
      s.mark[static_cast<size_t>(t)] = (stamp << 1) | (facing > 0 ? 1u : 0u);
      continue;
    }
    // Sutherland–Hodgman against the planes the triangle crosses, labelling each edge with the
    // triangle edge or plane it lies on.
    ClipVertex* cur = bufA;
    ClipVertex* nxt = bufB;
    int nc = 3;
    for (int k = 0; k < 3; ++k) cur[k] = {d[k], 0, static_cast<int8_t>(k)};
    for (int j = 0; j < kPlanes && nc >= 3; ++j) {
      if (vc[0]->f[j] > 0 && vc[1]->f[j] > 0 && vc[2]->f[j] > 0) continue;
      int nn = 0;
      for (int k = 0; k < nc; ++k) {
        const ClipVertex& a = cur[k];
        const ClipVertex& b = cur[(k + 1) % nc];
        const double fa = planeM[j].dot(a.d) + planeOff[j], fb = planeM[j].dot(b.d) + planeOff[j];
        if (fa >= 0) nxt[nn++] = a;
        if ((fa >= 0) != (fb >= 0)) {
          // Interpolated from the lexicographically smaller end, so the two triangles that share
          // an edge (and run it in opposite directions) cut it at bit-identical points.
          const bool fromA = std::lexicographical_compare(a.d.data(), a.d.data() + 3, b.d.data(), b.d.data() + 3);
          const ClipVertex& lo = fromA ? a : b;
          const ClipVertex& hi = fromA ? b : a;
          const double flo = fromA ? fa : fb, fhi = fromA ? fb : fa;
          const double tt = flo / (flo - fhi);
          nxt[nn++] = {lo.d + tt * (hi.d - lo.d),
                       static_cast<uint8_t>((a.on & b.on) | (j < 4 ? (1u << j) : 0u)),
                       static_cast<int8_t>(fa >= 0 ? 3 + j : a.label)};
        }
      }
      std::swap(cur, nxt);
      nc = nn;
    }
    if (nc < 3) continue;
    Vec2 pq[12];
    bool ok = true;
    for (int k = 0; k < nc; ++k) pq[k] = project(cur[k].d, cur[k].on, ok);
    if (!ok) continue;
    ++occluders;
    s.polys.push_back({t, facing, static_cast<int32_t>(s.verts.size()), nc});
    for (int k = 0; k < nc; ++k) {
      s.verts.push_back(pq[k]);
      s.labels.push_back(cur[k].label);
    }
    s.mark[static_cast<size_t>(t)] = (stamp << 1) | (facing > 0 ? 1u : 0u);
  }
  // Only the outline of each run facing p the same way is projected: a piece of a triangle edge
  // whose neighbour across it was kept with the same facing cancels with the neighbour's.
  for (const auto& pl : s.polys) {
    for (int k = 0; k < pl.count; ++k) {
      const int8_t lab = s.labels[static_cast<size_t>(pl.first + k)];
      if (lab < 3) {
        const int32_t nb = geom.neighbors[static_cast<size_t>(pl.tri)][lab];
        if (nb >= 0) {
          const uint32_t m = s.mark[static_cast<size_t>(nb)];
          if ((m >> 1) == stamp && ((m & 1u) != 0) == (pl.facing > 0)) continue;
        }
      }
      const Vec2& a = s.verts[static_cast<size_t>(pl.first + k)];
      const Vec2& b = s.verts[static_cast<size_t>(pl.first + (k + 1) % pl.count)];
      if (a.x == b.x && a.y == b.y) continue;
      if (pl.facing > 0) {
        segs.push_back({a, b, 0});
      } else {
        segs.push_back({b, a, 0});
      }
    }
  }
  if (stats) {
    stats->occluders += occluders;
    stats->edges += static_cast<int64_t>(segs.size() - lightSegs);
  }
  if (segs.size() == lightSegs) {  // nothing in the way: the clipped light itself
    for (const auto& e : segs) visible.push_back({lift(e.a), lift(e.b)});
    if (stats) stats->pieces += static_cast<int64_t>(segs.size());
    return;
  }
  if (light.convex) {
    // All or nothing when no occluder edge reaches into the (convex) light: an edge outside or on
    // the closed half-plane beyond some light edge cannot. Then the winding number at the light's
    // centroid (strictly inside, on no such edge) decides.
    bool reaches = false;
    for (size_t k = lightSegs; k < segs.size() && !reaches; ++k) {
      bool separated = false;
      for (size_t i = 0; i < lightSegs && !separated; ++i)
        separated = Orient(segs[i].a, segs[i].b, segs[k].a) <= 0 && Orient(segs[i].a, segs[i].b, segs[k].b) <= 0;
      reaches = !separated;
    }
    if (!reaches) {
      Vec2 c{0, 0};
      for (const Vec2& v : poly) {
        c.x += v.x;
        c.y += v.y;
      }
      c.x /= static_cast<double>(poly.size());
      c.y /= static_cast<double>(poly.size());
      if (WindingAt(segs, lightSegs, c) <= 0) {
        for (size_t i = 0; i < lightSegs; ++i) visible.push_back({lift(segs[i].a), lift(segs[i].b)});
        if (stats) stats->pieces += static_cast<int64_t>(lightSegs);
      }
      return;
    }
  }
  VisibleBoundary(s, bx0, bx1, by0, by1);
  for (const auto& e : s.out) visible.push_back({lift(e.a), lift(e.b)});
  if (stats) stats->pieces += static_cast<int64_t>(s.out.size());
}

void ClipRegionToHemisphere(const std::vector<EdgeRay>& in, const Vec3& w, const Vec3& foot,
                            std::vector<EdgeRay>& out) {
  out.clear();
  const double fl = foot.norm();
  if (!(fl > 0)) return;
  const Vec3 nl = -foot / fl;
  // Direction of the dividing line with the kept side on its left as seen from p (left of a
  // direction d on the plane is nl × d for a viewer on the nl side).
  const Vec3 line = w.cross(nl);
  struct Cross {
    double s;
    bool exit;
    Vec3 c;
  };
  thread_local std::vector<Cross> xs;
  xs.clear();
  for (const EdgeRay& e : in) {
    const double fa = w.dot(e.a), fb = w.dot(e.b);
    const bool ia = fa >= 0, ib = fb >= 0;
    if (ia && ib) {
      out.push_back(e);
      continue;
    }
    if (!ia && !ib) continue;
    const double t = fa / (fa - fb);
    const Vec3 c = e.a + t * (e.b - e.a);
    if (ia) {
      out.push_back({e.a, c});
      xs.push_back({line.dot(c), true, c});
    } else {
      out.push_back({c, e.b});
      xs.push_back({line.dot(c), false, c});
    }
  }
  std::sort(xs.begin(), xs.end(), [](const Cross& a, const Cross& b) { return a.s < b.s; });
  // Along the line, the region begins at an exit and ends at the next entry.
  const Cross* open = nullptr;
  for (const Cross& x : xs) {
    if (x.exit) {
      open = &x;
    } else if (open) {
      out.push_back({open->c, x.c});
      open = nullptr;
    }
  }
}

void VisibleSegment(const LinearLightFrame& light, const SceneGeometry& geom,
                    std::span<const int32_t> candidates, const ShadePoint& q, ClipScratch& s,
                    std::vector<std::array<double, 2>>& visible, ClipStats* stats) {
  visible.clear();
  if (stats) stats->candidates += static_cast<int64_t>(candidates.size());
  const Vec3 pa = light.a - q.p;
  const Vec3 pb = pa + light.length * light.u;
  // Horizon: N·(pa + t û) ≥ 0.
  double t0 = 0, t1 = light.length;
  const double g0 = q.n.dot(pa), gu = q.n.dot(light.u);
  if (gu == 0) {
    if (!(g0 > 0)) return;
  } else if (gu > 0) {
    t0 = std::max(t0, -g0 / gu);
  } else {
    t1 = std::min(t1, -g0 / gu);
  }
  if (!(t1 > t0)) return;
  const Vec3 nf = pa.cross(pb);
  const double nn = nf.squaredNorm();
  if (!(nn > 0)) return;  // p on the light's line
  auto& iv = s.intervals;
  iv.clear();
  int64_t occluders = 0;
  for (const int32_t t : candidates) {
    if (t == q.ownTriangle) continue;
    if (IsZero(geom.normals[static_cast<size_t>(t)])) continue;
    const Vec3 d[3] = {geom.v(t, 0) - q.p, geom.v(t, 1) - q.p, geom.v(t, 2) - q.p};
    const double sf[3] = {nf.dot(d[0]), nf.dot(d[1]), nf.dot(d[2])};
    if ((sf[0] > 0 && sf[1] > 0 && sf[2] > 0) || (sf[0] < 0 && sf[1] < 0 && sf[2] < 0)) continue;
    if (sf[0] == 0 && sf[1] == 0 && sf[2] == 0) continue;  // in the light's plane through p
    const int side = TripleSign(d[0], d[1], d[2]);
    if (side == 0) continue;
    if (geom.closed[static_cast<size_t>(t)] && side < 0) continue;
    // The cut of the triangle by the plane through p and the light.
    Vec3 cut[3];
    int nc = 0;
    for (int k = 0; k < 3 && nc < 3; ++k) {
      const int k1 = (k + 1) % 3;
      if (sf[k] == 0) cut[nc++] = d[k];
      if ((sf[k] > 0 && sf[k1] < 0) || (sf[k] < 0 && sf[k1] > 0)) {
        const double tt = sf[k] / (sf[k] - sf[k1]);
        cut[nc++] = d[k] + tt * (d[k1] - d[k]);
      }
    }
    if (nc < 2) continue;
    // Barycentric (α, β) on the plane: X = α·pa + β·pb; the triangle p–A–B is α, β ≥ 0, α+β ≤ 1.
    auto coords = [&](const Vec3& x, double& al, double& be) {
      al = x.cross(pb).dot(nf) / nn;
      be = pa.cross(x).dot(nf) / nn;
    };
    double a0, b0, a1, b1;
    coords(cut[0], a0, b0);
    coords(cut[1], a1, b1);
    // Liang–Barsky on λ ∈ [0, 1] for the three constraints.
    double lo = 0, hi = 1;
    auto clipc = [&](double v0, double v1) {  // keep v(λ) = v0 + λ (v1 − v0) ≥ 0
      if (v0 >= 0 && v1 >= 0) return;
      if (v0 < 0 && v1 < 0) {
        lo = 1;
        hi = 0;
        return;
      }
      const double lam = v0 / (v0 - v1);
      if (v0 < 0) {
        lo = std::max(lo, lam);
      } else {
        hi = std::min(hi, lam);
      }
    };
    clipc(a0, a1);
    clipc(b0, b1);
    clipc(1 - a0 - b0, 1 - a1 - b1);
    if (!(hi > lo)) continue;
    const double al0 = a0 + lo * (a1 - a0), be0 = b0 + lo * (b1 - b0);
    const double al1 = a0 + hi * (a1 - a0), be1 = b0 + hi * (b1 - b0);
    const double s0 = al0 + be0, s1 = al1 + be1;
    if (!(s0 > 0) || !(s1 > 0)) continue;  // reaches p itself
    double u0 = light.length * (be0 / s0), u1 = light.length * (be1 / s1);
    if (u0 > u1) std::swap(u0, u1);
    u0 = std::max(u0, t0);
    u1 = std::min(u1, t1);
    ++occluders;
    if (u1 > u0) iv.push_back({u0, u1});
  }
  if (stats) {
    stats->occluders += occluders;
    stats->edges += occluders;
  }
  std::sort(iv.begin(), iv.end());
  double cur = t0;
  for (const auto& b : iv) {
    if (b[0] > cur) visible.push_back({cur, b[0]});
    cur = std::max(cur, b[1]);
    if (cur >= t1) break;
  }
  if (cur < t1) visible.push_back({cur, t1});
  if (stats) stats->pieces += static_cast<int64_t>(visible.size());
}

bool SegmentHitsTriangle(const SceneGeometry& geom, int32_t t, const Vec3& p, const Vec3& d) {
  const Vec3& v0 = geom.v(t, 0);
  const Vec3 e1 = geom.v(t, 1) - v0, e2 = geom.v(t, 2) - v0;
  const Vec3 pv = d.cross(e2);
  const double det = e1.dot(pv);
  if (det == 0) return false;
  const double inv = 1.0 / det;
  const Vec3 tv = p - v0;
  const double u = tv.dot(pv) * inv;
  if (u < 0 || u > 1) return false;
  const Vec3 qv = tv.cross(e1);
  const double v = d.dot(qv) * inv;
  if (v < 0 || u + v > 1) return false;
  const double s = e2.dot(qv) * inv;
  return s > 1e-9 && s < 1 - 1e-9;
}

}  // namespace render

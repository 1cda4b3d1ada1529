// An independent exact-coverage reference for the cross scan buffer (issue 22): per pixel, each
// triangle's visible area by polygon booleans on scaled integers (Clipper 1, libpolyclipping),
// written from the definitions and sharing no code with render/.
//
//   visible(t) = (t ∩ pixel) − ∪_{s ≠ t} (s ∩ {d_s > d_t})
//
// where {d_s > d_t} is the half-plane in which s is nearer (depths are affine): so
// interpenetrating triangles need no splitting, and any depth order, cyclic or not, is exact.
// Exact depth ties (coplanar overlap) go to the lower index, as the buffer's rule says.
// Coordinates are taken relative to the pixel's corner and scaled by 2^46 to integers: rounding a
// vertex moves it by 2^-47 px, so an area is within ~1e-13 of a pixel of the exact one (a
// perimeter of a few pixels times 2^-47), far below the 1e-6 the tests ask; Clipper's booleans
// on those integers are exact.
#pragma once

#include <clipper.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace covref {

struct P2 {
  double x = 0, y = 0;
};

struct Tri2 {
  std::array<P2, 3> v;
  std::array<double, 3> depth{0, 0, 0};  // d = a x + b y + c, larger nearer
  double D(double x, double y) const { return depth[0] * x + depth[1] * y + depth[2]; }
};

constexpr double kScale = 70368744177664.0;  // 2^46

inline ClipperLib::IntPoint ToInt(double x, double y, double px, double py) {
  return ClipperLib::IntPoint(static_cast<ClipperLib::cInt>(std::llround((x - px) * kScale)),
                              static_cast<ClipperLib::cInt>(std::llround((y - py) * kScale)));
}

inline double AreaOf(const ClipperLib::Paths& ps) {
  double a = 0;
  for (const auto& p : ps) a += ClipperLib::Area(p);
  return std::fabs(a) / (kScale * kScale);
}

// The half-plane {a x + b y + c > 0} restricted to the box [px − 1, px + 2] × [py − 1, py + 2]
// (it holds the pixel, and only its part in the pixel matters), as a polygon in doubles.
inline std::vector<P2> HalfPlaneInBox(double a, double b, double c, double px, double py) {
  const P2 box[4] = {{px - 1, py - 1}, {px + 2, py - 1}, {px + 2, py + 2}, {px - 1, py + 2}};
  std::vector<P2> out;
  for (int i = 0; i < 4; ++i) {
    const P2 p = box[i], q = box[(i + 1) % 4];
    const double vp = a * p.x + b * p.y + c, vq = a * q.x + b * q.y + c;
    if (vp >= 0) out.push_back(p);
    if ((vp > 0 && vq < 0) || (vp < 0 && vq > 0)) {
      const double t = vp / (vp - vq);
      out.push_back({p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)});
    }
  }
  return out;
}

// Visible area (pixels²) of every candidate triangle in pixel (x, y) = [x, x+1] × [y, y+1]:
// (index into tris, area) for areas > 0, in candidate order.
inline std::vector<std::pair<int, double>> PixelAreas(const std::vector<Tri2>& tris, const std::vector<int>& cand,
                                                      int x, int y) {
  using namespace ClipperLib;
  const double px = x, py = y;
  Path pixel{ToInt(px, py, px, py), ToInt(px + 1, py, px, py), ToInt(px + 1, py + 1, px, py), ToInt(px, py + 1, px, py)};
  auto triPath = [&](const Tri2& t) {
    Path p;
    for (const P2& v : t.v) p.push_back(ToInt(v.x, v.y, px, py));
    // One orientation for every path, so the non-zero rule unions overlapping occluders (a
    // clockwise and a counter-clockwise triangle would cancel where they overlap).
    if (!Orientation(p)) ReversePath(p);
    return p;
  };
  std::vector<std::pair<int, double>> out;
  const double cx[4] = {px, px + 1, px + 1, px}, cy[4] = {py, py, py + 1, py + 1};
  // Each candidate's part in the pixel, once: the candidates by bounding box that miss the
  // pixel drop out, and an occluder needs only its part in the pixel (what it hides of t lies
  // in t ∩ pixel), so the pairs below are the triangles that really share the pixel.
  std::vector<int> live;
  std::vector<Paths> inPixel;
  for (const int ti : cand) {
    Paths in;
    Clipper c;
    c.AddPath(pixel, ptSubject, true);
    c.AddPath(triPath(tris[static_cast<size_t>(ti)]), ptClip, true);
    c.Execute(ctIntersection, in, pftNonZero, pftNonZero);
    if (in.empty()) continue;
    live.push_back(ti);
    inPixel.push_back(std::move(in));
  }
  for (size_t li = 0; li < live.size(); ++li) {
    const int ti = live[li];
    const Tri2& t = tris[static_cast<size_t>(ti)];
    Paths occ;
    for (size_t lj = 0; lj < live.size(); ++lj) {
      const int si = live[lj];
      if (si == ti) continue;
      const Tri2& s = tris[static_cast<size_t>(si)];
      const double a = s.depth[0] - t.depth[0], b = s.depth[1] - t.depth[1], c0 = s.depth[2] - t.depth[2];
      bool allNeg = true, allPos = true, allZero = true;
      for (int k = 0; k < 4; ++k) {
        const double v = a * cx[k] + b * cy[k] + c0;
        allNeg = allNeg && v <= 0;
        allPos = allPos && v >= 0;
        allZero = allZero && v == 0;
      }
      if (allZero) {
        if (!(a == 0 && b == 0 && c0 == 0)) {
          // zero at the corners but not a tie plane: cannot happen for an affine function
        } else if (si > ti) {
          continue;  // coplanar: the lower index is in front
        }
      } else if (allNeg) {
        continue;
      }
      Paths region;
      if (allPos || allZero) {
        region = inPixel[lj];
      } else {
        Path h;
        for (const P2& q : HalfPlaneInBox(a, b, c0, px, py)) h.push_back(ToInt(q.x, q.y, px, py));
        if (!Orientation(h)) ReversePath(h);
        Clipper c;
        c.AddPaths(inPixel[lj], ptSubject, true);
        c.AddPath(h, ptClip, true);
        c.Execute(ctIntersection, region, pftNonZero, pftNonZero);
      }
      occ.insert(occ.end(), region.begin(), region.end());
    }
    Paths vis;
    if (occ.empty()) {
      vis = inPixel[li];
    } else {
      Clipper c;
      c.AddPaths(inPixel[li], ptSubject, true);
      c.AddPaths(occ, ptClip, true);
      c.Execute(ctDifference, vis, pftNonZero, pftNonZero);
    }
    const double area = AreaOf(vis);
    if (area > 0) out.push_back({ti, area});
  }
  return out;
}

// Candidates per pixel by bounding box (conservative), for a width × height window.
inline std::vector<std::vector<int>> BucketByPixel(const std::vector<Tri2>& tris, int width, int height) {
  std::vector<std::vector<int>> b(static_cast<size_t>(width) * height);
  for (size_t i = 0; i < tris.size(); ++i) {
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (const P2& v : tris[i].v) {
      x0 = std::min(x0, v.x);
      x1 = std::max(x1, v.x);
      y0 = std::min(y0, v.y);
      y1 = std::max(y1, v.y);
    }
    const int i0 = std::max(0, static_cast<int>(std::floor(x0))), i1 = std::min(width - 1, static_cast<int>(std::floor(x1)));
    const int j0 = std::max(0, static_cast<int>(std::floor(y0))), j1 = std::min(height - 1, static_cast<int>(std::floor(y1)));
    for (int j = j0; j <= j1; ++j)
      for (int k = i0; k <= i1; ++k) b[static_cast<size_t>(j) * width + k].push_back(static_cast<int>(i));
  }
  return b;
}

}  // namespace covref

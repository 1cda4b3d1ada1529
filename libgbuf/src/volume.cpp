#include "gbuf/volume.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "gbuf/rasterize.h"

namespace gbuf {


namespace {

// ---------------------------------------------------------------------------------------------
// Trilinear interpolation.
//
// Along one axis of n samples, a continuous index u in [0, n − 1] lies in the cell whose lower
// corner is c = min(⌊u⌋, n − 2) at fraction f = u − c ∈ [0, 1]: the last sample belongs to the
// last cell (f = 1), so the closed lattice is covered and every point has exactly one cell.
// An axis of one sample has the single "cell" c = c1 = 0, f = 0 (the interpolant is constant
// along it).

struct AxisCell {
  int c = 0, c1 = 0;  // lower and upper corner indices (equal on a one-sample axis)
  double f = 0;       // fraction in [0, 1]
};

inline bool Locate(double u, int n, AxisCell& a) {
  if (!(u >= 0 && u <= n - 1)) return false;  // outside the lattice, or NaN
  a.c = std::min(static_cast<int>(u), std::max(n - 2, 0));
  a.c1 = std::min(a.c + 1, n - 1);
  a.f = u - a.c;
  return true;
}

// The bilinear interpolant at a fixed (x, y) in one x/y cell, as a function of the layer k:
// the vertical line through (x, y). Sample, Gradient and RenderVolume all evaluate through this,
// so the renderer's crossings and Sample round the same way.
struct Column {
  const float* p00;  // samples (c, c), (c1, c), (c, c1), (c1, c1) of layer 0
  const float* p10;
  const float* p01;
  const float* p11;
  int64_t layer;  // nx·ny: samples between layers
  double fx, fy;

  Column(const Volume& v, const AxisCell& x, const AxisCell& y)
      : p00(v.values.data() + (static_cast<int64_t>(y.c) * v.nx + x.c)),
        p10(v.values.data() + (static_cast<int64_t>(y.c) * v.nx + x.c1)),
        p01(v.values.data() + (static_cast<int64_t>(y.c1) * v.nx + x.c)),
        p11(v.values.data() + (static_cast<int64_t>(y.c1) * v.nx + x.c1)),
        layer(static_cast<int64_t>(v.nx) * v.ny),
        fx(x.f),
        fy(y.f) {}

  double at(int k) const {
    const int64_t o = k * layer;
    const double a = p00[o], b = p10[o], c = p01[o], d = p11[o];
    const double lo = a + fx * (b - a), hi = c + fx * (d - c);
    return lo + fy * (hi - lo);
  }
  // ∂/∂fx and ∂/∂fy of the bilinear interpolant on layer k.
  double dfx(int k) const {
    const int64_t o = k * layer;
    return (1 - fy) * (double{p10[o]} - p00[o]) + fy * (double{p11[o]} - p01[o]);
  }
  double dfy(int k) const {
    const int64_t o = k * layer;
    return (1 - fx) * (double{p01[o]} - p00[o]) + fx * (double{p11[o]} - p10[o]);
  }
};

// Gradient of the trilinear interpolant in the cell (x, y, z), world units (value per mm).
// Each partial derivative is the difference of two opposite faces, blended over the other two
// axes; on a one-sample axis the two faces coincide and the derivative is 0.
Eigen::Vector3d CellGradient(const Volume& v, const Column& col, const AxisCell& z) {
  const double gx = (1 - z.f) * col.dfx(z.c) + z.f * col.dfx(z.c1);
  const double gy = (1 - z.f) * col.dfy(z.c) + z.f * col.dfy(z.c1);
  const double gz = col.at(z.c1) - col.at(z.c);
  return {gx / v.spacing.x(), gy / v.spacing.y(), gz / v.spacing.z()};
}


// Locates p in the lattice: false outside it (or for an empty volume).
bool LocatePoint(const Volume& v, const Eigen::Vector3d& p, AxisCell& x, AxisCell& y, AxisCell& z) {
  if (v.nx <= 0 || v.ny <= 0 || v.nz <= 0 || v.values.empty()) return false;
  GBUF_DCHECK(ValidLattice(v));
  return Locate((p.x() - v.origin.x()) / v.spacing.x(), v.nx, x) &&
         Locate((p.y() - v.origin.y()) / v.spacing.y(), v.ny, y) &&
         Locate((p.z() - v.origin.z()) / v.spacing.z(), v.nz, z);
}

std::string FormatDouble(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest form that reads back
  return std::string(buf, r.ptr);
}

// ---------------------------------------------------------------------------------------------
// Phantom.

// Signed distance bound of an ellipsoid with semi-axes r centred at the origin (negative
// inside; exact zero set, gradient ≈ 1 near the surface): k0 (k0 − 1) / k1 with
// k0 = |p / r|, k1 = |p / r²| (Quilez, "ellipsoid SDF", iquilezles.org).
double EllipsoidSd(const Eigen::Vector3d& p, const Eigen::Vector3d& r) {
  const double k0 = p.cwiseQuotient(r).norm();
  const double k1 = p.cwiseQuotient(r.cwiseProduct(r)).norm();
  if (!(k1 > 0)) return -r.minCoeff();  // the centre
  return k0 * (k0 - 1) / k1;
}

// Polynomial smooth minimum (blend width k): equals min(a, b) once |a − b| ≥ k, and lies at
// most k/4 below it; C¹, so the blended edges have continuous normals.
double SmoothMin(double a, double b, double k) {
  const double h = std::clamp(0.5 + 0.5 * (b - a) / k, 0.0, 1.0);
  return b + (a - b) * h - k * h * (1 - h);
}

}  // namespace

bool ValidLattice(const Volume& v) {
  return v.nx > 0 && v.ny > 0 && v.nz > 0 &&
         v.values.size() ==
             static_cast<size_t>(v.nx) * static_cast<size_t>(v.ny) * static_cast<size_t>(v.nz);
}

// ---------------------------------------------------------------------------------------------
// Volume

double Volume::Sample(const Eigen::Vector3d& p) const {
  AxisCell x, y, z;
  if (!LocatePoint(*this, p, x, y, z)) return kNoHit;  // −∞: empty
  const Column col(*this, x, y);
  const double g0 = col.at(z.c), g1 = col.at(z.c1);
  return g0 + z.f * (g1 - g0);
}

Eigen::Vector3d Volume::Gradient(const Eigen::Vector3d& p) const {
  AxisCell x, y, z;
  if (!LocatePoint(*this, p, x, y, z)) return Eigen::Vector3d::Zero();
  return CellGradient(*this, Column(*this, x, y), z);
}

Bbox3 Volume::Bounds() const {
  Bbox3 b;
  if (nx <= 0 || ny <= 0 || nz <= 0) return b;
  b.Add(origin);
  b.Add(origin +
        Eigen::Vector3d((nx - 1) * spacing.x(), (ny - 1) * spacing.y(), (nz - 1) * spacing.z()));
  return b;
}

// ---------------------------------------------------------------------------------------------
// Phantom

Volume MakeSkullPhantom(int n, double sizeMm) {
  Volume v;
  v.iso = 0;
  if (!(sizeMm > 0) || !std::isfinite(sizeMm)) return v;  // empty: nothing to sample
  n = std::max(n, 8);
  const double L = sizeMm;
  // Proportions of an adult cranium (length : width : height ≈ 1 : 0.76 : 0.67 above the
  // base cut), front along +Y. Semi-axes of the outer ellipsoid; its centre sits 0.25 L above
  // the flat base at z = 0, so the full length L (at the centre height) is kept.
  const Eigen::Vector3d outer(0.38 * L, 0.50 * L, 0.42 * L);
  const double shell = 0.08 * L;  // bone thickness, also that of the floor
  const Eigen::Vector3d inner = outer - Eigen::Vector3d::Constant(shell);
  const Eigen::Vector3d centre(0, 0, 0.25 * L);
  const double top = centre.z() + outer.z();
  // Eye sockets: two spheres centred on the outer surface at the front, radius 0.055 L < the
  // shell thickness, so they are dents and the shell stays closed.
  const double eyeR = 0.055 * L;
  std::array<Eigen::Vector3d, 2> eyes;
  for (int s = 0; s < 2; ++s) {
    const double ex = (s == 0 ? -0.14 : 0.14) * L, ez = 0.06 * L;
    const double ey =
        outer.y() * std::sqrt(1 - std::pow(ex / outer.x(), 2) - std::pow(ez / outer.z(), 2));
    eyes[static_cast<size_t>(s)] = Eigen::Vector3d(ex, ey, centre.z() + ez);
  }
  const double blend = 0.015 * L;  // rounding of the edges (base rim, sockets, inner floor)

  // Field, positive inside: outer ∩ {z ≥ 0} minus the cavity (inner ∩ {z ≥ shell}) minus the
  // sockets, each intersection a smooth minimum.
  auto field = [&](const Eigen::Vector3d& p) {
    const double out = -EllipsoidSd(p - centre, outer);
    const double cavity = SmoothMin(-EllipsoidSd(p - centre, inner), p.z() - shell, blend);
    double f = SmoothMin(out, p.z(), blend);
    f = SmoothMin(f, -cavity, blend);
    for (const Eigen::Vector3d& e : eyes) f = SmoothMin(f, (p - e).norm() - eyeR, blend);
    return f;
  };

  // Lattice: n samples along Y (the longest axis), 2 samples of margin on every side, so the
  // field is negative on the lattice's faces and the surface is closed inside it.
  const double h = L / (n - 5);
  v.nx = static_cast<int>(std::ceil(2 * outer.x() / h)) + 5;
  v.ny = n;
  v.nz = static_cast<int>(std::ceil(top / h)) + 5;
  v.spacing = Eigen::Vector3d::Constant(h);
  v.origin = Eigen::Vector3d(-0.5 * (v.nx - 1) * h, -0.5 * (v.ny - 1) * h, -2 * h);
  v.values.resize(static_cast<size_t>(v.nx) * v.ny * v.nz);
  v.source =
      "skull phantom (" + std::to_string(n) + " samples over " + FormatDouble(sizeMm) + " mm)";
  tbb::parallel_for(0, v.nz, [&](int k) {
    for (int j = 0; j < v.ny; ++j)
      for (int i = 0; i < v.nx; ++i) {
        const Eigen::Vector3d p = v.origin + h * Eigen::Vector3d(i, j, k);
        v.values[static_cast<size_t>((static_cast<int64_t>(k) * v.ny + j) * v.nx + i)] =
            static_cast<float>(field(p));
      }
  });
  return v;
}

// ---------------------------------------------------------------------------------------------
// Rendering

namespace {

// The top crossing along the vertical line (x, y): the highest z with interpolant ≥ iso, or
// kNoHit (also outside the lattice).
double TopAlong(const Volume& v, double x, double y) {
  AxisCell ax, ay;
  if (!Locate((x - v.origin.x()) / v.spacing.x(), v.nx, ax) ||
      !Locate((y - v.origin.y()) / v.spacing.y(), v.ny, ay))
    return kNoHit;
  const Column col(v, ax, ay);
  int k = v.nz - 1;
  double above = col.at(k);
  if (above >= v.iso) return v.origin.z() + k * v.spacing.z();
  while (--k >= 0) {
    const double g = col.at(k);
    if (g >= v.iso) return v.origin.z() + (k + std::min((g - v.iso) / (g - above), 1.0)) * v.spacing.z();
    above = g;
  }
  return kNoHit;
}

}  // namespace

void RenderVolumeConservativeMaxInto(const Volume& v, GBuffer& buf) {
  const Grid& g = buf.grid;
  buf.depthHi = Raster<double>(g, kNoHit);
  if (g.empty() || v.nx <= 0 || v.ny <= 0 || v.nz <= 0) return;
  GBUF_CHECK(ValidLattice(v));
  const double lx0 = v.origin.x(), lx1 = v.origin.x() + (v.nx - 1) * v.spacing.x();
  const double ly0 = v.origin.y(), ly1 = v.origin.y() + (v.ny - 1) * v.spacing.y();
  // The corner lines' tops, shared by the four cells around each corner.
  const int cx = g.nx + 1, cy = g.ny + 1;
  std::vector<double> corner(static_cast<size_t>(cx) * cy, kNoHit);
  auto clampX = [&](double x) { return std::clamp(x, lx0, lx1); };
  auto clampY = [&](double y) { return std::clamp(y, ly0, ly1); };
  tbb::parallel_for(0, cy, [&](int j) {
    for (int i = 0; i < cx; ++i)
      corner[static_cast<size_t>(j) * cx + i] = TopAlong(v, clampX(g.x0 + i * g.h), clampY(g.y0 + j * g.h));
  });
  // The lattice lines strictly inside [a, b] along one axis (origin o, spacing s, n samples).
  auto inner = [](double a, double b, double o, double s, int n, std::vector<double>& out) {
    out.clear();
    const int k0 = std::max(0, static_cast<int>(std::floor((a - o) / s)) + 1);
    const int k1 = std::min(n - 1, static_cast<int>(std::ceil((b - o) / s)) - 1);
    for (int k = k0; k <= k1; ++k) {
      const double x = o + k * s;
      if (x > a && x < b) out.push_back(x);
    }
  };
  tbb::parallel_for(0, g.ny, [&](int j) {
    std::vector<double> xs, ys;
    const double y0 = g.y0 + j * g.h, y1 = y0 + g.h;
    for (int i = 0; i < g.nx; ++i) {
      const double x0 = g.x0 + i * g.h, x1 = x0 + g.h;
      if (x1 < lx0 || x0 > lx1 || y1 < ly0 || y0 > ly1) continue;
      double top = std::max({corner[static_cast<size_t>(j) * cx + i], corner[static_cast<size_t>(j) * cx + i + 1],
                             corner[static_cast<size_t>(j + 1) * cx + i], corner[static_cast<size_t>(j + 1) * cx + i + 1]});
      // Lattice lines crossing the cell split it into sub-rectangles whose corners are the
      // cell's corners, the crossings with its edges and the lattice nodes inside it.
      inner(x0, x1, v.origin.x(), v.spacing.x(), v.nx, xs);
      inner(y0, y1, v.origin.y(), v.spacing.y(), v.ny, ys);
      if (!xs.empty() || !ys.empty()) {
        xs.push_back(clampX(x0));
        xs.push_back(clampX(x1));
        ys.push_back(clampY(y0));
        ys.push_back(clampY(y1));
        for (double x : xs)
          for (double y : ys) top = std::max(top, TopAlong(v, x, y));
      }
      if (top != kNoHit) buf.depthHi.at(i, j) = top + kConservativeSlackMm;
    }
  });
}


GBuffer RenderVolume(const Volume& v, const Grid& grid, int32_t objectId,
                     VolumeRenderStats* stats) {
  GBuffer buf = GBuffer::Empty(grid);
  VolumeRenderStats total;
  total.pixels = grid.empty() ? 0 : grid.size();
  if (grid.empty() || v.nx <= 0 || v.ny <= 0 || v.nz <= 0) {
    if (stats) *stats = total;
    return buf;
  }
  GBUF_CHECK(ValidLattice(v));
  const int nx = v.nx, ny = v.ny, nz = v.nz;
  const int64_t layer = static_cast<int64_t>(nx) * ny;

  // Per lattice column, the highest layer whose sample is ≥ iso (−1: none). Along a ray in the
  // x/y cell of four columns, the interpolant at layer k is a convex combination of the four
  // samples of that layer, so it is < iso above the highest of their four tops: the march
  // starts there, and a cell column whose four tops are −1 is skipped outright.
  std::vector<int> colTop(static_cast<size_t>(layer), -1);
  tbb::parallel_for(0, ny, [&](int j) {
    int* top = colTop.data() + static_cast<int64_t>(j) * nx;
    for (int k = nz - 1; k >= 0; --k) {
      const float* row = v.values.data() + k * layer + static_cast<int64_t>(j) * nx;
      for (int i = 0; i < nx; ++i)
        if (top[i] < 0 && row[i] >= v.iso) top[i] = k;
    }
  });

  std::atomic<int64_t> hits{0}, cells{0};
  tbb::parallel_for(0, grid.ny, [&](int j) {
    AxisCell ay;
    if (!Locate((grid.cy(j) - v.origin.y()) / v.spacing.y(), ny, ay)) return;
    int64_t rowHits = 0, rowCells = 0;
    for (int i = 0; i < grid.nx; ++i) {
      AxisCell ax;
      if (!Locate((grid.cx(i) - v.origin.x()) / v.spacing.x(), nx, ax)) continue;
      const auto top = [&](int ci, int cj) { return colTop[static_cast<size_t>(cj) * nx + ci]; };
      const int kStart =
          std::max({top(ax.c, ay.c), top(ax.c1, ay.c), top(ax.c, ay.c1), top(ax.c1, ay.c1)});
      if (kStart < 0) continue;
      const Column col(v, ax, ay);

      // March down from the layer above kStart (rounding in the bilinear blend could lift it
      // to iso; exactly, it is below). Within the z cell [k, k+1] the interpolant on this
      // vertical line is linear in z, so the crossing is found exactly, up to rounding.
      int k = std::min(kStart + 1, nz - 1);
      double above = col.at(k);
      ++rowCells;
      double zIndex = k;  // continuous z index of the crossing
      bool hit = above >= v.iso;
      const bool atTop = hit && k == nz - 1;
      while (!hit && --k >= 0) {
        const double g = col.at(k);
        ++rowCells;
        if (g >= v.iso) {
          // g + t (above − g) = iso with g ≥ iso > above: t ∈ [0, 1).
          zIndex = k + std::min((g - v.iso) / (g - above), 1.0);
          hit = true;
        }
        above = g;
      }
      if (!hit) continue;

      AxisCell az;
      az.c = std::min(static_cast<int>(zIndex), std::max(nz - 2, 0));
      az.c1 = std::min(az.c + 1, nz - 1);
      az.f = zIndex - az.c;
      // The solid cut by the top of the lattice: its surface there is the lattice's top face.
      Eigen::Vector3d n(0, 0, 1);
      if (!atTop) {
        const Eigen::Vector3d g = CellGradient(v, col, az);
        const double len = g.norm();
        if (len > 0 && std::isfinite(len)) n = -g / len;
      }
      buf.depth.at(i, j) = v.origin.z() + zIndex * v.spacing.z();
      buf.normal.at(i, j) =
          Normal3f{static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z())};
      buf.object.at(i, j) = objectId;
      const int64_t cell = (static_cast<int64_t>(az.c) * ny + ay.c) * nx + ax.c;
      buf.face.at(i, j) =
          cell <= std::numeric_limits<int32_t>::max() ? static_cast<int32_t>(cell) : kNoObject;
      ++rowHits;
    }
    hits += rowHits;
    cells += rowCells;
  });
  total.pixelsHit = hits;
  total.cellsVisited = cells;
  if (stats) *stats = total;
  return buf;
}

namespace {

// g(s) = c0 + c1 s + c2 s² + c3 s³ (Horner).
inline double Cubic(const double c[4], double s) { return ((c[3] * s + c[2]) * s + c[1]) * s + c[0]; }

// The first s in [0, len] where the cubic reaches 0 from below (g(0) < 0 assumed), or −1: the
// derivative's roots split [0, len] into monotone pieces, and the first piece whose end is ≥ 0 holds
// the crossing, found by bisection to the last bits.
double FirstRise(const double c[4], double len) {
  double cuts[4] = {0, len, len, len};
  int n = 1;
  const double a = 3 * c[3], b = 2 * c[2], cc = c[1];
  auto keep = [&](double r) {
    if (r > 0 && r < len) cuts[n++] = r;
  };
  if (a == 0) {
    if (b != 0) keep(-cc / b);
  } else {
    const double disc = b * b - 4 * a * cc;
    if (disc >= 0) {
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      keep(q / a);
      if (q != 0) keep(cc / q);
    }
  }
  if (n == 3 && cuts[2] < cuts[1]) std::swap(cuts[1], cuts[2]);  // at most two roots
  cuts[n++] = len;
  for (int k = 0; k + 1 < n; ++k) {
    double lo = cuts[k], hi = cuts[k + 1];
    if (!(Cubic(c, hi) >= 0)) continue;
    if (Cubic(c, lo) >= 0) return lo;
    for (int it = 0; it < 200 && hi - lo > 0; ++it) {
      const double m = 0.5 * (lo + hi);
      if (m <= lo || m >= hi) break;
      (Cubic(c, m) >= 0 ? hi : lo) = m;
    }
    return hi;
  }
  return -1;
}

}  // namespace

GBuffer RenderVolumeView(const Volume& v, const ViewRays& rays, const Grid& grid, int32_t objectId,
                         VolumeRenderStats* stats) {
  if (rays.IsTopOrtho()) return RenderVolume(v, grid, objectId, stats);
  GBuffer buf = GBuffer::Empty(grid);
  VolumeRenderStats total;
  total.pixels = grid.empty() ? 0 : grid.size();
  if (grid.empty() || v.nx < 2 || v.ny < 2 || v.nz < 2) {
    if (stats) *stats = total;
    return buf;
  }
  GBUF_CHECK(ValidLattice(v));
  const int n[3] = {v.nx, v.ny, v.nz};
  const int64_t stride[3] = {1, v.nx, static_cast<int64_t>(v.nx) * v.ny};
  const float* val = v.values.data();
  std::atomic<int64_t> hits{0}, cells{0};
  tbb::parallel_for(0, grid.ny, [&](int j) {
    int64_t rowHits = 0, rowCells = 0;
    for (int i = 0; i < grid.nx; ++i) {
      const double u = grid.cx(i), w = grid.cy(j);
      // The view line o + s·d, s growing away from the viewer (view z = −s), in lattice indices.
      const Eigen::Vector3d ov = rays.perspective ? Eigen::Vector3d::Zero() : Eigen::Vector3d(u, w, 0);
      const Eigen::Vector3d dv = rays.perspective ? Eigen::Vector3d(u, w, -1) : Eigen::Vector3d(0, 0, -1);
      const Eigen::Vector3d qo = (rays.ToWorld(ov) - v.origin).cwiseQuotient(v.spacing);
      const Eigen::Vector3d dq = (rays.R * dv).cwiseQuotient(v.spacing);
      double s0 = rays.perspective ? rays.nearMm : -INFINITY, s1 = INFINITY;
      int entryAxis = -1;  // the lattice face the line enters by (−1: the near plane or none)
      bool miss = false;
      for (int k = 0; k < 3 && !miss; ++k) {
        const double hi = n[k] - 1;
        if (dq[k] == 0) {
          miss = !(qo[k] >= 0 && qo[k] <= hi);
          continue;
        }
        double a = (0 - qo[k]) / dq[k], b = (hi - qo[k]) / dq[k];
        if (a > b) std::swap(a, b);
        if (a > s0) {
          s0 = a;
          entryAxis = k;
        }
        s1 = std::min(s1, b);
      }
      if (miss || !(s0 <= s1)) continue;
      int c[3], step[3];
      double tNext[3], tDelta[3];
      for (int k = 0; k < 3; ++k) {
        const double q = qo[k] + s0 * dq[k];
        c[k] = std::clamp(static_cast<int>(std::floor(q)), 0, n[k] - 2);
        step[k] = dq[k] > 0 ? 1 : dq[k] < 0 ? -1 : 0;
        tNext[k] = dq[k] > 0 ? (c[k] + 1 - qo[k]) / dq[k] : dq[k] < 0 ? (c[k] - qo[k]) / dq[k] : INFINITY;
        tDelta[k] = dq[k] != 0 ? std::fabs(1 / dq[k]) : INFINITY;
      }
      double sHit = 0;
      bool atEntry = false;
      int64_t hitCell = -1;
      double sa = s0;
      for (;;) {
        const double sb = std::min({tNext[0], tNext[1], tNext[2], s1});
        ++rowCells;
        const int64_t base = c[0] * stride[0] + c[1] * stride[1] + c[2] * stride[2];
        double k8[8];
        double mx = -INFINITY;
        for (int m = 0; m < 8; ++m) {
          k8[m] = val[base + ((m & 1) ? stride[0] : 0) + ((m & 2) ? stride[1] : 0) + ((m & 4) ? stride[2] : 0)];
          mx = std::max(mx, k8[m]);
        }
        if (mx >= v.iso) {
          // The trilinear interpolant along the piece is a cubic in s' = s − sa: expand it in the
          // monomials 1, x, y, z, xy, xz, yz, xyz of the cell fractions, each linear in s'.
          const double x0 = qo[0] + sa * dq[0] - c[0], y0 = qo[1] + sa * dq[1] - c[1], z0 = qo[2] + sa * dq[2] - c[2];
          const double x1 = dq[0], y1 = dq[1], z1 = dq[2];
          const double k0 = k8[0], kx = k8[1] - k8[0], ky = k8[2] - k8[0], kz = k8[4] - k8[0];
          const double kxy = k8[3] - k8[2] - k8[1] + k8[0], kxz = k8[5] - k8[4] - k8[1] + k8[0];
          const double kyz = k8[6] - k8[4] - k8[2] + k8[0];
          const double kxyz = k8[7] - k8[6] - k8[5] - k8[3] + k8[4] + k8[2] + k8[1] - k8[0];
          double cf[4] = {k0 - v.iso + kx * x0 + ky * y0 + kz * z0, kx * x1 + ky * y1 + kz * z1, 0, 0};
          auto prod2 = [&](double a0, double a1, double b0, double b1, double k) {
            cf[0] += k * a0 * b0;
            cf[1] += k * (a0 * b1 + a1 * b0);
            cf[2] += k * a1 * b1;
          };
          prod2(x0, x1, y0, y1, kxy);
          prod2(x0, x1, z0, z1, kxz);
          prod2(y0, y1, z0, z1, kyz);
          const double p0 = x0 * y0, p1 = x0 * y1 + x1 * y0, p2 = x1 * y1;
          cf[0] += kxyz * p0 * z0;
          cf[1] += kxyz * (p0 * z1 + p1 * z0);
          cf[2] += kxyz * (p1 * z1 + p2 * z0);
          cf[3] += kxyz * p2 * z1;
          bool found = false;
          if (sa == s0 && cf[0] >= 0) {
            sHit = s0;
            atEntry = found = true;
          } else {
            const double r = FirstRise(cf, sb - sa);
            if (r >= 0) sHit = sa + r, found = true;  // (orthographic s may be negative)
          }
          if (found) {
            hitCell = base;
            break;
          }
        }
        if (sb >= s1) break;
        int k = 0;
        if (tNext[1] < tNext[k]) k = 1;
        if (tNext[2] < tNext[k]) k = 2;
        c[k] += step[k];
        if (c[k] < 0 || c[k] > n[k] - 2) break;
        tNext[k] += tDelta[k];
        sa = sb;
      }
      if (hitCell < 0) continue;
      const Eigen::Vector3d pv = ov + sHit * dv;
      Eigen::Vector3d nv(0, 0, 1);
      if (atEntry && entryAxis >= 0) {
        Eigen::Vector3d nw = Eigen::Vector3d::Zero();
        nw[entryAxis] = dq[entryAxis] > 0 ? -1 : 1;  // the lattice face the line enters by
        nv = rays.DirToView(nw);
      } else if (!atEntry) {
        const Eigen::Vector3d g = v.Gradient(rays.ToWorld(pv));
        const double len = g.norm();
        if (len > 0 && std::isfinite(len)) nv = rays.DirToView(-g / len);
      }
      if (nv.dot(rays.TowardViewer(u, w)) < 0) nv = -nv;
      buf.depth.at(i, j) = pv.z();
      buf.normal.at(i, j) = Normal3f{static_cast<float>(nv.x()), static_cast<float>(nv.y()), static_cast<float>(nv.z())};
      buf.object.at(i, j) = objectId;
      buf.face.at(i, j) = hitCell <= std::numeric_limits<int32_t>::max() ? static_cast<int32_t>(hitCell) : kNoObject;
      ++rowHits;
    }
    hits += rowHits;
    cells += rowCells;
  });
  total.pixelsHit = hits;
  total.cellsVisited = cells;
  if (stats) *stats = total;
  return buf;
}

}  // namespace gbuf

#include "gbuf/rasterize.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>

#include "gbuf/predicates.h"

namespace gbuf {

namespace {

// Sign of the edge function of a→b at p + (ε, ε²) for infinitesimal ε, when p is exactly on
// the line: sign of (b − a) × (1, ε) = −(by − ay) + ε (bx − ax). Antisymmetric in (a, b), so
// the two triangles sharing an edge always disagree, and p + (ε, ε²) lies on no edge line at all.
inline int TieSign(double ax, double ay, double bx, double by) {
  if (by != ay) return by < ay ? 1 : -1;
  return bx > ax ? 1 : -1;
}

inline bool EdgeCovers(double ax, double ay, double bx, double by, double px, double py) {
  int s = Orient2dSign(ax, ay, bx, by, px, py);
  if (s == 0) s = TieSign(ax, ay, bx, by);
  return s > 0;
}

// floor/ceil of a pixel coordinate, clamped before the cast (no UB for huge values).
inline int ClampedFloor(double v, int lo, int hi) { return ClampIndex(std::floor(v), lo, hi); }
inline int ClampedCeil(double v, int lo, int hi) { return ClampIndex(std::ceil(v), lo, hi); }

struct Tri {
  double ax, ay, az, bx, by, bz, cx, cy, cz;  // counter-clockwise seen from above
  Normal3f n;                                  // as the file winds it
  int32_t face;
  double ymin, ymax, xmin, xmax;
};

// Rows [j0, j1) of grid g; `buf` holds g's rows from `row0` on (its row j − row0 is g's row j).
void DrawTri(const Tri& t, const Grid& g, int j0, int j1, int32_t object, GBuffer& buf, int row0) {
  // Candidate pixel ranges, widened by one: the exact test decides, rounding here cannot drop one.
  const int i0 = ClampedFloor((t.xmin - g.x0) / g.h - 0.5, 0, g.nx - 1);
  const int i1 = ClampedCeil((t.xmax - g.x0) / g.h - 0.5, -1, g.nx - 1);
  const int ja = ClampedFloor((t.ymin - g.y0) / g.h - 0.5, j0, j1 - 1);
  const int jb = ClampedCeil((t.ymax - g.y0) / g.h - 0.5, j0 - 1, j1 - 1);
  for (int j = ja; j <= jb; ++j) {
    const double py = g.cy(j);
    const int bj = j - row0;
    double* drow = buf.depth.row(bj);
    for (int i = i0; i <= i1; ++i) {
      const double px = g.cx(i);
      if (!EdgeCovers(t.ax, t.ay, t.bx, t.by, px, py) ||
          !EdgeCovers(t.bx, t.by, t.cx, t.cy, px, py) ||
          !EdgeCovers(t.cx, t.cy, t.ax, t.ay, px, py))
        continue;
      // Barycentric weights: edge functions opposite each vertex, clamped at 0.
      const double wa = std::max(0.0, (t.cx - t.bx) * (py - t.by) - (t.cy - t.by) * (px - t.bx));
      const double wb = std::max(0.0, (t.ax - t.cx) * (py - t.cy) - (t.ay - t.cy) * (px - t.cx));
      const double wc = std::max(0.0, (t.bx - t.ax) * (py - t.ay) - (t.by - t.ay) * (px - t.ax));
      const double ws = wa + wb + wc;
      const double z = ws > 0 ? (wa * t.az + wb * t.bz + wc * t.cz) / ws
                              : std::max({t.az, t.bz, t.cz});
      if (z > drow[i]) {
        drow[i] = z;
        buf.normal.at(i, bj) = t.n;
        buf.face.at(i, bj) = t.face;
        buf.object.at(i, bj) = object;
      }
    }
  }
}

}  // namespace

bool CoversPoint(double ax, double ay, double bx, double by, double cx, double cy, double px,
                 double py) {
  const int o = Orient2dSign(ax, ay, bx, by, cx, cy);
  if (o == 0) return false;
  if (o < 0) {
    std::swap(bx, cx);
    std::swap(by, cy);
  }
  return EdgeCovers(ax, ay, bx, by, px, py) && EdgeCovers(bx, by, cx, cy, px, py) &&
         EdgeCovers(cx, cy, ax, ay, px, py);
}

namespace {

// Renders rows [row0, row0 + buf's rows) of grid g into buf (pixel centres g's).
void RenderRowsInto(const Mesh& mesh, const Grid& g, int row0, GBuffer& buf, const RenderOptions& opt,
                    RenderStats* stats) {
  const int rows = buf.grid.ny;
  std::vector<Tri> tris;
  tris.reserve(mesh.triangles.size());
  int64_t edgeOn = 0;
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Eigen::Vector3d& a = mesh.v(static_cast<int>(f), 0);
    Eigen::Vector3d b = mesh.v(static_cast<int>(f), 1);
    Eigen::Vector3d c = mesh.v(static_cast<int>(f), 2);
    const int o = Orient2dSign(a.x(), a.y(), b.x(), b.y(), c.x(), c.y());
    if (o == 0) {
      ++edgeOn;
      continue;
    }
    Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    if (len > 0) n /= len;
    if (o < 0) std::swap(b, c);
    Tri t{a.x(), a.y(), a.z(), b.x(), b.y(), b.z(), c.x(), c.y(), c.z(),
          Normal3f{static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z())},
          static_cast<int32_t>(f),
          std::min({a.y(), b.y(), c.y()}), std::max({a.y(), b.y(), c.y()}),
          std::min({a.x(), b.x(), c.x()}), std::max({a.x(), b.x(), c.x()})};
    if (t.xmax < g.x0 || t.xmin > g.x1() || t.ymax < g.y0 + row0 * g.h || t.ymin > g.y0 + (row0 + rows) * g.h) continue;
    tris.push_back(t);
  }

  // Bin triangles into bands of rows; bands are independent, so they run in parallel.
  constexpr int kBand = 32;
  // (Bands of the buffer's rows; a pixel sees its triangles in index order whatever the bands.)
  const int nb = (rows + kBand - 1) / kBand;
  std::vector<std::vector<int32_t>> bins(static_cast<size_t>(nb));
  for (size_t k = 0; k < tris.size(); ++k) {
    const int b0 = (ClampedFloor((tris[k].ymin - g.y0) / g.h - 0.5, row0, row0 + rows - 1) - row0) / kBand;
    const int b1 = (ClampedCeil((tris[k].ymax - g.y0) / g.h - 0.5, row0, row0 + rows - 1) - row0) / kBand;
    for (int b = b0; b <= b1; ++b) bins[static_cast<size_t>(b)].push_back(static_cast<int32_t>(k));
  }
  tbb::parallel_for(0, nb, [&](int b) {
    const int j0 = row0 + b * kBand, j1 = row0 + std::min(rows, b * kBand + kBand);
    for (int32_t k : bins[static_cast<size_t>(b)])
      DrawTri(tris[static_cast<size_t>(k)], g, j0, j1, opt.objectId, buf, row0);
  });

  RenderStats s;
  s.pixels = buf.grid.size();
  s.trianglesDrawn = static_cast<int64_t>(tris.size());
  s.trianglesEdgeOn = edgeOn;
  bool first = true;
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double z = buf.depth.at(i, j);
      if (z == kNoHit) continue;
      ++s.pixelsHit;
      if (buf.normal.at(i, j).z < 0) ++s.backFacingPixels;
      s.zMin = first ? z : std::min(s.zMin, z);
      s.zMax = first ? z : std::max(s.zMax, z);
      first = false;
    }
  if (stats) *stats = s;
}

}  // namespace

void RenderMeshInto(const Mesh& mesh, GBuffer& buf, const RenderOptions& opt, RenderStats* stats) {
  RenderRowsInto(mesh, buf.grid, 0, buf, opt, stats);
}

GBuffer RenderMeshRows(const Mesh& mesh, const Grid& whole, int row0, int rows, const RenderOptions& opt) {
  GBuffer buf = GBuffer::Empty(whole.Sub(0, row0, whole.nx, rows));
  RenderRowsInto(mesh, whole, row0, buf, opt, nullptr);
  return buf;
}

namespace {

// Sutherland–Hodgman in 3-D against the half-space where s·(coord − c) ≤ 0 along axis 0 (x) or
// 1 (y); the clipped polygon keeps exact z interpolation along the cut edges.
int ClipAxis(const Eigen::Vector3d* in, int n, int axis, double c, double s, Eigen::Vector3d* out) {
  int m = 0;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d& p = in[k];
    const Eigen::Vector3d& q = in[(k + 1) % n];
    const double dp = s * (p[axis] - c), dq = s * (q[axis] - c);
    if (dp <= 0) out[m++] = p;
    if ((dp < 0 && dq > 0) || (dp > 0 && dq < 0)) {
      const double t = dp / (dp - dq);
      out[m++] = p + t * (q - p);
    }
  }
  return m;
}

}  // namespace

void RenderConservativeMaxInto(const Mesh& mesh, GBuffer& buf) {
  const Grid& g = buf.grid;
  if (buf.depthHi.empty()) buf.depthHi = Raster<double>(g, kNoHit);
  constexpr int kBand = 32;
  const int nb = (g.ny + kBand - 1) / kBand;
  std::vector<std::vector<int32_t>> bins(static_cast<size_t>(nb));
  const int nt = static_cast<int>(mesh.triangles.size());
  for (int t = 0; t < nt; ++t) {
    const double ylo = std::min({mesh.v(t, 0).y(), mesh.v(t, 1).y(), mesh.v(t, 2).y()});
    const double yhi = std::max({mesh.v(t, 0).y(), mesh.v(t, 1).y(), mesh.v(t, 2).y()});
    if (yhi < g.y0 - 1 || ylo > g.y1() + 1) continue;
    const int b0 = ClampedFloor((ylo - g.y0) / g.h - 1, 0, g.ny - 1) / kBand;
    const int b1 = ClampedCeil((yhi - g.y0) / g.h + 1, 0, g.ny - 1) / kBand;
    for (int b = b0; b <= b1; ++b) bins[static_cast<size_t>(b)].push_back(t);
  }
  tbb::parallel_for(0, nb, [&](int b) {
    const int j0 = b * kBand, j1 = std::min(g.ny, j0 + kBand);
    for (int32_t t : bins[static_cast<size_t>(b)]) {
      const Eigen::Vector3d tri[3] = {mesh.v(t, 0), mesh.v(t, 1), mesh.v(t, 2)};
      const double xlo = std::min({tri[0].x(), tri[1].x(), tri[2].x()}), xhi = std::max({tri[0].x(), tri[1].x(), tri[2].x()});
      const double ylo = std::min({tri[0].y(), tri[1].y(), tri[2].y()}), yhi = std::max({tri[0].y(), tri[1].y(), tri[2].y()});
      // Cells whose closed square (grown by the slack) meets the triangle's bounding box.
      const int i0 = ClampedFloor((xlo - kConservativeSlackMm - g.x0) / g.h, 0, g.nx - 1);
      const int i1 = ClampedFloor((xhi + kConservativeSlackMm - g.x0) / g.h, -1, g.nx - 1);
      const int ja = ClampedFloor((ylo - kConservativeSlackMm - g.y0) / g.h, j0, j1 - 1);
      const int jb = ClampedFloor((yhi + kConservativeSlackMm - g.y0) / g.h, j0 - 1, j1 - 1);
      for (int j = ja; j <= jb; ++j) {
        const double cy0 = g.y0 + j * g.h - kConservativeSlackMm, cy1 = g.y0 + (j + 1) * g.h + kConservativeSlackMm;
        Eigen::Vector3d a[8], c[8];
        int n = ClipAxis(tri, 3, 1, cy0, -1, a);
        n = ClipAxis(a, n, 1, cy1, 1, c);
        if (n == 0) continue;
        double* row = buf.depthHi.row(j);
        for (int i = i0; i <= i1; ++i) {
          const double cx0 = g.x0 + i * g.h - kConservativeSlackMm, cx1 = g.x0 + (i + 1) * g.h + kConservativeSlackMm;
          Eigen::Vector3d d[8], e[8];
          int m = ClipAxis(c, n, 0, cx0, -1, d);
          m = ClipAxis(d, m, 0, cx1, 1, e);
          // Raised by the slack too: the point-sampled plane may round an ulp above a clipped vertex.
          for (int k = 0; k < m; ++k) row[i] = std::max(row[i], e[k].z() + kConservativeSlackMm);
        }
      }
    }
  });
}

GBuffer RenderMesh(const Mesh& mesh, const Grid& grid, const RenderOptions& opt,
                   RenderStats* stats) {
  GBuffer buf = GBuffer::Empty(grid);
  RenderMeshInto(mesh, buf, opt, stats);
  return buf;
}

}  // namespace gbuf

// The general path of the exact inverse offset (any profile of revolution): every edge's and
// vertex's contact regions as convex hulls in per-thread arenas (regions.cpp), the primitives
// listed per band of rows, and per band the facet, vertex and edge cases, each evaluated with
// the oracle's own formulas over its region's row spans.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <vector>

#include "buckets.h"
#include "cam/drop_cutter.h"
#include "cam/envelope.h"
#include "context.h"
#include "lanes.h"
#include "regions.h"

namespace cam::exact {

namespace {

// One band of rows [jb0, jb1] of the general path's raster, with its evaluation counters.
struct GeneralBand {
  const Context& ctx;
  gbuf::Raster<double>& out;
  bool axisArc;
  double arcR, arcTc;                // the profile's arc on the axis, where axisArc
  const std::vector<double>& kinks;  // the radii of the profile's kinks
  int jb0, jb1;
  int64_t cf = 0, ce = 0, cv = 0;  // samples evaluated: facets, edges, vertices

  // The rows of [ylo, yhi] within this band.
  void BandRows(double ylo, double yhi, int& j0, int& j1) const {
    Rows(ctx.grid, ylo, yhi, j0, j1);
    j0 = std::max(j0, jb0);
    j1 = std::min(j1, jb1);
  }
  void RasterFacet(const Facet& F);
  void RasterVertex(const Vertex& V);
  void RasterEdge(const Edge& E);
};

// The facet case: the translated triangle's row spans, the inside test near its ends.
void GeneralBand::RasterFacet(const Facet& F) {
  const Lattice& grid = ctx.grid;
  const double pad = ctx.pad, scale = ctx.scale;
  int j0, j1;
  BandRows(F.y0, F.y1, j0, j1);
  if (j0 > j1) return;
  const Vector3d &fa = F.a, &fbv = F.b, &fc = F.c;
  const FacetContact& f = F.f;
  // The translated triangle's row spans (grown by the padding; the inside test decides).
  const Vector2d tri[3] = {{fa.x() + f.ox, fa.y() + f.oy}, {fbv.x() + f.ox, fbv.y() + f.oy},
                           {fc.x() + f.ox, fc.y() + f.oy}};
  for (int j = j0; j <= j1; ++j) {
    const double py = grid.cy(j);
    double xlo, xhi;
    if (!PolySpan(tri, 3, pad + 1e-12 * scale, py, xlo, xhi)) continue;
    int i0, i1;
    Cols(grid, xlo, xhi, i0, i1);
    double* row = out.row(j);
    // The triangle's own span at the contact's y: samples well inside it skip the (watertight,
    // slower) inside test, samples well outside are dropped, the few near its ends take it.
    const double cy = py - f.oy;
    double sl = kInf, sr = -kInf;
    const Vector3d* tv[3] = {&fa, &fbv, &fc};
    for (int e = 0; e < 3; ++e) {
      const Vector3d &P = *tv[e], &Q = *tv[(e + 1) % 3];
      if (!((P.y() <= cy && cy <= Q.y()) || (Q.y() <= cy && cy <= P.y()))) continue;
      if (P.y() == Q.y()) {
        sl = std::min({sl, P.x(), Q.x()});
        sr = std::max({sr, P.x(), Q.x()});
        continue;
      }
      const double x = std::clamp(P.x() + (cy - P.y()) * (Q.x() - P.x()) / (Q.y() - P.y()), std::min(P.x(), Q.x()),
                                  std::max(P.x(), Q.x()));
      sl = std::min(sl, x);
      sr = std::max(sr, x);
    }
    const bool span = sl <= sr;
    const double eps = 1e-9 * scale;
    for (int i = i0; i <= i1; ++i) {
      const double px = grid.cx(i);
      const double cx = px - f.ox;
      ++cf;
      if (span && (cx < sl - eps || cx > sr + eps)) continue;
      if (!(span && cx > sl + eps && cx < sr - eps) && !InsideTriangleXY(cx, cy, fa, fbv, fc)) continue;
      const double zc = fa.z() - (f.n.x() * (cx - fa.x()) + f.n.y() * (cy - fa.y())) / f.n.z();
      const double val = std::clamp(zc, f.zlo, f.zhi) - f.tr;
      if (val > row[i]) row[i] = val;
    }
  }
}

// The vertex case: the smooth region and the kink circles.
void GeneralBand::RasterVertex(const Vertex& V) {
  const Lattice& grid = ctx.grid;
  const gbuf::Mesh& mesh = ctx.mesh;
  const Profile& prof = ctx.prof;
  const Vec<int32_t>& nlist = ctx.nlist;
  const double pad = ctx.pad, h = ctx.h, R = ctx.R;
  const double R2 = R * R;
  int j0, j1;
  BandRows(V.y0, V.y1, j0, j1);
  auto eval = [&](int i, int j, double* row) {
    const double px = grid.cx(i), py = grid.cy(j);
    const double dx = px - V.p.x(), dy = py - V.p.y(), d2 = dx * dx + dy * dy;
    ++cv;
    if (std::fabs(d2 - R2) <= 1e-9 * R2) {
      // At the rim itself: decide reach as the oracle does, through the end points of the
      // incident edges (the same rounding), not by this distance.
      const Vector3d nv(V.p.x(), V.p.y(), -V.p.z());
      for (int32_t q = V.nbr0; q < V.nbr1; ++q) {
        const Vector3d& w = mesh.vertices[static_cast<size_t>(nlist[static_cast<size_t>(q)])];
        const double val = -SegmentLowerEnvelope(prof, px, py, nv, Vector3d(w.x(), w.y(), -w.z())).value;
        if (val > row[i]) row[i] = val;
      }
      return;
    }
    if (d2 > R2) return;
    const double val = V.p.z() - (axisArc ? arcTc - std::sqrt(std::max(0.0, arcR * arcR - d2))
                                          : prof.Height(std::sqrt(d2)));
    if (val > row[i]) row[i] = val;
  };
  // Ball-like tools: the sphere is cheap next to a row's polygon span, so each row takes the
  // region's whole x-extent (a vertex evaluated beyond its region is still a real contact,
  // never above exact).
  int blo = 0, bhi = -1;
  if (axisArc && V.reg1 > V.reg0) {
    double x0 = kInf, x1 = -kInf;
    for (int32_t b = V.reg0; b < V.reg1; ++b) {
      const Region& rg = V.ar->regions[static_cast<size_t>(b)];
      for (int32_t q = rg.p0; q < rg.p1; ++q) {
        x0 = std::min(x0, V.ar->pts[static_cast<size_t>(q)].x() - rg.e);
        x1 = std::max(x1, V.ar->pts[static_cast<size_t>(q)].x() + rg.e);
      }
    }
    Cols(grid, x0, x1, blo, bhi);
  }
  for (int j = j0; j <= j1; ++j) {
    double* row = out.row(j);
    const double py = grid.cy(j);
    const double dy = py - V.p.y(), dy2 = dy * dy;
    for (int32_t b = V.reg0; b < V.reg1; ++b) {
      int lo = blo, hi = bhi;
      if (!axisArc) {
        const Region& rg = V.ar->regions[static_cast<size_t>(b)];
        double xlo, xhi;
        if (!PolySpan(&V.ar->pts[static_cast<size_t>(rg.p0)], rg.p1 - rg.p0, rg.e, py, xlo, xhi)) continue;
        Cols(grid, xlo, xhi, lo, hi);
      } else if (b > V.reg0) {
        break;  // one box covers all its regions
      }
      if (lo > hi) continue;
      if (!axisArc) {
        for (int i = lo; i <= hi; ++i) eval(i, j, row);
        continue;
      }
      // Ball-like: the interior in one branch-free pass, the rim band (where the oracle's own
      // rounding decides reach) through eval.
      cv += hi - lo + 1;
      SphereRow(row, lo, hi, grid.x0, h, grid.hx, V.p.x(), dy2, V.p.z() - arcTc, arcR * arcR, R2 * (1 - 1e-9));
      if (dy2 > R2 * (1 + 1e-9)) continue;
      const double xa = std::sqrt(std::max(0.0, R2 * (1 - 1e-9) - dy2)) * (1 - 1e-12);
      const double xb = std::sqrt(R2 * (1 + 1e-9) - dy2) * (1 + 1e-12) + 1e-12 * (1 + std::fabs(V.p.x()));
      for (int side : {-1, 1}) {
        int a0, a1;
        Cols(grid, side > 0 ? V.p.x() + xa : V.p.x() - xb, side > 0 ? V.p.x() + xb : V.p.x() - xa, a0, a1);
        a0 = std::max(a0, lo);
        a1 = std::min(a1, hi);
        for (int i = a0; i <= a1; ++i) {
          const double dx = grid.cx(i) - V.p.x(), d2 = dx * dx + dy2;
          if (d2 >= R2 * (1 - 1e-9)) {
            eval(i, j, row);
            --cv;  // counted above
          }
        }
      }
    }
    if (V.kinks) {
      const double dy = py - V.p.y();
      for (double rk : kinks) {
        // Samples within `pad` of the circle of radius rk: two short runs per row.
        const double ro = rk + pad, ri = std::max(0.0, rk - pad);
        if (std::fabs(dy) > ro) continue;
        const double xo = std::sqrt(std::max(0.0, ro * ro - dy * dy));
        const double xi = std::fabs(dy) < ri ? std::sqrt(ri * ri - dy * dy) : 0.0;
        for (int side : {-1, 1}) {
          int a0, a1;
          const double u0 = side > 0 ? V.p.x() + xi : V.p.x() - xo;
          const double u1 = side > 0 ? V.p.x() + xo : V.p.x() - xi;
          Cols(grid, u0, u1, a0, a1);
          for (int i = a0; i <= a1; ++i) eval(i, j, row);
        }
      }
    }
  }
}

// The edge case (last in a band: by now most samples hold their final value and the cheap bound
// rejects): the oracle's segment envelope where the tool's reach can still raise a sample.
void GeneralBand::RasterEdge(const Edge& E) {
  const Lattice& grid = ctx.grid;
  const Profile& prof = ctx.prof;
  const double R = ctx.R;
  const double R2 = R * R;
  int j0, j1;
  BandRows(E.y0, E.y1, j0, j1);
  const double Eax = E.na.x(), Eay = E.na.y(), Eex = E.nb.x() - E.na.x(), Eey = E.nb.y() - E.na.y();
  const double L2 = Eex * Eex + Eey * Eey;
  for (int j = j0; j <= j1; ++j) {
    const double py = grid.cy(j);
    double* row = out.row(j);
    for (int32_t bi = E.reg0; bi < E.reg1; ++bi) {
      const Region& rg = E.ar->regions[static_cast<size_t>(bi)];
      double xlo, xhi;
      if (!PolySpan(&E.ar->pts[static_cast<size_t>(rg.p0)], rg.p1 - rg.p0, rg.e, py, xlo, xhi)) continue;
      int i0, i1;
      Cols(grid, xlo, xhi, i0, i1);
      for (int i = i0; i <= i1; ++i) {
        const double px = grid.cx(i);
        const double s = std::clamp(((px - Eax) * Eex + (py - Eay) * Eey) / L2, 0.0, 1.0);
        const double qx = Eax + s * Eex - px, qy = Eay + s * Eey - py;
        const double d2 = qx * qx + qy * qy;
        // The envelope decides reach at the rim itself (its own rounding): pre-test with slack.
        if (d2 > R2 * (1 + 1e-9)) continue;
        const double tAt = axisArc ? arcTc - std::sqrt(std::max(0.0, arcR * arcR - std::min(d2, R2)))
                                   : prof.Height(std::min(std::sqrt(d2), R));
        if (E.zmax - tAt <= row[i]) continue;
        ++ce;
        const EnvelopeHit hit = SegmentLowerEnvelope(prof, px, py, E.na, E.nb);
        if (-hit.value > row[i]) row[i] = -hit.value;
      }
    }
  }
}

}  // namespace

void GeneralOffset(Context& ctx, gbuf::Raster<double>& out) {
  const Lattice& grid = ctx.grid;
  const Profile& prof = ctx.prof;
  const Vec<Half>& halves = ctx.halves;
  const Vec<int32_t>& groups = ctx.groups;
  const Vec<int32_t>& nstart = ctx.nstart;
  const Vec<Facet>& facets = ctx.facets;
  const double h = ctx.h;
  const int ne = ctx.ne(), nv = ctx.nv();
  ExactOffsetStats& st = ctx.st;
  const auto t0 = ctx.t0;
  const std::vector<double> kinks = prof.Kinks();
  std::vector<char> vertexNeeded(static_cast<size_t>(nv), 0);
  std::vector<char> edgeFlat(static_cast<size_t>(ne), 0);
  // Each thread's arena reserves room for every primitive (address space only: pages are touched
  // as they fill), so its vectors never grow and copy.
  const size_t nePrims = static_cast<size_t>(ne), nvPrims = static_cast<size_t>(nv);
  tbb::enumerable_thread_specific<Arena> arenas([&] {
    Arena A;
    A.edges.reserve(nePrims);
    A.verts.reserve(nvPrims);
    A.regions.reserve(2 * nePrims + 4 * nvPrims);
    A.pts.reserve(16 * nePrims + 24 * nvPrims);
    return A;
  });
  double arcR = 0, arcTc = 0;
  const bool axisArc = prof.IsAxisArc(&arcR, &arcTc);
  // Arcs of normals cut into pieces of sagitta at most a quarter pitch (ArcPoints, regions.h).
  const double phiMax = axisArc ? 2 * std::acos(std::max(0.0, 1 - 0.25 * h / std::max(arcR, 1e-300))) : 0;
  const ArcPoints arcPoints{arcR, phiMax};
  tbb::parallel_for(0, ne, [&](int g) { GeneralEdgeRegion(ctx, axisArc, arcPoints, arenas, edgeFlat, g); });
  for (int g = 0; g < ne; ++g)
    if (!edgeFlat[static_cast<size_t>(g)]) {
      const Half& H = halves[static_cast<size_t>(groups[g])];
      vertexNeeded[static_cast<size_t>(H.lo)] = vertexNeeded[static_cast<size_t>(H.hi)] = 1;
    }
  std::vector<const Edge*> edges;
  for (const Arena& A : arenas)
    for (const Edge& E : A.edges) edges.push_back(&E);
  st.edgesSkipped = ne - static_cast<int64_t>(edges.size());

  st.edgeSetupS = Since(t0) - st.facetSetupS;
  // ---- Vertices: the polygon of slope vectors no neighbour rises above. ----
  tbb::parallel_for(0, nv, [&](int v) {
    GeneralVertexRegion(ctx, axisArc, kinks, arcPoints, arenas, vertexNeeded, v);
  });
  std::vector<const Vertex*> verts;
  for (const Arena& A : arenas)
    for (const Vertex& V : A.verts) verts.push_back(&V);
  int64_t withNeighbours = 0;
  for (int v = 0; v < nv; ++v) withNeighbours += nstart[static_cast<size_t>(v)] != nstart[static_cast<size_t>(v) + 1];
  st.verticesSkipped = withNeighbours - static_cast<int64_t>(verts.size());
  st.vertexSetupS = Since(t0) - st.facetSetupS - st.edgeSetupS;
  st.facets = static_cast<int64_t>(facets.size());
  st.edges = static_cast<int64_t>(edges.size());
  st.vertices = static_cast<int64_t>(verts.size());

  // ---- Bands: each primitive listed in the bands of rows its region meets. ----
  const int nb = (grid.ny + kBandRows - 1) / kBandRows;
  const auto fb = BinBands(grid, nb, facets, [](const Facet& f, double& a, double& b) { a = f.y0; b = f.y1; });
  const auto eb = BinBands(grid, nb, edges, [](const Edge* e, double& a, double& b) { a = e->y0; b = e->y1; });
  const auto vb = BinBands(grid, nb, verts, [](const Vertex* v, double& a, double& b) { a = v->y0; b = v->y1; });

  const double tBins = Since(t0);
  st.binSetupS = tBins - st.facetSetupS - st.edgeSetupS - st.vertexSetupS;
  std::atomic<int64_t> nFacet{0}, nEdge{0}, nVertex{0};
  tbb::parallel_for(0, nb, [&](int band) {
    const int jb0 = band * kBandRows, jb1 = std::min(grid.ny, jb0 + kBandRows) - 1;
    GeneralBand B{ctx, out, axisArc, arcR, arcTc, kinks, jb0, jb1};
    for (int32_t k = fb.first[static_cast<size_t>(band)]; k < fb.first[static_cast<size_t>(band) + 1]; ++k)
      B.RasterFacet(facets[static_cast<size_t>(fb.second[static_cast<size_t>(k)])]);
    for (int32_t k = vb.first[static_cast<size_t>(band)]; k < vb.first[static_cast<size_t>(band) + 1]; ++k)
      B.RasterVertex(*verts[static_cast<size_t>(vb.second[static_cast<size_t>(k)])]);
    for (int32_t k = eb.first[static_cast<size_t>(band)]; k < eb.first[static_cast<size_t>(band) + 1]; ++k)
      B.RasterEdge(*edges[static_cast<size_t>(eb.second[static_cast<size_t>(k)])]);
    nFacet += B.cf;
    nEdge += B.ce;
    nVertex += B.cv;
  });
  st.facetEvals = nFacet;
  st.edgeEvals = nEdge;
  st.vertexEvals = nVertex;
  st.rasterS = Since(t0) - tBins;
}

}  // namespace cam::exact

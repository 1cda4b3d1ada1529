// The full-ball path's set-up and passes: see ball.h. Each primitive's region in closed form
// (edges: an oriented rectangle of centres; vertices: the exact box of their slope polygon's
// great-circle arcs), culled by the tile minima in the second pass.
#include "ball.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <vector>

#include "buckets.h"
#include "lanes.h"
#include "regions.h"

namespace cam::exact {

namespace {

// flags[k] = v where several threads may set the same flag (a plain byte store on x86).
inline void SetFlag(Vec<char>& flags, size_t k, char v) {
  std::atomic_ref<char>(flags[k]).store(v, std::memory_order_relaxed);
}

}  // namespace

BallPath::BallPath(Context& c, gbuf::Raster<double>& o)
    : ctx(c), out(o), mesh(c.mesh), prof(c.prof), grid(c.grid), floorZ(c.floorZ), scale(c.scale), pad(c.pad),
      flatTol(c.flatTol), tris(c.tris), halves(c.halves), groups(c.groups), nstart(c.nstart), nlist(c.nlist),
      hidden(c.hidden) {
  prof.IsAxisArc(&r, &tc);
  R = prof.radius();
  r2 = r * r, R2 = R * R;
  tip = prof.TipHeight();
  h = grid.h;
  nv = static_cast<int>(mesh.vertices.size());
  ne = static_cast<int>(groups.size()) - 1;
  ntri = mesh.triangles.size();
  mu = pad + kRelax * r;
  lim = R2 * (1 - 1e-9), limHi = R2 * (1 + 1e-9);
  tiny = 1e-12 * scale;
  nb = (grid.ny + kBandRows - 1) / kBandRows;
  ntx = (grid.nx + kTile - 1) / kTile;
  c0x = grid.c0x(), invh = 1 / h;
  c0y = grid.c0y();
  triUp.assign(ntri, 0);
  vertexNeeded.assign(static_cast<size_t>(nv), 0);
  vertUp.assign(static_cast<size_t>(nv), 1);
  edgeCls.assign(static_cast<size_t>(ne), 0);
  tileMin.assign(static_cast<size_t>(nb) * static_cast<size_t>(ntx), -kInf);
  ncx = (ntx + kCoarse - 1) / kCoarse, ncy = (nb + kCoarse - 1) / kCoarse;
  coarseMin.assign(static_cast<size_t>(ncx) * static_cast<size_t>(ncy), -kInf);
}

// Edges that can be a contact at all (not flat ties, not vertical: there the top end dominates,
// not hidden, not below the floor).
bool BallPath::EdgeCandidate(int g, bool flat) const {
  const size_t s = static_cast<size_t>(groups[g]);
  if (flat || hidden.Edge(halves, s)) return false;
  const Vector3d& a = mesh.vertices[static_cast<size_t>(halves[s].lo)];
  const Vector3d& b = mesh.vertices[static_cast<size_t>(halves[s].hi)];
  return !(a.x() == b.x() && a.y() == b.y()) && std::max(a.z(), b.z()) - tip > floorZ;
}

// Which way each primitive faces, and the flat ties. The up side is rasterized first; the rest
// only where it can still raise a sample (see Occluded). Only the amount of work depends on this
// split.
void BallPath::Classify() {
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t t = rg.begin(); t < rg.end(); ++t) {
      const int32_t ti = static_cast<int32_t>(t);
      triUp[t] = (mesh.v(ti, 1) - mesh.v(ti, 0)).cross(mesh.v(ti, 2) - mesh.v(ti, 0)).z() > 0;
    }
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, ne, 4096), [&](const tbb::blocked_range<int>& rg) {
    for (int g = rg.begin(); g < rg.end(); ++g) {
      const size_t s = static_cast<size_t>(groups[g]), e = static_cast<size_t>(groups[g + 1]);
      const bool flat = FlatInterior(mesh, halves, s, e, mesh.vertices[static_cast<size_t>(halves[s].lo)],
                                     mesh.vertices[static_cast<size_t>(halves[s].hi)], flatTol);
      bool up = true;
      for (size_t k = s; k < e; ++k) up = up && triUp[static_cast<size_t>(halves[k].tri)];
      edgeCls[static_cast<size_t>(g)] = EdgeCandidate(g, flat) ? (up ? 1 : 2) : 0;
      // A vertex is needed by a non-flat edge and is up when all its edges are (edges of one
      // vertex run on several threads: each sets the same value, atomically).
      const size_t lo = static_cast<size_t>(halves[s].lo), hi = static_cast<size_t>(halves[s].hi);
      if (!flat) SetFlag(vertexNeeded, lo, 1), SetFlag(vertexNeeded, hi, 1);
      if (!up) SetFlag(vertUp, lo, 0), SetFlag(vertUp, hi, 0);
    }
  });
}

// The edge's region box in x (its rows are E.y0..E.y1): corners of its oriented rectangle.
void BallPath::EdgeXRange(const BallEdge& E, double& xlo, double& xhi) const {
  xlo = kInf;
  xhi = -kInf;
  for (double u : {E.u0, E.u1})
    for (double w : {E.w0, E.w1}) {
      const double x = E.ax + u * E.ux - w * E.uy;
      xlo = std::min(xlo, x);
      xhi = std::max(xhi, x);
    }
  xlo -= pad;
  xhi += pad;
}

// Edge g's closed form and region (false: no feasible contact normal).
bool BallPath::MakeBallEdge(int g, BallEdge& E) const {
  const size_t s = static_cast<size_t>(groups[g]), e = static_cast<size_t>(groups[g + 1]);
  const int32_t ia = halves[s].lo, ib = halves[s].hi;
  const Vector3d& a = mesh.vertices[static_cast<size_t>(ia)];
  const Vector3d& b = mesh.vertices[static_cast<size_t>(ib)];
  const Vector3d ed = b - a;
  const double exy2 = ed.x() * ed.x() + ed.y() * ed.y();
  E.lxy = std::sqrt(exy2);
  E.ax = a.x();
  E.ay = a.y();
  E.az = a.z();
  E.ux = ed.x() / E.lxy;
  E.uy = ed.y() / E.lxy;
  E.m = ed.z() / E.lxy;
  const double S = std::sqrt(1 + E.m * E.m);
  E.mS = E.m / S;
  E.invS = 1 / S;
  E.ia = ia;
  E.ib = ib;
  // The wedge of contact normals n(θ) = cos θ·v + sin θ·h (v ⊥ edge, up; h horizontal, ⊥ edge)
  // with n·(apex − a) ≤ 0 for every adjacent triangle, as an interval of w = r·sin θ.
  const Vector3d vv(-E.mS * E.ux, -E.mS * E.uy, E.invS);
  double wlo = -r, whi = r;
  for (size_t k = s; k < e; ++k) {
    const Vector3d w = mesh.vertices[static_cast<size_t>(halves[k].apex)] - a;
    const double al = vv.dot(w), be = -E.uy * w.x() + E.ux * w.y();
    const double hyp = std::sqrt(al * al + be * be);
    if (!(hyp > 0)) continue;  // an apex on the edge's line: no constraint
    if (be > 0) whi = std::min(whi, -r * al / hyp);
    else if (be < 0) wlo = std::max(wlo, r * al / hyp);
    else if (al > kRelax * w.norm()) wlo = kInf;  // only θ = ±π/2 or nothing
  }
  if (!(wlo <= whi + 2 * mu)) return false;
  E.w0 = std::max(wlo, -r) - mu;
  E.w1 = std::min(whi, r) + mu;
  // Centres along the edge: u = u_c − (m/S)·r' with u_c ∈ [0, L_xy], r' = √(r² − w²).
  const double wa = std::min(std::fabs(E.w0), std::fabs(E.w1)), wb = std::max(std::fabs(E.w0), std::fabs(E.w1));
  const double rpMax = E.w0 <= 0 && E.w1 >= 0 ? r : std::sqrt(std::max(0.0, r2 - wa * wa));
  const double rpMin = std::sqrt(std::max(0.0, r2 - wb * wb));
  E.u0 = -std::max(E.mS * rpMin, E.mS * rpMax) - mu;
  E.u1 = E.lxy - std::min(E.mS * rpMin, E.mS * rpMax) + mu;
  double ylo = kInf, yhi = -kInf;
  for (double u : {E.u0, E.u1})
    for (double w : {E.w0, E.w1}) {
      const double y = E.ay + u * E.uy + w * E.ux;
      ylo = std::min(ylo, y);
      yhi = std::max(yhi, y);
    }
  E.y0 = ylo - pad;
  E.y1 = yhi + pad;
  E.iux = E.ux != 0 ? 1 / E.ux : 0;
  E.iuy = E.uy != 0 ? 1 / E.uy : 0;
  return true;
}

// Vertex v's region: the box of the centres' offsets r·m/√(1 + |m|²) over the slope polygon
// (false: the polygon is empty).
bool BallPath::MakeBallVertex(int v, BallVertex& V) const {
  const double big = 1e12;
  const int32_t n0 = nstart[static_cast<size_t>(v)], n1 = nstart[static_cast<size_t>(v) + 1];
  const Vector3d& p = mesh.vertices[static_cast<size_t>(v)];
  // The slope polygon {m : m·(w − p)_xy ≤ −(w − p)_z for every neighbour w}, clipped from a huge
  // box (Clip: corners as crossings of lines, one slack per line; past the capacity a
  // constraint is left out: a superset, conservative).
  constexpr int kMax = 32;
  Poly P{{-big, -big}, {big, -big}, {big, big}, {-big, big}};
  for (int32_t k = n0; k < n1 && !P.empty(); ++k) {
    if (P.size() + 2 > static_cast<size_t>(kMax)) break;
    const Vector3d w = mesh.vertices[static_cast<size_t>(nlist[static_cast<size_t>(k)])] - p;
    const double a = w.x(), b = w.y(), c = -w.z();
    const double cr = c + Slack(a, b, c);
    int inside = 0;
    for (size_t i = 0; i < P.size(); ++i) inside += a * P[i].x() + b * P[i].y() - cr <= 0;
    if (inside == static_cast<int>(P.size())) continue;  // the constraint does not cut
    if (inside == 0) return false;
    P = Clip(P, a, b, c);
  }
  const int n = static_cast<int>(P.size());
  if (n == 0) return false;
  const Poly& Q = P;
  // In unit normals n = (m, 1)/|(m, 1)| the offset is r·n_xy and each polygon edge is a minor
  // great-circle arc; an arc's extreme x (or y) is at a polygon vertex or at the circle's own
  // extreme ±ĉ, ĉ = e_x minus its component along the circle's axis k, where ±ĉ lies on the arc.
  // (Unit vectors stay well conditioned for the far vertices of unbounded polygons.)
  double bx0 = kInf, bx1 = -kInf, by0 = kInf, by1 = -kInf;
  auto add = [&](const Vector3d& u) {
    bx0 = std::min(bx0, r * u.x());
    bx1 = std::max(bx1, r * u.x());
    by0 = std::min(by0, r * u.y());
    by1 = std::max(by1, r * u.y());
  };
  std::array<Vector3d, 2 * kMax> un;
  for (int k = 0; k < n; ++k) {
    const double qx = Q[static_cast<size_t>(k)].x(), qy = Q[static_cast<size_t>(k)].y();
    const double s = 1 / std::sqrt(1 + qx * qx + qy * qy);
    un[static_cast<size_t>(k)] = Vector3d(s * qx, s * qy, s);
    add(un[static_cast<size_t>(k)]);
  }
  // A short arc stays within its sagitta r(1 − cos(φ/2)) of its chord, whose projection lies in
  // the box of its ends: such arcs only grow the box by that much (cheaper than the extremes).
  double sag = 0;
  for (int k = 0; k + (n == 2 ? 1 : 0) < n && n >= 2; ++k) {
    const Vector3d &u0 = un[static_cast<size_t>(k)], &u1 = un[static_cast<size_t>(k + 1 == n ? 0 : k + 1)];
    const double sk = r * (1 - std::sqrt(std::max(0.0, 0.5 * (1 + u0.dot(u1)))));
    if (sk <= 0.25 * h) {
      sag = std::max(sag, sk);
      continue;
    }
    const Vector3d kk = u0.cross(u1);
    const double k2 = kk.squaredNorm();
    if (!(k2 > 0)) continue;
    // ±ĉ lies on the arc when (u0 × ĉ)·k ≥ 0 and (ĉ × u1)·k ≥ 0, that is ĉ·t0 ≥ 0 and ĉ·t1 ≥ 0
    // with t0 = k × u0, t1 = u1 × k; as t0, t1 ⊥ k, ĉ·t0 has the sign of t0's own component on
    // the axis (ĉ ∝ e_ax − (k_ax/|k|²)·k), and so for t1.
    const Vector3d t0 = kk.cross(u0), t1 = u1.cross(kk);
    for (int ax = 0; ax < 2; ++ax) {
      const bool plus = t0[ax] >= 0 && t1[ax] >= 0, minus = t0[ax] <= 0 && t1[ax] <= 0;
      if (!plus && !minus) continue;
      Vector3d c = -(kk[ax] / k2) * kk;
      c[ax] += 1;
      const double cn = c.norm();
      if (!(cn > 0)) continue;
      if (plus) add(c / cn);
      if (minus) add(-c / cn);
    }
  }
  V.x = p.x();
  V.y = p.y();
  V.z = p.z();
  V.x0 = p.x() + bx0 - sag - pad;
  V.x1 = p.x() + bx1 + sag + pad;
  V.y0 = p.y() + by0 - sag - pad;
  V.y1 = p.y() + by1 + sag + pad;
  V.nbr0 = n0;
  V.nbr1 = n1;
  return true;
}

bool BallPath::VertexCandidate(int v) const {
  return vertexNeeded[static_cast<size_t>(v)] && nstart[static_cast<size_t>(v)] != nstart[static_cast<size_t>(v) + 1] &&
         !(hidden.cull && hidden.vertex[static_cast<size_t>(v)]) &&
         mesh.vertices[static_cast<size_t>(v)].z() - tip > floorZ;
}

// The coarse level of the tile minima (after the first pass).
void BallPath::BuildCoarse() {
  for (double& v : coarseMin) v = kInf;
  for (int b = 0; b < nb; ++b)
    for (int tx = 0; tx < ntx; ++tx) {
      double& c = coarseMin[static_cast<size_t>(b / kCoarse) * static_cast<size_t>(ncx) + static_cast<size_t>(tx / kCoarse)];
      c = std::min(c, tileMin[static_cast<size_t>(b) * static_cast<size_t>(ntx) + static_cast<size_t>(tx)]);
    }
}

// A primitive whose highest value over its box is no higher than the minimum of every tile the
// box meets cannot raise a sample there (the coarse level answers most tests in a few reads).
bool BallPath::Occluded(double x0, double x1, double y0, double y1, double top) const {
  int j0, j1, i0, i1;
  RowsF(y0, y1, j0, j1);
  ColsF(x0, x1, i0, i1);
  if (j0 > j1 || i0 > i1) return true;  // no sample in reach
  bool coarse = true;
  for (int cb = j0 / kBandRows / kCoarse; cb <= j1 / kBandRows / kCoarse && coarse; ++cb)
    for (int cx = i0 / kTile / kCoarse; cx <= i1 / kTile / kCoarse && coarse; ++cx)
      coarse = coarseMin[static_cast<size_t>(cb) * static_cast<size_t>(ncx) + static_cast<size_t>(cx)] >= top;
  if (coarse) return true;
  for (int b = j0 / kBandRows; b <= j1 / kBandRows; ++b) {
    const double* tm = &tileMin[static_cast<size_t>(b) * static_cast<size_t>(ntx)];
    for (int tx = i0 / kTile; tx <= i1 / kTile; ++tx)
      if (tm[tx] < top) return false;
  }
  return true;
}

// One pass over the given candidates: the given facets (already set up and picked), the set-up
// of every edge and vertex whose region is not empty (with `occlusion`, only where that region
// can still raise a sample), each kind reordered by band and listed per band, and the raster of
// every band.
void BallPath::Pass(bool occlusion, const Vec<int32_t>& facetIdx, const Vec<int32_t>& edgeIdx,
                    const Vec<int32_t>& vertIdx) {
  const Vec<Facet>& facetsIn = ctx.facets;
  const Vec<std::array<double, 2>>& facetYR = ctx.facetYR;
  auto facetY = [](const std::array<double, 2>& f, double& a, double& b) {  // facetYR: F.y0, F.y1
    a = f[0];
    b = f[1];
  };
  auto edgeY = [](const BallEdge& e, double& a, double& b) {
    a = e.y0;
    b = e.y1;
  };
  auto vertY = [](const BallVertex& v, double& a, double& b) {
    a = v.y0;
    b = v.y1;
  };
  auto t = std::chrono::steady_clock::now();
  // Reserved address space (pages are touched as the lists fill): no regrowth copies.
  tbb::enumerable_thread_specific<Vec<BallEdge>> edgeLists([&] {
    Vec<BallEdge> v;
    v.reserve(static_cast<size_t>(ne));
    return v;
  });
  tbb::enumerable_thread_specific<int64_t> culled(0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, edgeIdx.size(), 512), [&](const tbb::blocked_range<size_t>& rg) {
    Vec<BallEdge>& L = edgeLists.local();
    int64_t& c = culled.local();
    for (size_t q = rg.begin(); q < rg.end(); ++q) {
      const int g = edgeIdx[q];
      BallEdge E;
      if (!MakeBallEdge(g, E)) continue;
      double ex0, ex1;
      if (occlusion) EdgeXRange(E, ex0, ex1);
      if (occlusion && Occluded(ex0, ex1, E.y0, E.y1, std::max(E.az, E.az + E.m * E.lxy) - tc + r + tiny)) {
        ++c;
        continue;
      }
      L.push_back(E);
    }
  });
  setupE += Since(t);
  t = std::chrono::steady_clock::now();
  tbb::enumerable_thread_specific<Vec<BallVertex>> vertLists([&] {
    Vec<BallVertex> v;
    v.reserve(static_cast<size_t>(nv));
    return v;
  });
  tbb::parallel_for(tbb::blocked_range<size_t>(0, vertIdx.size(), 512), [&](const tbb::blocked_range<size_t>& rg) {
    Vec<BallVertex>& L = vertLists.local();
    int64_t& c = culled.local();
    for (size_t q = rg.begin(); q < rg.end(); ++q) {
      const int v = vertIdx[q];
      BallVertex V;
      if (!MakeBallVertex(v, V)) continue;
      if (occlusion && Occluded(V.x0, V.x1, V.y0, V.y1, V.z - tc + r + tiny)) {
        ++c;
        continue;
      }
      L.push_back(V);
    }
  });
  setupV += Since(t);
  t = std::chrono::steady_clock::now();
  Vec<BallEdge> edges;
  Vec<BallVertex> verts;
  std::pair<Vec<int32_t>, Vec<int32_t>> fb, eb, vb;
  tbb::parallel_invoke(
      [&] { fb = BinBands(grid, nb, facetYR, facetY, &facetIdx); },  // facetsIn is in band order (see tris)
      [&] {
        std::vector<const Vec<BallEdge>*> src;
        for (const auto& L : edgeLists) src.push_back(&L);
        edges = GatherByBand(grid, nb, src, edgeY);
        eb = BinBands(grid, nb, edges, edgeY);
      },
      [&] {
        std::vector<const Vec<BallVertex>*> src;
        for (const auto& L : vertLists) src.push_back(&L);
        verts = GatherByBand(grid, nb, src, vertY);
        vb = BinBands(grid, nb, verts, vertY);
      });
  nEdges += static_cast<int64_t>(edges.size());
  nVerts += static_cast<int64_t>(verts.size());
  for (int64_t c : culled) occluded += c;
  bins += Since(t);
  t = std::chrono::steady_clock::now();
  tbb::parallel_for(0, nb, [&](int band) { RasterBand(band, occlusion, facetsIn, fb, edges, eb, verts, vb); });
  if (!occlusion) BuildCoarse();
  raster += Since(t);
}

void BallPath::Run() {
  const Vec<Facet>& facetsIn = ctx.facets;
  const Vec<int32_t>& facetT = ctx.facetT;
  Classify();
  // Pass 1: the up side, everything it holds.
  // The candidates of each pass.
  Vec<int32_t> facets1, facets2, edges1, edges2, verts1, verts2;
  ParallelSplit(
      facetsIn.size(),
      [&](size_t k) {
        const int32_t t = facetT[k];  // −1: dropped (cannot touch); kDeferred: downward, built in pass 2
        return t == kDeferred ? 2 : (t < 0 ? 0 : (triUp[static_cast<size_t>(t)] ? 1 : 2));
      },
      facets1, facets2);
  const int64_t nFacets = static_cast<int64_t>(facets1.size() + facets2.size());
  ParallelSplit(
      static_cast<size_t>(ne),
      [&](size_t g) { return edgeCls[g]; }, edges1, edges2);
  ParallelSplit(
      static_cast<size_t>(nv),
      [&](size_t v) { return VertexCandidate(static_cast<int>(v)) ? (vertUp[v] ? 1 : 2) : 0; }, verts1, verts2);
  Pass(false, facets1, edges1, verts1);
  // Pass 2: the rest, each only where its highest value can still raise a sample. First per
  // triangle: no facet, edge or vertex of a triangle rises above the triangle's top or reaches
  // beyond its box grown by R, so where that box's tiles all stand higher the triangle's facet, its
  // edges and its vertices are all out (an edge or vertex is out as soon as one of its triangles
  // is). Then each survivor by its own region. (A test of an edge's or a vertex's own reach, the
  // box of its ends grown by R, before its region is made, dropped 0.3% of the survivors on the
  // bunny: not worth its cost.)
  {
    Vec<char> triOcc(ntri, 0), vertOcc(static_cast<size_t>(nv), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 2048), [&](const tbb::blocked_range<size_t>& rg) {
      for (size_t t = rg.begin(); t < rg.end(); ++t) {
        // Up triangles were drawn; hidden ones (closed shells) are no one's contact: left 0 (an
        // edge or vertex they share with the up side is tested on its own below).
        if (triUp[t] || (hidden.cull && hidden.facet[t])) continue;
        const int32_t ti = static_cast<int32_t>(t);
        const Vector3d &a = mesh.v(ti, 0), &b = mesh.v(ti, 1), &c = mesh.v(ti, 2);
        triOcc[t] = Occluded(std::min({a.x(), b.x(), c.x()}) - R - pad, std::max({a.x(), b.x(), c.x()}) + R + pad,
                             std::min({a.y(), b.y(), c.y()}) - R - pad, std::max({a.y(), b.y(), c.y()}) + R + pad,
                             std::max({a.z(), b.z(), c.z()}) - tc + r + tiny);
        if (triOcc[t])
          for (int k = 0; k < 3; ++k) SetFlag(vertOcc, static_cast<size_t>(mesh.triangles[t][k]), 1);
      }
    });
    auto keepIf = [](Vec<int32_t>& v, auto drop) {  // drops the items `drop` names; returns how many
      Vec<int32_t> kept, none;
      ParallelSplit(v.size(), [&](size_t q) { return drop(v[q]) ? 0 : 1; }, kept, none);
      for (int32_t& q : kept) q = v[static_cast<size_t>(q)];
      const int64_t dropped = static_cast<int64_t>(v.size() - kept.size());
      v.swap(kept);
      return dropped;
    };
    occluded += keepIf(facets2, [&](int32_t k) { return static_cast<bool>(triOcc[static_cast<size_t>(tris[static_cast<size_t>(k)])]); });
    occluded += keepIf(edges2, [&](int32_t g) {
      for (int32_t s = groups[g]; s < groups[g + 1]; ++s)
        if (triOcc[static_cast<size_t>(halves[static_cast<size_t>(s)].tri)]) return true;
      return false;
    });
    occluded += keepIf(verts2, [&](int32_t v) { return static_cast<bool>(vertOcc[static_cast<size_t>(v)]); });
    // The downward facets left, built now; those that cannot touch drop out, and so do those
    // whose region cannot raise a sample (tested here, in parallel: the pass picks every facet).
    Vec<char> facetOut(facetsIn.size());  // per facet of facets2: it drops out
    tbb::enumerable_thread_specific<int64_t> facetsOccluded(0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, facets2.size(), 512), [&](const tbb::blocked_range<size_t>& rg) {
      int64_t& c = facetsOccluded.local();
      for (size_t q = rg.begin(); q < rg.end(); ++q) {
        const size_t k = static_cast<size_t>(facets2[q]);
        if (facetT[k] == kDeferred) MakeFacet(ctx, facets2[q], false);
        facetOut[k] = facetT[k] < 0;
        if (facetOut[k]) continue;
        const Facet& F = facetsIn[k];
        facetOut[k] = Occluded(F.x0, F.x1, F.y0, F.y1, F.f.zhi - F.f.tr + tiny);
        c += facetOut[k];
      }
    });
    for (int64_t c : facetsOccluded) occluded += c;
    keepIf(facets2, [&](int32_t k) { return static_cast<bool>(facetOut[static_cast<size_t>(k)]); });
  }
  if (!facets2.empty() || !edges2.empty() || !verts2.empty()) Pass(true, facets2, edges2, verts2);

  int64_t withNeighbours = 0;
  for (int v = 0; v < nv; ++v) withNeighbours += nstart[static_cast<size_t>(v)] != nstart[static_cast<size_t>(v) + 1];
  ctx.st.edgesSkipped = ne - nEdges;
  ctx.st.verticesSkipped = withNeighbours - nVerts;
  ctx.st.facets = nFacets;
  ctx.st.edges = nEdges;
  ctx.st.vertices = nVerts;
  ctx.st.occluded = occluded;
  ctx.st.edgeSetupS = setupE;
  ctx.st.vertexSetupS = setupV;
  ctx.st.binSetupS = bins;
  ctx.st.rasterS = raster;
  ctx.st.facetEvals = nFacet;
  ctx.st.lanes = LaneCount();
  ctx.st.edgeEvals = nEdge;
  ctx.st.vertexEvals = nVertex;
}

void BallOffset(Context& ctx, gbuf::Raster<double>& out) {
  BallPath ball(ctx, out);
  ball.Run();
}

}  // namespace cam::exact

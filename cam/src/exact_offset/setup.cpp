// Set-up of the exact inverse offset: the triangles in reach, by band; half-edges, edges and
// neighbours as parallel counting sorts; the hidden side of closed solids; the facets.
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "buckets.h"
#include "context.h"
#include "gbuf/predicates.h"

namespace cam::exact {

namespace {


Hidden FindHidden(const gbuf::Mesh& mesh, const Vec<int32_t>& tris, const Vec<Half>& halves,
                  const Vec<int32_t>& groups) {
  Hidden H;
  const size_t ntri = mesh.triangles.size();
  if (tris.size() != ntri || ntri == 0) return H;
  const int ne = static_cast<int>(groups.size()) - 1;
  const bool paired = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, ne, 8192), true,
      [&](const tbb::blocked_range<int>& rg, bool ok) {
        for (int g = rg.begin(); g < rg.end() && ok; ++g) {
          const size_t s = static_cast<size_t>(groups[g]);
          ok = groups[g + 1] - groups[g] == 2 && halves[s].fwd != halves[s + 1].fwd;
        }
        return ok;
      },
      [](bool x, bool y) { return x && y; });
  if (!paired) return H;
  // Which way each triangle faces, and its signed volume about the box centre (for rounding).
  const gbuf::Bbox3 bb = mesh.Bounds();
  const Vector3d o = 0.5 * (bb.min + bb.max);
  Vec<double> det(ntri);
  H.facet.assign(ntri, 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t t = rg.begin(); t < rg.end(); ++t) {
      const Vector3d a = mesh.v(static_cast<int32_t>(t), 0) - o, b = mesh.v(static_cast<int32_t>(t), 1) - o,
                     c = mesh.v(static_cast<int32_t>(t), 2) - o;
      det[t] = a.dot(b.cross(c));
      H.facet[t] = (b - a).cross(c - a).z() < 0;
    }
  });
  // Shells: triangles joined across their edges (union–find), each with its signed volume.
  Vec<int32_t> parent(ntri);
  for (size_t t = 0; t < ntri; ++t) parent[t] = static_cast<int32_t>(t);
  auto find = [&](int32_t x) {
    while (parent[static_cast<size_t>(x)] != x) {
      parent[static_cast<size_t>(x)] = parent[static_cast<size_t>(parent[static_cast<size_t>(x)])];
      x = parent[static_cast<size_t>(x)];
    }
    return x;
  };
  Vec<int32_t> size(ntri, 1);
  for (int g = 0; g < ne; ++g) {
    const size_t s = static_cast<size_t>(groups[g]);
    int32_t a = find(halves[s].tri), b = find(halves[s + 1].tri);
    if (a == b) continue;
    if (size[static_cast<size_t>(a)] < size[static_cast<size_t>(b)]) std::swap(a, b);  // by size
    parent[static_cast<size_t>(b)] = a;
    size[static_cast<size_t>(a)] += size[static_cast<size_t>(b)];
  }
  Vec<double> vol(ntri, 0);
  for (size_t t = 0; t < ntri; ++t) vol[static_cast<size_t>(find(static_cast<int32_t>(t)))] += det[t];
  for (size_t t = 0; t < ntri; ++t)
    if (parent[t] == static_cast<int32_t>(t) && !(vol[t] > 0)) return Hidden{};
  // Vertices: every star triangle faces down, and the star winds once around the vertex (counted
  // on the ray +x; a star edge on that ray leaves the vertex kept). Per thread, then merged.
  const size_t nv = mesh.vertices.size();
  struct Star {
    std::vector<int8_t> down, count;
  };
  tbb::enumerable_thread_specific<Star> stars([&] { return Star{std::vector<int8_t>(nv, 1), std::vector<int8_t>(nv, 0)}; });
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
    Star& S = stars.local();
    for (size_t t = rg.begin(); t < rg.end(); ++t) {
      const auto& T = mesh.triangles[t];
      for (int k = 0; k < 3; ++k) {
        const size_t v = static_cast<size_t>(T[k]);
        if (!H.facet[t]) {
          S.down[v] = 0;
          continue;
        }
        const Vector3d& pv = mesh.vertices[v];
        const Vector3d e1 = mesh.vertices[static_cast<size_t>(T[(k + 1) % 3])] - pv;
        const Vector3d e2 = mesh.vertices[static_cast<size_t>(T[(k + 2) % 3])] - pv;
        if ((e1.y() == 0 && e1.x() >= 0) || (e2.y() == 0 && e2.x() >= 0)) S.down[v] = 0;  // on the ray
        if (e1.y() > 0 && e2.y() < 0 && S.count[v] < 100) ++S.count[v];
      }
    }
  });
  H.vertex.assign(nv, 0);
  for (size_t v = 0; v < nv; ++v) {
    bool down = true;
    int count = 0;
    for (const Star& S : stars) {
      down = down && S.down[v];
      count += S.count[v];
    }
    H.vertex[v] = down && count == 1;
    H.vertices += H.vertex[v];
  }
  H.cull = true;
  H.edges = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, ne, 8192), int64_t{0},
      [&](const tbb::blocked_range<int>& rg, int64_t n) {
        for (int g = rg.begin(); g < rg.end(); ++g) n += H.Edge(halves, static_cast<size_t>(groups[g]));
        return n;
      },
      [](int64_t x, int64_t y) { return x + y; });
  return H;
}

FacetContact ContactOf(const Profile& prof, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  Vector3d n = (b - a).cross(c - a);
  if (n.z() < 0) n = -n;
  double arcR, arcTc;
  if (prof.IsAxisArc(&arcR, &arcTc) && arcR <= prof.radius()) {
    // A full ball: ρ* = r·|n_xy|/|n| (RhoAtSlope), t(ρ*) = t_c − r·n_z/|n| (Height), in closed form.
    const double k = arcR / n.norm();
    return {n, k * n.x(), k * n.y(), arcTc - k * n.z(), std::min({a.z(), b.z(), c.z()}), std::max({a.z(), b.z(), c.z()})};
  }
  const double nxy = std::sqrt(n.x() * n.x() + n.y() * n.y());
  const double rho = prof.RhoAtSlope(nxy / n.z());
  return {n, nxy > 0 ? rho * n.x() / nxy : 0, nxy > 0 ? rho * n.y() / nxy : 0, prof.Height(rho),
          std::min({a.z(), b.z(), c.z()}), std::max({a.z(), b.z(), c.z()})};
}

}  // namespace

double MaxAbsCoordinate(const gbuf::Mesh& mesh) {
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, mesh.triangles.size(), 8192), 0.0,
      [&](const tbb::blocked_range<size_t>& rg, double m) {
        for (size_t t = rg.begin(); t < rg.end(); ++t)
          for (int k = 0; k < 3; ++k) m = std::max(m, mesh.v(static_cast<int32_t>(t), k).cwiseAbs().maxCoeff());
        return m;
      },
      [](double a, double b) { return std::max(a, b); });
}

void BandTriangles(Context& ctx) {
  const gbuf::Mesh& mesh = ctx.mesh;
  const Lattice& grid = ctx.grid;
  const double R = ctx.R, pad = ctx.pad;
  Vec<int32_t>& tris = ctx.tris;
  const size_t ntri = mesh.triangles.size();
  const int nbt = (grid.ny + kBandRows - 1) / kBandRows;
  const double gx0 = grid.cx(0) - R - pad, gx1 = grid.cx(grid.nx - 1) + R + pad;
  const double gy0 = grid.cy(0) - R - pad, gy1 = grid.cy(grid.ny - 1) + R + pad;
  const double c0 = grid.c0y(), inv = 1 / grid.h;
  Vec<int32_t> band(ntri);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, ntri, 4096), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t k = rg.begin(); k < rg.end(); ++k) {
      const int32_t t = static_cast<int32_t>(k);
      const Vector3d &a = mesh.v(t, 0), &b = mesh.v(t, 1), &c = mesh.v(t, 2);
      const double ylo = std::min({a.y(), b.y(), c.y()});
      if (std::max({a.x(), b.x(), c.x()}) < gx0 || std::min({a.x(), b.x(), c.x()}) > gx1 ||
          std::max({a.y(), b.y(), c.y()}) < gy0 || ylo > gy1) {
        band[k] = -1;
        continue;
      }
      band[k] = std::clamp(grid.CeilRow((ylo - c0) * inv) / kBandRows, 0, nbt - 1);
    }
  });
  ParallelBuckets(ntri, static_cast<size_t>(nbt), tris, [&](size_t k, auto&& emit) {
    if (band[k] >= 0) emit(static_cast<size_t>(band[k]), static_cast<int32_t>(k));
  });
}

void BuildEdges(Context& ctx) {
  const gbuf::Mesh& mesh = ctx.mesh;
  const Vec<int32_t>& tris = ctx.tris;
  const int nv = ctx.nv();
  ExactOffsetStats& st = ctx.st;
  // ---- Edges: unique vertex pairs with their apexes. ----
  // Half-edges grouped by their lower vertex (a counting sort), then sorted within each vertex's
  // few: the same order as a full sort by (lo, hi, apex), in linear time.
  Vec<Half>& halves = ctx.halves;
  const Vec<int32_t> hstart = ParallelBuckets(tris.size(), static_cast<size_t>(nv), halves, [&](size_t q, auto&& emit) {
    const int32_t t = tris[q];
    const auto& T = mesh.triangles[static_cast<size_t>(t)];
    for (int k = 0; k < 3; ++k) {
      const int32_t i = T[k], j = T[(k + 1) % 3], ap = T[(k + 2) % 3];
      if (i != j) emit(static_cast<size_t>(std::min(i, j)), Half{std::min(i, j), std::max(i, j), ap, t, i < j});
    }
  });
  // Unique edges: counted per vertex, then listed (start of each in `halves`).
  // Half-edge s of vertex v starts an edge: v's first, or a new upper vertex.
  auto startsEdge = [&](int v, int32_t s) {
    return s == hstart[static_cast<size_t>(v)] || halves[static_cast<size_t>(s)].hi != halves[static_cast<size_t>(s) - 1].hi;
  };
  Vec<int32_t> gstart(static_cast<size_t>(nv) + 1);
  gstart[0] = 0;
  tbb::parallel_for(tbb::blocked_range<int>(0, nv, 4096), [&](const tbb::blocked_range<int>& rg) {
    for (int v = rg.begin(); v < rg.end(); ++v) {
      // A vertex has a handful of half-edges: insertion sort, then its edges counted.
      Half* b = halves.data() + hstart[static_cast<size_t>(v)];
      Half* e = halves.data() + hstart[static_cast<size_t>(v) + 1];
      for (Half* i = b + 1; i < e; ++i) {
        const Half x = *i;
        Half* j = i;
        for (; j > b && (j[-1].hi > x.hi || (j[-1].hi == x.hi && j[-1].apex > x.apex)); --j) *j = j[-1];
        *j = x;
      }
      int32_t c = 0;
      for (int32_t s = hstart[static_cast<size_t>(v)]; s < hstart[static_cast<size_t>(v) + 1]; ++s) c += startsEdge(v, s);
      gstart[static_cast<size_t>(v) + 1] = c;
    }
  });
  for (size_t k = 1; k < gstart.size(); ++k) gstart[k] += gstart[k - 1];
  const int ne = gstart.back();
  Vec<int32_t>& groups = ctx.groups;
  groups.resize(static_cast<size_t>(ne) + 1);
  tbb::parallel_for(tbb::blocked_range<int>(0, nv, 4096), [&](const tbb::blocked_range<int>& rg) {
    for (int v = rg.begin(); v < rg.end(); ++v) {
      int32_t* g = &groups[static_cast<size_t>(gstart[static_cast<size_t>(v)])];
      for (int32_t s = hstart[static_cast<size_t>(v)]; s < hstart[static_cast<size_t>(v) + 1]; ++s)
        if (startsEdge(v, s)) *g++ = s;
    }
  });
  groups[static_cast<size_t>(ne)] = static_cast<int32_t>(halves.size());
  // Neighbours per vertex (CSR), in edge order.
  Vec<int32_t>& nlist = ctx.nlist;
  ctx.nstart = ParallelBuckets(static_cast<size_t>(ne), static_cast<size_t>(nv), nlist, [&](size_t g, auto&& emit) {
    const Half& H = halves[static_cast<size_t>(groups[g])];
    emit(static_cast<size_t>(H.lo), H.hi);
    emit(static_cast<size_t>(H.hi), H.lo);
  });
  ctx.hidden = FindHidden(mesh, tris, halves, groups);
  const Hidden& hidden = ctx.hidden;
  st.hidden = hidden.edges + hidden.vertices;
}

void MakeFacet(Context& ctx, int k, bool defer) {
  const gbuf::Mesh& mesh = ctx.mesh;
  const Profile& prof = ctx.prof;
  const Hidden& hidden = ctx.hidden;
  const double floorZ = ctx.floorZ, pad = ctx.pad;
  const bool ballPath = ctx.ballPath;
  const Vec<int32_t>& tris = ctx.tris;
  Vec<Facet>& facets = ctx.facets;
  Vec<int32_t>& facetT = ctx.facetT;
  Vec<std::array<double, 2>>& facetYR = ctx.facetYR;
  const int32_t t = tris[static_cast<size_t>(k)];
  Facet& F = facets[static_cast<size_t>(k)];
  F.t = facetT[static_cast<size_t>(k)] = -1;  // dropped unless it can touch
  const Vector3d &a = mesh.v(t, 0), &b = mesh.v(t, 1), &c = mesh.v(t, 2);
  if (!((b - a).cross(c - a).z() != 0)) return;
  if (hidden.cull && hidden.facet[static_cast<size_t>(t)]) return;
  if (defer && (b - a).cross(c - a).z() < 0) {
    F.t = facetT[static_cast<size_t>(k)] = kDeferred;
    return;
  }
  F.f = ContactOf(prof, a, b, c);
  if (!(F.f.zhi - F.f.tr > floorZ)) return;
  F.t = facetT[static_cast<size_t>(k)] = t;
  F.a = a;
  F.b = b;
  F.c = c;
  F.B = -F.f.n.x() / F.f.n.z();
  F.Ay = -F.f.n.y() / F.f.n.z();
  if (ballPath) {  // the ball path's edge functions (FacetRows)
    const Vector3d* v[3] = {&a, &b, &c};
    // The orientation in XY, exactly (a needle's rounded cross product can have the wrong
    // sign); where it is 0 every sample is left to the watertight test (margins infinite).
    const int orient = gbuf::Orient2dSign(a.x(), a.y(), b.x(), b.y(), c.x(), c.y());
    const double sgn = orient < 0 ? -1 : 1;
    for (int q = 0; q < 3; ++q) {
      F.ex[q] = sgn * (v[(q + 1) % 3]->x() - v[q]->x());
      F.ey[q] = sgn * (v[(q + 1) % 3]->y() - v[q]->y());
      // eps times a bound of the edge's length: a sample with E_k above it lies more than eps
      // inside that edge's line (far above the rounding of E_k), one below −dl_k as far out.
      F.dl[q] = orient == 0 ? kInf : pad * (std::fabs(F.ex[q]) + std::fabs(F.ey[q]));
    }
  }
  F.x0 = std::min({a.x(), b.x(), c.x()}) + F.f.ox - pad;
  F.x1 = std::max({a.x(), b.x(), c.x()}) + F.f.ox + pad;
  F.y0 = std::min({a.y(), b.y(), c.y()}) + F.f.oy - pad;
  F.y1 = std::max({a.y(), b.y(), c.y()}) + F.f.oy + pad;
  facetYR[static_cast<size_t>(k)] = {F.y0, F.y1};
}

void BuildFacets(Context& ctx) {
  const int nt = ctx.nt();
  const bool ballPath = ctx.ballPath;
  const Hidden& hidden = ctx.hidden;
  Vec<Facet>& facets = ctx.facets;
  facets.resize(static_cast<size_t>(nt));
  ctx.facetT.resize(static_cast<size_t>(nt));  // each facet's triangle (< 0: dropped), compact
  ctx.facetYR.resize(static_cast<size_t>(nt));
  tbb::parallel_for(tbb::blocked_range<int>(0, nt, 1024), [&](const tbb::blocked_range<int>& rg) {
    for (int k = rg.begin(); k < rg.end(); ++k) MakeFacet(ctx, k, ballPath);
  });
  if (hidden.cull)
    for (const int32_t t : ctx.tris) ctx.st.hidden += hidden.facet[static_cast<size_t>(t)];
  // The ball path skips the dropped facets (t < 0) where they lie; the generic path compacts.
  if (!ballPath)
    facets.erase(std::remove_if(facets.begin(), facets.end(), [](const Facet& F) { return F.t < 0; }), facets.end());
}

// Whether an edge's triangles all lie in one exactly horizontal plane on both of its sides
// (an interior edge of a flat region: its contacts are ties the facets give).
bool FlatInterior(const gbuf::Mesh& mesh, const Vec<Half>& halves, size_t s, size_t e,
                  const Vector3d& a, const Vector3d& b, double flatTol) {
  const Vector3d ed = b - a;
  if (!(std::fabs(a.z() - b.z()) <= flatTol)) return false;
  bool left = false, right = false;
  for (size_t k = s; k < e; ++k) {
    const Vector3d& c = mesh.vertices[static_cast<size_t>(halves[k].apex)];
    if (std::fabs(c.z() - a.z()) > flatTol) return false;
    const double o = ed.x() * (c.y() - a.y()) - ed.y() * (c.x() - a.x());
    if (o > 0) left = true;
    if (o < 0) right = true;
  }
  return left && right;
}

}  // namespace cam::exact

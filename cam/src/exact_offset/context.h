// Private to the exact inverse offset (cam/exact_offset.h): the records and the context every
// phase shares. The phases, one file each under cam/src/exact_offset/:
//   setup.cpp    set-up: triangles in reach by band, half-edges, edges, neighbours, the hidden
//                side of closed solids, facets (MakeFacet);
//   buckets.h    binning: parallel counting sorts, items listed by the bands of rows they meet;
//   regions.cpp  contact regions: slope polygons (Poly, Clip, Reach), displacement boxes, hulls,
//                and the general path's edge and vertex regions;
//   ball.cpp     the full-ball path's set-up: closed-form edge and vertex regions, tile minima and
//                occlusion, the two passes (up side first);
//   ball_raster.cpp  the full-ball path's kernels per band: the facet, edge and vertex cases;
//   general.cpp  the general path (any profile): the facet, vertex and edge cases per band;
//   lanes.cpp    SIMD lanes: the branch-free row kernels in four (AVX2) or two (SSE2) lanes;
//   driver.cpp   InverseOffsetExact(Window): the context, then the ball path or the general one.
// The split (issue 19) moved code without changing any floating-point operation or its order.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "cam/cutter.h"
#include "cam/exact_offset.h"
#include "gbuf/large_alloc.h"
#include "gbuf/mesh.h"
#include "gbuf/raster.h"

namespace cam::exact {

using Eigen::Vector2d;
using Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRelax = 1e-9;  // relative slack of every feasibility test
constexpr int kBandRows = 24;
constexpr int kTile = 8;  // columns per tile of the ball path's culling minima
// A facet box this many columns wide or more is scanned row by row over the triangle's span.
constexpr int kWideFacet = 16;
static_assert(kBandRows <= 32, "row masks of one band are 32 bits");
constexpr int32_t kDeferred = -2;  // a facet's triangle id: built later (the ball path's second pass)

// Scratch arrays of the set-up: big ones in huge-page mappings (large_alloc.h).
template <class T>
using Vec = gbuf::LargeVector<T>;

// Seconds since t (stage times of ExactOffsetStats).
inline double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// ⌈t⌉ clamped to [lo, hi] and ⌊t⌋ clamped to [lo, hi] (NaN gives lo), clamped in double before
// the cast as gbuf::ClampIndex does, without a libm call.
inline int CeilClamped(double t, int lo, int hi) {
  if (!(t > lo - 1)) return lo;
  if (t > hi) return hi;
  const int i = static_cast<int>(t);  // truncation: t ∈ (lo − 1, hi]
  return i + (i < t);
}
inline int FloorClamped(double t, int lo, int hi) {
  if (!(t >= lo)) return lo;
  if (t >= hi + 1) return hi;
  const int i = static_cast<int>(t);
  return i - (i > t);
}

// The samples one call computes: columns [0, nx) and rows [0, ny) of its output are columns
// [di, di + nx) and rows [dj, dj + ny) of the whole grid (x0, y0, h) — a window, for tiles. Every
// coordinate is the whole grid's, x0 + (di + i + ½)·h (di + ½ is exact, so it equals Grid::cx of the
// whole grid to the last bit), and every index range is found in the whole grid's indices and then
// shifted, so a window's samples get the values the whole map gives them. Every phase reads the
// grid through this (Context::grid); the row kernels (lanes.h) take hx, hy in place of ½.
struct Lattice {
  double x0 = 0, y0 = 0, h = 1;  // the whole grid: corner of its pixel (0, 0), pitch
  int nx = 0, ny = 0;            // the window's size
  int di = 0, dj = 0;            // the window's first column and row in the whole grid
  double hx = 0.5, hy = 0.5;     // di + ½, dj + ½
  Lattice(const gbuf::Grid& g, int i0, int j0, int w, int hgt)
      : x0(g.x0), y0(g.y0), h(g.h), nx(w), ny(hgt), di(i0), dj(j0), hx(i0 + 0.5), hy(j0 + 0.5) {}
  bool empty() const { return nx <= 0 || ny <= 0; }
  double cx(int i) const { return x0 + (static_cast<double>(i) + hx) * h; }
  double cy(int j) const { return y0 + (static_cast<double>(j) + hy) * h; }
  // The whole grid's first sample (Grid::cx(0), Grid::cy(0)): where index ranges are measured from.
  double c0x() const { return x0 + (0 + 0.5) * h; }
  double c0y() const { return y0 + (0 + 0.5) * h; }
  // ⌈t⌉ / ⌊t⌋ of a whole-grid index t as a window column or row, clamped as for the whole grid.
  int CeilCol(double t) const { return CeilClamped(t, di, di + nx) - di; }
  int FloorCol(double t) const { return FloorClamped(t, di - 1, di + nx - 1) - di; }
  int CeilRow(double t) const { return CeilClamped(t, dj, dj + ny) - dj; }
  int FloorRow(double t) const { return FloorClamped(t, dj - 1, dj + ny - 1) - dj; }
};

// Pixel index range [i0, i1] of sample x-coordinates in [xlo, xhi].
inline void Cols(const Lattice& g, double xlo, double xhi, int& i0, int& i1) {
  const double c0 = g.c0x();
  i0 = g.CeilCol((xlo - c0) / g.h);
  i1 = g.FloorCol((xhi - c0) / g.h);
}
inline void Rows(const Lattice& g, double ylo, double yhi, int& j0, int& j1) {
  const double c0 = g.c0y();
  j0 = g.CeilRow((ylo - c0) / g.h);
  j1 = g.FloorRow((yhi - c0) / g.h);
}

// An axis-aligned box of displacements p − q (mm).
struct Box2 {
  double x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
  void Add(double x, double y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
  bool empty() const { return !(x0 <= x1 && y0 <= y1); }
};

// The triangle translated to where the tool touches its plane.
struct FacetContact {
  Vector3d n;
  double ox, oy, tr, zlo, zhi;
};

// A facet: its triangle, its contact and its rows (samples whose contact can fall in the triangle).
struct Facet {
  int32_t t;
  double y0, y1;
  FacetContact f;
  Vector3d a, b, c;  // the triangle (a copy: the raster reads facets in band order, not mesh order)
  // For the ball path: the plane's slopes z = … + B·x + Ay·y; the edge functions of the contact
  // (x, y), E_k = ex_k·(y − y_k) − ey_k·(x − x_k) from corner k to corner k + 1 (a, b, c),
  // oriented so the inside is where all three are ≥ 0, with their margins (see FacetRows); the
  // columns' range in x (samples, not contacts).
  double B, Ay, ex[3], ey[3], dl[3], x0, x1;
};

// A region of samples: a convex polygon (absolute XY, points [p0, p1) of its arena) grown by e
// (mm).
struct Region {
  int32_t p0, p1;
  double e;
};

struct Arena;

struct Edge {
  Vector3d na, nb;  // end points with z negated (the envelope's convention)
  const Arena* ar = nullptr;   // where its regions are
  int32_t reg0 = 0, reg1 = 0;  // regions [reg0, reg1) of ar
  double zmax;
  double y0, y1;  // region rows
};

struct Vertex {
  Vector3d p;
  const Arena* ar = nullptr;
  int32_t reg0 = 0, reg1 = 0;  // regions of the smooth contacts (may be none), in ar
  int32_t nbr0 = 0, nbr1 = 0;  // neighbours in the CSR list
  bool kinks = false;          // also the kink circles
  double y0, y1;
};

// What one thread builds: region polygons (points [p0, p1) of pts), the primitives that own
// them, and its scratch buffers. Nothing is copied into a shared list: the primitives point at
// their arena (tbb::enumerable_thread_specific keeps the arenas in place).
struct Arena {
  std::vector<Vector2d> pts;
  std::vector<Region> regions;
  std::vector<Edge> edges;
  std::vector<Vertex> verts;
  std::vector<Vector2d> q;  // scratch: points of a region before its hull
  std::vector<Box2> boxes;  // scratch: displacement boxes
};

// A half-edge of a triangle in reach: its vertices in increasing order, the third vertex.
struct Half {
  int32_t lo, hi, apex, tri;
  bool fwd;  // the triangle runs lo → hi
};

// The hidden side of a solid. Where the mesh is closed and consistently oriented (every edge has
// exactly two triangles running it in opposite directions) and each shell encloses a positive
// volume, a tool touching a downward-facing triangle (outward normal z < 0) has points of that
// shell's interior just above the contact inside it: raised, it leaves the shell through a
// contact that is no higher-facing triangle's interior, so the contact's value is below the
// CL there and some kept primitive reaches the CL. The same holds for an edge whose two
// triangles face down, and for a vertex whose star faces down and projects once around it (the
// shell's interior lies just above it). Those are skipped. Any tool of revolution qualifies (its
// body lies above its profile). Windows (triangles left out) and open or unoriented meshes keep
// everything.
struct Hidden {
  bool cull = false;
  std::vector<char> facet, vertex;  // per mesh triangle / vertex, when cull
  int64_t edges = 0, vertices = 0;   // how many of each are hidden
  // Whether edge group [s, s + 2) is hidden (both triangles face down).
  bool Edge(const Vec<Half>& halves, size_t s) const {
    return cull && facet[static_cast<size_t>(halves[s].tri)] && facet[static_cast<size_t>(halves[s + 1].tri)];
  }
};

// A ball-path edge (ball.cpp: MakeBallEdge): the closed form's numbers and its oriented
// rectangle of tool centres.
struct BallEdge {
  double ax, ay, az;  // end a
  double ux, uy;      // unit horizontal direction a → b
  double lxy;         // horizontal length
  double m, mS, invS; // slope dz/dxy, m/S and 1/S with S = √(1 + m²)
  double w0, w1;      // across interval of the centres (mm, padded)
  double u0, u1;      // along interval of the centres (mm, padded)
  double y0, y1;      // region rows
  double iux, iuy;    // 1/ux, 1/uy (0 where those are 0)
  int32_t ia, ib;
};

// A ball-path vertex (ball.cpp: MakeBallVertex): its box of tool centres.
struct BallVertex {
  double x, y, z;
  double x0, x1, y0, y1;  // region box (absolute XY, padded)
  int32_t nbr0, nbr1;
};

// What every phase reads: the inputs, the numbers derived from them, the mesh's topology and the
// facets, as the set-up (setup.cpp) builds them. Built once per call; after the set-up only the
// ball path's second pass writes to it (the deferred facets, each in its own slot).
struct Context {
  Context(const gbuf::Mesh& m, const Profile& p, const Lattice& g, double floor)
      : mesh(m), prof(p), grid(g), floorZ(floor) {}
  // The inputs (mesh and profile not owned: the caller's, for the call).
  const gbuf::Mesh& mesh;
  const Profile& prof;
  const Lattice grid;     // the samples: a window of the whole grid (all of it for InverseOffsetExact)
  double floorZ;          // no CL below it, mm
  bool ballPath = false;  // a full ball (one arc on the axis, no kink): BallOffset, else GeneralOffset
  // Derived numbers (mm).
  double R = 0;        // the tool's radius
  double tip = 0;      // prof.TipHeight()
  double h = 0;        // the grid's pitch
  double scale = 0;    // 1 + R + the largest |coordinate| of a vertex in use
  double pad = 0;      // region padding against rounding of spans: 1e-9·scale
  double flatTol = 0;  // "exactly horizontal" within 1e-13·scale (z noise of a placed face)
  // Topology (setup.cpp).
  Vec<int32_t> tris;           // the triangles within the tool's reach of the grid, by band of their lowest y
  Vec<Half> halves;            // their half-edges by lower vertex, then (hi, apex)
  Vec<int32_t> groups;         // edge g: halves [groups[g], groups[g + 1]); ne() + 1 entries
  Vec<int32_t> nstart, nlist;  // vertex v's neighbours: nlist[nstart[v] .. nstart[v + 1]), in edge order
  Hidden hidden;               // the hidden side of closed solids
  // Facets, one per entry of tris (MakeFacet).
  Vec<Facet> facets;
  Vec<int32_t> facetT;                 // each facet's triangle: < 0 dropped, kDeferred not built yet
  Vec<std::array<double, 2>> facetYR;  // each facet's rows (F.y0, F.y1) apart from its 200-byte record
  // Counts and stage times, and when the set-up started.
  ExactOffsetStats st;
  std::chrono::steady_clock::time_point t0;

  int nv() const { return static_cast<int>(mesh.vertices.size()); }
  int ne() const { return static_cast<int>(groups.size()) - 1; }
  int nt() const { return static_cast<int>(tris.size()); }
};

// ---- Set-up (setup.cpp) ----
// The largest coordinate of a vertex some triangle uses (as of mesh.Bounds(), in parallel).
double MaxAbsCoordinate(const gbuf::Mesh& mesh);
// c.tris: the triangles within the tool's reach of the grid, in bands of grid rows by their lowest y.
void BandTriangles(Context& c);
// c.halves, c.groups, c.nstart, c.nlist, c.hidden from c.tris.
void BuildEdges(Context& c);
// Every facet of c.tris (MakeFacet, deferring the downward ones on the ball path).
void BuildFacets(Context& c);
// Facet k: its contact, rows and edge functions, or dropped (facetT −1); with `defer` a downward
// one only marked kDeferred until the ball path's second pass builds it.
void MakeFacet(Context& c, int k, bool defer);
// Whether an edge's triangles all lie in one exactly horizontal plane on both of its sides
// (an interior edge of a flat region: its contacts are ties the facets give).
bool FlatInterior(const gbuf::Mesh& mesh, const Vec<Half>& halves, size_t s, size_t e,
                  const Eigen::Vector3d& a, const Eigen::Vector3d& b, double flatTol);

// ---- The two paths (ball.cpp, general.cpp): from the set-up on, every sample of out. ----
void BallOffset(Context& c, gbuf::Raster<double>& out);
void GeneralOffset(Context& c, gbuf::Raster<double>& out);

}  // namespace cam::exact

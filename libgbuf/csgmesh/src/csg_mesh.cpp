// CSG trees to closed triangle meshes with CGAL's Polygon Mesh Processing corefinement.
//
// Every primitive is tessellated the way OpenSCAD 2021 does (vertices on the curved surface,
// fragment counts from get_fragments_from_r), in the node's own frame, then mapped to the world
// by the product of the transforms on its path. Points and transforms are exact
// (Exact_predicates_exact_constructions_kernel): a face shared by two operands stays exactly
// shared after any affine map, so coplanar and coincident faces are resolved exactly by the
// corefinement. Only the final mesh is rounded to doubles, keeping it a closed manifold when
// welded by coordinates (ToGbufMesh).
//
// 2-D shapes (children of extrusions) are evaluated exactly in 2-D: all loops of all leaves go
// into one constrained Delaunay triangulation (exact intersections), every triangle learns for
// each leaf whether it is inside (even-odd parity of the leaf's constraints crossed on the way
// from the infinite face), and the 2-D boolean tree is evaluated per triangle. The region's
// triangles become the caps of a prism (linear_extrude) and its boundary edges the walls, or the
// boundary is revolved about Z (rotate_extrude, torus). So 2-D booleans cost no 3-D boolean.
//
// 3-D booleans fold the children left to right (difference: children[0] minus the rest), but
// operands with strictly separated bounds are first concatenated (the union of disjoint solids
// costs nothing), and a subtrahend whose bounds miss the first child is dropped.
// CsgMeshStats::booleans counts the corefinements actually run.
//
// CGAL types stay in this file; nothing here calls code from other .cpp files of libgbuf.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <exception>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Constrained_triangulation_plus_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/bbox.h>
#include <CGAL/Polygon_mesh_processing/corefinement.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/boost/graph/Euler_operations.h>
#include <CGAL/boost/graph/helpers.h>

#include "gbuf/csg.h"
#include "gbuf/csg_mesh.h"

namespace gbuf {

namespace {

using K = CGAL::Exact_predicates_exact_constructions_kernel;
using FT = K::FT;
using P2 = K::Point_2;
using P3 = K::Point_3;
using SurfMesh = CGAL::Surface_mesh<P3>;
namespace PMP = CGAL::Polygon_mesh_processing;

// ---- Constrained triangulation for the 2-D shapes. ----
using Vb = CGAL::Triangulation_vertex_base_with_info_2<int, K>;
using FbInfo = CGAL::Triangulation_face_base_with_info_2<int, K>;
using Fb = CGAL::Constrained_triangulation_face_base_2<K, FbInfo>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using Cdt0 = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_intersections_tag>;
using Cdt = CGAL::Constrained_triangulation_plus_2<Cdt0>;

// OpenSCAD's sin_degrees / cos_degrees: exact at multiples of 30° (sin) / 60° (cos), 45° and 90°.
double SinDeg(double x) {
  if (!(x < 360.0 && x >= 0.0)) x = x < 360.0 ? std::fmod(x, 360.0) + 360.0 : std::fmod(x, 360.0);
  const bool oppose = x >= 180.0;
  if (oppose) x -= 180.0;
  if (x > 90.0) x = 180.0 - x;
  if (x < 45.0) {
    x = x == 30.0 ? 0.5 : std::sin(x * M_PI / 180.0);
  } else if (x == 45.0) {
    x = M_SQRT1_2;
  } else {
    x = std::cos((90.0 - x) * M_PI / 180.0);
  }
  return oppose ? -x : x;
}

double CosDeg(double x) {
  if (!(x < 360.0 && x >= 0.0)) x = x < 360.0 ? std::fmod(x, 360.0) + 360.0 : std::fmod(x, 360.0);
  bool oppose = x >= 180.0;
  if (oppose) x -= 180.0;
  if (x > 90.0) {
    x = 180.0 - x;
    oppose = !oppose;
  }
  if (x > 45.0) {
    x = x == 60.0 ? 0.5 : std::sin((90.0 - x) * M_PI / 180.0);
  } else if (x == 45.0) {
    x = M_SQRT1_2;
  } else {
    x = std::cos(x * M_PI / 180.0);
  }
  return oppose ? -x : x;
}

// OpenSCAD's generate_circle: vertex i at 360 i / n degrees.
std::vector<Eigen::Vector2d> CirclePoints(double r, int n) {
  std::vector<Eigen::Vector2d> c(n);
  for (int i = 0; i < n; ++i) {
    const double phi = (360.0 * i) / n;
    c[i] = {r * CosDeg(phi), r * SinDeg(phi)};
  }
  return c;
}

bool Finite(double v) { return std::isfinite(v); }

// An exact affine map of 3-space, composed exactly down the tree (so siblings that share a face
// in a common parent frame still share it exactly in the world).
struct ExactAffine3 {
  FT m[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
  bool identity = true;
  bool flips = false;  // negative determinant: faces must be reversed

  ExactAffine3 Then(const Affine3& local, bool localFlips) const {  // this ∘ local
    ExactAffine3 r;
    FT l[3][4];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) l[i][j] = FT(local.A(i, j));
      l[i][3] = FT(local.b(i));
    }
    const bool localIdentity = local.A == Eigen::Matrix3d::Identity() && local.b.isZero(0);
    if (localIdentity) {
      r = *this;
    } else if (identity) {
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j) r.m[i][j] = l[i][j];
      r.identity = false;
    } else {
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 4; ++j) {
          FT s = j == 3 ? m[i][3] : FT(0);
          for (int k = 0; k < 3; ++k) s += m[i][k] * l[k][j];
          r.m[i][j] = s;
        }
      }
      r.identity = false;
    }
    r.flips = flips != localFlips;
    return r;
  }

  P3 operator()(const P3& p) const {
    if (identity) return p;
    FT c[3];
    for (int i = 0; i < 3; ++i) {
      FT s = m[i][3];
      const FT* row = m[i];
      const FT xyz[3] = {p.x(), p.y(), p.z()};
      for (int k = 0; k < 3; ++k) {
        if (CGAL::is_zero(row[k])) continue;
        s += (row[k] == 1) ? xyz[k] : row[k] * xyz[k];
      }
      c[i] = s;
    }
    return P3(c[0], c[1], c[2]);
  }
};

// A 2-D exact frame p' = A p + b.
struct ExactAffine2 {
  FT a = 1, b = 0, c = 0, d = 1, e = 0, f = 0;  // x' = a x + b y + e, y' = c x + d y + f

  ExactAffine2 Then(const Eigen::Matrix2d& A, const Eigen::Vector2d& t) const {
    const FT la(A(0, 0)), lb(A(0, 1)), lc(A(1, 0)), ld(A(1, 1)), le(t(0)), lf(t(1));
    ExactAffine2 r;
    r.a = a * la + b * lc;
    r.b = a * lb + b * ld;
    r.c = c * la + d * lc;
    r.d = c * lb + d * ld;
    r.e = a * le + b * lf + e;
    r.f = c * le + d * lf + f;
    return r;
  }
  P2 operator()(double x, double y) const {
    const FT X(x), Y(y);
    return P2(a * X + b * Y + e, c * X + d * Y + f);
  }
};

// A triangle soup with exact points, in a node's frame until mapped to the world.
struct Soup {
  std::vector<P3> points;
  std::vector<std::vector<std::size_t>> tris;

  std::size_t Add(const P3& p) {
    points.push_back(p);
    return points.size() - 1;
  }
  std::size_t Add(double x, double y, double z) { return Add(P3(x, y, z)); }
  void Tri(std::size_t a, std::size_t b, std::size_t c) {
    if (a == b || b == c || a == c) return;
    tris.push_back({a, b, c});
  }
  void Quad(std::size_t a, std::size_t b, std::size_t c, std::size_t d) {
    Tri(a, b, c);
    Tri(a, c, d);
  }
};

struct Ctx {
  const CsgMeshOptions& opt;
  int64_t booleans = 0;

  int Fragments(double r, double fn, double fa, double fs) const {
    return CircleFragments(r, opt.fn > 0 ? opt.fn : fn, fa, fs);
  }
};

Status Invalid(const SourceLoc& loc, const std::string& what) {
  return Status(ErrorCode::kInvalidArgument, "CSG node at " + loc.ToString() + ": " + what, loc);
}
Status Unsupported(const SourceLoc& loc, const std::string& what) {
  return Status(ErrorCode::kUnsupported, "CSG node at " + loc.ToString() + ": " + what, loc);
}

// ---- Primitives, in the node's frame, outward. ----

void BoxSoup(const CsgNode& n, Soup& s) {
  const Eigen::Vector3d lo = n.center ? Eigen::Vector3d(-n.size / 2) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d hi = lo + n.size;
  std::size_t v[8];
  for (int k = 0; k < 8; ++k)
    v[k] = s.Add(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z());
  s.Quad(v[0], v[2], v[3], v[1]);  // -z
  s.Quad(v[4], v[5], v[7], v[6]);  // +z
  s.Quad(v[0], v[1], v[5], v[4]);  // -y
  s.Quad(v[2], v[6], v[7], v[3]);  // +y
  s.Quad(v[0], v[4], v[6], v[2]);  // -x
  s.Quad(v[1], v[3], v[7], v[5]);  // +x
}

// OpenSCAD's sphere: `rings` circles of `fragments` vertices, ring i at polar angle
// 180 (i + 0.5) / rings degrees, joined by bands, closed by the first and last ring as caps.
void SphereSoup(const CsgNode& n, const Ctx& ctx, Soup& s) {
  const int fragments = ctx.Fragments(n.r, n.fn, n.fa, n.fs);
  const int rings = (fragments + 1) / 2;
  std::vector<std::vector<std::size_t>> ring(rings);
  for (int i = 0; i < rings; ++i) {
    const double phi = (180.0 * (i + 0.5)) / rings;
    const double rr = n.r * SinDeg(phi), z = n.r * CosDeg(phi);
    for (const Eigen::Vector2d& p : CirclePoints(rr, fragments))
      ring[i].push_back(s.Add(p.x(), p.y(), z));
  }
  for (int k = 1; k + 1 < fragments; ++k) s.Tri(ring[0][0], ring[0][k], ring[0][k + 1]);
  const auto& last = ring[rings - 1];
  for (int k = 1; k + 1 < fragments; ++k) s.Tri(last[0], last[k + 1], last[k]);
  for (int i = 0; i + 1 < rings; ++i) {
    for (int k = 0; k < fragments; ++k) {
      const int k1 = (k + 1) % fragments;
      s.Quad(ring[i][k], ring[i + 1][k], ring[i + 1][k1], ring[i][k1]);
    }
  }
}

// OpenSCAD's cylinder: two circles of max(r1, r2)'s fragment count; a zero radius is an apex.
void CylinderSoup(const CsgNode& n, const Ctx& ctx, Soup& s) {
  const int fragments = ctx.Fragments(std::fmax(n.r1, n.r2), n.fn, n.fa, n.fs);
  const double z1 = n.center ? -n.h / 2 : 0.0, z2 = n.center ? n.h / 2 : n.h;
  auto ringOf = [&](double r, double z) {
    std::vector<std::size_t> ring;
    if (r > 0) {
      for (const Eigen::Vector2d& p : CirclePoints(r, fragments))
        ring.push_back(s.Add(p.x(), p.y(), z));
    } else {
      ring.assign(fragments, s.Add(0, 0, z));
    }
    return ring;
  };
  const std::vector<std::size_t> b = ringOf(n.r1, z1), t = ringOf(n.r2, z2);
  for (int k = 0; k < fragments; ++k) {
    const int k1 = (k + 1) % fragments;
    s.Quad(b[k], b[k1], t[k1], t[k]);  // Tri() drops the degenerate half at an apex
  }
  if (n.r1 > 0)
    for (int k = 1; k + 1 < fragments; ++k) s.Tri(b[0], b[k + 1], b[k]);
  if (n.r2 > 0)
    for (int k = 1; k + 1 < fragments; ++k) s.Tri(t[0], t[k], t[k + 1]);
}

// ---- 2-D shapes: exact regions from a constrained triangulation. ----

struct Region2 {
  std::vector<P2> points;
  std::vector<std::array<int, 3>> tris;   // counter-clockwise
  std::vector<std::array<int, 2>> edges;  // boundary, the region on the left
  bool empty() const { return tris.empty(); }
};

// The Shape2 tree flattened: leaves (their loops in the extrusion frame) and boolean nodes.
struct Flat2 {
  struct Node {
    Shape2::Kind kind;
    std::vector<int> kids;
    int leaf = -1;
  };
  std::vector<Node> nodes;
  std::vector<std::pair<int, std::vector<P2>>> loops;  // (leaf, closed loop)
  int leaves = 0;
};

Status Flatten(const Shape2& s, const ExactAffine2& parent, const Ctx& ctx, const SourceLoc& loc,
               Flat2& out, int& index) {
  if (!s.A.allFinite() || !s.b.allFinite())
    return Status(ErrorCode::kNonFinite,
                  "CSG node at " + loc.ToString() + ": 2-D frame is not finite", loc);
  if (s.A.determinant() == 0) return Invalid(loc, "singular 2-D frame");
  const ExactAffine2 frame = parent.Then(s.A, s.b);
  index = static_cast<int>(out.nodes.size());
  out.nodes.push_back({s.kind, {}, -1});
  auto addLoop = [&](int leaf, const std::vector<Eigen::Vector2d>& pts) {
    std::vector<P2> loop;
    for (const Eigen::Vector2d& p : pts) {
      P2 q = frame(p.x(), p.y());
      if (loop.empty() || loop.back() != q) loop.push_back(std::move(q));
    }
    while (loop.size() > 1 && loop.back() == loop.front()) loop.pop_back();
    if (loop.size() >= 3) out.loops.emplace_back(leaf, std::move(loop));
  };
  switch (s.kind) {
    case Shape2::Kind::kPolygon: {
      const int leaf = out.leaves++;
      out.nodes[index].leaf = leaf;
      for (const auto& loop : s.loops) {
        for (const Eigen::Vector2d& p : loop)
          if (!p.allFinite())
            return Status(ErrorCode::kNonFinite,
                          "CSG node at " + loc.ToString() + ": polygon point is not finite", loc);
        addLoop(leaf, loop);
      }
      return Status::Ok();
    }
    case Shape2::Kind::kCircle: {
      if (!Finite(s.r))
        return Status(ErrorCode::kNonFinite,
                      "CSG node at " + loc.ToString() + ": circle radius is not finite", loc);
      if (s.r <= 0)
        return Invalid(loc, "circle radius must be positive, got " + std::to_string(s.r));
      const int leaf = out.leaves++;
      out.nodes[index].leaf = leaf;
      addLoop(leaf, CirclePoints(s.r, ctx.Fragments(s.r, s.fn, s.fa, s.fs)));
      return Status::Ok();
    }
    case Shape2::Kind::kUnion:
    case Shape2::Kind::kDifference:
    case Shape2::Kind::kIntersection:
      for (const Shape2& c : s.children) {
        int k = -1;
        GBUF_RETURN_IF_ERROR(Flatten(c, frame, ctx, loc, out, k));
        out.nodes[index].kids.push_back(k);
      }
      return Status::Ok();
  }
  return Invalid(loc, "unknown 2-D shape kind");
}

bool Inside(const Flat2& f, int node, const uint64_t* bits) {
  const Flat2::Node& n = f.nodes[node];
  auto in = [&](int k) { return Inside(f, k, bits); };
  switch (n.kind) {
    case Shape2::Kind::kPolygon:
    case Shape2::Kind::kCircle:
      return (bits[n.leaf / 64] >> (n.leaf % 64)) & 1;
    case Shape2::Kind::kUnion:
      return std::any_of(n.kids.begin(), n.kids.end(), in);
    case Shape2::Kind::kDifference:
      return !n.kids.empty() && in(n.kids[0]) && std::none_of(n.kids.begin() + 1, n.kids.end(), in);
    case Shape2::Kind::kIntersection:
      return !n.kids.empty() && std::all_of(n.kids.begin(), n.kids.end(), in);
  }
  return false;
}

Status BuildRegion(const Shape2& shape, const Ctx& ctx, const SourceLoc& loc, Region2& out) {
  Flat2 flat;
  int root = -1;
  GBUF_RETURN_IF_ERROR(Flatten(shape, ExactAffine2{}, ctx, loc, flat, root));
  if (flat.loops.empty()) return Status::Ok();

  Cdt cdt;
  std::map<Cdt::Constraint_id, int> leafOf;
  for (const auto& [leaf, loop] : flat.loops)
    leafOf[cdt.insert_constraint(loop.begin(), loop.end(), true)] = leaf;
  if (cdt.dimension() < 2) return Status::Ok();

  int nFaces = 0;
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = nFaces++;
  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v) v->info() = -1;

  // Per face and leaf: inside the leaf (even-odd). Crossing an edge toggles the leaf of every
  // constraint through it (a constraint passing twice toggles twice).
  const int words = (flat.leaves + 63) / 64;
  std::vector<uint64_t> bits(static_cast<std::size_t>(nFaces) * words, 0);
  std::vector<char> seen(nFaces, 0);
  std::deque<Cdt::Face_handle> queue{cdt.infinite_face()};
  seen[cdt.infinite_face()->info()] = 1;
  while (!queue.empty()) {
    const Cdt::Face_handle f = queue.front();
    queue.pop_front();
    for (int i = 0; i < 3; ++i) {
      const Cdt::Face_handle g = f->neighbor(i);
      if (seen[g->info()]) continue;
      seen[g->info()] = 1;
      uint64_t* gb = &bits[static_cast<std::size_t>(g->info()) * words];
      const uint64_t* fb = &bits[static_cast<std::size_t>(f->info()) * words];
      std::copy(fb, fb + words, gb);
      if (cdt.is_constrained(Cdt::Edge(f, i))) {
        const auto va = f->vertex(Cdt::cw(i)), vb = f->vertex(Cdt::ccw(i));
        for (auto c = cdt.contexts_begin(va, vb); c != cdt.contexts_end(va, vb); ++c) {
          const int leaf = leafOf.at(c->id());
          gb[leaf / 64] ^= uint64_t{1} << (leaf % 64);
        }
      }
      queue.push_back(g);
    }
  }
  std::vector<char> inside(nFaces, 0);
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f)
    inside[f->info()] = Inside(flat, root, &bits[static_cast<std::size_t>(f->info()) * words]);

  auto index = [&](Cdt::Vertex_handle v) {
    if (v->info() < 0) {
      v->info() = static_cast<int>(out.points.size());
      out.points.push_back(v->point());
    }
    return v->info();
  };
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (!inside[f->info()]) continue;
    out.tris.push_back({index(f->vertex(0)), index(f->vertex(1)), index(f->vertex(2))});
    for (int i = 0; i < 3; ++i) {
      const Cdt::Face_handle g = f->neighbor(i);
      if (cdt.is_infinite(g) || !inside[g->info()])
        out.edges.push_back({index(f->vertex(Cdt::ccw(i))), index(f->vertex(Cdt::cw(i)))});
    }
  }
  return Status::Ok();
}

// linear_extrude: caps from the region's triangles, walls from its boundary.
void PrismSoup(const Region2& r, const FT& z0, const FT& z1, Soup& s) {
  const std::size_t n = r.points.size();
  for (const P2& p : r.points) s.Add(P3(p.x(), p.y(), z0));
  for (const P2& p : r.points) s.Add(P3(p.x(), p.y(), z1));
  for (const auto& t : r.tris) {
    s.Tri(n + t[0], n + t[1], n + t[2]);
    s.Tri(t[0], t[2], t[1]);
  }
  for (const auto& e : r.edges) s.Quad(e[0], e[1], n + e[1], n + e[0]);
}

// rotate_extrude about Z: the region's boundary (x is the radius, y is z), clipped to x ≥ 0,
// revolved in `fragments` steps at OpenSCAD's angles. Points on the axis are single vertices;
// boundary edges on the axis sweep nothing.
void RevolveSoup(const Region2& r, int fragments, Soup& s) {
  std::vector<std::pair<P2, P2>> segs;
  for (const auto& e : r.edges) {
    P2 p = r.points[e[0]], q = r.points[e[1]];
    const bool pNeg = p.x() < 0, qNeg = q.x() < 0;
    if (pNeg && qNeg) continue;
    if (pNeg != qNeg) {
      const FT t = p.x() / (p.x() - q.x());
      const P2 c(FT(0), p.y() + (q.y() - p.y()) * t);
      (pNeg ? p : q) = c;
    }
    if (p != q && !(CGAL::is_zero(p.x()) && CGAL::is_zero(q.x()))) segs.emplace_back(p, q);
  }
  std::vector<double> sinA(fragments), cosA(fragments);
  for (int j = 0; j < fragments; ++j) {
    const double a = -90.0 + j * 360.0 / fragments;  // OpenSCAD starts on the -X axis
    sinA[j] = SinDeg(a);
    cosA[j] = CosDeg(a);
  }
  std::map<P2, std::size_t, K::Less_xy_2> base;  // first vertex of each profile point
  auto ring = [&](const P2& p, int j) -> std::size_t {
    auto it = base.find(p);
    if (it == base.end()) {
      const std::size_t first = s.points.size();
      if (CGAL::is_zero(p.x())) {
        s.Add(P3(FT(0), FT(0), p.y()));
      } else {
        for (int k = 0; k < fragments; ++k) s.Add(P3(p.x() * sinA[k], p.x() * cosA[k], p.y()));
      }
      it = base.emplace(p, first).first;
    }
    return CGAL::is_zero(p.x()) ? it->second : it->second + (j % fragments);
  };
  for (const auto& [p, q] : segs) {
    for (int j = 0; j < fragments; ++j) {
      s.Tri(ring(p, j), ring(q, j), ring(q, j + 1));
      s.Tri(ring(p, j), ring(q, j + 1), ring(p, j + 1));
    }
  }
}

double MaxX(const Region2& r) {
  double m = 0;
  for (const P2& p : r.points) m = std::max(m, CGAL::to_double(p.x()));
  return m;
}

// ---- Soups to meshes, booleans, output. ----

// A closed mesh and whether it may touch itself: a 2-D region pinched at a vertex gives a prism
// whose soup is not a manifold; orient_polygon_soup splits the vertex, leaving two coincident
// vertices that corefinement must treat as a self-intersection. Operands built by this file are
// otherwise free of self-intersections by construction (and polyhedra are checked), so the
// costly check inside corefinement (≈5× the boolean's time) runs only for pinched operands.
struct Solid {
  SurfMesh mesh;
  bool pinched = false;
  bool empty() const { return CGAL::is_empty(mesh); }
};

Status ToSolid(Soup& s, const ExactAffine3& world, bool userMesh, const SourceLoc& loc,
               Solid& out) {
  out = Solid{};
  if (s.tris.empty()) return Status::Ok();
  if (!world.identity)
    for (P3& p : s.points) p = world(p);
  if (world.flips)
    for (auto& t : s.tris) std::swap(t[1], t[2]);
  if (userMesh) PMP::repair_polygon_soup(s.points, s.tris);
  if (!PMP::is_polygon_soup_a_polygon_mesh(s.tris)) {
    PMP::orient_polygon_soup(s.points, s.tris);
    out.pinched = true;
  }
  PMP::polygon_soup_to_polygon_mesh(s.points, s.tris, out.mesh);
  if (userMesh) {
    if (!CGAL::is_closed(out.mesh)) return Invalid(loc, "polyhedron is not closed");
    if (PMP::does_self_intersect(out.mesh)) return Unsupported(loc, "polyhedron intersects itself");
    PMP::orient_to_bound_a_volume(out.mesh);
    out.pinched = false;
  }
  return Status::Ok();
}

Status Boolean(CsgNode::Kind op, Solid& a, Solid& b, Solid& out, const SourceLoc& loc, Ctx& ctx) {
  const std::string name = op == CsgNode::Kind::kUnion        ? "union"
                           : op == CsgNode::Kind::kDifference ? "difference"
                                                              : "intersection";
  if (!CGAL::is_closed(a.mesh) || !CGAL::is_closed(b.mesh))
    return Unsupported(loc, name + " of a mesh that is not closed");
  ++ctx.booleans;
  out = Solid{};
  out.pinched = a.pinched || b.pinched;
  bool manifold = false;
  const auto np = CGAL::parameters::throw_on_self_intersection(out.pinched);
  try {
    switch (op) {
      case CsgNode::Kind::kUnion:
        manifold = PMP::corefine_and_compute_union(a.mesh, b.mesh, out.mesh, np);
        break;
      case CsgNode::Kind::kDifference:
        manifold = PMP::corefine_and_compute_difference(a.mesh, b.mesh, out.mesh, np);
        break;
      default:
        manifold = PMP::corefine_and_compute_intersection(a.mesh, b.mesh, out.mesh, np);
        break;
    }
  } catch (const PMP::Corefinement::Self_intersection_exception&) {
    return Unsupported(
        loc,
        name +
            " failed: an operand touches or intersects itself (a 2-D shape pinched at a vertex?)");
  }
  if (!manifold)
    return Unsupported(loc, name +
                                " failed: the result would not be manifold (operands touching "
                                "along an edge or at a vertex?)");
  if (out.mesh.has_garbage()) out.mesh.collect_garbage();
  return Status::Ok();
}

// Bounds of a mesh, from the interval approximations of its points: they contain the exact
// points, so strictly separated bounds mean disjoint solids.
CGAL::Bbox_3 BoundsOf(const Solid& s) { return PMP::bbox(s.mesh); }

bool Separated(const CGAL::Bbox_3& a, const CGAL::Bbox_3& b) {
  return a.xmax() < b.xmin() || b.xmax() < a.xmin() || a.ymax() < b.ymin() || b.ymax() < a.ymin() ||
         a.zmax() < b.zmin() || b.zmax() < a.zmin();
}

// Groups solids whose bounds are pairwise strictly separated into one mesh each: the union of
// disjoint solids is their concatenation, and costs no boolean.
std::vector<Solid> MergeDisjoint(std::vector<Solid>& parts) {
  struct Group {
    Solid solid;
    std::vector<CGAL::Bbox_3> bounds;
  };
  std::vector<Group> groups;
  for (Solid& p : parts) {
    const CGAL::Bbox_3 b = BoundsOf(p);
    Group* home = nullptr;
    for (Group& g : groups) {
      if (std::all_of(g.bounds.begin(), g.bounds.end(),
                      [&](const CGAL::Bbox_3& o) { return Separated(o, b); })) {
        home = &g;
        break;
      }
    }
    if (home) {
      home->solid.mesh += p.mesh;
      home->solid.pinched = home->solid.pinched || p.pinched;
      home->bounds.push_back(b);
    } else {
      groups.push_back({std::move(p), {b}});
    }
  }
  std::vector<Solid> out;
  for (Group& g : groups) out.push_back(std::move(g.solid));
  return out;
}

// The boolean of a node's evaluated children (empty meshes are empty solids), folded left to
// right: union and difference merge disjoint operands first; a subtrahend or factor whose
// bounds miss the first child costs no boolean either.
Status Combine(CsgNode::Kind op, std::vector<Solid>& kids, const SourceLoc& loc, Ctx& ctx,
               Solid& out) {
  out = Solid{};
  for (Solid& k : kids)
    if (k.mesh.has_garbage()) k.mesh.collect_garbage();
  auto apply = [&](Solid& b) -> Status {
    Solid r;
    GBUF_RETURN_IF_ERROR(Boolean(op, out, b, r, loc, ctx));
    out = std::move(r);
    return Status::Ok();
  };
  if (kids.empty()) return Status::Ok();
  if (op == CsgNode::Kind::kIntersection) {
    if (std::any_of(kids.begin(), kids.end(), [](const Solid& k) { return k.empty(); }))
      return Status::Ok();
    out = std::move(kids[0]);
    for (std::size_t i = 1; i < kids.size(); ++i) {
      if (Separated(BoundsOf(out), BoundsOf(kids[i]))) {
        out = Solid{};
        return Status::Ok();
      }
      GBUF_RETURN_IF_ERROR(apply(kids[i]));
      if (out.empty()) return Status::Ok();
    }
    return Status::Ok();
  }
  std::vector<Solid> groups;
  if (op == CsgNode::Kind::kUnion) {
    std::vector<Solid> operands;
    for (Solid& k : kids)
      if (!k.empty()) operands.push_back(std::move(k));
    if (operands.empty()) return Status::Ok();
    groups = MergeDisjoint(operands);
  } else {
    if (kids[0].empty()) return Status::Ok();
    const CGAL::Bbox_3 a = BoundsOf(kids[0]);
    std::vector<Solid> subtrahends;
    for (std::size_t i = 1; i < kids.size(); ++i)
      if (!kids[i].empty() && !Separated(a, BoundsOf(kids[i])))
        subtrahends.push_back(std::move(kids[i]));
    groups = MergeDisjoint(subtrahends);
    groups.insert(groups.begin(), std::move(kids[0]));
  }
  out = std::move(groups[0]);
  for (std::size_t i = 1; i < groups.size(); ++i) {
    GBUF_RETURN_IF_ERROR(apply(groups[i]));
    if (op == CsgNode::Kind::kDifference && out.empty()) return Status::Ok();
  }
  return Status::Ok();
}

Status Eval(const CsgNode& n, const ExactAffine3& parent, Ctx& ctx, Solid& out) {
  const SourceLoc& loc = n.loc;
  if (!n.transform.A.allFinite() || !n.transform.b.allFinite())
    return Status(ErrorCode::kNonFinite,
                  "CSG node at " + loc.ToString() + ": transform is not finite", loc);
  const double det = n.transform.A.determinant();
  if (det == 0) return Invalid(loc, "singular transform");
  const ExactAffine3 world = parent.Then(n.transform, det < 0);

  auto positive = [&](double v, const char* what) -> Status {
    if (!Finite(v))
      return Status(ErrorCode::kNonFinite,
                    "CSG node at " + loc.ToString() + ": " + what + " is not finite", loc);
    if (v <= 0)
      return Invalid(loc, std::string(what) + " must be positive, got " + std::to_string(v));
    return Status::Ok();
  };
  auto nonNegative = [&](double v, const char* what) -> Status {
    if (!Finite(v))
      return Status(ErrorCode::kNonFinite,
                    "CSG node at " + loc.ToString() + ": " + what + " is not finite", loc);
    if (v < 0)
      return Invalid(loc, std::string(what) + " must not be negative, got " + std::to_string(v));
    return Status::Ok();
  };

  Soup s;
  bool userMesh = false;
  switch (n.kind) {
    case CsgNode::Kind::kUnion:
    case CsgNode::Kind::kDifference:
    case CsgNode::Kind::kIntersection: {
      std::vector<Solid> kids(n.children.size());
      for (std::size_t i = 0; i < n.children.size(); ++i)
        GBUF_RETURN_IF_ERROR(Eval(n.children[i], world, ctx, kids[i]));
      return Combine(n.kind, kids, loc, ctx, out);
    }
    case CsgNode::Kind::kBox:
      for (int i = 0; i < 3; ++i) GBUF_RETURN_IF_ERROR(positive(n.size(i), "box size"));
      BoxSoup(n, s);
      break;
    case CsgNode::Kind::kSphere:
      GBUF_RETURN_IF_ERROR(positive(n.r, "sphere radius"));
      SphereSoup(n, ctx, s);
      break;
    case CsgNode::Kind::kCylinder:
      GBUF_RETURN_IF_ERROR(positive(n.h, "cylinder height"));
      GBUF_RETURN_IF_ERROR(nonNegative(n.r1, "cylinder r1"));
      GBUF_RETURN_IF_ERROR(nonNegative(n.r2, "cylinder r2"));
      if (n.r1 == 0 && n.r2 == 0) return Invalid(loc, "cylinder with both radii zero");
      CylinderSoup(n, ctx, s);
      break;
    case CsgNode::Kind::kTorus: {
      GBUF_RETURN_IF_ERROR(positive(n.r1, "torus major radius"));
      GBUF_RETURN_IF_ERROR(positive(n.r2, "torus minor radius"));
      if (n.r2 > n.r1) return Invalid(loc, "torus minor radius exceeds the major radius");
      Shape2 circle;
      circle.kind = Shape2::Kind::kCircle;
      circle.r = n.r2;
      circle.b = {n.r1, 0};
      circle.fn = n.fn;
      circle.fa = n.fa;
      circle.fs = n.fs;
      Region2 region;
      GBUF_RETURN_IF_ERROR(BuildRegion(circle, ctx, loc, region));
      RevolveSoup(region, ctx.Fragments(n.r1 + n.r2, n.fn, n.fa, n.fs), s);
      break;
    }
    case CsgNode::Kind::kLinearExtrude: {
      GBUF_RETURN_IF_ERROR(positive(n.h, "linear_extrude height"));
      Region2 region;
      GBUF_RETURN_IF_ERROR(BuildRegion(n.shape, ctx, loc, region));
      const FT z0 = n.center ? FT(-n.h / 2) : FT(0), z1 = n.center ? FT(n.h / 2) : FT(n.h);
      PrismSoup(region, z0, z1, s);
      break;
    }
    case CsgNode::Kind::kRotateExtrude: {
      Region2 region;
      GBUF_RETURN_IF_ERROR(BuildRegion(n.shape, ctx, loc, region));
      const double maxX = MaxX(region);
      if (!region.empty() && maxX > 0)
        RevolveSoup(region, ctx.Fragments(maxX, n.fn, n.fa, n.fs), s);
      break;
    }
    case CsgNode::Kind::kPolyhedron: {
      userMesh = true;
      const int nv = static_cast<int>(n.mesh.vertices.size());
      for (const Eigen::Vector3d& v : n.mesh.vertices) {
        if (!v.allFinite())
          return Status(ErrorCode::kNonFinite,
                        "CSG node at " + loc.ToString() + ": polyhedron vertex is not finite", loc);
        s.Add(v.x(), v.y(), v.z());
      }
      for (const auto& t : n.mesh.triangles) {
        for (int k = 0; k < 3; ++k)
          if (t[k] < 0 || t[k] >= nv)
            return Status(ErrorCode::kBadIndex,
                          "CSG node at " + loc.ToString() + ": polyhedron face refers to vertex " +
                              std::to_string(t[k]),
                          loc);
        s.tris.push_back({static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[1]),
                          static_cast<std::size_t>(t[2])});
      }
      break;
    }
  }
  return ToSolid(s, world, userMesh, loc, out);
}

// ---- Rounding the exact result to doubles. ----
//
// Distinct exact vertices can round to the same double point. Corefinement of nearly coincident
// features leaves edges and sliver triangles far below an ulp: e.g. a revolved disc's radial top
// edges and a cone's generators at the same angles (OpenSCAD's, as in samples/csg/flange.scad)
// are only nearly coplanar, since each vertex was rounded on its own, so a generator meets the
// top plane less than an ulp from the point where a radial edge meets the cone. Welded by
// coordinates (STL, AnalyzeMesh), such a tiny edge's two triangles become segments lying on their
// other edges, and each of those edges then has four triangles. So, on the exact mesh:
//  1. every edge whose ends round to the same or to adjacent doubles in each coordinate is
//     collapsed (CGAL::Euler::collapse_edge) where the link condition keeps the mesh a closed
//     manifold: the output is the plain rounding of every vertex, less those needles, with a
//     vertex moved by an ulp or so where an edge one ulp long was collapsed;
//  2. a vertex that still rounds onto another vertex with a different exact point (a collapse
//     the link condition forbids: two sheets closer than an ulp, e.g. parts touching under an
//     inexact rotation) is moved to the nearest unused double point, a few ulps away, so the
//     weld keeps the sheets apart.
// Vertices with equal exact points (a pinched operand, returned as two shells meeting there)
// stay coincident: that solid is not a manifold, and its mesh says so.
using Rounded = std::array<double, 3>;

Rounded RoundPoint(const P3& p) {
  // + 0.0: −0 is +0, as welds that compare bits see it.
  return {CGAL::to_double(p.x()) + 0.0, CGAL::to_double(p.y()) + 0.0,
          CGAL::to_double(p.z()) + 0.0};
}

// Equal or adjacent doubles.
bool WithinAnUlp(double a, double b) { return a == b || std::nextafter(a, b) == b; }

using RoundedMap = SurfMesh::Property_map<SurfMesh::Vertex_index, Rounded>;

// Step 1; returns the number of edges collapsed. `rounded` is a vertex property of `sm`.
int64_t CollapseEdgesBelowRounding(SurfMesh& sm, const RoundedMap& rounded) {
  auto belowRounding = [&](SurfMesh::Edge_index e) {
    const SurfMesh::Halfedge_index h = sm.halfedge(e);
    const Rounded &a = rounded[sm.source(h)], &b = rounded[sm.target(h)];
    return WithinAnUlp(a[0], b[0]) && WithinAnUlp(a[1], b[1]) && WithinAnUlp(a[2], b[2]);
  };
  int64_t collapsed = 0;
  for (bool progress = true; progress;) {
    progress = false;
    std::vector<SurfMesh::Edge_index> candidates;
    for (const SurfMesh::Edge_index e : sm.edges())
      if (belowRounding(e)) candidates.push_back(e);
    for (const SurfMesh::Edge_index e : candidates) {
      // An earlier collapse may have removed the edge; it cannot have moved a rounded point.
      if (sm.is_removed(e) || !belowRounding(e)) continue;
      if (!CGAL::Euler::does_satisfy_link_condition(e, sm)) continue;
      CGAL::Euler::collapse_edge(e, sm);
      ++collapsed;
      progress = true;
    }
  }
  return collapsed;
}

// Step 2: the nearest double point to c (in ulp steps along one axis) that `used` lacks.
Rounded UnusedNear(const Rounded& c, const std::set<Rounded>& used) {
  for (int steps = 1;; ++steps) {
    for (int axis = 0; axis < 3; ++axis) {
      for (const double toward : {HUGE_VAL, -HUGE_VAL}) {
        Rounded q = c;
        for (int i = 0; i < steps; ++i) q[axis] = std::nextafter(q[axis], toward);
        if (std::isfinite(q[axis]) && !used.count(q)) return q;
      }
    }
  }
}

Mesh ToGbufMesh(SurfMesh& sm) {
  if (!CGAL::is_triangle_mesh(sm)) PMP::triangulate_faces(sm);
  if (sm.has_garbage()) sm.collect_garbage();
  auto rounded = sm.add_property_map<SurfMesh::Vertex_index, Rounded>("v:gbuf_rounded").first;
  for (const SurfMesh::Vertex_index v : sm.vertices()) rounded[v] = RoundPoint(sm.point(v));
  if (CollapseEdgesBelowRounding(sm, rounded) > 0) sm.collect_garbage();

  // Vertices are numbered as sm's (no garbage left): vertex v is m.vertices[v.idx()].
  Mesh m;
  m.vertices.reserve(sm.number_of_vertices());
  std::map<Rounded, std::vector<SurfMesh::Vertex_index>> byRounding;
  std::set<Rounded> used;
  for (const SurfMesh::Vertex_index v : sm.vertices()) {
    const Rounded& c = rounded[v];
    std::vector<SurfMesh::Vertex_index>& same = byRounding[c];
    const auto twin = std::find_if(same.begin(), same.end(), [&](SurfMesh::Vertex_index w) {
      return sm.point(w) == sm.point(v);
    });
    Eigen::Vector3d out;
    if (twin != same.end()) {
      out = m.vertices[twin->idx()];  // the same exact point: the same output point
    } else {
      const Rounded q = used.count(c) ? UnusedNear(c, used) : c;
      used.insert(q);
      out = Eigen::Vector3d(q[0], q[1], q[2]);
    }
    same.push_back(v);
    m.vertices.push_back(out);
  }
  sm.remove_property_map(rounded);
  m.triangles.reserve(sm.number_of_faces());
  for (const auto f : sm.faces()) {
    std::array<int32_t, 3> t{};
    int k = 0;
    for (const auto v : CGAL::vertices_around_face(sm.halfedge(f), sm))
      t[k++] = static_cast<int32_t>(v.idx());
    m.triangles.push_back(t);
  }
  return m;
}

}  // namespace

Expected<Mesh> CsgToMesh(const CsgTree& tree, const CsgMeshOptions& opt, CsgMeshStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  Ctx ctx{opt};
  auto finish = [&]() {
    if (stats) {
      stats->booleans = ctx.booleans;
      stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  };
  if (!Finite(opt.fn)) {
    finish();
    return Status(ErrorCode::kNonFinite, "CsgMeshOptions::fn is not finite");
  }
  try {
    Solid solid;
    Status st = Eval(tree.root, ExactAffine3{}, ctx, solid);
    SurfMesh& sm = solid.mesh;
    if (!st.ok()) {
      finish();
      return st;
    }
    if (sm.number_of_faces() == 0) {
      finish();
      return Status(ErrorCode::kNoTriangles, "the CSG tree evaluates to an empty solid",
                    tree.root.loc);
    }
    Mesh m = ToGbufMesh(sm);
    finish();
    return m;
  } catch (const std::exception& e) {
    finish();
    return Status(ErrorCode::kUnsupported,
                  std::string("CGAL failed while meshing the CSG tree: ") + e.what(),
                  tree.root.loc);
  }
}

}  // namespace gbuf

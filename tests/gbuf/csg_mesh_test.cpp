// CsgToMesh (CGAL corefinement) against analytic volumes of the tessellated solids, and against
// OpenSCAD's own STL export when openscad is installed.
//
// Tolerances. Every vertex is computed once in double (r cos φ, a transform) and then carried
// exactly; the output is rounded to double once. A volume therefore agrees with the analytic
// volume of the tessellated solid to a few ulps of its magnitude: 1e-12 relative leaves three
// orders of margin. Where a boolean creates new vertices (curved wall cut by a face) those are
// exact intersection points rounded to double: still ~1e-15 relative; 1e-9 relative covers them
// with room. Bounds of transformed boxes: 1e-12 absolute (a rotation by 90° is exact in
// Affine3::RotateDeg, a translation adds one rounding).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "../peers.h"
#include "gbuf/csg.h"
#include "gbuf/csg_mesh.h"
#include "csg_builders.h"

namespace gbuf {
namespace {

using namespace testing_csg;

// ---- Mesh checks, computed here from the flat arrays. ----

struct Topology {
  bool closed = false;  // every directed edge once, and its reverse once
  int64_t badEdges = 0;
};

Topology CheckTopology(const Mesh& m) {
  std::map<std::pair<int32_t, int32_t>, int> directed;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) ++directed[{t[k], t[(k + 1) % 3]}];
  Topology r;
  for (const auto& [e, count] : directed) {
    const auto rev = directed.find({e.second, e.first});
    if (count != 1 || rev == directed.end() || rev->second != 1 || e.first == e.second)
      ++r.badEdges;
  }
  r.closed = !m.triangles.empty() && r.badEdges == 0;
  return r;
}

double SignedVolume(const Mesh& m) {
  double v = 0;
  for (int t = 0; t < static_cast<int>(m.triangles.size()); ++t)
    v += m.v(t, 0).dot(m.v(t, 1).cross(m.v(t, 2)));
  return v / 6;
}

double Area(const Mesh& m) {
  double a = 0;
  for (int t = 0; t < static_cast<int>(m.triangles.size()); ++t)
    a += (m.v(t, 1) - m.v(t, 0)).cross(m.v(t, 2) - m.v(t, 0)).norm() / 2;
  return a;
}

Bbox3 BoundsOf(const Mesh& m) {
  Bbox3 b;
  for (const auto& v : m.vertices) b.Add(v);
  return b;
}

// The area of a regular n-gon of circumradius 1.
double K(int n) { return n / 2.0 * std::sin(2 * M_PI / n); }

// ---- Tree builders. ----

CsgNode Cylinder(double r1, double r2, double h, double fn, bool center = false) {
  CsgNode n;
  n.kind = CsgNode::Kind::kCylinder;
  n.r1 = r1;
  n.r2 = r2;
  n.h = h;
  n.fn = fn;
  n.center = center;
  return n;
}

CsgNode Sphere(double r, double fn) {
  CsgNode n;
  n.kind = CsgNode::Kind::kSphere;
  n.r = r;
  n.fn = fn;
  return n;
}

Shape2 Polygon(std::vector<std::vector<Eigen::Vector2d>> loops) {
  Shape2 s;
  s.kind = Shape2::Kind::kPolygon;
  s.loops = std::move(loops);
  return s;
}

Shape2 Square(double x0, double y0, double x1, double y1) {
  return Polygon({{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}});
}

Shape2 Circle(double r, double fn, Eigen::Vector2d centre = {0, 0}) {
  Shape2 s;
  s.kind = Shape2::Kind::kCircle;
  s.r = r;
  s.fn = fn;
  s.b = centre;
  return s;
}

Shape2 Op2(Shape2::Kind kind, std::vector<Shape2> children) {
  Shape2 s;
  s.kind = kind;
  s.children = std::move(children);
  return s;
}

CsgNode LinearExtrude(Shape2 shape, double h) {
  CsgNode n;
  n.kind = CsgNode::Kind::kLinearExtrude;
  n.shape = std::move(shape);
  n.h = h;
  return n;
}

CsgNode RotateExtrude(Shape2 shape, double fn) {
  CsgNode n;
  n.kind = CsgNode::Kind::kRotateExtrude;
  n.shape = std::move(shape);
  n.fn = fn;
  return n;
}

// Meshes the tree and checks what every result must satisfy: closed, consistently oriented,
// outward (positive volume).
Mesh MeshOf(const CsgNode& root, const CsgMeshOptions& opt = {}, CsgMeshStats* stats = nullptr) {
  Expected<Mesh> m = CsgToMesh(Tree(root), opt, stats);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  if (!m.ok()) return {};
  const Topology topo = CheckTopology(*m);
  EXPECT_TRUE(topo.closed) << topo.badEdges << " edges without exactly one opposite partner";
  EXPECT_GT(SignedVolume(*m), 0) << "inside-out";
  return std::move(m).value();
}

void ExpectRel(double actual, double expected, double rel, const std::string& what) {
  EXPECT_NEAR(actual, expected, rel * std::abs(expected)) << what;
}

// ---- Fragments and primitives. ----

TEST(CsgMesh, CircleFragmentsMatchesOpenScadFormula) {
  // fragments = r < GRID_FINE ? 3 : fn > 0 ? max(fn, 3) : ceil(max(min(360 / fa, 2πr / fs), 5)).
  EXPECT_EQ(CircleFragments(10, 0, 12, 2), 30);  // 360/12 = 30 < 31.4
  EXPECT_EQ(CircleFragments(3, 0, 12, 1), 19);   // 2π·3 = 18.85
  EXPECT_EQ(CircleFragments(1, 0, 12, 2), 5);    // π < 5: the floor of 5
  EXPECT_EQ(CircleFragments(100, 0, 1, 0.5), 360);
  EXPECT_EQ(CircleFragments(5, 7, 12, 2), 7);
  EXPECT_EQ(CircleFragments(5, 7.9, 12, 2), 7);  // OpenSCAD truncates $fn
  EXPECT_EQ(CircleFragments(5, 2, 12, 2), 3);
  EXPECT_EQ(CircleFragments(0, 24, 12, 2), 3);  // r below GRID_FINE
  EXPECT_EQ(CircleFragments(1e-9, 0, 12, 2), 3);
}

TEST(CsgMesh, BoxIsExact) {
  const Mesh m = MeshOf(Box(1, 2, 3, true));
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_EQ(m.triangles.size(), 12u);
  EXPECT_DOUBLE_EQ(SignedVolume(m), 6);
  const Bbox3 b = BoundsOf(m);
  EXPECT_EQ(b.min, Eigen::Vector3d(-0.5, -1, -1.5));
  EXPECT_EQ(b.max, Eigen::Vector3d(0.5, 1, 1.5));
}

TEST(CsgMesh, CylinderHasThePolygonalVolume) {
  // V = h · n/2 r² sin(2π/n): a prism over the inscribed n-gon.
  for (int n : {3, 6, 24, 37}) {
    const Mesh m = MeshOf(Cylinder(2, 2, 3, n));
    EXPECT_EQ(m.vertices.size(), 2u * n);
    ExpectRel(SignedVolume(m), 3 * K(n) * 4, 1e-12, "fn=" + std::to_string(n));
  }
  // Default $fa = 12, $fs = 2 at r = 10: 30 fragments.
  const Mesh m = MeshOf(Cylinder(10, 10, 1, 0));
  EXPECT_EQ(m.vertices.size(), 60u);
  ExpectRel(SignedVolume(m), K(30) * 100, 1e-12, "default fragments");
}

TEST(CsgMesh, ConeAndFrustum) {
  // Frustum of regular n-gons: V = h/3 · K(n) (r1² + r1 r2 + r2²); an apex is one vertex.
  const Mesh cone = MeshOf(Cylinder(2, 0, 3, 16));
  EXPECT_EQ(cone.vertices.size(), 17u);
  ExpectRel(SignedVolume(cone), 3.0 / 3 * K(16) * 4, 1e-12, "cone");
  const Mesh apexDown = MeshOf(Cylinder(0, 2, 3, 16, true));
  ExpectRel(SignedVolume(apexDown), 3.0 / 3 * K(16) * 4, 1e-12, "inverted cone");
  const Mesh frustum = MeshOf(Cylinder(2, 1, 3, 16));
  ExpectRel(SignedVolume(frustum), 3.0 / 3 * K(16) * (4 + 2 + 1), 1e-12, "frustum");
}

TEST(CsgMesh, SphereUsesOpenScadRings) {
  // rings = (fragments + 1) / 2 circles of `fragments` vertices, ring i at polar angle
  // φ = 180 (i + 0.5) / rings; the solid is a stack of n-gon frustums between the rings.
  const double r = 5;
  for (int fragments : {3, 4, 5, 12, 13, 30}) {
    const Mesh m = MeshOf(Sphere(r, fragments));
    const int rings = (fragments + 1) / 2;
    EXPECT_EQ(m.vertices.size(), static_cast<size_t>(rings * fragments)) << fragments;
    double v = 0;
    for (int i = 0; i + 1 < rings; ++i) {
      const double p0 = M_PI * (i + 0.5) / rings, p1 = M_PI * (i + 1.5) / rings;
      const double a = r * std::sin(p0), b = r * std::sin(p1),
                   h = r * (std::cos(p0) - std::cos(p1));
      v += h / 3 * K(fragments) * (a * a + a * b + b * b);
    }
    ExpectRel(SignedVolume(m), v, 1e-12, "sphere fn=" + std::to_string(fragments));
  }
  // Default $fa/$fs: r = 10 → 30 fragments, 15 rings; r = 1 → 5 fragments, 3 rings.
  EXPECT_EQ(MeshOf(Sphere(10, 0)).vertices.size(), 450u);
  EXPECT_EQ(MeshOf(Sphere(1, 0)).vertices.size(), 15u);
}

TEST(CsgMesh, TorusIsARevolvedPolygon) {
  // Revolving a region with n steps: every horizontal section is a regular n-gon annulus, so
  // V = K(n) ∫(r_out² − r_in²) dz = n sin(2π/n) · A · x̄ (the polygonal Pappus rule). The minor
  // m-gon of radius ρ at R has A = K(m) ρ², x̄ = R.
  CsgNode t;
  t.kind = CsgNode::Kind::kTorus;
  t.r1 = 5;
  t.r2 = 1;
  t.fn = 10;
  const Mesh m = MeshOf(t);
  EXPECT_EQ(m.vertices.size(), 100u);
  ExpectRel(SignedVolume(m), 10 * std::sin(2 * M_PI / 10) * K(10) * 5, 1e-12, "torus");
  const Bbox3 b = BoundsOf(m);
  EXPECT_NEAR(b.max.z(), std::sin(2 * M_PI * 2 / 10), 1e-12);  // the minor 10-gon's top vertex
}

// ---- Booleans. ----

TEST(CsgMesh, BoxMinusThroughCylinder) {
  CsgMeshStats stats;
  const Mesh m =
      MeshOf(Op(CsgNode::Kind::kDifference,
                {Box(10, 10, 10), Moved(Cylinder(3, 3, 12, 24), Affine3::Translate(5, 5, -1))}),
             {}, &stats);
  ExpectRel(SignedVolume(m), 1000 - 10 * K(24) * 9, 1e-9, "box - cylinder");
  EXPECT_EQ(stats.booleans, 1);
  EXPECT_GT(stats.seconds, 0);
  std::cout << "box minus cylinder($fn=24): " << stats.seconds * 1e3 << " ms, "
            << m.triangles.size() << " triangles\n";
}

TEST(CsgMesh, UnionOfBoxesSharingAFaceLeavesNoInternalFace) {
  // [0,1]³ ∪ [1,2]×[0,1]² = a 2×1×1 box: V = 2, area = 10. An internal face would add 2 to the
  // area (and break the edge pairing).
  const CsgNode u =
      Op(CsgNode::Kind::kUnion, {Box(1, 1, 1), Moved(Box(1, 1, 1), Affine3::Translate(1, 0, 0))});
  CsgMeshStats stats;
  const Mesh m = MeshOf(u, {}, &stats);
  ExpectRel(SignedVolume(m), 2, 1e-12, "volume");
  ExpectRel(Area(m), 10, 1e-12, "area");
  EXPECT_EQ(stats.booleans, 1);
  for (int t = 0; t < static_cast<int>(m.triangles.size()); ++t) {
    const Eigen::Vector3d c = (m.v(t, 0) + m.v(t, 1) + m.v(t, 2)) / 3;
    EXPECT_FALSE(std::abs(c.x() - 1) < 1e-12 && c.y() > 0 && c.y() < 1 && c.z() > 0 && c.z() < 1)
        << "internal triangle at " << c.transpose();
  }
  // The same pair under an irrational rotation: the shared face stays exactly shared because
  // transforms are composed and applied exactly.
  const Mesh r = MeshOf(Moved(u, Affine3::RotateDeg(17, 31, 43)));
  ExpectRel(SignedVolume(r), 2, 1e-9, "rotated volume");
  ExpectRel(Area(r), 10, 1e-9, "rotated area");
}

TEST(CsgMesh, DifferenceSharingFaces) {
  // cube(10) − a 2×2 bar flush with its top and bottom faces: a through hole, V = 960,
  // area = 600 − 2·4 + 4·2·10 = 672 (no skin left over the hole).
  const Mesh hole =
      MeshOf(Op(CsgNode::Kind::kDifference,
                {Box(10, 10, 10), Moved(Box(2, 2, 10), Affine3::Translate(2, 2, 0))}));
  ExpectRel(SignedVolume(hole), 960, 1e-12, "through hole volume");
  ExpectRel(Area(hole), 672, 1e-12, "through hole area");
  // A − B with B the upper half of A: exactly the lower half.
  const Mesh half = MeshOf(Op(CsgNode::Kind::kDifference,
                              {Box(2, 2, 2), Moved(Box(2, 2, 1), Affine3::Translate(0, 0, 1))}));
  ExpectRel(SignedVolume(half), 4, 1e-12, "half volume");
  EXPECT_EQ(BoundsOf(half).max.z(), 1);
  // Several disjoint subtrahends are merged into one operand: one boolean in all.
  CsgMeshStats stats;
  std::vector<CsgNode> kids{Box(10, 10, 2)};
  for (int i = 0; i < 3; ++i)
    kids.push_back(Moved(Cylinder(1, 1, 4, 12), Affine3::Translate(2 + 3 * i, 5, -1)));
  const Mesh plate = MeshOf(Op(CsgNode::Kind::kDifference, kids), {}, &stats);
  ExpectRel(SignedVolume(plate), 200 - 3 * 2 * K(12), 1e-9, "plate");
  EXPECT_EQ(stats.booleans, 1);
  // Overlapping subtrahends cost one boolean each: a cross of two bars through a box.
  const Mesh cross = MeshOf(Op(CsgNode::Kind::kDifference,
                               {Box(4, 4, 1), Moved(Box(6, 1, 3), Affine3::Translate(-1, 1.5, -1)),
                                Moved(Box(1, 6, 3), Affine3::Translate(1.5, -1, -1))}),
                            {}, &stats);
  ExpectRel(SignedVolume(cross), 16 - 4 - 4 + 1, 1e-12, "cross");
  EXPECT_EQ(stats.booleans, 2);
}

TEST(CsgMesh, Intersection) {
  const Mesh cube = MeshOf(Op(CsgNode::Kind::kIntersection,
                              {Box(2, 2, 2), Moved(Box(2, 2, 2), Affine3::Translate(1, 1, 1))}));
  ExpectRel(SignedVolume(cube), 1, 1e-12, "box ∩ box");
  const Bbox3 b = BoundsOf(cube);
  EXPECT_EQ(b.min, Eigen::Vector3d(1, 1, 1));
  EXPECT_EQ(b.max, Eigen::Vector3d(2, 2, 2));
  // A cylinder cut to z ∈ [1, 3] by a wide box: V = 2 K(16) r².
  const Mesh slab =
      MeshOf(Op(CsgNode::Kind::kIntersection,
                {Cylinder(2, 2, 4, 16), Moved(Box(10, 10, 2, true), Affine3::Translate(0, 0, 2))}));
  ExpectRel(SignedVolume(slab), 2 * K(16) * 4, 1e-9, "cylinder ∩ slab");
}

TEST(CsgMesh, EmptyResults) {
  const CsgNode disjoint = Op(CsgNode::Kind::kIntersection,
                              {Box(1, 1, 1), Moved(Box(1, 1, 1), Affine3::Translate(5, 0, 0))});
  const Expected<Mesh> root = CsgToMesh(Tree(disjoint));
  ASSERT_FALSE(root.ok());
  EXPECT_EQ(root.status().code(), ErrorCode::kNoTriangles);
  // An empty operand inside the tree is fine.
  const Mesh m = MeshOf(Op(CsgNode::Kind::kUnion, {disjoint, Box(1, 2, 3)}));
  ExpectRel(SignedVolume(m), 6, 1e-12, "box ∪ ∅");
  const Mesh d = MeshOf(Op(CsgNode::Kind::kDifference, {Box(1, 2, 3), disjoint}));
  ExpectRel(SignedVolume(d), 6, 1e-12, "box − ∅");
}

// ---- Transforms. ----

TEST(CsgMesh, TransformsMoveTheBounds) {
  // Box 1×2×3, rotated 90° about Z: x ∈ [−2, 0], y ∈ [0, 1]; its parent moves it by +10 in x.
  CsgNode rotated = Moved(Box(1, 2, 3), Affine3::RotateDeg(0, 0, 90));
  CsgNode parent = Moved(Op(CsgNode::Kind::kUnion, {rotated}), Affine3::Translate(10, 0, 0));
  const Mesh m = MeshOf(parent);
  const Bbox3 b = BoundsOf(m);
  EXPECT_NEAR((b.min - Eigen::Vector3d(8, 0, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((b.max - Eigen::Vector3d(10, 1, 3)).norm(), 0, 1e-12);
  ExpectRel(SignedVolume(m), 6, 1e-12, "volume kept");
  // A mirror (negative determinant) keeps the mesh outward.
  const Mesh mirrored = MeshOf(Moved(Cylinder(2, 1, 3, 8), Affine3::Scale(-1, 1, 2)));
  ExpectRel(SignedVolume(mirrored), 2 * 3.0 / 3 * K(8) * 7, 1e-12, "mirrored frustum");
  EXPECT_NEAR(BoundsOf(mirrored).min.x(), -2, 1e-12);
  EXPECT_NEAR(BoundsOf(mirrored).max.z(), 6, 1e-12);
}

TEST(CsgMesh, OptionFnOverridesNodes) {
  CsgMeshOptions opt;
  opt.fn = 10;
  const Mesh m = MeshOf(Cylinder(2, 2, 3, 6), opt);
  EXPECT_EQ(m.vertices.size(), 20u);
  ExpectRel(SignedVolume(m), 3 * K(10) * 4, 1e-12, "fn override");
}

// ---- Extrusions. ----

TEST(CsgMesh, LinearExtrudeNonConvexPolygon) {
  // The L: a 2×2 square less its [1,2]² corner, area 3; both windings give the same solid.
  const std::vector<Eigen::Vector2d> l{{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  const Mesh m = MeshOf(LinearExtrude(Polygon({l}), 2));
  ExpectRel(SignedVolume(m), 6, 1e-12, "L ccw");
  EXPECT_EQ(m.vertices.size(), 12u);
  const std::vector<Eigen::Vector2d> cw(l.rbegin(), l.rend());
  CsgNode centred = LinearExtrude(Polygon({cw}), 2);
  centred.center = true;
  const Mesh c = MeshOf(centred);
  ExpectRel(SignedVolume(c), 6, 1e-12, "L cw");
  EXPECT_EQ(BoundsOf(c).min.z(), -1);
  EXPECT_EQ(BoundsOf(c).max.z(), 1);
}

TEST(CsgMesh, LinearExtrudeEvenOddLoops) {
  // A 4×4 square with a 2×2 hole given as a second loop (even-odd): area 12, whatever the
  // windings. A third loop inside the hole is an island: +1.
  const std::vector<Eigen::Vector2d> outer{{0, 0}, {4, 0}, {4, 4}, {0, 4}};
  const std::vector<Eigen::Vector2d> hole{{1, 1}, {3, 1}, {3, 3}, {1, 3}};
  const std::vector<Eigen::Vector2d> island{{1.5, 1.5}, {2.5, 1.5}, {2.5, 2.5}, {1.5, 2.5}};
  const Mesh m = MeshOf(LinearExtrude(Polygon({outer, hole}), 3));
  ExpectRel(SignedVolume(m), 36, 1e-12, "square with hole");
  ExpectRel(Area(m), 2 * 12 + 3 * 16 + 3 * 8, 1e-12, "area: caps, outer and inner walls");
  const std::vector<Eigen::Vector2d> holeCw(hole.rbegin(), hole.rend());
  ExpectRel(SignedVolume(MeshOf(LinearExtrude(Polygon({outer, holeCw}), 3))), 36, 1e-12, "hole cw");
  ExpectRel(SignedVolume(MeshOf(LinearExtrude(Polygon({outer, hole, island}), 3))), 39, 1e-12,
            "island");
}

TEST(CsgMesh, LinearExtrudeTwoDimensionalBooleans) {
  // 2-D booleans are evaluated exactly in 2-D: no 3-D boolean is needed.
  CsgMeshStats stats;
  const Mesh d = MeshOf(
      LinearExtrude(Op2(Shape2::Kind::kDifference, {Square(0, 0, 4, 4), Circle(1, 12, {2, 2})}), 2),
      {}, &stats);
  ExpectRel(SignedVolume(d), 2 * (16 - K(12)), 1e-12, "square − circle");
  EXPECT_EQ(stats.booleans, 0);
  const Mesh u =
      MeshOf(LinearExtrude(Op2(Shape2::Kind::kUnion, {Square(0, 0, 2, 2), Square(1, 0, 3, 2)}), 1));
  ExpectRel(SignedVolume(u), 6, 1e-12, "union of overlapping squares");
  ExpectRel(Area(u), 2 * 6 + 2 * (3 + 2), 1e-12, "no internal walls");
  const Mesh i = MeshOf(
      LinearExtrude(Op2(Shape2::Kind::kIntersection, {Square(0, 0, 2, 2), Square(1, 0, 3, 2)}), 1));
  ExpectRel(SignedVolume(i), 2, 1e-12, "intersection of squares");
  // A scaled frame: an ellipse from a 12-gon, area K(12) · 2 · 1.
  Shape2 ellipse = Circle(1, 12);
  ellipse.A = Eigen::Vector2d(2, 1).asDiagonal();
  ExpectRel(SignedVolume(MeshOf(LinearExtrude(ellipse, 1))), 2 * K(12), 1e-12, "ellipse");
}

TEST(CsgMesh, PinchedShapes) {
  // Two squares touching at a corner: the prism is two boxes sharing one vertical edge. Alone it
  // is returned as two closed shells (the shared edge split into two copies).
  const Shape2 bow = Op2(Shape2::Kind::kUnion, {Square(0, 0, 1, 1), Square(1, 1, 2, 2)});
  const Mesh m = MeshOf(LinearExtrude(bow, 1));
  ExpectRel(SignedVolume(m), 2, 1e-12, "bow tie");
  // Cut away from the pinch, the boolean is exact; through the pinch it is either exact or a
  // status naming the node.
  const Mesh away = MeshOf(
      Op(CsgNode::Kind::kDifference,
         {LinearExtrude(bow, 1), Moved(Box(0.5, 0.5, 3), Affine3::Translate(0.25, 0.25, -1))}));
  ExpectRel(SignedVolume(away), 2 - 0.25, 1e-12, "cut away from the pinch");
  CsgNode through =
      Op(CsgNode::Kind::kDifference,
         {LinearExtrude(bow, 1), Moved(Box(1, 1, 3), Affine3::Translate(0.5, 0.5, 0.5))});
  through.loc = SourceLoc{"bow.scad", 4, 3};
  const Expected<Mesh> t = CsgToMesh(Tree(through));
  if (t.ok()) {
    EXPECT_TRUE(CheckTopology(*t).closed);
    ExpectRel(SignedVolume(*t), 2 - 0.25, 1e-12, "cut through the pinch");
  } else {
    EXPECT_EQ(t.status().code(), ErrorCode::kUnsupported);
    EXPECT_NE(t.status().message().find("bow.scad:4:3"), std::string::npos) << t.status().message();
  }
  std::cout << "boolean through a pinched edge: " << t.status().ToString() << "\n";
}

TEST(CsgMesh, RotateExtrude) {
  // V = n sin(2π/n) · A · x̄ (see TorusIsARevolvedPolygon). Square [2,3]×[0,1]: a tube,
  // V = K(n)(3² − 2²).
  const Mesh tube = MeshOf(RotateExtrude(Square(2, 0, 3, 1), 16));
  ExpectRel(SignedVolume(tube), K(16) * 5, 1e-12, "tube");
  EXPECT_EQ(tube.vertices.size(), 64u);
  // A triangle with an edge on the axis: a cone, its axis points single vertices.
  const Mesh cone = MeshOf(RotateExtrude(Polygon({{{0, 0}, {1, 0}, {0, 1}}}), 16));
  ExpectRel(SignedVolume(cone), K(16) / 3, 1e-12, "cone");
  EXPECT_EQ(cone.vertices.size(), 18u);
  // Default fragments from the shape's largest radius: x = 3 → ceil(2π·3/2) = 10.
  const Mesh coarse = MeshOf(RotateExtrude(Square(2, 0, 3, 1), 0));
  EXPECT_EQ(coarse.vertices.size(), 40u);
  ExpectRel(SignedVolume(coarse), K(10) * 5, 1e-12, "default fragments");
  // 2-D booleans before revolving: a circle hole in a square profile.
  const Mesh holed = MeshOf(RotateExtrude(
      Op2(Shape2::Kind::kDifference, {Square(2, -1, 4, 1), Circle(0.5, 8, {3, 0})}), 20));
  ExpectRel(SignedVolume(holed), 20 * std::sin(2 * M_PI / 20) * (4 - K(8) * 0.25) * 3, 1e-12,
            "holed profile");
}

// ---- Rounding the exact result to doubles. ----
//
// Corefinement of nearly coincident features leaves edges far below an ulp, whose ends round to
// one double point. The output must still be a closed manifold when its vertices are welded by
// coordinates (AnalyzeMesh, STL), not only by index (CheckTopology).

// Closed and manifold by index and by coordinates, no two vertices at one point, outward.
void ExpectManifoldByCoordinates(const Mesh& m, const std::string& what) {
  const MeshStats s = AnalyzeMesh(m);
  EXPECT_TRUE(s.closed()) << what;
  EXPECT_EQ(s.boundaryEdges, 0) << what;
  EXPECT_EQ(s.nonManifoldEdges, 0) << what;
  EXPECT_EQ(s.inconsistentEdges, 0) << what;
  EXPECT_EQ(s.vertices, static_cast<int64_t>(m.vertices.size())) << what << ": coincident vertices";
  EXPECT_TRUE(CheckTopology(m).closed) << what;
  EXPECT_GT(SignedVolume(m), 0) << what;
}

TEST(CsgMesh, SubUlpEdgesAreCollapsedNotWelded) {
  // The smallest form: a revolved disc (top: a fan of radial edges at OpenSCAD's angles, here
  // 180° − 60° j) less a hexagonal cone whose generators, at 60° k, cross the top. A generator
  // and a radial edge at one angle are only nearly coplanar (1.5 sin 60° is rounded), so the
  // generator meets the top plane less than an ulp from where the radial edge meets the cone.
  // Welding the two rounded points used to leave 8 edges with four triangles.
  const Mesh m = MeshOf(Op(CsgNode::Kind::kDifference,
                           {RotateExtrude(Square(0, 0, 2, 1), 6),
                            Moved(Cylinder(0.5, 1.5, 1, 6), Affine3::Translate(0, 0, 0.5))}));
  ExpectManifoldByCoordinates(m, "disc − cone, $fn = 6");
  // The hexagonal prism (circumradius 2, height 1) less the frustum's part below z = 1 (radii
  // 0.5 to 1 over 0.5), the hexagons aligned.
  ExpectRel(SignedVolume(m), K(6) * (4 - 0.5 / 3 * (0.25 + 0.5 + 1)), 1e-9, "disc − cone");
  EXPECT_EQ(AnalyzeMesh(m).degenerateTriangles, 0);
  // With $fn = 64 some of the pairs round to neighbouring doubles instead: those needles go too.
  const Mesh fine = MeshOf(Op(CsgNode::Kind::kDifference,
                              {RotateExtrude(Square(0, 0, 2, 1), 64),
                               Moved(Cylinder(1, 1.5, 1, 64), Affine3::Translate(0, 0, 0.5))}));
  ExpectManifoldByCoordinates(fine, "disc − cone, $fn = 64");
  EXPECT_EQ(AnalyzeMesh(fine).degenerateTriangles, 0);
}

TEST(CsgMesh, FlangeIsManifoldAfterRounding) {
  // samples/csg/flange.scad: a revolved hub on a disc, less a bore, a keyway, six bolt holes and
  // a chamfer cone that cuts the hub's top (108 non-manifold edges before the fix).
  const CsgNode disc = RotateExtrude(
      Polygon({{{0, 0}, {40, 0}, {40, 8}, {18, 8}, {18, 24}, {0, 24}}}), 64);
  std::vector<CsgNode> holes;
  for (int a = 0; a < 360; a += 60)
    holes.push_back(Moved(Moved(Cylinder(3.5, 3.5, 12, 64), Affine3::Translate(30, 0, -1)),
                          Affine3::RotateDeg(0, 0, a)));
  const CsgNode flange =
      Op(CsgNode::Kind::kDifference,
         {disc, Moved(Cylinder(8, 8, 30, 64), Affine3::Translate(0, 0, -1)),
          Moved(Box(5, 5, 30), Affine3::Translate(6, -2.5, -1)),
          Op(CsgNode::Kind::kUnion, holes),
          Moved(Cylinder(8, 12, 5, 64), Affine3::Translate(0, 0, 20))});
  const Mesh m = MeshOf(flange);
  ExpectManifoldByCoordinates(m, "flange");
  EXPECT_EQ(AnalyzeMesh(m).degenerateTriangles, 0);
  // Between the revolved profile (moment 40·8·20 + 18·16·9) and that less every cutter whole.
  const double profile = 64 * std::sin(2 * M_PI / 64) * (40 * 8 * 20 + 18 * 16 * 9);
  const double cutters = K(64) * (64 * 30 + 6 * 3.5 * 3.5 * 12 + 5.0 / 3 * (64 + 96 + 144)) + 750;
  EXPECT_LT(SignedVolume(m), profile);
  EXPECT_GT(SignedVolume(m), profile - cutters);
}

TEST(CsgMesh, PartsTouchingUnderAnInexactRotationStayApart) {
  // A box rotated by a° and back (composed exactly down the tree, so not quite the identity)
  // touching [0,1]³ along its edge x = y = 1, or at its corner: the exact solids are a hair
  // apart, overlap by a hair, or touch exactly (not a manifold: an error naming the node). Where
  // the link condition forbids collapsing the rounded-together vertices, they are kept a few
  // ulps apart instead of being welded into an edge with four triangles.
  int meshed = 0;
  for (const double a : {7.0, 17.0, 31.0, 71.0, 83.0}) {
    for (const Eigen::Vector3d& at :
         {Eigen::Vector3d(1, 1, 0), Eigen::Vector3d(1, 0.5, 0), Eigen::Vector3d(1, 1, 1)}) {
      const CsgNode box = Moved(Box(1, 1, 1), Affine3::Translate(at.x(), at.y(), at.z()));
      const CsgNode turned = Op(CsgNode::Kind::kUnion, {Moved(box, Affine3::RotateDeg(0, 0, a))});
      CsgNode u = Op(CsgNode::Kind::kUnion,
                     {Box(1, 1, 1), Moved(turned, Affine3::RotateDeg(0, 0, -a))});
      u.loc = SourceLoc{"touch.scad", 1, 1};
      const std::string what = "a = " + std::to_string(a) + ", at (" + std::to_string(at.x()) +
                               ", " + std::to_string(at.y()) + ", " + std::to_string(at.z()) + ")";
      const Expected<Mesh> m = CsgToMesh(Tree(u));
      if (!m.ok()) {
        EXPECT_EQ(m.status().code(), ErrorCode::kUnsupported) << what;
        EXPECT_NE(m.status().message().find("touch.scad:1:1"), std::string::npos) << what;
        continue;
      }
      ++meshed;
      ExpectManifoldByCoordinates(*m, what);
      ExpectRel(SignedVolume(*m), 2, 1e-12, what);
    }
  }
  EXPECT_GT(meshed, 0);
}

// ---- Polyhedra and errors. ----

Mesh Tetrahedron(bool inward) {
  Mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  if (inward)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

TEST(CsgMesh, PolyhedronIsOrientedOutward) {
  for (bool inward : {false, true}) {
    CsgNode p;
    p.kind = CsgNode::Kind::kPolyhedron;
    p.mesh = Tetrahedron(inward);
    ExpectRel(SignedVolume(MeshOf(p)), 1.0 / 6, 1e-12, inward ? "inward input" : "outward input");
  }
}

TEST(CsgMesh, ErrorsNameTheNode) {
  CsgNode open;
  open.kind = CsgNode::Kind::kPolyhedron;
  open.mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  open.mesh.triangles = {{0, 1, 2}};
  open.loc = SourceLoc{"part.scad", 3, 5};
  const Expected<Mesh> m = CsgToMesh(Tree(Op(CsgNode::Kind::kUnion, {Box(1, 1, 1), open})));
  ASSERT_FALSE(m.ok());
  EXPECT_TRUE(m.status().code() == ErrorCode::kInvalidArgument ||
              m.status().code() == ErrorCode::kUnsupported)
      << m.status().ToString();
  EXPECT_NE(m.status().message().find("part.scad:3:5"), std::string::npos) << m.status().message();

  CsgNode flat = Box(1, 0, 1);
  flat.loc = SourceLoc{"part.scad", 7, 1};
  const Expected<Mesh> f = CsgToMesh(Tree(flat));
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(f.status().message().find("part.scad:7:1"), std::string::npos) << f.status().message();
}

TEST(CsgMesh, SelfIntersectingPolyhedronIsRejected) {
  // Two interpenetrating tetrahedra in one mesh: closed, but not the boundary of a solid.
  CsgNode p;
  p.kind = CsgNode::Kind::kPolyhedron;
  p.mesh = Tetrahedron(false);
  const Mesh second = Tetrahedron(false);
  for (const auto& v : second.vertices)
    p.mesh.vertices.push_back(v + Eigen::Vector3d(0.2, 0.2, 0.2));
  for (const auto& t : second.triangles) p.mesh.triangles.push_back({t[0] + 4, t[1] + 4, t[2] + 4});
  p.loc = SourceLoc{"part.scad", 9, 2};
  const Expected<Mesh> m = CsgToMesh(Tree(Op(CsgNode::Kind::kDifference, {Box(2, 2, 2), p})));
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), ErrorCode::kUnsupported) << m.status().ToString();
  EXPECT_NE(m.status().message().find("part.scad:9:2"), std::string::npos) << m.status().message();
}

TEST(CsgMesh, BoxesTouchingAlongAnEdge) {
  // The union is not a manifold (four faces on one edge): either a closed mesh of volume 2 or
  // an error that names the node, never a crash or a wrong solid.
  CsgNode u =
      Op(CsgNode::Kind::kUnion, {Box(1, 1, 1), Moved(Box(1, 1, 1), Affine3::Translate(1, 1, 0))});
  u.loc = SourceLoc{"edge.scad", 2, 1};
  const Expected<Mesh> m = CsgToMesh(Tree(u));
  if (m.ok()) {
    ExpectRel(SignedVolume(*m), 2, 1e-12, "touching boxes");
  } else {
    EXPECT_EQ(m.status().code(), ErrorCode::kUnsupported);
    EXPECT_NE(m.status().message().find("edge.scad:2:1"), std::string::npos)
        << m.status().message();
  }
  std::cout << "edge-touching union: " << m.status().ToString() << "\n";
}

TEST(CsgMesh, RotateExtrudeClipsAtTheAxis) {
  // A profile reaching into x < 0 is revolved as its part in x >= 0 (OpenSCAD rejects it; the
  // result of a valid 2-D tree is the same either way): a square [−1,1]×[0,1] gives a cylinder.
  const Mesh m = MeshOf(RotateExtrude(Square(-1, 0, 1, 1), 12));
  ExpectRel(SignedVolume(m), K(12), 1e-12, "clipped profile");
  // A circle across the axis subtracted from a square on the axis: an 8-gon of radius 1
  // centred on the square's top-left corner (0, 2).
  const Mesh d = MeshOf(RotateExtrude(
      Op2(Shape2::Kind::kDifference, {Square(0, 0, 2, 2), Circle(1, 8, {0, 2})}), 12));
  // Profile: the square less the octagon's quarter at 270°..360°, which lies inside the
  // square: area 4 − K(8)/4; the volume is n sin(2π/n) times the profile's first moment in x.
  const double qA = K(8) / 4;
  // The quarter, mirrored to 0°..90°: triangles (0,0),(1,0),(c,c) and (0,0),(c,c),(0,1),
  // c = √½, each of area c/2, x centroids (1 + c)/3 and c/3.
  const double c = M_SQRT1_2, tA = c / 2;
  const double qMx = tA * (1 + c) / 3 + tA * c / 3;
  EXPECT_NEAR(qA, 2 * tA, 1e-15);
  const double moment = 4 * 1 - qMx;  // square: A = 4, x̄ = 1
  ExpectRel(SignedVolume(d), 12 * std::sin(2 * M_PI / 12) * moment, 1e-12,
            "square − circle on the axis");
}

TEST(CsgMesh, TimingOfAPlateWithHoles) {
  // 25 through holes ($fn = 32) in a plate: disjoint, so merged into one subtrahend.
  std::vector<CsgNode> kids{Box(50, 50, 5)};
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      kids.push_back(Moved(Cylinder(3, 3, 7, 32), Affine3::Translate(5 + 10 * i, 5 + 10 * j, -1)));
  CsgMeshStats stats;
  const Mesh m = MeshOf(Op(CsgNode::Kind::kDifference, kids), {}, &stats);
  ExpectRel(SignedVolume(m), 50 * 50 * 5 - 25 * 5 * K(32) * 9, 1e-9, "plate");
  EXPECT_EQ(stats.booleans, 1);
  std::cout << "plate with 25 holes: " << stats.seconds << " s, " << m.triangles.size()
            << " triangles\n";
  // A sphere less three orthogonal bars ($fn = 48): three booleans on curved surfaces.
  std::vector<CsgNode> bars{Sphere(10, 48)};
  bars.push_back(Cylinder(4, 4, 30, 48, true));
  bars.push_back(Moved(Cylinder(4, 4, 30, 48, true), Affine3::RotateDeg(90, 0, 0)));
  bars.push_back(Moved(Cylinder(4, 4, 30, 48, true), Affine3::RotateDeg(0, 90, 0)));
  const Mesh s = MeshOf(Op(CsgNode::Kind::kDifference, bars), {}, &stats);
  EXPECT_EQ(stats.booleans, 3);
  ExpectManifoldByCoordinates(s, "sphere less 3 bars");  // 32 edges with 4 triangles once
  EXPECT_LT(SignedVolume(s),
            4.0 / 3 * M_PI * 1000 - 3 * 16 * M_PI * 10);  // less than the smooth bound
  std::cout << "sphere less 3 bars ($fn=48): " << stats.seconds << " s (" << stats.seconds / 3 * 1e3
            << " ms per boolean), " << s.triangles.size() << " triangles\n";
}

// ---- OpenSCAD's own mesh. ----

struct StlInfo {
  bool ok = false;
  double volume = 0;
  size_t uniqueVertices = 0;
};

StlInfo ReadAsciiStl(const std::string& path) {
  std::ifstream in(path);
  StlInfo info;
  if (!in) return info;
  std::string word;
  std::vector<Eigen::Vector3d> tri;
  std::set<std::tuple<double, double, double>> unique;
  while (in >> word) {
    if (word != "vertex") continue;
    Eigen::Vector3d v;
    if (!(in >> v.x() >> v.y() >> v.z())) return info;
    unique.insert({v.x(), v.y(), v.z()});
    tri.push_back(v);
    if (tri.size() == 3) {
      info.volume += tri[0].dot(tri[1].cross(tri[2])) / 6;
      tri.clear();
    }
  }
  info.ok = tri.empty() && !unique.empty();
  info.uniqueVertices = unique.size();
  return info;
}

StlInfo RunOpenScad(const std::string& name, const std::string& scad) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("gbcam_csg_mesh_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string scadPath = (dir / (name + ".scad")).string(),
                    stlPath = (dir / (name + ".stl")).string();
  std::ofstream(scadPath) << scad;
  const std::string cmd = std::string(GBCAM_OPENSCAD) + " -o '" + stlPath + "' '" + scadPath +
                          "' >'" + (dir / (name + ".log")).string() + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << cmd;
  const StlInfo info = ReadAsciiStl(stlPath);
  std::filesystem::remove_all(dir);
  return info;
}

TEST(CsgMesh, MatchesOpenScad) {
  GBCAM_NEED_PEER(PeerFound(GBCAM_OPENSCAD), "openscad (found at configure time)");
  // The STL has ~6 significant digits: 1e-3 relative on the volume.
  const StlInfo diff = RunOpenScad("diff",
                                   "difference() { cube([10, 10, 10]); translate([5, 5, -1]) "
                                   "cylinder(r = 3, h = 12, $fn = 24); }\n");
  ASSERT_TRUE(diff.ok);
  const Mesh ours =
      MeshOf(Op(CsgNode::Kind::kDifference,
                {Box(10, 10, 10), Moved(Cylinder(3, 3, 12, 24), Affine3::Translate(5, 5, -1))}));
  ExpectRel(SignedVolume(ours), diff.volume, 1e-3, "cube − cylinder vs OpenSCAD");

  // A lone sphere: OpenSCAD's rings, vertex for vertex.
  const StlInfo sphere = RunOpenScad("sphere", "sphere(r = 5, $fn = 10);\n");
  ASSERT_TRUE(sphere.ok);
  const Mesh s = MeshOf(Sphere(5, 10));
  EXPECT_EQ(s.vertices.size(), sphere.uniqueVertices);
  ExpectRel(SignedVolume(s), sphere.volume, 1e-3, "sphere vs OpenSCAD");
}

}  // namespace
}  // namespace gbuf

// CSG readers: OpenSCAD .csg text as `openscad -o part.csg` writes it (hand-copied, and, where
// OpenSCAD is installed, exported live), the TOML form, and one test per error each breaks.
#include "gbuf/csg_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "../peers.h"
#include "gbuf/csg.h"
#include "gbuf/file_io.h"

using gbuf::Affine3;
using gbuf::CsgNode;
using gbuf::CsgTree;
using gbuf::ErrorCode;
using gbuf::Expected;
using gbuf::ParseCsgToml;
using gbuf::ParseOpenScadCsg;
using gbuf::Shape2;
using Kind = gbuf::CsgNode::Kind;
using Kind2 = gbuf::Shape2::Kind;

namespace {

std::string TempDir(const std::string& sub) {
  const auto dir = std::filesystem::temp_directory_path() / "gbcam-csg-io-test" / sub;
  std::filesystem::create_directories(dir);
  return dir.string();
}

void Write(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// A closed tetrahedron, counter-clockwise outward.
const char* kTetraStl =
    "solid t\n"
    "facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nvertex 1 0 0\nendloop\nendfacet\n"
    "facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 0 1\nendloop\nendfacet\n"
    "facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 0 0 1\nvertex 0 1 0\nendloop\nendfacet\n"
    "facet normal 0 0 0\nouter loop\nvertex 1 0 0\nvertex 0 1 0\nvertex 0 0 1\nendloop\nendfacet\n"
    "endsolid t\n";

Expected<CsgTree> Scad(const std::string& text) { return ParseOpenScadCsg(text, "part.csg"); }
Expected<CsgTree> Toml(const std::string& text) { return ParseCsgToml(text, "part.toml"); }

void ExpectNear(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b, double tol) {
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), tol) << "got\n" << a << "\nexpected\n" << b;
}
void ExpectNear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol) {
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), tol) << "got " << a.transpose() << ", expected " << b.transpose();
}

double SignedVolume(const gbuf::Mesh& m) {
  double v = 0;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const int i = static_cast<int>(t);
    v += m.v(i, 0).dot(m.v(i, 1).cross(m.v(i, 2))) / 6;
  }
  return v;
}

// Expects `r` to fail with `code` at `line` (and `col` when > 0), the message holding `needle`.
void ExpectError(const Expected<CsgTree>& r, ErrorCode code, int line, int col, const std::string& needle) {
  ASSERT_FALSE(r.ok()) << "parsed, expected " << gbuf::ErrorCodeName(code);
  const gbuf::Status& s = r.status();
  EXPECT_EQ(s.code(), code) << s.ToString();
  EXPECT_EQ(s.loc().line, line) << s.ToString();
  if (col > 0) {
    EXPECT_EQ(s.loc().column, col) << s.ToString();
  }
  EXPECT_NE(s.message().find(needle), std::string::npos) << s.ToString();
}

#define ASSERT_PARSED(r) ASSERT_TRUE((r).ok()) << (r).status().ToString()

}  // namespace

// ---- OpenSCAD .csg -------------------------------------------------------------------------

TEST(OpenScadCsg, MultmatrixComposesIntoCube) {
  auto r = Scad(
      "multmatrix([[1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\tcube(size = [10, 10, 10], center = false);\n"
      "}\n");
  ASSERT_PARSED(r);
  const CsgNode& c = r->root;
  EXPECT_EQ(c.kind, Kind::kBox);
  EXPECT_EQ(c.size, Eigen::Vector3d(10, 10, 10));
  EXPECT_FALSE(c.center);
  EXPECT_EQ(c.transform.A, Eigen::Matrix3d::Identity());
  EXPECT_EQ(c.transform.b, Eigen::Vector3d(5, 0, 0));
  EXPECT_EQ(c.loc.file, "part.csg");
  EXPECT_EQ(c.loc.line, 2);
  EXPECT_EQ(c.loc.column, 2);
  EXPECT_EQ(r->source, "part.csg");
}

TEST(OpenScadCsg, NamedMatrixAndScalarCube) {
  auto r = Scad("multmatrix(m = [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) cube(size = 3);");
  // A child without braces is not OpenSCAD's export syntax: the parser wants ';' or '{'.
  ExpectError(r, ErrorCode::kSyntax, 1, 74, "expected ';' or '{'");
  r = Scad("multmatrix(m = [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) { cube(size = 3); }");
  ASSERT_PARSED(r);
  EXPECT_EQ(r->root.size, Eigen::Vector3d(3, 3, 3));
  EXPECT_EQ(r->root.transform.A, Eigen::Vector3d(2, 1, 1).asDiagonal().toDenseMatrix());
}

TEST(OpenScadCsg, CylinderKeepsTessellation) {
  auto r = Scad("cylinder($fn = 0, $fa = 12, $fs = 2, h = 10, r1 = 3, r2 = 3, center = true);");
  ASSERT_PARSED(r);
  const CsgNode& c = r->root;
  EXPECT_EQ(c.kind, Kind::kCylinder);
  EXPECT_EQ(c.h, 10);
  EXPECT_EQ(c.r1, 3);
  EXPECT_EQ(c.r2, 3);
  EXPECT_TRUE(c.center);
  EXPECT_EQ(c.fn, 0);
  EXPECT_EQ(c.fa, 12);
  EXPECT_EQ(c.fs, 2);
  r = Scad("cylinder($fn = 32, $fa = 6, $fs = 0.5, h = 2, r1 = 1, r2 = 0.5, center = false);");
  ASSERT_PARSED(r);
  EXPECT_EQ(r->root.fn, 32);
  EXPECT_EQ(r->root.fa, 6);
  EXPECT_EQ(r->root.fs, 0.5);
  EXPECT_EQ(r->root.r2, 0.5);
  EXPECT_FALSE(r->root.center);
}

TEST(OpenScadCsg, SphereAndNumberForms) {
  auto r = Scad(
      "sphere($fn = 10, $fa = 12, $fs = 2, r = 1.5e+1);\n"
      "multmatrix([[1, 0, 0, 1e-7], [0, 1, 0, 1e+20], [0, 0, 1, -0.000035], [0, 0, 0, 1]]) {\n"
      "\tsphere($fn = 10, $fa = 12, $fs = 2, r = 1E0);\n"
      "}\n"
      "multmatrix([[1, 0, 0, 1e-400], [0, 1, 0, .5], [0, 0, 1, +2], [0, 0, 0, 1]]) { sphere(r = 1); }\n");
  ASSERT_PARSED(r);
  ASSERT_EQ(r->root.kind, Kind::kUnion);
  ASSERT_EQ(r->root.children.size(), 3u);
  EXPECT_EQ(r->root.children[0].kind, Kind::kSphere);
  EXPECT_EQ(r->root.children[0].r, 15);
  EXPECT_EQ(r->root.children[0].fn, 10);
  EXPECT_EQ(r->root.children[1].r, 1);
  EXPECT_EQ(r->root.children[1].transform.b, Eigen::Vector3d(1e-7, 1e20, -0.000035));
  EXPECT_EQ(r->root.children[2].transform.b, Eigen::Vector3d(0, 0.5, 2));  // 1e-400 underflows to 0
}

TEST(OpenScadCsg, LinearExtrudeOfPolygon) {
  auto r = Scad(
      "linear_extrude(height = 5, center = false, convexity = 1, scale = [1, 1], $fn = 0, $fa = 12, $fs = 2) "
      "{\n"
      "\tpolygon(points = [[0, 0], [4, 0], [0, 3]], paths = undef, convexity = 1);\n"
      "}\n");
  ASSERT_PARSED(r);
  const CsgNode& e = r->root;
  EXPECT_EQ(e.kind, Kind::kLinearExtrude);
  EXPECT_EQ(e.h, 5);
  EXPECT_FALSE(e.center);
  EXPECT_EQ(e.loc.line, 1);
  ASSERT_EQ(e.shape.kind, Kind2::kPolygon);
  ASSERT_EQ(e.shape.loops.size(), 1u);
  ASSERT_EQ(e.shape.loops[0].size(), 3u);
  EXPECT_EQ(e.shape.loops[0][1], Eigen::Vector2d(4, 0));
  EXPECT_EQ(e.shape.loops[0][2], Eigen::Vector2d(0, 3));
  EXPECT_EQ(e.shape.A, Eigen::Matrix2d::Identity());
}

TEST(OpenScadCsg, PolygonPathsAndTwistZero) {
  // twist = 0 and slices (written by OpenSCAD when twist is given) are fine.
  auto r = Scad(
      "linear_extrude(height = 2, center = true, convexity = 1, twist = 0, slices = 1, scale = 1) {\n"
      "polygon(points = [[0, 0], [10, 0], [10, 10], [0, 10], [2, 2], [4, 2], [4, 4]], paths = [[0, 1, 2, 3], "
      "[4, 5, 6]], convexity = 1);\n}\n");
  ASSERT_PARSED(r);
  EXPECT_TRUE(r->root.center);
  ASSERT_EQ(r->root.shape.loops.size(), 2u);
  EXPECT_EQ(r->root.shape.loops[0].size(), 4u);
  ASSERT_EQ(r->root.shape.loops[1].size(), 3u);
  EXPECT_EQ(r->root.shape.loops[1][2], Eigen::Vector2d(4, 4));
}

TEST(OpenScadCsg, RotateExtrudeOfTranslatedCircle) {
  auto r = Scad(
      "rotate_extrude(angle = 360, convexity = 2, $fn = 48, $fa = 12, $fs = 2) {\n"
      "\tmultmatrix([[1, 0, 0, 10], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\t\tcircle($fn = 48, $fa = 12, $fs = 2, r = 1);\n"
      "\t}\n"
      "}\n");
  ASSERT_PARSED(r);
  const CsgNode& e = r->root;
  EXPECT_EQ(e.kind, Kind::kRotateExtrude);
  EXPECT_EQ(e.fn, 48);
  ASSERT_EQ(e.shape.kind, Kind2::kCircle);
  EXPECT_EQ(e.shape.r, 1);
  EXPECT_EQ(e.shape.fn, 48);
  EXPECT_EQ(e.shape.A, Eigen::Matrix2d::Identity());
  EXPECT_EQ(e.shape.b, Eigen::Vector2d(10, 0));
}

TEST(OpenScadCsg, TwoDBooleansAndFrames) {
  // scale 2 then translate (1, 0) inside: the circle's frame is A = 2I, b = (2, 0).
  auto r = Scad(
      "linear_extrude(height = 2, center = true, convexity = 1, scale = [1, 1], $fn = 0, $fa = 12, $fs = 2) "
      "{\n"
      "\tdifference() {\n"
      "\t\tsquare(size = [4, 6], center = true);\n"
      "\t\tmultmatrix([[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]) {\n"
      "\t\t\tmultmatrix([[1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 7], [0, 0, 0, 1]]) {\n"
      "\t\t\t\tcircle($fn = 0, $fa = 12, $fs = 2, r = 0.25);\n"
      "\t\t\t}\n"
      "\t\t}\n"
      "\t\tgroup();\n"
      "\t}\n"
      "\tsquare(size = 1, center = false);\n"
      "}\n");
  ASSERT_PARSED(r);
  const Shape2& s = r->root.shape;
  ASSERT_EQ(s.kind, Kind2::kUnion);
  ASSERT_EQ(s.children.size(), 2u);
  const Shape2& d = s.children[0];
  ASSERT_EQ(d.kind, Kind2::kDifference);
  ASSERT_EQ(d.children.size(), 2u);  // the empty group() is dropped
  ASSERT_EQ(d.children[0].kind, Kind2::kPolygon);
  const std::vector<Eigen::Vector2d> square = {{-2, -3}, {2, -3}, {2, 3}, {-2, 3}};
  EXPECT_EQ(d.children[0].loops[0], square);
  const Shape2& c = d.children[1];
  ASSERT_EQ(c.kind, Kind2::kCircle);
  EXPECT_EQ(c.A, 2 * Eigen::Matrix2d::Identity());
  EXPECT_EQ(c.b, Eigen::Vector2d(2, 0));  // z (scale and translation) does not act on 2-D shapes
  const std::vector<Eigen::Vector2d> unit = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  EXPECT_EQ(s.children[1].loops[0], unit);
}

TEST(OpenScadCsg, NestedTransformsComposeParentFirst) {
  // translate([10, 0, 0]) rotate([0, 0, 90]) translate([1, 0, 0]) cube: the cube's origin lands at
  // (10, 1, 0); the reverse order would put it at (1, 10, 0).
  auto r = Scad(
      "multmatrix([[1, 0, 0, 10], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\tmultmatrix([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\t\tgroup() {\n"
      "\t\t\tmultmatrix([[1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\t\t\t\tcube(size = [1, 2, 3], center = false);\n"
      "\t\t\t}\n"
      "\t\t}\n"
      "\t}\n"
      "}\n");
  ASSERT_PARSED(r);
  const CsgNode& c = r->root;
  ASSERT_EQ(c.kind, Kind::kBox);
  Eigen::Matrix3d rz;
  rz << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  ExpectNear(c.transform.A, rz, 1e-12);
  ExpectNear(c.transform.b, Eigen::Vector3d(10, 1, 0), 1e-12);
  ExpectNear(c.transform(Eigen::Vector3d(1, 0, 0)), Eigen::Vector3d(10, 2, 0), 1e-12);
  EXPECT_EQ(c.loc.line, 5);
}

TEST(OpenScadCsg, MultmatrixOverSeveralChildrenIsAUnionWithTheFrame) {
  // A 30° rotation (as OpenSCAD prints it, 6 digits) over a group of two cubes, as the first
  // operand of a difference: a union carrying the rotation, its children their own translations.
  const std::string rotated =
      "\tmultmatrix([[0.866025, -0.5, 0, 0], [0.5, 0.866025, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\t\tgroup() {\n"
      "\t\t\tcube(size = [1, 1, 1], center = false);\n"
      "\t\t\tmultmatrix([[1, 0, 0, 2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\t\t\t\tcube(size = [1, 1, 1], center = false);\n"
      "\t\t\t}\n"
      "\t\t\tgroup() {}\n"
      "\t\t\tgroup();\n"
      "\t\t}\n"
      "\t}\n";
  auto r = Scad("difference() {\n" + rotated + "\tsphere(r = 1);\n}\n");
  ASSERT_PARSED(r);
  ASSERT_EQ(r->root.kind, Kind::kDifference);
  const CsgNode& u = r->root.children[0];
  ASSERT_EQ(u.kind, Kind::kUnion);
  EXPECT_EQ(u.loc.line, 2);
  ASSERT_EQ(u.children.size(), 2u);  // the empty groups are dropped
  Eigen::Matrix3d rot;
  rot << 0.866025, -0.5, 0, 0.5, 0.866025, 0, 0, 0, 1;
  ExpectNear(u.transform.A, rot, 1e-12);
  EXPECT_EQ(u.children[0].transform.b, Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(u.children[1].transform.b, Eigen::Vector3d(2, 0, 0));
  ExpectNear((u.transform * u.children[1].transform).b, Eigen::Vector3d(2 * 0.866025, 1, 0), 1e-12);
  // At the top level the same union is spliced into the file's union: its frame moves into each
  // child (parent ∘ child), which places every cube where it was.
  r = Scad(rotated + "sphere(r = 1);\n");
  ASSERT_PARSED(r);
  ASSERT_EQ(r->root.kind, Kind::kUnion);
  ASSERT_EQ(r->root.children.size(), 3u);
  ExpectNear(r->root.children[0].transform.A, rot, 1e-12);
  ExpectNear(r->root.children[1].transform.A, rot, 1e-12);
  ExpectNear(r->root.children[1].transform.b, Eigen::Vector3d(2 * 0.866025, 1, 0), 1e-12);
  EXPECT_EQ(r->root.children[2].kind, Kind::kSphere);
}

TEST(OpenScadCsg, EmptyGroupsAndFiles) {
  for (const char* text : {"", "group() {}", "group();\ngroup() { group() {} }\n", "union();"}) {
    auto r = Scad(text);
    ASSERT_PARSED(r);
    EXPECT_EQ(r->root.kind, Kind::kUnion) << text;
    EXPECT_TRUE(r->root.children.empty()) << text;
  }
  // difference() of an empty first operand is empty; an empty intersection operand empties it.
  auto r = Scad(
      "difference() { group(); cube(size = [1, 1, 1], center = false); }\n"
      "intersection() { cube(size = [1, 1, 1], center = false); group(); }\n");
  ASSERT_PARSED(r);
  EXPECT_TRUE(r->root.children.empty());
}

TEST(OpenScadCsg, DifferenceOfPlateAndHole) {
  auto r = Scad(
      "difference() {\n"
      "\tcube(size = [40, 30, 5], center = false);\n"
      "\tmultmatrix([[1, 0, 0, 20], [0, 1, 0, 15], [0, 0, 1, -1], [0, 0, 0, 1]]) {\n"
      "\t\tcylinder($fn = 32, $fa = 12, $fs = 2, h = 7, r1 = 4, r2 = 4, center = false);\n"
      "\t}\n"
      "\tgroup();\n"
      "}\n");
  ASSERT_PARSED(r);
  const CsgNode& d = r->root;
  ASSERT_EQ(d.kind, Kind::kDifference);
  EXPECT_EQ(d.loc.line, 1);
  ASSERT_EQ(d.children.size(), 2u);
  EXPECT_EQ(d.children[0].kind, Kind::kBox);
  EXPECT_EQ(d.children[0].size, Eigen::Vector3d(40, 30, 5));
  const CsgNode& h = d.children[1];
  EXPECT_EQ(h.kind, Kind::kCylinder);
  EXPECT_EQ(h.transform.b, Eigen::Vector3d(20, 15, -1));
  EXPECT_EQ(h.fn, 32);
  EXPECT_EQ(h.loc.line, 4);
  // A difference left with one operand is that operand.
  r = Scad("difference() { sphere(r = 2); group(); }");
  ASSERT_PARSED(r);
  EXPECT_EQ(r->root.kind, Kind::kSphere);
}

TEST(OpenScadCsg, ColorRenderAndModifiersAreTransparent) {
  auto r = Scad(
      "\xEF\xBB\xBF"  // a byte order mark is skipped
      "color([1, 0, 0, 1]) {\n"
      "\trender(convexity = 2) {\n"
      "\t\tsphere($fn = 0, $fa = 12, $fs = 2, r = 3);\n"
      "\t}\n"
      "}\n"
      "%cube(size = [9, 9, 9], center = false);\n"
      "%hull() { cube(size = [1, 1, 1], center = false); }\n"
      "*minkowski() { cube(size = [1, 1, 1], center = false); }\n"
      "color(\"red\", 0.5) { #cube(size = [2, 2, 2], center = true); }\n"
      "/* a comment */ // and another\n");
  ASSERT_PARSED(r);
  ASSERT_EQ(r->root.kind, Kind::kUnion);
  ASSERT_EQ(r->root.children.size(), 2u);  // background (%) and disabled (*) nodes are not parts
  EXPECT_EQ(r->root.children[0].kind, Kind::kSphere);
  EXPECT_EQ(r->root.children[0].r, 3);
  EXPECT_EQ(r->root.children[0].loc.line, 3);
  EXPECT_EQ(r->root.children[1].kind, Kind::kBox);
  EXPECT_TRUE(r->root.children[1].center);
}

TEST(OpenScadCsg, PolyhedronCubeIsWoundOutward) {
  // The cube of OpenSCAD's manual (faces clockwise seen from outside).
  auto r = Scad(
      "polyhedron(points = [[0, 0, 0], [10, 0, 0], [10, 7, 0], [0, 7, 0], [0, 0, 5], [10, 0, 5], [10, 7, 5], "
      "[0, 7, 5]], faces = [[0, 1, 2, 3], [4, 5, 1, 0], [7, 6, 5, 4], [5, 6, 2, 1], [6, 7, 3, 2], [7, 4, 0, "
      "3]], "
      "convexity = 1);");
  ASSERT_PARSED(r);
  const CsgNode& p = r->root;
  ASSERT_EQ(p.kind, Kind::kPolyhedron);
  EXPECT_EQ(p.mesh.vertices.size(), 8u);
  ASSERT_EQ(p.mesh.triangles.size(), 12u);
  EXPECT_DOUBLE_EQ(SignedVolume(p.mesh), 350);
  // The bottom face [0, 1, 2, 3] reversed and fanned: (3, 2, 1), (3, 1, 0), normals −z.
  EXPECT_EQ(p.mesh.triangles[0], (std::array<int32_t, 3>{3, 2, 1}));
  EXPECT_EQ(p.mesh.triangles[1], (std::array<int32_t, 3>{3, 1, 0}));
  const gbuf::MeshStats st = gbuf::AnalyzeMesh(p.mesh);
  EXPECT_TRUE(st.closed());
  EXPECT_EQ(st.inconsistentEdges, 0);
  CsgTree t = *r;
  EXPECT_TRUE(gbuf::ValidateCsg(t).ok());
  // The pre-2014 name `triangles` for faces.
  r = Scad(
      "polyhedron(points = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "
      "triangles = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], convexity = 1);");
  ASSERT_PARSED(r);
  EXPECT_DOUBLE_EQ(SignedVolume(r->root.mesh), 1.0 / 6);
}

TEST(OpenScadCsg, PolyhedronNonConvexFacesAreEarClipped) {
  // An L-shaped prism (area 3, height 1): a fan of the L faces would cover the notch.
  std::string pts, faces;
  const double xy[6][2] = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  for (int z = 0; z < 2; ++z)
    for (const auto& p : xy)
      pts += (pts.empty() ? "" : ", ") + std::string("[") + std::to_string(p[0]) + ", " +
             std::to_string(p[1]) + ", " + std::to_string(z) + "]";
  // Bottom counter-clockwise seen from above = clockwise seen from below (outside); top reversed.
  faces = "[0, 1, 2, 3, 4, 5], [11, 10, 9, 8, 7, 6]";
  for (int i = 0; i < 6; ++i) {
    const int j = (i + 1) % 6;
    faces += ", [" + std::to_string(i) + ", " + std::to_string(i + 6) + ", " + std::to_string(j + 6) + ", " +
             std::to_string(j) + "]";
  }
  auto r = Scad("polyhedron(points = [" + pts + "], faces = [" + faces + "], convexity = 2);");
  ASSERT_PARSED(r);
  const gbuf::Mesh& m = r->root.mesh;
  EXPECT_NEAR(SignedVolume(m), 3, 1e-12);
  double bottom = 0, top = 0;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const int i = static_cast<int>(t);
    const Eigen::Vector3d n = (m.v(i, 1) - m.v(i, 0)).cross(m.v(i, 2) - m.v(i, 0));
    if (m.v(i, 0).z() == 0 && m.v(i, 1).z() == 0 && m.v(i, 2).z() == 0) {
      EXPECT_LT(n.z(), 0) << "bottom triangle " << t;
      bottom += n.norm() / 2;
    } else if (m.v(i, 0).z() == 1 && m.v(i, 1).z() == 1 && m.v(i, 2).z() == 1) {
      EXPECT_GT(n.z(), 0) << "top triangle " << t;
      top += n.norm() / 2;
    }
  }
  EXPECT_DOUBLE_EQ(bottom, 3);  // unsigned: overlapping triangles would add up to more
  EXPECT_DOUBLE_EQ(top, 3);
  EXPECT_TRUE(gbuf::AnalyzeMesh(m).closed());
}

TEST(OpenScadCsg, ImportIsAMeshLeafRelativeToTheCsg) {
  const std::string dir = TempDir("import");
  Write(dir + "/tet.stl", kTetraStl);
  const std::string text =
      "multmatrix([[1, 0, 0, 3], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) {\n"
      "\timport(file = \"tet.stl\", layer = \"\", origin = [0, 0], scale = 1, convexity = 1, $fn = 0, $fa = "
      "12, "
      "$fs = 2, timestamp = 1797485799);\n}\n";
  auto r = ParseOpenScadCsg(text, dir + "/part.csg");
  ASSERT_PARSED(r);
  EXPECT_EQ(r->root.kind, Kind::kPolyhedron);
  EXPECT_EQ(r->root.mesh.triangles.size(), 4u);
  EXPECT_EQ(r->root.transform.b, Eigen::Vector3d(3, 0, 0));
  EXPECT_EQ(r->root.loc.line, 2);
  // A missing file keeps the mesh reader's code; the escaped quote is read as a quote.
  r = ParseOpenScadCsg("import(file = \"no\\\"such.stl\");", dir + "/part.csg");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kFileOpen) << r.status().ToString();
  EXPECT_NE(r.status().ToString().find("no\"such.stl"), std::string::npos) << r.status().ToString();
  // 2-D imports have no mesh.
  ExpectError(Scad("\nimport(file = \"plate.dxf\");"), ErrorCode::kUnsupported, 2, 1, "dxf");
}

TEST(OpenScadCsg, ReadCsgByExtension) {
  const std::string dir = TempDir("read");
  Write(dir + "/a.CSG", "group() { cube(size = [1, 2, 3], center = false); }\n");
  auto r = gbuf::ReadCsg(dir + "/a.CSG");
  ASSERT_PARSED(r);
  EXPECT_EQ(r->root.size, Eigen::Vector3d(1, 2, 3));
  // ReadCsg validates: a zero-size cube parses, and fails validation.
  Write(dir + "/flat.csg", "cube(size = [1, 0, 3], center = false);\n");
  EXPECT_TRUE(gbuf::ParseOpenScadCsg("cube(size = [1, 0, 3], center = false);", "x.csg").ok());
  r = gbuf::ReadCsg(dir + "/flat.csg");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(r.status().loc().line, 1);
  Write(dir + "/b.Toml", "[part]\ncsg = { sphere = 2 }\n");
  r = gbuf::ReadCsg(dir + "/b.Toml");
  ASSERT_PARSED(r);
  EXPECT_EQ(r->root.kind, Kind::kSphere);
  r = gbuf::ReadCsg(dir + "/part.scad");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kUnknownFormat);
  r = gbuf::ReadCsg(dir + "/missing.csg");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kFileOpen);
}

// ---- OpenSCAD errors: one input broken one way each ---------------------------------------

TEST(OpenScadCsgErrors, UnsupportedNodeNamesNodeAndLine) {
  ExpectError(Scad("group() {\n\thull() {\n\t\tcube(size = [1, 1, 1], center = false);\n\t}\n}\n"),
              ErrorCode::kUnsupported, 2, 2, "OpenSCAD node 'hull' is not supported");
  ExpectError(Scad("minkowski(convexity = 0) {}"), ErrorCode::kUnsupported, 1, 1, "'minkowski'");
  ExpectError(Scad("\n\n  text(text = \"q\"uo\\te\", size = 10);"), ErrorCode::kUnsupported, 3, 3, "'text'");
  ExpectError(Scad("translate([1, 2, 3]) { cube(1); }"), ErrorCode::kUnsupported, 1, 1,
              "unknown OpenSCAD node 'translate'");
}

TEST(OpenScadCsgErrors, SyntaxErrorsGiveLineAndColumn) {
  // Missing ';': the error is at the next statement.
  ExpectError(Scad("cube(size = [1, 2, 3], center = false)\n  sphere(r = 1);"), ErrorCode::kSyntax, 2, 3,
              "expected ';' or '{'");
  ExpectError(Scad("group() {\n\tcube(size = [1, 1, 1]);\n"), ErrorCode::kSyntax, 3, 1, "missing '}'");
  ExpectError(Scad("cube(size = [1, 1 1]);"), ErrorCode::kSyntax, 1, 19, "',' or ']'");
  ExpectError(Scad("cube(size = [1, 1, 1], center = false));"), ErrorCode::kSyntax, 1, 39,
              "expected ';' or '{'");
  ExpectError(Scad("cube(size = 1x);"), ErrorCode::kSyntax, 1, 13, "malformed number");
  ExpectError(Scad("cube(size @ 1);"), ErrorCode::kSyntax, 1, 11, "unexpected character '@'");
  ExpectError(Scad("import(file = \"a.stl);"), ErrorCode::kSyntax, 1, 15, "unterminated string");
  ExpectError(Scad("cube(size = 1);\n}"), ErrorCode::kSyntax, 2, 1, "unexpected '}'");
  ExpectError(Scad("/* open"), ErrorCode::kSyntax, 1, 1, "unterminated");
  ExpectError(Scad("cube(center = maybe);"), ErrorCode::kSyntax, 1, 15, "a value");
}

TEST(OpenScadCsgErrors, NonFiniteNumbers) {
  ExpectError(Scad("cube(size = [-nan, -nan, -nan], center = false);"), ErrorCode::kNonFinite, 1, 14, "-nan");
  ExpectError(Scad("multmatrix([[1, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]]) {\n"
                   "\tcube(size = [inf, inf, inf], center = false);\n}"),
              ErrorCode::kNonFinite, 2, 15, "inf");
  ExpectError(Scad("sphere(r = 1e400);"), ErrorCode::kNonFinite, 1, 12, "overflows");
}

TEST(OpenScadCsgErrors, ExtrusionsThatAreNotStraight) {
  ExpectError(
      Scad("\nlinear_extrude(height = 3, center = false, convexity = 1, twist = 30, scale = [1, 1]) {\n"
           "\tsquare(size = [2, 2], center = false);\n}"),
      ErrorCode::kUnsupported, 2, 1, "twist");
  ExpectError(Scad("linear_extrude(height = 3, center = false, convexity = 1, scale = [2, 1]) {\n"
                   "\tsquare(size = [2, 2], center = false);\n}"),
              ErrorCode::kUnsupported, 1, 1, "scale");
  ExpectError(Scad("rotate_extrude(angle = 90, convexity = 2) {\n"
                   "\tsquare(size = [1, 1], center = false);\n}"),
              ErrorCode::kUnsupported, 1, 1, "angle");
}

TEST(OpenScadCsgErrors, DimensionAndArgumentMistakes) {
  ExpectError(Scad("cube(size = 1);\nsquare(size = [1, 1], center = false);"), ErrorCode::kUnsupported, 2, 1,
              "2-D object 'square'");
  ExpectError(Scad("linear_extrude(height = 1) {\n\tcube(size = 1);\n}"), ErrorCode::kInvalidArgument, 2, 2,
              "3-D object 'cube'");
  ExpectError(
      Scad("linear_extrude(height = 1) {\n"
           "\tmultmatrix([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]) { circle(r = 1); }\n}"),
      ErrorCode::kUnsupported, 2, 2, "mixes z");
  ExpectError(
      Scad("multmatrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]) { cube(size = 1); }"),
      ErrorCode::kUnsupported, 1, 1, "projective");
  ExpectError(Scad("multmatrix([[1, 0, 0], [0, 1, 0], [0, 0, 1]]) { cube(size = 1); }"),
              ErrorCode::kInvalidArgument, 1, 13, "4x4");
  ExpectError(Scad("cube(size = \"big\");"), ErrorCode::kInvalidArgument, 1, 13, "'size' must be");
  ExpectError(Scad("cube(size = [1, 2]);"), ErrorCode::kInvalidArgument, 1, 13, "[x, y, z]");
  ExpectError(Scad("cylinder(h = 1, r = true);"), ErrorCode::kInvalidArgument, 1, 21, "'r' must be a number");
  ExpectError(Scad("cube(1, false, 3);"), ErrorCode::kInvalidArgument, 1, 16, "too many unnamed");
  ExpectError(Scad("cube(size = 1) { sphere(r = 1); }"), ErrorCode::kInvalidArgument, 1, 1, "no children");
  ExpectError(Scad("polyhedron(points = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces = [[0, 1, 3]]);"),
              ErrorCode::kBadIndex, 1, 72, "index");
  ExpectError(Scad("polyhedron(points = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces = [[0, 1.5, 2]]);"),
              ErrorCode::kBadIndex, 1, 69, "whole number");
  ExpectError(Scad("polyhedron(points = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces = [[0, 1]]);"),
              ErrorCode::kBadFace, 1, 65, "fewer than 3");
  ExpectError(
      Scad("linear_extrude(height = 1) { polygon(points = [[0, 0], [1, 0], [0, 1]], paths = [[0, 1, 7]]); }"),
      ErrorCode::kBadIndex, 1, 89, "path index");
  ExpectError(Scad("import();"), ErrorCode::kInvalidArgument, 1, 1, "file");
}

TEST(OpenScadCsgErrors, DeepNestingIsAnError) {
  std::string deep;
  for (int i = 0; i < 2000; ++i) deep += "group() {";
  ExpectError(Scad(deep), ErrorCode::kTooLarge, 1, 0, "nesting");
  std::string vec = "cube(size = ";
  for (int i = 0; i < 2000; ++i) vec += "[";
  ExpectError(Scad(vec), ErrorCode::kTooLarge, 1, 0, "nesting");
}

// ---- TOML ------------------------------------------------------------------------------------

TEST(CsgToml, PlateWithHole) {
  auto r = Toml(
      "[part]\n"
      "eps = 1e-6\n"
      "[part.csg]\n"
      "difference = [\n"
      "  { box = [40, 30, 5] },\n"
      "  { cylinder = { h = 7, r = 4 }, translate = [20, 15, -1], fn = 32 },\n"
      "  { rotate_extrude = { shape = { circle = 1, translate = [10, 0] } }, translate = [20, 15, 5] },\n"
      "]\n");  // the example of csg_io.h
  ASSERT_PARSED(r);
  EXPECT_EQ(r->eps, 1e-6);
  const CsgNode& d = r->root;
  ASSERT_EQ(d.kind, Kind::kDifference);
  EXPECT_EQ(d.loc.line, 3);
  ASSERT_EQ(d.children.size(), 3u);
  EXPECT_EQ(d.children[2].kind, Kind::kRotateExtrude);
  EXPECT_EQ(d.children[2].transform.b, Eigen::Vector3d(20, 15, 5));
  EXPECT_EQ(d.children[0].kind, Kind::kBox);
  EXPECT_EQ(d.children[0].size, Eigen::Vector3d(40, 30, 5));
  EXPECT_EQ(d.children[0].loc.line, 5);
  const CsgNode& c = d.children[1];
  EXPECT_EQ(c.kind, Kind::kCylinder);
  EXPECT_EQ(c.h, 7);
  EXPECT_EQ(c.r1, 4);
  EXPECT_EQ(c.r2, 4);
  EXPECT_EQ(c.fn, 32);
  EXPECT_EQ(c.transform.b, Eigen::Vector3d(20, 15, -1));
  EXPECT_EQ(c.loc.line, 6);
}

TEST(CsgToml, ScaleThenRotateThenTranslate) {
  auto r = Toml(
      "[part]\ncsg = { box = 1, center = true, scale = [2, 1, 1], rotate = [0, 0, 90], translate = [10, 0, "
      "0] }\n");
  ASSERT_PARSED(r);
  const Affine3& T = r->root.transform;
  EXPECT_TRUE(r->root.center);
  // (1, 0, 0) → scaled (2, 0, 0) → rotated (0, 2, 0) → translated (10, 2, 0).
  ExpectNear(T(Eigen::Vector3d(1, 0, 0)), Eigen::Vector3d(10, 2, 0), 1e-12);
  const Affine3 want = Affine3::Translate(10, 0, 0) * Affine3::RotateDeg(0, 0, 90) * Affine3::Scale(2, 1, 1);
  ExpectNear(T.A, want.A, 0);
  ExpectNear(T.b, want.b, 0);
  r = Toml("[part]\ncsg = { sphere = 1, rotate = [30, 45, 60], scale = 3 }\n");
  ASSERT_PARSED(r);
  ExpectNear(r->root.transform.A, 3 * Affine3::RotateDeg(30, 45, 60).A, 1e-15);
  r = Toml("[part]\ncsg = { sphere = 1, rotate = 30 }\n");  // about Z
  ASSERT_PARSED(r);
  ExpectNear(r->root.transform.A, Affine3::RotateDeg(0, 0, 30).A, 0);
}

TEST(CsgToml, ExtrusionsTorusAndInheritedTessellation) {
  auto r = Toml(
      "[part]\n"
      "[part.csg]\n"
      "fn = 64\n"
      "union = [\n"
      "  { linear_extrude = { h = 5, shape = { polygon = [[0, 0], [4, 0], [0, 3]] } }, center = true },\n"
      "  { rotate_extrude = { shape = { circle = 1, translate = [10, 0] } }, fn = 48 },\n"
      "  { torus = { R = 5, r = 1 }, translate = [0, 0, 20] },\n"
      "  { linear_extrude = { h = 1, shape = { difference = [ { square = [4, 6], center = true },\n"
      "      { polygon = { points = [[0, 0], [1, 0], [1, 1], [5, 5]], paths = [[0, 1, 2]] }, rotate = 90, "
      "scale = [2, 1] }\n"
      "  ] } } },\n"
      "]\n");
  ASSERT_PARSED(r);
  const CsgNode& u = r->root;
  ASSERT_EQ(u.kind, Kind::kUnion);
  EXPECT_EQ(u.fn, 64);
  ASSERT_EQ(u.children.size(), 4u);
  const CsgNode& le = u.children[0];
  EXPECT_EQ(le.kind, Kind::kLinearExtrude);
  EXPECT_EQ(le.h, 5);
  EXPECT_TRUE(le.center);
  EXPECT_EQ(le.fn, 64);
  ASSERT_EQ(le.shape.loops.size(), 1u);
  EXPECT_EQ(le.shape.loops[0][1], Eigen::Vector2d(4, 0));
  EXPECT_EQ(le.shape.fn, 64);
  const CsgNode& re = u.children[1];
  EXPECT_EQ(re.kind, Kind::kRotateExtrude);
  EXPECT_EQ(re.fn, 48);
  EXPECT_EQ(re.shape.kind, Kind2::kCircle);
  EXPECT_EQ(re.shape.r, 1);
  EXPECT_EQ(re.shape.fn, 48);
  EXPECT_EQ(re.shape.b, Eigen::Vector2d(10, 0));
  const CsgNode& to = u.children[2];
  EXPECT_EQ(to.kind, Kind::kTorus);
  EXPECT_EQ(to.r1, 5);
  EXPECT_EQ(to.r2, 1);
  EXPECT_EQ(to.transform.b, Eigen::Vector3d(0, 0, 20));
  const Shape2& d = u.children[3].shape;
  ASSERT_EQ(d.kind, Kind2::kDifference);
  ASSERT_EQ(d.children.size(), 2u);
  const std::vector<Eigen::Vector2d> square = {{-2, -3}, {2, -3}, {2, 3}, {-2, 3}};
  EXPECT_EQ(d.children[0].loops[0], square);
  const Shape2& tri = d.children[1];
  ASSERT_EQ(tri.loops.size(), 1u);
  EXPECT_EQ(tri.loops[0].size(), 3u);
  Eigen::Matrix2d want;
  want << 0, -1, 2, 0;  // rotate 90° after scale [2, 1]
  EXPECT_EQ(tri.A, want);
}

TEST(CsgToml, MeshLeafRelativeToTheToml) {
  const std::string dir = TempDir("toml-mesh");
  std::filesystem::create_directories(dir + "/meshes");
  Write(dir + "/meshes/tet.stl", kTetraStl);
  auto r =
      ParseCsgToml("[part]\ncsg = { intersection = [ { mesh = \"meshes/tet.stl\" }, { sphere = 0.9 } ] }\n",
                   dir + "/part.toml");
  ASSERT_PARSED(r);
  ASSERT_EQ(r->root.kind, Kind::kIntersection);
  EXPECT_EQ(r->root.children[0].kind, Kind::kPolyhedron);
  EXPECT_EQ(r->root.children[0].mesh.triangles.size(), 4u);
  r = ParseCsgToml("[part]\ncsg = { mesh = \"meshes/none.stl\" }\n", dir + "/part.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kFileOpen);
  EXPECT_NE(r.status().message().find("part.toml:2"), std::string::npos) << r.status().ToString();
}

TEST(CsgTomlErrors, UnknownKeyNamesKeyAndLine) {
  ExpectError(
      Toml("[part]\n[part.csg]\nunion = [\n  { box = [1, 2, 3] },\n  { sphere = 1, colour = \"red\" },\n]\n"),
      ErrorCode::kInvalidArgument, 5, 17, "unknown key 'part.csg.union[1].colour'");
  ExpectError(Toml("[part]\ncsg = { sphere = 1 }\n[other]\nx = 1\n"), ErrorCode::kInvalidArgument, 3, 2,
              "unknown key 'other'");
  ExpectError(Toml("[part]\ncsg = { sphere = 1 }\nunits = \"mm\"\n"), ErrorCode::kInvalidArgument, 3, 1,
              "unknown key 'part.units'");
  ExpectError(Toml("[part]\ncsg = { cylinder = { h = 1, r = 1, d = 2 } }\n"), ErrorCode::kInvalidArgument, 2,
              36, "unknown key 'part.csg.cylinder.d'");
  ExpectError(Toml("[part]\ncsg = { linear_extrude = { h = 1, shape = { circle = 1, r = 2 } } }\n"),
              ErrorCode::kInvalidArgument, 2, 57, "unknown key 'part.csg.linear_extrude.shape.r'");
}

TEST(CsgTomlErrors, BadValues) {
  ExpectError(Toml("[part]\ncsg = { sphere = nan }\n"), ErrorCode::kNonFinite, 2, 18, "part.csg.sphere");
  ExpectError(Toml("[part]\ncsg = { box = [1, inf, 1] }\n"), ErrorCode::kNonFinite, 2, 19, "part.csg.box");
  ExpectError(Toml("[part]\ncsg = { sphere = -1 }\n"), ErrorCode::kInvalidArgument, 2, 18, "> 0");
  ExpectError(Toml("[part]\ncsg = { box = [1, 2] }\n"), ErrorCode::kInvalidArgument, 2, 15, "[x, y, z]");
  ExpectError(Toml("[part]\ncsg = { box = 1, sphere = 2 }\n"), ErrorCode::kInvalidArgument, 2, 18,
              "both 'box' and 'sphere'");
  ExpectError(Toml("[part]\ncsg = { translate = [1, 2, 3] }\n"), ErrorCode::kInvalidArgument, 2, 7,
              "no shape");
  ExpectError(Toml("[part]\ncsg = { sphere = 1, center = true }\n"), ErrorCode::kInvalidArgument, 2, 30,
              "box, cylinder and linear_extrude");
  ExpectError(Toml("[part]\ncsg = { box = 1, center = 1 }\n"), ErrorCode::kInvalidArgument, 2, 27,
              "true or false");
  ExpectError(Toml("[part]\ncsg = { cylinder = { h = 1 } }\n"), ErrorCode::kInvalidArgument, 2, 20, "{h, r}");
  ExpectError(Toml("[part]\ncsg = { union = { box = 1 } }\n"), ErrorCode::kInvalidArgument, 2, 17,
              "array of nodes");
  ExpectError(Toml("[part]\ncsg = { box = 1, scale = [1, 0, 1] }\n"), ErrorCode::kInvalidArgument, 2, 26,
              "non-zero");
  ExpectError(
      Toml("[part]\ncsg = { linear_extrude = { h = 1, shape = { polygon = { points = [[0, 0], [1, 0], "
           "[0, 1]], paths = [[0, 1, 3]] } } } }\n"),
      ErrorCode::kBadIndex, 2, 108, "index");
  ExpectError(Toml("[part]\neps = -1\ncsg = { sphere = 1 }\n"), ErrorCode::kInvalidArgument, 2, 7,
              "part.eps");
  ExpectError(Toml("[part]\neps = 0\n"), ErrorCode::kInvalidArgument, 1, 1, "no 'csg'");
  ExpectError(Toml("csg = { sphere = 1 }\n"), ErrorCode::kInvalidArgument, 1, 1, "unknown key 'csg'");
  ExpectError(Toml("# nothing\n"), ErrorCode::kInvalidArgument, 1, 1, "no [part]");
}

TEST(CsgTomlErrors, SyntaxErrorGivesLine) {
  const auto r = Toml("[part]\ncsg = { box = [1, 2, 3] \n");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kSyntax) << r.status().ToString();
  EXPECT_EQ(r.status().loc().line, 2) << r.status().ToString();
  EXPECT_EQ(r.status().loc().file, "part.toml");
}

// ---- Live OpenSCAD export ------------------------------------------------------------------

TEST(OpenScadCsg, ParsesWhatOpenScadExports) {
  GBCAM_NEED_PEER(PeerFound(GBCAM_OPENSCAD), "openscad (Debian openscad)");
  const std::string dir = TempDir("openscad");
  Write(dir + "/in.scad",
        "difference() { cube([40, 30, 5]); translate([20, 15, -1]) cylinder(h = 7, r = 4, $fn = 32); }\n"
        "translate([60, 0, 0]) rotate_extrude($fn = 48) translate([10, 0]) circle(r = 2);\n"
        "translate([0, 50, 0]) rotate([0, 0, 30]) scale([2, 1, 1])\n"
        "  linear_extrude(height = 3) polygon([[0, 0], [5, 0], [0, 4]]);\n"
        "for (i = [0 : 1]) translate([i * 3, -10, 0]) sphere(r = 1);\n");
  const std::string cmd =
      std::string(GBCAM_OPENSCAD) + " -o '" + dir + "/out.csg' '" + dir + "/in.scad' > '" + dir + "/openscad.log' 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << "see " << dir << "/openscad.log";
  auto r = gbuf::ReadCsg(dir + "/out.csg");  // parse and validate
  ASSERT_PARSED(r);
  const CsgNode& u = r->root;
  ASSERT_EQ(u.kind, Kind::kUnion);
  ASSERT_EQ(u.children.size(), 5u);  // the for loop's group is spliced into the top union

  const CsgNode& plate = u.children[0];
  ASSERT_EQ(plate.kind, Kind::kDifference);
  ASSERT_EQ(plate.children.size(), 2u);
  EXPECT_EQ(plate.children[0].kind, Kind::kBox);
  EXPECT_EQ(plate.children[0].size, Eigen::Vector3d(40, 30, 5));
  const CsgNode& hole = plate.children[1];
  EXPECT_EQ(hole.kind, Kind::kCylinder);
  EXPECT_EQ(hole.h, 7);
  EXPECT_EQ(hole.r1, 4);
  EXPECT_EQ(hole.fn, 32);
  EXPECT_EQ(hole.transform.b, Eigen::Vector3d(20, 15, -1));

  const CsgNode& ring = u.children[1];
  ASSERT_EQ(ring.kind, Kind::kRotateExtrude);
  EXPECT_EQ(ring.fn, 48);
  EXPECT_EQ(ring.transform.b, Eigen::Vector3d(60, 0, 0));
  ASSERT_EQ(ring.shape.kind, Kind2::kCircle);
  EXPECT_EQ(ring.shape.r, 2);
  EXPECT_EQ(ring.shape.b, Eigen::Vector2d(10, 0));

  const CsgNode& prism = u.children[2];
  ASSERT_EQ(prism.kind, Kind::kLinearExtrude);
  EXPECT_EQ(prism.h, 3);
  const Affine3 want = Affine3::Translate(0, 50, 0) * Affine3::RotateDeg(0, 0, 30) * Affine3::Scale(2, 1, 1);
  ExpectNear(prism.transform.A, want.A, 1e-6);  // OpenSCAD writes 6 significant digits
  ExpectNear(prism.transform.b, want.b, 0);
  ASSERT_EQ(prism.shape.loops.size(), 1u);
  EXPECT_EQ(prism.shape.loops[0].size(), 3u);

  EXPECT_EQ(u.children[3].kind, Kind::kSphere);
  EXPECT_EQ(u.children[4].transform.b, Eigen::Vector3d(3, -10, 0));
}

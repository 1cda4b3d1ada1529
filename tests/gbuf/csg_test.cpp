// The direct CSG G-buffer against analytic depths, and against a brute-force oracle (point
// membership scanned down each ray) on random trees of rotated primitives.
#include "gbuf/csg.h"
#include "csg_builders.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <tuple>

namespace gbuf {
namespace {

using namespace testing_csg;

using Eigen::Vector2d;
using Eigen::Vector3d;

CsgNode Sphere(double r) {
  CsgNode n;
  n.kind = CsgNode::Kind::kSphere;
  n.r = r;
  return n;
}
CsgNode Cyl(double h, double r1, double r2, bool center = false) {
  CsgNode n;
  n.kind = CsgNode::Kind::kCylinder;
  n.h = h;
  n.r1 = r1;
  n.r2 = r2;
  n.center = center;
  return n;
}
double Top(const CsgTree& t, double x, double y) {
  const auto iv = CsgIntervalsAt(t, x, y);
  return iv.empty() ? -INFINITY : iv.back().second;
}

// Regularization moves faces by at most a few eps (1e-9 relative): 1e-7 covers parts ≤ 100 mm.
constexpr double kTol = 1e-7;

TEST(Csg, AnalyticPrimitives) {
  // Sphere: z = √(r² − d²).
  const CsgTree s = Tree(Moved(Sphere(5), Affine3::Translate(1, 2, 3)));
  for (double dx : {0.0, 1.0, 3.3, 4.9}) EXPECT_NEAR(Top(s, 1 + dx, 2), 3 + std::sqrt(25 - dx * dx), kTol);
  EXPECT_EQ(Top(s, 7, 2), -INFINITY);
  // A cylinder lying along Y (rotate 90° about X): z = √(r² − x²).
  const CsgTree c = Tree(Moved(Cyl(20, 4, 4, true), Affine3::RotateDeg(90, 0, 0)));
  for (double x : {0.0, 1.5, 3.9}) {
    EXPECT_NEAR(Top(c, x, 5), std::sqrt(16 - x * x), kTol) << x;
    EXPECT_EQ(Top(c, x, 10.5), -INFINITY);
  }
  // A cone frustum r 5 → 2 over h 6, seen from above: the flat top of radius 2, then the
  // slope z = 6 (5 − ρ) / 3.
  const CsgTree k = Tree(Cyl(6, 5, 2));
  EXPECT_NEAR(Top(k, 1.9, 0), 6, kTol);
  EXPECT_NEAR(Top(k, 0, 3.5), 6 * (5 - 3.5) / 3, kTol);
  // Torus standing up (axis along Y after rotate 90° about X): (√(x² + z²) − R)² + y² = r², so
  // the top is z = √((R + √(r² − y²))² − x²) — a quartic along the ray.
  CsgNode tor;
  tor.kind = CsgNode::Kind::kTorus;
  tor.r1 = 10;
  tor.r2 = 2;
  const CsgTree t = Tree(Moved(tor, Affine3::RotateDeg(90, 0, 0)));
  for (double x : {0.0, 4.0, 9.0, 11.5})
    for (double y : {0.0, 1.0, 1.9}) {
      const double w = 10 + std::sqrt(4 - y * y);
      if (x >= w) {
        EXPECT_EQ(Top(t, x, y), -INFINITY);
        continue;
      }
      EXPECT_NEAR(Top(t, x, y), std::sqrt(w * w - x * x), 1e-6) << x << " " << y;
    }
  // Flat torus from above: z = √(r² − (ρ − R)²).
  const CsgTree tf = Tree(tor);
  EXPECT_NEAR(Top(tf, 11, 0), std::sqrt(3.0), kTol);
  EXPECT_EQ(Top(tf, 5, 0), -INFINITY);
}

TEST(Csg, Extrusions) {
  // A right triangle (0,0) (4,0) (0,3) extruded 5 mm, then laid on its side (rotate 90° about
  // X: local y → world z): the top follows the hypotenuse z = 3 (1 − x / 4).
  CsgNode e;
  e.kind = CsgNode::Kind::kLinearExtrude;
  e.h = 5;
  e.shape.kind = Shape2::Kind::kPolygon;
  e.shape.loops = {{{0, 0}, {4, 0}, {0, 3}}};
  EXPECT_NEAR(Top(Tree(e), 1, 1), 5, kTol);
  EXPECT_EQ(Top(Tree(e), 3, 2), -INFINITY);
  const CsgTree side = Tree(Moved(e, Affine3::RotateDeg(90, 0, 0)));
  for (double x : {0.5, 2.0, 3.5}) EXPECT_NEAR(Top(side, x, -2.5), 3 * (1 - x / 4), kTol) << x;
  // Rotate-extrude of the square [2, 4] × [0, 3]: a tube of height 3 between radii 2 and 4.
  CsgNode r;
  r.kind = CsgNode::Kind::kRotateExtrude;
  r.shape.kind = Shape2::Kind::kPolygon;
  r.shape.loops = {{{2, 0}, {4, 0}, {4, 3}, {2, 3}}};
  EXPECT_NEAR(Top(Tree(r), 3, 0), 3, kTol);
  EXPECT_NEAR(Top(Tree(r), 0, -2.5), 3, kTol);
  EXPECT_EQ(Top(Tree(r), 1, 1), -INFINITY);
  // Tube lying down (axis along Y): outer radius 4, inner 2, y in [0, 3] → top √(16 − x²).
  const CsgTree rs = Tree(Moved(r, Affine3::RotateDeg(-90, 0, 0)));
  for (double x : {0.0, 1.0, 3.0}) EXPECT_NEAR(Top(rs, x, 1.5), std::sqrt(16 - x * x), 1e-6) << x;
  // Rotate-extrude of a circle (a torus) lying down against the analytic standing torus.
  CsgNode rc;
  rc.kind = CsgNode::Kind::kRotateExtrude;
  rc.shape.kind = Shape2::Kind::kCircle;
  rc.shape.r = 2;
  rc.shape.b = Vector2d(10, 0);
  const CsgTree rt = Tree(Moved(rc, Affine3::RotateDeg(90, 0, 0)));
  for (double x : {0.0, 4.0, 9.0})
    for (double y : {0.0, 1.9}) {
      const double w = 10 + std::sqrt(4 - y * y);
      EXPECT_NEAR(Top(rt, x, y), std::sqrt(w * w - x * x), 1e-6) << x << " " << y;
    }
  // An elliptic profile (circle r 3 scaled [1, 2], at ρ = 10) revolved, lying down (local Z →
  // world −Y): along the world line (x, 0) the local point is (x, Z, 0), so ρ = √(x² + Z²) must
  // lie in [7, 13]: the top is √(13² − x²) (13 at x = 0, 8.307 at x = 10).
  CsgNode re;
  re.kind = CsgNode::Kind::kRotateExtrude;
  re.shape.kind = Shape2::Kind::kCircle;
  re.shape.r = 3;
  re.shape.A << 1, 0, 0, 2;
  re.shape.b = Vector2d(10, 0);
  const CsgTree ret = Tree(Moved(re, Affine3::RotateDeg(90, 0, 0)));
  for (double x : {0.0, 5.0, 10.0}) EXPECT_NEAR(Top(ret, x, 0), std::sqrt(169 - x * x), 1e-6) << x;
  // 2-D booleans: a square with a round hole, extruded.
  CsgNode plate;
  plate.kind = CsgNode::Kind::kLinearExtrude;
  plate.h = 2;
  plate.shape.kind = Shape2::Kind::kDifference;
  Shape2 sq, hole;
  sq.loops = {{{0, 0}, {10, 0}, {10, 10}, {0, 10}}};
  hole.kind = Shape2::Kind::kCircle;
  hole.r = 3;
  hole.b = Vector2d(5, 5);
  plate.shape.children = {sq, hole};
  EXPECT_EQ(Top(Tree(plate), 5, 5), -INFINITY);
  EXPECT_NEAR(Top(Tree(plate), 1, 1), 2, kTol);
}

// Coincident faces: no crack, skin or spike, and the same answer under a 1-ulp jitter.
TEST(Csg, CoplanarFacesAreStable) {
  auto jitter = [](double v, int ulps) {
    for (int k = 0; k < std::abs(ulps); ++k) v = std::nextafter(v, ulps > 0 ? INFINITY : -INFINITY);
    return v;
  };
  for (int u : {0, 1, -1}) {
    // Union of two boxes sharing the face x = 10, and one stacked on top sharing z = 5.
    const CsgTree un = Tree(Op(CsgNode::Kind::kUnion,
                               {Box(10, 10, 5), Moved(Box(10, 10, 5), Affine3::Translate(jitter(10, u), 0, 0)),
                                Moved(Box(4, 4, 3), Affine3::Translate(8, 3, jitter(5, u)))}));
    // One interval from 0 to the top everywhere; the seam x = 10 is a pixel centre.
    for (double x : {9.5, 10.0, 10.5, 9.0}) {
      const auto iv = CsgIntervalsAt(un, x, 4);
      ASSERT_EQ(iv.size(), 1u) << x << " jitter " << u;
      EXPECT_NEAR(iv[0].first, 0, kTol);
      EXPECT_NEAR(iv[0].second, 8, kTol);
    }
    // A pocket cut from the top whose cutter is flush with the top face (A − B sharing a face):
    // the floor, not a skin at the top.
    const CsgTree pocket = Tree(Op(CsgNode::Kind::kDifference,
                                   {Box(20, 20, 10), Moved(Box(6, 6, 4), Affine3::Translate(7, 7, jitter(6, u)))}));
    EXPECT_NEAR(Top(pocket, 10, 10), 6, kTol) << u;
    // A sample exactly on the pocket's wall: the cutter's closure takes it (no 1-sample spike).
    EXPECT_NEAR(Top(pocket, 7, 10), 6, kTol) << "pocket wall x = 7 is a sample, jitter " << u;
    EXPECT_NEAR(Top(pocket, 2, 2), 10, kTol);
    // A side slot flush with the side face x = 0: the face's column keeps the full height.
    const CsgTree slot = Tree(Op(CsgNode::Kind::kDifference,
                                 {Box(20, 20, 10), Moved(Box(5, 20, 4), Affine3::Translate(jitter(0, u), 0, 6))}));
    EXPECT_NEAR(Top(slot, 2, 5), 6, kTol);
    EXPECT_NEAR(Top(slot, 0, 5), 6, kTol) << "the flush face at a sample, jitter " << u;
    EXPECT_NEAR(Top(slot, 5, 5), 6, kTol) << "slot wall at a sample, jitter " << u;
    EXPECT_NEAR(Top(slot, 5.5, 5), 10, kTol);
    // A pocket whose floor lies in the plane of another pocket's floor, side by side.
    const CsgTree two = Tree(Op(CsgNode::Kind::kDifference,
                                {Box(30, 10, 10), Moved(Box(10, 6, 5), Affine3::Translate(2, 2, 5)),
                                 Moved(Box(10, 6, 5), Affine3::Translate(jitter(12, u), 2, jitter(5, u)))}));
    for (double x : {5.0, 12.0, 15.0}) {
      const auto iv = CsgIntervalsAt(two, x, 5);
      ASSERT_EQ(iv.size(), 1u) << x;
      EXPECT_NEAR(iv[0].second, 5, kTol) << x;
    }
  }
}

TEST(Csg, PolyhedronEqualsBox) {
  CsgNode p;
  p.kind = CsgNode::Kind::kPolyhedron;
  const double v[8][3] = {{0, 0, 0}, {4, 0, 0}, {4, 3, 0}, {0, 3, 0}, {0, 0, 2}, {4, 0, 2}, {4, 3, 2}, {0, 3, 2}};
  for (auto& q : v) p.mesh.vertices.emplace_back(q[0], q[1], q[2]);
  p.mesh.triangles = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                      {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  const CsgTree t = Tree(Op(CsgNode::Kind::kDifference, {Moved(p, Affine3::RotateDeg(0, 0, 30)),
                                                         Moved(Sphere(1), Affine3::Translate(0, 0, 2))}));
  EXPECT_TRUE(ValidateCsg(t).ok());
  // Rotated 30° about Z; the point (1.5, 1.5) is inside the rotated box.
  EXPECT_NEAR(Top(t, 1.0, 1.5), 2, 1e-12);
  EXPECT_NEAR(Top(t, 0.5, 0.8), 2 - std::sqrt(1 - 0.89), 1e-7);  // the sphere's dimple
}

// ---- Brute-force oracle: membership of a point, scanned down the ray. ----
bool InsideOracle(const CsgNode& n, const Affine3& parent, const Vector3d& w) {
  const Affine3 T = parent * n.transform;
  switch (n.kind) {
    case CsgNode::Kind::kUnion:
      for (const auto& k : n.children)
        if (InsideOracle(k, T, w)) return true;
      return false;
    case CsgNode::Kind::kIntersection:
      for (const auto& k : n.children)
        if (!InsideOracle(k, T, w)) return false;
      return true;
    case CsgNode::Kind::kDifference:
      if (!InsideOracle(n.children[0], T, w)) return false;
      for (size_t i = 1; i < n.children.size(); ++i)
        if (InsideOracle(n.children[i], T, w)) return false;
      return true;
    default: break;
  }
  const Vector3d q = T.A.inverse() * (w - T.b);
  switch (n.kind) {
    case CsgNode::Kind::kBox: {
      const Vector3d lo = n.center ? Vector3d(-0.5 * n.size) : Vector3d::Zero();
      return (q.array() >= lo.array()).all() && (q.array() <= (lo + n.size).array()).all();
    }
    case CsgNode::Kind::kSphere: return q.norm() <= n.r;
    case CsgNode::Kind::kCylinder: {
      const double z0 = n.center ? -0.5 * n.h : 0, s = (q.z() - z0) / n.h;
      return s >= 0 && s <= 1 && std::hypot(q.x(), q.y()) <= n.r1 + s * (n.r2 - n.r1);
    }
    default: return false;
  }
}

TEST(Csg, RandomTreesAgainstBruteForceOracle) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0, 1);
  int compared = 0;
  for (int trial = 0; trial < 30; ++trial) {
    auto prim = [&]() {
      CsgNode n;
      switch (static_cast<int>(U(rng) * 3)) {
        case 0: n = Box(2 + 6 * U(rng), 2 + 6 * U(rng), 2 + 6 * U(rng), true); break;
        case 1: n = Sphere(1.5 + 3 * U(rng)); break;
        default: n = Cyl(2 + 6 * U(rng), 1 + 3 * U(rng), 3 * U(rng), true); break;
      }
      return Moved(n, Affine3::Translate(8 * U(rng) - 4, 8 * U(rng) - 4, 8 * U(rng) - 4) *
                          Affine3::RotateDeg(360 * U(rng), 360 * U(rng), 360 * U(rng)));
    };
    const CsgNode::Kind ops[3] = {CsgNode::Kind::kUnion, CsgNode::Kind::kDifference, CsgNode::Kind::kIntersection};
    CsgNode a = Op(ops[trial % 3], {prim(), prim()});
    CsgNode b = Op(ops[(trial / 3) % 3], {prim(), prim()});
    const CsgTree t = Tree(Op(trial % 2 ? CsgNode::Kind::kUnion : CsgNode::Kind::kDifference, {a, b}));
    for (int s = 0; s < 60; ++s) {
      const double x = 12 * U(rng) - 6, y = 12 * U(rng) - 6;
      // Oracle: scan z from 20 down in steps of 0.002, then bisect to 1e-10.
      double zt = -INFINITY;
      const double step = 0.002;
      for (double z = 20; z > -20; z -= step)
        if (InsideOracle(t.root, Affine3{}, Vector3d(x, y, z))) {
          double lo = z, hi = z + step;
          for (int it = 0; it < 60; ++it) {
            const double m = 0.5 * (lo + hi);
            (InsideOracle(t.root, Affine3{}, Vector3d(x, y, m)) ? lo : hi) = m;
          }
          zt = lo;
          break;
        }
      const double got = Top(t, x, y);
      if (zt == -INFINITY) {
        // Only a sliver thinner than the scan step may be missed by the oracle.
        if (got != -INFINITY) {
          const auto iv = CsgIntervalsAt(t, x, y);
          EXPECT_LT(iv.back().second - iv.back().first, step) << trial << " " << x << " " << y;
        }
        continue;
      }
      ASSERT_NE(got, -INFINITY) << trial << " " << x << " " << y;
      // Each face is moved out by the regularization's eps (2e-8 here) along its normal, which
      // is eps / |n_z| along the ray: 1e-6 allows faces up to 89°.
      EXPECT_NEAR(got, zt, 1e-6) << trial << " " << x << " " << y;
      ++compared;
    }
  }
  EXPECT_GT(compared, 400);
}

TEST(Csg, RenderFillsPlanes) {
  const CsgTree t = Tree(Op(CsgNode::Kind::kDifference, {Box(10, 10, 4), Moved(Sphere(3), Affine3::Translate(5, 5, 4))}));
  const Grid g{0, 0, 0.5, 20, 20};
  CsgRenderStats st;
  const GBuffer b = RenderCsg(t, g, 3, &st);
  EXPECT_EQ(st.pixelsHit, 400);
  EXPECT_EQ(st.primitives, 2);
  // Centre pixel (4.75, 4.75): in the spherical dimple, normal toward the sphere's centre.
  const double dx = 4.75 - 5, dz = -std::sqrt(9 - 2 * dx * dx);
  EXPECT_NEAR(b.depth.at(9, 9), 4 + dz, kTol);
  const Normal3f n = b.normal.at(9, 9);
  EXPECT_NEAR(n.z, -dz / 3, 1e-6);
  EXPECT_NEAR(n.x, -dx / 3, 1e-6);
  EXPECT_EQ(b.face.at(9, 9), 1);  // the sphere bounds it
  EXPECT_EQ(b.face.at(0, 0), 0);
  EXPECT_EQ(b.object.at(0, 0), 3);
  EXPECT_NEAR(b.depth.at(0, 0), 4, kTol);
  EXPECT_NEAR(b.normal.at(0, 0).z, 1, 1e-12);
}

// offset > 0 grows positive operands and shrinks subtracted ones: a plate with a hole gets
// thicker and its hole narrower, both by the offset.
TEST(Csg, OffsetGrowsTheSolid) {
  CsgTree t = Tree(Op(CsgNode::Kind::kDifference, {Box(20, 20, 5), Moved(Cyl(7, 4, 4), Affine3::Translate(10, 10, -1))}));
  for (double off : {0.25, -0.25}) {
    t.offset = off;
    EXPECT_NEAR(Top(t, 2, 2), 5 + off, kTol);
    // Hole edge: inside the nominal hole at radius 4 − 0.1, material only when grown by 0.25.
    EXPECT_EQ(Top(t, 10 + 3.9, 10) != -INFINITY, off > 0) << off;
    EXPECT_EQ(Top(t, 10 + 4.1, 10) != -INFINITY, off > 0) << off;
    EXPECT_NEAR(Top(t, 10 + 4.4, 10), 5 + off, kTol) << off;
  }
}

// An explicit $fn of 3..8 is OpenSCAD's polygon (a hex nut trap), any other $fn an exact circle.
TEST(Csg, LowFnCirclesArePolygons) {
  CsgNode hex = Cyl(5, 5, 5);
  hex.fn = 6;
  EXPECT_NEAR(Top(Tree(hex), 4.9, 0), 5, kTol);             // towards a vertex (radius 5)
  EXPECT_EQ(Top(Tree(hex), 0, 4.5), -INFINITY);             // beyond the apothem 5·cos 30° = 4.33
  EXPECT_NEAR(Top(Tree(hex), 0, 4.3), 5, kTol);
  CsgNode round = Cyl(5, 5, 5);
  round.fn = 48;
  EXPECT_NEAR(Top(Tree(round), 0, 4.9), 5, kTol);           // exact circle
  CsgNode e;  // a 2-D circle of $fn 4 extruded: a square of half-diagonal 2
  e.kind = CsgNode::Kind::kLinearExtrude;
  e.h = 1;
  e.shape.kind = Shape2::Kind::kCircle;
  e.shape.r = 2;
  e.shape.fn = 4;
  EXPECT_NEAR(Top(Tree(e), 1.9, 0), 1, kTol);
  EXPECT_EQ(Top(Tree(e), 1.1, 1.1), -INFINITY);             // outside the square |x| + |y| ≤ 2
  EXPECT_EQ(CsgTessellationBound(Tree(hex)), 0);
  EXPECT_NEAR(CsgTessellationBound(Tree(round)), 5 * (1 / std::cos(M_PI / 48) - 1), 1e-15);
}

// The conservative max plane never lies below the solid anywhere in a cell: against the direct
// top at a 9 × 9 lattice of points across each closed cell, on random trees of upright and
// tilted primitives of every kind; and it is exact on flat tops.
TEST(Csg, ConservativeMaxPlaneBoundsEveryCell) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  auto prim = [&](bool tilt) {
    CsgNode n;
    switch (static_cast<int>(U(rng) * 6)) {
      case 0: n = Box(2 + 6 * U(rng), 2 + 6 * U(rng), 2 + 6 * U(rng), true); break;
      case 1: n = Sphere(1.5 + 3 * U(rng)); break;
      case 2: n = Cyl(2 + 6 * U(rng), 1 + 3 * U(rng), 3 * U(rng), true); break;
      case 3: {
        n.kind = CsgNode::Kind::kTorus;
        n.r1 = 2 + 2 * U(rng);
        n.r2 = 0.5 + U(rng);
        break;
      }
      case 4: {
        n.kind = CsgNode::Kind::kLinearExtrude;
        n.h = 2 + 4 * U(rng);
        // An L united with a scaled square, in a scaled 2-D frame.
        Shape2 L, sq;
        L.loops = {{{0, 0}, {4, 0}, {4, 1.5}, {1.5, 1.5}, {1.5, 4}, {0, 4}}};
        sq.loops = {{{0, 0}, {2, 0}, {2, 2}, {0, 2}}};
        sq.A << 1.5, 0, 0, 0.5;
        sq.b = Vector2d(-2, 1);
        n.shape.kind = Shape2::Kind::kUnion;
        n.shape.children = {L, sq};
        n.shape.A << 0.7, 0, 0, 1.3;
        break;
      }
      default: {
        n.kind = CsgNode::Kind::kRotateExtrude;
        n.shape.loops = {{{0, 0}, {4, 0}, {4, 1}, {2, 1}, {2, 3}, {0, 3}}};  // a stepped disc
        break;
      }
    }
    const Affine3 r = tilt ? Affine3::RotateDeg(360 * U(rng), 360 * U(rng), 360 * U(rng)) : Affine3::RotateDeg(0, 0, 360 * U(rng));
    // Non-uniform scales and mirrors on some of them (an elliptic boss, a mirrored part).
    const double sx = U(rng) < 0.3 ? 0.4 + 2 * U(rng) : 1, sy = U(rng) < 0.2 ? -1 : 1;
    return Moved(n, Affine3::Translate(6 * U(rng) - 3, 6 * U(rng) - 3, 4 * U(rng) - 2) * r * Affine3::Scale(sx, sy, 1));
  };
  int64_t cells = 0;
  for (int trial = 0; trial < 24; ++trial) {
    const bool tilt = trial % 3 == 0;
    const CsgNode::Kind ops[3] = {CsgNode::Kind::kUnion, CsgNode::Kind::kDifference, CsgNode::Kind::kIntersection};
    const CsgTree t = Tree(Op(ops[trial % 3], {Op(CsgNode::Kind::kUnion, {prim(tilt), prim(tilt)}), prim(tilt), prim(tilt)}));
    const double h = trial % 2 ? 0.7 : 0.31;
    const Grid g{-8, -8, h, static_cast<int>(16 / h), static_cast<int>(16 / h)};
    GBuffer b = RenderCsg(t, g);
    ASSERT_TRUE(RenderCsgConservativeMaxInto(t, b));
    for (int j = 0; j < g.ny; j += 2)
      for (int i = 0; i < g.nx; i += 2) {
        double mx = -INFINITY;
        for (int a = 0; a <= 8; ++a)
          for (int q = 0; q <= 8; ++q) mx = std::max(mx, Top(t, g.x0 + (i + a / 8.0) * h, g.y0 + (j + q / 8.0) * h));
        if (mx == -INFINITY) continue;
        ++cells;
        ASSERT_NE(b.depthHi.at(i, j), kNoHit) << trial << " " << i << " " << j;
        EXPECT_GE(b.depthHi.at(i, j), mx) << "trial " << trial << " cell " << i << " " << j;
        EXPECT_GE(b.depthHi.at(i, j), b.depth.at(i, j));
      }
  }
  EXPECT_GT(cells, 1500);
  // Flat tops stay exact: a plate with a pocket, cells well inside either.
  const CsgTree pocket = Tree(Op(CsgNode::Kind::kDifference, {Box(20, 20, 10), Moved(Box(6, 6, 4), Affine3::Translate(7, 7, 6))}));
  const Grid g{0, 0, 0.5, 40, 40};
  GBuffer b = RenderCsg(pocket, g);
  ASSERT_TRUE(RenderCsgConservativeMaxInto(pocket, b));
  for (auto [i, j, z] : {std::tuple{4, 4, 10.0}, {20, 20, 6.0}, {14, 20, 10.0}}) {
    // The top, the pocket floor, the cell [7, 7.5] holding the wall x = 7: never below, and
    // above by the slack only.
    EXPECT_GE(b.depthHi.at(i, j), z);
    EXPECT_NEAR(b.depthHi.at(i, j), z, 1e-6);
  }
  // A mirrored box and a box placed Y-up (a signed permutation) keep flat tops exact; an
  // anisotropically scaled box is grown enough in its short direction.
  const CsgTree mir = Tree(Moved(Box(4, 4, 5), Affine3::Scale(-1, 1, 1)));
  Affine3 yup;
  yup.A << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  const CsgTree up = Tree(Moved(Box(4, 5, 4), yup));  // local y (5) → world z
  const Grid gm{-4, -4, 0.5, 16, 16};
  GBuffer bm = RenderCsg(mir, gm), bu = RenderCsg(up, gm);
  ASSERT_TRUE(RenderCsgConservativeMaxInto(mir, bm));
  ASSERT_TRUE(RenderCsgConservativeMaxInto(up, bu));
  EXPECT_NEAR(bm.depthHi.at(4, 12), 5, 1e-6);  // cell [−2, −1.5] × [2, 2.5], inside
  EXPECT_NEAR(bu.depthHi.at(10, 4), 5, 1e-6);  // cell [1, 1.5] × [−2, −1.5], inside
  const CsgTree an = Tree(Moved(Box(2.5, 10, 5), Affine3::Scale(4, 1, 1)));
  const Grid ga{0.5, 9.96 - 0.5, 1, 4, 1};     // the cell [9.46, 10.46] in y holds y ≤ 10
  GBuffer ba = RenderCsg(an, ga);
  ASSERT_TRUE(RenderCsgConservativeMaxInto(an, ba));
  EXPECT_GE(ba.depthHi.at(1, 0), 5);
}

TEST(Csg, ValidationNamesTheNode) {
  CsgNode bad = Box(1, -1, 1);
  bad.loc = SourceLoc{"part.csg", 12, 0};
  const Status s = ValidateCsg(Tree(Op(CsgNode::Kind::kUnion, {Box(1, 1, 1), bad})));
  EXPECT_EQ(s.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(s.ToString().find("part.csg:12"), std::string::npos) << s.ToString();
  CsgNode nanS = Sphere(NAN);
  EXPECT_EQ(ValidateCsg(Tree(nanS)).code(), ErrorCode::kNonFinite);
}

}  // namespace
}  // namespace gbuf

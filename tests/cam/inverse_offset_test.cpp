// Brute-force inverse offset of point-sampled depth: against the closed-form CL of a ball over a
// plane and over a sphere (second-order bounds), and against the exact oracle on a mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../test_meshes.h"
#include "cam/drop_cutter.h"
#include "cam/inverse_offset.h"
#include "gbuf/rasterize.h"

using cam::Profile;
using gbuf::Grid;
using gbuf::Raster;

namespace {

// A depth plane filled from a function at pixel centres (an exact surface, no tessellation).
Raster<double> DepthOf(const Grid& g, const std::function<double(double, double)>& f) {
  Raster<double> d(g, gbuf::kNoHit);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) d.at(i, j) = f(g.cx(i), g.cy(j));
  return d;
}

}  // namespace

TEST(InverseOffset, BallOverAPlaneWithinTheSecondOrderBound) {
  const double R = 3, mx = 0.3, my = 0.1, g2 = mx * mx + my * my;
  const double cos3 = std::pow(1 / std::sqrt(1 + g2), 3);
  for (double h : {0.4, 0.1, 0.025}) {
    const Grid g = Grid::Covering(-10, -10, 10, 10, h);
    const Raster<double> depth = DepthOf(g, [&](double x, double y) { return 1 + mx * x + my * y; });
    double worst = 0;
    for (double x : {-2.13, 0.0, 1.777})
      for (double y : {-1.9, 0.31, 2.0}) {
        const double exact = 1 + mx * x + my * y + R * (std::sqrt(1 + g2) - 1);
        const double cl = cam::ClBruteForceAt(depth, Profile::Ball(R), x, y, -100);
        EXPECT_LE(cl, exact + 1e-12) << "point sampling never errs upward";
        worst = std::max(worst, exact - cl);
      }
    // Near the contact, z(q) − t(|q − p|) is concave with curvature ≤ t''(ρ*) = 1/(R cos³θ);
    // the nearest pixel centre is within h/√2: error ≤ ½ (h/√2)² / (R cos³θ).
    EXPECT_LE(worst, 0.25 * h * h / (R * cos3) + 1e-12) << "h " << h;
  }
}

TEST(InverseOffset, BallOverASphereMatchesTheOffsetSphere) {
  const double R = 2, Rs = 8;
  const Grid g = Grid::Covering(-Rs, -Rs, Rs, Rs, 0.05);
  const Raster<double> depth = DepthOf(g, [&](double x, double y) {
    const double d2 = x * x + y * y;
    return d2 <= Rs * Rs ? std::sqrt(Rs * Rs - d2) : gbuf::kNoHit;
  });
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-5, 5);
  for (int k = 0; k < 200; ++k) {
    const double x = u(rng), y = u(rng), d2 = x * x + y * y;
    // Ball centre on the sphere of radius Rs + R: tip = √((Rs + R)² − d²) − R.
    const double exact = std::sqrt((Rs + R) * (Rs + R) - d2) - R;
    const double cl = cam::ClBruteForceAt(depth, Profile::Ball(R), x, y, -100);
    // Contact at d·Rs/(Rs + R) from the axis, slope cosθ = z_c/Rs; curvature there ≤
    // (1/Rs + 1/R)/cos³θ, so the error ≤ ½ (h/√2)² (1/Rs + 1/R)/cos³θ.
    const double dc = std::sqrt(d2) * Rs / (Rs + R);
    const double cosT = std::sqrt(Rs * Rs - dc * dc) / Rs;
    EXPECT_LE(cl, exact + 1e-12);
    EXPECT_LE(exact - cl, 0.25 * g.h * g.h * (1 / Rs + 1 / R) / std::pow(cosT, 3) + 1e-12) << k;
  }
}

// On a mesh, the depth buffer is rendered (the production path) and compared with exact
// drop-cutter. Point sampling errs only toward a gouge, and the error shrinks with the pitch.
TEST(InverseOffset, BruteForceAgainstTheExactOracleOnAMesh) {
  // A smooth bump: |∇z| = (r/8)·e^(−r²/32)·2 peaks at r = 4 with 0.30 (17°).
  const gbuf::Mesh m = testmesh::HeightField(-10, -10, 10, 10, 60, [](double x, double y) {
    return 2 + 2 * std::exp(-(x * x + y * y) / 32);
  });
  const Profile p = Profile::Ball(3);
  const cam::DropCutterOracle oracle(m, p);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-6, 6);
  std::vector<std::pair<double, double>> pts;
  for (int k = 0; k < 150; ++k) pts.emplace_back(u(rng), u(rng));
  double prevWorst = INFINITY;
  for (double h : {0.4, 0.1}) {
    const gbuf::GBuffer b = gbuf::RenderMesh(m, Grid::Covering(-10, -10, 10, 10, h));
    double worst = 0;
    for (auto [x, y] : pts) {
      const double exact = oracle.At(x, y, 0).z;
      const double cl = cam::ClBruteForceAt(b.depth, p, x, y, 0);
      EXPECT_LE(cl, exact + 1e-9) << x << ", " << y;
      worst = std::max(worst, exact - cl);
    }
    // First-order bound (the mesh has creases, so the maximum may sit on a kink): the nearest
    // pixel centre is within h/√2 of the contact, where the surface falls and the tool rises by
    // at most their slopes (≤ 0.3 and ≤ 0.35 near the contact) times that distance; 1.2 leaves
    // room for the second-order term.
    EXPECT_LE(worst, 1.2 * h / std::sqrt(2.0)) << "h " << h;
    EXPECT_LT(worst, prevWorst) << "finer depth must not be worse";
    prevWorst = worst;
  }
}

TEST(InverseOffset, KernelAndPerPointFormsAgreeAndGridsMustAlign) {
  const gbuf::Mesh m = testmesh::HeightField(0, 0, 10, 10, 20, [](double x, double y) { return std::sin(x) + y / 5; });
  const Grid g = Grid::Covering(0, 0, 10, 10, 0.1, 2);
  const gbuf::GBuffer b = gbuf::RenderMesh(m, g);
  const Profile p = Profile::Ball(1.0);
  const Grid out = g.Sub(20, 20, g.nx - 40, g.ny - 40);
  auto k = cam::InverseOffsetBruteForce(b.depth, p, out, -5);
  ASSERT_TRUE(k.ok()) << k.status().ToString();
  const Raster<double> a = cam::InverseOffsetBruteForceAnyGrid(b.depth, p, out, -5);
  for (int j = 0; j < out.ny; j += 7)
    for (int i = 0; i < out.nx; i += 7) EXPECT_NEAR(k->at(i, j), a.at(i, j), 1e-12);
  Grid shifted = out;
  shifted.x0 += 0.03;
  EXPECT_EQ(cam::InverseOffsetBruteForce(b.depth, p, shifted, -5).status().code(), gbuf::ErrorCode::kInvalidArgument);
}

// Certified CL: the conservative max plane with the tool widened by the cell's half diagonal
// is never below exact drop-cutter — on random parts, at random points (walls, slivers and
// open edges included) — and a chord it accepts never cuts the mesh deeper than its tolerance.
TEST(CertifiedInverseOffset, NeverBelowExactOnRandomParts) {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(0, 20), uz(0, 6), ur(0.5, 4);
  for (int part = 0; part < 6; ++part) {
    gbuf::Mesh m = testmesh::HeightField(0, 0, 20, 20, 16, [&](double x, double y) {
      return 2 + std::sin(x * (0.2 + 0.1 * part)) * std::cos(y * 0.3) * (1 + part % 3);
    });
    for (int k = 0; k < 6; ++k) {  // boxes and random triangles on top: walls and slivers
      const double x = u(rng), y = u(rng), w = ur(rng);
      m = testmesh::Concat(m, testmesh::Box({x, y, 0}, {x + w, y + 0.3 * w, uz(rng) + 2}));
      testmesh::AddTri(m, {u(rng), u(rng), uz(rng)}, {u(rng), u(rng), uz(rng)}, {u(rng), u(rng), uz(rng)});
    }
    const double h = 0.25;
    const Grid g = Grid::Covering(-4, -4, 24, 24, h);
    gbuf::GBuffer b = gbuf::RenderMesh(m, g);
    gbuf::RenderConservativeMaxInto(m, b);
    for (const Profile& p : {Profile::Ball(ur(rng)), Profile::Flat(ur(rng))}) {
      const Profile wide = p.Dilate(h * std::sqrt(0.5) + 2 * gbuf::kConservativeSlackMm);
      const cam::DropCutterOracle oracle(m, p);
      for (int k = 0; k < 150; ++k) {
        const double x = u(rng), y = u(rng);
        const double exact = oracle.At(x, y, 0).z;
        const double hi = cam::ClBruteForceAt(b.depthHi, wide, x, y, 0);
        EXPECT_GE(hi, exact - 1e-9) << "part " << part << " at " << x << ", " << y;
      }
    }
  }
}

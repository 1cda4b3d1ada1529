// MeshSampler: exact CL at any point (against the drop-cutter oracle, which scans every
// triangle) and the exact gouge of a straight move (against the oracle sampled densely along the
// move, an independent reference from below, and analytic cases a sampled check misses).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../test_meshes.h"
#include "cam/drop_cutter.h"
#include "cam/mesh_sampler.h"

using cam::Profile;
using Eigen::Vector3d;

namespace {

gbuf::Mesh BumpyPart() {
  gbuf::Mesh m = testmesh::HeightField(0, 0, 20, 20, 24, [](double x, double y) {
    return 3 + 1.5 * std::sin(0.7 * x) * std::cos(0.5 * y);
  });
  m = testmesh::Concat(m, testmesh::Box({6, 6, 0}, {9, 8, 7}));      // walls and corners
  m = testmesh::Concat(m, testmesh::Box({13, 3, 0}, {13.02, 15, 6}));  // a fin thinner than any step
  return m;
}

// max over s of Drop(c(s)) − z(s), sampled: n samples, then n more around the best one.
double SampledGouge(const cam::DropCutterOracle& o, const Vector3d& a, const Vector3d& b, int n) {
  auto g = [&](double s) {
    const Vector3d c = a + s * (b - a);
    return o.At(c.x(), c.y(), -1e9).z - c.z();
  };
  double best = -1e300, sb = 0;
  for (int k = 0; k <= n; ++k) {
    const double s = static_cast<double>(k) / n;
    if (g(s) > best) best = g(s), sb = s;
  }
  for (int k = -n; k <= n; ++k) {
    const double s = std::clamp(sb + static_cast<double>(k) / (static_cast<double>(n) * n), 0.0, 1.0);
    best = std::max(best, g(s));
  }
  return std::max(0.0, best);
}

TEST(MeshSampler, AtEqualsTheOracleForEveryCutter) {
  const gbuf::Mesh m = BumpyPart();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-2, 22);
  for (const Profile& p : {Profile::Ball(1.5), Profile::Flat(2), Profile::Bull(2, 0.5), Profile::Vee(2, 90, 0)}) {
    const cam::MeshSampler s(m, p, -1);
    const cam::DropCutterOracle o(m, p);
    for (int k = 0; k < 3000; ++k) {
      const double x = u(rng), y = u(rng);
      // Same closed forms in another order of the max: equal to rounding.
      ASSERT_NEAR(s.At(x, y), o.At(x, y, -1).z, 1e-9) << x << " " << y;
    }
  }
}

TEST(MeshSampler, ChordGougeNeverBelowTheDenselySampledOracle) {
  const gbuf::Mesh m = BumpyPart();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0, 20), len(-1.5, 1.5), dz(-1, 1);
  int gouging = 0;
  for (const Profile& p : {Profile::Ball(1.5), Profile::Flat(1.5)}) {
    const cam::MeshSampler s(m, p, -1);
    const cam::DropCutterOracle o(m, p);
    for (int k = 0; k < 150; ++k) {
      const double x = u(rng), y = u(rng);
      // Moves that start on the CL surface (as paths do) and end near it.
      const Vector3d a(x, y, s.At(x, y));
      const double x2 = x + len(rng), y2 = y + len(rng);
      const Vector3d b(x2, y2, s.At(x2, y2) + 0.2 * dz(rng));
      const double exact = s.ChordGouge(a, b);
      const double ref = SampledGouge(o, a, b, 400);
      // Never below the reference (which only misses gouge): nothing between samples is lost.
      EXPECT_GE(exact, ref - 1e-7) << a.transpose() << " -> " << b.transpose();
      // And not far above it: the reference's own sampling error, where the tool's rim grazes a
      // wall (√(2R·gap) with gap = 3 mm / 400²), bounds the difference.
      EXPECT_LE(exact, ref + 3e-3) << a.transpose() << " -> " << b.transpose();
      if (exact > 1e-3) ++gouging;
    }
  }
  EXPECT_GT(gouging, 20);  // the moves do cut: the test compares real gouges, not zeros
}

TEST(MeshSampler, ChordGougeCatchesAFinBetweenSamples) {
  // A 0.02 mm fin at x 13..13.02, top z = 6; a level move of a 3 mm ball at z = 5 across it from
  // x = 11 to 15 passes straight over the fin, whose top stands 1 mm into the tool.
  const gbuf::Mesh m = testmesh::Box({13, 3, 0}, {13.02, 15, 6});
  const cam::MeshSampler s(m, Profile::Ball(1.5), -1);
  EXPECT_NEAR(s.ChordGouge({11, 8, 5}, {15, 8, 5}), 1.0, 1e-6);
  // Endpoints 2 mm off the fin, clear of it: a check at the ends alone would pass this move.
  EXPECT_EQ(s.ChordGouge({11, 8, 5}, {11, 9, 5}), 0);
  // Level with the top: touching, no gouge.
  EXPECT_NEAR(s.ChordGouge({11, 8, 6}, {15, 8, 6}), 0, 1e-9);
  // A ramp from (11, z 4) to (15.02, z 6), slope m: rising, the ball's front meets the fin's top
  // edge (x = 13, z = 6) before it is over it. At a distance d short of the fin the depth is
  // 6 − t(d) − z(13 − d), largest where t'(d) = m: d* = r m / √(1 + m²).
  const double mz = 2 / 4.02, r = 1.5, d = r * mz / std::sqrt(1 + mz * mz);
  const double ramp = 6 - (r - std::sqrt(r * r - d * d)) - (4 + mz * (13 - d - 11));
  EXPECT_NEAR(s.ChordGouge({11, 8, 4}, {15.02, 8, 6}), ramp, 1e-6);
  EXPECT_GT(ramp, 1.1);
}

TEST(MeshSampler, ChordGougeOfASphereIsTheAnalyticDepth) {
  // A ball tool moved level at height z over a sphere's centre: the highest the tool could stand
  // along the move is right above the centre, tip on the sphere's top, so the move is
  // top − z too deep.
  const gbuf::Mesh m = testmesh::Sphere({10, 10, 2}, 3, 64, 128);
  const cam::MeshSampler s(m, Profile::Ball(2), -10);
  const cam::DropCutterOracle o(m, Profile::Ball(2));
  const double top = o.At(10, 10, -10).z;  // the tessellated sphere's own top (≈ 5)
  EXPECT_NEAR(s.ChordGouge({5, 10, 4.5}, {15, 10, 4.5}), top - 4.5, 1e-6);
  EXPECT_NEAR(top, 5, 2e-3);
}

}  // namespace

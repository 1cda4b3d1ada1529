// Exact drop-cutter and its segment envelope, against closed forms and against dense sampling
// of the triangle (every sampled surface point is a valid contact, so the exact answer can never
// be below the sampled one, and must approach it as the sampling refines).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "../test_meshes.h"
#include "cam/drop_cutter.h"
#include "cam/envelope.h"

using cam::Profile;

namespace {

// max over a dense barycentric sampling of z(q) − t(|q − p|).
double DenseDrop(const Profile& prof, double px, double py, const Eigen::Vector3d& a,
                 const Eigen::Vector3d& b, const Eigen::Vector3d& c, int n) {
  double best = -INFINITY;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) {
      const double u = static_cast<double>(i) / n, v = static_cast<double>(j) / n;
      const Eigen::Vector3d q = a + u * (b - a) + v * (c - a);
      const double rho = std::hypot(q.x() - px, q.y() - py);
      if (rho <= prof.radius()) best = std::max(best, q.z() - prof.Height(rho));
    }
  return best;
}

}  // namespace

TEST(SegmentEnvelope, ClosedFormsAgreeWithGoldenSectionAndDenseSampling) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-4, 4);
  int reached = 0;
  for (const Profile& p : {Profile::Ball(3), Profile::Flat(3), Profile::Ball(3).Offset(0.5)}) {
    for (int k = 0; k < 3000; ++k) {
      const Eigen::Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
      const double px = u(rng), py = u(rng);
      const cam::EnvelopeHit fast = cam::SegmentLowerEnvelope(p, px, py, a, b);
      const cam::EnvelopeHit slow = cam::SegmentLowerEnvelopeGeneric(p, px, py, a, b);
      double dense = INFINITY;
      for (int s = 0; s <= 20000; ++s) {
        const Eigen::Vector3d q = a + (b - a) * (s / 20000.0);
        const double rho = std::hypot(q.x() - px, q.y() - py);
        if (rho <= p.radius()) dense = std::min(dense, q.z() + p.Height(rho));
      }
      // Reach, independently: the segment's XY distance to p against the radius.
      const double dx = b.x() - a.x(), dy = b.y() - a.y();
      const double t = std::clamp(((px - a.x()) * dx + (py - a.y()) * dy) / (dx * dx + dy * dy), 0.0, 1.0);
      const double dmin = std::hypot(a.x() + t * dx - px, a.y() + t * dy - py);
      EXPECT_EQ(std::isinf(fast.value), dmin > p.radius() + 1e-12) << "reach disagrees, distance " << dmin;
      if (std::isinf(dense)) continue;
      ++reached;
      ASSERT_FALSE(std::isinf(fast.value)) << k;
      EXPECT_NEAR(fast.value, slow.value, 1e-9) << k;
      EXPECT_LE(fast.value, dense + 1e-12) << "exact minimum above a sampled point";
      EXPECT_NEAR(fast.value, dense, 2e-3) << k;
    }
  }
  EXPECT_GT(reached, 3000);
}

TEST(DropCutter, BallAndFlatOnATiltedPlane) {
  // z = 2 + 0.4x − 0.25y: the ball's tip is R(√(1 + |∇z|²) − 1) above the plane, the flat's
  // R|∇z| (its rim touches uphill).
  const double mx = 0.4, my = -0.25, g = std::hypot(mx, my);
  const gbuf::Mesh m = testmesh::Plane(-20, -20, 20, 20, 2, mx, my);
  for (double R : {0.5, 3.0}) {
    const cam::DropCutterOracle ball(m, Profile::Ball(R)), flat(m, Profile::Flat(R));
    for (double x : {-3.3, 0.0, 7.1})
      for (double y : {-5.0, 1.25, 4.0}) {
        const double plane = 2 + mx * x + my * y;
        EXPECT_NEAR(ball.At(x, y, -100).z, plane + R * (std::sqrt(1 + g * g) - 1), 1e-12);
        EXPECT_EQ(ball.At(x, y, -100).contact, cam::ContactKind::kFacet);
        EXPECT_NEAR(flat.At(x, y, -100).z, plane + R * g, 1e-12);
      }
  }
}

TEST(DropCutter, BallOnARoofRidgeAndASpike) {
  // A roof with 60° slopes: the ball rests on the ridge edge (height 5) when |x| is small.
  gbuf::Mesh roof;
  const double s = std::tan(M_PI / 3);
  testmesh::AddTri(roof, {-2, -10, 5 - 2 * s}, {0, -10, 5}, {0, 10, 5});
  testmesh::AddTri(roof, {-2, -10, 5 - 2 * s}, {0, 10, 5}, {-2, 10, 5 - 2 * s});
  testmesh::AddTri(roof, {0, -10, 5}, {2, -10, 5 - 2 * s}, {2, 10, 5 - 2 * s});
  testmesh::AddTri(roof, {0, -10, 5}, {2, 10, 5 - 2 * s}, {0, 10, 5});
  const double R = 1;
  const cam::DropCutterOracle o(roof, Profile::Ball(R));
  for (double x : {0.0, 0.2, -0.4}) {
    // Edge contact while neither face's tangent point (R·sin 60° from the axis) is on it.
    const auto r = o.At(x, 1.0, -100);
    EXPECT_NEAR(r.z, 5 - R + std::sqrt(R * R - x * x), 1e-12) << x;
    EXPECT_EQ(r.contact, cam::ContactKind::kEdge);
  }
  // A needle-sharp spike: vertex contact.
  gbuf::Mesh spike;
  testmesh::AddTri(spike, {-0.01, -0.01, 0}, {0.01, -0.01, 0}, {0, 0, 10});
  const cam::DropCutterOracle os(spike, Profile::Ball(2));
  const auto v = os.At(0.7, 0.3, -100);
  EXPECT_NEAR(v.z, 10 - (2 - std::sqrt(4 - 0.58)), 1e-12);
  EXPECT_EQ(v.contact, cam::ContactKind::kVertex);
}

// Random triangles of every slope (walls and 80–89.9° faces included) against dense sampling.
TEST(DropCutter, RandomTrianglesAgainstDenseSampling) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-3, 3), uz(-1, 1);
  for (const Profile& p : {Profile::Ball(2), Profile::Flat(2), Profile::Ball(2).Offset(0.3)}) {
    int touched = 0;
    for (int k = 0; k < 400; ++k) {
      Eigen::Vector3d a(u(rng), u(rng), uz(rng)), b(u(rng), u(rng), uz(rng)), c(u(rng), u(rng), uz(rng));
      if (k % 4 == 1) c = Eigen::Vector3d(a.x(), a.y(), a.z() + 3);                // a vertical wall
      if (k % 4 == 2) c = Eigen::Vector3d(a.x() + 1e-3, a.y() + 2e-3, a.z() + 2);  // 89.9°
      const double px = u(rng), py = u(rng);
      const double exact = cam::DropOnTriangle(p, px, py, a, b, c).z;
      const double dense = DenseDrop(p, px, py, a, b, c, 800);
      if (std::isinf(dense)) continue;
      ++touched;
      ASSERT_FALSE(std::isinf(exact)) << k;
      EXPECT_GE(exact, dense - 1e-12) << "missed a contact, triangle " << k;
      // The sampled maximum converges up to the exact one: 4x finer sampling closes the gap
      // (first order at the tool's rim, where the maximum may sit) and leaves it within the
      // 3-D sample spacing of these triangles (edges ≤ 6.5 mm / 800).
      EXPECT_LE(exact - dense, 0.011) << "no contact that high, triangle " << k;
      // (A check that 200 samples per side do worse than 800 was dropped: that grid is a subset
      // of this one, so it could not fail.)
    }
    EXPECT_GT(touched, 150);
  }
}

TEST(DropCutter, BinnedOracleEqualsALinearScan) {
  const gbuf::Mesh m = testmesh::HeightField(0, 0, 20, 20, 25, [](double x, double y) {
    return 3 * std::sin(x / 3) * std::cos(y / 4) + (x > 10 && x < 11 ? 4 : 0);
  });
  const Profile p = Profile::Ball(1.5);
  const cam::DropCutterOracle o(m, p);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-2, 22);
  for (int k = 0; k < 300; ++k) {
    const double x = u(rng), y = u(rng);
    double scan = -50;
    for (size_t t = 0; t < m.triangles.size(); ++t)
      scan = std::max(scan, cam::DropOnTriangle(p, x, y, m.v(static_cast<int>(t), 0), m.v(static_cast<int>(t), 1),
                                                m.v(static_cast<int>(t), 2)).z);
    EXPECT_EQ(o.At(x, y, -50).z, scan) << x << ", " << y;
  }
}

// Rasterizer: depth at pixel centres against exact surfaces; watertightness on meshes whose
// vertices and edges fall exactly on pixel centres, and on fans of slivers.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "../test_meshes.h"
#include "gbuf/rasterize.h"

using gbuf::Grid;
using gbuf::kNoHit;

namespace {

void ExpectPlaneDepth(double dx, double dy) {
  // z = 1 + 0.3x − 0.2y over a 10 mm square (optionally moved far from the origin).
  const double mx = 0.3, my = -0.2;
  gbuf::Mesh m = testmesh::Plane(dx, dy, dx + 10, dy + 10, 1 - mx * dx - my * dy, mx, my);
  const Grid g = Grid::Covering(dx, dy, dx + 10, dy + 10, 0.0703);
  const gbuf::GBuffer b = gbuf::RenderMesh(m, g);
  int hits = 0;
  double worst = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.cx(i), y = g.cy(j);
      const bool inside = x > dx && x < dx + 10 && y > dy && y < dy + 10;
      if (!inside) continue;
      ASSERT_NE(b.depth.at(i, j), kNoHit) << "hole at " << x << ", " << y;
      ++hits;
      const double exact = 1 + mx * (x - dx) + my * (y - dy);
      worst = std::max(worst, std::fabs(b.depth.at(i, j) - exact));
    }
  EXPECT_GT(hits, 19000);
  // Barycentric interpolation in double: a few ulps of the coordinates' magnitude (1e5 · 2^-52
  // ≈ 2e-11 mm when moved, ≈ 1e-14 near the origin), times the slope.
  EXPECT_LT(worst, dx == 0 ? 1e-13 : 1e-9);
}

}  // namespace

TEST(RenderMesh, TiltedPlaneDepthIsExactAtPixelCentres) { ExpectPlaneDepth(0, 0); }
TEST(RenderMesh, TiltedPlaneFarFromTheOrigin) { ExpectPlaneDepth(1e5, 1e5); }

TEST(RenderMesh, TessellatedSphereWithinItsTessellationBound) {
  const double r = 10;
  const int rings = 96, segs = 192;
  const gbuf::Mesh m = testmesh::Sphere({0, 0, 0}, r, rings, segs);
  const Grid g = Grid::Covering(-r, -r, r, r, 0.1);
  const gbuf::GBuffer b = gbuf::RenderMesh(m, g);
  // Every facet's corners lie on the sphere, so a facet is within the sagitta of its
  // circumscribed circle: δ ≤ r(1 − cos(α/2)), α the largest angle between two corners of a
  // facet (the quad diagonal). Measured vertically where the normal tilts by acos(z/r): δ·r/z.
  const double dth = M_PI / rings, dph = 2 * M_PI / segs;
  const double alpha = std::sqrt(dth * dth + dph * dph);
  const double delta = r * (1 - std::cos(alpha / 2));
  int checked = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.cx(i), y = g.cy(j), d2 = x * x + y * y;
      if (d2 > 0.81 * r * r) continue;
      const double exact = std::sqrt(r * r - d2);
      const double z = b.depth.at(i, j);
      ASSERT_NE(z, kNoHit);
      EXPECT_LE(z, exact + 1e-12);                      // inscribed mesh: never above the sphere
      EXPECT_GE(z, exact - delta * r / exact - 1e-12);  // and never farther than the bound
      ++checked;
    }
  EXPECT_GT(checked, 25000);
  // The front faces of the upper hemisphere are on top: no back-facing pixels.
  gbuf::RenderStats st;
  gbuf::RenderMesh(m, g, {}, &st);
  EXPECT_EQ(st.backFacingPixels, 0);
}

namespace {

// Hit counts per pixel when each triangle is rendered on its own.
std::vector<int> CoverageCounts(const gbuf::Mesh& m, const Grid& g) {
  std::vector<int> count(static_cast<size_t>(g.size()), 0);
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    gbuf::Mesh one;
    for (int k = 0; k < 3; ++k) one.vertices.push_back(m.v(static_cast<int>(t), k));
    one.triangles.push_back({0, 1, 2});
    const gbuf::GBuffer b = gbuf::RenderMesh(one, g);
    for (int64_t p = 0; p < g.size(); ++p) count[static_cast<size_t>(p)] += b.depth.values()[static_cast<size_t>(p)] != kNoHit;
  }
  return count;
}

}  // namespace

TEST(RenderMesh, WatertightWhenVerticesAndEdgesLieOnPixelCentres) {
  // Pixel centres at the integers; a 30 × 30 square triangulated on a 3-unit lattice, every cell
  // cut along a diagonal through pixel centres, alternating directions.
  const Grid g{-0.5, -0.5, 1.0, 32, 32};
  gbuf::Mesh m;
  for (int j = 0; j < 30; j += 3)
    for (int i = 0; i < 30; i += 3) {
      const Eigen::Vector3d a(i, j, 0), b(i + 3, j, 0), c(i + 3, j + 3, 0), d(i, j + 3, 0);
      if ((i + j) % 2 == 0) {
        testmesh::AddTri(m, a, b, c);
        testmesh::AddTri(m, a, c, d);
      } else {
        testmesh::AddTri(m, a, b, d);
        testmesh::AddTri(m, b, c, d);
      }
    }
  const auto count = CoverageCounts(m, g);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int c = count[static_cast<size_t>(g.index(i, j))];
      if (i > 0 && i < 30 && j > 0 && j < 30) {
        EXPECT_EQ(c, 1) << "pixel centre (" << i << ", " << j << ") covered " << c << " times";
      } else {
        EXPECT_LE(c, 1);
      }
    }
}

TEST(RenderMesh, WatertightOnAFanOfSlivers) {
  // A fan from the corner (0, 0) to every integer point of the far edges of a 60 × 60 square:
  // 120 slivers, many of whose edges pass exactly through pixel centres (gcd(60, k) > 1).
  const Grid g{-0.5, -0.5, 1.0, 62, 62};
  gbuf::Mesh m;
  std::vector<Eigen::Vector3d> rim;
  for (int k = 0; k <= 60; ++k) rim.emplace_back(60, k, 0);
  for (int k = 59; k >= 0; --k) rim.emplace_back(k, 60, 0);
  for (size_t k = 0; k + 1 < rim.size(); ++k) testmesh::AddTri(m, {0, 0, 1}, rim[k], rim[k + 1]);
  const auto count = CoverageCounts(m, g);
  int interior = 0;
  for (int j = 1; j < 60; ++j)
    for (int i = 1; i < 60; ++i) {
      EXPECT_EQ(count[static_cast<size_t>(g.index(i, j))], 1) << i << ", " << j;
      ++interior;
    }
  EXPECT_EQ(interior, 59 * 59);
  // Rendered together: no hole either, and depth never leaves the fan's z range [0, 1].
  const gbuf::GBuffer b = gbuf::RenderMesh(m, g);
  for (int j = 1; j < 60; ++j)
    for (int i = 1; i < 60; ++i) {
      const double z = b.depth.at(i, j);
      ASSERT_NE(z, kNoHit);
      EXPECT_GE(z, 0.0);
      EXPECT_LE(z, 1.0);
    }
}

TEST(RenderMesh, ZeroAreaAndVerticalTrianglesCoverNothingAndAreCounted) {
  gbuf::Mesh m = testmesh::Plane(0, 0, 4, 4, 1, 0, 0);
  testmesh::AddTri(m, {1, 1, 5}, {3, 3, 5}, {2, 2, 9});   // collinear in XY: a vertical sliver
  testmesh::AddTri(m, {1, 2, 0}, {3, 2, 0}, {2, 2, 7});   // a vertical wall
  testmesh::AddTri(m, {1, 1, 8}, {1, 1, 8}, {1, 1, 8});   // a point
  gbuf::RenderStats st;
  const gbuf::GBuffer b = gbuf::RenderMesh(m, Grid{0, 0, 0.25, 16, 16}, {}, &st);
  EXPECT_EQ(st.trianglesEdgeOn, 3);
  for (double z : b.depth.values()) EXPECT_EQ(z, 1.0);
}

TEST(RenderMesh, HighestObjectWinsAndKeepsItsId) {
  gbuf::GBuffer b = gbuf::GBuffer::Empty(Grid{0, 0, 0.5, 8, 8});
  gbuf::RenderMeshInto(testmesh::Plane(0, 0, 4, 4, 1, 0, 0), b, {7});
  gbuf::RenderMeshInto(testmesh::Plane(0, 0, 2, 4, 2, 0, 0), b, {9});
  gbuf::RenderMeshInto(testmesh::Plane(0, 0, 4, 2, 0.5, 0, 0), b, {11});  // below: loses
  for (int j = 0; j < 8; ++j)
    for (int i = 0; i < 8; ++i) {
      const bool left = b.grid.cx(i) < 2;
      EXPECT_EQ(b.object.at(i, j), left ? 9 : 7);
      EXPECT_EQ(b.depth.at(i, j), left ? 2.0 : 1.0);
    }
}

TEST(RenderMesh, CoversPointBreaksTiesOnSharedEdgesExactlyOnce) {
  // Two triangles sharing the diagonal (0,0)-(1,1): points on it belong to exactly one.
  for (double t : {0.0, 0.125, 0.5, 0.75, 1.0}) {
    const int n = gbuf::CoversPoint(0, 0, 1, 0, 1, 1, t, t) + gbuf::CoversPoint(0, 0, 1, 1, 0, 1, t, t);
    if (t > 0 && t < 1) {
      EXPECT_EQ(n, 1) << t;
    } else {
      EXPECT_LE(n, 1) << "a corner of the pair is never covered twice, t " << t;
    }
  }
}

TEST(Grid, ValidateNamesTheProblem) {
  EXPECT_EQ((Grid{0, 0, 0, 4, 4}).Validate().code(), gbuf::ErrorCode::kInvalidArgument);
  EXPECT_EQ((Grid{0, 0, 1, 0, 4}).Validate().code(), gbuf::ErrorCode::kEmptyRegion);
  EXPECT_EQ((Grid{NAN, 0, 1, 4, 4}).Validate().code(), gbuf::ErrorCode::kNonFinite);
  EXPECT_EQ((Grid{0, 0, 1, 100000, 100000}).Validate().code(), gbuf::ErrorCode::kTooLarge);
  // Absurd requests reach Validate as what they are, not as wrapped-around counts.
  EXPECT_EQ(Grid::Covering(0, 0, 1e6, 1e6, 1e-4).Validate().code(), gbuf::ErrorCode::kTooLarge);
  EXPECT_EQ((Grid{1e15, 0, 0.1, 10, 10}).Validate().code(), gbuf::ErrorCode::kInvalidArgument);
  const Grid s = Grid::FromSampleOrigin(10, 20, 0.5, 3, 3);
  EXPECT_DOUBLE_EQ(s.cx(0), 10);
  EXPECT_DOUBLE_EQ(s.cx(2), 11);
  EXPECT_DOUBLE_EQ(s.cy(1), 20.5);
}

// The conservative max plane never lies below the surface anywhere in a cell: checked against a
// dense sampling of every triangle (points, edges, the vertical walls of a box included).
TEST(RenderConservativeMax, NeverBelowTheSurfaceOverEachCell) {
  gbuf::Mesh m = testmesh::Concat(testmesh::Box({1.03, 0.97, 0}, {3.51, 2.49, 2.2}),
                                  testmesh::HeightField(0, 0, 5, 4, 13, [](double x, double y) {
                                    return 1 + 0.4 * std::sin(2 * x) * std::cos(1.5 * y);
                                  }));
  const Grid g{-0.25, -0.25, 0.25, 22, 18};
  gbuf::GBuffer b = gbuf::RenderMesh(m, g);
  gbuf::RenderConservativeMaxInto(m, b);
  std::vector<double> dense(static_cast<size_t>(g.size()), kNoHit);
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Eigen::Vector3d a = m.v(static_cast<int>(t), 0), bb = m.v(static_cast<int>(t), 1), c = m.v(static_cast<int>(t), 2);
    const int n = 300;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const Eigen::Vector3d q = a + (bb - a) * (double(i) / n) + (c - a) * (double(j) / n);
        const int ci = static_cast<int>(std::floor((q.x() - g.x0) / g.h)), cj = static_cast<int>(std::floor((q.y() - g.y0) / g.h));
        if (g.contains(ci, cj)) dense[static_cast<size_t>(g.index(ci, cj))] = std::max(dense[static_cast<size_t>(g.index(ci, cj))], q.z());
      }
  }
  int tight = 0, sampled = 0;
  for (int64_t k = 0; k < g.size(); ++k) {
    const double hi = b.depthHi.values()[static_cast<size_t>(k)], d = dense[static_cast<size_t>(k)];
    if (d == kNoHit) continue;
    ++sampled;
    EXPECT_GE(hi, d) << "cell " << k;
    EXPECT_GE(hi, b.depth.values()[static_cast<size_t>(k)]);
    // And it is the max of the surface, not more: within the sampling spacing of the dense points
    // (300 steps over ≤ 1.2 mm edges, slopes ≤ 1 except the walls, whose top edge is sampled).
    tight += hi - d < 0.01;
  }
  EXPECT_GT(sampled, 300);
  EXPECT_EQ(tight, sampled);
}

// A strip of rows rendered alone equals those rows of the whole buffer bit for bit (depth,
// normal, face), on a grid whose origin and pitch make a strip's own rounded origin differ from
// the whole grid's pixel centres (0.05 mm from −2.0000001): the strip uses the whole grid's
// centres. Strips start anywhere, not only on band boundaries. Reference: RenderMesh of the whole.
TEST(RenderMesh, RowsOfAStripEqualTheWholeBufferBitForBit) {
  const gbuf::Mesh m = testmesh::Concat(testmesh::Sphere({3, 2, 1}, 4, 20, 40), testmesh::Box({-1.5, -1.9, -3}, {9, 7.3, 0.5}));
  const Grid g{-2.0000001, -1.9999999, 0.05, 230, 197};
  const gbuf::GBuffer whole = gbuf::RenderMesh(m, g);
  int64_t hit = 0;
  for (const auto& [r0, n] : std::vector<std::pair<int, int>>{{0, 197}, {0, 1}, {37, 45}, {81, 100}, {196, 1}, {150, 47}}) {
    const gbuf::GBuffer s = gbuf::RenderMeshRows(m, g, r0, n);
    ASSERT_EQ(s.grid.ny, n);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < g.nx; ++i) {
        ASSERT_EQ(s.depth.at(i, j), whole.depth.at(i, r0 + j)) << i << "," << r0 + j;
        ASSERT_EQ(s.face.at(i, j), whole.face.at(i, r0 + j));
        ASSERT_EQ(s.normal.at(i, j).z, whole.normal.at(i, r0 + j).z);
        hit += s.depth.at(i, j) != kNoHit;
      }
  }
  EXPECT_GT(hit, 30000);  // the part covers most of each strip
}

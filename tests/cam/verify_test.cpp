// Verification: the swept tool against closed forms (capsule, disc), the scallop of a raster
// finish on a flat floor against R − √(R² − (s/2)²), arcs, crash detection, statistics.
#include <gtest/gtest.h>

#include <cmath>

#include "../test_meshes.h"
#include "cam/strategies.h"
#include "cam/verify.h"
#include "gbuf/rasterize.h"

using cam::Profile;
using gbuf::Grid;

namespace {

toolpath::Toolpath OneMove(toolpath::Point3 a, toolpath::Point3 b) {
  toolpath::Toolpath tp(a);
  tp.Add(toolpath::Feed{b, 500});
  return tp;
}

double SegDistXY(double px, double py, double ax, double ay, double bx, double by) {
  const double dx = bx - ax, dy = by - ay;
  const double t = std::clamp(((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0);
  return std::hypot(px - ax - t * dx, py - ay - t * dy);
}

}  // namespace

TEST(Sweep, BallAlongALevelMoveCutsTheCapsuleGroove) {
  const double R = 3;
  const Grid g = Grid::Covering(0, -6, 20, 6, 0.05);
  gbuf::Raster<double> s = cam::BoxStock(g, 0, -6, 20, 6, 10);
  cam::SweepToolpath(s, OneMove({2, 0.3, 8}, {18, -0.4, 8}), Profile::Ball(R));
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double d = SegDistXY(g.cx(i), g.cy(j), 2, 0.3, 18, -0.4);
      const double want = d <= R ? std::min(10.0, 8 + R - std::sqrt(R * R - d * d)) : 10.0;
      ASSERT_NEAR(s.at(i, j), want, 1e-12) << g.cx(i) << ", " << g.cy(j);
    }
}

TEST(Sweep, BallAlongASlopedMoveMatchesDenseSampling) {
  const double R = 2;
  const Grid g = Grid::Covering(0, -3, 12, 3, 0.1);
  gbuf::Raster<double> s = cam::BoxStock(g, 0, -3, 12, 3, 20);
  const Eigen::Vector3d a(2, -0.5, 9), b(10, 0.7, 4);
  cam::SweepToolpath(s, OneMove({a.x(), a.y(), a.z()}, {b.x(), b.y(), b.z()}), Profile::Ball(R));
  for (int j = 0; j < g.ny; j += 3)
    for (int i = 0; i < g.nx; i += 3) {
      double dense = 20;
      for (int k = 0; k <= 100000; ++k) {
        const Eigen::Vector3d c = a + (b - a) * (k / 100000.0);
        const double rho = std::hypot(c.x() - g.cx(i), c.y() - g.cy(j));
        if (rho <= R) dense = std::min(dense, c.z() + R - std::sqrt(R * R - rho * rho));
      }
      EXPECT_LE(s.at(i, j), dense + 1e-12);
      EXPECT_NEAR(s.at(i, j), dense, 1e-4) << g.cx(i) << ", " << g.cy(j);
    }
}

TEST(Sweep, FlatToolCutsAFlatBottomedSlot) {
  const Grid g = Grid::Covering(0, -4, 12, 4, 0.05);
  gbuf::Raster<double> s = cam::BoxStock(g, 0, -4, 12, 4, 10);
  cam::SweepToolpath(s, OneMove({2, 0, 7}, {10, 0, 7}), Profile::Flat(2));
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double d = SegDistXY(g.cx(i), g.cy(j), 2, 0, 10, 0);
      EXPECT_EQ(s.at(i, j), d <= 2 ? 7.0 : 10.0) << g.cx(i) << ", " << g.cy(j);
    }
}

TEST(Sweep, ArcsFollowTheCircleAndRapidsIntoStockAreReported) {
  const Grid g = Grid::Covering(0, -7, 20, 7, 0.05);
  gbuf::Raster<double> s = cam::BoxStock(g, 0, -7, 20, 7, 10);
  toolpath::Toolpath tp({5, 0, 20});
  tp.Add(toolpath::Rapid{{5, 0, 8}});  // straight down into the stock at rapid: a crash
  toolpath::Arc arc;
  arc.to = {15, 0, 8};
  arc.center = {10, 0, 8};
  arc.clockwise = true;  // over the top: through (10, 5)
  arc.feedMmPerMin = 400;
  tp.Add(arc);
  cam::SweepStats st;
  cam::SweepToolpath(s, tp, Profile::Ball(1), {}, &st);
  ASSERT_EQ(st.rapidsIntoStock.size(), 1u);
  EXPECT_EQ(st.rapidsIntoStock[0], 0);
  // The arc is cut as chords that sag at most 0.001 mm (SweepOptions::arcChordTolMm) inside the
  // circle, so a pixel centre dr off the circle is within dr ± 0.001 of the path: the ball of
  // radius 1 leaves 8 + 1 − √(1 − d²) there, for d in that range.
  const double sag = cam::SweepOptions{}.arcChordTolMm;
  auto f = [](double d) { return 8 + 1 - std::sqrt(1 - d * d); };
  for (double ang = 0.1; ang < M_PI - 0.1; ang += 0.01) {
    const double x = 10 - 5 * std::cos(ang), y = 5 * std::sin(ang);
    const int i = static_cast<int>(std::lround((x - g.x0) / g.h - 0.5));
    const int j = static_cast<int>(std::lround((y - g.y0) / g.h - 0.5));
    const double dr = std::fabs(std::hypot(g.cx(i) - 10, g.cy(j)) - 5);  // pixel off the circle
    EXPECT_GE(s.at(i, j), f(std::max(0.0, dr - sag)) - 1e-12) << ang;
    EXPECT_LE(s.at(i, j), f(dr + sag) + 1e-12) << ang;
  }
  // Nothing cut on the other side of the circle.
  EXPECT_EQ(s.at(static_cast<int>((10 - g.x0) / g.h), static_cast<int>((-5 - g.y0) / g.h)), 10.0);
}

// Raster finish of a flat floor with a ball: the cusp between passes is R − √(R² − (s/2)²).
namespace {

cam::DeviationStats FlatFloorScallop(double R, double s, double h, double gridShift, double chordTol) {
  const gbuf::Mesh part = testmesh::Box({0, 0, 0}, {30, 30, 5});
  const Grid g = Grid::FromSampleOrigin(-4 + gridShift, -4 + gridShift, h,
                                        static_cast<int>(38 / h) + 1, static_cast<int>(38 / h) + 1);
  const gbuf::GBuffer b = gbuf::RenderMesh(part, g);
  const cam::DepthBufferSampler cl(b.depth, Profile::Ball(R), 0);
  cam::RasterParams p;
  p.region = {0, 0, 30, 30};
  p.stepoverMm = s;
  p.sampling.pitchMm = h;
  p.sampling.minPitchMm = h / 8;
  p.sampling.chordTolMm = chordTol;
  p.sampling.simplifyTolMm = 0;
  auto runs = cam::RasterPasses(cl, p);
  EXPECT_TRUE(runs.ok()) << runs.status().ToString();
  cam::LinkParams lp;
  lp.safeZ = 12;
  lp.chordTolMm = chordTol;
  auto tp = cam::LinkRuns(std::move(*runs), cl, lp);
  EXPECT_TRUE(tp.ok()) << tp.status().ToString();
  gbuf::Raster<double> stock = cam::BoxStock(g, 0, 0, 30, 30, 6);
  cam::SweepToolpath(stock, *tp, Profile::Ball(R));
  return cam::MeasureDeviation(stock, b.depth, {5, 5, 25, 25}, 1e-9);
}

}  // namespace

TEST(Scallop, FlatFloorIsExactWhenPassesAndCuspsLieOnPixelCentres) {
  // Pixel centres on multiples of h = 0.05; passes every 1.2 mm, cusps at 0.6 + 1.2k: all on
  // centres, and every CL sample sits on a depth sample, so nothing is approximate.
  const double R = 3, s = 1.2;
  const cam::DeviationStats d = FlatFloorScallop(R, s, 0.05, 0, 0);
  EXPECT_NEAR(d.maxLeftoverMm, R - std::sqrt(R * R - s * s / 4), 1e-9);
  EXPECT_GE(d.maxGougeMm, -1e-9);
}

TEST(Scallop, FlatFloorWithinOneVerificationPixelOtherwise) {
  // Grid shifted by h/2: the cusp lies between pixel centres, the nearest within h/2, where the
  // surface is lower by at most its slope (s/2)/√(R² − (s/2)²) times h/2. CL samples fall between
  // depth samples too, so the tool may dip between them, by at most the chord tolerance.
  const double R = 3, s = 1.2, h = 0.05, tol = 0.002;
  const cam::DeviationStats d = FlatFloorScallop(R, s, h, h / 2, tol);
  const double cusp = R - std::sqrt(R * R - s * s / 4);
  const double slope = (s / 2) / std::sqrt(R * R - s * s / 4);
  EXPECT_LE(d.maxLeftoverMm, cusp + 1e-9);
  EXPECT_GE(d.maxLeftoverMm, cusp - slope * h / 2 - tol - 1e-9);
  EXPECT_GE(d.maxGougeMm, -tol - 1e-9);
}

TEST(MeasureDeviation, StatisticsAndNearestRankPercentile) {
  const Grid g{0, 0, 1, 10, 10};
  gbuf::Raster<double> part(g, 0.0), machined(g, 0.0);
  for (int k = 0; k < 100; ++k) machined.values()[static_cast<size_t>(k)] = 0.01 * k;  // 0 .. 0.99
  machined.at(3, 3) = -0.25;
  part.at(9, 9) = gbuf::kNoHit;  // not compared
  gbuf::Raster<double> dev;
  const cam::DeviationStats d = cam::MeasureDeviation(machined, part, {0, 0, 10, 10}, 0.001, &dev);
  EXPECT_EQ(d.pixels, 99);
  EXPECT_DOUBLE_EQ(d.maxGougeMm, -0.25);
  EXPECT_DOUBLE_EQ(d.gougeX, 3.5);
  EXPECT_EQ(d.gougePixels, 1);
  EXPECT_DOUBLE_EQ(d.maxLeftoverMm, 0.98);
  // 99 values {0, 0 (the gouge, clipped), 0.01 .. 0.32, 0.34 .. 0.98}: nearest rank
  // ceil(0.95·99) = 95, the 95th smallest, is 0.94.
  EXPECT_DOUBLE_EQ(d.p95LeftoverMm, 0.94);
  EXPECT_TRUE(std::isnan(dev.at(9, 9)));
}

// Cycle time against closed forms: trapezoid and triangle profiles, grbl's junction-deviation
// speed at a corner, reversals, the look-ahead limit on chains of short blocks
// (v² = 2·a·(N − 1)·l), per-axis limits, dwells and arcs.
#include <gtest/gtest.h>

#include <cmath>

#include "cam/cycle_time.h"

namespace {

cam::Kinematics Machine(double a, double rateMmPerMin, int lookahead = 16) {
  cam::Kinematics k;
  for (int i = 0; i < 3; ++i) {
    k.accelMmPerS2[i] = a;
    k.maxRateMmPerMin[i] = rateMmPerMin;
  }
  k.lookahead = lookahead;
  k.junctionDeviationMm = 0.01;
  return k;
}

// Rest-to-rest or entry/exit profile, written out independently of the planner's helper.
double Trapezoid(double L, double vi, double v, double vo, double a) {
  const double da = (v * v - vi * vi) / (2 * a), dd = (v * v - vo * vo) / (2 * a);
  if (da + dd <= L) return (v - vi) / a + (L - da - dd) / v + (v - vo) / a;
  const double vp = std::sqrt(a * L + 0.5 * (vi * vi + vo * vo));
  return (vp - vi) / a + (vp - vo) / a;
}

}  // namespace

TEST(CycleTime, StraightMoveIsATrapezoid) {
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{100, 0, 0}, 6000});  // 100 mm/s, a = 500: 0.2 s up, 0.8 s cruise, 0.2 s down
  const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(500, 10000));
  EXPECT_NEAR(t.totalS, 100.0 / 100 + 100.0 / 500, 1e-12);
  EXPECT_NEAR(t.naiveS, 1.0, 1e-12);
  EXPECT_NEAR(t.peakMmPerS, 100, 1e-12);
}

TEST(CycleTime, ShortMoveIsATriangle) {
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{4, 0, 0}, 6000});  // needs 20 mm to reach 100 mm/s: never does
  const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(500, 10000));
  EXPECT_NEAR(t.totalS, 2 * std::sqrt(4.0 / 500), 1e-12);
  EXPECT_NEAR(t.peakMmPerS, std::sqrt(500.0 * 4), 1e-9);
}

TEST(CycleTime, FeedIsCappedByTheAxisRate) {
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{100, 0, 0}, 9000});
  const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(500, 3000));  // 50 mm/s
  EXPECT_NEAR(t.totalS, 100.0 / 50 + 50.0 / 500, 1e-12);
}

TEST(CycleTime, CornerSpeedIsGrblsJunctionDeviation) {
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{50, 0, 0}, 6000});
  tp.Add(toolpath::Feed{{50, 50, 0}, 6000});
  const double a = 500, d = 0.01;
  const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(a, 10000));
  // θ = 90°: sin(θ/2) = √½; the acceleration along u₂ − u₁ = (−1, 1)/√2 is a/√½ (grbl 1.1).
  const double s = std::sqrt(0.5), aj = a / std::sqrt(0.5);
  const double vj = std::sqrt(aj * d * s / (1 - s));
  ASSERT_EQ(t.exitMmPerS.size(), 2u);
  EXPECT_NEAR(t.exitMmPerS[0], vj, 1e-12);
  EXPECT_NEAR(t.totalS, Trapezoid(50, 0, 100, vj, a) + Trapezoid(50, vj, 100, 0, a), 1e-12);
}

TEST(CycleTime, ReversalStops) {
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{50, 0, 0}, 6000});
  tp.Add(toolpath::Feed{{0, 0, 0}, 6000});
  const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(500, 10000));
  EXPECT_EQ(t.exitMmPerS[0], 0);
  EXPECT_NEAR(t.totalS, 2 * Trapezoid(50, 0, 100, 0, 500), 1e-12);
}

// 1000 collinear blocks of 0.1 mm: with a window of N blocks the planner may not exceed the speed
// from which it can stop in the N − 1 blocks after the one executing.
TEST(CycleTime, LookaheadLimitsChainsOfShortBlocks) {
  toolpath::Toolpath tp({0, 0, 0});
  for (int k = 1; k <= 1000; ++k) tp.Add(toolpath::Feed{{0.1 * k, 0, 0}, 6000});
  const double a = 500, l = 0.1;
  for (int N : {4, 16, 50}) {
    const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(a, 10000, N));
    const double vss = std::sqrt(2 * a * (N - 1) * l);
    double peak = 0;
    for (double v : t.exitMmPerS) peak = std::max(peak, v);
    EXPECT_NEAR(peak, std::min(vss, 100.0), 1e-9) << N;
    if (vss < 100) {
      // In the middle of the chain each block enters and leaves at vss and peaks between:
      // a triangle to √(vss² + a·l) and back.
      const double vp = std::sqrt(vss * vss + a * l);
      EXPECT_NEAR(t.moveS[500], 2 * (vp - vss) / a, 1e-12) << N;
    }
  }
  // A window over the whole chain plans it as one straight move.
  EXPECT_NEAR(cam::PlanCycleTime(tp, Machine(a, 10000, 2000)).totalS, 100.0 / 100 + 100.0 / 500, 1e-9);
  // Deeper look-ahead is never slower.
  EXPECT_LE(cam::PlanCycleTime(tp, Machine(a, 10000, 50)).totalS, cam::PlanCycleTime(tp, Machine(a, 10000, 16)).totalS);
}

TEST(CycleTime, SlowAxisLimitsDiagonalMoves) {
  cam::Kinematics k = Machine(500, 10000);
  k.accelMmPerS2[2] = 100;
  k.maxRateMmPerMin[2] = 1200;  // 20 mm/s
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{30, 0, -40}, 6000});  // u = (0.6, 0, −0.8)
  const cam::CycleTime t = cam::PlanCycleTime(tp, k);
  const double v = std::min(100.0, 20 / 0.8), a = std::min(500 / 0.6, 100 / 0.8);
  EXPECT_NEAR(t.totalS, Trapezoid(50, 0, v, 0, a), 1e-12);
}

TEST(CycleTime, DwellStopsAndAddsItsTime) {
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{50, 0, 0}, 6000});
  tp.Add(toolpath::Dwell{1.5});
  tp.Add(toolpath::Feed{{100, 0, 0}, 6000});
  const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(500, 10000));
  EXPECT_NEAR(t.totalS, 2 * Trapezoid(50, 0, 100, 0, 500) + 1.5, 1e-12);
  EXPECT_NEAR(t.moveS[1], 1.5, 1e-12);
}

// M0 and M1 bring the machine to rest and wait for the operator: two rest-to-rest profiles, no
// time added for the wait, and each stop counted so a summary can say what it left out.
TEST(CycleTime, ProgramStopsComeToRestAndAreCountedNotTimed) {
  toolpath::Toolpath tp({0, 0, 0});
  tp.Add(toolpath::Feed{{50, 0, 0}, 6000});
  tp.Add(toolpath::Stop{false, "change tool"});
  tp.Add(toolpath::Feed{{100, 0, 0}, 6000});
  tp.Add(toolpath::Stop{true, ""});
  tp.Add(toolpath::Feed{{150, 0, 0}, 6000});
  const cam::CycleTime t = cam::PlanCycleTime(tp, Machine(500, 10000));
  EXPECT_NEAR(t.totalS, 3 * Trapezoid(50, 0, 100, 0, 500), 1e-12);
  EXPECT_EQ(t.stops, 1);
  EXPECT_EQ(t.optionalStops, 1);
  EXPECT_EQ(t.moveS[1], 0.0);
}

TEST(CycleTime, ArcRunsAsGrblsChords) {
  const toolpath::Point3 s{10, 0, 0};
  toolpath::Arc arc{{-10, 0, -2}, {0, 0, 0}, toolpath::Plane::kXY, false, 1, 3000};
  toolpath::Toolpath a(s);
  a.Add(arc);
  cam::Kinematics k = Machine(300, 10000);
  k.arcToleranceMm = 0.002;
  // grbl's mc_arc: floor(½·|θ|·r / √(tol·(2r − tol))) segments: π·10/2 / √(0.002·19.998) → 78.
  const int n = static_cast<int>(std::floor(0.5 * M_PI * 10 / std::sqrt(0.002 * (20 - 0.002))));
  ASSERT_EQ(n, 78);
  toolpath::Toolpath chords(s);
  for (const toolpath::Point3& p : toolpath::ArcPointsN(s, arc, n)) chords.Add(toolpath::Feed{p, 3000});
  const cam::CycleTime ta = cam::PlanCycleTime(a, k), tc = cam::PlanCycleTime(chords, k);
  EXPECT_EQ(ta.blocks, n);
  EXPECT_EQ(tc.blocks, n);
  EXPECT_NEAR(ta.totalS, tc.totalS, 1e-12);
  // Slower than the naive length / feed, not absurdly: the chords' junctions allow most of the speed.
  EXPECT_GT(ta.totalS, ta.naiveS);
  EXPECT_LT(ta.totalS, 2 * ta.naiveS);
}

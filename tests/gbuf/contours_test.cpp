// Distance transform and disc morphology against brute force; regions on a hand-built mask;
// iso-contours against a circle with a derived interpolation bound, and on exact corner cases.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <random>

#include "gbuf/contours.h"

using gbuf::Contour;
using gbuf::Mask;
using gbuf::Grid;
using gbuf::Raster;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = std::numbers::pi;

Mask RandomMask(const Grid& g, double pOne, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution one(pOne);
  Mask m(g, 0);
  for (uint8_t& v : m.values()) v = one(rng);
  return m;
}

Raster<double> Sample(const Grid& g, const std::function<double(double, double)>& f) {
  Raster<double> r(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) r.at(i, j) = f(g.cx(i), g.cy(j));
  return r;
}

// Brute force: the smallest squared pixel distance to a centre where `is` holds (ring beyond the
// grid included when `ring`), as the same sqrt(integer)·h the transform computes.
double BruteDistance(const Mask& m, int i, int j, bool ring, const std::function<bool(int)>& is) {
  int64_t best = -1;
  for (int b = -1; b <= m.ny(); ++b)
    for (int a = -1; a <= m.nx(); ++a) {
      const bool inGrid = m.grid().contains(a, b);
      if (inGrid ? !is(m.at(a, b)) : !ring) continue;
      const int64_t d2 = int64_t{a - i} * (a - i) + int64_t{b - j} * (b - j);
      if (best < 0 || d2 < best) best = d2;
    }
  return best < 0 ? kInf : std::sqrt(static_cast<double>(best)) * m.grid().h;
}

Mask BruteDilate(const Mask& m, double r) {
  Mask out(m.grid(), 0);
  for (int j = 0; j < m.ny(); ++j)
    for (int i = 0; i < m.nx(); ++i)
      out.at(i, j) =
          BruteDistance(m, i, j, false, [](int v) { return v == 1; }) <= r + 1e-9 * m.grid().h;
  return out;
}
Mask BruteErode(const Mask& m, double r) {
  Mask out(m.grid(), 0);
  for (int j = 0; j < m.ny(); ++j)
    for (int i = 0; i < m.nx(); ++i)
      out.at(i, j) =
          BruteDistance(m, i, j, false, [](int v) { return v == 0; }) > r + 1e-9 * m.grid().h;
  return out;
}

// The invariant the strategies rely on: p lies on a lattice edge (centres beyond the grid only
// with `pad`, and then above) whose one end is below the level and the other at or above it.
bool OnCrossedEdge(const Raster<double>& f, double level, bool pad, const Eigen::Vector2d& p) {
  const Grid& g = f.grid();
  auto state = [&](int i, int j) {  // 0 below, 1 above, −1 not a lattice centre
    if (!g.contains(i, j)) return pad && i >= -1 && j >= -1 && i <= g.nx && j <= g.ny ? 1 : -1;
    return f.at(i, j) >= level ? 1 : 0;
  };
  const int fi = static_cast<int>(std::floor((p.x() - g.x0) / g.h - 0.5));
  const int fj = static_cast<int>(std::floor((p.y() - g.y0) / g.h - 0.5));
  for (int j = fj - 1; j <= fj + 1; ++j)
    for (int i = fi - 1; i <= fi + 1; ++i)
      for (int dir = 0; dir < 2; ++dir) {
        const int i2 = i + (dir == 0), j2 = j + (dir == 1);
        const bool on = dir == 0 ? p.y() == g.cy(j) && g.cx(i) <= p.x() && p.x() <= g.cx(i2)
                                 : p.x() == g.cx(i) && g.cy(j) <= p.y() && p.y() <= g.cy(j2);
        const int s1 = state(i, j), s2 = state(i2, j2);
        if (on && s1 >= 0 && s2 >= 0 && s1 != s2) return true;
      }
  return false;
}

void ExpectWellFormed(const std::vector<Contour>& cs, const Raster<double>& f, double level,
                      bool pad) {
  for (const Contour& c : cs)
    for (size_t k = 0; k < c.pts.size(); ++k) {
      ASSERT_TRUE(OnCrossedEdge(f, level, pad, c.pts[k])) << c.pts[k].transpose();
      if (k + 1 < c.pts.size() || c.closed) {
        EXPECT_GE((c.pts[(k + 1) % c.pts.size()] - c.pts[k]).norm(), 1e-12);
      }
    }
}

}  // namespace

TEST(Contours, DistanceTransformEqualsBruteForce) {
  const Grid g{-1.5, 2.0, 0.3, 37, 23};
  unsigned seed = 1;
  for (double pOne : {0.05, 0.5, 0.97, 1.0})
    for (bool ring : {false, true}) {
      const Mask m = RandomMask(g, pOne, seed++);
      const Raster<double> d = gbuf::DistanceToOutside(m, ring);
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          // Both sides are sqrt(same integer)·h: exact, 1e-12 only guards against the compiler.
          const double want = BruteDistance(m, i, j, ring, [](int v) { return v == 0; });
          if (std::isinf(want))
            EXPECT_EQ(d.at(i, j), kInf);
          else
            EXPECT_NEAR(d.at(i, j), want, 1e-12) << i << "," << j << " p=" << pOne;
        }
    }
}

TEST(Contours, DiscMorphologyEqualsBruteForce) {
  const double h = 0.5;  // a power of two: r = 2h below is exactly 2 pixels
  const Grid g{0.25, -3.0, h, 29, 31};
  unsigned seed = 100;
  for (double r : {0.0, 0.7 * h, 2 * h, std::sqrt(5.0) * h, 3.3 * h})
    for (double pOne : {0.1, 0.6}) {
      const Mask m = RandomMask(g, pOne, seed++);
      const Mask dil = BruteDilate(m, r), ero = BruteErode(m, r);
      const Mask close = BruteErode(dil, r), open = BruteDilate(ero, r);
      EXPECT_EQ(gbuf::DilateDisc(m, r).values(), dil.values()) << "r=" << r;
      EXPECT_EQ(gbuf::ErodeDisc(m, r).values(), ero.values()) << "r=" << r;
      EXPECT_EQ(gbuf::CloseDisc(m, r).values(), close.values()) << "r=" << r;
      EXPECT_EQ(gbuf::OpenDisc(m, r).values(), open.values()) << "r=" << r;
    }
}

TEST(Contours, RadiusExactlyAtACentreDistanceIsIncluded) {
  const Grid g{0, 0, 0.5, 9, 9};
  Mask dot(g, 0), hole(g, 1);
  dot.at(4, 4) = 1;
  hole.at(4, 4) = 0;
  const Mask d2 = gbuf::DilateDisc(dot, 1.0);  // centre (6,4) is exactly 1.0 mm away
  EXPECT_EQ(d2.at(6, 4), 1);
  EXPECT_EQ(d2.at(6, 5), 0);  // sqrt(5)·0.5 > 1
  EXPECT_EQ(gbuf::DilateDisc(dot, std::sqrt(5.0) * 0.5).at(6, 5), 1);
  EXPECT_EQ(gbuf::ErodeDisc(hole, 1.0).at(6, 4), 0);
  EXPECT_EQ(gbuf::ErodeDisc(hole, 1.0).at(6, 5), 1);
  EXPECT_EQ(gbuf::ErodeDisc(hole, 1.0).at(0, 0), 1) << "beyond the grid counts as 1 for Erode";
  // r = 0.3 mm = 3 pixels of 0.1 mm, but 0.3 / 0.1 < 3 and 3 · 0.1 > 0.3 in doubles: the
  // 1e-9·h tolerance is what includes the centre 3 pixels away.
  Mask fine(Grid{0, 0, 0.1, 9, 9}, 0);
  fine.at(4, 4) = 1;
  EXPECT_EQ(gbuf::DilateDisc(fine, 0.3).at(7, 4), 1);
  EXPECT_EQ(gbuf::DilateDisc(fine, 0.3).at(7, 5), 0);
}

TEST(Contours, LabelsEightConnectedRegionsInScanOrder) {
  // Row j = 0 is the first line below; '#' is 1. The diagonal pair at the top right joins.
  const char* rows[] = {"##..#..", "...#...", "......#", "##...#.", "#......"};
  const Grid g{0, 0, 1, 7, 5};
  Mask m(g, 0);
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 7; ++i) m.at(i, j) = rows[j][i] == '#';
  const gbuf::Regions r = gbuf::LabelRegions(m);
  ASSERT_EQ(r.count, 4);
  EXPECT_EQ(r.pixels, (std::vector<int64_t>{2, 2, 2, 3}));
  EXPECT_EQ(r.label.at(0, 0), 0);
  EXPECT_EQ(r.label.at(4, 0), 1);
  EXPECT_EQ(r.label.at(3, 1), 1);  // diagonal neighbour of (4,0)
  EXPECT_EQ(r.label.at(6, 2), 2);
  EXPECT_EQ(r.label.at(5, 3), 2);
  EXPECT_EQ(r.label.at(0, 4), 3);
  EXPECT_EQ(r.label.at(2, 2), -1);
}

// f = |p − c| at level r. Along an edge f is convex with f'' ≤ 1/f, and f ≥ r − h on an edge
// that crosses the circle, so linear interpolation errs by at most δ = h²/(8(r − h)), and only
// inwards (a chord lies above a convex function). Consecutive points share a cell (≤ √2·h
// apart), so each polygon side is at least ρ = (r − δ) − h²/(2(r − δ)) from c: the polygon lies
// between the discs of radius ρ and r, and its area within 2πr(r − ρ) below πr².
TEST(Contours, CircleOfADistanceFieldWithinTheInterpolationBound) {
  const Eigen::Vector2d c(0.123, -0.077);
  const double r = 3;
  for (double h : {0.37, 0.1})
    for (bool pad : {false, true}) {
      const Raster<double> f = Sample(Grid::Covering(-5, -5, 5, 5, h), [&](double x, double y) {
        return (Eigen::Vector2d(x, y) - c).norm();
      });
      const auto cs = gbuf::IsoContours(f, r, pad);
      ASSERT_EQ(cs.size(), 1u);
      ASSERT_TRUE(cs[0].closed);
      ExpectWellFormed(cs, f, r, pad);
      const double delta = h * h / (8 * (r - h));
      const double rho = (r - delta) - h * h / (2 * (r - delta));
      for (const auto& p : cs[0].pts) {
        EXPECT_LE((p - c).norm(), r + 1e-12);
        EXPECT_GE((p - c).norm(), r - delta - 1e-12);
      }
      const double area = gbuf::SignedArea(cs[0]);
      EXPECT_GT(area, 0) << "CCW around the low disc";
      EXPECT_LE(area, kPi * r * r + 1e-9);
      EXPECT_GE(area, kPi * r * r - 2 * kPi * r * (r - rho));
    }
}

// Low annulus r1 < |p| < r2: the outer loop is CCW, the high island inside gives a CW loop. The
// inner field r1 − |p| is concave, so its points err outwards by δ; the same band bounds apply.
TEST(Contours, HighIslandGivesAClockwiseInnerLoop) {
  const double r1 = 1.5, r2 = 4, h = 0.2;
  const Raster<double> f = Sample(Grid::Covering(-5, -5, 5, 5, h), [&](double x, double y) {
    const double d = std::hypot(x, y);
    return std::max(r1 - d, d - r2);
  });
  const auto cs = gbuf::IsoContours(f, 0, true);
  ASSERT_EQ(cs.size(), 2u);
  ExpectWellFormed(cs, f, 0, true);
  auto tol = [&](double r) {
    const double delta = h * h / (8 * (r - h));
    return 2 * kPi * (r + delta) * (2 * delta + h * h / (2 * (r - delta)));
  };
  const double a0 = gbuf::SignedArea(cs[0]), a1 = gbuf::SignedArea(cs[1]);
  const double outer = std::max(a0, a1), inner = std::min(a0, a1);
  EXPECT_NEAR(outer, kPi * r2 * r2, tol(r2));
  EXPECT_NEAR(inner, -kPi * r1 * r1, tol(r1));
}

// A low 4×3-pixel pocket in the grid's corner. Interior crossings sit halfway between a 0 and a 1
// (pixel boundaries); crossings towards the padding at the midpoint (the grid's boundary), so the
// loop is the pocket's rectangle with its 4 corners cut by h/2 legs: 12h² − 4·h²/8, exactly.
TEST(Contours, PocketTouchingTheBorderIsOneClosedLoop) {
  const double h = 0.5;
  const Grid g{1, 2, h, 10, 8};
  Raster<double> f(g, 1.0);
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 4; ++i) f.at(i, j) = 0;
  const auto loops = gbuf::IsoContours(f, 0.5, true);
  ASSERT_EQ(loops.size(), 1u);
  EXPECT_TRUE(loops[0].closed);
  ExpectWellFormed(loops, f, 0.5, true);
  EXPECT_NEAR(gbuf::SignedArea(loops[0]), 12 * h * h - h * h / 2, 1e-12);
  double minX = kInf, minY = kInf;
  for (const auto& p : loops[0].pts) minX = std::min(minX, p.x()), minY = std::min(minY, p.y());
  EXPECT_EQ(minX, g.x0);
  EXPECT_EQ(minY, g.y0);

  // Without padding: one open chain, low side on the left, from the bottom row to the left column.
  const auto open = gbuf::IsoContours(f, 0.5, false);
  ASSERT_EQ(open.size(), 1u);
  EXPECT_FALSE(open[0].closed);
  ExpectWellFormed(open, f, 0.5, false);
  EXPECT_EQ(open[0].pts.front(), Eigen::Vector2d(g.x0 + 4 * h, g.cy(0)));
  EXPECT_EQ(open[0].pts.back(), Eigen::Vector2d(g.cx(0), g.y0 + 3 * h));
}

// 2×2 checkerboard, low 0 at (0,0) and (1,1). The mean 0.5 is at/above level 0.5 (the low
// pixels stay apart: two diamonds of area h²/2) and below level 0.6 (they join: one loop).
TEST(Contours, SaddleIsResolvedByTheMeanOfTheCorners) {
  const double h = 1;
  Raster<double> f(Grid{0, 0, h, 2, 2}, 1.0);
  f.at(0, 0) = f.at(1, 1) = 0;
  const auto apart = gbuf::IsoContours(f, 0.5, true);
  ASSERT_EQ(apart.size(), 2u);
  for (const auto& c : apart) EXPECT_NEAR(gbuf::SignedArea(c), h * h / 2, 1e-12);
  const auto joined = gbuf::IsoContours(f, 0.6, true);
  ASSERT_EQ(joined.size(), 1u);
  ExpectWellFormed(joined, f, 0.6, true);
  EXPECT_GT(gbuf::SignedArea(joined[0]), 0);
  const auto again = gbuf::IsoContours(f, 0.5, true);
  ASSERT_EQ(again.size(), 2u);
  for (size_t k = 0; k < 2; ++k) EXPECT_EQ(again[k].pts, apart[k].pts) << "deterministic";
  // Without padding the saddle cell alone: two open chains, each cutting off one low corner.
  const auto chains = gbuf::IsoContours(f, 0.5, false);
  ASSERT_EQ(chains.size(), 2u);
  for (const auto& c : chains) {
    ASSERT_EQ(c.pts.size(), 2u);
    const Eigen::Vector2d corner = (c.pts[0] + c.pts[1]) / 2;
    const bool nearLow = (corner - Eigen::Vector2d(0.75, 0.75)).norm() < 1e-12 ||
                         (corner - Eigen::Vector2d(1.25, 1.25)).norm() < 1e-12;
    EXPECT_TRUE(nearLow) << corner.transpose();
  }
}

// NaN and −inf are below, +inf above; a crossing next to one is at the edge midpoint, so each
// loop around a lone pixel is a diamond of side h/√2: area ±h²/2, length 2√2·h.
TEST(Contours, NonFiniteValuesCountAsBelowOrAbove) {
  const double h = 0.25;
  const Grid g{0, 0, h, 7, 7};
  Raster<double> f(g, 1.0);
  f.at(1, 1) = std::numeric_limits<double>::quiet_NaN();
  f.at(5, 5) = -kInf;
  const auto low = gbuf::IsoContours(f, 0.5, false);
  ASSERT_EQ(low.size(), 2u);
  ExpectWellFormed(low, f, 0.5, false);
  for (const auto& c : low) {
    EXPECT_TRUE(c.closed);
    EXPECT_NEAR(gbuf::SignedArea(c), h * h / 2, 1e-12);
    EXPECT_NEAR(gbuf::Length(c), 2 * std::sqrt(2.0) * h, 1e-12);
  }
  EXPECT_EQ(gbuf::IsoContours(f, 0.5, false, 2.8 * h).size(), 2u);  // 2√2 ≈ 2.83 > 2.8
  EXPECT_EQ(gbuf::IsoContours(f, 0.5, false, 2.9 * h).size(), 0u);

  Raster<double> g0(g, 0.0);
  g0.at(3, 3) = kInf;
  const auto island = gbuf::IsoContours(g0, 0.5, false);
  ASSERT_EQ(island.size(), 1u);
  EXPECT_NEAR(gbuf::SignedArea(island[0]), -h * h / 2, 1e-12);
  EXPECT_TRUE(gbuf::IsoContours(g0, std::numeric_limits<double>::quiet_NaN(), true).empty());
}

// No timing asserts: a 2000×2000 run completes, and its loops obey the edge invariant.
TEST(Contours, LargeGridCompletes) {
  const Grid g{0, 0, 0.01, 2000, 2000};
  const Raster<double> f =
      Sample(g, [](double x, double y) { return std::sin(3 * x) * std::cos(2.5 * y); });
  const auto cs = gbuf::IsoContours(f, 0.1, true);
  ASSERT_GT(cs.size(), 10u);
  double total = 0, length = 0;
  for (const auto& c : cs) {
    ASSERT_TRUE(c.closed);
    total += gbuf::SignedArea(c);
    length += gbuf::Length(c);
  }
  // Loops bound the low region, holes negative: the net area is the low pixels' area, up to a
  // band of one pitch along the contours (each pixel's square vs the contour through its cells).
  int64_t low = 0;
  for (double v : f.values()) low += v < 0.1;
  EXPECT_NEAR(total, low * g.h * g.h, length * g.h);
  ExpectWellFormed({cs.front()}, f, 0.1, true);
}

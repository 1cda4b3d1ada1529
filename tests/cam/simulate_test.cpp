// Simulation: removed volume against analytic pockets, tool load figures against closed forms
// (slot, side step, ball chip thinning), shank/holder/rapid collisions, per-move figures against
// a one-move-at-a-time oracle, and the bunny: a program through exact drop-cutter CL points
// verified against an independent brute-force sweep of the same program.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "../peers.h"
#include "cam/drop_cutter.h"
#include "cam/simulate.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"
#include "postproc/gcode_reader.h"

using toolpath::Point3;
using gbuf::Grid;
using gbuf::Raster;

namespace {

cam::ToolTable OneTool(const std::string& spec) {
  cam::ToolTable t;
  auto c = cam::ParseToolSpec(spec);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  t.fallback = *c;
  return t;
}

toolpath::Toolpath Read(const std::string& text) {
  auto r = postproc::ReadGcode(text, "test.ngc");
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? r->toolpath : toolpath::Toolpath();
}

double StockVolume(const Raster<double>& s, double floorZ) {
  double v = 0;
  for (double z : s.values())
    if (z != gbuf::kNoHit) v += z - floorZ;
  return v * s.grid().h * s.grid().h;
}

}  // namespace

// A slot across a box with a flat end mill: volume = depth · width · box length, ap = depth,
// ae = D, φ = 180°, no chip thinning (hex = fz).
TEST(Simulate, SlotLoadMatchesClosedForms) {
  const Grid g = Grid::Covering(-10, -10, 50, 10, 0.05);
  Raster<double> s = cam::BoxStock(g, 5, -8, 35, 8, 10);
  toolpath::Toolpath tp({-5, 0, 20});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, 10000});
  tp.Add(toolpath::Rapid{{-5, 0, 8}});
  tp.Add(toolpath::Feed{{45, 0, 8}, 600});
  auto r = cam::Simulate(s, tp, OneTool("flat:6"));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->moves.size(), 2u);
  const cam::MoveLoad& L = r->moves[1];
  // Pixel-centre quadrature of a rectangle whose sides fall between centres: exact to rounding.
  EXPECT_NEAR(L.removedMm3, 2.0 * 6 * 30, 360 * 1e-3);
  EXPECT_NEAR(L.mrrMm3PerMin, 360.0 * 600 / 50, 7.2);
  EXPECT_NEAR(L.axialDepthMm, 2, 1e-12);
  // Width of the lowered pixel cells across the travel, clamped to D: exact here.
  EXPECT_NEAR(L.radialWidthMm, 6, 1e-9);
  EXPECT_NEAR(L.engagementDeg, 180, 1e-6);
  EXPECT_NEAR(L.chipThicknessMm, 600.0 / (10000 * 2), 1e-12);
  EXPECT_EQ(r->moves[0].removedMm3, 0);
  EXPECT_TRUE(r->collisions.empty());
  EXPECT_NEAR(r->removedMm3, 360, 0.36);
}

// A second pass 1.5 mm beside the slot: ae = 1.5, φ = acos(1 − 2·1.5/6) = 60°, hex = fz·sin 60°.
TEST(Simulate, SideStepEngagementAndChipThinning) {
  const Grid g = Grid::Covering(-10, -10, 50, 10, 0.05);
  Raster<double> s = cam::BoxStock(g, 5, -8, 35, 8, 10);
  toolpath::Toolpath tp({-5, 0, 8});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, 10000});
  tp.Add(toolpath::Feed{{45, 0, 8}, 600});
  tp.Add(toolpath::Rapid{{45, 1.5, 8}});
  tp.Add(toolpath::Feed{{-5, 1.5, 8}, 900});
  auto r = cam::Simulate(s, tp, OneTool("flat:6,flutes=3"));
  ASSERT_TRUE(r.ok());
  const cam::MoveLoad& L = r->moves[2];
  EXPECT_NEAR(L.removedMm3, 2.0 * 1.5 * 30, 90 * 2e-3);
  EXPECT_NEAR(L.radialWidthMm, 1.5, 1e-9);  // cells from y = 3 to 4.5, the slot's wall to the tool's
  const double phi = std::acos(1 - 2 * L.radialWidthMm / 6);
  EXPECT_NEAR(L.engagementDeg, phi * 180 / std::numbers::pi, 1e-9);
  EXPECT_NEAR(L.engagementDeg, 60, 1e-6);
  EXPECT_NEAR(L.chipThicknessMm, 900.0 / (10000 * 3) * std::sin(phi), 1e-12);
}

// Ball slot at depth ap < R: cutting diameter 2√(ap(D − ap)), edge at asin(Deff/D) to the axis,
// so hex = fz · Deff/D (ball-nose chip thinning).
TEST(Simulate, BallNoseEffectiveDiameter) {
  const Grid g = Grid::Covering(-10, -10, 50, 10, 0.02);
  Raster<double> s = cam::BoxStock(g, 5, -8, 35, 8, 10);
  toolpath::Toolpath tp({-5, 0, 9.5});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, 12000});
  tp.Add(toolpath::Feed{{45, 0, 9.5}, 1200});
  auto r = cam::Simulate(s, tp, OneTool("ball:6"));
  ASSERT_TRUE(r.ok());
  const cam::MoveLoad& L = r->moves[0];
  const double deff = 2 * std::sqrt(0.5 * (6 - 0.5));
  EXPECT_NEAR(L.axialDepthMm, 0.5, 1e-12);
  EXPECT_NEAR(L.effectiveDiameterMm, deff, 1e-9);
  EXPECT_NEAR(L.radialWidthMm, deff, 0.02);  // whole cells: within one pixel of the chord
  EXPECT_NEAR(L.chipThicknessMm, 1200.0 / (12000 * 2) * deff / 6, 1e-9);
  // Volume: the circular segment of the ball's section, r = 3 at depth 0.5, times 30 mm.
  const double R = 3, h = 0.5, seg = R * R * std::acos((R - h) / R) - (R - h) * std::sqrt(2 * R * h - h * h);
  EXPECT_NEAR(L.removedMm3, seg * 30, seg * 30 * 2e-3);
}

// A rectangular pocket read from G-code: two levels of 2.5 mm, zig-zag at 60 % step-over inside,
// a contour at the walls. Analytic volume: depth · (a·b + 2R(a + b) + πR²) for a centre rectangle
// a × b (the Minkowski sum with the tool's disc).
TEST(Simulate, RectangularPocketVolumeIsAnalytic) {
  const double R = 3, x0 = 10, y0 = 10, a = 30, b = 20, step = 3.6;
  std::string prog = "G21 G90 G17\nT1 M6\nS10000 M3\nG0 Z15\n";
  for (double z : {7.5, 5.0}) {
    prog += "G0 X" + std::to_string(x0) + " Y" + std::to_string(y0) + "\nG1 Z" + std::to_string(z) + " F200\n";
    bool fwd = true;
    for (double y = y0;; y += step) {
      y = std::min(y, y0 + b);
      prog += "G1 Y" + std::to_string(y) + " F800\nG1 X" + std::to_string(fwd ? x0 + a : x0) + "\n";
      fwd = !fwd;
      if (y >= y0 + b) break;
    }
    prog += "G1 X" + std::to_string(x0) + " Y" + std::to_string(y0 + b) + "\nG1 Y" + std::to_string(y0) +
            "\nG1 X" + std::to_string(x0 + a) + "\nG1 Y" + std::to_string(y0 + b) + "\nG1 X" + std::to_string(x0) +
            "\nG0 Z15\n";
  }
  prog += "M5\nM30\n";
  const toolpath::Toolpath tp = Read(prog);
  const Grid g = Grid::Covering(0, 0, 50, 40, 0.05);
  Raster<double> s = cam::BoxStock(g, 0, 0, 50, 40, 10);
  const double before = StockVolume(s, 0);
  auto r = cam::Simulate(s, tp, OneTool("flat:6"));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const double want = 5.0 * (a * b + 2 * R * (a + b) + std::numbers::pi * R * R);
  EXPECT_NEAR(r->removedMm3, want, want * 0.005);
  EXPECT_NEAR(r->removedMm3, want, want * 5e-4) << "expected far better than the 0.5 % of the issue";
  EXPECT_NEAR(before - StockVolume(s, 0), r->removedMm3, 1e-6 * want);  // per-move sums = total
  EXPECT_TRUE(r->collisions.empty());
}

// A circular pocket with a helical entry and full circles (G2, start = end), the arcs split into
// chords of sagitta ≤ 0.001 mm: volume = depth · π(r + R)².
TEST(Simulate, CircularPocketWithHelixVolumeIsAnalytic) {
  const double cx = 25, cy = 25, R = 3, rOut = 12;
  std::string prog = "G21 G90 G17\nS9000 M3\nG0 X" + std::to_string(cx + 2) + " Y" + std::to_string(cy) + " Z11\n";
  // Helix of radius 2 from Z11 down to Z6 in 3 turns (P3), then one level circle at the bottom.
  prog += "G1 Z10.5 F300\nG2 X" + std::to_string(cx + 2) + " Y" + std::to_string(cy) + " Z6 I-2 J0 P3 F400\n";
  prog += "G2 X" + std::to_string(cx + 2) + " Y" + std::to_string(cy) + " I-2 J0\n";
  for (double r = 4; r <= rOut + 1e-9; r += 4) {
    prog += "G1 X" + std::to_string(cx + r) + " F600\nG2 X" + std::to_string(cx + r) + " Y" + std::to_string(cy) +
            " I" + std::to_string(-r) + " J0\n";
  }
  prog += "G0 Z15\nM30\n";
  const Grid g = Grid::Covering(0, 0, 50, 50, 0.05);
  Raster<double> s = cam::BoxStock(g, 0, 0, 50, 50, 10);
  auto r = cam::Simulate(s, Read(prog), OneTool("flat:6"));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const double want = 4.0 * std::numbers::pi * (rOut + R) * (rOut + R);
  EXPECT_NEAR(r->removedMm3, want, want * 0.005);
  EXPECT_NEAR(r->removedMm3, want, want * 5e-4);
  EXPECT_LE(r->maxSagittaMm, 0.001 + 1e-12);
  EXPECT_GT(r->maxSagittaMm, 0.0005);  // the chords are as long as the tolerance allows
}

// A ball along an arc in the XZ plane (G18) and a helix in YZ (G19), against stamping the tool
// every ~0.002 mm along the true curves.
TEST(Simulate, ArcsInOtherPlanesMatchDenseStamping) {
  const double R = 3;
  for (int plane = 0; plane < 2; ++plane) {
    const Grid g = Grid::Covering(0, -10, 40, 10, 0.1);
    Raster<double> s = cam::BoxStock(g, 0, -10, 40, 10, 12);
    toolpath::Toolpath tp({10, 0, 10});
    // G18: centre (20, ·, 10) radius 10 from X10 Z10 to X30 Z10 through Z0 (clockwise seen from +Y).
    // G19: from Y-8 Z10 to Y8 Z10 around (·, 0, 10), X rising 10 → 30 (a helix along X).
    toolpath::Arc a;
    if (plane == 0) {
      a = {{30, 0, 10}, {20, 0, 10}, toolpath::Plane::kXZ, false, 1, 500};
    } else {
      tp = toolpath::Toolpath({10, -8, 10});
      a = {{30, 8, 10}, {0, 0, 10}, toolpath::Plane::kYZ, false, 1, 500};
    }
    tp.Add(a);
    auto r = cam::Simulate(s, tp, OneTool("ball:6"));
    ASSERT_TRUE(r.ok());
    // The true curve, parametrised independently: angle from the start around the centre.
    Raster<double> dense = cam::BoxStock(g, 0, -10, 40, 10, 12);
    const toolpath::PlaneCoords s0 = toolpath::ToPlane(tp.start(), a.plane), c0 = toolpath::ToPlane(a.center, a.plane),
                           e0 = toolpath::ToPlane(a.to, a.plane);
    const double rad = std::hypot(s0.u - c0.u, s0.v - c0.v), a0 = std::atan2(s0.v - c0.v, s0.u - c0.u);
    const double sweep = toolpath::ArcSweep(tp.start(), a);
    const int n = static_cast<int>(std::ceil(sweep * rad / 0.002));
    for (int k = 0; k <= n; ++k) {
      const double t = static_cast<double>(k) / n, ang = a0 + (a.clockwise ? -1 : 1) * sweep * t;
      const Point3 q = toolpath::FromPlane(c0.u + rad * std::cos(ang), c0.v + rad * std::sin(ang), s0.w + (e0.w - s0.w) * t, a.plane);
      const int i0 = std::max(0, static_cast<int>((q.x - R - g.x0) / g.h) - 1);
      const int i1 = std::min(g.nx - 1, static_cast<int>((q.x + R - g.x0) / g.h) + 1);
      const int j0 = std::max(0, static_cast<int>((q.y - R - g.y0) / g.h) - 1);
      const int j1 = std::min(g.ny - 1, static_cast<int>((q.y + R - g.y0) / g.h) + 1);
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) {
          const double d2 = (g.cx(i) - q.x) * (g.cx(i) - q.x) + (g.cy(j) - q.y) * (g.cy(j) - q.y);
          if (d2 <= R * R) dense.at(i, j) = std::min(dense.at(i, j), q.z + R - std::sqrt(R * R - d2));
        }
    }
    // The chords lie within the sagitta δ of the curve, so the machined surface is within δ of
    // the exact one along its normal: in z, δ·√(1 + slope²). Compared where the surface is no
    // steeper than 45° (δ√2), plus the stamps' own error there (≤ 0.001 mm).
    double worst = 0;
    int64_t compared = 0;
    for (int j = 1; j + 1 < g.ny; ++j)
      for (int i = 1; i + 1 < g.nx; ++i) {
        const double sx = (dense.at(i + 1, j) - dense.at(i - 1, j)) / (2 * g.h);
        const double sy = (dense.at(i, j + 1) - dense.at(i, j - 1)) / (2 * g.h);
        if (std::hypot(sx, sy) > 1 || dense.at(i, j) >= 12) continue;
        worst = std::max(worst, std::fabs(s.at(i, j) - dense.at(i, j)));
        ++compared;
      }
    EXPECT_GT(compared, 2000) << "plane " << plane;
    EXPECT_LT(worst, 0.001 * std::sqrt(2.0) + 0.001) << "plane " << plane;
    EXPECT_LE(r->maxSagittaMm, 0.001 + 1e-12);
    EXPECT_GT(r->removedMm3, 10.0) << "plane " << plane;
  }
}

// A level arc (G17, no helix) is swept exactly: over every pixel the tool's lowest point is
// z + t(distance to the arc), the closed form the test computes on its own (distance to a circle
// within the arc's angles, else to the nearer end). Against it within 1e-9 mm everywhere the tool
// reached — on the walls of the groove too, where chords inside the arc would stand off the
// curve by their sagitta times the wall's slope (a steep wall showed a 0.003 mm gouge a waterline
// arc never cut). Also a steep arc in G18 beside a wall: the chords' sagitta follows the slope.
TEST(Simulate, LevelArcsAreSweptExactly) {
  for (const char* spec : {"ball:6", "flat:6", "bull:6:1"}) {
    const Grid g = Grid::Covering(-20, -20, 20, 20, 0.1);
    Raster<double> s = cam::BoxStock(g, -20, -20, 20, 20, 12);
    toolpath::Toolpath tp({10, 0, 8});
    // Counter-clockwise from (10, 0) a 250° sweep around the origin, radius 10, at z 8.
    const double end = 250 * M_PI / 180;
    tp.Add(toolpath::Arc{{10 * std::cos(end), 10 * std::sin(end), 8}, {0, 0, 8}, toolpath::Plane::kXY, false, 1, 500});
    const cam::ToolTable tools = OneTool(spec);
    auto r = cam::Simulate(s, tp, tools);
    ASSERT_TRUE(r.ok());
    const cam::Profile& prof = tools.fallback->profile;
    double worst = 0;
    int64_t cut = 0;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double x = g.cx(i), y = g.cy(j), d = std::hypot(x, y);
        double ang = std::atan2(y, x);
        if (ang < 0) ang += 2 * M_PI;
        const double dist = ang <= end ? std::fabs(d - 10)
                                       : std::min(std::hypot(x - 10, y), std::hypot(x - 10 * std::cos(end), y - 10 * std::sin(end)));
        const double want = dist <= 3 ? std::min(12.0, 8 + prof.Height(dist)) : 12.0;
        worst = std::max(worst, std::fabs(s.at(i, j) - want));
        cut += want < 12;
      }
    EXPECT_GT(cut, 10000) << spec;
    EXPECT_LT(worst, 1e-9) << spec;
  }
}

// Per-move volumes of the band-parallel simulation against simulating one move at a time
// (each a separate run on the stock the previous ones left): the same to rounding.
TEST(Simulate, PerMoveFiguresAreThoseOfTheSequentialSimulation) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> ux(0, 40), uy(0, 30), uz(2, 9);
  toolpath::Toolpath tp({20, 15, 12});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, 8000});
  Point3 p{20, 15, 12};
  for (int k = 0; k < 60; ++k) {
    const Point3 q{ux(rng), uy(rng), uz(rng)};
    if (k % 7 == 3) {
      const double r = 3 + 2 * (k % 3);
      tp.Add(toolpath::Arc{{p.x + 2 * r, p.y, q.z}, {p.x + r, p.y, 0}, toolpath::Plane::kXY, k % 2 == 0, 1, 700});
      p = {p.x + 2 * r, p.y, q.z};
    } else {
      tp.Add(toolpath::Feed{q, 700});
      p = q;
    }
  }
  const Grid g = Grid::Covering(-8, -8, 60, 40, 0.1);
  Raster<double> s = cam::BoxStock(g, 0, 0, 50, 30, 10);
  Raster<double> seq = s.Clone();
  auto r = cam::Simulate(s, tp, OneTool("ball:5"));
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->moves.size(), 60u);
  Point3 cur = tp.start();
  for (size_t k = 1; k < tp.size(); ++k) {
    toolpath::Toolpath one(cur);
    one.Add(tp.moves()[k]);
    const double before = StockVolume(seq, 0);
    auto o = cam::Simulate(seq, one, OneTool("ball:5"));
    ASSERT_TRUE(o.ok());
    const double removed = before - StockVolume(seq, 0);
    EXPECT_NEAR(r->moves[k - 1].removedMm3, removed, 1e-9 * std::max(1.0, removed)) << "move " << k;
    EXPECT_NEAR(r->moves[k - 1].axialDepthMm, o->moves[0].axialDepthMm, 1e-12) << "move " << k;
    EXPECT_NEAR(r->moves[k - 1].radialWidthMm, o->moves[0].radialWidthMm, 1e-12) << "move " << k;
    EXPECT_NEAR(r->moves[k - 1].engagementDeg, o->moves[0].engagementDeg, 1e-9) << "move " << k;
    cur = toolpath::EndOf(tp.moves()[k], cur);
  }
  for (size_t i = 0; i < s.values().size(); ++i) ASSERT_EQ(s.values()[i], seq.values()[i]);
}

// Shank and holder: a 6 mm end mill with 10 mm of flutes, 15 mm reach, a 30 mm holder, run
// 16 mm deep into a 20 mm block: material 6 mm into the shank, 1 mm into the holder; each named
// with its move and program line. The same cut with longer flutes and reach is clean.
TEST(Simulate, ShankAndHolderCollisionsNameTheMoveAndLine) {
  const std::string prog = "G21 G90\nS8000 M3\nG0 X-20 Y0 Z30\nG0 Z4\nG1 X60 F300\nG0 Z30\nM30\n";
  const toolpath::Toolpath tp = Read(prog);
  const Grid g = Grid::Covering(-30, -30, 80, 30, 0.1);
  {
    Raster<double> s = cam::BoxStock(g, 0, -20, 50, 20, 20);
    auto r = cam::Simulate(s, tp, OneTool("flat:6,flute=10,reach=15,holder=30"));
    ASSERT_TRUE(r.ok());
    // The cut (line 5) drives the shank 6 mm and the holder 1 mm into the block; the retract
    // (line 6) starts with the holder still in the material it could not cut (x 45..50).
    ASSERT_EQ(r->collisions.size(), 3u);
    EXPECT_TRUE(r->shankChecked && r->holderChecked);
    EXPECT_EQ(r->collisions[0].kind, cam::Collision::Kind::kShank);
    EXPECT_EQ(r->collisions[0].line, 5);
    EXPECT_EQ(tp.line(static_cast<size_t>(r->collisions[0].move)), 5);
    EXPECT_NEAR(r->collisions[0].depthMm, 20 - 14, 1e-9);
    EXPECT_EQ(r->collisions[1].kind, cam::Collision::Kind::kHolder);
    EXPECT_EQ(r->collisions[1].line, 5);
    EXPECT_NEAR(r->collisions[1].depthMm, 20 - 19, 1e-9);
    EXPECT_EQ(r->collisions[2].kind, cam::Collision::Kind::kHolder);
    EXPECT_EQ(r->collisions[2].line, 6);
    EXPECT_NEAR(r->collisions[2].depthMm, 20 - 19, 1e-9);
  }
  {
    Raster<double> s = cam::BoxStock(g, 0, -20, 50, 20, 20);
    auto r = cam::Simulate(s, tp, OneTool("flat:6,flute=17,reach=40,holder=30"));
    ASSERT_TRUE(r.ok());
    EXPECT_TRUE(r->collisions.empty());
  }
  {  // a 3 mm tool on a 6 mm shank: the shank is wider than the cut, above the flutes only
    Raster<double> s = cam::BoxStock(g, 0, -20, 50, 20, 20);
    auto r = cam::Simulate(s, tp, OneTool("flat:3,flute=12,shank=6"));
    ASSERT_TRUE(r.ok());
    ASSERT_EQ(r->collisions.size(), 1u);
    EXPECT_EQ(r->collisions[0].kind, cam::Collision::Kind::kShank);
    EXPECT_NEAR(r->collisions[0].depthMm, 20 - 16, 1e-9) << "uncut material beside the 3 mm cut meets the shank";
  }
}

TEST(Simulate, RapidIntoStockAndCutsWithTheSpindleStopped) {
  const std::string prog = "G21 G90\nG0 X-10 Y0 Z12\nG0 X60 Z9\nS5000 M3\nG1 Y10 F300\nM5\nG1 X-10 F300\nM30\n";
  const toolpath::Toolpath tp = Read(prog);
  const Grid g = Grid::Covering(-20, -20, 70, 30, 0.1);
  Raster<double> s = cam::BoxStock(g, 0, -20, 50, 20, 10);
  auto r = cam::Simulate(s, tp, OneTool("ball:6"));
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->collisions.size(), 2u);
  EXPECT_EQ(r->collisions[0].kind, cam::Collision::Kind::kRapid);
  EXPECT_EQ(r->collisions[0].line, 3);
  // Descending from Z12 at X-10 to Z9 at X60, the tip is at 9.43 over the block's edge at X50.
  // The cut's depth, by brute force: at the pixel centres next to the edge (x 49.95 and inward,
  // y ±0.05), the lowest point of the 6 mm ball stamped every 1e-5 mm of the rapid (tip x from
  // 46 to 54, where it reaches them) below the top at 10. Stamping is never below the exact
  // envelope and above it by at most (3/70 + ~0.1)·0.5e-5 mm: 1e-5 covers it.
  double deepest = 0;
  for (double px = 49.95; px > 48; px -= 0.1)
    for (double py : {-0.05, 0.05}) {
      double low = 10;
      for (double tx = 46; tx <= 54; tx += 1e-5) {
        const double rho = std::hypot(px - tx, py);
        if (rho <= 3) low = std::min(low, 12 - 3 * (tx + 10) / 70 + 3 - std::sqrt(9 - rho * rho));
      }
      deepest = std::max(deepest, 10 - low);
    }
  EXPECT_NEAR(r->collisions[0].depthMm, deepest, 1e-5) << "closed-form-ish depth " << deepest;
  EXPECT_EQ(r->collisions[1].kind, cam::Collision::Kind::kSpindleOff);
  EXPECT_EQ(r->collisions[1].line, 7);
  // The ball's bottom runs along y = 10, between pixel rows 0.05 mm away: 1 − 0.05²/(2R).
  EXPECT_NEAR(r->collisions[1].depthMm, 1 - 0.05 * 0.05 / 6, 1e-6);
}

// A plunge 2 mm through the bottom of a 10 mm block: a collision with the fixture, 2 mm deep,
// and only the block's material counts as removed.
TEST(Simulate, CutThroughTheStockFloorIsACollision) {
  const toolpath::Toolpath tp = Read("G21 G90\nS5000 M3\nG0 X20 Y20 Z12\nG1 Z-2 F100\nG0 Z12\nM30\n");
  const Grid g = Grid::Covering(0, 0, 40, 40, 0.05);
  Raster<double> s = cam::BoxStock(g, 0, 0, 40, 40, 10);
  cam::SimOptions so;
  so.floorZ = 0;
  auto r = cam::Simulate(s, tp, OneTool("ball:6"), so);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->collisions.size(), 1u);
  EXPECT_EQ(r->collisions[0].kind, cam::Collision::Kind::kFloor);
  EXPECT_EQ(r->collisions[0].line, 4);
  EXPECT_NEAR(r->collisions[0].depthMm, 2, 2.1e-4);  // nearest centre 0.025·√2 off the axis: ρ²/2R higher
  // Columns within √(R² − (R − 2)²) of the axis go entirely; the rest down to the ball.
  const double R = 3, rin = std::sqrt(R * R - (R - 2) * (R - 2));
  EXPECT_LE(r->removedMm3, std::numbers::pi * R * R * 10 * 1.002);
  EXPECT_GE(r->removedMm3, std::numbers::pi * rin * rin * 10 * 0.998);
  EXPECT_NEAR(r->moves[1].axialDepthMm, 10, 1e-9) << "the whole block above the floor";
}

// Drilling cycles are simulated as the moves LinuxCNC makes of them: two G81 holes of a 3 mm
// flat, 3 mm deep, remove two cylinders; an R plane inside the stock makes the rapid to it a crash.
TEST(Simulate, DrillingCyclesCutAndCrashLikeTheirMoves) {
  const Grid g = Grid::Covering(0, 0, 30, 20, 0.05);
  {
    Raster<double> s = cam::BoxStock(g, 0, 0, 30, 20, 5);
    auto r = cam::Simulate(s, Read("G21 G90\nS8000 M3\nG0 X10 Y10 Z10\nG98 G81 X10 Y10 Z2 R6 F100\nX20\nG80\nG0 Z20\nM30\n"),
                           OneTool("flat:3"));
    ASSERT_TRUE(r.ok());
    const double want = 2 * std::numbers::pi * 1.5 * 1.5 * 3;
    EXPECT_NEAR(r->removedMm3, want, want * 0.005);
    EXPECT_TRUE(r->collisions.empty());
    // The moves after the cycle start where it ended: the last retract is 10 mm up from Z10.
    EXPECT_NEAR(r->moves.back().lengthMm, 10, 1e-12);
  }
  {
    Raster<double> s = cam::BoxStock(g, 0, 0, 30, 20, 5);
    auto r = cam::Simulate(s, Read("G21 G90\nS8000 M3\nG0 X10 Y10 Z10\nG98 G81 X10 Y10 Z2 R3 F100\nG80\nM30\n"),
                           OneTool("flat:3"));
    ASSERT_TRUE(r.ok());
    ASSERT_EQ(r->collisions.size(), 1u);
    EXPECT_EQ(r->collisions[0].kind, cam::Collision::Kind::kRapid);
    EXPECT_EQ(r->collisions[0].line, 4);
    EXPECT_NEAR(r->collisions[0].depthMm, 2, 1e-9);  // the rapid down to R3 in a block at 5
  }
}

// A plunge cuts its own way: the flutes pass through the material before the shank arrives, so
// plunging past the flute length is no collision; moving sideways at that depth is.
TEST(Simulate, PlungeClearsItsWayButASidewaysCutMeetsTheShank) {
  const Grid g = Grid::Covering(-30, -30, 80, 30, 0.1);
  Raster<double> s = cam::BoxStock(g, 0, -20, 50, 20, 20);
  auto r = cam::Simulate(s, Read("G21 G90\nS8000 M3\nG0 X20 Y0 Z30\nG1 Z4 F100\nG1 X30 F300\nG0 Z30\nM30\n"),
                         OneTool("flat:6,flute=10"));
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->collisions.size(), 1u);
  EXPECT_EQ(r->collisions[0].kind, cam::Collision::Kind::kShank);
  EXPECT_EQ(r->collisions[0].line, 5);
  EXPECT_NEAR(r->collisions[0].depthMm, 20 - 14, 1e-9);
}

TEST(Simulate, UnknownToolNamesTheLine) {
  const toolpath::Toolpath tp = Read("G21 G90\nT1 M6\nG0 X0 Y0 Z5\nT7 M6\nG0 X1\nM30\n");
  cam::ToolTable t;
  t.tools[1] = *cam::ParseToolSpec("ball:6");
  const Grid g = Grid::Covering(-5, -5, 5, 5, 0.5);
  Raster<double> s = cam::BoxStock(g, -5, -5, 5, 5, 0);
  auto r = cam::Simulate(s, tp, t);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), gbuf::ErrorCode::kUnknownTool);
  EXPECT_NE(r.status().message().find("line 4"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("T7"), std::string::npos);
}

// Two tools, two operations: per-operation volumes add up and follow the tool changes.
TEST(Simulate, OperationsFollowToolChanges) {
  // The spindle starts before the first tool change: no phantom operation for it.
  const toolpath::Toolpath tp = Read(
      "G21 G90\nS8000 M3\nT1 M6\nG0 X-10 Y0 Z8\nG1 X60 F500\nG0 Z20\nT2 M6\nS8000 M3\nG0 X-10 Y10\nG0 Z8\nG1 X60 F500\nG0 Z20\nM30\n");
  cam::ToolTable t;
  t.tools[1] = *cam::ParseToolSpec("flat:6");
  t.tools[2] = *cam::ParseToolSpec("flat:10");
  const Grid g = Grid::Covering(-20, -20, 70, 30, 0.05);
  Raster<double> s = cam::BoxStock(g, 0, -20, 50, 20, 10);
  auto r = cam::Simulate(s, tp, t);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->operations.size(), 2u);
  EXPECT_EQ(r->operations[0].tool, 1);
  EXPECT_EQ(r->operations[1].tool, 2);
  EXPECT_EQ(r->operations[1].firstLine, 7);
  EXPECT_NEAR(r->operations[0].removedMm3, 2 * 6 * 50, 0.6);
  // T2 at y = 10 covers y ∈ [5, 15], clear of T1's slot (|y| ≤ 3): a full 10 mm slot.
  EXPECT_NEAR(r->operations[1].removedMm3, 2 * 10 * 50, 1.0);
  EXPECT_TRUE(r->collisions.empty());
}

// ---- The bunny: exact-CL zig-zag, gouges between samples, brute-force sweep oracle ----------

namespace {

struct BunnyCase {
  gbuf::Mesh mesh;
  toolpath::Toolpath program;     // exact CL
  toolpath::Toolpath lowered;     // CL lowered 0.2 mm in `region`
  cam::Region window;        // where the rows run
  cam::Region region;
};

constexpr double kR = 3;          // 6 mm ball
constexpr double kStep = 1.0;     // between rows
constexpr double kSpacing = 0.5;  // CL samples along a row

const BunnyCase* GetBunnyCase() {
  static const std::unique_ptr<BunnyCase> c = []() -> std::unique_ptr<BunnyCase> {
    auto f = gbuf::ReadMesh(GBCAM_STL_MODELS_DIR "/objects/bunny.bin.stl");
    if (!f) return nullptr;
    auto out = std::make_unique<BunnyCase>();
    gbuf::Placement p;
    p.up = gbuf::UpAxis::kY;
    p.fitMm = 100;
    p.toOrigin = true;
    out->mesh = gbuf::Place(f->mesh, p);
    // A window over the right ear's tip (steep walls, CL steps of tens of mm) and the back
    // (smooth): x 40..80, y 30..60 on the bunny fitted to 100 mm.
    out->window = {40, 30, 80, 60};
    out->region = {68, 34, 76, 42};
    const cam::DropCutterOracle oracle(out->mesh, cam::Profile::Ball(kR));
    Point3 start{40, 30, 130};
    out->program = toolpath::Toolpath(start);
    out->lowered = toolpath::Toolpath(start);
    bool fwd = true;
    for (double y = 30; y <= 60 + 1e-9; y += kStep) {
      for (int i = 0; i <= 80; ++i) {
        const double x = fwd ? 40 + i * kSpacing : 80 - i * kSpacing;
        const double z = oracle.At(x, y, 0).z;
        out->program.Add(toolpath::Feed{{x, y, z}, 1000});
        out->lowered.Add(toolpath::Feed{{x, y, out->region.Contains(x, y) ? z - 0.2 : z}, 1000});
      }
      fwd = !fwd;
    }
    return out;
  }();
  return c.get();
}

// Brute force, independent of the sweep code: the ball (t = R − √(R² − ρ²), written out here)
// stamped every 0.005 mm along every move, min over stamps at each pixel centre. It can only be
// higher than the exact envelope (a subset of the tool's positions).
Raster<double> StampSweep(const Raster<double>& stock0, const toolpath::Toolpath& tp, double step) {
  Raster<double> s = stock0.Clone();
  const Grid& g = s.grid();
  Point3 cur = tp.start();
  for (const toolpath::Move& m : tp.moves()) {
    const Point3 to = toolpath::EndOf(m, cur);
    const int n = std::max(1, static_cast<int>(std::ceil(toolpath::Distance(cur, to) / step)));
    for (int k = 0; k <= n; ++k) {
      const double t = static_cast<double>(k) / n;
      const double x = cur.x + t * (to.x - cur.x), y = cur.y + t * (to.y - cur.y), z = cur.z + t * (to.z - cur.z);
      const int i0 = std::max(0, static_cast<int>(std::floor((x - kR - g.x0) / g.h)));
      const int i1 = std::min(g.nx - 1, static_cast<int>(std::ceil((x + kR - g.x0) / g.h)));
      const int j0 = std::max(0, static_cast<int>(std::floor((y - kR - g.y0) / g.h)));
      const int j1 = std::min(g.ny - 1, static_cast<int>(std::ceil((y + kR - g.y0) / g.h)));
      for (int j = j0; j <= j1; ++j) {
        double* row = s.row(j);
        const double dy = g.cy(j) - y;
        for (int i = i0; i <= i1; ++i) {
          const double dx = g.cx(i) - x, r2 = dx * dx + dy * dy;
          if (r2 > kR * kR || row[i] == gbuf::kNoHit) continue;
          row[i] = std::min(row[i], z + kR - std::sqrt(kR * kR - r2));
        }
      }
    }
    cur = to;
  }
  return s;
}

struct Verified {
  Raster<double> dev;
  cam::DeviationStats stats;
  std::vector<cam::Gouge> gouges;
};

Verified VerifyOn(const Raster<double>& stock, const Raster<double>& machined, const Raster<double>& part,
                  const cam::Region& inner, const Raster<int32_t>* owner) {
  Verified v;
  v.stats = cam::MeasureDeviation(machined, part, inner, 0.002, &v.dev);
  v.gouges = cam::FindGouges(v.dev, owner, 0.002, 1000);
  (void)stock;
  return v;
}

}  // namespace

TEST(SimulateBunny, ExactClProgramGougesBetweenSamplesAsBruteForceFinds) {
  const BunnyCase* bc = GetBunnyCase();
  GBCAM_NEED_PEER(bc != nullptr, "npm stl-models bunny (scripts/setup.sh --test)");
  const double h = 0.1;
  const Grid g = Grid::Covering(bc->window.x0 - kR, bc->window.y0 - kR, bc->window.x1 + kR, bc->window.y1 + kR, h);
  const Raster<double> part = std::move(gbuf::RenderMesh(bc->mesh, g).depth);
  const Raster<double> stock0 = cam::BoxStock(g, g.x0, g.y0, g.x0 + g.nx * h, g.y0 + g.ny * h, 101);
  // Compare where every row's tool covers the part: the window shrunk by the step.
  const cam::Region inner{bc->window.x0 + kR, bc->window.y0 + kStep, bc->window.x1 - kR, bc->window.y1 - kStep};

  Raster<double> exact = stock0.Clone();
  cam::ToolTable tools;
  tools.fallback = cam::MakeBall(2 * kR);
  auto r = cam::Simulate(exact, bc->program, tools);
  ASSERT_TRUE(r.ok());
  const Raster<double> brute = StampSweep(stock0, bc->program, 0.005);
  for (size_t i = 0; i < exact.values().size(); ++i)
    ASSERT_GE(brute.values()[i], exact.values()[i] - 1e-9) << "the stamps are positions of the swept tool";

  // Two-sided where the surface is no steeper than 45°: there the lowest point above a pixel is on
  // the tool's bottom, where stamps 0.005 mm apart miss it by ≤ (0.0025)²/(2R) ≈ 1e-6 mm.
  double gentleWorst = 0;
  int64_t gentle = 0, cut = 0;
  for (int j = 1; j + 1 < g.ny; ++j)
    for (int i = 1; i + 1 < g.nx; ++i) {
      if (!(exact.at(i, j) < 101)) continue;
      ++cut;
      const double sx = (exact.at(i + 1, j) - exact.at(i - 1, j)) / (2 * h), sy = (exact.at(i, j + 1) - exact.at(i, j - 1)) / (2 * h);
      if (std::hypot(sx, sy) > 1) continue;
      ++gentle;
      gentleWorst = std::max(gentleWorst, std::fabs(brute.at(i, j) - exact.at(i, j)));
    }
  EXPECT_LT(gentleWorst, 2e-5);
  EXPECT_GT(gentle, cut / 2) << "most of the cut surface is gentle";
  const Verified ve = VerifyOn(stock0, exact, part, inner, &r->owner);
  const Verified vb = VerifyOn(stock0, brute, part, inner, nullptr);
  // The CL is exact at the samples, so every gouge is a straight move cutting between samples.
  EXPECT_LT(ve.stats.maxGougeMm, -0.05) << "the ear's CL steps must gouge";
  // Same gouge as the brute force, within the stamping error: stamps 0.005 mm apart along a move
  // miss the tool's lowest point above a pixel by ≤ the envelope's rise over 0.0025 mm — tiny
  // where the lowest point is on the tool's bottom, up to √(2R·0.0025) ≈ 0.12 mm where it is on
  // the vertical rim. The worst gouge here is a bottom contact (checked by the tight bound).
  EXPECT_NEAR(ve.stats.maxGougeMm, vb.stats.maxGougeMm, 0.005)
      << "exact at (" << ve.stats.gougeX << ", " << ve.stats.gougeY << "), brute at (" << vb.stats.gougeX
      << ", " << vb.stats.gougeY << ")";
  EXPECT_NEAR(ve.stats.gougeX, vb.stats.gougeX, 2 * h);
  EXPECT_NEAR(ve.stats.gougeY, vb.stats.gougeY, 2 * h);
  // Same gouged area to within the pixels a 0.005 mm stamping error can flip.
  EXPECT_NEAR(static_cast<double>(ve.stats.gougePixels), static_cast<double>(vb.stats.gougePixels),
              0.02 * static_cast<double>(vb.stats.gougePixels) + 5);
  // The deepest gouge is named by the move that cut it: a move whose end points straddle a step.
  ASSERT_FALSE(ve.gouges.empty());
  EXPECT_NEAR(ve.gouges[0].depthMm, -ve.stats.maxGougeMm, 1e-12);
  ASSERT_GE(ve.gouges[0].move, 0);
  std::printf("[bunny] gentle pixels %lld of %lld cut, |exact - brute| <= %.2g mm there\n", static_cast<long long>(gentle),
              static_cast<long long>(cut), gentleWorst);
  std::printf("[bunny] exact max gouge %.4f mm at (%.2f, %.2f), brute %.4f mm at (%.2f, %.2f); %zu gouge regions, "
              "%lld px; deepest cut by move %lld\n",
              ve.stats.maxGougeMm, ve.stats.gougeX, ve.stats.gougeY, vb.stats.maxGougeMm, vb.stats.gougeX,
              vb.stats.gougeY, ve.gouges.size(), static_cast<long long>(ve.stats.gougePixels),
              static_cast<long long>(ve.gouges[0].move));
}

TEST(SimulateBunny, ClLoweredInOneRegionGougesThereByThatMuch) {
  const BunnyCase* bc = GetBunnyCase();
  GBCAM_NEED_PEER(bc != nullptr, "npm stl-models bunny (scripts/setup.sh --test)");
  const double h = 0.1;
  const Grid g = Grid::Covering(bc->window.x0 - kR, bc->window.y0 - kR, bc->window.x1 + kR, bc->window.y1 + kR, h);
  const Raster<double> part = std::move(gbuf::RenderMesh(bc->mesh, g).depth);
  const Raster<double> stock0 = cam::BoxStock(g, g.x0, g.y0, g.x0 + g.nx * h, g.y0 + g.ny * h, 101);
  const cam::Region inner{bc->window.x0 + kR, bc->window.y0 + kStep, bc->window.x1 - kR, bc->window.y1 - kStep};
  cam::ToolTable tools;
  tools.fallback = cam::MakeBall(2 * kR);
  Raster<double> a = stock0.Clone(), b = stock0.Clone();
  auto ra = cam::Simulate(a, bc->program, tools);
  auto rb = cam::Simulate(b, bc->lowered, tools);
  ASSERT_TRUE(ra.ok() && rb.ok());
  const Verified va = VerifyOn(stock0, a, part, inner, &ra->owner);
  const Verified vb = VerifyOn(stock0, b, part, inner, &rb->owner);
  // In the region: the deepest gouge is the lowering plus what the exact program already gouged
  // there (chords on a smooth back: micrometres).
  const cam::DeviationStats ina = cam::MeasureDeviation(a, part, bc->region, 0.002);
  const cam::DeviationStats inb = cam::MeasureDeviation(b, part, bc->region, 0.002);
  EXPECT_GT(ina.maxGougeMm, -0.02) << "the back is smooth: chords 0.5 mm long gouge ~0.01 mm there";
  EXPECT_NEAR(inb.maxGougeMm, -0.2 + ina.maxGougeMm, 0.005);
  EXPECT_NEAR(inb.maxGougeMm, -0.2, 0.01);
  // Reported as a gouge region located in the lowered region, named by a lowered move.
  const cam::Gouge* found = nullptr;
  for (const cam::Gouge& gg : vb.gouges)
    if (bc->region.Contains(gg.x, gg.y) && gg.depthMm > 0.19) found = &gg;
  ASSERT_NE(found, nullptr);
  EXPECT_NEAR(found->depthMm, -inb.maxGougeMm, 1e-12);
  EXPECT_GE(found->x0, bc->region.x0 - kR - kSpacing);
  EXPECT_LE(found->x1, bc->region.x1 + kR + kSpacing);
  const Point3 at = toolpath::EndOf(bc->lowered.moves()[static_cast<size_t>(found->move)], {});
  EXPECT_LE(std::fabs(at.x - found->x), kR + kSpacing + h);
  EXPECT_LE(std::fabs(at.y - found->y), kR + kStep + h);
  // Outside the region grown by the tool radius and one sample, nothing changed.
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.cx(i), y = g.cy(j);
      const bool near = x > bc->region.x0 - kR - kSpacing - h && x < bc->region.x1 + kR + kSpacing + h &&
                        y > bc->region.y0 - kR - kStep - h && y < bc->region.y1 + kR + kStep + h;
      if (!near) {
        ASSERT_EQ(a.at(i, j), b.at(i, j)) << x << ", " << y;
      }
    }
  (void)va;
  std::printf("[bunny] lowered region: max gouge %.4f mm at (%.2f, %.2f) (exact program there %.4f mm)\n",
              inb.maxGougeMm, inb.gougeX, inb.gougeY, ina.maxGougeMm);
}

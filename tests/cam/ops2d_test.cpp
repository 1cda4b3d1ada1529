// 2-D operations' image operations (issue 24) against analytic references: through holes found
// in a depth plane (centres and diameters of drawn circles; a slot and the outside left out),
// polygon masks against an independent winding-number test, boundary containment against the
// disc's analytic radii, tabs' lengths along a circle, and drilling cycles' parameters.
#include <gtest/gtest.h>

#include <cmath>

#include "cam/ops2d.h"
#include "gbuf/gbuffer.h"

namespace {

using gbuf::Grid;
using gbuf::kNoHit;

// A plate z = 10 over [0, 60] x [0, 40] with round holes (centre, radius) and a 12 x 3 slot,
// drawn pixel by pixel from the closed forms (shares nothing with the renderer or FindHoles).
struct Circle {
  double x, y, r;
};
gbuf::Raster<double> Plate(const Grid& g, const std::vector<Circle>& holes) {
  gbuf::Raster<double> d(g, kNoHit);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.cx(i), y = g.cy(j);
      if (x < 0 || x > 60 || y < 0 || y > 40) continue;
      bool hole = x > 40 && x < 52 && y > 30 && y < 33;  // the slot
      for (const Circle& c : holes) hole |= std::hypot(x - c.x, y - c.y) < c.r;
      if (!hole) d.at(i, j) = 10;
    }
  return d;
}

TEST(Ops2d, FindHolesGivesTheDrawnCirclesAndLeavesTheSlotAndTheOutside) {
  const Grid g = Grid::Covering(0, 0, 60, 40, 0.1, 3);
  // Centres off the pixel lattice, radii from 1 to 6 mm.
  const std::vector<Circle> holes = {{10.03, 10.07, 2.5}, {30.41, 20.13, 6}, {50.27, 10.55, 1}, {12.3, 31.9, 4.25}};
  const auto found = cam::FindHoles(Plate(g, holes));
  ASSERT_EQ(found.size(), holes.size());
  for (const Circle& c : holes) {
    SCOPED_TRACE(c.r);
    const cam::Hole* best = nullptr;
    for (const auto& h : found)
      if (!best || std::hypot(h.x - c.x, h.y - c.y) < std::hypot(best->x - c.x, best->y - c.y)) best = &h;
    // The centroid of the pixel centres inside a circle: within a tenth of a pixel of its centre
    // (the lattice's error averages out over ~π r²/h² pixels; 0.1 h holds from r = 1 mm at h = 0.1).
    EXPECT_NEAR(best->x, c.x, 0.1 * g.h);
    EXPECT_NEAR(best->y, c.y, 0.1 * g.h);
    // The area's diameter: the count of centres in a disc is π r²/h² within O(r/h), so d within
    // half a pixel.
    EXPECT_NEAR(best->diameterMm, 2 * c.r, 0.5 * g.h);
    EXPECT_DOUBLE_EQ(best->topZ, 10);
  }
  // A diameter filter keeps the 5 mm hole only.
  cam::HoleSearch s;
  s.minDiameterMm = 4.75;
  s.maxDiameterMm = 5.25;
  const auto five = cam::FindHoles(Plate(g, holes), s);
  ASSERT_EQ(five.size(), 1u);
  EXPECT_NEAR(five[0].x, 10.03, 0.1 * g.h);
}

// Winding number by summed angles: an independent inside test.
bool InsideByWinding(const std::vector<Eigen::Vector2d>& p, double x, double y) {
  double sum = 0;
  for (size_t k = 0; k < p.size(); ++k) {
    const Eigen::Vector2d a = p[k] - Eigen::Vector2d(x, y), b = p[(k + 1) % p.size()] - Eigen::Vector2d(x, y);
    sum += std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));
  }
  return std::abs(sum) > M_PI;
}

TEST(Ops2d, PolygonMaskAgreesWithWindingNumbersOnAConcavePolygon) {
  const Grid g = Grid::Covering(-5, -5, 25, 25, 0.25);
  const std::vector<Eigen::Vector2d> poly = {{0, 0}, {20, 0}, {20, 20}, {10.1, 5.3}, {0, 20}};
  const gbuf::Mask m = cam::PolygonMask(g, poly);
  int64_t in = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      EXPECT_EQ(m.at(i, j) != 0, InsideByWinding(poly, g.cx(i), g.cy(j))) << g.cx(i) << ", " << g.cy(j);
      in += m.at(i, j);
    }
  EXPECT_GT(in, 1000);
}

TEST(Ops2d, ContainmentErodesAndDilatesByTheToolRadius) {
  const Grid g = Grid::Covering(-20, -20, 20, 20, 0.1);
  gbuf::Mask disc(g, 0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) disc.at(i, j) = std::hypot(g.cx(i), g.cy(j)) <= 10;
  // The farthest allowed tip from the centre: 10 − R inside, 10 + R outside, 10 + offset at the
  // centre, each within a pixel diagonal (the mask is known at pixel centres).
  auto reach = [&](const gbuf::Mask& m) {
    double r = 0;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i)
        if (m.at(i, j)) r = std::max(r, std::hypot(g.cx(i), g.cy(j)));
    return r;
  };
  const double tol = std::sqrt(2.0) * g.h;
  EXPECT_NEAR(reach(cam::BoundaryTips(disc, 0, cam::Containment::kInside, 3)), 7, tol);
  EXPECT_NEAR(reach(cam::BoundaryTips(disc, 0, cam::Containment::kOutside, 3)), 13, tol);
  EXPECT_NEAR(reach(cam::BoundaryTips(disc, 2, cam::Containment::kCenter, 3)), 12, tol);
  EXPECT_NEAR(reach(cam::BoundaryTips(disc, -2, cam::Containment::kOutside, 3)), 11, tol);
}

TEST(Ops2d, TabsStandAtTheirTopForTheirWidthPlusTheToolAlongEachLoop) {
  // A circle of radius 20 at z = 0 (a closed run, last point = first), 4 tabs of 4 mm with a
  // 6 mm tool: 4 × (4 + 6) = 40 mm of the 125.66 mm loop at the tab's top.
  std::vector<cam::Run> runs(2);
  for (int l = 0; l < 2; ++l) {
    for (int k = 0; k <= 720; ++k) {
      const double a = 2 * M_PI * k / 720;
      runs[static_cast<size_t>(l)].pts.emplace_back(20 * std::cos(a), 20 * std::sin(a), l == 0 ? 0.0 : 5.0);
    }
    runs[static_cast<size_t>(l)].closed = true;
  }
  cam::TabParams tp;
  tp.count = 4;
  tp.widthMm = 4;
  tp.topZ = 1.5;
  tp.toolRadiusMm = 3;
  const auto centres = cam::AddTabs(runs, tp);
  ASSERT_EQ(centres.size(), 4u);
  double atTop = 0;
  const auto& p = runs[0].pts;
  for (size_t k = 1; k < p.size(); ++k) {
    const double seg = (p[k].head<2>() - p[k - 1].head<2>()).norm();
    if (p[k].z() == 1.5 && p[k - 1].z() == 1.5) atTop += seg;
    // Every change of height is a vertical step.
    if (p[k].z() != p[k - 1].z()) {
      EXPECT_LT(seg, 1e-9);
    }
  }
  // The chords of the polygon are 0.17 mm: the length along them within 0.01 mm of the arcs'.
  EXPECT_NEAR(atTop, 40 * (720 * std::sin(M_PI / 720) / M_PI), 0.01);
  // The loop above the tab's top is left alone.
  for (const auto& q : runs[1].pts) EXPECT_EQ(q.z(), 5.0);
}

TEST(Ops2d, DrillProgramWritesOneCycleAHoleNearestNext) {
  cam::DrillParams dp;
  dp.kind = cam::DrillKind::kPeck;
  dp.safeZ = 20;
  dp.retractZ = 12;
  dp.peckMm = 2;
  dp.feedMmPerMin = 150;
  const std::vector<Eigen::Vector3d> holes = {{0, 0, -1}, {50, 0, -1}, {10, 0, -1}};
  auto tp = cam::DrillProgram(holes, dp);
  ASSERT_TRUE(tp.ok()) << tp.status().ToString();
  std::vector<double> xs;
  for (const auto& m : tp->moves())
    if (const auto* d = std::get_if<toolpath::Drill>(&m)) {
      xs.push_back(d->x);
      EXPECT_EQ(d->cycle, toolpath::DrillCycle::kPeck);
      EXPECT_EQ(d->bottomZ, -1);
      EXPECT_EQ(d->retractZ, 12);
      EXPECT_EQ(d->peckMm, 2);
    }
  EXPECT_EQ(xs, (std::vector<double>{0, 10, 50}));
  // Bad parameters are errors, not programs.
  dp.retractZ = -5;
  EXPECT_FALSE(cam::DrillProgram(holes, dp).ok());
  EXPECT_FALSE(cam::DrillProgram({}, cam::DrillParams{}).ok());
}

}  // namespace

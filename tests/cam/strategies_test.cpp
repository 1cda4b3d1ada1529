// Tool-path strategies against analytic references: the scallop a raster leaves on flat and
// inclined planes (the ball-scallop formula), constant scallop under its target up to 80°,
// climb/conventional directions, waterline contours at the tool radius from pocket walls with
// floors found and cleared, roughing that never cuts into its allowance and never plunges into
// material, pencil paths along a V-groove, and linking retracts that clear the stock.
#include <gtest/gtest.h>

#include <cmath>

#include "../test_meshes.h"
#include "cam/simulate.h"
#include "cam/strategies.h"
#include "cam/verify.h"
#include "gbuf/csg.h"
#include "gbuf/csg_io.h"
#include "gbuf/rasterize.h"

namespace {

using cam::Profile;

gbuf::GBuffer Render(const gbuf::Mesh& m, const gbuf::Grid& g) {
  gbuf::GBuffer b = gbuf::GBuffer::Empty(g);
  gbuf::RenderMeshInto(m, b);
  return b;
}

gbuf::GBuffer RenderToml(const std::string& text, const gbuf::Grid& g) {
  auto t = gbuf::ParseCsgToml(text, "test.toml");
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  gbuf::GBuffer b = gbuf::RenderCsg(*t, g);
  EXPECT_TRUE(gbuf::RenderCsgConservativeMaxInto(*t, b));
  return b;
}

toolpath::Toolpath Link(std::vector<cam::Run> runs, const cam::ClSampler& cl, const Profile& prof, double safeZ,
                   const gbuf::Raster<double>* stock = nullptr, cam::LinkStats* st = nullptr) {
  cam::LinkParams lp;
  lp.safeZ = safeZ;
  lp.profile = prof;
  lp.stock = stock;
  lp.arcs.tolMm = 0;
  auto tp = cam::LinkRuns(std::move(runs), cl, lp, st);
  EXPECT_TRUE(tp.ok()) << tp.status().ToString();
  return tp.ok() ? std::move(tp).value() : toolpath::Toolpath{};
}

// Exact CL of a ball of radius r on the plane z = m·y: the centre r from the plane, the tip r
// below it. The CL is linear, so a chord between CL points never cuts (the ends bound it).
class BallOnPlane final : public cam::ClSampler {
 public:
  BallOnPlane(double r, double m) : r_(r), m_(m) {}
  double At(double, double y) const override { return m_ * y + r_ * std::sqrt(1 + m_ * m_) - r_; }
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override {
    return std::max({0.0, At(a.x(), a.y()) - a.z(), At(b.x(), b.y()) - b.z()});
  }

 private:
  double r_, m_;
};

// Largest normal scallop of a raster finish (passes along X) of the plane z = tan(α)·y with a
// ball of radius r, measured on a fine stock over a window in the middle.
struct ScallopRun {
  double measuredNormal = 0;
  double stepUsed = 0;
};
ScallopRun MeasureScallop(double slopeDeg, double r, double stepover, double scallopTarget) {
  const double m = std::tan(slopeDeg * M_PI / 180);
  const double L = 12;
  const gbuf::Mesh plane = testmesh::Plane(-L, -L, L, L, 0, 0, m);
  const gbuf::Grid g = gbuf::Grid::Covering(-L, -L, L, L, 0.1, r + 0.2);
  gbuf::GBuffer gb = Render(plane, g);
  const BallOnPlane cl(r, m);
  const gbuf::Raster<double> slope = cam::SlopeDegrees(gb);
  cam::RasterParams rp;
  rp.region = {-6, -6, 6, 6};
  rp.stepoverMm = stepover;
  rp.sampling.pitchMm = 0.1;
  rp.sampling.minPitchMm = 0.0125;
  if (scallopTarget > 0) {
    rp.scallopMm = scallopTarget;
    rp.scallopRadiusMm = r;
    rp.slope = &slope;
  }
  cam::RasterStats rs;
  auto runs = cam::RasterPasses(cl, rp, &rs);
  EXPECT_TRUE(runs.ok());
  const toolpath::Toolpath tp = Link(std::move(*runs), cl, Profile::Ball(r), 6 * m + 20);
  // Fine stock over a 2 × 2 mm window: machined height minus the plane, vertical → normal.
  const gbuf::Grid w = gbuf::Grid::Covering(-1, -1, 1, 1, 0.005);
  gbuf::Raster<double> stock = cam::BoxStock(w, -1, -1, 1, 1, 6 * m + 10);
  cam::SweepToolpath(stock, tp, Profile::Ball(r));
  // Scallop: the cusps' height above the valleys the passes cut.
  double hi = -1e9, lo = 1e9;
  for (int j = 0; j < w.ny; ++j)
    for (int i = 0; i < w.nx; ++i) {
      const double d = stock.at(i, j) - m * w.cy(j);
      hi = std::max(hi, d), lo = std::min(lo, d);
    }
  return {(hi - lo) * std::cos(slopeDeg * M_PI / 180), rs.maxStepMm};
}

TEST(Strategies, RasterScallopOnFlatAnd45DegreeFacesMatchesTheFormula) {
  // Formula: h = r − √(r² − (s / (2 cos α))²), normal to the face. Measured on a 5 µm stock: the
  // cusp's flanks rise at ≤ s/(2r)/cos α there, so sampling loses < 0.0025·0.25 mm: under 2%.
  for (double slope : {0.0, 45.0}) {
    const double r = 3, s = 1.0;
    const ScallopRun m = MeasureScallop(slope, r, s, 0);
    const double formula = cam::ScallopHeight(r, m.stepUsed, slope);
    EXPECT_NEAR(m.measuredNormal, formula, 0.1 * formula) << "slope " << slope;
    EXPECT_NEAR(m.measuredNormal, formula, 0.02 * formula) << "slope " << slope;
  }
}

TEST(Strategies, ConstantScallopStaysUnderTargetOnFacesUpTo80Degrees) {
  const double r = 3, target = 0.01;
  for (double slope : {0.0, 30.0, 60.0, 80.0}) {
    const ScallopRun m = MeasureScallop(slope, r, 2.0, target);
    // Under the target (1e-6 of rounding), and not wastefully far under it: the step adapts.
    EXPECT_LE(m.measuredNormal, target + 1e-6) << "slope " << slope;
    EXPECT_GE(m.measuredNormal, 0.8 * target) << "slope " << slope;
    // The steps aim at 90% of the target.
    EXPECT_NEAR(m.stepUsed, cam::ScallopStep(r, 0.9 * target, slope), 1e-9 + 1e-6 * m.stepUsed) << "slope " << slope;
  }
}

TEST(Strategies, OneWayRasterTravelsInTheClimbOrConventionalDirection) {
  const gbuf::Mesh plane = testmesh::Plane(0, 0, 20, 20, 1, 0, 0);
  const gbuf::Grid g = gbuf::Grid::Covering(0, 0, 20, 20, 0.2, 3);
  const gbuf::GBuffer gb = Render(plane, g);
  const cam::DepthBufferSampler cl(gb.depth, Profile::Ball(2), -10);
  for (double angle : {0.0, 90.0, 30.0})
    for (bool climb : {true, false}) {
      cam::RasterParams rp;
      rp.region = {2, 2, 18, 18};
      rp.angleDeg = angle;
      rp.stepoverMm = 2;
      rp.zigzag = false;
      rp.climb = climb;
      auto runs = cam::RasterPasses(cl, rp);
      ASSERT_TRUE(runs.ok());
      ASSERT_GE(runs->size(), 5u);
      // Passes progress toward +n (left of the pass direction d); climb (clockwise spindle)
      // keeps the uncut side, +n, on the right of travel: travel = −d.
      const Eigen::Vector2d d(std::cos(angle * M_PI / 180), std::sin(angle * M_PI / 180));
      for (const cam::Run& run : *runs) {
        EXPECT_FALSE(run.reversible);
        const Eigen::Vector2d t = (run.pts.back() - run.pts.front()).head<2>().normalized();
        EXPECT_NEAR(t.dot(d), climb ? -1 : 1, 1e-9) << angle;
        for (const auto& q : run.pts) {
          EXPECT_GE(q.x(), 2 - 1e-9);
          EXPECT_LE(q.x(), 18 + 1e-9);
        }
      }
    }
}

const char* kPocket = R"([part]
csg = { difference = [ { box = [40, 30, 12] }, { box = [20, 14, 7], translate = [8, 8, 6] } ] }
)";

TEST(Strategies, WaterlineFollowsPocketWallsAtTheToolRadiusAndClearsTheFloors) {
  const gbuf::Grid g = gbuf::Grid::Covering(0, 0, 40, 30, 0.1, 3);
  const gbuf::GBuffer gb = RenderToml(kPocket, g);
  const double R = 1;
  const cam::DepthBufferSampler cl(gb.depthHi, Profile::Flat(R).Dilate(0.1 * std::sqrt(0.5) + 1e-6), 0);
  const gbuf::Raster<double> map = cam::ClMap(cl, g);
  cam::WaterlineParams wp;
  wp.region = {-2, -2, 42, 32};
  wp.topZ = 12;
  wp.bottomZ = 0;  // the plate's bottom (the floor around the part: no flat level there)
  wp.stepdownMm = 1.5;
  wp.floorStepoverMm = 1.2;
  wp.chordTolMm = 0.002;
  cam::WaterlineStats ws;
  auto runs = cam::Waterline(cl, map, wp, &ws);
  ASSERT_TRUE(runs.ok()) << runs.status().ToString();
  EXPECT_EQ(ws.unresolved, 0);
  // Flat levels: the pocket floor (z = 6) and the top (z = 12).
  EXPECT_EQ(ws.flatLevels, 2);
  int wallPoints = 0, floorRuns = 0;
  for (const cam::Run& r : *runs) {
    for (const auto& q : r.pts) {
      // Safe: the tip stands at or above the certified CL (which is above the exact one).
      EXPECT_LE(cl.At(q.x(), q.y()), q.z() + 0.002 + 1e-9);
      // Inside the pocket at a level below its rim, contour points touch a wall: the tool's
      // axis is R away, plus what the certified model adds: the wall's cell as a column at its
      // centre (≤ h/2 beyond the wall), the tool widened by h·√½ (0.0707), and the refinement
      // step (0.1/128).
      if (r.kind == "contour" && q.z() < 11.9 && q.z() > 6.01 && q.x() > 8 && q.x() < 28 && q.y() > 8 && q.y() < 22) {
        const double d = std::min({q.x() - 8, 28 - q.x(), q.y() - 8, 22 - q.y()});
        EXPECT_GE(d, R - 1e-9);
        EXPECT_LE(d, R + 0.05 + 0.0707 + 0.1 / 128 + 1e-6) << q.transpose();
        ++wallPoints;
      }
    }
    if (r.kind == "floor" && std::abs(r.pts.front().z() - 6) < 1e-3) ++floorRuns;
  }
  EXPECT_GT(wallPoints, 100);
  EXPECT_GE(floorRuns, 3);  // rings 1.2 mm apart across a 12 mm-wide free floor
}

TEST(Strategies, RoughingLeavesTheAllowanceAndNeverPlungesIntoMaterial) {
  const char* boss = R"([part]
csg = { union = [ { box = [40, 30, 4] }, { cylinder = { h = 10, r = 6 }, translate = [20, 15, 0] } ] }
)";
  const gbuf::Grid g = gbuf::Grid::Covering(0, 0, 40, 30, 0.2, 4);
  const gbuf::GBuffer gb = RenderToml(boss, g);
  const double R = 3, radial = 0.5, axial = 0.3;
  const cam::DepthBufferSampler base(gb.depthHi, Profile::Flat(R).Dilate(radial + 0.2 * std::sqrt(0.5) + 1e-6), 0);
  const cam::LiftedSampler cl(base, -axial);
  const gbuf::Raster<double> map = cam::ClMap(cl, g);
  const gbuf::Grid sg = gbuf::Grid::Covering(0, 0, 40, 30, 0.1);
  gbuf::Raster<double> stock = cam::BoxStock(sg, 0, 0, 40, 30, 11);
  cam::RoughingParams rp;
  rp.region = {0, 0, 40, 30};
  rp.topZ = 11;
  rp.bottomZ = 0;
  rp.stepdownMm = 2.5;
  rp.stepoverMm = 2.4;
  rp.toolRadiusMm = R;
  rp.stock = &stock;
  cam::RoughingStats rs;
  auto runs = cam::Roughing(cl, map, rp, &rs);
  ASSERT_TRUE(runs.ok()) << runs.status().ToString();
  EXPECT_GE(rs.levels, 3);
  EXPECT_GE(rs.helixEntries, 1);
  EXPECT_EQ(rs.plungeEntries + rs.helixEntries + rs.rampEntries, rs.entries);
  const toolpath::Toolpath tp = Link(std::move(*runs), cl, Profile::Flat(R), 20, &stock);
  const gbuf::Raster<double> part = std::move(gbuf::RenderCsg(*gbuf::ParseCsgToml(boss, "b.toml"), sg).depth);
  gbuf::Raster<double> s = stock.Clone();
  cam::ToolTable tt;
  tt.fallback = cam::MakeFlat(2 * R);
  auto sim = cam::Simulate(s, tp, tt, {});
  ASSERT_TRUE(sim.ok());
  EXPECT_TRUE(sim->collisions.empty());
  // Never closer than the allowance: the machined surface stays ≥ part + axial on top faces
  // (1e-6 of rounding) and every pixel stays ≥ part.
  double minAbove = 1e9, floorLeft = 0;
  for (int j = 0; j < sg.ny; ++j)
    for (int i = 0; i < sg.nx; ++i) {
      const double d = s.at(i, j) - part.at(i, j);
      minAbove = std::min(minAbove, d);
      // The plate's top away from the boss and the edges: cleared to the axial allowance
      // (the last level sits at the lowest CL, 4 + 0.3).
      const double r = std::hypot(sg.cx(i) - 20, sg.cy(j) - 15);
      if (r > 6 + radial + 2 * R && sg.cx(i) > 4 && sg.cx(i) < 36 && sg.cy(j) > 4 && sg.cy(j) < 26) floorLeft = std::max(floorLeft, d);
    }
  EXPECT_GE(minAbove, axial - 1e-6);
  EXPECT_NEAR(floorLeft, axial, 1e-6);
  // No straight plunge into material: every downward vertical feed removes (almost) nothing —
  // under 0.5 mm³, what the half-millimetre entry margin above a cleared level may still find.
  std::vector<toolpath::Point3> before(tp.size());
  toolpath::Point3 at = tp.start();
  for (size_t k = 0; k < tp.size(); ++k) before[k] = at, at = toolpath::EndOf(tp.moves()[k], at);
  int verticals = 0;
  for (const cam::MoveLoad& ml : sim->moves) {
    const auto* f = std::get_if<toolpath::Feed>(&tp.moves()[static_cast<size_t>(ml.move)]);
    const toolpath::Point3& a = before[static_cast<size_t>(ml.move)];
    if (!f || f->to.z >= a.z || f->to.x != a.x || f->to.y != a.y) continue;
    ++verticals;
    EXPECT_LT(ml.removedMm3, 0.5) << "vertical feed " << ml.move << " to z " << f->to.z;
  }
  EXPECT_GT(verticals, 0);
}

TEST(Strategies, PencilRunsAlongTheCreaseOfAVGroove) {
  // Two planes at ±30° meeting along x = 20 (a V-groove at z = 0): a 2 mm ball touches both
  // walls at once above the groove line, at z = r/cos(30°) − r.
  gbuf::Mesh m = testmesh::Plane(0, 0, 20, 30, 20 * std::tan(M_PI / 6), -std::tan(M_PI / 6), 0);
  m = testmesh::Concat(m, testmesh::Plane(20, 0, 40, 30, -20 * std::tan(M_PI / 6), std::tan(M_PI / 6), 0));
  const gbuf::Grid g = gbuf::Grid::Covering(0, 0, 40, 30, 0.1, 2.5);
  const gbuf::GBuffer gb = Render(m, g);
  const double r = 2;
  const cam::DepthBufferSampler cl(gb.depth, Profile::Ball(r), -10);
  const gbuf::Raster<double> map = cam::ClMap(cl, g);
  cam::PencilParams pp;
  pp.region = {3, 3, 37, 27};
  pp.minKinkDeg = 20;
  cam::PencilStats ps;
  auto runs = cam::Pencil(cl, map, pp, &ps);
  ASSERT_TRUE(runs.ok());
  ASSERT_GE(runs->size(), 1u);
  double len = 0;
  const double zExact = r / std::cos(M_PI / 6) - r;
  for (const cam::Run& run : *runs)
    for (size_t k = 0; k < run.pts.size(); ++k) {
      const auto& q = run.pts[k];
      // On the groove line to half a pixel (crease pixels are pixel centres), at the exact CL
      // there: on the wall the ball touches, tan 30°·|x − 20| above the two-contact height
      // (point-sampled depth of planes: exact to 1e-9 where the contact is a sampled point,
      // below by at most the slope times half a pixel elsewhere).
      EXPECT_NEAR(q.x(), 20, 0.05 + 1e-9);
      const double zcl = zExact + std::tan(M_PI / 6) * std::abs(q.x() - 20);
      EXPECT_LE(q.z(), zcl + 1e-9);
      EXPECT_GE(q.z(), zcl - std::tan(M_PI / 6) * 0.05 - 1e-9);
      if (k > 0) len += (q - run.pts[k - 1]).norm();
    }
  EXPECT_GT(len, 20);  // most of the 24 mm of groove inside the region
}

TEST(Linking, RetractsClearTheStockAndStayDownWhereTheMoveIsClear) {
  const gbuf::Mesh plane = testmesh::Plane(0, 0, 40, 20, 0, 0, 0);
  const gbuf::Grid g = gbuf::Grid::Covering(0, 0, 40, 20, 0.2, 3);
  const gbuf::GBuffer gb = Render(plane, g);
  const cam::DepthBufferSampler cl(gb.depth, Profile::Flat(2), -10);
  // Stock: flat at z = 1, with a 5 mm-high ridge at 18 < x < 22.
  const gbuf::Grid sg = gbuf::Grid::Covering(0, 0, 40, 20, 0.2);
  gbuf::Raster<double> stock(sg, 1.0);
  for (int j = 0; j < sg.ny; ++j)
    for (int i = 0; i < sg.nx; ++i)
      if (sg.cx(i) > 18 && sg.cx(i) < 22) stock.at(i, j) = 5;
  auto run = [](double x0, double x1, double y) {
    cam::Run r;
    r.pts = {{x0, y, 1}, {x1, y, 1}};
    return r;
  };
  cam::LinkStats st;
  // Runs 1 → 2 across open stock (stay down), 2 → 3 across the ridge (retract).
  const toolpath::Toolpath tp = Link({run(2, 10, 5), run(10, 14, 8), run(30, 38, 8)}, cl, Profile::Flat(2), 30, &stock, &st);
  EXPECT_EQ(st.stayDown, 1);
  EXPECT_EQ(st.retracts, 1);
  double highest = 0;
  bool sawRapidOver = false;
  toolpath::Point3 at = tp.start();
  for (const auto& mv : tp.moves()) {
    if (const auto* r = std::get_if<toolpath::Rapid>(&mv)) {
      if (r->to.x > 14 && r->to.x < 30 + 1e-9 && at.x >= 14 - 1e-9 && r->to.z < 29) {
        sawRapidOver = true;
        highest = std::max(highest, r->to.z);
      }
    }
    at = toolpath::EndOf(mv, at);
  }
  EXPECT_TRUE(sawRapidOver);
  EXPECT_NEAR(highest, 5 + 1, 1e-9);  // the ridge plus the 1 mm retract clearance, not safe Z
}

}  // namespace

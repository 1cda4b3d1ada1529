// Every cutter held against references that share no code with cam's profile functions:
//   * closed forms: each profile on a tilted plane (the conjugate max_ρ g·ρ − t(ρ): bull
//     (R−r)·g + r(√(1+g²)−1), cone g·ρ₀ or g·R − k(R − ρ₀), tapered ball on either side of its
//     join), the flat end and the tapered ball on a sloped edge;
//   * dense sampling (independent_reference.h): the tool solid as points, the part as
//     triangles, for all six profiles on hard meshes, against the oracle, the exact inverse
//     offset and the mesh sampler;
//   * the verification sweep against stamping the nominal tool along each move.
// Then mutants: profiles with a wrong corner arc, a wrong cone slope and a wrong tapered-ball
// join, built from the real ones' segment lists. A mutant is what a wrong formula in
// cam/src/cutter.cpp would give: one wrong cam::Profile that every engine (CL, sampler,
// verification) then uses. The test shows that cam's own checks cannot see it (its CL and its
// verification agree with each other: no gouge), and that the references here reject it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "../test_meshes.h"
#include "cam/cutter.h"
#include "cam/drop_cutter.h"
#include "cam/exact_offset.h"
#include "cam/mesh_sampler.h"
#include "cam/verify.h"
#include "gbuf/mesh_io.h"
#include "independent_reference.h"

// Test-only access to a Profile's segment list, to build mutants from the real segments
// (an explicit instantiation may name a private member; cam's sources stay untouched).
std::vector<cam::ProfileSegment>& SegmentsOf(cam::Profile& p);
template <std::vector<cam::ProfileSegment> cam::Profile::*Member>
struct ProfileSegmentsAccess {
  friend std::vector<cam::ProfileSegment>& SegmentsOf(cam::Profile& p) { return p.*Member; }
};
template struct ProfileSegmentsAccess<&cam::Profile::segs_>;

namespace {

using cam::Profile;
using Kind = cam::ProfileSegment::Kind;

constexpr double kDeg = std::numbers::pi / 180;

// The sanitizer lane (scripts/sanitize.sh sets GBCAM_SANITIZER_LANE) runs the same checks on a
// quarter of the sample points: under ASan the sampled reference costs ten times as much.
int Fewer(int n) { return std::getenv("GBCAM_SANITIZER_LANE") ? std::max(2, n / 4) : n; }

// A tool under test: the same nominal dimensions as cam's Profile and as the reference's Tool.
struct Case {
  std::string name;
  Profile prof;
  ref::Tool tool;
};

std::vector<Case> SixCutters() {
  return {
      {"flat", Profile::Flat(3), ref::Flat(3)},
      {"ball", Profile::Ball(3), ref::Ball(3)},
      {"bull", Profile::Bull(4, 1.25), ref::Bull(4, 1.25)},
      {"vee", Profile::Vee(3, 60, 0), ref::Vee(3, 60, 0)},
      {"vee_tip", Profile::Vee(3, 90, 0.4), ref::Vee(3, 90, 0.4)},
      {"taperball", Profile::TaperBall(3, 10, 1), ref::TaperBall(3, 10, 1)},
  };
}

// Offset of the CL above a plane of slope g under the tip: max over ρ ≤ R of g·ρ − t(ρ),
// solved on paper per tool (the tangency t'(ρ) = g, or the rim).
double PlaneOffset(const ref::Tool& t, double g) {
  const double R = t.radius;
  switch (t.kind) {
    case ref::Tool::Kind::kFlat: return g * R;
    case ref::Tool::Kind::kBall: return t.ball * (std::sqrt(1 + g * g) - 1);
    case ref::Tool::Kind::kBull: return (R - t.corner) * g + t.corner * (std::sqrt(1 + g * g) - 1);
    case ref::Tool::Kind::kVee:
      // The cone (rise k per mm) is steeper than the plane: contact at the flat tip's rim;
      // otherwise at the tool's rim, where the cone has risen k (R − ρ₀).
      return g <= t.coneRise ? g * t.tipFlat : g * R - t.coneRise * (R - t.tipFlat);
    case ref::Tool::Kind::kTaperBall: {
      // Tapered ball of half-angle α: the ball takes slopes up to cot α; beyond, the rim.
      if (g <= t.coneRise) return t.ball * (std::sqrt(1 + g * g) - 1);
      const double a = std::atan(1 / t.coneRise);  // the half-angle back from the rise
      const double tR = t.ball * (1 - std::sin(a)) + t.coneRise * (R - t.ball * std::cos(a));
      return g * R - tR;
    }
  }
  return NAN;
}

// A wide plane z = g·x, so the tool at (px, py) near the origin sees only its facets.
gbuf::Mesh TiltedPlane(double g) { return testmesh::Plane(-40, -40, 40, 40, 0, g, 0); }

// Mutants, as a wrong formula in Profile's factories would build them.
Profile BullWrongCorner(double R, double r, double factor) {
  // The corner arc of a corner radius off by `factor` (the profile Bull(R, factor·r) builds).
  Profile p = Profile::Bull(R, r);
  auto& s = SegmentsOf(p);
  const double rr = factor * r;
  s[0].rho1 = R - rr;
  s[1].rho0 = s[1].rc = R - rr;
  s[1].tc = s[1].r = rr;
  return p;
}
Profile BullLiftedArc(double R, double r, double lift) {
  // The corner arc's centre height off: a step of `lift` where the arc meets the flat.
  Profile p = Profile::Bull(R, r);
  SegmentsOf(p)[1].tc += lift;
  return p;
}
Profile VeeWrongSlope(double R, double angleDeg, double tip, bool tangentForCotangent, double factor = 1) {
  // The cone's rise per mm: tan(half) written for cot(half), or a slope off by `factor`.
  Profile p = Profile::Vee(R, angleDeg, tip);
  auto& s = SegmentsOf(p).back();
  s.slope = tangentForCotangent ? std::tan(0.5 * angleDeg * kDeg) : s.slope * factor;
  return p;
}
Profile TaperBallSwappedJoin(double R, double halfDeg, double rb) {
  // The join with sin and cos swapped: ρj = rb·sin α, the cone starting at rb(1 − cos α).
  Profile p = Profile::TaperBall(R, halfDeg, rb);
  auto& s = SegmentsOf(p);
  const double a = halfDeg * kDeg;
  s[0].rho1 = s[1].rho0 = rb * std::sin(a);
  s[1].t0 = rb * (1 - std::cos(a));
  return p;
}
Profile TaperBallShiftedCone(double R, double halfDeg, double rb, double shift) {
  // The cone's height at the join off by `shift`: a step between ball and cone.
  Profile p = Profile::TaperBall(R, halfDeg, rb);
  SegmentsOf(p)[1].t0 += shift;
  return p;
}

// |cam − closed form| on the plane for several slopes, worst case; via the oracle.
double PlaneError(const Profile& prof, const ref::Tool& tool, double* worstSlope = nullptr) {
  double worst = 0;
  for (double g : {0.0, 0.2, 0.5, 0.9, 1.0, 1.3, 2.0, 3.5, 6.0}) {
    const gbuf::Mesh m = TiltedPlane(g);
    const cam::DropCutterOracle oracle(m, prof);
    for (double px : {-1.3, 0.0, 2.7}) {
      const double want = g * px + PlaneOffset(tool, g);
      const double got = oracle.At(px, 0.4, -1e9).z;
      if (std::abs(got - want) > worst) {
        worst = std::abs(got - want);
        if (worstSlope) *worstSlope = g;
      }
    }
  }
  return worst;
}

}  // namespace

// The reference itself, first: sampled drop-cutter against the closed forms on planes. It is a
// lower bound by construction and must come within the sampling's loss: rings of R/160 and 720
// spokes refined twice by ten around the best sample put a sample within R/32000 of a smooth
// contact, which then loses at most curvature·(R/32000)²/2 < 1e-7 mm (curvature ≤ 56/mm: the
// 1.25 mm corner at slope 4); 1e-6 leaves room for the rounding of 1e4 evaluations.
TEST(IndependentCutter, SampledReferenceMatchesTheClosedFormsOnPlanes) {
  for (const Case& c : SixCutters()) {
    for (double g : {0.0, 0.5, 1.0, 2.0, 4.0}) {
      const gbuf::Mesh m = TiltedPlane(g);
      const ref::Part part(m, 1.0);
      const double want = g * 0.3 + PlaneOffset(c.tool, g);
      const double got = ref::DropCutter(c.tool, part, 0.3, -0.2, -1e9);
      EXPECT_LE(got, want + 1e-9) << c.name << " g=" << g << ": the sampled contact is a lower bound";
      EXPECT_NEAR(got, want, 1e-6) << c.name << " g=" << g;
    }
  }
}

// Each cam profile, through the oracle and the exact inverse offset, on the closed forms.
// Tolerance 1e-9: both evaluate closed forms (rounding only) on coordinates under 50 mm.
TEST(IndependentCutter, EveryProfileOnATiltedPlaneMatchesItsClosedForm) {
  for (const Case& c : SixCutters()) {
    double g = 0;
    EXPECT_LT(PlaneError(c.prof, c.tool, &g), 1e-9) << c.name << " worst at slope " << g;
    // The exact inverse offset on a grid over the same plane.
    for (double slope : {0.3, 1.0, 2.5}) {
      const gbuf::Mesh m = TiltedPlane(slope);
      const gbuf::Grid grid = gbuf::Grid::Covering(-2, -2, 2, 2, 0.37);
      const gbuf::Raster<double> cl = cam::InverseOffsetExact(m, c.prof, grid, -1e9);
      for (int j = 0; j < grid.ny; j += 3)
        for (int i = 0; i < grid.nx; i += 3) {
          const double x = grid.x0 + (i + 0.5) * grid.h;
          EXPECT_NEAR(cl.at(i, j), slope * x + PlaneOffset(c.tool, slope), 1e-9) << c.name << " g=" << slope;
        }
    }
  }
}

// Edges: a ridge z = k·y along the Y axis, the only contact for a tool standing off it at
// x = d > 0 (the triangle behind it falls away steeply). Flat end: the edge's highest point
// inside the disc, k·√(R² − d²). Tapered ball on its ball part: the ball's centre at distance
// rb from the line, c = √((rb² − d²)(1 + k²)) above the origin, tip c − rb.
TEST(IndependentCutter, FlatAndTaperBallOnASlopedEdgeMatchTheirClosedForms) {
  const double k = 0.4, L = 20;
  gbuf::Mesh m;
  testmesh::AddTri(m, {0, -L, -k * L}, {0, L, k * L}, {-3, 0, -60});
  for (double d : {0.1, 0.5, 0.9, 1.7}) {
    const double want = k * std::sqrt(9 - d * d);
    EXPECT_NEAR(cam::DropCutterOracle(m, Profile::Flat(3)).At(d, 0, -1e9).z, want, 1e-9) << "flat d=" << d;
    // The rim crossing is one of the reference's special points: exact up to rounding.
    EXPECT_NEAR(ref::DropCutter(ref::Flat(3), ref::Part(m, 1.0), d, 0, -1e9), want, 1e-9) << "reference flat d=" << d;
  }
  const double rb = 1, half = 10;
  for (double d : {0.05, 0.3, 0.6}) {
    const double c = std::sqrt((rb * rb - d * d) * (1 + k * k));
    // Valid while the contact (the foot of the centre's perpendicular on the line) is on the
    // ball: its radius from the axis under the join ρj = rb·cos α.
    const double yFoot = k * c / (1 + k * k);
    ASSERT_LT(std::hypot(d, yFoot), rb * std::cos(half * kDeg)) << "the case stays on the ball";
    const double want = c - rb;
    EXPECT_NEAR(cam::DropCutterOracle(m, Profile::TaperBall(3, half, rb)).At(d, 0, -1e9).z, want, 1e-9) << d;
    EXPECT_NEAR(ref::DropCutter(ref::TaperBall(3, half, rb), ref::Part(m, 1.0), d, 0, -1e9), want, 1e-6) << d;
  }
}

namespace {

// Hard parts: a terrain with creases, steep walls and needles; a closed box with a sphere on
// it (vertical walls, convex edges and vertices, the hidden side); the gearwheel (npm
// stl-models: thin teeth, small facets, many near-vertical walls).
std::vector<std::pair<std::string, gbuf::Mesh>> HardParts() {
  std::vector<std::pair<std::string, gbuf::Mesh>> parts;
  parts.emplace_back("terrain", testmesh::HeightField(-8, -8, 8, 8, 18, [](double x, double y) {
                       return 1.5 * std::sin(0.9 * x) * std::cos(0.7 * y) + (std::abs(x - y) < 1.5 ? 2.0 : 0.0) +
                              0.3 * std::floor(y);
                     }));
  parts.emplace_back("box_sphere",
                     testmesh::Concat(testmesh::Box({-6, -4, -3}, {5, 4, 0}), testmesh::Sphere({1, 0, 0}, 2.5, 9, 14)));
  auto gear = gbuf::ReadMesh(GBCAM_STL_MODELS_DIR "/objects/gearwheel.bin.stl");
  if (gear.ok()) parts.emplace_back("gearwheel", std::move(gear->mesh));
  return parts;
}

struct Agreement {
  double below = 0;  // most the engine is below the reference (must be ~0: a gouge otherwise)
  double above = 0;  // most it is above (the reference's sampling loss, or a real error)
};

}  // namespace

// All six profiles on the hard parts: the oracle, the exact inverse offset and the mesh sampler
// against sampled drop-cutter. The reference is a lower bound, so "below" allows rounding only
// (1e-9); "above" allows the sampling's loss, 1e-6 mm: facet contacts as in the plane test
// (< 1e-7); along an edge the kinks of the height (closest approach, kink radii, rim) are
// sampled exactly, and between them 600 samples of the piece in reach refined twice by ten put
// one within 2R/60000 = 1e-4 mm of a smooth maximum, a loss under curvature·(5e-5)²/2 < 1e-7.
// The measured worst is printed.
TEST(IndependentCutter, DenseSamplingAgreesWithEveryEngineForAllSixProfiles) {
  ASSERT_TRUE(gbuf::ReadMesh(GBCAM_STL_MODELS_DIR "/objects/gearwheel.bin.stl").ok()) << "npm stl-models missing";
  std::mt19937_64 rng(25);
  for (const auto& [partName, mesh] : HardParts()) {
    const gbuf::Bbox3 b = mesh.Bounds();
    const double floorZ = b.min.z() - 5;
    for (const Case& c : SixCutters()) {
      const ref::Part part(mesh, c.tool.radius / 3);
      const cam::DropCutterOracle oracle(mesh, c.prof);
      const cam::MeshSampler sampler(mesh, c.prof, floorZ);
      // The exact offset on a coarse grid over the part; its samples are checked at a subset.
      const double pitch = std::max(b.max.x() - b.min.x(), b.max.y() - b.min.y()) / 23;
      const gbuf::Grid grid = gbuf::Grid::Covering(b.min.x(), b.min.y(), b.max.x(), b.max.y(), pitch);
      const gbuf::Raster<double> exact = cam::InverseOffsetExact(mesh, c.prof, grid, floorZ);
      Agreement agree;
      std::uniform_int_distribution<int> ui(0, grid.nx - 1), uj(0, grid.ny - 1);
      const int points = Fewer(partName == "gearwheel" ? 12 : 24);
      for (int n = 0; n < points; ++n) {
        const int i = ui(rng), j = uj(rng);
        const double x = grid.x0 + (i + 0.5) * grid.h, y = grid.y0 + (j + 0.5) * grid.h;
        const double want = ref::DropCutter(c.tool, part, x, y, floorZ);
        for (double got : {oracle.At(x, y, floorZ).z, exact.at(i, j), sampler.At(x, y)}) {
          agree.below = std::max(agree.below, want - got);
          agree.above = std::max(agree.above, got - want);
        }
      }
      EXPECT_LE(agree.below, 1e-9) << partName << " " << c.name << ": an engine below a real contact (a gouge)";
      EXPECT_LE(agree.above, 1e-6) << partName << " " << c.name;
      std::printf("[ independent ] %-10s %-9s engines vs sampled reference: below %.2e, above %.2e mm\n",
                  partName.c_str(), c.name.c_str(), agree.below, agree.above);
    }
  }
}

namespace {

// cam's sweep of a path over a box stock against stamping the nominal tool along each move.
// Returns the most cam is above the stamps (the stamps are real tool positions: cam may not be
// above them) and below them (stamping's loss).
Agreement SweepAgreement(const Profile& prof, const ref::Tool& tool, const toolpath::Toolpath& tp,
                         const gbuf::Grid& grid, double top) {
  gbuf::Raster<double> stock = cam::BoxStock(grid, -1e9, -1e9, 1e9, 1e9, top);
  cam::SweepToolpath(stock, tp, prof);
  const std::vector<toolpath::Point3> pos = tp.Positions();
  Agreement a;
  for (int j = 0; j < grid.ny; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      const double x = grid.x0 + (i + 0.5) * grid.h, y = grid.y0 + (j + 0.5) * grid.h;
      double want = top;
      toolpath::Point3 from = tp.start();
      for (size_t k = 0; k < tp.size(); ++k) {
        const Eigen::Vector3d p0(from.x, from.y, from.z), p1(pos[k].x, pos[k].y, pos[k].z);
        want = std::min(want, ref::SweptLowest(tool, p0, p1, x, y, 4000));
        from = pos[k];
      }
      a.above = std::max(a.above, stock.at(i, j) - want);
      a.below = std::max(a.below, want - stock.at(i, j));
    }
  return a;
}

// A zig-zag with a ramp, a diagonal plunge and a helix-like descent in straight pieces.
toolpath::Toolpath SweepPath() {
  toolpath::Toolpath tp({-6, -5, 5});
  tp.Add(toolpath::Feed{{-6, -5, -0.5}, 500});
  tp.Add(toolpath::Feed{{5, -4, -1.5}, 500});
  tp.Add(toolpath::Feed{{5.5, -1, -1.5}, 500});
  tp.Add(toolpath::Feed{{-5, 0.5, -2.2}, 500});
  tp.Add(toolpath::Feed{{-1, 4, -0.3}, 500});
  tp.Add(toolpath::Feed{{2.2, 3.1, -2.9}, 500});
  return tp;
}

}  // namespace

// The verification sweep for every profile (bull and vee included) against stamping. The
// stamps are real tool positions, so cam may not be above them (1e-9: rounding). Below them by
// at most the stamping's loss: the kinks of the envelope along the move (closest approach, kink
// radii, rim crossings) are stamped exactly; between them 4000 stamps refined twice by ten put
// one within L/400000 < 3e-5 mm of a smooth minimum, a loss under curvature·(3e-5)²/2 < 1e-7;
// 1e-6 mm. (cam is exact for straight moves: closed forms or golden section to 1e-10 of a move.)
TEST(IndependentCutter, VerificationSweepAgreesWithStampingTheNominalTool) {
  const gbuf::Grid grid = gbuf::Grid::Covering(-9, -8, 9, 8, 0.23);
  for (const Case& c : SixCutters()) {
    const Agreement a = SweepAgreement(c.prof, c.tool, SweepPath(), grid, 0);
    EXPECT_LE(a.above, 1e-9) << c.name << ": the sweep leaves material where the tool passes";
    EXPECT_LE(a.below, 1e-6) << c.name;
    std::printf("[ independent ] sweep %-9s vs stamping: above %.2e, below %.2e mm\n", c.name.c_str(), a.above, a.below);
  }
}

// The mutants. Each is rejected by a reference (closed form, sampled drop-cutter or stamping)
// while the real profile passes the same check.
TEST(IndependentCutter, PlantedFormulaErrorsAreRejected) {
  struct Mutant {
    std::string name;
    Profile prof;
    ref::Tool tool;  // the tool it should have been
  };
  const std::vector<Mutant> mutants = {
      {"bull corner radius 5% large", BullWrongCorner(4, 1.25, 1.05), ref::Bull(4, 1.25)},
      {"bull corner radius 2% small", BullWrongCorner(4, 1.25, 0.98), ref::Bull(4, 1.25)},
      {"bull corner radius 0.1% large", BullWrongCorner(4, 1.25, 1.001), ref::Bull(4, 1.25)},
      {"bull corner arc lifted 0.01 mm", BullLiftedArc(4, 1.25, 0.01), ref::Bull(4, 1.25)},
      {"cone tan(half) for cot(half)", VeeWrongSlope(3, 60, 0, true), ref::Vee(3, 60, 0)},
      {"cone slope 2% steep", VeeWrongSlope(3, 90, 0.4, false, 1.02), ref::Vee(3, 90, 0.4)},
      {"taper ball join sin/cos swapped", TaperBallSwappedJoin(3, 10, 1), ref::TaperBall(3, 10, 1)},
      {"taper ball cone 0.01 mm high", TaperBallShiftedCone(3, 10, 1, 0.01), ref::TaperBall(3, 10, 1)},
  };
  // The gate every real profile passes (the tests above): closed forms within 1e-9, the
  // sampled reference within [−1e-9, 1e-6], stamping within [−1e-6, 1e-9].
  const gbuf::Mesh terrain = HardParts()[0].second;
  const ref::Part part(terrain, 1.0);
  const gbuf::Grid grid = gbuf::Grid::Covering(-9, -8, 9, 8, 0.23);
  for (const Mutant& mu : mutants) {
    SCOPED_TRACE(mu.name);
    const double planeErr = PlaneError(mu.prof, mu.tool);
    Agreement drop;
    const cam::DropCutterOracle oracle(terrain, mu.prof);
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-6, 6);
    for (int n = 0; n < Fewer(16); ++n) {
      const double x = u(rng), y = u(rng);
      const double want = ref::DropCutter(mu.tool, part, x, y, -100);
      const double got = oracle.At(x, y, -100).z;
      drop.below = std::max(drop.below, want - got);
      drop.above = std::max(drop.above, got - want);
    }
    const Agreement sweep = SweepAgreement(mu.prof, mu.tool, SweepPath(), grid, 0);
    const bool rejected = planeErr > 1e-9 || drop.below > 1e-9 || drop.above > 1e-6 || sweep.above > 1e-9 ||
                          sweep.below > 1e-6;
    EXPECT_TRUE(rejected) << "plane error " << planeErr << ", drop below/above " << drop.below << "/" << drop.above
                          << ", sweep above/below " << sweep.above << "/" << sweep.below;
    // Each reference on its own sees it (the closed forms and the sweep in every case; the
    // sampled drop-cutter where the mutant's shape reaches the terrain's contacts).
    EXPECT_GT(planeErr, 1e-6) << "the closed forms see it";
    EXPECT_GT(std::max(sweep.above - 1e-9, sweep.below - 1e-6), 1e-6) << "stamping sees it";
    std::printf("[ independent ] mutant %-32s plane %.2e  drop below %.2e above %.2e  sweep above %.2e below %.2e\n",
                mu.name.c_str(), planeErr, drop.below, drop.above, sweep.above, sweep.below);
  }
}

// Why cam's own checks cannot see such a mutant: its CL and its verification use the same
// profile, so the tool plunged to the mutant's CL and swept with the mutant cuts exactly to the
// part (no gouge in cam's eyes), while the nominal tool at that height goes into the part.
TEST(IndependentCutter, AMutantMovesTheClAndTheVerificationTogether) {
  const double R = 4, r = 1.25;
  const Profile mutant = BullWrongCorner(R, r, 1.1);  // a larger corner: on a slope it sits lower
  const ref::Tool nominal = ref::Bull(R, r);
  const gbuf::Mesh m = TiltedPlane(1.0);
  const ref::Part part(m, 1.0);
  const double px = 0.2, py = 0.1;
  const double cl = cam::DropCutterOracle(m, mutant).At(px, py, -1e9).z;
  toolpath::Toolpath tp({px, py, 20});
  tp.Add(toolpath::Feed{{px, py, cl}, 300});
  const gbuf::Grid grid = gbuf::Grid::Covering(px - R, py - R, px + R, py + R, 0.05);
  gbuf::Raster<double> stock = cam::BoxStock(grid, -1e9, -1e9, 1e9, 1e9, 10);
  cam::SweepToolpath(stock, tp, mutant);
  double camGouge = 0, nominalGouge = 0;
  for (int j = 0; j < grid.ny; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      const double x = grid.x0 + (i + 0.5) * grid.h, y = grid.y0 + (j + 0.5) * grid.h;
      const double surface = part.TopAt(x, y);
      camGouge = std::max(camGouge, surface - stock.at(i, j));
      const double rho = std::hypot(x - px, y - py);
      if (rho <= R) nominalGouge = std::max(nominalGouge, surface - (cl + nominal.Height(rho)));
    }
  EXPECT_LT(camGouge, 1e-9) << "cam's verification, with the same wrong profile, sees no gouge";
  // The closed form: on a 45° plane a corner of 1.1·r lowers the CL by
  // 0.1·r − 0.1·r·(√2 − 1) = 0.1·r·(2 − √2).
  const double expected = 0.1 * r * (2 - std::sqrt(2.0));
  EXPECT_NEAR(nominalGouge, expected, 1e-3) << "the real tool at that CL cuts into the part";
  EXPECT_NEAR(PlaneOffset(nominal, 1.0) - (cl - px), expected, 1e-9) << "the closed form rejects the CL";
}

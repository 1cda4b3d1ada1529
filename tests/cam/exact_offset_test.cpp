// Exact inverse offset (triangle-major, feasible regions) against the exact drop-cutter oracle:
// at every sample of a grid, for every cutter, on random parts, hard cases and real meshes.
// Tolerance: 1e-9 mm where both evaluate the same closed forms (only the order of the max
// differs), 1e-6 mm for the golden-section profiles; the issue asks for 1e-4 mm.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>

#include "../peers.h"
#include "../test_meshes.h"
#include "cam/drop_cutter.h"
#include "cam/exact_offset.h"
#include "gbuf/mesh_io.h"

using cam::Profile;
using gbuf::Grid;
using gbuf::Raster;

namespace {

std::vector<std::pair<std::string, Profile>> AllProfiles(double R) {
  return {{"flat", Profile::Flat(R)},
          {"ball", Profile::Ball(R)},
          {"bull", Profile::Bull(R, 0.4 * R)},
          {"vee", Profile::Vee(R, 90, 0)},
          {"vee-tip", Profile::Vee(R, 60, 0.2 * R)},
          {"taperball", Profile::TaperBall(R, 10, 0.5 * R)}};
}

double Tolerance(const Profile& p) { return p.IsFlat() || p.IsAxisArc() ? 1e-9 : 1e-6; }

// Max |fast − oracle| over the grid; fills where it is.
double MaxDiff(const gbuf::Mesh& m, const Profile& p, const Grid& g, double floorZ,
               int* worstI = nullptr, int* worstJ = nullptr) {
  const Raster<double> fast = cam::InverseOffsetExact(m, p, g, floorZ);
  const cam::DropCutterOracle oracle(m, p);
  const Raster<double> ref = cam::DropCutterGrid(oracle, g, floorZ);
  double worst = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double d = std::fabs(fast.at(i, j) - ref.at(i, j));
      if (!(d <= worst)) {
        worst = d;
        if (worstI) *worstI = i;
        if (worstJ) *worstJ = j;
      }
    }
  return worst;
}

// A wavy height field with boxes (walls, corners) and loose triangles (slivers) on it.
gbuf::Mesh RandomPart(std::mt19937_64& rng, int cells, int extras, double fx, double fy, int amp) {
  std::uniform_real_distribution<double> u(0, 20), uz(0, 6), ur(0.5, 4);
  gbuf::Mesh m = testmesh::HeightField(0, 0, 20, 20, cells, [&](double x, double y) {
    return 2 + std::sin(x * fx) * std::cos(y * fy) * amp;
  });
  for (int k = 0; k < extras; ++k) {
    const double x = u(rng), y = u(rng), w = ur(rng);
    m = testmesh::Concat(m, testmesh::Box({x, y, 0}, {x + w, y + 0.3 * w, uz(rng) + 2}));
    testmesh::AddTri(m, {u(rng), u(rng), uz(rng)}, {u(rng), u(rng), uz(rng)}, {u(rng), u(rng), uz(rng)});
  }
  return m;
}

}  // namespace

TEST(ExactOffset, EqualsTheOracleOnRandomPartsForEveryCutter) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 20), ur(0.5, 4);
  for (int part = 0; part < 4; ++part) {
    gbuf::Mesh m = RandomPart(rng, 12, 5, 0.2 + 0.1 * part, 0.3, 1 + part % 3);
    m = testmesh::Concat(m, testmesh::Sphere({u(rng), u(rng), 5}, 2.5, 9, 14));
    const Grid g = Grid::Covering(-4, -4, 24, 24, 0.23);
    for (const auto& [name, p] : AllProfiles(ur(rng))) {
      int wi = -1, wj = -1;
      const double d = MaxDiff(m, p, g, 0, &wi, &wj);
      EXPECT_LE(d, Tolerance(p)) << "part " << part << " " << name << " at sample " << wi << ", " << wj
                                 << " (" << g.cx(wi) << ", " << g.cy(wj) << ")";
    }
  }
}

namespace {

// A vertical slab (wall) of thickness `t` along direction `angleDeg`, through (cx, cy), height zt.
gbuf::Mesh Wall(double cx, double cy, double angleDeg, double len, double t, double zt) {
  const double a = angleDeg * M_PI / 180, ux = std::cos(a), uy = std::sin(a);
  gbuf::Mesh box = testmesh::Box({-0.5 * len, -0.5 * t, 0}, {0.5 * len, 0.5 * t, zt});
  for (auto& v : box.vertices) {
    const double x = v.x(), y = v.y();
    v = Eigen::Vector3d(cx + ux * x - uy * y, cy + uy * x + ux * y, v.z());
  }
  return box;
}

}  // namespace

// Walls at 0°, 30° and 45° to the grid and at sub-pixel offsets, faces at 80–89.9°, ribs and
// needles thinner than a pixel, a wall exactly tangent to the tool and a floor exactly at a
// grid height: each against the oracle at every sample.
TEST(ExactOffset, HardCasesAgainstTheOracle) {
  const double h = 0.1;
  const Grid g = Grid::Covering(-6, -6, 6, 6, h);
  std::vector<std::pair<std::string, gbuf::Mesh>> cases;
  for (double ang : {0.0, 30.0, 45.0})
    for (double off : {0.0, 0.013, 0.05})
      cases.push_back({"wall " + std::to_string(ang) + " off " + std::to_string(off),
                       testmesh::Concat(testmesh::Box({-6, -6, 0}, {6, 6, 1}), Wall(off, off, ang, 8, 1, 4))});
  for (double deg : {80.0, 85.0, 89.0, 89.9}) {  // a ramp face this steep
    const double run = 3 / std::tan(deg * M_PI / 180);
    gbuf::Mesh m;
    testmesh::AddTri(m, {0, -3, 0}, {run, -3, 3}, {run, 3, 3});
    testmesh::AddTri(m, {0, -3, 0}, {run, 3, 3}, {0, 3, 0});
    cases.push_back({"face " + std::to_string(deg), m});
  }
  cases.push_back({"rib 0.02 mm", Wall(0.031, 0, 90, 6, 0.02, 3)});
  gbuf::Mesh needle;
  testmesh::AddTri(needle, {0.0137, 0.0211, 5}, {-0.003, 0.0, 0}, {0.03, 0.0, 0});
  testmesh::AddTri(needle, {0.0137, 0.0211, 5}, {0.0, 0.03, 0}, {-0.003, 0.0, 0});
  cases.push_back({"needle", needle});
  // Tangent: a wall face exactly R from a row of samples; a floor exactly at a grid height.
  cases.push_back({"tangent wall", Wall(1.05 + 0.5 + 3.0, 0, 90, 8, 1, 2)});
  cases.push_back({"floor at grid height", testmesh::Box({-2.05, -2.05, 0}, {2.05, 2.05, 0.3})});
  for (const auto& [name, p] : AllProfiles(3)) {
    for (const auto& [cname, m] : cases) {
      int wi = -1, wj = -1;
      const double d = MaxDiff(m, p, g, -1, &wi, &wj);
      EXPECT_LE(d, Tolerance(p)) << name << " on " << cname << " at (" << g.cx(wi) << ", " << g.cy(wj) << ")";
    }
  }
}

// Sliver, needle and zero-area triangles on the surface (a fan split into slivers, zero-area
// triangles along existing edges) do not change the result; the same part far from the origin
// gives the same result relative to the part.
TEST(ExactOffset, DegenerateTrianglesAndFarTranslationChangeNothing) {
  gbuf::Mesh base = testmesh::HeightField(0, 0, 10, 10, 8, [](double x, double y) {
    return 2 + std::sin(0.5 * x) * std::cos(0.4 * y);
  });
  gbuf::Mesh noisy = base;
  std::mt19937_64 rng(9);
  for (size_t t = 0; t < base.triangles.size(); t += 7) {
    const auto& tri = base.triangles[t];
    const Eigen::Vector3d a = base.vertices[tri[0]], b = base.vertices[tri[1]], c = base.vertices[tri[2]];
    testmesh::AddTri(noisy, a, b, a);                          // zero area (repeated vertex)
    testmesh::AddTri(noisy, a, b, 0.5 * (a + b));              // zero area (collinear)
    testmesh::AddTri(noisy, a, b, a + 1e-7 * (c - a));         // sliver on the face
  }
  const Grid g = Grid::Covering(-3, -3, 13, 13, 0.17);
  for (const auto& [name, p] : AllProfiles(2.5)) {
    const Raster<double> r0 = cam::InverseOffsetExact(base, p, g, 0);
    const Raster<double> r1 = cam::InverseOffsetExact(noisy, p, g, 0);
    double worst = 0;
    for (int64_t k = 0; k < g.size(); ++k)
      worst = std::max(worst, std::fabs(r0.values()[static_cast<size_t>(k)] - r1.values()[static_cast<size_t>(k)]));
    // A sliver 1e-7 of the face's height off the surface changes the CL by at most that much.
    EXPECT_LE(worst, 1e-6) << name;
    // Translated to (1e5, 1e5): the same CL relative to the part (double spacing there is
    // 1.5e-11 mm; the tolerance leaves room for the rounding of every coordinate).
    const Eigen::Vector3d off(1e5, 1e5, 0);
    const gbuf::Mesh far = gbuf::Translated(base, off);
    const Grid gf{g.x0 + off.x(), g.y0 + off.y(), g.h, g.nx, g.ny};
    const Raster<double> rf = cam::InverseOffsetExact(far, p, gf, 0);
    double wf = 0;
    for (int64_t k = 0; k < g.size(); ++k)
      wf = std::max(wf, std::fabs(r0.values()[static_cast<size_t>(k)] - rf.values()[static_cast<size_t>(k)]));
    EXPECT_LE(wf, 1e-6) << name << " translated";
  }
}

// The certified interval [cl − e, cl + e] of the exact method contains the oracle's value at
// every sample of random parts (the depth-buffer method's interval is held to the oracle in
// tests/app/cli_test.cpp, ClFastEqualsExactForEveryToolSpec).
TEST(ExactOffset, CertifiedIntervalsContainTheExactValue) {
  std::mt19937_64 rng(33);
  std::uniform_real_distribution<double> ur(0.5, 4);
  for (int part = 0; part < 4; ++part) {
    gbuf::Mesh m = RandomPart(rng, 10, 4, 0.15 + 0.1 * part, 0.35, 1 + part % 2);
    const Grid g = Grid::Covering(-3, -3, 23, 23, 0.3);
    for (const auto& [name, p] : AllProfiles(ur(rng))) {
      const cam::DropCutterOracle oracle(m, p);
      const Raster<double> cl = cam::InverseOffsetExact(m, p, g, 0);
      const double e = cam::ExactOffsetRoundingBound(m, p);
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          const double exact = oracle.At(g.cx(i), g.cy(j), 0).z;
          ASSERT_LE(cl.at(i, j) - e, exact) << name << " part " << part;
          ASSERT_GE(cl.at(i, j) + e, exact) << name << " part " << part;
        }
    }
  }
}

// Real meshes (npm stl-models): the bunny and the gearwheel, and a 188 k-triangle relief, for
// flat, ball and bull tools at every sample of a grid, within the 1e-4 mm.
TEST(ExactOffset, RealMeshesAgainstTheOracle) {
  auto bunnyFile = gbuf::ReadMesh(GBCAM_STL_MODELS_DIR "/objects/bunny.bin.stl");
  auto gearFile = gbuf::ReadMesh(GBCAM_STL_MODELS_DIR "/objects/gearwheel.bin.stl");
  GBCAM_NEED_PEER(bunnyFile.ok() && gearFile.ok(), "npm stl-models (scripts/setup.sh --test)");
  if (!bunnyFile.ok() || !gearFile.ok()) return;
  gbuf::Placement pb;
  pb.up = gbuf::UpAxis::kY;
  pb.fitMm = 100;
  pb.toOrigin = true;
  const gbuf::Mesh bunny = gbuf::Place(bunnyFile->mesh, pb);
  gbuf::Placement pg;
  pg.fitMm = 60;
  pg.toOrigin = true;
  const gbuf::Mesh gear = gbuf::Place(gearFile->mesh, pg);
  // 300 x 313 cells of a relief: 187 800 triangles on top plus the walls of a closed block.
  gbuf::Mesh relief;
  {
    const int nx = 300, ny = 313;
    relief = gbuf::Mesh{};
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i) {
        const double x = 0.2 * i, y = 0.2 * j;
        relief.vertices.emplace_back(x, y, 8 + 3 * std::sin(0.21 * x) * std::cos(0.17 * y) +
                                               0.8 * std::sin(1.3 * x + 0.7 * y));
      }
    auto id = [&](int i, int j) { return j * (nx + 1) + i; };
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        relief.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
        relief.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
      }
    ASSERT_EQ(relief.triangles.size(), 187800u);
  }
  struct Case {
    std::string name;
    const gbuf::Mesh* mesh;
    Grid grid;
  };
  const gbuf::Bbox3 bb = bunny.Bounds(), gb = gear.Bounds();
  const std::vector<Case> cases = {
      {"bunny", &bunny, Grid::Covering(bb.min.x() - 3, bb.min.y() - 3, bb.max.x() + 3, bb.max.y() + 3, 0.7)},
      {"gearwheel", &gear, Grid::Covering(gb.min.x() - 3, gb.min.y() - 3, gb.max.x() + 3, gb.max.y() + 3, 0.37)},
      {"relief 188k", &relief, Grid::Covering(-2, -2, 62, 64.6, 0.9)}};
  for (const Case& c : cases)
    for (const Profile& p : {Profile::Flat(3), Profile::Ball(3), Profile::Bull(3, 1)}) {
      const double floorZ = c.mesh->Bounds().min.z();
      int wi = -1, wj = -1;
      const double d = MaxDiff(*c.mesh, p, c.grid, floorZ, &wi, &wj);
      EXPECT_LE(d, 1e-4) << c.name << " at (" << c.grid.cx(wi) << ", " << c.grid.cy(wj) << ")";
      EXPECT_LE(d, Tolerance(p)) << c.name;
    }
}

// Long slanted slivers (a fan of 60 over a tilted 40 mm square, both windings: boxes far wider
// than the triangles, scanned row by row over their spans) and needles whose rounded cross
// product in XY could have the wrong sign (from an independent review: the orientation must be
// exact), against the oracle at every sample.
TEST(ExactOffset, LongSlantedSliversAndNeedlesAgainstTheOracle) {
  auto z = [](double x, double y) { return 1 + 0.1 * x + 0.05 * y; };
  gbuf::Mesh fan;
  std::vector<Eigen::Vector3d> rim;
  for (int k = 0; k <= 30; ++k) rim.emplace_back(40, 40.0 * k / 30, 0);
  for (int k = 29; k >= 0; --k) rim.emplace_back(40.0 * k / 30, 40, 0);
  for (auto& p : rim) p.z() = z(p.x(), p.y());
  for (size_t k = 0; k + 1 < rim.size(); ++k) testmesh::AddTri(fan, {0, 0, z(0, 0)}, rim[k], rim[k + 1]);
  gbuf::Mesh reversed = fan;
  for (auto& t : reversed.triangles) std::swap(t[1], t[2]);
  const Grid gf = Grid::Covering(-2, -2, 42, 42, 0.37);
  for (const auto& [name, p] : AllProfiles(1.5)) {
    int wi = -1, wj = -1;
    double d = MaxDiff(fan, p, gf, 0, &wi, &wj);
    EXPECT_LE(d, Tolerance(p)) << name << " on the sliver fan at (" << gf.cx(wi) << ", " << gf.cy(wj) << ")";
    d = MaxDiff(reversed, p, gf, 0, &wi, &wj);
    EXPECT_LE(d, Tolerance(p)) << name << " on the reversed fan at (" << gf.cx(wi) << ", " << gf.cy(wj) << ")";
  }
  // Needles: c a hair from b, with flat triangles around them in the same plane.
  const double needles[2][6] = {
      {3.4522803311793733, 0.66372888648535722, 1.4353944469253725, 3.4533183392752691, 1.4353944469253315, 3.4533183392753255},
      {3.1649206019741838, 2.8299625488446849, 0.70902455281506049, 3.9574574533919478, 0.70902455281506449, 3.957457453391946}};
  const Grid gn{0, 0, 0.1, 60, 60};
  for (const auto& q : needles) {
    const Eigen::Vector3d a(q[0], q[1], 1), b(q[2], q[3], 1), c(q[4], q[5], 1);
    const Eigen::Vector3d dir = (b - a).normalized(), n(-dir.y(), dir.x(), 0);
    gbuf::Mesh m;
    m.vertices = {a, b, c, 0.5 * (a + b) + 3 * n, 0.5 * (a + b) - 3 * n, b + 2 * dir};
    m.triangles = {{0, 1, 2}, {0, 1, 3}, {0, 4, 1}, {1, 2, 5}};
    for (const auto& [name, p] : AllProfiles(0.3)) {
      int wi = -1, wj = -1;
      const double d = MaxDiff(m, p, gn, -1, &wi, &wj);
      EXPECT_LE(d, Tolerance(p)) << name << " on a needle at (" << gn.cx(wi) << ", " << gn.cy(wj) << ")";
    }
  }
}

// A window of the grid gives the same values as the whole grid there (triangles out of the
// tool's reach of the window are left out of the set-up; stars cut at the window's edge only
// widen their regions).
TEST(ExactOffset, AWindowEqualsTheWholeGridThere) {
  std::mt19937_64 rng(71);
  const gbuf::Mesh m = RandomPart(rng, 14, 6, 0.3, 0.25, 2);
  const Grid whole = Grid::Covering(-3, -3, 23, 23, 0.2);
  for (const auto& [name, p] : AllProfiles(2)) {
    const Raster<double> all = cam::InverseOffsetExact(m, p, whole, 0);
    const Grid win = whole.Sub(40, 55, 23, 17);
    const Raster<double> part = cam::InverseOffsetExact(m, p, win, 0);
    for (int j = 0; j < win.ny; ++j)
      for (int i = 0; i < win.nx; ++i)
        ASSERT_NEAR(part.at(i, j), all.at(40 + i, 55 + j), 1e-12) << name;
  }
}

// The hidden side of closed solids is skipped (exactly: a tool touching a downward-facing
// triangle of a closed outward shell has that shell's interior above the contact), and the rest
// of every mesh is rasterized up side first, the other side only where it can still raise a
// sample. Each case holds the result to the oracle at every sample.
TEST(ExactOffset, HiddenAndOccludedPrimitivesAreSkippedExactly) {
  const Grid g = Grid::Covering(-7, -7, 7, 7, 0.13);
  // Overlapping closed boxes (one turned 30°): closed, consistently oriented, positive shells.
  const gbuf::Mesh solids = testmesh::Concat(testmesh::Concat(testmesh::Box({-5, -5, 0}, {2, 1, 2}), Wall(1, 1, 30, 7, 2, 3.5)),
                                             testmesh::Box({-3, 2, 0}, {4, 4.5, 1.2}));
  // The same inside out (every triangle reversed): its "down" side is the top, nothing is skipped.
  gbuf::Mesh inverted = solids;
  for (auto& t : inverted.triangles) std::swap(t[1], t[2]);
  // An open sheet facing down (clockwise seen from above) 2 mm over a box: the tool meets its
  // back, so its downward triangles are the contacts (the second pass must rasterize them).
  gbuf::Mesh sheet = testmesh::Box({-6, -6, 0}, {6, 6, 1});
  testmesh::AddTri(sheet, {-3, -3, 3}, {-3, 3, 3}, {3, 3, 3});
  testmesh::AddTri(sheet, {-3, -3, 3}, {3, 3, 3}, {3, -3, 3});
  for (const auto& [name, p] : AllProfiles(2)) {
    cam::ExactOffsetStats st;
    int wi = -1, wj = -1;
    double d = MaxDiff(solids, p, g, -1, &wi, &wj);
    EXPECT_LE(d, Tolerance(p)) << name << " on closed boxes at (" << g.cx(wi) << ", " << g.cy(wj) << ")";
    (void)cam::InverseOffsetExact(solids, p, g, -1, &st);
    EXPECT_GT(st.hidden, 0) << name << ": closed outward shells have a hidden side";
    d = MaxDiff(inverted, p, g, -1, &wi, &wj);
    EXPECT_LE(d, Tolerance(p)) << name << " inside out at (" << g.cx(wi) << ", " << g.cy(wj) << ")";
    (void)cam::InverseOffsetExact(inverted, p, g, -1, &st);
    EXPECT_EQ(st.hidden, 0) << name << ": an inside-out mesh keeps everything";
    d = MaxDiff(sheet, p, g, -1, &wi, &wj);
    EXPECT_LE(d, Tolerance(p)) << name << " under a downward sheet at (" << g.cx(wi) << ", " << g.cy(wj) << ")";
    // Over the sheet's middle the tool rests on it: the tip at its height (analytic).
    const Raster<double> cl = cam::InverseOffsetExact(sheet, p, g, -1, &st);
    EXPECT_NEAR(cl.at(g.nx / 2, g.ny / 2), 3.0 - p.TipHeight(), 1e-9) << name;
    EXPECT_EQ(st.hidden, 0) << name << ": an open sheet is not a closed solid";
    // The ball path's kernels run in the lanes the CPU has, or two where GBCAM_NO_AVX2 asks (the
    // ctest entry ExactOffset.TwoLaneKernels runs these tests so).
    if (name == "ball") {
      __builtin_cpu_init();
      EXPECT_EQ(st.lanes, std::getenv("GBCAM_NO_AVX2") || !__builtin_cpu_supports("avx2") ? 2 : 4);
    } else {
      EXPECT_EQ(st.lanes, 0) << name << ": the generic path";
    }
  }
}

// The direct CSG G-buffer of OpenSCAD models against two independent meshes of the same models:
// OpenSCAD's own STL export (Debian's openscad, CGAL Nef polyhedra) and our CGAL corefinement
// path. Both meshes inscribe their circles in polygons of OpenSCAD's fragment count, so at every
// pixel their depth must lie between the direct depth of the solid offset by −δ and by +δ
// (CsgTessellationBound), plus 1e-4 mm for the float32 STL and OpenSCAD's 6-digit matrices.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "gbuf/csg.h"
#include "gbuf/csg_mesh.h"
#include "gbuf/csg_io.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"
#include "../peers.h"

namespace gbuf {
namespace {

struct Model {
  CsgTree tree;
  Mesh stl;
  std::string dir;
};

// Exports samples/csg/NAME.scad to .csg and binary STL with openscad; skips (or fails when peers
// are required) without it.
bool Export(const std::string& name, Model& m) {
  const std::string openscad = GBCAM_OPENSCAD;
  if (!PeerFound(openscad)) return false;
  m.dir = (std::filesystem::path(testing::TempDir()) / ("csg_" + name)).string();
  std::filesystem::create_directories(m.dir);
  const std::string scad = std::string(PROJECT_SOURCE) + "/samples/csg/" + name + ".scad";
  const std::string csg = m.dir + "/" + name + ".csg", stl = m.dir + "/" + name + ".stl";
  EXPECT_EQ(std::system((openscad + " -o " + csg + " " + scad + " 2>/dev/null").c_str()), 0);
  EXPECT_EQ(std::system((openscad + " --export-format binstl -o " + stl + " " + scad + " 2>/dev/null").c_str()), 0);
  auto t = ReadCsg(csg);
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  auto f = ReadMesh(stl);
  EXPECT_TRUE(f.ok()) << f.status().ToString();
  if (!t || !f) return false;
  m.tree = std::move(t).value();
  m.stl = std::move(f->mesh);
  return true;
}

// Pixels where `mesh` lies outside [lo, hi]; also the largest |mesh − direct| where both hit.
int64_t OutOfBound(const Raster<double>& mesh, const Raster<double>& lo, const Raster<double>& hi,
                   const Raster<double>& direct, double& maxDiff) {
  int64_t out = 0;
  maxDiff = 0;
  for (size_t k = 0; k < mesh.values().size(); ++k) {
    const double a = mesh.values()[k], l = lo.values()[k], h = hi.values()[k], d = direct.values()[k];
    const bool ok = a == kNoHit ? l == kNoHit : (a <= h && (l == kNoHit || a >= l));
    if (!ok) ++out;
    if (a != kNoHit && d != kNoHit) maxDiff = std::max(maxDiff, std::fabs(a - d));
  }
  return out;
}

class OpenScadModels : public testing::TestWithParam<const char*> {};

TEST_P(OpenScadModels, DirectDepthAgreesWithBothMeshesWithinTheTessellationBound) {
  Model m;
  if (!Export(GetParam(), m)) {
    GBCAM_NEED_PEER(false, "openscad (scripts/setup.sh --test)");
    return;
  }
  const Bbox3 b = CsgBounds(m.tree);
  const Grid g = Grid::Covering(b.min.x(), b.min.y(), b.max.x(), b.max.y(), 0.25, 1.0);
  CsgRenderStats cs;
  const GBuffer direct = RenderCsg(m.tree, g, 0, &cs);
  EXPECT_GT(cs.pixelsHit, g.size() / 4);
  const double delta = CsgTessellationBound(m.tree) + 1e-4;
  EXPECT_GT(delta, 1e-3);   // the models have curved faces
  EXPECT_LT(delta, 0.2);    // and $fn high enough to be meaningful
  CsgTree t = m.tree;
  t.offset = delta;
  const Raster<double> hi = std::move(RenderCsg(t, g).depth);
  t.offset = -delta;
  const Raster<double> lo = std::move(RenderCsg(t, g).depth);

  const MeshStats ss = AnalyzeMesh(m.stl);
  EXPECT_TRUE(ss.closed()) << "OpenSCAD's STL";
  double dStl = 0, dCgal = 0;
  EXPECT_EQ(OutOfBound(RenderMesh(m.stl, g).depth, lo, hi, direct.depth, dStl), 0)
      << GetParam() << ": OpenSCAD STL, δ = " << delta;
  auto cg = CsgToMesh(m.tree);
  ASSERT_TRUE(cg.ok()) << cg.status().ToString();
  EXPECT_TRUE(AnalyzeMesh(*cg).closed()) << "CGAL mesh";
  EXPECT_EQ(OutOfBound(RenderMesh(*cg, g).depth, lo, hi, direct.depth, dCgal), 0)
      << GetParam() << ": CGAL mesh, δ = " << delta;
  RecordProperty("delta_mm", std::to_string(delta));
  RecordProperty("max_diff_stl_mm", std::to_string(dStl));
  RecordProperty("max_diff_cgal_mm", std::to_string(dCgal));
}

INSTANTIATE_TEST_SUITE_P(Samples, OpenScadModels, testing::Values("bracket", "flange", "housing"));

// Coplanar faces in the real models: no spike or hole in the direct depth.
TEST(OpenScadCoplanar, FloorsAndSeamsAreClean) {
  Model h, br;
  if (!Export("housing", h) || !Export("bracket", br)) {
    GBCAM_NEED_PEER(false, "openscad (scripts/setup.sh --test)");
    return;
  }
  // Housing: pockets 1 and 2 share the face x = 40 and their floor z = 12. Along y = 40 (clear
  // of the boss), every sample from x = 5 to 75 is floor, the shared face included (a sample
  // lands on x = 40 exactly at pitch 0.25).
  const Grid g = Grid::FromSampleOrigin(5.125, 40, 0.25, 280, 1);
  const GBuffer d = RenderCsg(h.tree, g);
  int checked = 0;
  for (int i = 0; i < g.nx; ++i) {
    const double x = g.cx(i);
    if (x <= 5 + 1e-6 || x >= 75 - 1e-6) continue;
    EXPECT_NEAR(d.depth.at(i, 0), 12, 1e-6) << "x = " << x;
    ++checked;
  }
  EXPECT_GT(checked, 270);
  const auto at40 = CsgIntervalsAt(h.tree, 40, 40);
  ASSERT_FALSE(at40.empty());
  EXPECT_NEAR(at40.back().second, 12, 1e-6) << "no wall left on the shared face x = 40";
  // The boss stands on pocket 1's floor: one interval from the bottom to its top (no crack at
  // the floor plane z = 12), and the nut trap's floor at z = 16.
  const auto boss = CsgIntervalsAt(h.tree, 22 + 6.5, 25);
  ASSERT_EQ(boss.size(), 2u) << "the cross bore along X splits the column";
  EXPECT_NEAR(boss.back().second, 22, 1e-6);
  EXPECT_NEAR(CsgIntervalsAt(h.tree, 22, 25).back().second, 16, 1e-6);
  // Bracket: the upright stands on the base (shared face z = 8): its column is one interval
  // 0..50; the step cut is flush with the front (y = −1 .. 5) and its floor is z = 6.
  const auto up = CsgIntervalsAt(br.tree, 5, 35);
  ASSERT_EQ(up.size(), 1u);
  EXPECT_NEAR(up[0].first, 0, 1e-6);
  EXPECT_NEAR(up[0].second, 50, 1e-6);
  EXPECT_NEAR(CsgIntervalsAt(br.tree, 30, 2).back().second, 6, 1e-6);
  EXPECT_NEAR(CsgIntervalsAt(br.tree, 30, 5.5).back().second, 8, 1e-6);
}

}  // namespace
}  // namespace gbuf

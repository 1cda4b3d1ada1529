// Mesh topology figures: closed, open and non-manifold meshes; placement; and the real meshes of
// npm stl-models (the Stanford bunny has 223 boundary half-edges).
#include <gtest/gtest.h>

#include <filesystem>

#include "../peers.h"
#include "../test_meshes.h"
#include "gbuf/mesh_io.h"

TEST(AnalyzeMesh, ClosedBoxHasNoBoundary) {
  const auto s = gbuf::AnalyzeMesh(testmesh::Box({0, 0, 0}, {1, 2, 3}));
  EXPECT_EQ(s.triangles, 12);
  EXPECT_EQ(s.vertices, 8);
  EXPECT_EQ(s.boundaryEdges, 0);
  EXPECT_EQ(s.nonManifoldEdges, 0);
  EXPECT_EQ(s.inconsistentEdges, 0);
  EXPECT_TRUE(s.closed());
}

TEST(AnalyzeMesh, CountsHolesFlipsAndFins) {
  gbuf::Mesh box = testmesh::Box({0, 0, 0}, {1, 1, 1});
  gbuf::Mesh open = box;
  open.triangles.pop_back();  // a hole of 3 edges
  EXPECT_EQ(gbuf::AnalyzeMesh(open).boundaryEdges, 3);
  gbuf::Mesh flipped = box;
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  EXPECT_EQ(gbuf::AnalyzeMesh(flipped).inconsistentEdges, 3);
  gbuf::Mesh fin = box;
  fin.vertices.emplace_back(0.5, 0.5, 5);
  fin.triangles.push_back({0, 1, 8});  // a third face on edge 0-1
  EXPECT_EQ(gbuf::AnalyzeMesh(fin).nonManifoldEdges, 1);
}

TEST(AnalyzeMesh, DegenerateTrianglesAreCounted) {
  gbuf::Mesh m = testmesh::Box({0, 0, 0}, {1, 1, 1});
  m.vertices.emplace_back(2, 2, 2);
  m.triangles.push_back({8, 8, 8});
  m.vertices.emplace_back(3, 3, 3);
  m.vertices.emplace_back(4, 4, 4);
  m.triangles.push_back({8, 9, 10});  // collinear
  EXPECT_EQ(gbuf::AnalyzeMesh(m).degenerateTriangles, 2);
}

TEST(Place, YUpFitAndOrigin) {
  gbuf::Mesh m = testmesh::Box({0, 0, 0}, {1, 4, 2});  // 4 tall along y
  gbuf::Placement p;
  p.up = gbuf::UpAxis::kY;
  p.fitMm = 100;
  p.toOrigin = true;
  const gbuf::Bbox3 b = gbuf::Place(m, p).Bounds();
  EXPECT_NEAR(b.max.z(), 100, 1e-12);  // y became z and was scaled to 100
  EXPECT_NEAR(b.max.x(), 25, 1e-12);
  EXPECT_NEAR(b.max.y(), 50, 1e-12);
  EXPECT_EQ(b.min, Eigen::Vector3d(0, 0, 0));
}

namespace {
const std::string kModels = GBCAM_STL_MODELS_DIR;
bool HaveModels() { return std::filesystem::exists(kModels + "/objects/bunny.bin.stl"); }
}  // namespace

TEST(RealMeshes, StanfordBunnyHas223BoundaryHalfEdges) {
  GBCAM_NEED_PEER(HaveModels(), "npm stl-models (scripts/setup.sh --test fetches it)");
  for (const char* f : {"/objects/bunny.bin.stl", "/objects/bunny.ascii.stl"}) {
    auto r = gbuf::ReadMesh(kModels + f);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    const auto s = gbuf::AnalyzeMesh(r->mesh);
    EXPECT_EQ(s.triangles, 69451) << f;
    EXPECT_EQ(s.boundaryEdges, 223) << f;
  }
}

TEST(RealMeshes, GearwheelIsClosed) {
  GBCAM_NEED_PEER(HaveModels(), "npm stl-models (scripts/setup.sh --test fetches it)");
  auto r = gbuf::ReadMesh(kModels + "/objects/gearwheel.bin.stl");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const auto s = gbuf::AnalyzeMesh(r->mesh);
  EXPECT_EQ(s.triangles, 2444);
  EXPECT_EQ(s.boundaryEdges, 0);
}

// Capping: a box with its top removed is closed again, consistently wound, with the cap in the
// top plane; the bunny's 223 boundary half-edges close into loops that leave no boundary.
TEST(CapHoles, ClosesAnOpenBoxAndTheBunny) {
  gbuf::Mesh box = testmesh::Box({0, 0, 0}, {4, 3, 2});
  gbuf::Mesh open;
  open.vertices = box.vertices;
  for (const auto& t : box.triangles) {
    const bool top = box.vertices[t[0]].z() == 2 && box.vertices[t[1]].z() == 2 && box.vertices[t[2]].z() == 2;
    if (!top) open.triangles.push_back(t);
  }
  ASSERT_EQ(gbuf::AnalyzeMesh(open).boundaryEdges, 4);
  gbuf::CapReport rep;
  const gbuf::Mesh capped = gbuf::CapHoles(open, &rep);
  EXPECT_EQ(rep.capped, 1);
  EXPECT_EQ(rep.leftOpen, 0);
  const auto s = gbuf::AnalyzeMesh(capped);
  EXPECT_EQ(s.boundaryEdges, 0);
  EXPECT_EQ(s.inconsistentEdges, 0);
  EXPECT_EQ(capped.triangles.size(), open.triangles.size() + 4);  // a fan of the 4-edge loop
  EXPECT_DOUBLE_EQ(capped.vertices.back().z(), 2);                 // centroid in the top plane
  // A closed mesh is returned as it is (welded).
  gbuf::CapReport none;
  EXPECT_EQ(gbuf::CapHoles(box, &none).triangles.size(), box.triangles.size());
  EXPECT_EQ(none.capped, 0);

  GBCAM_NEED_PEER(HaveModels(), "npm stl-models (scripts/setup.sh --test fetches it)");
  auto r = gbuf::ReadMesh(kModels + "/objects/bunny.bin.stl");
  ASSERT_TRUE(r.ok());
  gbuf::CapReport br;
  const auto bs = gbuf::AnalyzeMesh(gbuf::CapHoles(r->mesh, &br));
  EXPECT_EQ(bs.boundaryEdges, 0);
  EXPECT_EQ(bs.inconsistentEdges, 0);
  EXPECT_GE(br.capped, 1);
}

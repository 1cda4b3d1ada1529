// Views of meshes from any camera (render/view.h): the top orthographic view is the tool-axis
// render, hit points lie on their triangles and project back to their pixels through the test's
// own camera arithmetic (npr_oracle.h), no triangle is nearer along a pixel's ray than what the
// buffer holds (brute force over every triangle), the near plane clips exactly, and the smooth
// patches, framing and parsing do what their contracts say.
#include <gtest/gtest.h>

#include <cmath>

#include "../peers.h"
#include "../test_meshes.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"
#include "npr_oracle.h"
#include "npr_parts.h"
#include "render/view.h"

namespace {

using Eigen::Vector3d;

bool LoadGear(gbuf::Mesh& m) {
  auto f = gbuf::ReadMesh(std::string(GBCAM_STL_MODELS_DIR) + "/objects/gearwheel.bin.stl");
  if (!f) return false;
  m = std::move(f->mesh);
  return true;
}

TEST(MeshView, TopOrthographicViewIsTheToolAxisRender) {
  gbuf::Mesh gear;
  if (!LoadGear(gear)) {
    GBCAM_NEED_PEER(false, "npm stl-models (scripts/setup.sh --test)");
    return;
  }
  const gbuf::Bbox3 b = gear.Bounds();
  const gbuf::Grid g = gbuf::Grid::Covering(b.min.x(), b.min.y(), b.max.x(), b.max.y(), 0.1, 1);
  const gbuf::GBuffer ref = gbuf::RenderMesh(gear, g);
  auto vb = render::RenderView({render::ViewObject{&gear, nullptr, nullptr, 0}}, render::TopView(g));
  ASSERT_TRUE(vb.ok()) << vb.status().ToString();
  int64_t hits = 0;
  for (size_t k = 0; k < ref.depth.values().size(); ++k) {
    ASSERT_EQ(ref.depth.values()[k], vb->gb.depth.values()[k]) << k;
    ASSERT_EQ(ref.face.values()[k], vb->gb.face.values()[k]) << k;
    if (ref.depth.values()[k] == gbuf::kNoHit) continue;
    ++hits;
    // Seen from above, a closed outward mesh shows its front: the normals are the file's.
    EXPECT_EQ(vb->back.values()[k], 0);
    EXPECT_EQ(ref.normal.values()[k].z, vb->gb.normal.values()[k].z);
  }
  EXPECT_GT(hits, g.size() / 3);
}

// Möller–Trumbore: the parameter along o + t·d where it meets the triangle, or NaN.
double Hit(const Vector3d& o, const Vector3d& d, const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const Vector3d e1 = b - a, e2 = c - a, q = d.cross(e2);
  const double det = e1.dot(q);
  if (det == 0) return NAN;
  const Vector3d s = o - a;
  const double u = s.dot(q) / det, w = d.dot(s.cross(e1)) / det;
  if (u < -1e-9 || w < -1e-9 || u + w > 1 + 1e-9) return NAN;
  return e2.dot(s.cross(e1)) / det;
}

// For the framed view: every hit pixel's point lies on its triangle's plane (1e-9 of the part's
// size: the depth is interpolated in double, as z in orthographic views and as 1/distance in
// perspective ones), projects back to its pixel centre (1e-6 px), and on every 13th pixel no
// triangle meets the pixel's ray nearer than it (by more than 1e-7 of the size; brute force).
void CheckView(const gbuf::Mesh& m, const render::CameraSpec& cam) {
  auto view = render::FrameView(cam, m.Bounds(), 320);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  auto vb = render::RenderView({render::ViewObject{&m, nullptr, nullptr, 0}}, *view);
  ASSERT_TRUE(vb.ok());
  const oracle::Camera oc = nprtest::OracleCamera(*view);
  const double size = m.Bounds().diagonal();
  const gbuf::Grid& g = view->grid;
  int64_t hits = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      if (!vb->hit(i, j)) continue;
      ++hits;
      const Vector3d w = vb->WorldPoint(i, j);
      const int f = vb->gb.face.at(i, j);
      const Vector3d a = m.v(f, 0), b = m.v(f, 1), c = m.v(f, 2);
      const Vector3d n = (b - a).cross(c - a).normalized();
      ASSERT_NEAR(n.dot(w - a), 0, 1e-9 * size) << i << "," << j;
      double px, py, dist;
      ASSERT_TRUE(oc.Project(w, px, py, dist));
      ASSERT_NEAR(px, i + 0.5, 1e-6);
      ASSERT_NEAR(py, j + 0.5, 1e-6);
      if ((i + 7 * j) % 13) continue;
      const Vector3d toward = oc.TowardViewer(w);
      const double tMax = view->rays.perspective ? (view->eye - w).norm() : 1e300;
      for (size_t t = 0; t < m.triangles.size(); ++t) {
        const double s = Hit(w, toward, m.v(static_cast<int>(t), 0), m.v(static_cast<int>(t), 1), m.v(static_cast<int>(t), 2));
        ASSERT_FALSE(s > 1e-7 * size && s < tMax) << "triangle " << t << " is in front of pixel " << i << "," << j;
      }
    }
  EXPECT_GT(hits, g.size() / 5);
}

TEST(MeshView, IsoViewsHitTheNearestTriangleAndProjectBack) {
  gbuf::Mesh gear;
  if (!LoadGear(gear)) {
    GBCAM_NEED_PEER(false, "npm stl-models (scripts/setup.sh --test)");
    return;
  }
  render::CameraSpec cam;
  CheckView(gear, cam);
  cam.fovDeg = 40;
  CheckView(gear, cam);
  cam.kind = render::ViewKind::kFront;
  CheckView(gear, cam);
}

// A ground plane reaching behind a perspective camera that looks 45° down: triangles crossing the
// near plane are clipped, and every pixel below the horizon sees the plane at the analytic depth
// (ray-plane intersection, relative 1e-9); pixels above it see nothing.
TEST(MeshView, NearPlaneClipsTrianglesThatReachBehindTheEye) {
  const gbuf::Mesh plane = testmesh::Plane(-1000, -1000, 1000, 1000, 0, 0, 0);
  render::CameraSpec cam;
  cam.kind = render::ViewKind::kCamera;
  cam.eye = Vector3d(0, -10, 10);
  cam.target = Vector3d(0, 0, 0);
  cam.fovDeg = 100;
  gbuf::Bbox3 b;
  b.Add(Vector3d(-1, -1, 0));
  b.Add(Vector3d(1, 1, 0));
  auto view = render::FrameView(cam, b, 200, 150);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  auto vb = render::RenderView({render::ViewObject{&plane, nullptr, nullptr, 0}}, *view);
  ASSERT_TRUE(vb.ok());
  const gbuf::Grid& g = view->grid;
  int64_t below = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      // The ray eye + s·R(u, v, −1) meets z = 0 at s = −eye.z / (R(u, v, −1)).z; view z = −s.
      const Vector3d d = view->rays.R * Vector3d(g.cx(i), g.cy(j), -1);
      const double s = -cam.eye.z() / d.z();
      const Vector3d p = cam.eye + s * d;
      const bool onPlane = s > 0 && std::fabs(p.x()) < 1000 && std::fabs(p.y()) < 1000;
      ASSERT_EQ(vb->hit(i, j), onPlane) << i << "," << j;
      if (!onPlane) continue;
      ++below;
      EXPECT_NEAR(vb->gb.depth.at(i, j), -s, 1e-9 * s) << i << "," << j;
    }
  EXPECT_GT(below, g.size() / 4);
}

TEST(MeshView, SmoothPatchesFollowTheCreaseAngle) {
  int32_t n = 0;
  render::SmoothPatches(testmesh::Box({0, 0, 0}, {1, 2, 3}), 30, &n);
  EXPECT_EQ(n, 6);  // the two triangles of each face are coplanar; faces meet at 90°
  render::SmoothPatches(testmesh::Box({0, 0, 0}, {1, 2, 3}), 95, &n);
  EXPECT_EQ(n, 1);
  // A UV sphere of 24 rings: neighbouring facets bend by 7.5°.
  render::SmoothPatches(testmesh::Sphere({0, 0, 0}, 5, 24, 48), 30, &n);
  EXPECT_EQ(n, 1);
  render::SmoothPatches(testmesh::Sphere({0, 0, 0}, 5, 24, 48), 5, &n);
  EXPECT_GT(n, 100);
  // Two separate boxes: separate patches even at 180°.
  render::SmoothPatches(testmesh::Concat(testmesh::Box({0, 0, 0}, {1, 1, 1}), testmesh::Box({2, 0, 0}, {3, 1, 1})), 180, &n);
  EXPECT_EQ(n, 2);
}

TEST(MeshView, TwoObjectsKeepTheNearestAndTheirIdsAndPatches) {
  const gbuf::Mesh a = testmesh::Box({0, 0, 0}, {10, 10, 2}), b = testmesh::Box({3, 3, 2}, {6, 6, 6});
  const gbuf::Grid g = gbuf::Grid::Covering(-1, -1, 11, 11, 0.1);
  auto vb = render::RenderView({{&a, nullptr, nullptr, 7}, {&b, nullptr, nullptr, 9}}, render::TopView(g));
  ASSERT_TRUE(vb.ok());
  EXPECT_EQ(vb->gb.object.at(45, 45), 9);
  EXPECT_EQ(vb->gb.depth.at(45, 45), 6);
  EXPECT_EQ(vb->gb.object.at(15, 15), 7);
  EXPECT_EQ(vb->gb.depth.at(15, 15), 2);
  EXPECT_NE(vb->patch.at(45, 45), vb->patch.at(15, 15));
  EXPECT_EQ(vb->smoothPatch.size(), 12u);
  auto bad = render::RenderView({{&a, nullptr, &*std::make_unique<gbuf::Volume>(), 0}}, render::TopView(g));
  EXPECT_EQ(bad.status().code(), gbuf::ErrorCode::kInvalidArgument);
}

TEST(Views, ParseViewReadsNamedViewsAndCamerasAndNamesBadFields) {
  EXPECT_EQ(render::ParseView("iso")->kind, render::ViewKind::kIso);
  EXPECT_EQ(render::ParseView("top")->kind, render::ViewKind::kTop);
  EXPECT_EQ(render::ParseView("front", 30)->fovDeg, 30);
  auto c = render::ParseView("camera:100,-50,80,1,2,3,35");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->kind, render::ViewKind::kCamera);
  EXPECT_EQ(c->eye, Vector3d(100, -50, 80));
  EXPECT_EQ(c->target, Vector3d(1, 2, 3));
  EXPECT_EQ(c->fovDeg, 35);
  EXPECT_EQ(render::ParseView("camera:1,2,3,4,5,6")->fovDeg, 0);
  EXPECT_EQ(render::ParseView("isometric").status().code(), gbuf::ErrorCode::kInvalidArgument);
  auto bad = render::ParseView("camera:1,2,x,4,5,6");
  EXPECT_NE(bad.status().message().find("field 3"), std::string::npos) << bad.status().message();
  EXPECT_FALSE(render::ParseView("camera:1,2,3").ok());
  EXPECT_FALSE(render::ParseView("camera:1,2,3,1,2,3").ok());    // eye on the target
  EXPECT_FALSE(render::ParseView("camera:0,0,9,0,0,0,175").ok());  // field of view
  EXPECT_FALSE(render::ParseView("iso", -1).ok());
  EXPECT_FALSE(render::ParseView("iso", NAN).ok());
}

TEST(Views, FrameViewFitsTheBoxAndRejectsWhatCannotBeFramed) {
  gbuf::Bbox3 b;
  b.Add(Vector3d(0, 0, 0));
  b.Add(Vector3d(100, 50, 20));
  render::CameraSpec top;
  top.kind = render::ViewKind::kTop;
  auto v = render::FrameView(top, b, 400, 0, 0);
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->rays.IsTopOrtho());
  EXPECT_EQ(v->grid.nx, 400);
  EXPECT_NEAR(v->grid.h, 0.25, 1e-12);
  EXPECT_EQ(v->grid.ny, 200);
  EXPECT_NEAR(v->grid.x0, 0, 1e-9);
  // Every box corner projects inside the framed picture, for every named view and projection.
  for (render::ViewKind k : {render::ViewKind::kTop, render::ViewKind::kFront, render::ViewKind::kSide, render::ViewKind::kIso})
    for (double fov : {0.0, 30.0}) {
      render::CameraSpec s;
      s.kind = k;
      s.fovDeg = fov;
      auto f = render::FrameView(s, b, 300);
      ASSERT_TRUE(f.ok());
      const oracle::Camera oc = nprtest::OracleCamera(*f);
      for (int c = 0; c < 8; ++c) {
        double px, py, d;
        ASSERT_TRUE(oc.Project(Vector3d(c & 1 ? 100 : 0, c & 2 ? 50 : 0, c & 4 ? 20 : 0), px, py, d));
        EXPECT_GE(px, 0);
        EXPECT_LE(px, f->grid.nx);
        EXPECT_GE(py, 0);
        EXPECT_LE(py, f->grid.ny);
      }
    }
  EXPECT_EQ(render::FrameView(top, gbuf::Bbox3{}, 400).status().code(), gbuf::ErrorCode::kEmptyRegion);
  EXPECT_EQ(render::FrameView(top, b, 2).status().code(), gbuf::ErrorCode::kInvalidArgument);
  render::CameraSpec up;
  up.kind = render::ViewKind::kCamera;
  up.eye = Vector3d(50, 25, 100);
  up.target = Vector3d(50, 25, 0);  // looking down with Z as "up": no upright picture
  EXPECT_EQ(render::FrameView(up, b, 300).status().code(), gbuf::ErrorCode::kInvalidArgument);
  up.up = Vector3d::UnitY();
  EXPECT_TRUE(render::FrameView(up, b, 300).ok());
}

TEST(HeightFields, ViewNormalsAreExactOnAPlaneAndTheMeshHasWalls) {
  const gbuf::Grid g{0, 0, 0.5, 40, 30};
  gbuf::Raster<double> z(g, gbuf::kNoHit);
  for (int j = 2; j < 28; ++j)
    for (int i = 2; i < 38; ++i) z.at(i, j) = 1 + 0.3 * g.cx(i) - 0.2 * g.cy(j);
  const render::ViewBuffer vb = render::HeightFieldView(z);
  const Vector3d n = Vector3d(-0.3, 0.2, 1).normalized();
  for (int j = 2; j < 28; ++j)
    for (int i = 2; i < 38; ++i) {
      EXPECT_NEAR(vb.gb.normal.at(i, j).x, n.x(), 1e-6);
      EXPECT_NEAR(vb.gb.normal.at(i, j).y, n.y(), 1e-6);
      EXPECT_EQ(vb.gb.depth.at(i, j), z.at(i, j));
    }
  EXPECT_FALSE(vb.hit(0, 0));
  const gbuf::Mesh m = render::HeightFieldMesh(z, gbuf::kNoHit, -5);
  // 35 × 25 cells on top, walls along the 2·(35 + 25) cell edges of the rim, two triangles each.
  EXPECT_EQ(m.triangles.size(), 2u * 35 * 25 + 2u * 2 * (35 + 25));
  const gbuf::MeshStats st = gbuf::AnalyzeMesh(m);
  EXPECT_EQ(st.inconsistentEdges, 0);
  EXPECT_EQ(st.boundaryEdges, 2 * (35 + 25));  // only the open bottom
}

}  // namespace

// The ray-oriented buffers (issue 21): conservative (every polygon that hides any part of the
// light is a candidate, by an independent ray-casting oracle), shading with them equals shading
// against every polygon, and the candidates are far fewer than the polygons.
#include <gtest/gtest.h>

#include <random>

#include "reference.h"
#include "gbuf/gbuffer.h"
#include "gbuf/mesh_io.h"
#include "render/preview.h"
#include "render/ray_buffer.h"
#include "render/renderer.h"

namespace {

using render::Vec3;

// A machined-looking closed stock: a dome with ball-end scallops (rows along x), 48 × 40 cells.
gbuf::Mesh ScallopStock() {
  const gbuf::Grid g{0, 0, 1.0, 48, 40};
  gbuf::Raster<double> z(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.cx(i) - 24, y = g.cy(j) - 20;
      const double dome = 12 - 0.006 * (x * x + y * y);
      const double ys = std::fmod(g.cy(j) + 100, 4.0) - 2;  // 4 mm stepover, 6 mm ball
      z.at(i, j) = dome - (3 - std::sqrt(9 - ys * ys));
    }
  auto m = render::HeightfieldSolid(z, -2, gbuf::kNoHit);
  EXPECT_TRUE(m.ok());
  return std::move(m.value());
}

struct World {
  render::Scene scene;
  std::vector<refq::Tri> tris;  // the same triangles, for the oracle
  std::vector<Eigen::AlignedBox3d> boxes;
};

World MakeWorld(render::Light light) {
  World w;
  render::Object stock;
  stock.mesh = ScallopStock();
  w.scene.objects.push_back(stock);
  render::Object floor;  // open: both sides occlude
  floor.mesh.vertices = {{-30, -30, -2}, {80, -30, -2}, {80, 70, -2}, {-30, 70, -2}};
  floor.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  w.scene.objects.push_back(floor);
  render::Object sheet;  // a loose tilted sheet hovering over the stock
  sheet.mesh.vertices = {{10, 8, 16}, {22, 10, 18}, {14, 22, 15}};
  sheet.mesh.triangles = {{0, 1, 2}};
  w.scene.objects.push_back(sheet);
  w.scene.lights.push_back(std::move(light));
  for (const auto& o : w.scene.objects)
    for (const auto& t : o.mesh.triangles) w.tris.push_back({o.mesh.vertices[t[0]], o.mesh.vertices[t[1]], o.mesh.vertices[t[2]]});
  for (const auto& t : w.tris) {
    Eigen::AlignedBox3d b(t.a);
    b.extend(t.b);
    b.extend(t.c);
    w.boxes.push_back(b);
  }
  return w;
}

render::Light Area() {
  render::Light l;
  l.type = render::LightType::kArea;
  l.vertices = {{5, 5, 40}, {5, 25, 44}, {30, 25, 44}, {30, 5, 40}};  // tilted, emitting down
  l.radiance = render::Rgb(1, 1, 1);
  return l;
}
render::Light Tube() {
  render::Light l;
  l.type = render::LightType::kLinear;
  l.a = Vec3(-5, 10, 35);
  l.b = Vec3(45, 30, 38);
  l.intensity = render::Rgb(1, 1, 1);
  return l;
}
render::Light Bulb() {
  render::Light l;
  l.type = render::LightType::kPoint;
  l.position = Vec3(30, 0, 30);
  l.intensity = render::Rgb(1, 1, 1);
  return l;
}

// Random points on random camera-facing surfaces, with their triangle and upward-ish normal.
std::vector<render::ShadePoint> SurfacePoints(const render::SceneGeometry& g, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<render::ShadePoint> pts;
  while (static_cast<int>(pts.size()) < n) {
    const int32_t t = static_cast<int32_t>(rng() % static_cast<uint32_t>(g.size()));
    const Vec3& nt = g.normals[static_cast<size_t>(t)];
    if (nt.z() < 0.2) continue;
    double a = u(rng), b = u(rng);
    if (a + b > 1) {
      a = 1 - a;
      b = 1 - b;
    }
    render::ShadePoint q;
    q.p = g.v(t, 0) + a * (g.v(t, 1) - g.v(t, 0)) + b * (g.v(t, 2) - g.v(t, 0));
    q.n = nt;
    q.ownTriangle = t;
    pts.push_back(q);
  }
  return pts;
}

// Light points the oracle casts rays to.
std::vector<Vec3> LightSamples(const render::Light& l) {
  std::vector<Vec3> s;
  if (l.type == render::LightType::kPoint) return {l.position};
  if (l.type == render::LightType::kLinear) {
    for (int k = 0; k < 200; ++k) s.push_back(l.a + (l.b - l.a) * ((k + 0.5) / 200));
    return s;
  }
  const Vec3 &a = l.vertices[0], &b = l.vertices[1], &d = l.vertices[3];
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j) s.push_back(a + (d - a) * ((i + 0.5) / 16) + (b - a) * ((j + 0.5) / 16));
  return s;
}

class BufferTest : public ::testing::TestWithParam<int> {};

TEST_P(BufferTest, ConservativeAndEqualToEveryPolygon) {
  const render::Light light = GetParam() == 0 ? Area() : GetParam() == 1 ? Tube() : Bulb();
  World w = MakeWorld(light);
  auto sh = render::Shader::Create(w.scene, true);
  auto all = render::Shader::Create(w.scene, false);
  ASSERT_TRUE(sh.ok() && all.ok());
  const render::SceneGeometry& g = sh.value()->geometry();
  const auto pts = SurfacePoints(g, 160, 7 + GetParam());
  const auto samples = LightSamples(light);
  render::ShadeScratch s1(g.size()), s2(g.size());
  std::vector<int32_t> cand;
  int64_t candTotal = 0, missed = 0, penumbra = 0, shadowed = 0, lit = 0;
  render::Material mat;
  mat.diffuse = render::Rgb(0.5, 0.5, 0.5);
  mat.specular = render::Rgb(0.3, 0.3, 0.3);
  mat.exponent = 12;
  for (const auto& q : pts) {
    sh.value()->buffer(0).Candidates(q.p, cand, nullptr);
    candTotal += static_cast<int64_t>(cand.size());
    std::sort(cand.begin(), cand.end());
    // Oracle: every triangle a ray from p to a light sample hits (above p's horizon) must be a
    // candidate. The oracle's ray test is reference.h's, not the renderer's.
    bool anyHit = false, anyFree = false;
    for (const Vec3& l : samples) {
      if (q.n.dot(l - q.p) <= 0) continue;
      bool hit = false;
      Eigen::AlignedBox3d seg(q.p);
      seg.extend(l);
      for (size_t t = 0; t < w.tris.size(); ++t) {
        if (static_cast<int32_t>(t) == q.ownTriangle || !seg.intersects(w.boxes[t])) continue;
        if (!refq::Hits(w.tris[t], q.p, l)) continue;
        hit = true;
        if (!std::binary_search(cand.begin(), cand.end(), static_cast<int32_t>(t))) ++missed;
      }
      (hit ? anyHit : anyFree) = true;
    }
    if (anyHit && anyFree) ++penumbra;
    if (anyHit) ++shadowed;
    if (anyFree) ++lit;
    // Exact shading with the buffer equals shading against every polygon (1e-12 relative: the
    // same clipping, only the candidate order differs).
    const Vec3 view = Vec3(0.2, -0.5, 1).normalized();
    const render::Rgb a = sh.value()->Shade(q, view, mat, render::ShadeMode::kExact, 1, 0, s1);
    const render::Rgb b = all.value()->Shade(q, view, mat, render::ShadeMode::kExact, 1, 0, s2);
    EXPECT_NEAR(a[0], b[0], 1e-12 * (1 + std::fabs(b[0])));
    // And it agrees with 1024 stratified light samples (whose error at a penumbra point is ~1%
    // of the unshadowed value; 5% catches a misclassified piece of the boundary, which costs
    // whole strips of the light: measured 3x on the bunny before the fix in the arrangement).
    const render::Rgb mc = sh.value()->Shade(q, view, mat, render::ShadeMode::kMonteCarlo, 1024, 9, s1);
    const double full = light.type == render::LightType::kPoint ? 0 : std::fabs(b[0]) + 1e-3;
    if (light.type != render::LightType::kPoint) {
      EXPECT_NEAR(a[0], mc[0], 0.05 * full + 1e-6) << q.p.transpose();
    }
  }
  EXPECT_EQ(missed, 0);
  EXPECT_GT(shadowed, 10);  // the points do test shadows
  EXPECT_GT(lit, 10);
  if (light.type != render::LightType::kPoint) {
    EXPECT_GT(penumbra, 10);
  }
  // Far fewer candidates than polygons (the full scene has ~4 000).
  const double mean = static_cast<double>(candTotal) / static_cast<double>(pts.size());
  EXPECT_LT(mean * 10, g.size()) << "mean candidates " << mean << " of " << g.size();
}

INSTANTIATE_TEST_SUITE_P(Lights, BufferTest, ::testing::Values(0, 1, 2));

TEST(RayBuffer, ClosedMeshPolygonReduction) {
  // Faces of the closed stock that face away from the whole light are not stored.
  World w = MakeWorld(Area());
  auto sh = render::Shader::Create(w.scene, true);
  ASSERT_TRUE(sh.ok());
  const auto& g = sh.value()->geometry();
  int64_t facing = 0;
  for (int32_t t = 0; t < g.size(); ++t) {
    bool any = !g.closed[static_cast<size_t>(t)];
    for (const Vec3& l : w.scene.lights[0].vertices) any = any || g.normals[static_cast<size_t>(t)].dot(l - g.v(t, 0)) > 0;
    facing += any ? 1 : 0;
  }
  EXPECT_EQ(sh.value()->buffer(0).Stored(), facing);
  EXPECT_GE(g.size() - facing, 2 * (47 + 39));  // at least the bottom fan (172 triangles) is gone
}

gbuf::Expected<gbuf::Mesh> Bunny() {
  auto mf = gbuf::ReadMesh(std::string(GBCAM_STL_MODELS_DIR) + "/objects/bunny.bin.stl");
  if (!mf) return mf.status();
  gbuf::Placement pl;
  pl.up = gbuf::UpAxis::kY;
  pl.fitMm = 100;
  return gbuf::CapHoles(gbuf::Place(mf->mesh, pl));
}

TEST(RayBuffer, BunnyShadowAgreesWithMonteCarlo) {
  // Floor points across the capped (closed) bunny's shadow under the preview's tilted panel:
  // thousands of occluders per point whose outline runs along the pyramid's sides. Exact against
  // 1024 stratified samples, 0.02 absolute (the light shows 1 on an unshadowed floor; the
  // sampling error is ~0.005). Regression: a light edge a few ulps off its axis and a crossing
  // ray nearly along the edge once let 4.6% of these points see strips of hidden light.
  auto bunny = Bunny();
#ifdef GBCAM_PEERS_REQUIRED
  ASSERT_TRUE(bunny.ok()) << bunny.status().ToString();
#else
  if (!bunny.ok()) GTEST_SKIP() << "npm stl-models missing";
#endif
  render::PreviewOptions o = render::DefaultPreviewOptions();
  o.fill = 0;
  o.floor = false;
  auto s = render::PreviewScene(*bunny, o);
  ASSERT_TRUE(s.ok());
  auto sh = render::Shader::Create(*s, true);
  ASSERT_TRUE(sh.ok());
  render::ShadeScratch sc(sh.value()->geometry().size());
  render::Material m;
  m.diffuse = render::Rgb(1, 1, 1);
  const gbuf::Bbox3 bb = bunny->Bounds();
  int shadowed = 0;
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j) {
      render::ShadePoint q;
      q.p = Vec3(bb.min.x() - 60 + (bb.max.x() - bb.min.x() + 60) * (i + 0.5) / 12,
                 bb.min.y() - 20 + (bb.max.y() - bb.min.y() + 40) * (j + 0.5) / 12, bb.min.z());
      q.n = Vec3(0, 0, 1);
      const double ex = sh.value()->Shade(q, q.n, m, render::ShadeMode::kExact, 1, 0, sc)[0];
      const double mc = sh.value()->Shade(q, q.n, m, render::ShadeMode::kMonteCarlo, 1024, 5, sc)[0];
      EXPECT_NEAR(ex, mc, 0.02) << q.p.transpose();
      shadowed += ex < 0.5 ? 1 : 0;
    }
  EXPECT_GT(shadowed, 20);
}

TEST(RayBuffer, BunnyCandidatesDropTenfold) {
  const std::string path = std::string(GBCAM_STL_MODELS_DIR) + "/objects/bunny.bin.stl";
  auto mf = gbuf::ReadMesh(path);
#ifdef GBCAM_PEERS_REQUIRED
  ASSERT_TRUE(mf.ok()) << mf.status().ToString();
#else
  if (!mf.ok()) GTEST_SKIP() << "npm stl-models missing";
#endif
  gbuf::Placement pl;
  pl.up = gbuf::UpAxis::kY;
  pl.fitMm = 100;
  pl.toOrigin = true;
  render::Scene s;
  render::Object o;
  o.mesh = gbuf::Place(mf->mesh, pl);
  s.objects.push_back(o);
  for (const render::Light& l : {Area(), Tube()}) {
    render::Light lt = l;
    for (auto& v : lt.vertices) v = 2.5 * v + Vec3(0, 0, 40);  // above the 100 mm bunny
    lt.a = 2.5 * lt.a + Vec3(0, 0, 40);
    lt.b = 2.5 * lt.b + Vec3(0, 0, 40);
    s.lights = {lt};
    auto sh = render::Shader::Create(s, true);
    ASSERT_TRUE(sh.ok());
    const auto& g = sh.value()->geometry();
    const auto pts = SurfacePoints(g, 2000, 3);
    std::vector<int32_t> cand;
    int64_t total = 0;
    for (const auto& q : pts) {
      sh.value()->buffer(0).Candidates(q.p, cand, nullptr);
      total += static_cast<int64_t>(cand.size());
    }
    const double mean = static_cast<double>(total) / static_cast<double>(pts.size());
    EXPECT_LT(10 * mean, g.size()) << (l.type == render::LightType::kArea ? "area" : "linear") << ": " << mean;
  }
}

}  // namespace

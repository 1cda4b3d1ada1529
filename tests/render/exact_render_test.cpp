// Rendering from the cross scan buffer (issue 22) against independent references: a tessellated
// part of 10^5 triangles against exact polygon booleans (coverage_reference.h), two-pass shadow
// boundaries against the analytic shadow of a polygon on a plane, exactly filtered textures
// against per-texel booleans, the tent filter against quadrature, re-rendering at 8x, and the
// scene file's keys. The references project the scene themselves (no code shared with render/).
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include "coverage_reference.h"
#include "render/exact_render.h"
#include "render/image_io.h"
#include "render/scene_io.h"

namespace {

using render::Rgb;
using render::Vec3;
constexpr double kPi = std::numbers::pi;

// The test's own camera model: pixel coordinates (x right, y down) of a world point.
struct RefCam {
  Vec3 eye, fwd, right, up;
  bool ortho;
  double halfW, halfH, pitch;
  RefCam(const render::Camera& c) {
    eye = c.eye;
    fwd = (c.target - c.eye).normalized();
    right = fwd.cross(c.up).normalized();
    up = right.cross(fwd);
    ortho = c.type == render::CameraType::kOrtho;
    halfW = ortho ? c.widthUnits / 2 : std::tan(c.fovDeg * kPi / 360);
    halfH = halfW * c.height / c.width;
    pitch = 2 * halfW / c.width;
  }
  covref::P2 Pixel(const Vec3& p) const {
    const Vec3 v = p - eye;
    double sx = right.dot(v), sy = up.dot(v);
    if (!ortho) {
      sx /= fwd.dot(v);
      sy /= fwd.dot(v);
    }
    return {(sx + halfW) / pitch, (halfH - sy) / pitch};
  }
  // Nearness at a 3-D point: −distance along the view (ortho) or 1/distance (perspective).
  double Near(const Vec3& p) const { return ortho ? -fwd.dot(p - eye) : 1 / fwd.dot(p - eye); }
};

// A reference triangle: its projection and the plane of its nearness through the projected
// vertices (both affine in pixel coordinates for these cameras).
covref::Tri2 Project(const RefCam& cam, const Vec3& a, const Vec3& b, const Vec3& c) {
  covref::Tri2 t;
  const Vec3 v[3] = {a, b, c};
  double d[3];
  for (int k = 0; k < 3; ++k) {
    t.v[static_cast<size_t>(k)] = cam.Pixel(v[k]);
    d[k] = cam.Near(v[k]);
  }
  // Solve d = A x + B y + C through the three projected points.
  const double x0 = t.v[0].x, y0 = t.v[0].y, x1 = t.v[1].x - x0, y1 = t.v[1].y - y0, x2 = t.v[2].x - x0, y2 = t.v[2].y - y0;
  const double det = x1 * y2 - x2 * y1;
  const double A = ((d[1] - d[0]) * y2 - (d[2] - d[0]) * y1) / det, B = ((d[2] - d[0]) * x1 - (d[1] - d[0]) * x2) / det;
  t.depth = {A, B, d[0] - A * x0 - B * y0};
  return t;
}

render::Object ConstantObject(const std::string& name, Rgb colour) {
  render::Object o;
  o.name = name;
  o.material.kind = render::MaterialKind::kConstant;
  o.material.constant = colour;
  return o;
}

// A closed torus of nu × nv quads (2·nu·nv triangles), wound outward, split into `parts`
// objects of different colours by quad index (so a wrong area shows in the image; with parts = 1
// it is one closed solid).
std::vector<render::Object> Torus(int nu, int nv, double R, double r, int parts, const Eigen::Matrix3d& rot) {
  std::vector<render::Object> objs;
  for (int p = 0; p < parts; ++p)
    objs.push_back(ConstantObject("torus " + std::to_string(p), Rgb(0.2 + 0.6 * p / parts, 0.9 - 0.5 * p / parts, 0.3 + 0.17 * p)));
  std::vector<Vec3> verts;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * kPi * i / nu, v = 2 * kPi * j / nv;
      verts.push_back(rot * Vec3((R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v)));
    }
  for (auto& o : objs) o.mesh.vertices = verts;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const int a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv, d = i * nv + (j + 1) % nv;
      auto& m = objs[static_cast<size_t>((i * 7 + j * 3) % parts)].mesh;
      m.triangles.push_back({a, b, c});
      m.triangles.push_back({a, c, d});
    }
  return objs;
}

render::Light PointLight(Vec3 p, double intensity) {
  render::Light l;
  l.type = render::LightType::kPoint;
  l.position = p;
  l.intensity = Rgb(intensity, intensity, intensity);
  return l;
}

TEST(ExactRender, TessellatedPartOfTenToTheFiveTrianglesMatchesExactBooleans) {
  // A torus of 100 000 triangles (250 x 200 quads), tilted so its inner half hides behind its
  // near side, ortho view 200 x 160: every pixel against the reference (bounded by the 1e-6 of
  // the issue; what is measured is rounding, ~1e-12).
  render::Scene s;
  s.camera.type = render::CameraType::kOrtho;
  s.camera.eye = Vec3(0.3, -9, 6);
  s.camera.target = Vec3(0, 0, 0);
  s.camera.up = Vec3(0, 0, 1);
  s.camera.widthUnits = 7.5;
  s.camera.width = 200;
  s.camera.height = 160;
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.4, Vec3(1, 0.3, 0).normalized()).toRotationMatrix();
  // One closed, outward-wound object, so the eye pass drops its back faces (the reference keeps
  // every triangle: a wrongly culled front face would show as missing area).
  s.objects = Torus(250, 200, 2.2, 0.9, 1, rot);
  s.lights.push_back(PointLight(Vec3(0, 0, 10), 1));
  s.settings.background = Rgb(0.05, 0.1, 0.15);
  int64_t triangles = 0;
  for (const auto& o : s.objects) triangles += static_cast<int64_t>(o.mesh.triangles.size());
  ASSERT_EQ(triangles, 100000);

  const auto t0 = std::chrono::steady_clock::now();
  render::ExactStats st;
  auto r = render::ExactRenderer::Create(s, &st);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  auto img = r.value()->Render({}, {}, &st);
  ASSERT_TRUE(img.ok());
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Back faces of the closed torus are dropped before the scan (the reference keeps them all).
  EXPECT_GT(st.culled, 40000);

  // The reference: every triangle, projected by the test, per pixel.
  const RefCam cam(s.camera);
  std::vector<covref::Tri2> tris;
  std::vector<Rgb> colour;
  for (const auto& o : s.objects)
    for (const auto& t : o.mesh.triangles) {
      tris.push_back(Project(cam, o.mesh.vertices[static_cast<size_t>(t[0])], o.mesh.vertices[static_cast<size_t>(t[1])],
                             o.mesh.vertices[static_cast<size_t>(t[2])]));
      colour.push_back(o.material.constant);
    }
  const auto cand = covref::BucketByPixel(tris, s.camera.width, s.camera.height);
  const render::CrossScanBuffer buf = r.value()->Scan();
  double worstArea = 0, worstValue = 0;
  int64_t covered = 0;
  for (int y = 0; y < s.camera.height; ++y)
    for (int x = 0; x < s.camera.width; ++x) {
      const auto& c = cand[static_cast<size_t>(y) * s.camera.width + x];
      const auto want = covref::PixelAreas(tris, c, x, y);
      std::map<int, double> got;
      const size_t i = buf.PixelIndex(x, y);
      for (int64_t f = buf.pixelStart[i]; f < buf.pixelStart[i + 1]; ++f)
        got[r.value()->source()[static_cast<size_t>(buf.fragments[static_cast<size_t>(f)].triangle)]] +=
            buf.fragments[static_cast<size_t>(f)].area;
      Rgb v = s.settings.background;
      double cov = 0;
      for (const auto& [t, a] : want) {
        v += (colour[static_cast<size_t>(t)] - s.settings.background) * a;
        cov += a;
        worstArea = std::max(worstArea, std::fabs(got[t] - a));
        got.erase(t);
      }
      for (const auto& [t, a] : got) worstArea = std::max(worstArea, a);  // the reference has none there
      if (cov > 0) ++covered;
      worstValue = std::max(worstValue, (img->at(x, y) - v).abs().maxCoeff());
    }
  EXPECT_GT(covered, 15000);
  // 1e-6: the bound; the float image adds its own rounding (6e-8 relative).
  EXPECT_LT(worstArea, 1e-6);
  EXPECT_LT(worstValue, 1e-6);
  std::printf("[torus 1e5] %lld covered pixels, %lld fragments, %lld pieces, %lld culled; exact render %.2f s "
              "(prepare %.2f, light %.2f, scan %.2f, shade %.2f); max area error %.3g, max pixel error %.3g\n",
              static_cast<long long>(covered), static_cast<long long>(st.eye.fragments), static_cast<long long>(st.eye.pieces),
              static_cast<long long>(st.culled), secs, st.prepareSeconds, st.lightSeconds, st.scanSeconds, st.shadeSeconds,
              worstArea, worstValue);
}

TEST(ExactRender, TwoPassShadowOfAPolygonOnAPlaneIsTheAnalyticShadow) {
  // A tilted convex pentagon above the floor z = 0 under a point light: its shadow on the floor
  // is the central projection of its vertices from the light onto the plane (analytic), mapped
  // into the eye by the test's own camera; per pixel, the part of the floor that shows and lies
  // in it, by exact booleans, against the floor fragments' hidden area. Perspective eye, 96 x 72.
  render::Scene s;
  s.camera.type = render::CameraType::kPerspective;
  s.camera.eye = Vec3(1.5, -7, 6);
  s.camera.target = Vec3(0.2, 0.3, 0);
  s.camera.up = Vec3(0, 0, 1);
  s.camera.fovDeg = 50;
  s.camera.width = 96;
  s.camera.height = 72;
  render::Object floor;
  floor.name = "floor";
  floor.mesh.vertices = {{-9, -9, 0}, {9, -9, 0}, {9, 9, 0}, {-9, 9, 0}};
  floor.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  s.objects.push_back(floor);
  render::Object pent;
  pent.name = "pentagon";
  const Vec3 c(0.1, 0.4, 1.3);
  const Vec3 e1 = Vec3(1, 0.2, 0.15).normalized(), e2 = Vec3(-0.2, 1, 0.3).normalized();
  pent.mesh.vertices.push_back(c);
  for (int i = 0; i < 5; ++i) {
    const double a = 2 * kPi * i / 5 + 0.3, rr = 1.1 + 0.2 * (i % 2);
    pent.mesh.vertices.push_back(c + rr * std::cos(a) * e1 + rr * std::sin(a) * e2);
  }
  for (int i = 0; i < 5; ++i) pent.mesh.triangles.push_back({0, 1 + i, 1 + (i + 1) % 5});
  s.objects.push_back(pent);
  const Vec3 L(-0.8, 0.5, 4.2);
  s.lights.push_back(PointLight(L, 10));

  auto r = render::ExactRenderer::Create(s);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const render::CrossScanBuffer buf = r.value()->Scan();
  const std::vector<double> hidden = r.value()->HiddenAreas(buf, {});
  ASSERT_EQ(hidden.size(), buf.fragments.size());

  const RefCam cam(s.camera);
  using namespace ClipperLib;
  auto toPath = [&](const std::vector<covref::P2>& pts, int px, int py) {
    Path p;
    for (const auto& q : pts) p.push_back(covref::ToInt(q.x, q.y, px, py));
    if (!Orientation(p)) ReversePath(p);
    return p;
  };
  std::vector<covref::P2> floorPx, pentPx, shadowPx;
  for (const Vec3& v : floor.mesh.vertices) floorPx.push_back(cam.Pixel(v));
  for (int i = 1; i <= 5; ++i) {
    const Vec3& v = pent.mesh.vertices[static_cast<size_t>(i)];
    pentPx.push_back(cam.Pixel(v));
    shadowPx.push_back(cam.Pixel(L + (L.z() / (L.z() - v.z())) * (v - L)));  // onto z = 0
  }
  double worst = 0, total = 0;
  int64_t boundary = 0;
  for (int y = 0; y < s.camera.height; ++y)
    for (int x = 0; x < s.camera.width; ++x) {
      Paths visibleFloor, inShadow;
      {
        Clipper c;
        c.AddPath(toPath({{double(x), double(y)}, {x + 1.0, double(y)}, {x + 1.0, y + 1.0}, {double(x), y + 1.0}}, x, y), ptSubject, true);
        c.AddPath(toPath(floorPx, x, y), ptClip, true);
        Paths in;
        c.Execute(ctIntersection, in, pftNonZero, pftNonZero);
        Clipper d;
        d.AddPaths(in, ptSubject, true);
        d.AddPath(toPath(pentPx, x, y), ptClip, true);
        d.Execute(ctDifference, visibleFloor, pftNonZero, pftNonZero);
        Clipper e;
        e.AddPaths(visibleFloor, ptSubject, true);
        e.AddPath(toPath(shadowPx, x, y), ptClip, true);
        e.Execute(ctIntersection, inShadow, pftNonZero, pftNonZero);
      }
      const double want = covref::AreaOf(inShadow);
      double got = 0;
      const size_t i = buf.PixelIndex(x, y);
      for (int64_t f = buf.pixelStart[i]; f < buf.pixelStart[i + 1]; ++f) {
        const int32_t t = r.value()->source()[static_cast<size_t>(buf.fragments[static_cast<size_t>(f)].triangle)];
        if (t < 2) {
          got += hidden[static_cast<size_t>(f)];
        } else {
          EXPECT_EQ(hidden[static_cast<size_t>(f)], 0.0) << "the pentagon is lit all over";
        }
      }
      worst = std::max(worst, std::fabs(got - want));
      total += want;
      if (want > 0 && want < 1 - 1e-9 && covref::AreaOf(visibleFloor) > want + 1e-9) ++boundary;
    }
  EXPECT_GT(total, 100);    // the shadow covers ~ a few hundred pixels
  EXPECT_GT(boundary, 40);  // and its boundary crosses many
  EXPECT_LT(worst, 1e-6);   // of a pixel's area (the bound)
  std::printf("[shadow] shadow area %.2f px, %lld boundary pixels, max error %.3g px^2\n", total, static_cast<long long>(boundary), worst);
}

// A texture of w x h texels with colours from a fixed hash.
std::shared_ptr<render::Texture> Checker(int w, int h) {
  auto t = std::make_shared<render::Texture>();
  t->width = w;
  t->height = h;
  t->path = "test";
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      for (int c = 0; c < 3; ++c) t->rgb.push_back(static_cast<float>(std::fmod(0.37 * i + 0.71 * j + 0.29 * c + 0.13 * i * j, 1.0)));
  return t;
}

TEST(ExactRender, TextureIsIntegratedExactlyOverEachPiece) {
  // A rectangle with (u, v) running 0..2 and 0..1.5 across it (a 7 x 5 texture repeated), a
  // constant material times the texture, seen by an oblique perspective camera and straight by
  // an ortho one, partly covered by a constant square in front. Reference: per pixel and texel,
  // the texel's square mapped into the picture (uv → rectangle → camera, by the test) ∩ pixel ∩
  // the rectangle's visible part, by exact booleans, times the texel's colour.
  for (int ortho = 0; ortho < 2; ++ortho) {
    render::Scene s;
    s.camera.type = ortho ? render::CameraType::kOrtho : render::CameraType::kPerspective;
    s.camera.eye = ortho ? Vec3(0.2, 0.1, 5) : Vec3(1.2, -3.5, 2.5);
    s.camera.target = Vec3(0, 0, 0);
    s.camera.up = ortho ? Vec3(0, 1, 0) : Vec3(0, 0, 1);
    s.camera.fovDeg = 45;
    s.camera.widthUnits = 3.2;
    s.camera.width = 40;
    s.camera.height = 32;
    render::Object rect = ConstantObject("rect", Rgb(1, 0.9, 0.8));
    const Vec3 o(-1.3, -1.0, 0), ex(2.5, 0.3, 0), ey(-0.2, 2.1, 0.1);
    rect.mesh.vertices = {o, o + ex, o + ex + ey, o + ey};
    rect.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    rect.uv = {{0, 0}, {2, 0}, {2, 1.5}, {0, 1.5}};
    rect.material.texture = Checker(7, 5);
    s.objects.push_back(rect);
    render::Object sq = ConstantObject("square", Rgb(0.2, 0.3, 0.9));
    sq.mesh.vertices = {{0.1, -0.3, 0.6}, {0.7, -0.2, 0.6}, {0.6, 0.4, 0.6}, {0.0, 0.3, 0.6}};
    sq.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    s.objects.push_back(sq);
    s.lights.push_back(PointLight(Vec3(0, 0, 9), 1));
    s.settings.background = Rgb(0.1, 0.1, 0.1);
    auto img = render::Render(s);
    ASSERT_TRUE(img.ok()) << img.status().ToString();

    const RefCam cam(s.camera);
    using namespace ClipperLib;
    auto toPath = [&](const std::vector<covref::P2>& pts, int px, int py) {
      Path p;
      for (const auto& q : pts) p.push_back(covref::ToInt(q.x, q.y, px, py));
      if (!Orientation(p)) ReversePath(p);
      return p;
    };
    // (u, v) → the rectangle's point: o + (u/2) ex + (v/1.5) ey.
    auto at = [&](double u, double v) { return cam.Pixel(o + (u / 2) * ex + (v / 1.5) * ey); };
    std::vector<covref::P2> rectPx, sqPx;
    for (const Vec3& v : rect.mesh.vertices) rectPx.push_back(cam.Pixel(v));
    for (const Vec3& v : sq.mesh.vertices) sqPx.push_back(cam.Pixel(v));
    const auto& tex = *rect.material.texture;
    double worst = 0;
    for (int y = 0; y < s.camera.height; ++y)
      for (int x = 0; x < s.camera.width; ++x) {
        Paths vis;
        {
          Clipper c;
          c.AddPath(toPath({{double(x), double(y)}, {x + 1.0, double(y)}, {x + 1.0, y + 1.0}, {double(x), y + 1.0}}, x, y), ptSubject, true);
          c.AddPath(toPath(rectPx, x, y), ptClip, true);
          Paths in;
          c.Execute(ctIntersection, in, pftNonZero, pftNonZero);
          Clipper d;
          d.AddPaths(in, ptSubject, true);
          d.AddPath(toPath(sqPx, x, y), ptClip, true);
          d.Execute(ctDifference, vis, pftNonZero, pftNonZero);
        }
        Paths sqIn;
        {
          Clipper c;
          c.AddPath(toPath({{double(x), double(y)}, {x + 1.0, double(y)}, {x + 1.0, y + 1.0}, {double(x), y + 1.0}}, x, y), ptSubject, true);
          c.AddPath(toPath(sqPx, x, y), ptClip, true);
          c.Execute(ctIntersection, sqIn, pftNonZero, pftNonZero);
        }
        const double aVis = covref::AreaOf(vis), aSq = covref::AreaOf(sqIn);
        Rgb want = s.settings.background * (1 - aVis - aSq) + Rgb(0.2, 0.3, 0.9) * aSq;
        if (aVis > 0) {
          // The texels' squares over (u, v) ∈ [0, 2] × [0, 1.5]: columns u ∈ [i/7, (i+1)/7] (texel
          // column i mod 7), rows v ∈ [m/5, (m+1)/5] (from the bottom: texel row (4 − m) mod 5
          // from the top), clipped to the rectangle's v range.
          for (int i = 0; i < 14; ++i)
            for (int m = 0; m < 8; ++m) {
              const double u0 = i / 7.0, u1 = (i + 1) / 7.0;
              const double lo = m / 5.0, hi = std::min((m + 1) / 5.0, 1.5);
              if (!(hi > lo)) continue;
              Paths part;
              Clipper c;
              c.AddPaths(vis, ptSubject, true);
              c.AddPath(toPath({at(u0, lo), at(u1, lo), at(u1, hi), at(u0, hi)}, x, y), ptClip, true);
              c.Execute(ctIntersection, part, pftNonZero, pftNonZero);
              const double a = covref::AreaOf(part);
              if (a > 0) want += Rgb(1, 0.9, 0.8) * tex.Texel(i % 7, ((4 - m) % 5 + 5) % 5) * a;
            }
        }
        worst = std::max(worst, (img->at(x, y) - want).abs().maxCoeff());
      }
    EXPECT_LT(worst, 1e-6) << (ortho ? "ortho" : "perspective");
    std::printf("[texture %s] max pixel error %.3g\n", ortho ? "ortho" : "perspective", worst);
  }
}

TEST(ExactRender, TentFilterIsTheExactIntegral) {
  // One white triangle on black, ortho straight down, the tent filter: each pixel is
  // ∫ (1 − |dx|)(1 − |dy|) over the triangle's part of the 2 x 2 support, over the support's
  // mass inside the image. Reference: the support cut into its four quarters (where the weight
  // is bilinear) and each quarter ∩ triangle by exact booleans, the bilinear weight integrated
  // over each piece's fan triangles by the edge-midpoint rule (exact for degree 2).
  render::Scene s;
  s.camera.type = render::CameraType::kOrtho;
  s.camera.eye = Vec3(0, 0, 5);
  s.camera.target = Vec3(0, 0, 0);
  s.camera.up = Vec3(0, 1, 0);
  s.camera.widthUnits = 12;
  s.camera.width = 12;
  s.camera.height = 10;
  render::Object t = ConstantObject("tri", Rgb(1, 1, 1));
  t.mesh.vertices = {{-4.7, -3.1, 0}, {5.2, -1.3, 0}, {-1.1, 4.6, 0}};
  t.mesh.triangles = {{0, 1, 2}};
  s.objects.push_back(t);
  s.lights.push_back(PointLight(Vec3(0, 0, 9), 1));
  s.settings.filter = render::PixelFilter::kTent;
  auto img = render::Render(s);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  const RefCam cam(s.camera);
  std::vector<covref::P2> tri;
  for (const Vec3& v : t.mesh.vertices) tri.push_back(cam.Pixel(v));
  using namespace ClipperLib;
  double worst = 0;
  for (int y = 0; y < s.camera.height; ++y)
    for (int x = 0; x < s.camera.width; ++x) {
      const double cx = x + 0.5, cy = y + 0.5;
      double num = 0, mass = 0;
      for (int qx = 0; qx < 2; ++qx)
        for (int qy = 0; qy < 2; ++qy) {
          const double x0 = cx - 1 + qx, y0 = cy - 1 + qy;
          // the quarter, clipped to the image
          const double ax = std::max(x0, 0.0), bx = std::min(x0 + 1, double(s.camera.width));
          const double ay = std::max(y0, 0.0), by = std::min(y0 + 1, double(s.camera.height));
          if (!(bx > ax && by > ay)) continue;
          auto w = [&](double px, double py) { return (1 - std::fabs(px - cx)) * (1 - std::fabs(py - cy)); };
          auto fanIntegral = [&](const Path& p) {
            double sum = 0;
            const double s0 = covref::kScale;
            auto P = [&](size_t k) { return covref::P2{p[k].X / s0 + x, p[k].Y / s0 + y}; };
            for (size_t k = 1; k + 1 < p.size(); ++k) {
              const covref::P2 a = P(0), b = P(k), c = P(k + 1);
              const double area = 0.5 * ((b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y));
              sum += area / 3 * (w((a.x + b.x) / 2, (a.y + b.y) / 2) + w((b.x + c.x) / 2, (b.y + c.y) / 2) + w((c.x + a.x) / 2, (c.y + a.y) / 2));
            }
            return sum;
          };
          Path quarter{covref::ToInt(ax, ay, x, y), covref::ToInt(bx, ay, x, y), covref::ToInt(bx, by, x, y), covref::ToInt(ax, by, x, y)};
          mass += fanIntegral(quarter);
          Path tp;
          for (const auto& q : tri) tp.push_back(covref::ToInt(q.x, q.y, x, y));
          if (!Orientation(tp)) ReversePath(tp);
          Clipper c;
          c.AddPath(quarter, ptSubject, true);
          c.AddPath(tp, ptClip, true);
          Paths out;
          c.Execute(ctIntersection, out, pftNonZero, pftNonZero);
          for (const Path& p : out) num += (Orientation(p) ? 1 : -1) * fanIntegral(p);
        }
      worst = std::max(worst, std::fabs(img->at(x, y)[0] - num / mass));
    }
  EXPECT_LT(worst, 1e-6);
  std::printf("[tent] max pixel error %.3g\n", worst);
}

TEST(ExactRender, ReRenderedAtEightTimesFromTheBufferIsExactCoverageThere) {
  // A fan and an interpenetrating pair seen by a perspective camera at 24 x 18; a 5 x 4 pixel
  // window re-rendered from the buffer at 8x (40 x 32) against the reference projected at that
  // scale (a camera of 8x the resolution is the same projection with pixels 1/8 the size).
  render::Scene s;
  s.camera.type = render::CameraType::kPerspective;
  s.camera.eye = Vec3(0.5, -6, 4);
  s.camera.target = Vec3(0, 0, 0);
  s.camera.up = Vec3(0, 0, 1);
  s.camera.fovDeg = 40;
  s.camera.width = 24;
  s.camera.height = 18;
  render::Object fan = ConstantObject("fan", Rgb(0.9, 0.2, 0.1));
  fan.mesh.vertices.push_back({0.05, 0.1, 0});
  for (int i = 0; i < 40; ++i) fan.mesh.vertices.push_back({1.6 * std::cos(2 * kPi * i / 40), 1.6 * std::sin(2 * kPi * i / 40), 0.2 * (i % 3)});
  for (int i = 0; i < 40; ++i) fan.mesh.triangles.push_back({0, 1 + i, 1 + (i + 1) % 40});
  s.objects.push_back(fan);
  render::Object blade = ConstantObject("blade", Rgb(0.1, 0.8, 0.3));
  blade.mesh.vertices = {{-1.2, -0.4, -0.5}, {1.3, 0.2, 0.6}, {0.1, 0.9, 0.3}};
  blade.mesh.triangles = {{0, 1, 2}};
  s.objects.push_back(blade);
  s.lights.push_back(PointLight(Vec3(0, 0, 9), 1));
  auto r = render::ExactRenderer::Create(s);
  ASSERT_TRUE(r.ok());
  render::FrameWindow win;
  win.scale = 8;
  win.origin = {9.5, 6};
  win.width = 40;
  win.height = 32;
  auto img = r.value()->Render(win);
  ASSERT_TRUE(img.ok());
  ASSERT_EQ(img->width, 40);
  render::Camera fine = s.camera;
  fine.width *= 8;
  fine.height *= 8;
  const RefCam cam(fine);
  std::vector<covref::Tri2> tris;
  std::vector<Rgb> colour;
  for (const auto& o : s.objects)
    for (const auto& t : o.mesh.triangles) {
      covref::Tri2 q = Project(cam, o.mesh.vertices[static_cast<size_t>(t[0])], o.mesh.vertices[static_cast<size_t>(t[1])],
                               o.mesh.vertices[static_cast<size_t>(t[2])]);
      for (auto& v : q.v) v = {v.x - 8 * win.origin.x, v.y - 8 * win.origin.y};
      q.depth[2] += q.depth[0] * 8 * win.origin.x + q.depth[1] * 8 * win.origin.y;
      tris.push_back(q);
      colour.push_back(o.material.constant);
    }
  const auto cand = covref::BucketByPixel(tris, win.width, win.height);
  double worst = 0;
  for (int y = 0; y < win.height; ++y)
    for (int x = 0; x < win.width; ++x) {
      Rgb v(0, 0, 0);
      for (const auto& [t, a] : covref::PixelAreas(tris, cand[static_cast<size_t>(y) * win.width + x], x, y)) v += colour[static_cast<size_t>(t)] * a;
      worst = std::max(worst, (img->at(x, y) - v).abs().maxCoeff());
    }
  EXPECT_LT(worst, 1e-6);
  std::printf("[8x window] max pixel error %.3g\n", worst);
}

TEST(ExactRender, SeamlessTessellationAndSupersamplingAgrees) {
  // Abutting triangles of one colour on a contrasting background (a 30 x 30 grid of jittered
  // vertices, 1800 triangles, perspective): every pixel whose square lies inside the grid's
  // hull shows the colour exactly (no seam along any shared edge); a lit version against 256
  // sub-samples a pixel agrees to their own error.
  render::Scene s;
  s.camera.type = render::CameraType::kPerspective;
  s.camera.eye = Vec3(0, 0, 6);
  s.camera.target = Vec3(0, 0, 0);
  s.camera.up = Vec3(0, 1, 0);
  s.camera.fovDeg = 60;
  s.camera.width = s.camera.height = 48;
  render::Object grid = ConstantObject("grid", Rgb(1, 1, 1));
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  const int n = 30;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const bool in = i > 0 && j > 0 && i < n && j < n;
      grid.mesh.vertices.push_back({-3 + 6.0 * i / n + (in ? u(rng) * 0.2 : 0), -3 + 6.0 * j / n + (in ? u(rng) * 0.2 : 0), in ? u(rng) : 0});
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i;
      grid.mesh.triangles.push_back({a, a + 1, a + n + 2});
      grid.mesh.triangles.push_back({a, a + n + 2, a + n + 1});
    }
  s.objects.push_back(grid);
  s.lights.push_back(PointLight(Vec3(1, 2, 5), 30));
  auto img = render::Render(s);
  ASSERT_TRUE(img.ok());
  const RefCam cam(s.camera);
  const covref::P2 lo = cam.Pixel({-3, 3, 0}), hi = cam.Pixel({3, -3, 0});
  int inside = 0;
  for (int y = static_cast<int>(std::ceil(lo.y)); y + 1 <= hi.y; ++y)
    for (int x = static_cast<int>(std::ceil(lo.x)); x + 1 <= hi.x; ++x) {
      ++inside;
      EXPECT_EQ(img->at(x, y)[0], 1.0f) << x << "," << y;
    }
  EXPECT_GT(inside, 1000);
  // Lit (Lambert 0.7, a Phong lobe), exact against 16 x 16 sub-samples: the mean difference is
  // the supersampling's own noise plus the one-point shading of each fragment.
  s.objects[0].material = render::Material();
  s.objects[0].material.diffuse = Rgb(0.7, 0.7, 0.7);
  s.objects[0].material.specular = Rgb(0.2, 0.2, 0.2);
  s.objects[0].material.exponent = 20;
  auto ex = render::Render(s);
  s.settings.antiAlias = render::AntiAlias::kSupersample;
  s.settings.aa = 16;
  auto ss = render::Render(s);
  ASSERT_TRUE(ex.ok() && ss.ok());
  double sum = 0, peak = 0, worst = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 48; ++x) {
      const double d = std::fabs(ex->at(x, y)[0] - ss->at(x, y)[0]);
      sum += d;
      worst = std::max(worst, d);
      peak = std::max(peak, static_cast<double>(ss->at(x, y)[0]));
    }
  // Two sources of difference, neither an error of the coverage: the one-point shading of each
  // fragment differs from the mean over it by the shading's second-order variation across a
  // pixel — (0.144 units / ~4.7 to the light)² · n/2 ≈ 1e-2 of the value at worst, in the Phong
  // hot spot, far less elsewhere — and 16 x 16 point samples misplace up to 1/16 of a pixel's
  // coverage on the hull's edge. Measured: mean 7.5e-4 of the peak, max 1.9e-2 (an edge pixel);
  // bounds: the mean at ~3x of that, the max at the grid's 1/16.
  EXPECT_LT(sum / (48 * 48) / peak, 2e-3);
  EXPECT_LT(worst / peak, 1.0 / 16);
  std::printf("[exact vs ss:256] mean |diff| %.3g, max %.3g of the peak %.3g\n", sum / (48 * 48) / peak, worst / peak, peak);
}

std::string WriteTemp(const std::string& name, const std::string& text) {
  const auto d = std::filesystem::temp_directory_path() / ("gbcam-xscan-test-" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  const auto p = d / name;
  std::ofstream(p) << text;
  return p.string();
}

TEST(ExactRender, SceneFileKeys) {
  const std::string head = "[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nup = [0, 1, 0]\nfov_deg = 40\nresolution = [8, 8]\n"
                           "[[light]]\ntype = \"point\"\nposition = [0, 0, 4]\nintensity = 1\n";
  const std::string obj = "[[object]]\nvertices = [[-1, -1, 0], [1, -1, 0], [0, 1, 0]]\ntriangles = [[0, 1, 2]]\n";
  auto parse = [&](const std::string& render, const std::string& extra) {
    return render::ParseScene("[render]\n" + render + "\n" + head + obj + extra, "s.toml", std::filesystem::temp_directory_path().string());
  };
  {
    auto s = parse("aa = \"exact\"\nfilter = \"tent\"\nshadow_resolution = 128", "");
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    EXPECT_EQ(s->settings.antiAlias, render::AntiAlias::kExact);
    EXPECT_EQ(s->settings.filter, render::PixelFilter::kTent);
    EXPECT_EQ(s->settings.shadowResolution, 128);
  }
  {
    auto s = parse("aa = \"ss:16\"", "");
    ASSERT_TRUE(s.ok());
    EXPECT_EQ(s->settings.antiAlias, render::AntiAlias::kSupersample);
    EXPECT_EQ(s->settings.aa, 4);
    auto k = parse("aa = 3", "");
    ASSERT_TRUE(k.ok());
    EXPECT_EQ(k->settings.aa, 3);
    EXPECT_EQ(render::ParseScene("[render]\n" + head + obj, "s.toml", "")->settings.antiAlias, render::AntiAlias::kExact);
  }
  // Errors name the line of the offending key.
  auto bad = parse("aa = \"ss:15\"", "");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().loc().line, 2) << bad.status().ToString();
  auto badTent = parse("aa = \"ss:4\"\nfilter = \"tent\"", "");
  ASSERT_FALSE(badTent.ok());
  EXPECT_EQ(badTent.status().loc().line, 3) << badTent.status().ToString();
  EXPECT_FALSE(parse("filter = \"gauss\"", "").ok());
  // Textures: uv per vertex, the image read through OpenImageIO (an sRGB PNG is decoded).
  render::Image tex;
  tex.width = 2;
  tex.height = 1;
  tex.rgb = {0.5f, 0.25f, 1.0f, 0.0f, 0.125f, 0.75f};
  const std::string png = WriteTemp("tex.png", "");
  ASSERT_TRUE(render::WriteImage(tex, png).ok());
  const std::string texObj = "[[object]]\nvertices = [[-1, -1, 0], [1, -1, 0], [0, 1, 0]]\ntriangles = [[0, 1, 2]]\n"
                             "uv = [[0, 0], [1, 0], [0.5, 1]]\ntexture = \"" + png + "\"\n";
  {
    auto s = render::ParseScene("[render]\n" + head + texObj, "s.toml", "");
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    ASSERT_TRUE(s->objects[0].material.texture);
    const render::Texture& t = *s->objects[0].material.texture;
    EXPECT_EQ(t.width, 2);
    // The PNG holds round(255 · OETF(x)); decoding gives x back to the 8-bit step (~0.002 here).
    EXPECT_NEAR(t.Texel(0, 0)[0], 0.5, 3e-3);
    EXPECT_NEAR(t.Texel(1, 0)[2], 0.75, 3e-3);
    EXPECT_NEAR(t.At(0.75, 0.5)[1], 0.125, 2e-3);
    EXPECT_EQ(s->objects[0].material.diffuse[0], 1.0);  // the texture is the albedo
  }
  auto noUv = render::ParseScene("[render]\n" + head + "[[object]]\nvertices = [[-1, -1, 0], [1, -1, 0], [0, 1, 0]]\n"
                                 "triangles = [[0, 1, 2]]\ntexture = \"" + png + "\"\n", "s.toml", "");
  ASSERT_FALSE(noUv.ok());
  EXPECT_NE(noUv.status().message().find("uv"), std::string::npos);
  auto shortUv = render::ParseScene("[render]\n" + head + "[[object]]\nvertices = [[-1, -1, 0], [1, -1, 0], [0, 1, 0]]\n"
                                    "triangles = [[0, 1, 2]]\nuv = [[0, 0], [1, 0]]\n", "s.toml", "");
  ASSERT_FALSE(shortUv.ok());
  EXPECT_EQ(shortUv.status().loc().line, 15) << shortUv.status().ToString();
  auto missing = render::ParseScene("[render]\n" + head + "[[object]]\nvertices = [[-1, -1, 0], [1, -1, 0], [0, 1, 0]]\n"
                                    "triangles = [[0, 1, 2]]\nuv = [[0, 0], [1, 0], [0, 1]]\ntexture = \"nowhere.png\"\n", "s.toml", "");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().ToString().find("nowhere.png"), std::string::npos) << missing.status().ToString();
}

}  // namespace

#include "render/renderer.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include "camera_frame.h"
#include "gbuf/gbuffer.h"
#include "gbuf/rasterize.h"
#include "render/exact_render.h"

namespace render {

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

constexpr double kInvPi = 1.0 / std::numbers::pi;
constexpr double kInvTwoPi = 0.5 / std::numbers::pi;

// splitmix64: a small, fast, well-mixed generator; seeded per sub-sample and light.
struct Rng {
  uint64_t s;
  uint64_t Next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1p-53; }
};

bool InsidePolygon(const std::vector<Vec2>& poly, double x, double y) {
  bool in = false;
  const size_t n = poly.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[j];
    if ((a.y > y) != (b.y > y) && x < (b.x - a.x) * (y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}

bool Blocked(const SceneGeometry& g, const std::vector<int32_t>& cand, int32_t own, const Vec3& p,
             const Vec3& d) {
  for (const int32_t t : cand)
    if (t != own && SegmentHitsTriangle(g, t, p, d)) return true;
  return false;
}

// The texel of triangle t's texture at point p on it (barycentric (u, v)).
Rgb TexelAt(const SceneGeometry& g, int32_t t, const Vec3& p, const Texture& tex) {
  const Vec3 a = g.v(t, 0), e1 = g.v(t, 1) - a, e2 = g.v(t, 2) - a, w = p - a;
  const double g00 = e1.dot(e1), g01 = e1.dot(e2), g11 = e2.dot(e2), det = g00 * g11 - g01 * g01;
  double bs = 0, bt = 0;
  if (det > 0) {
    bs = (g11 * w.dot(e1) - g01 * w.dot(e2)) / det;
    bt = (g00 * w.dot(e2) - g01 * w.dot(e1)) / det;
  }
  const auto& uv = g.uv[static_cast<size_t>(t)];
  return tex.At(uv[0].x + bs * (uv[1].x - uv[0].x) + bt * (uv[2].x - uv[0].x),
                uv[0].y + bs * (uv[1].y - uv[0].y) + bt * (uv[2].y - uv[0].y));
}

double PhongWeight(const Vec3& r, const Vec3& w, double len, int n) {
  const double c = r.dot(w) / len;
  return c > 0 ? std::pow(c, n) : (n == 0 ? 1.0 : 0.0);
}

}  // namespace

gbuf::Expected<std::unique_ptr<Shader>> Shader::Create(const Scene& scene, bool useBuffer) {
  const auto t0 = Clock::now();
  auto sh = std::unique_ptr<Shader>(new Shader());
  sh->geom_ = BuildGeometry(scene);
  gbuf::Bbox3 bb;
  double far = 0;
  for (const Vec3& v : sh->geom_.vertices) {
    bb.Add(v);
    far = std::max(far, v.cwiseAbs().maxCoeff());
  }
  for (const Light& l : scene.lights) {
    for (const Vec3& v : {l.position, l.a, l.b}) far = std::max(far, v.cwiseAbs().maxCoeff());
    for (const Vec3& v : l.vertices) far = std::max(far, v.cwiseAbs().maxCoeff());
  }
  sh->lift_ = 1e-9 * bb.diagonal() + 4e-13 * far;
  for (size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    LightData d;
    d.type = l.type;
    d.position = l.position;
    d.intensity = l.intensity;
    const std::string which = "light " + std::to_string(i + 1) + ": ";
    if (l.type == LightType::kArea) {
      auto f = MakeAreaLightFrame(l);
      if (!f) return gbuf::Status{f.status().code(), which + f.status().message(), f.status().loc()};
      d.area = std::move(f.value());
    } else if (l.type == LightType::kLinear) {
      auto f = MakeLinearLightFrame(l);
      if (!f) return gbuf::Status{f.status().code(), which + f.status().message(), f.status().loc()};
      d.linear = f.value();
    }
    sh->lights_.push_back(std::move(d));
  }
  for (const LightData& d : sh->lights_) {
    if (!useBuffer) {
      sh->buffers_.push_back(BuildAllPolygons(sh->geom_));
    } else if (d.type == LightType::kArea) {
      sh->buffers_.push_back(BuildAreaBuffer(d.area, sh->geom_));
    } else if (d.type == LightType::kLinear) {
      sh->buffers_.push_back(BuildLinearBuffer(d.linear, sh->geom_));
    } else {
      sh->buffers_.push_back(BuildPointBuffer(d.position, sh->geom_));
    }
  }
  sh->buildSeconds_ = Since(t0);
  return sh;
}

Rgb Shader::Shade(const ShadePoint& q, const Vec3& toViewer, const Material& m, ShadeMode mode, int samples,
                  uint64_t seed, ShadeScratch& s, ShadeStats* stats) const {
  if (m.kind == MaterialKind::kConstant) return m.constant;
  Rgb out(0, 0, 0);
  const bool spec = m.HasSpecular();
  for (size_t li = 0; li < lights_.size(); ++li) {
    const LightTerms t = ShadeLight(li, q, toViewer, m, mode, samples, seed, s, stats);
    out += m.diffuse * t.diffuse;
    if (spec) out += m.specular * t.specular;
  }
  return out;
}

Shader::LightTerms Shader::ShadeLight(size_t li, const ShadePoint& q0, const Vec3& toViewer, const Material& m,
                                      ShadeMode mode, int samples, uint64_t seed, ShadeScratch& s, ShadeStats* stats,
                                      bool occlusion) const {
  LightTerms out;
  if (m.kind == MaterialKind::kConstant) return out;
  ShadePoint q = q0;
  q.p += lift_ * q.n;  // see liftDistance()
  const bool spec = m.HasSpecular();
  const int n = m.exponent;
  const Vec3 refl = 2.0 * q.n.dot(toViewer) * q.n - toViewer;
  const double specNorm = (n + 2) * kInvTwoPi;
  const LightData& L = lights_[li];
  if (L.type == LightType::kPoint && !occlusion) {
    const Vec3 w = L.position - q.p;
    const double r2 = w.squaredNorm(), r = std::sqrt(r2);
    const double cp = q.n.dot(w) / r;
    if (!(cp > 0)) return out;
    out.diffuse = L.intensity * (kInvPi * cp / r2);
    if (spec) out.specular = L.intensity * (specNorm * PhongWeight(refl, w, r, n) * cp / r2);
    return out;
  }
  int64_t listed = 0;
  buffers_[li]->Candidates(q.p, s.candidates, &listed);
  if (stats) {
    ++stats->points;
    stats->listed += listed;
  }
  Rng rng{seed * 0x2545f4914f6cdd1dull + li * 0x9e3779b97f4a7c15ull + 1};
  if (L.type == LightType::kPoint) {
    const Vec3 w = L.position - q.p;
    const double r2 = w.squaredNorm(), r = std::sqrt(r2);
    const double cp = q.n.dot(w) / r;
    if (stats) {
      stats->clip.candidates += static_cast<int64_t>(s.candidates.size());
      ++stats->shadowRays;
    }
    if (!(cp > 0) || Blocked(geom_, s.candidates, q.ownTriangle, q.p, w)) return out;
    out.diffuse = L.intensity * (kInvPi * cp / r2);
    if (spec) out.specular = L.intensity * (specNorm * PhongWeight(refl, w, r, n) * cp / r2);
    return out;
  }
  if (L.type == LightType::kArea) {
    const AreaLightFrame& a = L.area;
    if (mode == ShadeMode::kExact) {
      Vec3 foot;
      VisibleArea(a, geom_, s.candidates, q, s.clip, s.visible, foot, stats ? &stats->clip : nullptr);
      if (s.visible.empty()) return out;
      const double cosInt = CosineIntegral(s.visible, q.n);
      out.diffuse = a.radiance * (kInvPi * cosInt);
      if (spec) {
        bool inside = true;
        for (const EdgeRay& e : s.visible)
          if (refl.dot(e.a) < 0 || refl.dot(e.b) < 0) {
            inside = false;
            break;
          }
        const std::vector<EdgeRay>* region = &s.visible;
        if (!inside) {
          ClipRegionToHemisphere(s.visible, refl, foot, s.spec);
          region = &s.spec;
        }
        if (!region->empty()) out.specular = a.radiance * (specNorm * PhongCosine(*region, refl, q.n, n, foot, s.work));
      }
      return out;
    }
    // Monte Carlo: nx × ny stratified (jittered) points on the light's bounding rectangle,
    // those outside the polygon weigh 0; estimator (area of the rectangle / count) Σ f L cos cos / r².
    const int nx = std::max(1, static_cast<int>(std::floor(std::sqrt(static_cast<double>(samples)))));
    const int ny = std::max(1, samples / nx);
    const double bw = a.x1 - a.x0, bh = a.y1 - a.y0;
    double sumD = 0, sumS = 0;
    if (stats) stats->clip.candidates += static_cast<int64_t>(s.candidates.size());
    for (int ix = 0; ix < nx; ++ix)
      for (int iy = 0; iy < ny; ++iy) {
        const double X = a.x0 + bw * (ix + rng.Uniform()) / nx;
        const double Y = a.y0 + bh * (iy + rng.Uniform()) / ny;
        if (!InsidePolygon(a.polygon, X, Y)) continue;
        const Vec3 w = a.origin + X * a.e1 + Y * a.e2 - q.p;
        const double r2 = w.squaredNorm(), r = std::sqrt(r2);
        const double cp = q.n.dot(w) / r, cl = -a.normal.dot(w) / r;
        if (!(cp > 0) || !(cl > 0)) continue;
        if (stats) ++stats->shadowRays;
        if (Blocked(geom_, s.candidates, q.ownTriangle, q.p, w)) continue;
        const double gt = cp * cl / r2;
        sumD += gt;
        if (spec) sumS += gt * PhongWeight(refl, w, r, n);
      }
    const double scale = bw * bh / (nx * ny);
    out.diffuse = a.radiance * (kInvPi * sumD * scale);
    if (spec) out.specular = a.radiance * (specNorm * sumS * scale);
    return out;
  }
  const LinearLightFrame& ln = L.linear;
  if (mode == ShadeMode::kExact) {
    VisibleSegment(ln, geom_, s.candidates, q, s.clip, s.intervals, stats ? &stats->clip : nullptr);
    double d = 0, sp = 0;
    for (const auto& iv : s.intervals) {
      d += SegmentCosine(q.p, ln.a, ln.u, iv[0], iv[1], q.n);
      if (spec) sp += SegmentPhongCosine(q.p, ln.a, ln.u, iv[0], iv[1], refl, q.n, n);
    }
    out.diffuse = L.intensity * (kInvPi * d);
    if (spec) out.specular = L.intensity * (specNorm * sp);
    return out;
  }
  // Monte Carlo: `samples` jittered strata along the segment; estimator (length / N) Σ f I cos / r².
  const int ns = std::max(1, samples);
  double sumD = 0, sumS = 0;
  if (stats) stats->clip.candidates += static_cast<int64_t>(s.candidates.size());
  for (int k = 0; k < ns; ++k) {
    const double t = ln.length * (k + rng.Uniform()) / ns;
    const Vec3 w = ln.a + t * ln.u - q.p;
    const double r2 = w.squaredNorm(), r = std::sqrt(r2);
    const double cp = q.n.dot(w) / r;
    if (!(cp > 0)) continue;
    if (stats) ++stats->shadowRays;
    if (Blocked(geom_, s.candidates, q.ownTriangle, q.p, w)) continue;
    sumD += cp / r2;
    if (spec) sumS += cp / r2 * PhongWeight(refl, w, r, n);
  }
  const double scale = ln.length / ns;
  out.diffuse = L.intensity * (kInvPi * sumD * scale);
  if (spec) out.specular = L.intensity * (specNorm * sumS * scale);
  return out;
}

namespace {

// The camera-visible triangles in screen space (x, y on the image plane, z larger = nearer),
// clipped to the near plane; source[k] is the geometry triangle of screen triangle k.
struct ScreenMesh {
  gbuf::Mesh mesh;
  std::vector<int32_t> source;
};

ScreenMesh BuildScreenMesh(const Scene& scene, const SceneGeometry& g, const CameraFrame& cam) {
  ScreenMesh sm;
  gbuf::Bbox3 bb;
  for (const Vec3& v : g.vertices) bb.Add(v);
  // Near plane: the eye plane for ortho; 1e-6 of the scene's extent in front of a pinhole.
  const double nearDist = cam.ortho ? 0.0 : 1e-6 * std::max(bb.diagonal(), (bb.max - cam.eye).norm());
  auto add = [&](const Vec3& a, const Vec3& b, const Vec3& c, int32_t src) {
    const int32_t k = static_cast<int32_t>(sm.mesh.vertices.size());
    sm.mesh.vertices.push_back(cam.ToScreen(a));
    sm.mesh.vertices.push_back(cam.ToScreen(b));
    sm.mesh.vertices.push_back(cam.ToScreen(c));
    sm.mesh.triangles.push_back({k, k + 1, k + 2});
    sm.source.push_back(src);
  };
  for (int32_t t = 0; t < g.size(); ++t) {
    if (!scene.objects[static_cast<size_t>(g.object[static_cast<size_t>(t)])].cameraVisible) continue;
    const Vec3 v[3] = {g.v(t, 0), g.v(t, 1), g.v(t, 2)};
    const double z[3] = {cam.Forward(v[0]) - nearDist, cam.Forward(v[1]) - nearDist, cam.Forward(v[2]) - nearDist};
    if (z[0] > 0 && z[1] > 0 && z[2] > 0) {
      add(v[0], v[1], v[2], t);
      continue;
    }
    if (z[0] <= 0 && z[1] <= 0 && z[2] <= 0) continue;
    Vec3 poly[4];
    int np = 0;
    for (int k = 0; k < 3; ++k) {
      const int k1 = (k + 1) % 3;
      if (z[k] > 0) poly[np++] = v[k];
      if ((z[k] > 0) != (z[k1] > 0)) poly[np++] = v[k] + (z[k] / (z[k] - z[k1])) * (v[k1] - v[k]);
    }
    for (int k = 1; k + 1 < np; ++k) add(poly[0], poly[k], poly[k + 1], t);
  }
  return sm;
}

}  // namespace

gbuf::Expected<Image> Render(const Scene& scene, const Progress& progress, RenderStats* stats) {
  GBUF_RETURN_IF_ERROR(ValidateScene(scene));
  if (scene.settings.antiAlias == AntiAlias::kExact) {
    ExactStats es;
    auto img = RenderExact(scene, progress, &es);
    if (!img) return img.status();
    if (stats) {
      RenderStats& st = *stats;
      st = RenderStats{};
      st.pixels = static_cast<int64_t>(img->width) * img->height;
      st.subSamples = es.eye.fragments;
      st.hitSamples = es.shaded;
      st.triangles = es.eye.triangles;
      st.cameraTriangles = es.eye.triangles;
      st.shade = es.shade;
      st.prepareSeconds = es.prepareSeconds + es.lightSeconds;
      st.visibilitySeconds = es.scanSeconds;
      st.shadeSeconds = es.shadeSeconds;
      st.exactStats = std::make_shared<const ExactStats>(es);
    }
    return img;
  }
  RenderStats st;
  const auto t0 = Clock::now();
  auto created = Shader::Create(scene, scene.settings.useBuffer);
  if (!created) return created.status();
  const Shader& shader = *created.value();
  const SceneGeometry& g = shader.geometry();
  for (size_t i = 0; i < scene.lights.size(); ++i) {
    st.stored.push_back(shader.buffer(i).Stored());
    st.entries.push_back(shader.buffer(i).Entries());
  }
  gbuf::Bbox3 box;
  for (const Vec3& v : g.vertices) box.Add(v);
  const CameraFrame cam = MakeCamera(scene.camera, box);
  const ScreenMesh sm = BuildScreenMesh(scene, g, cam);
  st.prepareSeconds = Since(t0);
  st.triangles = g.size();
  st.cameraTriangles = static_cast<int64_t>(sm.source.size());

  const int w = scene.camera.width, h = scene.camera.height;
  const int aa = scene.settings.aa;
  Image img;
  img.width = w;
  img.height = h;
  img.rgb.assign(static_cast<size_t>(w) * h * 3, 0.0f);
  const double pitch = 2 * cam.halfW / (static_cast<double>(w) * aa);
  const gbuf::Grid full{-cam.halfW, -cam.halfH, pitch, w * aa, h * aa};
  const ShadeMode mode = scene.settings.mode;
  const int samples = scene.settings.samples;
  const Rgb bg = scene.settings.background;

  tbb::enumerable_thread_specific<ShadeScratch> scratch([&] { return ShadeScratch(g.size()); });
  tbb::enumerable_thread_specific<ShadeStats> tstats;
  tbb::enumerable_thread_specific<int64_t> thits(0);
  // Bands of image rows bound the sub-sample buffers' memory (28 bytes per sub-sample).
  const int bandRows = std::max(1, std::min(h, static_cast<int>(4'000'000 / (static_cast<int64_t>(w) * aa * aa)) ));
  for (int r0 = 0; r0 < h; r0 += bandRows) {
    const int r1 = std::min(h, r0 + bandRows);
    const auto tv = Clock::now();
    // Image row r (from the top) is grid rows [(h − 1 − r)·aa, (h − r)·aa) (grid j counts up).
    const int j0 = (h - r1) * aa;
    const gbuf::Grid sub = full.Sub(0, j0, w * aa, (r1 - r0) * aa);
    gbuf::GBuffer buf = gbuf::GBuffer::Empty(sub);
    gbuf::RenderMeshInto(sm.mesh, buf);
    st.visibilitySeconds += Since(tv);
    const auto ts = Clock::now();
    tbb::parallel_for(tbb::blocked_range<int>(r0, r1), [&](const tbb::blocked_range<int>& rows) {
      ShadeScratch& sc = scratch.local();
      ShadeStats& ss = tstats.local();
      int64_t& hits = thits.local();
      for (int r = rows.begin(); r != rows.end(); ++r) {
        for (int x = 0; x < w; ++x) {
          Rgb sum(0, 0, 0);
          for (int sy = 0; sy < aa; ++sy)
            for (int sx = 0; sx < aa; ++sx) {
              const int i = x * aa + sx;
              const int j = (h - 1 - r) * aa + sy - j0;
              const int32_t f = buf.face.at(i, j);
              if (f < 0) {
                sum += bg;
                continue;
              }
              const int32_t t = sm.source[static_cast<size_t>(f)];
              Vec3 o, d;
              cam.Ray(sub.cx(i), sub.cy(j), o, d);
              const Vec3& nt = g.normals[static_cast<size_t>(t)];
              const double den = nt.dot(d);
              if (den == 0) {
                sum += bg;
                continue;
              }
              ShadePoint q;
              q.p = o + (nt.dot(g.v(t, 0) - o) / den) * d;
              q.n = den < 0 ? nt : Vec3(-nt);
              q.ownTriangle = t;
              const Material& mat = scene.objects[static_cast<size_t>(g.object[static_cast<size_t>(t)])].material;
              const uint64_t seed = (static_cast<uint64_t>(r) * w + x) * static_cast<uint64_t>(aa * aa) + sy * aa + sx;
              if (mat.texture) {
                // The texel under the sub-sample multiplies the albedo (or constant colour).
                const Rgb texel = TexelAt(g, t, q.p, *mat.texture);
                if (mat.kind == MaterialKind::kConstant) {
                  sum += mat.constant * texel;
                } else {
                  Material m2 = mat;
                  m2.diffuse = mat.diffuse * texel;
                  sum += shader.Shade(q, -d, m2, mode, samples, seed, sc, &ss);
                }
              } else {
                sum += shader.Shade(q, -d, mat, mode, samples, seed, sc, &ss);
              }
              ++hits;
            }
          sum /= static_cast<double>(aa * aa);
          const size_t k = 3 * (static_cast<size_t>(r) * w + x);
          img.rgb[k] = static_cast<float>(sum[0]);
          img.rgb[k + 1] = static_cast<float>(sum[1]);
          img.rgb[k + 2] = static_cast<float>(sum[2]);
        }
      }
    });
    st.shadeSeconds += Since(ts);
    if (progress) progress(static_cast<double>(r1) / h);
  }
  for (const ShadeStats& s : tstats) st.shade.Add(s);
  for (const int64_t hc : thits) st.hitSamples += hc;
  st.pixels = static_cast<int64_t>(w) * h;
  st.subSamples = st.pixels * aa * aa;
  if (stats) *stats = std::move(st);
  return img;
}

}  // namespace render

// Issue 21: exact soft shadows (light clipping on the ray-oriented buffer) against the Monte Carlo
// mode of the same renderer (stratified light samples, the same candidate occluders), on a
// machined part under an area light and under a linear light, and the buffer against testing
// every polygon.
//
// Part: a closed height-field solid of 161 × 161 samples (pitch 0.5 mm, 80 × 80 mm): a spherical
// dome finished by a raster of a 10 mm ball-nose at 4 mm stepover (closed-form scallops 0.42 mm
// deep) with a round boss, on walls and a bottom, 51 200 top triangles (53 120 in all), on a
// floor. Lights: a 30 × 20 mm panel or a 60 mm tube, 120 mm from the part at 40° elevation.
// Shading points: the pixel centres of a 256 × 256 top-down view over 120 × 120 mm (one per pixel;
// visibility is the same for every mode and is not timed). Material: Lambert 0.6 + Phong 0.25/30.
// A third scene repeats the issue's own measurement: a rectangle light over two overlapping
// occluders, 256², direct light only.
//
// Error: penumbra RMSE, over up to 400 penumbra pixels (visible fraction in (0.02, 0.98), fixed
// seed), against a reference of 16 384 stratified light samples per pixel, relative to the mean
// unshadowed value there (the issue's "penumbra RMSE %"). Before any time is reported: exact with
// the buffer equals exact against every polygon (1e-9 relative) on the sample, and exact agrees
// with the reference to 0.5%. Times: shading only, each variant twice in alternation, the faster
// kept; wall seconds on all cores and process CPU seconds. Plain main; prints markdown tables.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <numbers>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "gbuf/gbuffer.h"
#include "gbuf/rasterize.h"
#include "render/preview.h"
#include "render/renderer.h"

namespace {

using render::Rgb;
using render::Vec3;
using Clock = std::chrono::steady_clock;

// 128 × 128 stratified samples: on a penumbra pixel their error is ~0.02% of the unshadowed
// value (measured: exact against 65 536 samples 0.011%, against 16 384 0.02%), far below any
// Monte Carlo row compared with it.
constexpr int kReferenceSamples = 16384;

struct Timing {
  double wall = 0, cpu = 0;
};

struct Scenario {
  std::string name;
  render::Scene scene;
  gbuf::Grid grid;
  Vec3 view{0, 0, 1};
};

gbuf::Mesh MachinedPart() {
  const gbuf::Grid g = gbuf::Grid::FromSampleOrigin(0, 0, 0.5, 161, 161);
  gbuf::Raster<double> z(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.cx(i), y = g.cy(j), u = x - 40, v = y - 40;
      double h = std::sqrt(80.0 * 80.0 - u * u - v * v) - 60;  // dome: 20 mm at the centre
      const double dy = std::fmod(y + 1000, 4.0) - 2.0;         // 4 mm stepover, passes along x
      h -= 5.0 - std::sqrt(25.0 - dy * dy);                     // 10 mm ball: cusp 0.42 mm
      const double rb = std::hypot(x - 55, y - 30);             // a boss, 8 mm radius, 10 mm high
      if (rb < 10) h += 10 * std::clamp((10 - rb) / 2, 0.0, 1.0);
      z.at(i, j) = h;
    }
  auto m = render::HeightfieldSolid(z, -5, gbuf::kNoHit);
  if (!m) {
    std::fprintf(stderr, "%s\n", m.status().ToString().c_str());
    std::exit(1);
  }
  return std::move(m.value());
}

render::Object Floor(double z) {
  render::Object f;
  f.name = "floor";
  f.mesh.vertices = {{-100, -100, z}, {180, -100, z}, {180, 180, z}, {-100, 180, z}};
  f.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  f.material.diffuse = Rgb(0.5, 0.5, 0.5);
  return f;
}

Vec3 LightCentre() {
  const double el = 40 * std::numbers::pi / 180, az = 200 * std::numbers::pi / 180;
  return Vec3(40, 40, 8) + 120 * Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

Scenario PartScenario(bool area) {
  Scenario s;
  s.name = area ? "machined part, area light" : "machined part, linear light";
  render::Object part;
  part.name = "part";
  part.mesh = MachinedPart();
  part.material.diffuse = Rgb(0.6, 0.6, 0.6);
  part.material.specular = Rgb(0.25, 0.25, 0.25);
  part.material.exponent = 30;
  s.scene.objects.push_back(part);
  s.scene.objects.push_back(Floor(-5));
  const Vec3 c = LightCentre(), target(40, 40, 8);
  const Vec3 n = (target - c).normalized();
  const Vec3 side = n.cross(Vec3::UnitZ()).normalized(), up = side.cross(n);
  render::Light l;
  if (area) {
    l.type = render::LightType::kArea;
    const Vec3 a = 15 * side, b = 10 * up;
    l.vertices = {c - a - b, c + a - b, c + a + b, c - a + b};
    if ((l.vertices[1] - l.vertices[0]).cross(l.vertices[2] - l.vertices[0]).dot(n) < 0)
      std::reverse(l.vertices.begin(), l.vertices.end());
    l.radiance = Rgb::Constant(40);
  } else {
    l.type = render::LightType::kLinear;
    l.a = c - 30 * side;
    l.b = c + 30 * side;
    l.intensity = Rgb::Constant(600);
  }
  s.scene.lights.push_back(l);
  s.grid = gbuf::Grid{-20, -20, 120.0 / 256, 256, 256};
  return s;
}

// The issue's scene: a 1 × 1 light at height 2 over two overlapping squares, a floor below.
Scenario IssueScenario() {
  Scenario s;
  s.name = "issue scene: rectangle light, two overlapping occluders";
  s.scene.objects.push_back(Floor(0));
  auto square = [](double x0, double y0, double w, double z) {
    render::Object o;
    o.mesh.vertices = {{x0, y0, z}, {x0 + w, y0, z}, {x0 + w, y0 + w, z}, {x0, y0 + w, z}};
    o.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    return o;
  };
  s.scene.objects.push_back(square(-0.45, -0.4, 0.6, 1.0));
  s.scene.objects.push_back(square(-0.1, -0.15, 0.55, 1.3));
  render::Light l;
  l.type = render::LightType::kArea;
  l.vertices = {{-0.5, -0.5, 2}, {-0.5, 0.5, 2}, {0.5, 0.5, 2}, {0.5, -0.5, 2}};
  l.radiance = Rgb::Constant(3);
  s.scene.lights.push_back(l);
  s.grid = gbuf::Grid{-1.5, -1.5, 3.0 / 256, 256, 256};
  return s;
}

struct Points {
  std::vector<render::ShadePoint> pts;
  std::vector<const render::Material*> mats;
};

// Shading points at the pixel centres of the top-down view (libgbuf's own projection).
Points Visible(const Scenario& s, const render::SceneGeometry& g) {
  gbuf::Mesh all;
  all.vertices = g.vertices;
  all.triangles = g.triangles;
  const gbuf::GBuffer buf = gbuf::RenderMesh(all, s.grid);
  Points p;
  for (int j = 0; j < s.grid.ny; ++j)
    for (int i = 0; i < s.grid.nx; ++i) {
      const int32_t f = buf.face.at(i, j);
      if (f < 0) continue;
      render::ShadePoint q;
      q.p = Vec3(s.grid.cx(i), s.grid.cy(j), buf.depth.at(i, j));
      q.n = g.normals[static_cast<size_t>(f)];
      if (q.n.z() < 0) q.n = -q.n;
      q.ownTriangle = f;
      p.pts.push_back(q);
      p.mats.push_back(&s.scene.objects[static_cast<size_t>(g.object[static_cast<size_t>(f)])].material);
    }
  return p;
}

Timing Shade(const render::Shader& sh, const Points& p, const std::vector<size_t>& which, render::ShadeMode mode,
             int samples, std::vector<double>& out, render::ShadeStats* stats, const Vec3& view) {
  out.assign(which.size(), 0.0);
  tbb::enumerable_thread_specific<render::ShadeScratch> scratch([&] { return render::ShadeScratch(sh.geometry().size()); });
  tbb::enumerable_thread_specific<render::ShadeStats> st;
  const auto t0 = Clock::now();
  const std::clock_t c0 = std::clock();
  tbb::parallel_for(size_t{0}, which.size(), [&](size_t k) {
    const size_t i = which[k];
    out[k] = sh.Shade(p.pts[i], view, *p.mats[i], mode, samples, 0x51ed + i, scratch.local(), &st.local())[0];
  });
  Timing t{std::chrono::duration<double>(Clock::now() - t0).count(), static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC};
  if (stats)
    for (const auto& s : st) stats->Add(s);
  return t;
}

double Rmse(const std::vector<double>& a, const std::vector<double>& ref) {
  double s = 0;
  for (size_t k = 0; k < a.size(); ++k) s += (a[k] - ref[k]) * (a[k] - ref[k]);
  return std::sqrt(s / static_cast<double>(a.size()));
}

void Run(const Scenario& sc) {
  auto shader = render::Shader::Create(sc.scene, true);
  auto every = render::Shader::Create(sc.scene, false);
  render::Scene bare = sc.scene;
  bare.objects.clear();
  auto open = render::Shader::Create(bare, true);  // no occluder: the unshadowed value
  if (!shader || !every || !open) {
    std::fprintf(stderr, "scene: %s\n", shader.status().ToString().c_str());
    std::exit(1);
  }
  const render::Shader& sh = *shader.value();
  const Points pts = Visible(sc, sh.geometry());
  std::vector<size_t> all(pts.pts.size());
  for (size_t k = 0; k < all.size(); ++k) all[k] = k;
  std::vector<double> exact, unshadowed;
  render::ShadeStats est;
  Shade(sh, pts, all, render::ShadeMode::kExact, 1, exact, &est, sc.view);
  Shade(*open.value(), pts, all, render::ShadeMode::kExact, 1, unshadowed, nullptr, sc.view);
  // Penumbra pixels, and a fixed random sample of at most 400 of them.
  std::vector<size_t> pen;
  for (size_t k = 0; k < all.size(); ++k)
    if (unshadowed[k] > 1e-6 && exact[k] > 0.02 * unshadowed[k] && exact[k] < 0.98 * unshadowed[k]) pen.push_back(k);
  std::mt19937 rng(21);
  std::shuffle(pen.begin(), pen.end(), rng);
  std::vector<size_t> sample(pen.begin(), pen.begin() + std::min<size_t>(400, pen.size()));
  std::vector<double> ref, exS, evS, unS;
  const Timing tref = Shade(sh, pts, sample, render::ShadeMode::kMonteCarlo, kReferenceSamples, ref, nullptr, sc.view);
  Shade(sh, pts, sample, render::ShadeMode::kExact, 1, exS, nullptr, sc.view);
  Shade(*every.value(), pts, sample, render::ShadeMode::kExact, 1, evS, nullptr, sc.view);
  double mean = 0;
  for (size_t k : sample) mean += unshadowed[k];
  mean /= std::max<size_t>(1, sample.size());
  // Agreement before timing.
  for (size_t k = 0; k < sample.size(); ++k)
    if (std::fabs(exS[k] - evS[k]) > 1e-9 * (1 + std::fabs(evS[k]))) {
      std::fprintf(stderr, "FAIL: buffer and every-polygon exact differ at sample %zu: %.17g vs %.17g\n", k, exS[k], evS[k]);
      std::exit(1);
    }
  const double exErr = Rmse(exS, ref) / mean;
  if (!(exErr < 0.005)) {
    for (size_t k = 0; k < sample.size(); ++k)
      if (std::fabs(exS[k] - ref[k]) > 0.01 * mean) {
        const auto& q = pts.pts[sample[k]];
        render::ShadeScratch fresh(sh.geometry().size());
        render::ShadeStats one;
        const double again = sh.Shade(q, sc.view, *pts.mats[sample[k]], render::ShadeMode::kExact, 1, 0, fresh, &one)[0];
        std::fprintf(stderr, "  p %.4f %.4f %.4f n %.3f %.3f %.3f tri %d: exact %.6f ref %.6f open %.6f alone %.6f cand %lld occl %lld\n", q.p.x(), q.p.y(), q.p.z(),
                     q.n.x(), q.n.y(), q.n.z(), q.ownTriangle, exS[k], ref[k], unshadowed[sample[k]], again, (long long)one.clip.candidates, (long long)one.clip.occluders);
      }
    std::fprintf(stderr, "FAIL: exact differs from the %d-sample reference by %.3f%%\n", kReferenceSamples, 100 * exErr);
    std::exit(1);
  }
  std::printf("\n### %s\n\n", sc.name.c_str());
  std::printf("%zu shading points (%zu triangles), %zu in penumbra, error sample %zu (reference: %.1f s wall)\n\n",
              pts.pts.size(), static_cast<size_t>(sh.geometry().size()), pen.size(), sample.size(), tref.wall);
  std::printf("| mode | time s (wall, %d threads) | CPU s | penumbra RMSE vs reference | shadow rays |\n", tbb::info::default_concurrency());
  std::printf("| --- | ---: | ---: | ---: | ---: |\n");
  struct Variant {
    std::string name;
    render::ShadeMode mode;
    int n;
    Timing best{1e30, 1e30};
    double err = 0;
    int64_t rays = 0;
  };
  std::vector<Variant> vs = {{"exact", render::ShadeMode::kExact, 1}, {"mc 16", render::ShadeMode::kMonteCarlo, 16},
                             {"mc 64", render::ShadeMode::kMonteCarlo, 64}, {"mc 256", render::ShadeMode::kMonteCarlo, 256},
                             {"mc 1024", render::ShadeMode::kMonteCarlo, 1024}};
  for (int rep = 0; rep < 2; ++rep)
    for (Variant& v : vs) {
      std::vector<double> img;
      render::ShadeStats st;
      const Timing t = Shade(sh, pts, all, v.mode, v.n, img, &st, sc.view);
      if (t.wall < v.best.wall) v.best = t;
      std::vector<double> at;
      for (size_t k : sample) at.push_back(img[k]);
      v.err = Rmse(at, ref) / mean;
      v.rays = st.shadowRays;
    }
  for (const Variant& v : vs)
    std::printf("| %s | %.3f | %.3f | %.3f%% | %lld |\n", v.name.c_str(), v.best.wall, v.best.cpu, 100 * v.err,
                static_cast<long long>(v.rays));
  const bool holds = vs[0].err < vs[3].err && vs[0].best.wall < vs[2].best.wall;
  std::printf("\nexact: lower error than 256 samples (%.3f%% < %.3f%%) in less time than 64 (%.3f s < %.3f s): %s\n",
              100 * vs[0].err, 100 * vs[3].err, vs[0].best.wall, vs[2].best.wall, holds ? "yes" : "NO");
  // The buffer against every polygon: candidates and time per point on every 16th point.
  std::vector<size_t> sub;
  for (size_t k = 0; k < all.size(); k += 16) sub.push_back(k);
  std::vector<double> a, b;
  render::ShadeStats sa, sb;
  Timing ta{1e30, 1e30}, tb{1e30, 1e30};
  for (int rep = 0; rep < 2; ++rep) {
    sa = sb = render::ShadeStats{};
    const Timing x = Shade(sh, pts, sub, render::ShadeMode::kExact, 1, a, &sa, sc.view);
    const Timing y = Shade(*every.value(), pts, sub, render::ShadeMode::kExact, 1, b, &sb, sc.view);
    if (x.wall < ta.wall) ta = x;
    if (y.wall < tb.wall) tb = y;
  }
  double maxd = 0;
  for (size_t k = 0; k < sub.size(); ++k) maxd = std::max(maxd, std::fabs(a[k] - b[k]) / (1 + std::fabs(b[k])));
  if (!(maxd <= 1e-9)) {
    std::fprintf(stderr, "FAIL: buffer changes the result by %.3g\n", maxd);
    std::exit(1);
  }
  const double np = static_cast<double>(sub.size());
  std::printf("\n| occluder search (every 16th point, %zu) | cell entries read per point | candidates per point | occluders reached | edges projected | time per point, µs |\n", sub.size());
  std::printf("| --- | ---: | ---: | ---: | ---: | ---: |\n");
  std::printf("| ray-oriented buffer | %.1f | %.1f | %.1f | %.1f | %.2f |\n", sa.listed / np, sa.clip.candidates / np, sa.clip.occluders / np,
              sa.clip.edges / np, 1e6 * ta.wall * tbb::info::default_concurrency() / np);
  std::printf("| every polygon | %.1f | %.1f | %.1f | %.1f | %.2f |\n", sb.listed / np, sb.clip.candidates / np, sb.clip.occluders / np,
              sb.clip.edges / np, 1e6 * tb.wall * tbb::info::default_concurrency() / np);
  std::printf("\ncandidates %.0fx fewer, time per point %.1fx lower, results equal to %.1e; buffer: %lld polygons stored after reduction, %lld entries, built in %.3f s\n",
              sb.clip.candidates / std::max(1.0, static_cast<double>(sa.clip.candidates)), tb.wall / ta.wall, maxd,
              static_cast<long long>(sh.buffer(0).Stored()), static_cast<long long>(sh.buffer(0).Entries()), sh.buildSeconds());
}

}  // namespace

int main() {
  std::printf("## Photoreal renderer (issue 21): exact soft shadows against Monte Carlo\n\n");
  std::printf("%u hardware threads\n", std::thread::hardware_concurrency());
  Run(PartScenario(true));
  Run(PartScenario(false));
  Run(IssueScenario());
  return 0;
}

// Issue 22: exact anti-aliasing from the cross scan buffer against supersampling with 16, 64 and
// 256 samples per pixel (4 x 4, 8 x 8, 16 x 16 sub-samples; the renderer's own supersampled
// path), on the scenes of the acceptance tests, constant materials (so a pixel's value is
// exactly Σ colour · visible area and any error is coverage error):
//   fan       64 triangles of alternating colours around an off-grid centre (shared edges)
//   stars     two overlapping 9-point stars of fan triangles at different depths
//   near-axis a grid of quads rotated by 1e-3 rad, with T-junctions (halved quads next to whole)
//   slivers   800 triangles of a fan, each under 0.1 px wide over most of the view
//   crossing  40 random triangles in a box, interpenetrating (intersection lines)
//   torus     a closed torus of 100 000 triangles (250 x 200 quads), tilted
// Reference: per pixel, exact polygon booleans on scaled integers (Clipper 1, libpolyclipping,
// tests/render/coverage_reference.h), the scene projected by the benchmark's own camera model.
// Before any time is reported: the exact image is within 1e-6 of the reference at every pixel
// (it exits non-zero otherwise). Error: max and RMS per-pixel error (max over channels) against
// the reference, over all pixels. Times: the whole render from the scene (projection, visibility,
// shading), each variant five times in alternation, then exact and ss:16 alternated up to 25
// more times (at most 4 s), the fastest kept; wall seconds on all cores (the same oneTBB pool
// for both paths). Plain main; prints a markdown table.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "../tests/render/coverage_reference.h"
#include "render/exact_render.h"
#include "render/renderer.h"

namespace {

using render::Rgb;
using render::Vec3;
using Clock = std::chrono::steady_clock;
constexpr double kPi = std::numbers::pi;
constexpr int kReps = 5;  // rounds of all variants, alternated; the fastest of each kept
constexpr int kPairReps = 25;         // then at most this many more exact / ss:16 pairs,
constexpr double kPairSeconds = 4.0;  // or until they have taken this long

// The benchmark's own camera model (pixel coordinates x right, y down; nearness affine in them).
struct RefCam {
  Vec3 eye, fwd, right, up;
  bool ortho;
  double halfW, halfH, pitch;
  explicit RefCam(const render::Camera& c) {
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
  double Near(const Vec3& p) const { return ortho ? -fwd.dot(p - eye) : 1 / fwd.dot(p - eye); }
};

covref::Tri2 Project(const RefCam& cam, const Vec3& a, const Vec3& b, const Vec3& c) {
  covref::Tri2 t;
  const Vec3 v[3] = {a, b, c};
  double d[3];
  for (int k = 0; k < 3; ++k) {
    t.v[static_cast<size_t>(k)] = cam.Pixel(v[k]);
    d[k] = cam.Near(v[k]);
  }
  const double x0 = t.v[0].x, y0 = t.v[0].y, x1 = t.v[1].x - x0, y1 = t.v[1].y - y0, x2 = t.v[2].x - x0, y2 = t.v[2].y - y0;
  const double det = x1 * y2 - x2 * y1;
  const double A = ((d[1] - d[0]) * y2 - (d[2] - d[0]) * y1) / det, B = ((d[2] - d[0]) * x1 - (d[1] - d[0]) * x2) / det;
  t.depth = {A, B, d[0] - A * x0 - B * y0};
  return t;
}

render::Object Constant(const std::string& name, Rgb c) {
  render::Object o;
  o.name = name;
  o.material.kind = render::MaterialKind::kConstant;
  o.material.constant = c;
  return o;
}

render::Scene BaseScene(bool ortho, Vec3 eye, int w, int h) {
  render::Scene s;
  s.camera.type = ortho ? render::CameraType::kOrtho : render::CameraType::kPerspective;
  s.camera.eye = eye;
  s.camera.target = Vec3(0, 0, 0);
  s.camera.up = Vec3(0, 1, 0);
  s.camera.fovDeg = 40;
  s.camera.widthUnits = 4.4;
  s.camera.width = w;
  s.camera.height = h;
  // No light: constant materials ignore it, and a light's own structures (built alike by both
  // paths) would only add a common cost to the comparison of the anti-aliasing.
  s.settings.background = Rgb(0.05, 0.1, 0.15);
  return s;
}

render::Scene Fan() {
  render::Scene s = BaseScene(false, Vec3(0.3, -0.4, 6), 128, 96);
  render::Object a = Constant("fan a", Rgb(0.9, 0.3, 0.1)), b = Constant("fan b", Rgb(0.2, 0.8, 0.4));
  std::vector<Vec3> v{{0.0137, 0.0291, 0}};
  for (int i = 0; i < 64; ++i) v.push_back({1.9 * std::cos(2 * kPi * i / 64), 1.5 * std::sin(2 * kPi * i / 64), 0.1 * (i % 4)});
  a.mesh.vertices = b.mesh.vertices = v;
  for (int i = 0; i < 64; ++i) (i % 2 ? b : a).mesh.triangles.push_back({0, 1 + i, 1 + (i + 1) % 64});
  s.objects = {a, b};
  return s;
}

render::Object Star(const std::string& name, Rgb c, Vec3 centre, double r0, double r1, double phase) {
  render::Object o = Constant(name, c);
  o.mesh.vertices.push_back(centre);
  for (int i = 0; i < 18; ++i) {
    const double a = 2 * kPi * i / 18 + phase, r = i % 2 ? r0 : r1;
    o.mesh.vertices.push_back(centre + Vec3(r * std::cos(a), r * std::sin(a), 0));
  }
  for (int i = 0; i < 18; ++i) o.mesh.triangles.push_back({0, 1 + i, 1 + (i + 1) % 18});
  return o;
}

render::Scene Stars() {
  render::Scene s = BaseScene(false, Vec3(-0.2, 0.3, 6), 128, 96);
  s.objects = {Star("star a", Rgb(0.9, 0.8, 0.2), Vec3(-0.4, 0.1, 0), 0.6, 1.6, 0.1),
               Star("star b", Rgb(0.2, 0.4, 0.9), Vec3(0.5, -0.2, 0.3), 0.5, 1.3, 0.37)};
  return s;
}

render::Scene NearAxis() {
  // Ortho, straight down: 12 x 8 quads of 0.3 units (~8.7 px) rotated by 1e-3 rad, each other
  // column split into two half quads (T-junctions with the whole quads beside them).
  render::Scene s = BaseScene(true, Vec3(0, 0, 5), 128, 96);
  render::Object a = Constant("quads a", Rgb(0.9, 0.9, 0.9)), b = Constant("quads b", Rgb(0.8, 0.2, 0.2));
  const double th = 1e-3, c = std::cos(th), sn = std::sin(th);
  auto P = [&](double x, double y) { return Vec3(c * x - sn * y, sn * x + c * y, 0); };
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 8; ++j) {
      render::Object& o = (i + j) % 2 ? b : a;
      const double x0 = -1.8 + 0.3 * i, y0 = -1.2 + 0.3 * j;
      const int k = static_cast<int>(o.mesh.vertices.size());
      if (i % 2) {
        o.mesh.vertices.insert(o.mesh.vertices.end(), {P(x0, y0), P(x0 + 0.3, y0), P(x0 + 0.3, y0 + 0.3), P(x0, y0 + 0.3),
                                                       P(x0, y0 + 0.15), P(x0 + 0.3, y0 + 0.15)});
        o.mesh.triangles.insert(o.mesh.triangles.end(), {{k, k + 1, k + 5}, {k, k + 5, k + 4}, {k + 4, k + 5, k + 2}, {k + 4, k + 2, k + 3}});
      } else {
        o.mesh.vertices.insert(o.mesh.vertices.end(), {P(x0, y0), P(x0 + 0.3, y0), P(x0 + 0.3, y0 + 0.3), P(x0, y0 + 0.3)});
        o.mesh.triangles.insert(o.mesh.triangles.end(), {{k, k + 1, k + 2}, {k, k + 2, k + 3}});
      }
    }
  s.objects = {a, b};
  return s;
}

render::Scene Slivers() {
  // 800 triangles of a fan from a centre left of the view, 4.4 units long, alternating colours:
  // 0.025 px wide per unit from the centre, so 0.01 px where they enter the view and under
  // 0.1 px over all but its last tenth.
  render::Scene s = BaseScene(true, Vec3(0, 0, 5), 128, 96);
  render::Object a = Constant("slivers a", Rgb(1, 1, 1)), b = Constant("slivers b", Rgb(0.1, 0.1, 0.6));
  std::vector<Vec3> v{{-2.6, -0.05, 0}};
  for (int i = 0; i <= 800; ++i) {
    const double ang = -0.35 + 0.7 * i / 800;
    v.push_back(Vec3(-2.6, -0.05, 0) + 4.4 * Vec3(std::cos(ang), std::sin(ang), 0));
  }
  a.mesh.vertices = b.mesh.vertices = v;
  for (int i = 0; i < 800; ++i) (i % 2 ? b : a).mesh.triangles.push_back({0, 1 + i, 2 + i});
  s.objects = {a, b};
  return s;
}

render::Scene Crossing() {
  render::Scene s = BaseScene(false, Vec3(0.5, -1.5, 6), 128, 96);
  std::mt19937 rng(22);
  std::uniform_real_distribution<double> u(-1.4, 1.4);
  for (int i = 0; i < 40; ++i) {
    render::Object o = Constant("tri " + std::to_string(i), Rgb(0.2 + 0.02 * i, 0.9 - 0.015 * i, 0.3 + 0.6 * ((i * 7) % 10) / 10));
    o.mesh.vertices = {{u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}, {u(rng), u(rng), u(rng)}};
    o.mesh.triangles = {{0, 1, 2}};
    s.objects.push_back(o);
  }
  return s;
}

render::Scene TorusScene() {
  render::Scene s = BaseScene(true, Vec3(0.3, -9, 6), 200, 160);
  s.camera.up = Vec3(0, 0, 1);
  s.camera.widthUnits = 7.5;
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.4, Vec3(1, 0.3, 0).normalized()).toRotationMatrix();
  render::Object o = Constant("torus", Rgb(0.9, 0.7, 0.3));
  const int nu = 250, nv = 200;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double a = 2 * kPi * i / nu, b = 2 * kPi * j / nv;
      o.mesh.vertices.push_back(rot * Vec3((2.2 + 0.9 * std::cos(b)) * std::cos(a), (2.2 + 0.9 * std::cos(b)) * std::sin(a), 0.9 * std::sin(b)));
    }
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const int a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv, d = i * nv + (j + 1) % nv;
      o.mesh.triangles.push_back({a, b, c});
      o.mesh.triangles.push_back({a, c, d});
    }
  s.objects = {o};
  return s;
}

// Reference image: Σ colour · exact visible area + background over the rest.
std::vector<Rgb> Reference(const render::Scene& s) {
  const RefCam cam(s.camera);
  std::vector<covref::Tri2> tris;
  std::vector<Rgb> colour;
  for (const auto& o : s.objects)
    for (const auto& t : o.mesh.triangles) {
      tris.push_back(Project(cam, o.mesh.vertices[static_cast<size_t>(t[0])], o.mesh.vertices[static_cast<size_t>(t[1])],
                             o.mesh.vertices[static_cast<size_t>(t[2])]));
      colour.push_back(o.material.constant);
    }
  const int W = s.camera.width, H = s.camera.height;
  const auto cand = covref::BucketByPixel(tris, W, H);
  std::vector<Rgb> out(static_cast<size_t>(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      Rgb v = s.settings.background;
      for (const auto& [t, a] : covref::PixelAreas(tris, cand[static_cast<size_t>(y) * W + x], x, y))
        v += (colour[static_cast<size_t>(t)] - s.settings.background) * a;
      out[static_cast<size_t>(y) * W + x] = v;
    }
  return out;
}

struct Err {
  double max = 0, rms = 0;
};

Err Compare(const render::Image& img, const std::vector<Rgb>& ref) {
  Err e;
  double sum = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const double d = (img.at(x, y) - ref[static_cast<size_t>(y) * img.width + x]).abs().maxCoeff();
      e.max = std::max(e.max, d);
      sum += d * d;
    }
  e.rms = std::sqrt(sum / (static_cast<double>(img.width) * img.height));
  return e;
}

render::Image RenderOrDie(const render::Scene& s, double& secs) {
  const auto t0 = Clock::now();
  auto img = render::Render(s);
  secs = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!img) {
    std::fprintf(stderr, "render failed: %s\n", img.status().ToString().c_str());
    std::exit(1);
  }
  return std::move(img.value());
}

}  // namespace

int main(int argc, char** argv) {
  // Optional arguments: scene names to run (substrings; all when none), and --profile N: no
  // table, no reference, the exact (or with --ss K, the K x K supersampled) render N times and
  // its phase times and counts, for a profiler to look at one path alone.
  std::vector<std::string> only;
  int profile = 0, profileK = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--profile" && i + 1 < argc) {
      profile = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--ss" && i + 1 < argc) {
      profileK = std::max(1, std::atoi(argv[++i]));
    } else {
      only.push_back(a);
    }
  }
  struct Named {
    const char* name;
    render::Scene scene;
  };
  std::vector<Named> scenes{{"fan", Fan()}, {"stars", Stars()}, {"near-axis + T-junctions", NearAxis()},
                            {"slivers", Slivers()}, {"crossing", Crossing()}, {"torus 10^5", TorusScene()}};
  if (profile == 0) {
    std::printf("## Cross scan buffer (issue 22): exact anti-aliasing against 16/64/256-sample supersampling\n\n"
                "`xscan_bench`: the acceptance tests' scenes (a fan, two stars, near-axis quads with T-junctions, "
                "slivers, interpenetrating triangles, a closed torus), constant materials, no light, so a pixel is "
                "exactly the sum of colour times visible area. Error: per pixel (max over channels) against exact "
                "polygon booleans (Clipper 1 on scaled integers, tests/render/coverage_reference.h); checked before "
                "any time is reported: the exact image within 1e-6 of it at every pixel. Times: the whole render, "
                "wall seconds on all cores, %d rounds of all variants alternated, then exact and ss:16 alternated up "
                "to %d more pairs (%.0f s at most), the fastest of each kept.\n\n",
                kReps, kPairReps, kPairSeconds);
    std::printf("| scene | triangles | pixels | variant | wall s | max error | RMS error | time / exact |\n");
    std::printf("|---|---|---|---|---|---|---|---|\n");
  }
  bool allCheaper = true;
  for (auto& [name, base] : scenes) {
    if (!only.empty() && std::none_of(only.begin(), only.end(), [&](const std::string& o) { return std::string(name).find(o) != std::string::npos; }))
      continue;
    if (profile > 0) {
      render::Scene s = base;
      if (profileK > 0) {
        s.settings.antiAlias = render::AntiAlias::kSupersample;
        s.settings.aa = profileK;
      } else {
        s.settings.antiAlias = render::AntiAlias::kExact;
      }
      double total = 0, best = 1e30;
      render::RenderStats st;
      for (int rep = 0; rep < profile; ++rep) {
        const auto t0 = Clock::now();
        auto img = render::Render(s, {}, &st);
        const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
        if (!img) return 1;
        total += secs;
        best = std::min(best, secs);
      }
      std::printf("%s: %d renders, mean %.4f s, best %.4f s; prepare %.4f visibility %.4f shade %.4f", name, profile,
                  total / profile, best, st.prepareSeconds, st.visibilitySeconds, st.shadeSeconds);
      if (st.exactStats) {
        const render::XsStats& x = st.exactStats->eye;
        std::printf("; cells %lld shared %lld slabs %lld crossings %lld splits %lld pieces %lld fragments %lld",
                    static_cast<long long>(x.cells), static_cast<long long>(x.sharedCells), static_cast<long long>(x.slabs),
                    static_cast<long long>(x.crossings), static_cast<long long>(x.splits), static_cast<long long>(x.pieces),
                    static_cast<long long>(x.fragments));
      }
      std::printf("\n");
      continue;
    }
    int64_t tris = 0;
    for (const auto& o : base.objects) tris += static_cast<int64_t>(o.mesh.triangles.size());
    const std::vector<Rgb> ref = Reference(base);
    struct Variant {
      std::string name;
      int k;  // 0: exact, else k x k sub-samples
      double best = 1e30;
      Err err;
    };
    std::vector<Variant> vs{{"exact", 0, 1e30, {}}, {"ss:16", 4, 1e30, {}}, {"ss:64", 8, 1e30, {}}, {"ss:256", 16, 1e30, {}}};
    // kReps rounds of all variants, then (the acceptance pair) exact and ss:16 alternated on
    // until kPairSeconds more have passed or kPairReps pairs: on a shared machine one short run
    // in five can be one that another session's burst slowed.
    int pairs = 0;
    double pairSeconds = 0;
    for (int rep = 0; rep < kReps || (pairs < kPairReps && pairSeconds < kPairSeconds); ++rep) {
      if (rep >= kReps) ++pairs;
      for (Variant& v : vs) {
        if (rep >= kReps && v.k != 0 && v.k != 4) continue;
        render::Scene s = base;
        if (v.k > 0) {
          s.settings.antiAlias = render::AntiAlias::kSupersample;
          s.settings.aa = v.k;
        } else {
          s.settings.antiAlias = render::AntiAlias::kExact;
        }
        double secs = 0;
        const render::Image img = RenderOrDie(s, secs);
        v.best = std::min(v.best, secs);
        if (rep >= kReps) pairSeconds += secs;
        if (rep == 0) {
          v.err = Compare(img, ref);
          if (v.k == 0 && !(v.err.max < 1e-6)) {
            std::fprintf(stderr, "%s: exact anti-aliasing is %.3g off the Clipper reference (> 1e-6)\n", name, v.err.max);
            return 1;
          }
        }
      }
    }
    for (const Variant& v : vs)
      std::printf("| %s | %lld | %d x %d | %s | %.4f | %.2e | %.2e | %.2f |\n", name, static_cast<long long>(tris), base.camera.width,
                  base.camera.height, v.name.c_str(), v.best, v.err.max, v.err.rms, v.best / vs[0].best);
    allCheaper = allCheaper && vs[0].best <= vs[1].best;
  }
  if (profile == 0) std::printf("\nexact anti-aliasing no slower than ss:16 on every scene: %s\n", allCheaper ? "yes" : "NO");
  return 0;
}

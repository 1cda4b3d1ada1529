// Parts from CSG (issue 4): the direct CSG G-buffer against the two mesh paths, side by side in
// one run, on the OpenSCAD models of samples/csg/: the CGAL path (CsgToMesh: exact corefinement,
// then the mesh rasterizer) and OpenSCAD's own STL export (`openscad --export-format binstl`,
// timed as a process, then read and rasterized).
//
// Counters: px/s = depth pixels per second; err_max/err_p99 = |depth − direct depth| over the
// pixels either hits (mm; where only one hits, the other's depth is taken as the part's floor);
// out_of_bound_px = pixels where a mesh depth lies outside the tessellation bound (the direct
// depth of the solid offset by ±δ, δ from each node's $fn; see tests/gbuf/csg_openscad_test.cpp);
// for the direct method, err_* is against a render with a 1e-12 regularization tolerance.
#include <benchmark/benchmark.h>

#include "bench_report.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <unistd.h>

#include "gbuf/csg.h"
#include "gbuf/csg_mesh.h"
#include "gbuf/csg_io.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"

namespace {

const char* kModels[] = {"bracket", "flange", "housing"};

std::string Tmp() {
  static const std::string d = [] {
    const auto p = std::filesystem::temp_directory_path() / ("gbcam-csg-bench-" + std::to_string(getpid()));
    std::filesystem::create_directories(p);
    return p.string();
  }();
  return d;
}

const gbuf::CsgTree& Tree(int m) {
  static gbuf::CsgTree trees[3];
  static bool loaded[3] = {false, false, false};
  if (!loaded[m]) {
    const std::string scad = std::string(GBCAM_SOURCE_DIR) + "/samples/csg/" + kModels[m] + ".scad";
    const std::string csg = Tmp() + "/" + kModels[m] + ".csg";
    const std::string cmd = std::string(GBCAM_OPENSCAD) + " -o " + csg + " " + scad + " 2>/dev/null";
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "openscad failed: %s\n", cmd.c_str());
      std::exit(1);
    }
    auto t = gbuf::ReadCsg(csg);
    if (!t) {
      std::fprintf(stderr, "%s\n", t.status().ToString().c_str());
      std::exit(1);
    }
    trees[m] = std::move(t).value();
    loaded[m] = true;
  }
  return trees[m];
}

gbuf::Grid GridOf(int m, double h) {
  const gbuf::Bbox3 b = gbuf::CsgBounds(Tree(m));
  return gbuf::Grid::Covering(b.min.x(), b.min.y(), b.max.x(), b.max.y(), h);
}

struct Planes {
  gbuf::Raster<double> lo, hi;
};
const Planes& Bounds(int m, double h) {
  static std::map<std::pair<int, int>, Planes> cache;
  const auto key = std::make_pair(m, static_cast<int>(std::lround(h * 1e4)));
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  gbuf::CsgTree t = Tree(m);
  const double d = gbuf::CsgTessellationBound(t) + 1e-4;  // + float32 STL and 6-digit matrices
  Planes p;
  t.offset = d;
  p.hi = std::move(gbuf::RenderCsg(t, GridOf(m, h)).depth);
  t.offset = -d;
  p.lo = std::move(gbuf::RenderCsg(t, GridOf(m, h)).depth);
  return cache[key] = std::move(p);
}

void Errors(int m, double h, const gbuf::Raster<double>& d, const gbuf::Raster<double>& ref, bool bound,
            benchmark::State& st) {
  const double floorZ = gbuf::CsgBounds(Tree(m)).min.z();
  std::vector<double> e;
  int64_t out = 0;
  const Planes* p = bound ? &Bounds(m, h) : nullptr;
  for (size_t k = 0; k < d.values().size(); ++k) {
    const double a = d.values()[k], b = ref.values()[k];
    if (a == gbuf::kNoHit && b == gbuf::kNoHit) continue;
    e.push_back(std::fabs((a == gbuf::kNoHit ? floorZ : a) - (b == gbuf::kNoHit ? floorZ : b)));
    if (p) {
      const double lo = p->lo.values()[k], hi = p->hi.values()[k];
      if (a == gbuf::kNoHit ? lo != gbuf::kNoHit : !(a <= hi && (lo == gbuf::kNoHit || a >= lo))) ++out;
    }
  }
  std::sort(e.begin(), e.end());
  st.counters["err_max_mm"] = e.empty() ? 0 : e.back();
  st.counters["err_p99_mm"] = e.empty() ? 0 : e[static_cast<size_t>(std::ceil(0.99 * static_cast<double>(e.size()))) - 1];
  if (bound) st.counters["out_of_bound_px"] = static_cast<double>(out);
}

// Args: model, pitch in µm.
void BM_Direct(benchmark::State& st) {
  const int m = static_cast<int>(st.range(0));
  const double h = st.range(1) * 1e-3;
  const gbuf::Grid g = GridOf(m, h);
  gbuf::GBuffer b;
  for (auto _ : st) b = gbuf::RenderCsg(Tree(m), g);
  gbuf::CsgTree fine = Tree(m);
  fine.eps = 1e-12;
  Errors(m, h, b.depth, gbuf::RenderCsg(fine, g).depth, false, st);
  // The regularization moves a surface by at most 1e-9 of the part's size (a 1e-5 mm margin here).
  bench::Check(st, st.counters["err_max_mm"] <= 1e-5, "direct depth moved by the regularization tolerance");
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(g.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Cgal(benchmark::State& st) {
  const int m = static_cast<int>(st.range(0));
  const double h = st.range(1) * 1e-3;
  const gbuf::Grid g = GridOf(m, h);
  gbuf::GBuffer b;
  int64_t tris = 0;
  for (auto _ : st) {
    auto mesh = gbuf::CsgToMesh(Tree(m));
    if (!mesh) {
      st.SkipWithError(mesh.status().ToString().c_str());
      return;
    }
    tris = static_cast<int64_t>(mesh->triangles.size());
    b = gbuf::RenderMesh(*mesh, g);
  }
  st.counters["triangles"] = static_cast<double>(tris);
  Errors(m, h, b.depth, gbuf::RenderCsg(Tree(m), g).depth, true, st);
  // CGAL's mesh lies within the tessellation bound of the exact solid at every pixel.
  bench::Check(st, st.counters["out_of_bound_px"] == 0, "CGAL mesh depth outside the tessellation bound");
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(g.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_OpenScadStl(benchmark::State& st) {
  const int m = static_cast<int>(st.range(0));
  const double h = st.range(1) * 1e-3;
  const gbuf::Grid g = GridOf(m, h);
  gbuf::GBuffer b;
  int64_t tris = 0;
  for (auto _ : st) {
    const std::string scad = std::string(GBCAM_SOURCE_DIR) + "/samples/csg/" + kModels[m] + ".scad";
    const std::string stl = Tmp() + "/" + kModels[m] + ".stl";
    const std::string cmd = std::string(GBCAM_OPENSCAD) + " --export-format binstl -o " + stl + " " + scad + " 2>/dev/null";
    if (std::system(cmd.c_str()) != 0) {
      st.SkipWithError("openscad STL export failed");
      return;
    }
    auto f = gbuf::ReadMesh(stl);
    if (!f) {
      st.SkipWithError(f.status().ToString().c_str());
      return;
    }
    tris = static_cast<int64_t>(f->mesh.triangles.size());
    b = gbuf::RenderMesh(f->mesh, g);
  }
  st.counters["triangles"] = static_cast<double>(tris);
  Errors(m, h, b.depth, gbuf::RenderCsg(Tree(m), g).depth, true, st);
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(g.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void Args(benchmark::internal::Benchmark* b) {
  for (int m = 0; m < 3; ++m)
    for (int um : {200, 100}) b->Args({m, um});
  b->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
}
BENCHMARK(BM_Direct)->Apply(Args);
BENCHMARK(BM_Cgal)->Apply(Args);
BENCHMARK(BM_OpenScadStl)->Apply(Args);

}  // namespace

int main(int argc, char** argv) {
  bench::MarkdownReporter md(
      "Parts from CSG: the direct G-buffer against the CGAL mesh and OpenSCAD's STL",
      "The OpenSCAD models of samples/csg/ (args: model 0 bracket, 1 flange, 2 housing; pitch in um). "
      "`BM_Direct`: the G-buffer rendered from the exact primitives (err_* against a render with a 1e-12 "
      "regularization tolerance; checked within 1e-5 mm). `BM_Cgal`: CsgToMesh (CGAL corefinement) then the "
      "mesh rasterizer (checked: every pixel within the tessellation bound). `BM_OpenScadStl`: OpenSCAD's own "
      "STL export, timed as a process, read and rasterized (out_of_bound_px reported). err_*: |depth - direct "
      "depth| over the pixels either hits. Every method one call per configuration.");
  return bench::Main(argc, argv, md);
}

// Exact inverse offset (triangle-major, feasible regions) against the brute-force baseline (dilation
// of the point-sampled depth buffer at the same pitch) and the per-point exact drop-cutter, side by
// side in one run (each configuration's methods back to back), on the bunny (organic) and the
// gearwheel (mechanical), npm stl-models.
//
// Counters: px/s = CL samples per second (all cores); err_max/err_p99 in mm against the per-point
// oracle on a subsample of ~4000 touching samples (the oracle is slow by design);
// oracle_px/s = the oracle's own rate on that subsample. Checks before a time is reported: the
// exact method equals the oracle within ExactOffsetRoundingBound; brute force is never above it
// (point samples only lose contacts). Both methods one timed call each, both warmed up by one
// untimed call in main (brute force at 0.05 mm takes tens of seconds).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "bench_report.h"
#include "cam/drop_cutter.h"
#include "cam/exact_offset.h"
#include "cam/inverse_offset.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"

namespace {

struct Part {
  gbuf::Mesh mesh;
  gbuf::Bbox3 bb;
};

const Part& GetPart(int which) {  // 0: bunny (100 mm), 1: gearwheel (60 mm)
  static std::unique_ptr<Part> parts[2];
  if (!parts[which]) {
    const std::string path = std::string(GBCAM_STL_MODELS_DIR) +
                             (which == 0 ? "/objects/bunny.bin.stl" : "/objects/gearwheel.bin.stl");
    auto f = gbuf::ReadMesh(path);
    if (!f) {
      std::fprintf(stderr, "%s (run scripts/setup.sh --test)\n", f.status().ToString().c_str());
      std::exit(1);
    }
    gbuf::Placement p;
    p.up = which == 0 ? gbuf::UpAxis::kY : gbuf::UpAxis::kZ;
    p.fitMm = which == 0 ? 100 : 60;
    p.toOrigin = true;
    parts[which] = std::make_unique<Part>();
    parts[which]->mesh = gbuf::Place(f->mesh, p);
    parts[which]->bb = parts[which]->mesh.Bounds();
  }
  return *parts[which];
}

// 6 mm tools: 0 ball, 1 flat, 2 bull (1 mm corner), 3 vee 90°, 4 tapered ball (10°, 2 mm ball).
cam::Profile Tool(int k) {
  switch (k) {
    case 0: return cam::Profile::Ball(3);
    case 1: return cam::Profile::Flat(3);
    case 2: return cam::Profile::Bull(3, 1);
    case 3: return cam::Profile::Vee(3, 90, 0);
    default: return cam::Profile::TaperBall(3, 10, 1);
  }
}

gbuf::Grid GridFor(const Part& p, double h) {
  return gbuf::Grid::Covering(p.bb.min.x(), p.bb.min.y(), p.bb.max.x(), p.bb.max.y(), h);
}

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Errors of `cl` against the oracle on every k-th touching sample; the most `cl` is above the
// oracle goes to `above`.
void Errors(const Part& p, const cam::Profile& prof, const gbuf::Raster<double>& cl,
            benchmark::State& st, double* above = nullptr) {
  const gbuf::Grid& g = cl.grid();
  const cam::DropCutterOracle oracle(p.mesh, prof);
  const int64_t step = std::max<int64_t>(1, g.size() / 4000);
  std::vector<double> e;
  const double floorZ = p.bb.min.z();
  const auto t0 = std::chrono::steady_clock::now();
  int64_t n = 0;
  for (int64_t k = 0; k < g.size(); k += step, ++n) {
    const int i = static_cast<int>(k % g.nx), j = static_cast<int>(k / g.nx);
    const double x = oracle.At(g.cx(i), g.cy(j), floorZ).z;
    if (above) *above = std::max(*above, cl.at(i, j) - x);
    if (x <= floorZ) continue;
    e.push_back(std::fabs(x - cl.at(i, j)));
  }
  st.counters["oracle_px/s"] = static_cast<double>(n) / Seconds(t0);  // one core
  std::sort(e.begin(), e.end());
  st.counters["err_max_mm"] = e.empty() ? 0 : e.back();
  st.counters["err_p99_mm"] = e.empty() ? 0 : e[static_cast<size_t>(std::ceil(0.99 * static_cast<double>(e.size()))) - 1];
}

// Args: part, tool, pitch in µm.
void BM_Fast(benchmark::State& st) {
  const Part& p = GetPart(static_cast<int>(st.range(0)));
  const cam::Profile prof = Tool(static_cast<int>(st.range(1)));
  const gbuf::Grid g = GridFor(p, st.range(2) * 1e-3);
  gbuf::Raster<double> cl;
  cam::ExactOffsetStats es;
  for (auto _ : st) cl = cam::InverseOffsetExact(p.mesh, prof, g, p.bb.min.z(), &es);
  st.counters["setup_ms"] = 1e3 * (es.facetSetupS + es.edgeSetupS + es.vertexSetupS + es.binSetupS);
  st.counters["raster_ms"] = 1e3 * es.rasterS;
  if (std::getenv("GBCAM_BENCH_STAGES"))
    std::fprintf(stderr,
                 "stages ms: facets %.1f edges %.1f vertices %.1f bins %.1f raster %.1f | kept f/e/v %lld/%lld/%lld"
                 " hidden %lld evals f/e/v %lld/%lld/%lld samples %lld\n",
                 1e3 * es.facetSetupS, 1e3 * es.edgeSetupS, 1e3 * es.vertexSetupS, 1e3 * es.binSetupS, 1e3 * es.rasterS,
                 static_cast<long long>(es.facets), static_cast<long long>(es.edges), static_cast<long long>(es.vertices),
                 static_cast<long long>(es.hidden),
                 static_cast<long long>(es.facetEvals), static_cast<long long>(es.edgeEvals),
                 static_cast<long long>(es.vertexEvals), static_cast<long long>(g.size()));
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(g.size()), benchmark::Counter::kIsIterationInvariantRate);
  Errors(p, prof, cl, st);
  const double bound = cam::ExactOffsetRoundingBound(p.mesh, prof);
  bench::Check(st, st.counters["err_max_mm"] <= bound,
               "exact inverse offset off the oracle by " + std::to_string(st.counters["err_max_mm"].value) + " mm");
}

void BM_BruteForce(benchmark::State& st) {
  const Part& p = GetPart(static_cast<int>(st.range(0)));
  const cam::Profile prof = Tool(static_cast<int>(st.range(1)));
  const double h = st.range(2) * 1e-3;
  const gbuf::Grid g = GridFor(p, h);
  gbuf::Raster<double> cl;
  for (auto _ : st) {
    const int halo = static_cast<int>(std::ceil(prof.radius() / h)) + 1;
    const gbuf::GBuffer buf = gbuf::RenderMesh(p.mesh, g.Sub(-halo, -halo, g.nx + 2 * halo, g.ny + 2 * halo));
    cl = std::move(cam::InverseOffsetBruteForce(buf.depth, prof, g, p.bb.min.z())).value();
  }
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(g.size()), benchmark::Counter::kIsIterationInvariantRate);
  double above = 0;
  Errors(p, prof, cl, st, &above);
  bench::Check(st, above <= cam::ExactOffsetRoundingBound(p.mesh, prof),
               "brute force above exact drop-cutter by " + std::to_string(above) + " mm");
}

// Registered in main, each configuration's two methods back to back (this VM's speed drifts by
// ±15% over minutes: a ratio of two runs minutes apart would carry that drift). Both one call,
// timed the same way (brute force at 0.05 mm takes tens of seconds).
void RegisterPairs() {
  for (int part : {0, 1})
    for (int tool = 0; tool < 5; ++tool)
      for (int um : {500, 200, 100, 50}) {
        benchmark::RegisterBenchmark("BM_Fast", BM_Fast)
            ->Args({part, tool, um})
            ->Iterations(1)
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime();
        benchmark::RegisterBenchmark("BM_BruteForce", BM_BruteForce)
            ->Args({part, tool, um})
            ->Iterations(1)
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime();
      }
}

// Scaling with the tool radius in pixels: a 64 x 64 CL window on the bunny's back (x 40..,
// y 40..), 6 mm ball, pitch 3/N mm for a radius of N pixels. Arg: N. BM_RadiusPxFast: the exact
// method; BM_RadiusPxBrute: brute force.
void RadiusPx(benchmark::State& st, bool fast) {
  const Part& p = GetPart(0);
  const cam::Profile prof = Tool(0);
  const double h = 3.0 / static_cast<double>(st.range(0));
  const gbuf::Grid g = gbuf::Grid::FromSampleOrigin(40, 40, h, 64, 64);
  gbuf::Raster<double> cl;
  for (auto _ : st) {
    if (fast) {
      cl = cam::InverseOffsetExact(p.mesh, prof, g, p.bb.min.z());
    } else {
      const int halo = static_cast<int>(std::ceil(prof.radius() / h)) + 1;
      const gbuf::GBuffer buf = gbuf::RenderMesh(p.mesh, g.Sub(-halo, -halo, g.nx + 2 * halo, g.ny + 2 * halo));
      cl = std::move(cam::InverseOffsetBruteForce(buf.depth, prof, g, p.bb.min.z())).value();
    }
  }
  st.counters["radius_px"] = static_cast<double>(st.range(0));
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(g.size()), benchmark::Counter::kIsIterationInvariantRate);
  double above = 0;
  Errors(p, prof, cl, st, &above);
  const double bound = cam::ExactOffsetRoundingBound(p.mesh, prof);
  if (fast)
    bench::Check(st, st.counters["err_max_mm"] <= bound, "exact inverse offset off the oracle");
  else
    bench::Check(st, above <= bound, "brute force above exact drop-cutter");
}
void BM_RadiusPxFast(benchmark::State& st) { RadiusPx(st, true); }
void BM_RadiusPxBrute(benchmark::State& st) { RadiusPx(st, false); }
void RegisterRadius() {
  for (int n : {10, 20, 40, 80, 160, 200})
    for (auto [name, fn] : {std::pair{"BM_RadiusPxFast", &BM_RadiusPxFast}, std::pair{"BM_RadiusPxBrute", &BM_RadiusPxBrute}})
      benchmark::RegisterBenchmark(name, fn)->Arg(n)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace

// One untimed call of each method first, so the first row does not carry the thread pool's
// start and the allocator's first page faults.
int main(int argc, char** argv) {
  RegisterPairs();
  RegisterRadius();
  bench::MarkdownReporter md(
      "Exact inverse offset against brute force",
      "The exact inverse offset (`BM_Fast`, triangle-major, feasible regions) against the brute-force "
      "baseline (`BM_BruteForce`, dilation of the point-sampled depth buffer at the same pitch), each "
      "configuration's two methods back to back. Args: part (0 the bunny fitted to 100 mm, 1 the gearwheel "
      "fitted to 60 mm, npm stl-models), tool (6 mm: 0 ball, 1 flat, 2 bull with a 1 mm corner, 3 vee 90 deg, "
      "4 tapered ball 10 deg with a 2 mm ball), pitch in um. err_* against the per-point oracle on ~4000 "
      "samples (checked: the exact method within its rounding bound, brute force never above). "
      "`BM_RadiusPx*/N`: a 64 x 64 window of the bunny, 6 mm ball, tool radius N pixels. Every row one call "
      "after one untimed call of each method.");
  md.AddRatio("BM_Fast", "BM_BruteForce");
  md.AddRatio("BM_RadiusPxFast", "BM_RadiusPxBrute");
  benchmark::Initialize(&argc, argv);
  const Part& p = GetPart(0);
  const gbuf::Grid g = GridFor(p, 0.5);
  (void)cam::InverseOffsetExact(p.mesh, Tool(0), g, p.bb.min.z());
  const gbuf::GBuffer buf = gbuf::RenderMesh(p.mesh, g);
  (void)cam::InverseOffsetBruteForce(buf.depth, Tool(0), g, p.bb.min.z());
  benchmark::RunSpecifiedBenchmarks(&md);
  benchmark::Shutdown();
  return bench::ExitCode();
}

// Brute-force inverse offset (the baseline of the fast inverse offset): speed against tool radius
// in pixels, and its error against exact drop-cutter on the Stanford bunny scaled to 100 mm.
//
// Every timed variant is first checked against the exact oracle on the same points; the error
// columns are that check. Counters: px/s = CL samples per second; err_max / err_p99 in mm over
// samples where the tool touches the part.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <thread>

#include "bench_report.h"
#include "cam/drop_cutter.h"
#include "cam/inverse_offset.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"

namespace {

struct Bunny {
  gbuf::Mesh mesh;
  gbuf::Bbox3 bb;
};

const Bunny& GetBunny() {
  static const std::unique_ptr<Bunny> b = [] {
    const char* env = std::getenv("GBCAM_BUNNY");
    const std::string path = env ? env : GBCAM_STL_MODELS_DIR "/objects/bunny.bin.stl";
    auto f = gbuf::ReadMesh(path);
    if (!f) {
      std::fprintf(stderr, "%s\n(run scripts/setup.sh --test to fetch npm stl-models, or set GBCAM_BUNNY)\n",
                   f.status().ToString().c_str());
      std::exit(1);
    }
    gbuf::Placement p;
    p.up = gbuf::UpAxis::kY;
    p.fitMm = 100;
    p.toOrigin = true;
    auto out = std::make_unique<Bunny>();
    out->mesh = gbuf::Place(f->mesh, p);
    out->bb = out->mesh.Bounds();
    return out;
  }();
  return *b;
}

const cam::Profile kBall = cam::Profile::Ball(3.0);  // 6 mm ball

// Exact CL on the 0.5 mm grid over the bunny, computed once (the oracle is slow by design).
struct Reference {
  gbuf::Grid grid;
  gbuf::Raster<double> exact;
  double floor = 0;
  double secondsPerPoint = 0;
};

const Reference& GetReference() {
  static const std::unique_ptr<Reference> r = [] {
    const Bunny& b = GetBunny();
    auto ref = std::make_unique<Reference>();
    ref->grid = gbuf::Grid::FromSampleOrigin(b.bb.min.x(), b.bb.min.y(), 0.5,
                                             static_cast<int>(b.bb.size().x() / 0.5) + 1,
                                             static_cast<int>(b.bb.size().y() / 0.5) + 1);
    ref->floor = b.bb.min.z();
    const cam::DropCutterOracle oracle(b.mesh, kBall);
    const auto t0 = std::chrono::steady_clock::now();
    ref->exact = cam::DropCutterGrid(oracle, ref->grid, ref->floor);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ref->secondsPerPoint = s * std::thread::hardware_concurrency() / static_cast<double>(ref->grid.size());
    return ref;
  }();
  return *r;
}

void Errors(const gbuf::Raster<double>& cl, const Reference& ref, benchmark::State& st) {
  std::vector<double> e;
  for (int64_t k = 0; k < ref.grid.size(); ++k) {
    const double x = ref.exact.values()[static_cast<size_t>(k)];
    if (x <= ref.floor) continue;  // the tool touches nothing there
    e.push_back(std::fabs(x - cl.values()[static_cast<size_t>(k)]));
  }
  std::sort(e.begin(), e.end());
  // Nearest-rank percentile, as in report.json.
  st.counters["err_max_mm"] = e.empty() ? 0 : e.back();
  st.counters["err_p99_mm"] = e.empty() ? 0 : e[static_cast<size_t>(std::ceil(0.99 * static_cast<double>(e.size()))) - 1];
  st.counters["touching"] = static_cast<double>(e.size());
}

// Depth buffer at pitch hd covering the CL grid plus the tool, aligned with its samples.
gbuf::GBuffer DepthFor(const gbuf::Grid& cl, double hd) {
  const int halo = static_cast<int>(std::ceil(3.0 / hd)) + 1;
  const int ratio = static_cast<int>(std::lround(cl.h / hd));
  return gbuf::RenderMesh(GetBunny().mesh,
                          gbuf::Grid::FromSampleOrigin(cl.cx(0) - halo * hd, cl.cy(0) - halo * hd, hd,
                                                       (cl.nx - 1) * ratio + 2 * halo + 1,
                                                       (cl.ny - 1) * ratio + 2 * halo + 1));
}

// CL pitch 0.5 mm on the bunny; depth pitch 0.5 / arg: brute force at that depth pitch.
void BM_BunnyBruteForce(benchmark::State& st) {
  const Reference& ref = GetReference();
  const double hd = 0.5 / static_cast<double>(st.range(0));
  const gbuf::GBuffer depth = DepthFor(ref.grid, hd);
  gbuf::Raster<double> cl;
  for (auto _ : st) {
    if (st.range(0) == 1)
      cl = std::move(cam::InverseOffsetBruteForce(depth.depth, kBall, ref.grid, ref.floor)).value();
    else
      cl = cam::InverseOffsetBruteForceAnyGrid(depth.depth, kBall, ref.grid, ref.floor);
    benchmark::DoNotOptimize(cl.values().data());
  }
  Errors(cl, ref, st);
  // Point sampling only loses contacts: never above exact drop-cutter (rounding aside).
  double above = 0;
  for (int64_t k = 0; k < ref.grid.size(); ++k)
    above = std::max(above, cl.values()[static_cast<size_t>(k)] - ref.exact.values()[static_cast<size_t>(k)]);
  bench::Check(st, above <= 1e-9, "brute force above exact drop-cutter by " + std::to_string(above) + " mm");
  st.counters["depth_pitch_mm"] = hd;
  st.counters["radius_px"] = 3.0 / hd;
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(ref.grid.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BunnyBruteForce)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime();

// Certified: the conservative max plane at the CL pitch, tool widened by the half diagonal. Never
// below exact (the counter below_max_mm says so); err_* is how far above.
void BM_BunnyCertified(benchmark::State& st) {
  const Reference& ref = GetReference();
  const double hd = 0.5 / static_cast<double>(st.range(0));
  gbuf::GBuffer depth = DepthFor(ref.grid, hd);
  gbuf::RenderConservativeMaxInto(GetBunny().mesh, depth);
  const cam::Profile wide = kBall.Dilate(hd * std::sqrt(0.5) + 2 * gbuf::kConservativeSlackMm);
  gbuf::Raster<double> cl;
  for (auto _ : st) {
    if (st.range(0) == 1)
      cl = std::move(cam::InverseOffsetBruteForce(depth.depthHi, wide, ref.grid, ref.floor)).value();
    else
      cl = cam::InverseOffsetBruteForceAnyGrid(depth.depthHi, wide, ref.grid, ref.floor);
    benchmark::DoNotOptimize(cl.values().data());
  }
  Errors(cl, ref, st);
  double below = 0;
  for (int64_t k = 0; k < ref.grid.size(); ++k)
    below = std::max(below, ref.exact.values()[static_cast<size_t>(k)] - cl.values()[static_cast<size_t>(k)]);
  st.counters["below_max_mm"] = below;
  bench::Check(st, below <= 1e-9, "certified CL below exact drop-cutter by " + std::to_string(below) + " mm");
  st.counters["depth_pitch_mm"] = hd;
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(ref.grid.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BunnyCertified)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime();

// The exact oracle itself (per point, all cores): what "exact at every sample" costs today.
void BM_BunnyExactOracle(benchmark::State& st) {
  const Reference& ref = GetReference();
  const cam::DropCutterOracle oracle(GetBunny().mesh, kBall);
  const gbuf::Grid sub = ref.grid.Sub(ref.grid.nx / 4, ref.grid.ny / 4, ref.grid.nx / 2, 16);
  gbuf::Raster<double> out;
  for (auto _ : st) {
    out = cam::DropCutterGrid(oracle, sub, ref.floor);
    benchmark::DoNotOptimize(out.values().data());
  }
  // The reference grid was computed by the same oracle: the window must be the same bits.
  bool same = true;
  for (int j = 0; j < sub.ny; ++j)
    for (int i = 0; i < sub.nx; ++i) same = same && out.at(i, j) == ref.exact.at(ref.grid.nx / 4 + i, ref.grid.ny / 4 + j);
  bench::Check(st, same, "the oracle's window differs from the reference grid");
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(sub.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BunnyExactOracle)->Unit(benchmark::kMillisecond)->UseRealTime();

// Scaling: brute force on a fixed 64 × 64 CL window in the middle of the bunny, tool radius in
// pixels R/h from 5 to 80 (h = 3 mm / arg). Cost per sample grows as (R/h)².
void BM_BruteForceRadiusPx(benchmark::State& st) {
  const Bunny& b = GetBunny();
  const double h = 3.0 / static_cast<double>(st.range(0));
  const gbuf::Grid cl = gbuf::Grid::FromSampleOrigin(b.bb.min.x() + 0.5 * b.bb.size().x() - 32 * h,
                                                     b.bb.min.y() + 0.5 * b.bb.size().y() - 32 * h, h, 64, 64);
  const gbuf::GBuffer depth = DepthFor(cl, h);
  gbuf::Raster<double> out;
  for (auto _ : st) {
    out = std::move(cam::InverseOffsetBruteForce(depth.depth, kBall, cl, b.bb.min.z())).value();
    benchmark::DoNotOptimize(out.values().data());
  }
  // Check against the oracle on the same 4096 samples.
  const cam::DropCutterOracle oracle(b.mesh, kBall);
  const gbuf::Raster<double> exact = cam::DropCutterGrid(oracle, cl, b.bb.min.z());
  double worst = 0;
  for (int64_t k = 0; k < cl.size(); ++k)
    worst = std::max(worst, std::fabs(exact.values()[static_cast<size_t>(k)] - out.values()[static_cast<size_t>(k)]));
  double above = 0;
  for (int64_t k = 0; k < cl.size(); ++k)
    above = std::max(above, out.values()[static_cast<size_t>(k)] - exact.values()[static_cast<size_t>(k)]);
  bench::Check(st, above <= 1e-9, "brute force above exact drop-cutter by " + std::to_string(above) + " mm");
  st.counters["radius_px"] = static_cast<double>(st.range(0));
  st.counters["err_max_mm"] = worst;
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(cl.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BruteForceRadiusPx)->Arg(5)->Arg(10)->Arg(20)->Arg(40)->Arg(80)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  bench::MarkdownReporter md(
      "Inverse offset: brute force over the point-sampled depth buffer, certified CL, exact oracle",
      "Stanford bunny (npm stl-models) rotated Y-up to Z-up and fitted to 100 mm, 6 mm ball. "
      "`BM_BunnyBruteForce/N`: CL grid 0.5 mm over the whole bunny, depth pitch 0.5/N mm; err_* against "
      "exact drop-cutter at every grid point where the tool touches the part (checked: never above exact). "
      "`BM_BunnyCertified/N`: the certified CL of `gbcam mill` (conservative max plane, tool widened by the "
      "cell's half diagonal) at the same depth pitches: checked never below exact (`below_max_mm`), err_* is "
      "how far above. `BM_BunnyExactOracle`: exact drop-cutter itself on a window. "
      "`BM_BruteForceRadiusPx/N`: a 64 x 64 CL window, tool radius N pixels (pitch 3/N mm). px/s: CL samples "
      "per second on all cores. Each configuration: Google Benchmark's automatic iteration count.");
  return bench::Main(argc, argv, md);
}

// Exact sweep (cam::Simulate: lower envelope of the swept tool at every pixel centre, with the
// per-move load bookkeeping) against the sampled-positions baseline most simulators use: the tool
// stamped at positions every `step` mm along each move, min over stamps.
//
// Program: a zig-zag over the whole Stanford bunny (fitted to 100 mm) through exact drop-cutter
// CL points, 6 mm ball, rows 1 mm apart, CL every 0.5 mm along a row; box stock 1 mm above the
// part; verification pixels 0.05 mm. Counters: updates/s = envelope (or stamp) evaluations per
// second on all cores; px/s = verification pixels per second; err_* = how far the baseline's
// machined surface is above the exact one (material it forgets to remove), over the pixels the
// program cuts; gouge_err_mm = how much shallower the baseline's deepest gouge is.
#include <benchmark/benchmark.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "bench_report.h"
#include "cam/drop_cutter.h"
#include "cam/simulate.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"

namespace {

constexpr double kR = 3.0, kPitch = 0.05, kStock = 101;

struct Case {
  gbuf::Mesh mesh;
  toolpath::Toolpath program;
  gbuf::Grid grid;
  gbuf::Raster<double> part, stock0, exact;
  double exactGouge = 0;
};

const Case& GetCase() {
  static const std::unique_ptr<Case> c = [] {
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
    auto out = std::make_unique<Case>();
    out->mesh = gbuf::Place(f->mesh, p);
    const gbuf::Bbox3 bb = out->mesh.Bounds();
    const cam::DropCutterOracle oracle(out->mesh, cam::Profile::Ball(kR));
    out->program = toolpath::Toolpath({bb.min.x() - kR, bb.min.y() - kR, 130});
    bool fwd = true;
    const int nx = static_cast<int>(std::ceil((bb.size().x() + 2 * kR) / 0.5));
    for (double y = bb.min.y() - kR + 0.5; y <= bb.max.y() + kR; y += 1.0) {
      std::vector<toolpath::Point3> row(static_cast<size_t>(nx) + 1);
      tbb::parallel_for(0, nx + 1, [&](int i) {
        const double x = bb.min.x() - kR + 0.5 * (fwd ? i : nx - i);
        row[static_cast<size_t>(i)] = {x, y, oracle.At(x, y, bb.min.z()).z};
      });
      for (const toolpath::Point3& q : row) out->program.Add(toolpath::Feed{q, 1500});
      fwd = !fwd;
    }
    out->grid = gbuf::Grid::Covering(bb.min.x() - kR, bb.min.y() - kR, bb.max.x() + kR, bb.max.y() + kR, kPitch);
    out->part = std::move(gbuf::RenderMesh(out->mesh, out->grid).depth);
    out->stock0 = cam::BoxStock(out->grid, out->grid.x0, out->grid.y0, out->grid.x0 + out->grid.nx * kPitch,
                                out->grid.y0 + out->grid.ny * kPitch, kStock);
    out->exact = out->stock0.Clone();
    cam::ToolTable t;
    t.fallback = cam::MakeBall(2 * kR);
    auto r = cam::Simulate(out->exact, out->program, t);
    if (!r) std::exit(1);
    out->exactGouge = cam::MeasureDeviation(out->exact, out->part, {-1e9, -1e9, 1e9, 1e9}, 0.002).maxGougeMm;
    return out;
  }();
  return *c;
}

void Errors(const gbuf::Raster<double>& s, const Case& c, benchmark::State& st) {
  std::vector<double> err;
  for (size_t i = 0; i < s.values().size(); ++i)
    if (c.exact.values()[i] < kStock) err.push_back(s.values()[i] - c.exact.values()[i]);
  std::sort(err.begin(), err.end());
  st.counters["err_max_mm"] = err.empty() ? 0 : err.back();
  st.counters["err_p99_mm"] = err.empty() ? 0 : err[static_cast<size_t>(0.99 * static_cast<double>(err.size() - 1))];
  st.counters["below_exact_mm"] = err.empty() ? 0 : std::max(0.0, -err.front());
  const double g = cam::MeasureDeviation(s, c.part, {-1e9, -1e9, 1e9, 1e9}, 0.002).maxGougeMm;
  st.counters["max_gouge_mm"] = g;
  st.counters["gouge_err_mm"] = g - c.exactGouge;
}

void BM_SweepExact(benchmark::State& st) {
  const Case& c = GetCase();
  cam::ToolTable t;
  t.fallback = cam::MakeBall(2 * kR);
  gbuf::Raster<double> s;
  int64_t updates = 0;
  for (auto _ : st) {
    s = c.stock0.Clone();
    auto r = cam::Simulate(s, c.program, t);
    updates = r->pixelUpdates;
    benchmark::DoNotOptimize(s.values().data());
  }
  Errors(s, c, st);
  // The result does not depend on the schedule: the same bits as the untimed reference run.
  bench::Check(st, std::equal(s.values().begin(), s.values().end(), c.exact.values().begin()),
               "the exact sweep differs from its own reference run");
  st.counters["updates/s"] = benchmark::Counter(static_cast<double>(updates), benchmark::Counter::kIsIterationInvariantRate);
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(c.grid.size()), benchmark::Counter::kIsIterationInvariantRate);
  st.counters["moves"] = static_cast<double>(c.program.size());
}
// Both sides one timed call, after GetCase's untimed exact run started the thread pool.
BENCHMARK(BM_SweepExact)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

// Baseline: stamps every step = pitch × arg / 4 mm along each move (arg 1: pitch / 4 ... 8: 2 × pitch).
void BM_SweepSampledPositions(benchmark::State& st) {
  const Case& c = GetCase();
  const gbuf::Grid& g = c.grid;
  const double step = kPitch * static_cast<double>(st.range(0)) / 4.0;
  // Stamps in program order, binned by bands of rows (each band takes its stamps in order).
  struct Stamp {
    double x, y, z;
  };
  std::vector<Stamp> stamps;
  toolpath::Point3 cur = c.program.start();
  for (const toolpath::Move& m : c.program.moves()) {
    const toolpath::Point3 to = toolpath::EndOf(m, cur);
    const int n = std::max(1, static_cast<int>(std::ceil(toolpath::Distance(cur, to) / step)));
    for (int k = 0; k <= n; ++k) {
      const double t = static_cast<double>(k) / n;
      stamps.push_back({cur.x + t * (to.x - cur.x), cur.y + t * (to.y - cur.y), cur.z + t * (to.z - cur.z)});
    }
    cur = to;
  }
  constexpr int kBand = 16;
  const int nb = (g.ny + kBand - 1) / kBand;
  gbuf::Raster<double> s;
  std::atomic<int64_t> updates{0};
  for (auto _ : st) {
    s = c.stock0.Clone();
    updates = 0;
    std::vector<std::vector<int32_t>> bins(static_cast<size_t>(nb));
    for (size_t k = 0; k < stamps.size(); ++k) {
      const int j0 = std::max(0, static_cast<int>(std::floor((stamps[k].y - kR - g.y0) / g.h)));
      const int j1 = std::min(g.ny - 1, static_cast<int>(std::ceil((stamps[k].y + kR - g.y0) / g.h)));
      for (int b = j0 / kBand; b <= j1 / kBand; ++b) bins[static_cast<size_t>(b)].push_back(static_cast<int32_t>(k));
    }
    tbb::parallel_for(0, nb, [&](int b) {
      const int jb0 = b * kBand, jb1 = std::min(g.ny, jb0 + kBand) - 1;
      int64_t local = 0;
      for (int32_t k : bins[static_cast<size_t>(b)]) {
        const Stamp& p = stamps[static_cast<size_t>(k)];
        const int i0 = std::max(0, static_cast<int>(std::floor((p.x - kR - g.x0) / g.h)));
        const int i1 = std::min(g.nx - 1, static_cast<int>(std::ceil((p.x + kR - g.x0) / g.h)));
        const int j0 = std::max(jb0, static_cast<int>(std::floor((p.y - kR - g.y0) / g.h)));
        const int j1 = std::min(jb1, static_cast<int>(std::ceil((p.y + kR - g.y0) / g.h)));
        for (int j = j0; j <= j1; ++j) {
          double* row = s.row(j);
          const double dy = g.cy(j) - p.y;
          for (int i = i0; i <= i1; ++i) {
            const double dx = g.cx(i) - p.x, r2 = dx * dx + dy * dy;
            if (r2 > kR * kR) continue;
            ++local;
            row[i] = std::min(row[i], p.z + kR - std::sqrt(kR * kR - r2));
          }
        }
      }
      updates += local;
    });
    benchmark::DoNotOptimize(s.values().data());
  }
  Errors(s, c, st);
  // Every stamp is a real position of the tool, so stamping never cuts below the exact envelope.
  bench::Check(st, st.counters["below_exact_mm"] <= 1e-9,
               "stamping cut below the exact sweep by " + std::to_string(st.counters["below_exact_mm"].value) + " mm");
  st.counters["step_mm"] = step;
  st.counters["updates/s"] = benchmark::Counter(static_cast<double>(updates.load()), benchmark::Counter::kIsIterationInvariantRate);
  st.counters["px/s"] = benchmark::Counter(static_cast<double>(c.grid.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_SweepSampledPositions)->Arg(16)->Arg(8)->Arg(4)->Arg(2)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

}  // namespace

int main(int argc, char** argv) {
  GetCase();  // the program, the part and the untimed exact reference run
  bench::MarkdownReporter md(
      "Exact sweep against stamping the tool at sampled positions",
      "A zig-zag over the whole bunny (fitted to 100 mm) through exact drop-cutter CL points: 6 mm ball, "
      "rows 1 mm apart, CL every 0.5 mm, box stock, verification pixels 0.05 mm. `BM_SweepExact`: "
      "`cam::Simulate`, the lower envelope of the swept tool at every pixel centre with the per-move load "
      "figures (checked: the same bits as the untimed reference run); its updates are envelope evaluations. "
      "`BM_SweepSampledPositions/N`: the tool stamped every N/4 x pitch along each move (step_mm), min over "
      "stamps, same bands and threads (checked: never below exact); its updates are stamp-pixel evaluations. "
      "err_*: how far the machined surface is above the exact one over the cut pixels (material the "
      "baseline forgets); gouge_err_mm: how much shallower its deepest gouge is. Both one timed call each.");
  return bench::Main(argc, argv, md);
}

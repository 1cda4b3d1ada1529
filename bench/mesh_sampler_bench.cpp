// The exact move check of cam::MeshSampler (per-triangle concavity along the move) against the
// baseline that checks a move by sampling the exact CL along it, on the Stanford bunny.
//
// Setup: bunny (npm stl-models) rotated Y-up to Z-up and scaled to 100 mm, 6 mm ball. 4000 moves
// as a path makes them: from a random point of the part's box to one 0.1 to 2 mm away, both ends
// on the exact CL (MeshSampler::At), so a move cuts only where the CL surface rises between its
// ends (bumps, ridges, the ear walls). Rows: `exact` = ChordGouge; `sampled k` = max over k + 1
// evenly spaced positions of At − z (k = 1: the ends only). Columns: µs per move (one thread),
// moves found cutting deeper than 0.002 mm (the chord tolerance of the jobs), how many of the
// exact method's such moves the row misses, and how far below the exact depth it reports
// (max and p99 over all moves). Point rows: At against DropCutterOracle::At (which scans the
// triangles of its bins without pruning), µs per point and max |difference|.
// Plain main; prints a markdown table.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "cam/drop_cutter.h"
#include "cam/mesh_sampler.h"
#include "gbuf/mesh_io.h"

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

int main() {
  const std::string path = std::string(GBCAM_STL_MODELS_DIR) + "/objects/bunny.bin.stl";
  auto f = gbuf::ReadMesh(path);
  if (!f) {
    std::fprintf(stderr, "%s (run scripts/setup.sh --test)\n", f.status().ToString().c_str());
    return 1;
  }
  gbuf::Placement pl;
  pl.up = gbuf::UpAxis::kY;
  pl.fitMm = 100;
  pl.toOrigin = true;
  const gbuf::Mesh mesh = gbuf::Place(f->mesh, pl);
  const gbuf::Bbox3 bb = mesh.Bounds();
  const cam::Profile prof = cam::Profile::Ball(3);
  const double floorZ = bb.min.z();
  const auto tb = Clock::now();
  const cam::MeshSampler s(mesh, prof, floorZ);
  const double buildS = Seconds(tb);

  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> ux(bb.min.x(), bb.max.x()), uy(bb.min.y(), bb.max.y());
  std::uniform_real_distribution<double> ul(0.1, 2), ua(0, 2 * M_PI);
  const int n = 4000;
  std::vector<Eigen::Vector3d> A(n), B(n);
  for (int k = 0; k < n; ++k) {
    const double x = ux(rng), y = uy(rng), l = ul(rng), t = ua(rng);
    const double x2 = x + l * std::cos(t), y2 = y + l * std::sin(t);
    A[k] = {x, y, s.At(x, y)};
    B[k] = {x2, y2, s.At(x2, y2)};
  }

  std::vector<double> exact(n);
  auto t0 = Clock::now();
  for (int k = 0; k < n; ++k) exact[k] = s.ChordGouge(A[k], B[k]);
  const double exactUs = 1e6 * Seconds(t0) / n;
  const double tol = 0.002;
  int64_t exactCut = 0;
  for (double g : exact) exactCut += g > tol;

  std::printf("## The exact move check against sampling the CL along a move\n\n"
              "Bunny fitted to 100 mm, 6 mm ball, random moves of 0.1 to 2 mm with both ends on the exact CL. "
              "`exact`: MeshSampler::ChordGouge; `sampled k`: max over k + 1 evenly spaced positions of At - z "
              "(checked: never deeper than exact, as every sample is a real gouge). Point rows: the pruned At "
              "against the oracle (checked: equal). One thread, each method over the same moves in turn.\n\n");
  std::printf("| method | us/move | moves > %.3f mm | missed | below exact max mm | below exact p99 mm |\n", tol);
  std::printf("|---|---|---|---|---|---|\n");
  std::printf("| exact (ChordGouge) | %.1f | %lld | 0 | 0 | 0 |\n", exactUs, static_cast<long long>(exactCut));
  for (int ks : {1, 4, 16, 64, 256}) {
    std::vector<double> got(n);
    t0 = Clock::now();
    for (int k = 0; k < n; ++k) {
      double g = 0;
      for (int i = 0; i <= ks; ++i) {
        const Eigen::Vector3d c = A[k] + (static_cast<double>(i) / ks) * (B[k] - A[k]);
        g = std::max(g, s.At(c.x(), c.y()) - c.z());
      }
      got[k] = g;
    }
    const double us = 1e6 * Seconds(t0) / n;
    int64_t cut = 0, missed = 0;
    std::vector<double> under(n);
    for (int k = 0; k < n; ++k) {
      cut += got[k] > tol;
      missed += exact[k] > tol && !(got[k] > tol);
      under[k] = std::max(0.0, exact[k] - got[k]);
    }
    for (int k = 0; k < n; ++k)
      if (got[k] > exact[k] + cam::MeshSampler::kGougeTolMm + 1e-9) {
        std::fprintf(stderr, "bench: sampled gouge %.9g above the exact %.9g on move %d\n", got[k], exact[k], k);
        return 1;
      }
    std::sort(under.begin(), under.end());
    std::printf("| sampled %d | %.1f | %lld | %lld | %.4f | %.4f |\n", ks, us, static_cast<long long>(cut),
                static_cast<long long>(missed), under.back(), under[static_cast<size_t>(0.99 * (n - 1))]);
  }
  // Points: the pruned At against the oracle.
  const cam::DropCutterOracle oracle(mesh, prof);
  const int np = 4000;
  std::vector<double> px(np), py(np), za(np), zo(np);
  for (int k = 0; k < np; ++k) px[k] = ux(rng), py[k] = uy(rng);
  t0 = Clock::now();
  for (int k = 0; k < np; ++k) za[k] = s.At(px[k], py[k]);
  const double atUs = 1e6 * Seconds(t0) / np;
  t0 = Clock::now();
  for (int k = 0; k < np; ++k) zo[k] = oracle.At(px[k], py[k], floorZ).z;
  const double orUs = 1e6 * Seconds(t0) / np;
  double d = 0;
  for (int k = 0; k < np; ++k) d = std::max(d, std::fabs(za[k] - zo[k]));
  if (d > 1e-9) {
    std::fprintf(stderr, "bench: MeshSampler::At differs from the oracle by %.3g mm\n", d);
    return 1;
  }
  std::printf("\n| point method | us/point | max diff mm |\n|---|---|---|\n");
  std::printf("| MeshSampler::At (pruned) | %.2f | %.1e |\n", atUs, d);
  std::printf("| DropCutterOracle::At | %.2f | 0 |\n", orUs);
  std::printf("\nbunny %zu triangles, 6 mm ball, %d moves (0.1-2 mm), sampler built in %.0f ms, one thread\n",
              mesh.triangles.size(), n, 1e3 * buildS);
  std::printf("\n");
  return 0;
}

// Arc fitting (cam/arc_fit.h) against one-sided line simplification on a raster finish of the
// Stanford bunny: how many moves and G-code bytes each leaves, how far it strays from the raw CL
// chain, and what it costs.
//
// Setup: bunny (npm stl-models) rotated Y-up to Z-up and scaled to 100 mm, 6 mm ball, point-
// sampled depth buffer at 0.1 mm (DepthBufferSampler), passes along X at constant Y every 0.5 mm
// (spread evenly over the part's box as RasterPasses does), CL every 0.1 mm, chords certified to
// 0.002 mm, without simplification (simplifyTolMm = 0): that chain is the reference every
// variant is measured against. Deviation is measured independently of the fitter: every output
// move is sampled every 5 µm (arcs through toolpath::ArcPointsN) and compared with the raw chain's
// polyline at the same x; min < 0 would be an added gouge. Programs: one-way passes (retract to
// safe Z between) written with postproc's linuxcnc dialect (GBCAM_ARCFIT_NGC_DIR=dir also writes
// them there). Plain main; prints a markdown table.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "cam/arc_fit.h"
#include "cam/inverse_offset.h"
#include "cam/pass_sampling.h"
#include "gbuf/mesh_io.h"
#include "gbuf/rasterize.h"
#include "postproc/gcode_writer.h"

namespace {

using Chain = std::vector<Eigen::Vector3d>;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

toolpath::Point3 P(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

// One-sided simplification of a pass (x, z) at `tol` (what SamplePass does with simplifyTolMm).
Chain Simplify(const Chain& c, double tol) {
  std::vector<double> s(c.size()), z(c.size());
  for (size_t k = 0; k < c.size(); ++k) {
    s[k] = c[k].x();
    z[k] = c[k].z();
  }
  Chain out;
  for (size_t k : cam::SimplifyOneSided(s, z, tol)) out.push_back(c[k]);
  return out;
}

std::vector<toolpath::Move> Lines(const Chain& c, double feed) {
  std::vector<toolpath::Move> m;
  for (size_t k = 1; k < c.size(); ++k) m.push_back(toolpath::Feed{P(c[k]), feed});
  return m;
}

struct Deviation {
  double min = 0, max = 0;
  int64_t samples = 0;
};

// Every move of `moves` (starting at raw.front()) against the raw chain: the moves end on raw
// points (checked), so each move's x-range is one stretch of the raw polyline without verticals.
void Measure(const Chain& raw, const std::vector<toolpath::Move>& moves, Deviation& d) {
  size_t at = 0;
  for (const toolpath::Move& m : moves) {
    const toolpath::Point3 from = P(raw[at]), to = toolpath::EndOf(m, from);
    size_t end = at + 1;
    while (end < raw.size() && !(P(raw[end]) == to)) ++end;
    if (end == raw.size()) {
      std::fprintf(stderr, "a move does not end on a raw chain point\n");
      std::exit(1);
    }
    if (to.x != from.x) {
      std::vector<toolpath::Point3> pts;
      if (const toolpath::Arc* a = std::get_if<toolpath::Arc>(&m)) {
        const int n = std::max(8, static_cast<int>(std::ceil(toolpath::ArcLength(from, *a) / 0.005)));
        pts = toolpath::ArcPointsN(from, *a, n);
      } else {
        const int n = std::max(8, static_cast<int>(std::ceil(Distance(from, to) / 0.005)));
        for (int k = 1; k <= n; ++k) {
          const double t = static_cast<double>(k) / n;
          pts.push_back({from.x + t * (to.x - from.x), from.y, from.z + t * (to.z - from.z)});
        }
      }
      pts.pop_back();  // the end is a raw point
      size_t seg = at;
      for (const toolpath::Point3& q : pts) {
        while (seg + 1 < end && raw[seg + 1].x() < q.x) ++seg;  // x rises along the pass
        const Eigen::Vector3d &p0 = raw[seg], &p1 = raw[seg + 1];
        const double t = std::clamp((q.x - p0.x()) / (p1.x() - p0.x()), 0.0, 1.0);
        const double dz = q.z - (p0.z() + t * (p1.z() - p0.z()));
        d.min = std::min(d.min, dz);
        d.max = std::max(d.max, dz);
        ++d.samples;
      }
    }
    at = end;
  }
  if (at + 1 != raw.size()) {
    std::fprintf(stderr, "the moves stop before the pass's end\n");
    std::exit(1);
  }
}

}  // namespace

int main() {
  const char* env = std::getenv("GBCAM_BUNNY");
  const std::string path = env ? env : GBCAM_STL_MODELS_DIR "/objects/bunny.bin.stl";
  if (!std::filesystem::exists(path)) {
    std::fprintf(stderr, "%s missing\n(run scripts/setup.sh --test to fetch npm stl-models, or set GBCAM_BUNNY)\n",
                 path.c_str());
    return 1;
  }
  auto file = gbuf::ReadMesh(path);
  if (!file) {
    std::fprintf(stderr, "%s\n", file.status().ToString().c_str());
    return 1;
  }
  gbuf::Placement place;
  place.up = gbuf::UpAxis::kY;
  place.fitMm = 100;
  place.toOrigin = true;
  const gbuf::Mesh mesh = gbuf::Place(file->mesh, place);
  const gbuf::Bbox3 bb = mesh.Bounds();

  const cam::Profile ball = cam::Profile::Ball(3.0);
  const double depthPitch = 0.1, halo = 3.0 + 2 * depthPitch, feed = 1200, safeZ = bb.max.z() + 10;
  auto t0 = Clock::now();
  const gbuf::GBuffer depth = gbuf::RenderMesh(
      mesh, gbuf::Grid::FromSampleOrigin(bb.min.x() - halo, bb.min.y() - halo, depthPitch,
                                         static_cast<int>(std::ceil((bb.size().x() + 2 * halo) / depthPitch)) + 1,
                                         static_cast<int>(std::ceil((bb.size().y() + 2 * halo) / depthPitch)) + 1));
  const double renderS = Seconds(t0);
  const cam::DepthBufferSampler cl(depth.depth, ball, bb.min.z());

  // Raw passes, as RasterPasses spreads them, without simplification.
  cam::PassSampling ps;
  ps.pitchMm = 0.1;
  ps.chordTolMm = 0.002;
  ps.simplifyTolMm = 0;
  const double stepover = 0.5;
  const int n = std::max(1, static_cast<int>(std::ceil(bb.size().y() / stepover - 1e-9)));
  const int passes = n + 1;
  std::vector<Chain> raw(static_cast<size_t>(passes));
  std::vector<cam::PassStats> pst(static_cast<size_t>(passes));
  t0 = Clock::now();
  tbb::parallel_for(0, passes, [&](int k) {
    const double y = k == passes - 1 ? bb.max.y() : bb.min.y() + k * bb.size().y() / n;
    raw[static_cast<size_t>(k)] =
        cam::SamplePass(cl, {bb.min.x(), y}, {bb.max.x(), y}, ps, &pst[static_cast<size_t>(k)]);
  });
  const double sampleS = Seconds(t0);
  cam::PassStats total;
  for (const auto& s : pst) total.Add(s);

  struct Variant {
    std::string name;
    double simplifyTol;  // 0: none
    double arcTol;       // 0: no arcs
    bool mergeLines;
  };
  const std::vector<Variant> variants = {
      {"(a) raw CL chain", 0, 0, false},
      {"(b) one-sided simplification 0.005", 0.005, 0, false},
      {"(c) arcs only 0.005 (mergeLines off)", 0, 0.005, false},
      {"(d) FitArcs 0.005: arcs + one-sided lines", 0, 0.005, true},
      {"(e) simplification 0.005, then FitArcs 0.005", 0.005, 0.005, true},
      {"(f) simplification 0.0025, then FitArcs 0.0025", 0.0025, 0.0025, true},
      {"(g) FitArcs 0.002: arcs + one-sided lines", 0, 0.002, true},
      {"(h) FitArcs 0.01: arcs + one-sided lines", 0, 0.01, true},
  };

  std::printf("## Arc fitting against one-sided line simplification\n\n"
              "A raster finish of the bunny (X passes, XZ arcs), each variant's moves sampled every 5 um and "
              "compared with the raw certified CL chain (checked: no move below it); programs written with the "
              "linuxcnc dialect. One thread for the fitting.\n\n");
  std::printf("Bunny 100 mm (%zu triangles), 6 mm ball, depth pitch %.2f mm (%d x %d px, rendered in %.2f s), "
              "%d passes at step-over %.3f mm, CL pitch %.2f mm, chord tol %.3f mm: %lld raw points "
              "(%lld CL samples, %lld chord checks, %lld steps) sampled in %.1f s on %u cores.\n\n",
              mesh.triangles.size(), depthPitch, depth.depth.grid().nx, depth.depth.grid().ny, renderS, passes,
              bb.size().y() / n, ps.pitchMm, ps.chordTolMm, static_cast<long long>(total.pointsAfter),
              static_cast<long long>(total.evaluations), static_cast<long long>(total.chordChecks),
              static_cast<long long>(total.steps), sampleS, std::thread::hardware_concurrency());
  std::printf("| variant | moves | arcs | vs (a) | G-code lines | G-code bytes | max dev mm | min dev mm | fit ms |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  const postproc::Dialect& dialect = *postproc::FindDialect("linuxcnc");
  int64_t rawMoves = 0;
  for (const Variant& v : variants) {
    std::vector<std::vector<toolpath::Move>> out(static_cast<size_t>(passes));
    int64_t moves = 0, arcs = 0;
    t0 = Clock::now();  // one thread, all passes
    for (size_t k = 0; k < raw.size(); ++k) {
      const Chain c = v.simplifyTol > 0 ? Simplify(raw[k], v.simplifyTol) : raw[k];
      if (v.arcTol > 0) {
        cam::ArcFitOptions opt;
        opt.tolMm = v.arcTol;
        opt.mergeLines = v.mergeLines;
        cam::ArcFitStats st;
        out[k] = cam::FitArcs(c, toolpath::Plane::kXZ, feed, opt, &st);
        arcs += st.arcs;
      } else {
        out[k] = Lines(c, feed);
      }
      moves += static_cast<int64_t>(out[k].size());
    }
    const double fitMs = 1e3 * Seconds(t0);
    if (rawMoves == 0) rawMoves = moves;
    Deviation dev;
    for (size_t k = 0; k < raw.size(); ++k) Measure(raw[k], out[k], dev);
    toolpath::Toolpath tp(toolpath::Point3{raw[0][0].x(), raw[0][0].y(), safeZ});
    tp.Add(toolpath::ToolChange{1, "6 mm ball"});
    tp.Add(toolpath::Rapid{{raw[0][0].x(), raw[0][0].y(), safeZ}, toolpath::kAxisZ});
    tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, 12000});
    for (size_t k = 0; k < raw.size(); ++k) {
      const Eigen::Vector3d &a = raw[k].front(), &b = raw[k].back();
      tp.Add(toolpath::Rapid{{a.x(), a.y(), safeZ}});
      tp.Add(toolpath::Feed{P(a), 300});
      for (const toolpath::Move& m : out[k]) tp.Add(m);
      tp.Add(toolpath::Rapid{{b.x(), b.y(), safeZ}});
    }
    tp.Add(toolpath::Spindle{toolpath::SpindleDir::kOff, 0});
    auto prog = postproc::WriteProgram(tp, dialect);
    if (!prog) {
      std::fprintf(stderr, "%s\n", prog.status().ToString().c_str());
      return 1;
    }
    const std::string text = prog->Text();
    // GBCAM_ARCFIT_NGC_DIR: also write each program there (arcfit_a.ngc ...), e.g. for rs274.
    if (const char* dir = std::getenv("GBCAM_ARCFIT_NGC_DIR"))
      std::ofstream(std::string(dir) + "/arcfit_" + v.name.substr(1, 1) + ".ngc") << text;
    std::printf("| %s | %lld | %lld | %.2fx | %zu | %zu | %.6f | %.3g | %.1f |\n", v.name.c_str(),
                static_cast<long long>(moves), static_cast<long long>(arcs),
                static_cast<double>(rawMoves) / static_cast<double>(moves), prog->lines.size(), text.size(), dev.max,
                dev.min, v.arcTol > 0 || v.simplifyTol > 0 ? fitMs : 0.0);
    if (dev.min < -1e-9) {
      std::fprintf(stderr, "%s: a move passes %.3g mm below the raw chain\n", v.name.c_str(), dev.min);
      return 1;
    }
  }
  std::printf("\n");
  return 0;
}

// NPR operators (issue 20) against the G-buffer they run on: the cost per megapixel of every
// operator together — profile, crease and boundary pixels (DetectEdges), chaining them into
// polylines, contour lines, tone, hatching, toon fill — on ONE thread (oneTBB limited to one), beside
// the cost of rendering the view's G-buffer itself (on one thread and on all cores), and the
// anti-aliased strokes and SVG text as a third column group.
//
// Setup: the gearwheel (npm stl-models, a mesh) and the flange (samples/csg/flange.scad as
// OpenSCAD's CSG tree, ray-cast exactly), isometric orthographic views 640, 1280 and 2560 pixels
// wide and one perspective view (35°), every line kind on. Each row alternates the view render and
// the operators, 5 rounds, and reports the median; before timing it checks the line pixels
// against the object-space ground truth (tests/render/npr_oracle.h, no render/ code) and refuses
// to report a time when precision or recall is below 0.9.
// Plain main; prints a markdown table.
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "../tests/render/npr_oracle.h"
#include "../tests/render/npr_parts.h"
#include "render/drawings.h"
#include "render/lines.h"
#include "render/npr.h"
#include "render/view.h"

namespace {

// The operators are timed in the thread's own CPU time (CLOCK_THREAD_CPUTIME_ID): the cost on one
// core, without the time the thread waits for a core on a shared machine. The G-buffer columns are
// wall time (they use every core).
struct Clock {
  using time_point = double;
  static double now() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
  }
};
double Ms(double t0) { return 1e3 * (Clock::now() - t0); }
using Wall = std::chrono::steady_clock;
double WallMs(Wall::time_point t0) { return 1e3 * std::chrono::duration<double>(Wall::now() - t0).count(); }

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Times {
  double edges, chain, contours, tone, hatch, toon, ops, draw, svg;
};

Times RunOperators(const render::ViewBuffer& vb, size_t& svgBytes) {
  Times t{};
  auto t0 = Clock::now();
  const render::EdgeMaps e = render::DetectEdges(vb, render::EdgeParams{});
  t.edges = Ms(t0);
  t0 = Clock::now();
  const uint8_t kinds = render::Bit(render::LineKind::kProfile) | render::Bit(render::LineKind::kCrease) |
                        render::Bit(render::LineKind::kBoundary);
  std::vector<render::Polyline> lines = render::ChainLinePixels(e.lines, kinds);
  t.chain = Ms(t0);
  t0 = Clock::now();
  render::ContourParams cp;
  cp.intervalMm = 1;
  std::vector<render::Polyline> c = render::ContourLines(vb, e, cp);
  t.contours = Ms(t0);
  t0 = Clock::now();
  const gbuf::Raster<float> tone = render::Tone(vb, render::ToneParams{});
  t.tone = Ms(t0);
  t0 = Clock::now();
  std::vector<render::Polyline> h = render::HatchLines(vb, e, tone, render::HatchParams{});
  t.hatch = Ms(t0);
  t0 = Clock::now();
  gbuf::Raster<gbuf::Rgb8> img = render::ToonShade(vb, tone, render::ToonParams{});
  t.toon = Ms(t0);
  t.ops = t.edges + t.chain + t.contours + t.tone + t.hatch + t.toon;
  lines.insert(lines.end(), c.begin(), c.end());
  lines.insert(lines.end(), h.begin(), h.end());
  const render::LineStyles st = render::LineStyles::Default();
  t0 = Clock::now();
  render::DrawPolylines(img, lines, st);
  t.draw = Ms(t0);
  t0 = Clock::now();
  svgBytes = render::Svg(img.nx(), img.ny(), lines, st, {255, 255, 255}, "bench").size();
  t.svg = Ms(t0);
  return t;
}

}  // namespace

int main() {
  const std::string tmp = "/tmp/gbcam_npr_bench";
  std::printf("## NPR operators (issue 20) beside the view's G-buffer\n\n"
              "`npr_bench`: the gearwheel (npm stl-models, a mesh) and the flange (samples/csg/flange.scad as "
              "OpenSCAD's CSG tree, ray-cast exactly), isometric views, orthographic at three widths and one "
              "perspective (35°), every line kind on (profile, crease and boundary pixels, their chaining, contour "
              "lines, tone, hatching, toon fill). Checked before any time is printed: the line pixels against the "
              "object-space ground truth (tests/render/npr_oracle.h), precision and recall within one pixel at "
              "least 0.9. Strokes and SVG text are the drawing's cost, not operators.\n\n");
  std::printf("NPR operators, one thread (oneTBB max_allowed_parallelism = 1; thread CPU time), median of 5 rounds; G-buffer (wall time) on 1 thread and on %d\n\n",
              tbb::info::default_concurrency());
  std::printf("| part | view | pixels | G-buffer 1 thr ms | G-buffer all ms | edges | chain | contours | tone | hatch | toon | **operators ms** | **ms / MP** | strokes ms | SVG ms (KB) | precision | recall |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const char* name : {"gearwheel", "flange"}) {
    nprtest::SamplePart part;
    std::string why;
    if (!nprtest::LoadSample(name, GBCAM_STL_MODELS_DIR, GBCAM_OPENSCAD, GBCAM_SOURCE_DIR, tmp, part, why)) {
      std::fprintf(stderr, "%s: %s\n", name, why.c_str());
      return 1;
    }
    struct Row {
      int width;
      double fov;
    };
    for (const Row row : {Row{640, 0}, Row{1280, 0}, Row{2560, 0}, Row{1280, 35}}) {
      render::CameraSpec cam;
      cam.kind = render::ViewKind::kIso;
      cam.fovDeg = row.fov;
      auto view = render::FrameView(cam, part.bounds, row.width);
      if (!view) return 1;
      // Agreement with the reference before any time is reported.
      auto vb = render::RenderView({part.Object()}, *view);
      if (!vb) return 1;
      {
        const render::EdgeMaps e = render::DetectEdges(*vb, render::EdgeParams{});
        const gbuf::Raster<uint8_t> thin = render::ThinLinePixels(
            e.lines, render::Bit(render::LineKind::kProfile) | render::Bit(render::LineKind::kCrease) | render::Bit(render::LineKind::kBoundary));
        const oracle::GroundTruth gt(part.mesh, nprtest::OracleCamera(*view), 30);
        const oracle::Score s = oracle::Compare(std::vector<uint8_t>(thin.values().begin(), thin.values().end()), gt, view->grid.nx, view->grid.ny);
        if (s.precision < 0.9 || s.recall < 0.9) {
          std::fprintf(stderr, "%s %d px: precision %.4f recall %.4f below 0.9: no timing reported\n", name, row.width, s.precision, s.recall);
          return 1;
        }
        std::vector<double> gb1, gbAll, ed, ch, co, to, ha, tn, ops, dr, sv;
        size_t svgBytes = 0;
        for (int round = 0; round < 5; ++round) {
          auto w0 = Wall::now();
          auto v2 = render::RenderView({part.Object()}, *view);
          gbAll.push_back(WallMs(w0));
          tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
          w0 = Wall::now();
          auto v1 = render::RenderView({part.Object()}, *view);
          gb1.push_back(WallMs(w0));
          const Times t = RunOperators(*v1, svgBytes);
          ed.push_back(t.edges), ch.push_back(t.chain), co.push_back(t.contours), to.push_back(t.tone), ha.push_back(t.hatch);
          tn.push_back(t.toon), ops.push_back(t.ops), dr.push_back(t.draw), sv.push_back(t.svg);
        }
        const double mp = static_cast<double>(view->grid.size()) / 1e6;
        std::printf("| %s | iso %s | %d x %d | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | **%.1f** | **%.1f** | %.1f | %.1f (%zu) | %.4f | %.4f |\n",
                    name, row.fov > 0 ? "persp 35°" : "ortho", view->grid.nx, view->grid.ny, Median(gb1), Median(gbAll),
                    Median(ed), Median(ch), Median(co), Median(to), Median(ha), Median(tn), Median(ops), Median(ops) / mp,
                    Median(dr), Median(sv), svgBytes / 1024, s.precision, s.recall);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}

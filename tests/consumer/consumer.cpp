// A user's program against the installed gbcam: a box part from arrays, the CL map of a ball
// cutter across one of its top edges (jobs::ComputeClMap, what `gbcam cl` runs), held against the
// closed form of a ball resting on a plane and then on an edge. Exit 0 when every sample agrees.
#include <cmath>
#include <cstdio>

#include "jobs/cl_map.h"
#include "jobs/part.h"
#include "jobs/tool_library.h"

int main() {
  // The box [0, 40] × [0, 30] × [0, 10] mm, outward counter-clockwise faces.
  gbuf::Mesh box;
  for (int k = 0; k < 8; ++k) box.vertices.emplace_back(k & 1 ? 40.0 : 0.0, k & 2 ? 30.0 : 0.0, k & 4 ? 10.0 : 0.0);
  box.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                   {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  auto part = jobs::MakeMeshPart(box, gbuf::Placement{}, true, "box");
  if (!part.ok()) {
    std::fprintf(stderr, "consumer: %s\n", part.status().ToString().c_str());
    return 1;
  }
  auto tool = jobs::ResolveTool("ball:6", nullptr);
  if (!tool.ok()) {
    std::fprintf(stderr, "consumer: %s\n", tool.status().ToString().c_str());
    return 1;
  }
  // One row at y = 15 (15 mm from the y walls, beyond the 3 mm radius) from x = 30.05 over the
  // edge x = 40 to x = 46.95, past where the ball leaves the edge (x = 43) for the floor z = 0.
  jobs::ClMapRequest rq;
  rq.part = &*part;
  rq.tool = *tool;
  rq.grid = gbuf::Grid::FromSampleOrigin(30.05, 15.0, 0.1, 170, 1);
  rq.floorZ = 0;
  auto res = jobs::ComputeClMap(rq);
  if (!res.ok()) {
    std::fprintf(stderr, "consumer: %s\n", res.status().ToString().c_str());
    return 1;
  }
  // Ball of radius R: on the top face the tip rests at z = 10; beyond the edge by d < R it
  // hangs on the edge line with its centre at 10 + sqrt(R² − d²), the tip R lower; beyond R it
  // reaches the floor. Tolerance 1e-9 mm: the exact inverse offset evaluates these contacts in
  // double (rounding ~1e-14 mm at these sizes); any modelling error would be far larger.
  const double R = 3, kTolMm = 1e-9;
  int bad = 0;
  double worst = 0;
  for (int i = 0; i < rq.grid.nx; ++i) {
    const double x = rq.grid.cx(i), d = x - 40;
    const double want = d <= 0 ? 10.0 : d < R ? 10 - R + std::sqrt(R * R - d * d) : 0.0;
    const double got = res->cl.at(i, 0);
    worst = std::max(worst, std::fabs(got - want));
    if (!(std::fabs(got - want) <= kTolMm)) {
      if (++bad <= 5) std::fprintf(stderr, "consumer: x %.4f: CL %.12f, closed form %.12f\n", x, got, want);
    }
  }
  std::printf("consumer: %d samples of ball:6 over the box edge, worst |CL - closed form| %.3g mm, %d beyond %.0e\n",
              rq.grid.nx, worst, bad, kTolMm);
  return bad == 0 ? 0 : 1;
}

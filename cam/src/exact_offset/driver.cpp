// The exact inverse offset's entry points (cam/exact_offset.h), the whole grid or a window of it
// (a tile): the context and the set-up (setup.cpp), then the ball path (ball.cpp) or the general
// one (general.cpp). The phases and their files are listed in context.h.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>

#include "cam/exact_offset.h"
#include "context.h"

namespace cam {

double ExactOffsetRoundingBound(const gbuf::Mesh& mesh, const Profile& prof) {
  const gbuf::Bbox3 bb = mesh.Bounds();
  double scale = prof.radius();
  if (!bb.empty)
    scale += std::max({bb.min.cwiseAbs().maxCoeff(), bb.max.cwiseAbs().maxCoeff()});
  const bool closed = prof.IsFlat() || prof.IsAxisArc();
  return (closed ? 1e-10 : 1e-8) * (1 + scale);
}

gbuf::Raster<double> InverseOffsetExact(const gbuf::Mesh& mesh, const Profile& prof,
                                        const gbuf::Grid& grid, double floorZ,
                                        ExactOffsetStats* stats) {
  return InverseOffsetExactWindow(mesh, prof, grid, GridWindow{0, 0, grid.nx, grid.ny}, floorZ, stats);
}

gbuf::Raster<double> InverseOffsetExactWindow(const gbuf::Mesh& mesh, const Profile& prof, const gbuf::Grid& whole,
                                              const GridWindow& win, double floorZ, ExactOffsetStats* stats) {
  const exact::Lattice grid(whole, win.i0, win.j0, win.nx, win.ny);
  // Filled with floorZ where first touched: by the ball path's bands, else here.
  gbuf::Raster<double> out(whole.Sub(win.i0, win.j0, win.nx, win.ny), gbuf::Raster<double>::NoFill{});
  const bool ballPath = prof.IsAxisArc() && prof.Kinks().empty();  // a full ball: BallOffset
  if (!ballPath || grid.empty() || mesh.triangles.empty())
    tbb::parallel_for(0, grid.ny, [&](int j) { std::fill(out.row(j), out.row(j) + grid.nx, floorZ); });
  if (grid.empty() || mesh.triangles.empty()) return out;
  exact::Context ctx(mesh, prof, grid, floorZ);
  ctx.ballPath = ballPath;
  ctx.R = prof.radius();
  ctx.tip = prof.TipHeight();
  ctx.h = grid.h;
  ctx.scale = 1 + ctx.R + exact::MaxAbsCoordinate(mesh);
  ctx.pad = 1e-9 * ctx.scale;  // region padding against rounding of spans
  ctx.flatTol = 1e-13 * ctx.scale;
  // Only triangles within the tool's reach of the grid can touch a sample. (A star or an edge
  // left with fewer triangles has fewer constraints: its region only grows, still exact.)
  exact::BandTriangles(ctx);
  ctx.t0 = std::chrono::steady_clock::now();
  exact::BuildEdges(ctx);
  exact::BuildFacets(ctx);
  ctx.st.facetSetupS = exact::Since(ctx.t0);
  if (ballPath)
    exact::BallOffset(ctx, out);
  else
    exact::GeneralOffset(ctx, out);
  if (stats) *stats = ctx.st;
  return out;
}

}  // namespace cam

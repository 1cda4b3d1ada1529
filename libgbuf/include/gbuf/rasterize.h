// Parallel-projection rasterizer along −Z: the depth G-buffer of a mesh.
//
// At each pixel centre the highest surface point is kept; its z is the triangle's plane evaluated
// in double (barycentric weights from the edge functions, clamped, so a sliver can never produce a
// value outside its own z range). Coverage is decided exactly (Orient2dSign) with a symbolic
// perturbation tie rule: a centre exactly on an edge or vertex is treated as if moved by
// (ε, ε²), so it belongs to exactly one of the triangles that meet there — a closed surface seen
// from above never has a hole, and never counts a centre twice. Triangles that are edge-on from
// above (vertical walls, zero area) cover nothing and are counted.
//
// Threads: bands of rows run in parallel (oneTBB); the result does not depend on the schedule.
#pragma once

#include "gbuf/gbuffer.h"
#include "gbuf/mesh.h"

namespace gbuf {

struct RenderOptions {
  int32_t objectId = 0;  // written to the `object` plane where this mesh is on top
};

// Renders `mesh` into `buf` (max test against what is already there).
void RenderMeshInto(const Mesh& mesh, GBuffer& buf, const RenderOptions& opt = {},
                    RenderStats* stats = nullptr);

GBuffer RenderMesh(const Mesh& mesh, const Grid& grid, const RenderOptions& opt = {},
                   RenderStats* stats = nullptr);

// Rows [row0, row0 + rows) of RenderMesh(mesh, whole), pixel for pixel (the whole grid's pixel
// centres): a strip of a G-buffer too large to hold. Its grid is whole.Sub(0, row0, nx, rows).
GBuffer RenderMeshRows(const Mesh& mesh, const Grid& whole, int row0, int rows, const RenderOptions& opt = {});

// Conservative max plane: for every pixel *cell* (the closed square, not its centre), the
// highest z of the mesh above it — each triangle is clipped in 3-D to the cell's prism and its
// highest clipped vertex kept, so vertical walls and slivers count too. A surface point whose XY
// lies in the cell is never above depthHi there; cells the mesh does not reach hold kNoHit.
// Cells are grown, and the max raised, by kConservativeSlackMm so rounding can only add.
constexpr double kConservativeSlackMm = 1e-9;
void RenderConservativeMaxInto(const Mesh& mesh, GBuffer& buf);

// Coverage test used by the rasterizer, exposed for tests: is (px, py) inside the projection of
// triangle (a, b, c) under the perturbation rule? Returns false for edge-on triangles.
bool CoversPoint(double ax, double ay, double bx, double by, double cx, double cy, double px,
                 double py);

}  // namespace gbuf

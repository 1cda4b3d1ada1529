// GBuffer: the geometric buffers of a part, rendered by parallel projection along −Z.
//
// Planes (all on one Grid, values at pixel centres):
//   depth   z of the highest surface point, mm (double).     Empty: kNoHit (−∞).
//   normal  unit normal of that surface as the file winds it. Empty: (0, 0, 0).
//   object  id of the object (part) hit.                      Empty: kNoObject (−1).
//   face    index of the triangle hit (meshes) or primitive.  Empty: kNoObject (−1).
// Conservative planes (depth_lo / depth_hi: min / max of the surface over each pixel cell) come
// with the certified inverse offset; they are absent (empty rasters) until computed.
#pragma once

#include <cstdint>
#include <limits>

#include "gbuf/grid.h"
#include "gbuf/raster.h"

namespace gbuf {

constexpr double kNoHit = -std::numeric_limits<double>::infinity();
constexpr int32_t kNoObject = -1;

struct Normal3f {
  float x = 0, y = 0, z = 0;
};

struct GBuffer {
  Grid grid;
  Raster<double> depth;
  Raster<Normal3f> normal;
  Raster<int32_t> object;
  Raster<int32_t> face;
  Raster<double> depthLo;  // optional conservative planes (empty() when absent)
  Raster<double> depthHi;

  static GBuffer Empty(const Grid& g) {
    GBuffer b;
    b.grid = g;
    b.depth = Raster<double>(g, kNoHit);
    b.normal = Raster<Normal3f>(g, Normal3f{});
    b.object = Raster<int32_t>(g, kNoObject);
    b.face = Raster<int32_t>(g, kNoObject);
    return b;
  }

  bool hit(int i, int j) const { return depth.at(i, j) != kNoHit; }
};

// What a render saw, for reports: coverage and signs of a broken mesh.
struct RenderStats {
  int64_t pixels = 0;
  int64_t pixelsHit = 0;
  int64_t backFacingPixels = 0;  // top surface wound downward: inverted or open mesh
  int64_t trianglesDrawn = 0;
  int64_t trianglesEdgeOn = 0;  // zero area seen from above (vertical or degenerate): skipped
  double zMin = 0, zMax = 0;    // over hit pixels
};

}  // namespace gbuf

// Volume parts: a scalar grid (CT-like) with an iso-value; the solid is where the trilinear
// interpolant is ≥ the iso-value. Rendered straight into a G-buffer by marching the −Z ray
// through the cells: along a vertical line the interpolant is linear in z within each cell, so
// the crossing is solved exactly per cell; normals from the gradient.
//
// Inputs: NRRD (`.nrrd` with the data attached, encoding raw or gzip; `.nhdr` with a detached
// `data file:`), types uint8/int8/uint16/int16/uint32/int32/float/double, little or big endian,
// 3 dimensions, `spacings` or `space directions` (axis-aligned) and `space origin`.
//
// Units: mm (positions, spacing); values are unitless (CT numbers, densities, distances).
// Threads: all functions may be called concurrently on const volumes; RenderVolume and
// MakeSkullPhantom use TBB internally.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "gbuf/base/status.h"
#include "gbuf/gbuffer.h"
#include "gbuf/mesh.h"
#include "gbuf/rasterize.h"  // kConservativeSlackMm
#include "gbuf/view_rays.h"

namespace gbuf {

struct Volume {
  int nx = 0, ny = 0, nz = 0;          // samples per axis
  Eigen::Vector3d origin{0, 0, 0};     // world position of sample (0, 0, 0), mm
  Eigen::Vector3d spacing{1, 1, 1};    // mm between samples per axis (positive)
  std::vector<float> values;           // x fastest, then y, then z
  double iso = 0.5;                    // surface: interpolant == iso, solid where ≥ iso
  std::string source;

  float at(int i, int j, int k) const {
    return values[static_cast<size_t>((static_cast<int64_t>(k) * ny + j) * nx + i)];
  }
  // Trilinear interpolant at a world point (outside the closed lattice box: −∞, i.e. empty).
  // A point on a cell face belongs to the lower cell, the last sample to the last cell; an
  // axis of one sample is constant along it. Requires values.size() == nx·ny·nz.
  double Sample(const Eigen::Vector3d& p) const;
  // ∇ of the interpolant, value per mm, in the cell Sample uses (one-sided on cell faces:
  // the interpolant is only C⁰ there). Zero outside the lattice.
  Eigen::Vector3d Gradient(const Eigen::Vector3d& p) const;
  Bbox3 Bounds() const;  // of the sample lattice (empty for an empty volume)
};

// True when the lattice has samples and values holds exactly nx·ny·nz of them.
bool ValidLattice(const Volume& v);

// A synthetic phantom: a skull-like shell (outer and inner ellipsoids, an eye-socket pair and a
// flat base) as a smooth signed-distance-like field, `n` samples along its longest axis, `sizeMm`
// long; iso = 0. The shape is `sizeMm` long along Y (front at +Y), 0.76·sizeMm wide and
// 0.67·sizeMm tall, with its flat base at z = 0 and centred on x = y = 0; the shell and its
// floor are 0.08·sizeMm thick and enclose a closed cavity; the sockets are dents, not holes.
// The lattice adds 2 samples of margin on each side. n < 8 is raised to 8; sizeMm not > 0 (or
// not finite) gives an empty volume.
Volume MakeSkullPhantom(int n, double sizeMm);

struct VolumeRenderStats {
  int64_t pixels = 0, pixelsHit = 0;
  int64_t cellsVisited = 0;  // z cells examined over all rays (one per layer evaluated)
};

// The G-buffer of the iso-surface on `grid` (top surface seen from +Z): the highest z on the
// vertical line through each pixel centre where the interpolant is ≥ iso, i.e. where it first
// crosses up through iso going down. Along that line the interpolant is linear within each z
// cell, so the crossing is solved in closed form (exact up to rounding). Depth in mm; the
// normal is −∇ (pointing out of the solid), normalised, or +Z where the solid reaches the top
// of the lattice (depth = that top: the lattice cuts the solid there) or ∇ = 0; face = the
// index in `values` of the lowest corner of the cell hit (kNoObject beyond int32).
// Pixels outside the lattice, or whose ray misses the solid, keep GBuffer::Empty's values.
GBuffer RenderVolume(const Volume& v, const Grid& grid, int32_t objectId = 0,
                     VolumeRenderStats* stats = nullptr);

// The G-buffer of the iso-surface seen through `rays` (view_rays.h) on the image-plane `grid`:
// along each pixel's line the interpolant is a cubic within each lattice cell (trilinear in
// coordinates linear along the line), so the cells are walked from the viewer's side (3-D DDA,
// cells whose eight samples are all below iso skipped) and the first rise through iso is solved
// on the cubic's monotone pieces by bisection to the last bits. depth = view z of the hit,
// normal = −∇ in the view frame (facing the viewer), or the lattice face (the near plane) where
// the solid is cut by it; face = the cell's lowest sample index. The top view is RenderVolume
// itself. Lattices with fewer than 2 samples on an axis show nothing in other views. `rays` must
// pass ViewRays::Validate (render::RenderView checks it). Threads: rows in parallel (oneTBB).
GBuffer RenderVolumeView(const Volume& v, const ViewRays& rays, const Grid& grid, int32_t objectId = 0,
                         VolumeRenderStats* stats = nullptr);

// The conservative max plane (depthHi): for every pixel cell (closed square), the highest z of
// the solid above it, plus kConservativeSlackMm. Exact for the trilinear solid: at a fixed z the
// interpolant is bilinear over each piece of the cell that one lattice cell covers, so its max
// there is at one of the piece's corners; the plane is the highest top crossing along the
// vertical lines through those corners (the cell's corners, its crossings with lattice lines and
// the lattice nodes inside it). Cells beyond the lattice hold kNoHit.
void RenderVolumeConservativeMaxInto(const Volume& v, GBuffer& buf);

}  // namespace gbuf

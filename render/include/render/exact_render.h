// Rendering from the cross scan buffer (issue 22): exact anti-aliasing, re-rendering at any
// scale or crop, two-pass shadows from point lights and exactly filtered textures.
//
// Visibility. The camera-visible triangles are projected into the camera's pixels (near-plane
// clipped; back faces of closed solids seen from outside their box dropped) and cross-scanned
// (render/cross_scan.h): every pixel holds the exact visible pieces of each triangle in it.
//
// Shading. Each fragment (a triangle's visible part in a pixel) is shaded once, at its centroid
// on the triangle (the same Shader call as the supersampled path: light clipping and closed
// forms, or Monte Carlo), and the pixel is Σ colour · ∫ filter over the fragment's pieces plus
// the background over the rest: with constant materials the box-filtered pixel is exact.
// Where shading reads nothing but each fragment's area and centroid (the box filter, no texture
// on a camera-visible object, no point-light shadow), Render scans fragments only
// (XsOptions::pieces = false) and shades each pixel as the scan finds its fragments, keeping
// no buffer. The
// filter's integrals are exact: the box (area), or the tent (1 − |dx|)(1 − |dy|) about each
// pixel centre (bilinear on each quarter of a pixel: moments ∫1, x, y, xy of each piece cut at
// the centre lines), normalized by the tent's mass inside the image.
//
// Two-pass shadows (point lights). Pass 1 cross-scans the scene from the light into the six
// faces of a cube about it (90° views whose windows meet exactly) and keeps, of every triangle,
// the pieces that lie under a nearer one as seen from the light. Pass 2 maps each such piece
// onto its triangle's plane (the ray from the light) and into the eye's pixels (both maps are
// central projections, so straight edges stay straight and each piece stays one convex
// polygon). A fragment's part hidden from the light is the union of its pieces' intersections
// with the hidden pieces of its own triangle; the light's unshadowed term is evaluated at the
// lit part's centroid and weighted by the lit part only. No shadow ray, no lift, no bias: the
// shadow boundary is exact wherever the light's view is.
//
// Textures. With a texture on a material and (u, v) per vertex, each piece (and each hidden
// part) is mapped into texel space (screen → triangle plane → barycentric → (u, v), a
// projective map for a perspective camera), cut at the texel grid, each part mapped back to
// the screen and weighted by its exact screen area and its texel's value: the nearest-texel
// function is integrated exactly (no mip-map, no footprint approximation). The lighting terms
// stay those of the fragment's centroid; a texel multiplies the albedo (Lambert) or the
// constant colour. A triangle whose (u, v) are collinear takes the texel at its centroid.
//
// Threads: oneTBB over rows; results do not depend on the schedule (Monte Carlo seeds are
// hashed from the pixel and fragment).
#pragma once

#include <memory>
#include <vector>

#include "render/cross_scan.h"
#include "render/renderer.h"

namespace render {

// A window of the frame, in the camera's pixels: output pixel coordinates are
// (p − origin) · scale (scale 8: 8 × 8 output pixels per camera pixel); width × height output
// pixels, 0 each for the whole frame at that scale.
struct FrameWindow {
  double scale = 1;
  Vec2 origin{0, 0};
  int width = 0, height = 0;
};

struct ExactStats {
  XsStats eye;    // the camera's cross scan (all bands)
  XsStats light;  // every point light's cube faces
  int64_t culled = 0;           // back faces of closed solids dropped by the eye pass
  int64_t hiddenPieces = 0;     // pieces hidden from a point light, mapped into the eye's pixels
  int64_t shadowOverlaps = 0;   // fragment pieces cut by hidden pieces
  int64_t texelParts = 0;       // texel parts integrated
  int64_t shaded = 0;           // fragments shaded
  ShadeStats shade;
  double prepareSeconds = 0, lightSeconds = 0, scanSeconds = 0, shadeSeconds = 0;  // (box filter with nothing read from
  // the pieces: shading runs inside the scan and counts as scanSeconds)
};

class ExactRenderer {
 public:
  ~ExactRenderer();
  // Validates the scene, projects it and runs the point lights' first pass.
  static gbuf::Expected<std::unique_ptr<ExactRenderer>> Create(const Scene& scene, ExactStats* stats = nullptr);

  // The camera's cross scan buffer over camera rows [rowBegin, rowEnd) (−1: to the last).
  CrossScanBuffer Scan(int rowBegin = 0, int rowEnd = -1, XsStats* stats = nullptr) const;

  // Shades `buffer`, whose pixels are `window`'s (Scan's output with the identity window, or
  // Resample(buffer, window.scale, window.origin, ...) of it), into an image of buffer.width ×
  // (rowEnd − rowBegin) pixels for its rows [rowBegin, rowEnd) (−1: all it holds; the tent
  // filter reads the rows next to them, where the buffer holds them).
  Image Shade(const CrossScanBuffer& buffer, const FrameWindow& window, int rowBegin = 0, int rowEnd = -1,
              ExactStats* stats = nullptr) const;

  // The whole window: scanned in bands of rows (a buffer of the whole frame only when the
  // window is re-sampled), progress between bands.
  gbuf::Expected<Image> Render(const FrameWindow& window = {}, const Progress& progress = {},
                               ExactStats* stats = nullptr) const;

  // Per fragment of `buffer` (window pixels) and point light (in light order, point lights
  // only): the area of the fragment hidden from that light; fragments × lights, row-major.
  std::vector<double> HiddenAreas(const CrossScanBuffer& buffer, const FrameWindow& window) const;

  const std::vector<int32_t>& source() const;  // buffer triangle → SceneGeometry triangle
  const Shader& shader() const;
  int width() const;
  int height() const;

 private:
  ExactRenderer();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Render(scene) with settings.antiAlias == kExact: ExactRenderer::Create then Render.
gbuf::Expected<Image> RenderExact(const Scene& scene, const Progress& progress, ExactStats* stats);

}  // namespace render

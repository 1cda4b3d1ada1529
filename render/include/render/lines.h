// Lines as vectors: line pixels chained into polylines, tool paths projected into a view,
// anti-aliased strokes on a picture, and SVG (what users paste into documents).
//
// Image coordinates as in npr.h (pixel (i, j) covers [i, i+1] × [j, j+1], y up); the SVG writer
// flips y so the file shows what the PNG writer (gbuf::WriteRgbPng, row 0 = top) shows.
// Threads: the calling thread only. Values only; the app writes the files.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gbuf/image_ops.h"
#include "gbuf/raster.h"
#include "render/npr.h"
#include "render/view.h"

namespace render {

// The line pixels of `kinds` (bits Bit(kind)) chained into polylines: each pixel goes to the
// first of profile, boundary, crease it carries, each kind's pixels are thinned to 8-connected
// curves one pixel wide (Zhang–Suen), traced between end points and junctions (loops closed),
// smoothed (two passes of a 1-2-1 filter, ends fixed) and simplified (Douglas–Peucker,
// `simplifyPx`). Isolated pixels and open chains shorter than `minLengthPx` (specks, not lines)
// are dropped.
std::vector<Polyline> ChainLinePixels(const gbuf::Raster<uint8_t>& lines, uint8_t kinds, double simplifyPx = 0.3,
                                      double minLengthPx = 2.5);

// The thinned pixels ChainLinePixels traces (one kind per pixel, value 1 + kind; 0: none).
gbuf::Raster<uint8_t> ThinLinePixels(const gbuf::Raster<uint8_t>& lines, uint8_t kinds);

// A tool path as the view sees it: 3-D polylines (world mm) of one kind each.
enum class PathKind { kCut, kRapid, kPlunge };
struct PathPolyline {
  std::vector<Eigen::Vector3d> pts;
  PathKind kind = PathKind::kCut;
};
// Projects the paths into the view and splits them into visible and hidden runs: a point is
// hidden where the view buffer's surface is nearer than it by more than `tolPx` pixel footprints
// (a tool tip touching the surface is visible). Points are resampled every half pixel on screen.
std::vector<Polyline> ProjectPaths(const ViewBuffer& vb, const std::vector<PathPolyline>& paths, double tolPx = 2);

struct LineStyle {
  double widthPx = 1;
  gbuf::Rgb8 color{0, 0, 0};
  double opacity = 1;
  double dashPx = 0;  // > 0: dashes and gaps this long
};
struct LineStyles {
  std::array<LineStyle, kLineKinds> of;
  double hiddenOpacity = 0.3;  // multiplies a hidden line's opacity (and hidden lines are dashed)
  static LineStyles Default();
  const LineStyle& at(LineKind k) const { return of[static_cast<size_t>(k)]; }
  LineStyle& at(LineKind k) { return of[static_cast<size_t>(k)]; }
};

// Draws the polylines on `img` anti-aliased: each pixel's coverage by a stroke of the line's
// width (distance from the centre to the nearest segment, a one-pixel ramp), the maximum over the
// polylines of a kind, composited kind by kind (hatch, contour, crease, boundary, profile, then
// the paths) with the style's colour and opacity. Round caps and joins.
void DrawPolylines(gbuf::Raster<gbuf::Rgb8>& img, const std::vector<Polyline>& lines, const LineStyles& styles);

// An SVG document `width` × `height` pixels (viewBox in pixels) with a background rectangle and
// one <polyline> per line, grouped by kind (<g id="profile" ...>), in DrawPolylines' order and
// styles. Coordinates with 2 decimals.
std::string Svg(int width, int height, const std::vector<Polyline>& lines, const LineStyles& styles,
                gbuf::Rgb8 background, const std::string& title);

}  // namespace render

// Image operations on planes: pictures of height fields and colour maps of signed values.
// (The preview renderers of render/ will build on these; the NC operations live in cam/.)
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>

#include "gbuf/raster.h"

namespace gbuf {

using Rgb8 = std::array<uint8_t, 3>;

struct ShadeOptions {
  double azimuthDeg = 315;   // light from the upper left of the picture, as cartographers do
  double elevationDeg = 45;
  Rgb8 base{205, 210, 220};  // surface colour
  Rgb8 background{40, 44, 52};
};

// Lambert shading of z over its grid (normals from central differences in mm, so the picture
// shows the true slopes). Cells equal to `empty` get the background.
Raster<Rgb8> ShadeHeightfield(const Raster<double>& z, double empty, const ShadeOptions& opt = {});

// Diverging map for deviations: −range → red (gouge), 0 → white, +range → blue (leftover);
// values beyond ±range saturate. Non-finite values map to `none`.
Rgb8 DivergingColor(double v, double range, Rgb8 none = {40, 44, 52});

// Colours a signed plane with DivergingColor, shading it lightly by `shadeZ` when given.
Raster<Rgb8> ColorizeDeviation(const Raster<double>& dev, double range,
                               const Raster<double>* shadeZ = nullptr, double empty = 0);

// Text in a 5 × 7 pixel font (digits, lower-case letters, space and . - + : / ( ) % =), `scale`
// pixels per font pixel, top-left corner at picture column x, row y counted from the top (the
// picture's +Y up, as the writers store it). Characters outside the font are drawn as boxes.
void DrawText(Raster<Rgb8>& img, int x, int y, const std::string& text, Rgb8 color, int scale = 1);
int TextWidth(const std::string& text, int scale = 1);

// The deviation picture with its legend: a strip on the right with the colour bar from −range
// (gouge, bottom) to +range (leftover, top), ticks labelled in mm, and `title` above it.
Raster<Rgb8> WithDeviationLegend(const Raster<Rgb8>& img, double range, const std::string& title);

// How a deviation picture maps machined − part to colour, and what its legend says (issue 26:
// honest pictures). Leftover (v > 0) is linear up to `rangeMm` and saturates beyond it. Gouges
// (v < 0) are on the same linear scale, or — when gougeMaxMm > gougeTolMm > 0 — on their own
// logarithmic scale from the tolerance (palest red) to the deepest gouge (darkest), so a 0.6 mm
// gouge shows beside a 5.6 mm one; within the tolerance they stay near white. `minMm`/`maxMm`
// are the picture's true extremes (NaN: not given), which the legend prints with what it clips.
struct DeviationScale {
  double rangeMm = 0;
  double gougeTolMm = 0, gougeMaxMm = 0;  // own gouge scale when gougeMaxMm > gougeTolMm > 0 (both > 0, mm deep)
  double minMm = std::numeric_limits<double>::quiet_NaN(), maxMm = std::numeric_limits<double>::quiet_NaN();
  bool OwnGougeScale() const { return gougeTolMm > 0 && gougeMaxMm > gougeTolMm; }
};
Rgb8 DeviationColor(double v, const DeviationScale& s, Rgb8 none = {40, 44, 52});
Raster<Rgb8> ColorizeDeviation(const Raster<double>& dev, const DeviationScale& s, const Raster<double>* shadeZ = nullptr,
                               double empty = 0);
// The legend of that scale: the strip is as wide as its longest line (the title is never cut),
// the gouge half labelled on its own scale, and below the bar the true extremes and what the
// colours clip ("clipped: leftover above +0.500").
Raster<Rgb8> WithDeviationLegend(const Raster<Rgb8>& img, const DeviationScale& s, const std::string& title);

}  // namespace gbuf

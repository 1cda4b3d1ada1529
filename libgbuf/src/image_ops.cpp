#include "gbuf/image_ops.h"

#include <algorithm>
#include <cmath>

#include "gbuf/base/units.h"

namespace gbuf {

namespace {

// Lambert factor in [0, 1] at (i, j) from central differences; empty neighbours fall back to
// one-sided differences, isolated cells face up.
double Lambert(const Raster<double>& z, int i, int j, double empty, double lx, double ly,
               double lz) {
  const Grid& g = z.grid();
  auto get = [&](int a, int b, double fallback) {
    if (!g.contains(a, b)) return fallback;
    const double v = z.at(a, b);
    return (v == empty || !std::isfinite(v)) ? fallback : v;
  };
  const double c = z.at(i, j);
  const double zl = get(i - 1, j, c), zr = get(i + 1, j, c);
  const double zd = get(i, j - 1, c), zu = get(i, j + 1, c);
  const double dzdx = (zr - zl) / (2 * g.h), dzdy = (zu - zd) / (2 * g.h);
  const double nx = -dzdx, ny = -dzdy, nz = 1.0;
  const double inv = 1.0 / std::sqrt(nx * nx + ny * ny + nz * nz);
  return std::max(0.0, (nx * lx + ny * ly + nz * lz) * inv);
}

uint8_t ToByte(double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

Raster<Rgb8> ShadeHeightfield(const Raster<double>& z, double empty, const ShadeOptions& opt) {
  Raster<Rgb8> out(z.grid(), opt.background);
  const double az = DegToRad(opt.azimuthDeg), el = DegToRad(opt.elevationDeg);
  // Azimuth clockwise from +Y (north); the picture has +Y up.
  const double lx = std::sin(az) * std::cos(el), ly = std::cos(az) * std::cos(el), lz = std::sin(el);
  for (int j = 0; j < z.ny(); ++j)
    for (int i = 0; i < z.nx(); ++i) {
      const double v = z.at(i, j);
      if (v == empty || !std::isfinite(v)) continue;
      const double k = 0.25 + 0.75 * Lambert(z, i, j, empty, lx, ly, lz);
      out.at(i, j) = {ToByte(opt.base[0] * k), ToByte(opt.base[1] * k), ToByte(opt.base[2] * k)};
    }
  return out;
}

Rgb8 DivergingColor(double v, double range, Rgb8 none) {
  if (!std::isfinite(v) || !(range > 0)) return none;
  const double t = std::clamp(v / range, -1.0, 1.0);
  // White at 0; red (178, 24, 43) at −1; blue (33, 102, 172) at +1 (ColorBrewer RdBu ends).
  const double r = t < 0 ? 255 + (178 - 255) * -t : 255 + (33 - 255) * t;
  const double g = t < 0 ? 255 + (24 - 255) * -t : 255 + (102 - 255) * t;
  const double b = t < 0 ? 255 + (43 - 255) * -t : 255 + (172 - 255) * t;
  return {ToByte(r), ToByte(g), ToByte(b)};
}

Raster<Rgb8> ColorizeDeviation(const Raster<double>& dev, double range, const Raster<double>* shadeZ,
                               double empty) {
  Raster<Rgb8> out(dev.grid(), Rgb8{40, 44, 52});
  const double az = DegToRad(315.0), el = DegToRad(45.0);
  const double lx = std::sin(az) * std::cos(el), ly = std::cos(az) * std::cos(el), lz = std::sin(el);
  for (int j = 0; j < dev.ny(); ++j)
    for (int i = 0; i < dev.nx(); ++i) {
      Rgb8 c = DivergingColor(dev.at(i, j), range);
      if (shadeZ && std::isfinite(dev.at(i, j)) && shadeZ->at(i, j) != empty) {
        const double k = 0.55 + 0.45 * Lambert(*shadeZ, i, j, empty, lx, ly, lz);
        c = {ToByte(c[0] * k), ToByte(c[1] * k), ToByte(c[2] * k)};
      }
      out.at(i, j) = c;
    }
  return out;
}

}  // namespace gbuf

#include "gbuf/image_ops.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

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

struct Glyph {
  char c;
  uint8_t rows[7];  // 5 bits each, most significant bit on the left
};

// A 5 × 7 font drawn for gbcam's legends.
constexpr Glyph kFont[] = {
    {'0', {0x0e,0x11,0x13,0x15,0x19,0x11,0x0e}},
    {'1', {0x04,0x0c,0x04,0x04,0x04,0x04,0x0e}},
    {'2', {0x0e,0x11,0x01,0x02,0x04,0x08,0x1f}},
    {'3', {0x1f,0x02,0x04,0x02,0x01,0x11,0x0e}},
    {'4', {0x02,0x06,0x0a,0x12,0x1f,0x02,0x02}},
    {'5', {0x1f,0x10,0x1e,0x01,0x01,0x11,0x0e}},
    {'6', {0x06,0x08,0x10,0x1e,0x11,0x11,0x0e}},
    {'7', {0x1f,0x01,0x02,0x04,0x08,0x08,0x08}},
    {'8', {0x0e,0x11,0x11,0x0e,0x11,0x11,0x0e}},
    {'9', {0x0e,0x11,0x11,0x0f,0x01,0x02,0x0c}},
    {'.', {0x00,0x00,0x00,0x00,0x00,0x0c,0x0c}},
    {'-', {0x00,0x00,0x00,0x1f,0x00,0x00,0x00}},
    {'+', {0x00,0x04,0x04,0x1f,0x04,0x04,0x00}},
    {':', {0x00,0x0c,0x0c,0x00,0x0c,0x0c,0x00}},
    {'/', {0x00,0x01,0x02,0x04,0x08,0x10,0x00}},
    {'(', {0x02,0x04,0x08,0x08,0x08,0x04,0x02}},
    {')', {0x08,0x04,0x02,0x02,0x02,0x04,0x08}},
    {'%', {0x18,0x19,0x02,0x04,0x08,0x13,0x03}},
    {'=', {0x00,0x00,0x1f,0x00,0x1f,0x00,0x00}},
    {' ', {0x00,0x00,0x00,0x00,0x00,0x00,0x00}},
    {'a', {0x00,0x00,0x0e,0x01,0x0f,0x11,0x0f}},
    {'b', {0x10,0x10,0x16,0x19,0x11,0x11,0x1e}},
    {'c', {0x00,0x00,0x0e,0x10,0x10,0x11,0x0e}},
    {'d', {0x01,0x01,0x0d,0x13,0x11,0x11,0x0f}},
    {'e', {0x00,0x00,0x0e,0x11,0x1f,0x10,0x0e}},
    {'f', {0x06,0x09,0x08,0x1c,0x08,0x08,0x08}},
    {'g', {0x00,0x0f,0x11,0x11,0x0f,0x01,0x0e}},
    {'h', {0x10,0x10,0x16,0x19,0x11,0x11,0x11}},
    {'i', {0x04,0x00,0x0c,0x04,0x04,0x04,0x0e}},
    {'j', {0x02,0x00,0x06,0x02,0x02,0x12,0x0c}},
    {'k', {0x10,0x10,0x12,0x14,0x18,0x14,0x12}},
    {'l', {0x0c,0x04,0x04,0x04,0x04,0x04,0x0e}},
    {'m', {0x00,0x00,0x1a,0x15,0x15,0x11,0x11}},
    {'n', {0x00,0x00,0x16,0x19,0x11,0x11,0x11}},
    {'o', {0x00,0x00,0x0e,0x11,0x11,0x11,0x0e}},
    {'p', {0x00,0x00,0x1e,0x11,0x1e,0x10,0x10}},
    {'q', {0x00,0x00,0x0d,0x13,0x0f,0x01,0x01}},
    {'r', {0x00,0x00,0x16,0x19,0x10,0x10,0x10}},
    {'s', {0x00,0x00,0x0e,0x10,0x0e,0x01,0x1e}},
    {'t', {0x08,0x08,0x1c,0x08,0x08,0x09,0x06}},
    {'u', {0x00,0x00,0x11,0x11,0x11,0x13,0x0d}},
    {'v', {0x00,0x00,0x11,0x11,0x11,0x0a,0x04}},
    {'w', {0x00,0x00,0x11,0x11,0x15,0x15,0x0a}},
    {'x', {0x00,0x00,0x11,0x0a,0x04,0x0a,0x11}},
    {'y', {0x00,0x00,0x11,0x11,0x0f,0x01,0x0e}},
    {'z', {0x00,0x00,0x1f,0x02,0x04,0x08,0x1f}},
};

const uint8_t* FindGlyph(char c) {
  for (const Glyph& g : kFont)
    if (g.c == c) return g.rows;
  return nullptr;
}

// Sets the pixel at picture column x, row y from the top (the raster's row 0 is the bottom).
void Put(Raster<Rgb8>& img, int x, int y, Rgb8 c) {
  const int j = img.ny() - 1 - y;
  if (x >= 0 && x < img.nx() && j >= 0 && j < img.ny()) img.at(x, j) = c;
}

// The one colouring loop of both deviation scales: each pixel gets colorOf(deviation) (the linear
// map or the honest one), darkened by Lambert shading of `shadeZ` where given (a light from the
// north-west, 45° up; 0.55 + 0.45·Lambert keeps the colours readable in the shadows).
template <class ColorOf>
Raster<Rgb8> ColorizeWith(const Raster<double>& dev, const Raster<double>* shadeZ, double empty, ColorOf colorOf) {
  Raster<Rgb8> out(dev.grid(), Rgb8{40, 44, 52});
  const double az = DegToRad(315.0), el = DegToRad(45.0);
  const double lx = std::sin(az) * std::cos(el), ly = std::cos(az) * std::cos(el), lz = std::sin(el);
  for (int j = 0; j < dev.ny(); ++j)
    for (int i = 0; i < dev.nx(); ++i) {
      Rgb8 c = colorOf(dev.at(i, j));
      if (shadeZ && std::isfinite(dev.at(i, j)) && shadeZ->at(i, j) != empty) {
        const double k = 0.55 + 0.45 * Lambert(*shadeZ, i, j, empty, lx, ly, lz);
        c = {ToByte(c[0] * k), ToByte(c[1] * k), ToByte(c[2] * k)};
      }
      out.at(i, j) = c;
    }
  return out;
}

}  // namespace

int TextWidth(const std::string& text, int scale) { return static_cast<int>(text.size()) * 6 * scale; }

void DrawText(Raster<Rgb8>& img, int x, int y, const std::string& text, Rgb8 color, int scale) {
  static constexpr uint8_t kBox[7] = {0x1f, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1f};
  for (size_t k = 0; k < text.size(); ++k) {
    const uint8_t* g = FindGlyph(text[k]);
    if (!g) g = kBox;
    const int x0 = x + static_cast<int>(k) * 6 * scale;
    for (int r = 0; r < 7; ++r)
      for (int c = 0; c < 5; ++c)
        if (g[r] & (0x10 >> c))
          for (int a = 0; a < scale; ++a)
            for (int b = 0; b < scale; ++b) Put(img, x0 + c * scale + b, y + r * scale + a, color);
  }
}

Raster<Rgb8> WithDeviationLegend(const Raster<Rgb8>& img, double range, const std::string& title) {
  const Rgb8 bg{40, 44, 52}, fg{230, 232, 236};
  const int scale = img.ny() >= 700 ? 2 : 1;
  const int strip = 130 * scale, h = std::max(img.ny(), 170 * scale);
  Grid g = img.grid();
  g.nx = img.nx() + strip;
  g.ny = h;
  Raster<Rgb8> out(g, bg);
  // The picture at the top left (picture rows from the top).
  for (int y = 0; y < img.ny(); ++y)
    for (int x = 0; x < img.nx(); ++x) Put(out, x, y, img.at(x, img.ny() - 1 - y));
  const int x0 = img.nx() + 12 * scale, top = 30 * scale, barW = 18 * scale;
  const int barH = std::max(100 * scale, std::min(h - 60 * scale, 400 * scale));
  DrawText(out, img.nx() + 6 * scale, 8 * scale, title, fg, scale);
  for (int y = 0; y < barH; ++y) {
    const double v = range * (1 - 2.0 * y / (barH - 1));
    const Rgb8 c = DivergingColor(v, range);
    for (int x = 0; x < barW; ++x) Put(out, x0 + x, top + y, c);
  }
  char buf[32];
  for (int k = 0; k <= 4; ++k) {
    const double v = range * (1 - 0.5 * k);
    const int y = top + static_cast<int>(std::lround((barH - 1) * 0.25 * k));
    for (int x = 0; x < 4 * scale; ++x)
      for (int t = 0; t < scale; ++t) Put(out, x0 + barW + x, y + t, fg);
    std::snprintf(buf, sizeof buf, "%+.3f", v);
    DrawText(out, x0 + barW + 6 * scale, y - 3 * scale, k == 2 ? "0" : buf, fg, scale);
  }
  DrawText(out, x0, top + barH + 6 * scale, "blue: left", fg, scale);
  DrawText(out, x0, top + barH + 16 * scale, "red: gouge", fg, scale);
  return out;
}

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
  return ColorizeWith(dev, shadeZ, empty, [range](double v) { return DivergingColor(v, range); });
}

}  // namespace gbuf

namespace gbuf {

namespace {

// Fraction (0..1] of the gouge colour for a gouge |v| beyond the tolerance on the own scale:
// 0.35 at the tolerance (visibly red), 1 at the deepest, logarithmic between.
double GougeFraction(double depth, const DeviationScale& s) {
  const double u = std::log(depth / s.gougeTolMm) / std::log(s.gougeMaxMm / s.gougeTolMm);
  return 0.35 + 0.65 * std::clamp(u, 0.0, 1.0);
}

std::string Mm(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, std::fabs(v) >= 100 ? "%+.1f" : std::fabs(v) >= 1 ? "%+.2f" : "%+.3f", v);
  return buf;
}

}  // namespace

Rgb8 DeviationColor(double v, const DeviationScale& s, Rgb8 none) {
  if (!std::isfinite(v) || !(s.rangeMm > 0)) return none;
  if (v >= 0 || !s.OwnGougeScale()) return DivergingColor(v, s.rangeMm, none);
  const double depth = -v;
  if (depth <= s.gougeTolMm) return DivergingColor(-0.2 * depth / s.gougeTolMm, 1.0, none);  // within tolerance: near white
  return DivergingColor(-GougeFraction(depth, s), 1.0, none);
}

Raster<Rgb8> ColorizeDeviation(const Raster<double>& dev, const DeviationScale& sc, const Raster<double>* shadeZ, double empty) {
  return ColorizeWith(dev, shadeZ, empty, [&sc](double v) { return DeviationColor(v, sc); });
}

Raster<Rgb8> WithDeviationLegend(const Raster<Rgb8>& img, const DeviationScale& s, const std::string& title) {
  const Rgb8 bg{40, 44, 52}, fg{230, 232, 236};
  const int scale = img.ny() >= 700 ? 2 : 1;
  const double R = s.rangeMm;
  // The lines under the bar: the true extremes and what the colours clip.
  std::vector<std::string> notes = {"blue: left", s.OwnGougeScale() ? "red: gouge (log)" : "red: gouge"};
  if (std::isfinite(s.maxMm)) notes.push_back("max left " + Mm(std::max(0.0, s.maxMm)));
  if (std::isfinite(s.minMm)) notes.push_back(s.minMm < 0 ? "max gouge " + Mm(s.minMm) : std::string("no gouge"));
  if (std::isfinite(s.maxMm) && s.maxMm > R) notes.push_back("clipped: left above " + Mm(R));
  if (std::isfinite(s.minMm) && !s.OwnGougeScale() && s.minMm < -R) notes.push_back("clipped: gouge below " + Mm(-R));
  // Tick labels: leftover half linear, gouge half linear or logarithmic.
  std::vector<std::pair<double, std::string>> ticks;  // (position 0 top .. 1 bottom, label)
  ticks.push_back({0.0, Mm(R)});
  ticks.push_back({0.25, Mm(0.5 * R)});
  ticks.push_back({0.5, "0"});
  if (s.OwnGougeScale()) {
    ticks.push_back({0.5 + 0.5 * 0.35, Mm(-s.gougeTolMm)});
    ticks.push_back({0.5 + 0.5 * 0.675, Mm(-std::sqrt(s.gougeTolMm * s.gougeMaxMm))});
    ticks.push_back({1.0, Mm(-s.gougeMaxMm)});
  } else {
    ticks.push_back({0.75, Mm(-0.5 * R)});
    ticks.push_back({1.0, Mm(-R)});
  }
  const int barW = 18 * scale, x0off = 12 * scale;
  int need = TextWidth(title, scale) + 12 * scale;
  for (const auto& n : notes) need = std::max(need, TextWidth(n, scale) + x0off + 6 * scale);
  for (const auto& t : ticks) need = std::max(need, x0off + barW + 6 * scale + TextWidth(t.second, scale) + 6 * scale);
  const int strip = std::max(130 * scale, need);
  const int h = std::max(img.ny(), (60 + 10 * static_cast<int>(notes.size())) * scale + 100 * scale);
  Grid g = img.grid();
  g.nx = img.nx() + strip;
  g.ny = h;
  Raster<Rgb8> out(g, bg);
  for (int y = 0; y < img.ny(); ++y)
    for (int x = 0; x < img.nx(); ++x) Put(out, x, y, img.at(x, img.ny() - 1 - y));
  const int x0 = img.nx() + x0off, top = 30 * scale;
  const int barH = std::max(100 * scale, std::min(h - (40 + 10 * static_cast<int>(notes.size())) * scale, 400 * scale));
  DrawText(out, img.nx() + 6 * scale, 8 * scale, title, fg, scale);
  for (int y = 0; y < barH; ++y) {
    const double f = static_cast<double>(y) / (barH - 1);  // 0 top .. 1 bottom
    Rgb8 c;
    if (f <= 0.5 || !s.OwnGougeScale()) {
      c = DivergingColor(R * (1 - 2 * f), R);
    } else {
      const double u = (f - 0.5) / 0.5;  // 0 at the centre .. 1 at the bottom
      c = u < 0.35 ? DivergingColor(-0.2 * u / 0.35, 1.0) : DivergingColor(-u, 1.0);
    }
    for (int x = 0; x < barW; ++x) Put(out, x0 + x, top + y, c);
  }
  for (const auto& [pos, label] : ticks) {
    const int y = top + static_cast<int>(std::lround((barH - 1) * pos));
    for (int x = 0; x < 4 * scale; ++x)
      for (int t = 0; t < scale; ++t) Put(out, x0 + barW + x, y + t, fg);
    DrawText(out, x0 + barW + 6 * scale, y - 3 * scale, label, fg, scale);
  }
  for (size_t k = 0; k < notes.size(); ++k)
    DrawText(out, x0, top + barH + (6 + 10 * static_cast<int>(k)) * scale, notes[k], fg, scale);
  return out;
}

}  // namespace gbuf

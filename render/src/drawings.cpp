#include "render/drawings.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace render {

using gbuf::Rgb8;

namespace {

class Clock {
 public:
  double Lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - t_).count();
    t_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point t_ = std::chrono::steady_clock::now();
};

Rgb8 Scale(Rgb8 c, double f) {
  f = std::clamp(f, 0.0, 1.0);
  return {static_cast<uint8_t>(std::lround(c[0] * f)), static_cast<uint8_t>(std::lround(c[1] * f)),
          static_cast<uint8_t>(std::lround(c[2] * f))};
}

Rgb8 Mix(Rgb8 a, Rgb8 b, double t) {
  t = std::clamp(t, 0.0, 1.0);
  Rgb8 o;
  for (size_t c = 0; c < 3; ++c) o[c] = static_cast<uint8_t>(std::lround(a[c] + (b[c] - a[c]) * t));
  return o;
}

// A hypsometric palette, low to high (the tints of a topographic map).
Rgb8 Hypsometric(double t) {
  static const Rgb8 stops[] = {{64, 128, 96}, {142, 180, 110}, {222, 214, 150}, {196, 150, 100}, {150, 110, 90}, {240, 236, 230}};
  constexpr int n = sizeof stops / sizeof stops[0];
  t = std::clamp(t, 0.0, 1.0) * (n - 1);
  const int k = std::min(n - 2, static_cast<int>(t));
  return Mix(stops[k], stops[k + 1], t - k);
}

// The text as gbuf::DrawText's font can draw it: lower case; ',' and ';' as ' /', '_' as '-', other
// characters it lacks as spaces.
std::string Printable(const std::string& text) {
  std::string o;
  for (char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (std::isupper(u)) o += static_cast<char>(std::tolower(u));
    else if (std::islower(u) || std::isdigit(u) || std::strchr(" .-+:/()%=", c)) o += c;
    else if (c == ',' || c == ';') o += " /";
    else if (c == '_') o += '-';
    else o += ' ';
  }
  return o;
}

// Text with a white box behind it, top-left at (x, y) counted from the picture's top.
void Label(gbuf::Raster<Rgb8>& img, int x, int y, const std::string& raw, int scale = 2) {
  const std::string text = Printable(raw);
  const int w = gbuf::TextWidth(text, scale), h = 7 * scale;
  for (int r = y - scale; r < y + h + scale; ++r)
    for (int c = x - scale; c < x + w + scale; ++c) {
      const int j = img.ny() - 1 - r;
      if (c >= 0 && c < img.nx() && j >= 0 && j < img.ny()) img.at(c, j) = {255, 255, 255};
    }
  gbuf::DrawText(img, x, y, text, {20, 22, 28}, scale);
}

std::string Fixed(double v, int decimals) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

int DecimalsFor(double step) {
  int d = 0;
  while (d < 6 && std::fabs(step * std::pow(10, d) - std::round(step * std::pow(10, d))) > 1e-9) ++d;
  return d;
}

// The height range of what a view sees (world z).
bool VisibleZRange(const ViewBuffer& vb, double& lo, double& hi) {
  lo = INFINITY, hi = -INFINITY;
  const Eigen::RowVector3d zr = vb.view.rays.R.row(2);
  for (int j = 0; j < vb.grid().ny; ++j)
    for (int i = 0; i < vb.grid().nx; ++i)
      if (vb.hit(i, j)) {
        const double z = zr.dot(vb.ViewPoint(i, j)) + vb.view.rays.origin.z();
        lo = std::min(lo, z), hi = std::max(hi, z);
      }
  return lo <= hi;
}

}  // namespace

gbuf::Expected<uint8_t> ParseLineKinds(const std::string& text) {
  uint8_t bits = 0;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t comma = text.find(',', start);
    const std::string w = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (w == "profile") bits |= Bit(LineKind::kProfile);
    else if (w == "crease") bits |= Bit(LineKind::kCrease);
    else if (w == "boundary") bits |= Bit(LineKind::kBoundary);
    else if (w == "contour") bits |= Bit(LineKind::kContour);
    else if (w == "hatch") bits |= Bit(LineKind::kHatch);
    else if (w == "all")
      bits |= Bit(LineKind::kProfile) | Bit(LineKind::kCrease) | Bit(LineKind::kBoundary) | Bit(LineKind::kContour) |
              Bit(LineKind::kHatch);
    else if (w == "none") {
    } else
      return gbuf::Status(gbuf::ErrorCode::kInvalidArgument,
                          "unknown line kind '" + w + "' in '" + text + "' (profile, crease, boundary, contour, hatch, all, none)");
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return bits;
}

gbuf::Status ApplyLineStyle(const std::string& spec, LineStyles& styles) {
  auto bad = [&](const std::string& why) {
    return gbuf::Status(gbuf::ErrorCode::kInvalidArgument, "line style '" + spec + "': " + why +
                                                               " (KIND=WIDTH[:RRGGBB[:OPACITY]])");
  };
  const size_t eq = spec.find('=');
  if (eq == std::string::npos) return bad("no '='");
  const std::string kind = spec.substr(0, eq);
  int k = -1;
  for (int c = 0; c < kLineKinds; ++c)
    if (kind == LineKindName(static_cast<LineKind>(c))) k = c;
  if (k < 0) return bad("unknown line kind '" + kind + "'");
  std::vector<std::string> f;
  size_t start = eq + 1;
  while (true) {
    const size_t colon = spec.find(':', start);
    f.push_back(spec.substr(start, colon == std::string::npos ? std::string::npos : colon - start));
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  if (f.size() > 3) return bad("too many fields");
  LineStyle st = styles.of[static_cast<size_t>(k)];
  char* end = nullptr;
  const double w = std::strtod(f[0].c_str(), &end);
  if (f[0].empty() || *end || !(w > 0 && w <= 50)) return bad("width '" + f[0] + "' is not a number in (0, 50] pixels");
  st.widthPx = w;
  if (f.size() > 1 && !f[1].empty()) {
    if (f[1].size() != 6 || f[1].find_first_not_of("0123456789abcdefABCDEF") != std::string::npos)
      return bad("colour '" + f[1] + "' is not 6 hex digits");
    for (int c = 0; c < 3; ++c) st.color[static_cast<size_t>(c)] = static_cast<uint8_t>(std::stoi(f[1].substr(2 * c, 2), nullptr, 16));
  }
  if (f.size() > 2) {
    const double o = std::strtod(f[2].c_str(), &end);
    if (f[2].empty() || *end || !(o >= 0 && o <= 1)) return bad("opacity '" + f[2] + "' is not in [0, 1]");
    st.opacity = o;
  }
  styles.of[static_cast<size_t>(k)] = st;
  return {};
}

Drawing DrawNpr(const ViewBuffer& vb, const NprStyle& style, const std::vector<PathPolyline>& paths,
                const gbuf::Raster<Rgb8>* fill) {
  Drawing d;
  d.styles = style.styles;
  d.background = style.background;
  Clock clock;
  const EdgeMaps edges = DetectEdges(vb, style.edges);
  d.timings.edges = clock.Lap();
  const uint8_t pixelKinds = style.lines & (Bit(LineKind::kProfile) | Bit(LineKind::kCrease) | Bit(LineKind::kBoundary));
  if (pixelKinds) d.lines = ChainLinePixels(edges.lines, pixelKinds);
  d.timings.chain = clock.Lap();
  if (style.lines & Bit(LineKind::kContour)) {
    ContourParams cp = style.contours;
    if (!(cp.intervalMm > 0)) {
      double lo, hi;
      cp.intervalMm = VisibleZRange(vb, lo, hi) ? NiceInterval(hi - lo, 20) : 1;
    }
    d.contourIntervalMm = cp.intervalMm;
    std::vector<Polyline> c = ContourLines(vb, edges, cp);
    d.lines.insert(d.lines.end(), std::make_move_iterator(c.begin()), std::make_move_iterator(c.end()));
  }
  d.timings.contours = clock.Lap();
  const bool needTone = (style.lines & Bit(LineKind::kHatch)) || (!fill && style.fill != Fill::kWhite);
  gbuf::Raster<float> tone;
  if (needTone) tone = Tone(vb, style.tone);
  d.timings.tone = clock.Lap();
  if (style.lines & Bit(LineKind::kHatch)) {
    std::vector<Polyline> h = HatchLines(vb, edges, tone, style.hatch);
    d.lines.insert(d.lines.end(), std::make_move_iterator(h.begin()), std::make_move_iterator(h.end()));
  }
  d.timings.hatch = clock.Lap();
  if (fill) {
    d.image = fill->Clone();
  } else if (style.fill == Fill::kToon) {
    ToonParams tp = style.toon;
    tp.background = style.background;
    d.image = ToonShade(vb, tone, tp);
  } else {
    d.image = gbuf::Raster<Rgb8>(vb.grid(), style.background);
    if (style.fill == Fill::kTone)
      for (size_t k = 0; k < d.image.values().size(); ++k)
        if (vb.gb.depth.values()[k] != gbuf::kNoHit) {
          const uint8_t v = static_cast<uint8_t>(std::lround(110 + 140 * tone.values()[k]));
          d.image.values()[k] = {v, v, v};
        }
  }
  d.timings.fill = clock.Lap();
  if (!paths.empty()) {
    std::vector<Polyline> p = ProjectPaths(vb, paths);
    d.lines.insert(d.lines.end(), std::make_move_iterator(p.begin()), std::make_move_iterator(p.end()));
  }
  d.timings.paths = clock.Lap();
  DrawPolylines(d.image, d.lines, d.styles);
  d.timings.draw = clock.Lap();
  return d;
}

Drawing ContourMap(const gbuf::Raster<double>& z, double empty, double intervalMm, const std::string& title) {
  const ViewBuffer vb = HeightFieldView(z, empty);
  double lo, hi;
  if (!VisibleZRange(vb, lo, hi)) lo = hi = 0;
  NprStyle st;
  st.lines = Bit(LineKind::kProfile) | Bit(LineKind::kCrease) | Bit(LineKind::kContour);
  // A sampled height field's normals are central differences, which smear a sharp edge (a wall,
  // a groove's rim) over two pixels, so the normal test alone draws it only where the sampling
  // happens to fall right (dashes); the secants' angle finds it wherever it is. Walls and creases
  // are one kind of edge here (EdgeParams::creasesAsProfiles).
  st.edges.depthCreases = st.edges.creasesAsProfiles = true;
  // A range below a nanometre is one plane sampled with rounding (a few ulps): no relief to map.
  st.contours.intervalMm = intervalMm > 0 ? intervalMm : NiceInterval(hi - lo > 1e-6 ? hi - lo : 0, 20);
  st.contours.baseMm = 0;
  st.contours.edgeClearancePx = 2.5;
  const gbuf::Raster<float> tone = Tone(vb, st.tone);
  gbuf::Raster<Rgb8> fill(vb.grid(), st.background);
  for (size_t k = 0; k < fill.values().size(); ++k) {
    const double v = vb.gb.depth.values()[k];
    if (v == gbuf::kNoHit) continue;
    fill.values()[k] = Scale(Hypsometric(hi > lo ? (v - lo) / (hi - lo) : 0.5), 0.62 + 0.38 * tone.values()[k]);
  }
  Drawing d = DrawNpr(vb, st, {}, &fill);
  d.title = title;
  const int dec = DecimalsFor(d.contourIntervalMm);
  Label(d.image, 8, 8, title);
  Label(d.image, 8, 28, "contours every " + Fixed(d.contourIntervalMm, dec) + " mm - z " + Fixed(lo, 2) + " to " + Fixed(hi, 2) + " mm", 1);
  return d;
}

namespace {

// The deviation at world (x, y): bilinear between the four nearest centres where all four are
// finite, else the nearest centre's value.
double DeviationAt(const gbuf::Raster<double>& dev, double x, double y) {
  const gbuf::Grid& g = dev.grid();
  const double fx = (x - g.x0) / g.h - 0.5, fy = (y - g.y0) / g.h - 0.5;
  const int i = static_cast<int>(std::floor(fx)), j = static_cast<int>(std::floor(fy));
  const double tx = fx - i, ty = fy - j;
  if (g.contains(i, j) && g.contains(i + 1, j + 1)) {
    const double a = dev.at(i, j), b = dev.at(i + 1, j), c = dev.at(i, j + 1), d = dev.at(i + 1, j + 1);
    if (std::isfinite(a) && std::isfinite(b) && std::isfinite(c) && std::isfinite(d))
      return (1 - ty) * ((1 - tx) * a + tx * b) + ty * ((1 - tx) * c + tx * d);
  }
  const int ni = static_cast<int>(std::lround(fx)), nj = static_cast<int>(std::lround(fy));
  return g.contains(ni, nj) ? dev.at(ni, nj) : NAN;
}

void DeviationFill(const ViewBuffer& vb, const gbuf::Raster<float>& tone, const gbuf::Raster<double>& dev,
                   double range, gbuf::Raster<Rgb8>& fill) {
  for (int j = 0; j < vb.grid().ny; ++j)
    for (int i = 0; i < vb.grid().nx; ++i) {
      if (!vb.hit(i, j)) continue;
      const Eigen::Vector3d w = vb.WorldPoint(i, j);
      const gbuf::Normal3f& n = vb.gb.normal.at(i, j);
      const double upness = (vb.view.rays.R.row(2) * Eigen::Vector3d(n.x, n.y, n.z))(0);
      const double v = DeviationAt(dev, w.x(), w.y());
      Rgb8 c = upness > 0.2 && std::isfinite(v) ? gbuf::DivergingColor(v, range, {200, 200, 200}) : Rgb8{196, 198, 204};
      fill.at(i, j) = Scale(c, 0.58 + 0.42 * tone.at(i, j));
    }
}

}  // namespace

namespace {

// Tool paths over a coloured surface: thin and half transparent, so the colours stay readable.
void QuietPaths(LineStyles& st) {
  st.at(LineKind::kPathCut).widthPx = 0.6;
  st.at(LineKind::kPathCut).opacity = 0.4;
  st.at(LineKind::kPathCut).color = {10, 40, 110};
  st.at(LineKind::kPathPlunge).opacity = 0.8;
  st.at(LineKind::kPathRapid).opacity = 0.8;
}

}  // namespace

namespace {

// The machined surface as a view buffer sees it: deviation colours shaded by the tone, profile and
// crease lines, contour lines on its top (not on the block's walls), the paths.
Drawing SurfaceDrawing(const ViewBuffer& vb, bool heightField, const gbuf::Raster<double>& deviation, double rangeMm,
                       const std::vector<PathPolyline>& paths, double contourMm, const std::string& title) {
  double lo, hi;
  if (!VisibleZRange(vb, lo, hi)) lo = hi = 0;
  NprStyle st;
  st.edges.depthCreases = st.edges.creasesAsProfiles = heightField;  // as in ContourMap
  st.lines = Bit(LineKind::kProfile) | Bit(LineKind::kCrease) | Bit(LineKind::kContour);
  st.contours.maxSlopeDeg = 78;
  st.contours.edgeClearancePx = 2.5;
  st.contours.intervalMm = contourMm > 0 ? contourMm : NiceInterval(hi - lo, 12);
  st.styles.at(LineKind::kContour).color = {70, 70, 70};
  st.styles.at(LineKind::kContour).opacity = 0.55;
  QuietPaths(st.styles);
  const gbuf::Raster<float> tone = Tone(vb, st.tone);
  gbuf::Raster<Rgb8> fill(vb.grid(), st.background);
  DeviationFill(vb, tone, deviation, rangeMm, fill);
  Drawing d = DrawNpr(vb, st, paths, &fill);
  d.title = title;
  Label(d.image, 8, 8, title);
  return d;
}

}  // namespace

gbuf::Expected<Drawing> DeviationDrawing(const gbuf::Raster<double>& machined, const gbuf::Raster<double>& deviation,
                                         double rangeMm, double floorZ, const std::vector<PathPolyline>& paths,
                                         int widthPx, double contourMm, const std::string& title) {
  Drawing d;
  if (std::max(machined.nx(), machined.ny()) >= 0.6 * widthPx) {
    // Fine enough to draw pixel for pixel: the plane is its own top view.
    d = SurfaceDrawing(HeightFieldView(machined, gbuf::kNoHit), true, deviation, rangeMm, paths, contourMm, title);
  } else {
    // Coarse: drawn as a mesh (bilinear between the samples) at the asked width.
    CameraSpec top;
    top.kind = ViewKind::kTop;
    auto m = MachinedSurfaceDrawing(machined, deviation, rangeMm, floorZ, paths, top, widthPx, contourMm, title);
    if (!m) return m.status();
    d = std::move(m).value();
  }
  Label(d.image, 8, 28, "contours every " + Fixed(d.contourIntervalMm, DecimalsFor(d.contourIntervalMm)) +
                            " mm - path: cuts blue / plunges orange / rapids red dashed", 1);
  return d;
}

gbuf::Expected<Drawing> MachinedSurfaceDrawing(const gbuf::Raster<double>& machined, const gbuf::Raster<double>& deviation,
                                               double rangeMm, double floorZ, const std::vector<PathPolyline>& paths,
                                               const CameraSpec& camera, int widthPx, double contourMm,
                                               const std::string& title) {
  const gbuf::Mesh mesh = HeightFieldMesh(machined, gbuf::kNoHit, floorZ, camera.kind == ViewKind::kTop ? 600 : 320);
  if (mesh.triangles.empty()) return gbuf::Status(gbuf::ErrorCode::kEmptyRegion, "the machined surface is empty");
  auto view = FrameView(camera, mesh.Bounds(), widthPx);
  if (!view) return view.status();
  auto vb = RenderView({ViewObject{&mesh, nullptr, nullptr, 0}}, *view);
  if (!vb) return vb.status();
  Drawing d = SurfaceDrawing(*vb, false, deviation, rangeMm, paths, contourMm, title);
  if (camera.kind != ViewKind::kTop)
    Label(d.image, 8, 28, "contours every " + Fixed(d.contourIntervalMm, DecimalsFor(d.contourIntervalMm)) + " mm", 1);
  return d;
}

gbuf::Raster<Rgb8> Sheet(const std::vector<const gbuf::Raster<Rgb8>*>& panels, const std::vector<std::string>& captions,
                         const std::vector<std::string>& title) {
  constexpr int kGap = 16, kScale = 2, kLine = 7 * kScale + 8;
  int w = kGap, hPanels = 0;
  for (const auto* p : panels) {
    w += p->nx() + kGap;
    hPanels = std::max(hPanels, p->ny());
  }
  for (const auto& t : title) w = std::max(w, gbuf::TextWidth(Printable(t), kScale) + 2 * kGap);
  const int top = kGap + static_cast<int>(title.size()) * kLine;
  const int H = top + hPanels + kGap + (captions.empty() ? 0 : kLine) + kGap;
  gbuf::Raster<Rgb8> sheet(gbuf::Grid{0, 0, 1, w, H}, {255, 255, 255});
  for (size_t k = 0; k < title.size(); ++k)
    gbuf::DrawText(sheet, kGap, kGap + static_cast<int>(k) * kLine, Printable(title[k]), {20, 22, 28}, kScale);
  int x = kGap;
  for (size_t k = 0; k < panels.size(); ++k) {
    const auto& p = *panels[k];
    // Rows counted from the top: panel row r (from its top) goes to sheet row top + r.
    for (int r = 0; r < p.ny(); ++r) {
      const int js = H - 1 - (top + r), jp = p.ny() - 1 - r;
      for (int c = 0; c < p.nx(); ++c) sheet.at(x + c, js) = p.at(c, jp);
    }
    if (k < captions.size()) gbuf::DrawText(sheet, x, top + hPanels + kGap / 2, Printable(captions[k]), {60, 64, 76}, kScale);
    x += p.nx() + kGap;
  }
  return sheet;
}

gbuf::Raster<Rgb8> WithLegend(const gbuf::Raster<Rgb8>& img, double rangeMm, const std::string& title) {
  return gbuf::WithDeviationLegend(img, rangeMm, title);
}

gbuf::Raster<Rgb8> WithLegend(const gbuf::Raster<Rgb8>& img, const gbuf::DeviationScale& scale, const std::string& title) {
  return gbuf::WithDeviationLegend(img, scale, title);
}

}  // namespace render

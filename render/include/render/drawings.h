// Drawings: the NPR operators composed into pictures (issue 20), and the machining pictures of
// a setup sheet — the part as a line drawing, topographic maps of the part, a CL map or a machined
// stock, the machined surface in deviation colours with its contour lines and the tool path over
// it (cutting moves, plunges and rapids apart), and one sheet per operation.
//
// Inputs are values: a ViewBuffer (view.h), height fields as gbuf::Raster<double> on their grid
// (a stock, a deviation plane: machined − part, mm), tool paths as PathPolyline (lines.h).
// Outputs: a Drawing (the picture and its lines, so the same lines can go to SVG).
// Threads: the calling thread, except RenderView inside MachinedSurfaceDrawing (oneTBB).
#pragma once

#include <string>
#include <vector>

#include "gbuf/image_ops.h"
#include "gbuf/raster.h"
#include "render/lines.h"
#include "render/npr.h"
#include "render/view.h"

namespace render {

enum class Fill { kWhite, kToon, kTone };

struct NprStyle {
  // Which lines: bits Bit(LineKind::k...) of profile, crease, boundary, contour and hatch.
  uint8_t lines = Bit(LineKind::kProfile) | Bit(LineKind::kCrease) | Bit(LineKind::kBoundary);
  Fill fill = Fill::kToon;
  EdgeParams edges;
  ContourParams contours;          // intervalMm ≤ 0: NiceInterval of the visible height range
  HatchParams hatch;
  ToneParams tone;
  ToonParams toon;
  LineStyles styles = LineStyles::Default();
  gbuf::Rgb8 background{255, 255, 255};
};

// Seconds spent per operator (single thread): what the benchmark reports.
struct NprTimings {
  double edges = 0, chain = 0, contours = 0, tone = 0, hatch = 0, fill = 0, paths = 0, draw = 0;
  double Operators() const { return edges + chain + contours + tone + hatch + fill; }
};

struct Drawing {
  gbuf::Raster<gbuf::Rgb8> image;
  std::vector<Polyline> lines;
  LineStyles styles = LineStyles::Default();
  gbuf::Rgb8 background{255, 255, 255};
  double contourIntervalMm = 0;  // the interval used (0: no contours)
  NprTimings timings;
  std::string title;
  int width() const { return image.nx(); }
  int height() const { return image.ny(); }
  std::string ToSvg() const { return Svg(width(), height(), lines, styles, background, title); }
};

// Parses "profile,crease,contour,hatch" (also "boundary", "all", "none") into line bits; the
// error names the unknown word.
gbuf::Expected<uint8_t> ParseLineKinds(const std::string& text);

// Sets one kind's style from "KIND=WIDTH[:RRGGBB[:OPACITY]]" (width in pixels > 0 and ≤ 50, the
// colour as 6 hex digits, opacity in [0, 1]), e.g. "profile=3:1a1a80" or "hatch=0.5::0.4" (an
// empty colour keeps it). Kinds as LineKindName spells them. The error names the bad field.
gbuf::Status ApplyLineStyle(const std::string& spec, LineStyles& styles);

// The line drawing of a view: the fill (white, toon bands, or grey tone; `fill` overrides it
// with a picture of its own, on the view's grid), the chosen lines, the paths over them.
Drawing DrawNpr(const ViewBuffer& vb, const NprStyle& style, const std::vector<PathPolyline>& paths = {},
                const gbuf::Raster<gbuf::Rgb8>* fill = nullptr);

// A topographic map of a height field seen from the top: hypsometric tint shaded by the tone,
// contour lines every intervalMm (≤ 0: NiceInterval), index contours wider, profile lines at
// walls, the interval and range written under the title.
Drawing ContourMap(const gbuf::Raster<double>& z, double empty, double intervalMm, const std::string& title);

// The machined surface from the top in deviation colours (−range red: gouge, 0 white, +range blue:
// material left), shaded by its tone, its contour lines, profile lines at walls, and the tool path
// over it: pixel for pixel (the picture as large as the plane: downsample a fine plane first)
// when the plane has at least 0.6·widthPx samples along its longer side, else `widthPx` wide as a mesh of at most 600 cells a side with the deviation interpolated
// bilinearly (so a coarse verification grid still gives a readable picture).
// `deviation` is in world XY like `machined` (NaN or ±∞: no colour).
gbuf::Expected<Drawing> DeviationDrawing(const gbuf::Raster<double>& machined, const gbuf::Raster<double>& deviation,
                                         double rangeMm, double floorZ, const std::vector<PathPolyline>& paths,
                                         int widthPx, double contourMm, const std::string& title);

// The same from a view (an iso view of the stock block): the machined plane as a mesh down to
// floorZ, coloured where the view sees its top by the deviation under it.
gbuf::Expected<Drawing> MachinedSurfaceDrawing(const gbuf::Raster<double>& machined, const gbuf::Raster<double>& deviation,
                                               double rangeMm, double floorZ, const std::vector<PathPolyline>& paths,
                                               const CameraSpec& camera, int widthPx, double contourMm,
                                               const std::string& title);

// Pictures side by side (tops aligned) on a white sheet, each with a caption under it, and the
// title lines above them (the 5 × 7 font of gbuf::DrawText, doubled).
gbuf::Raster<gbuf::Rgb8> Sheet(const std::vector<const gbuf::Raster<gbuf::Rgb8>*>& panels,
                               const std::vector<std::string>& captions, const std::vector<std::string>& title);

// A copy of `img` with the deviation legend strip (gbuf::WithDeviationLegend).
gbuf::Raster<gbuf::Rgb8> WithLegend(const gbuf::Raster<gbuf::Rgb8>& img, double rangeMm, const std::string& title);
// The same with the true extremes and what the colours clip (gbuf::DeviationScale; the drawings
// colour linearly, so give no own gouge scale here).
gbuf::Raster<gbuf::Rgb8> WithLegend(const gbuf::Raster<gbuf::Rgb8>& img, const gbuf::DeviationScale& scale, const std::string& title);

}  // namespace render

// NPR operators on view buffers (issue 20, after Saito and Takahashi's G-buffer line drawings):
// profile lines at depth discontinuities, crease lines where the surface bends, object and patch
// boundaries, contour lines at a height interval, curved hatching whose direction follows the
// surface and whose density follows the tone, and toon shading bands.
//
// Line pixels come out as bit masks per pixel; contour and hatch lines as polylines found on the
// cells between pixel centres (lines.h chains the pixels into polylines too, draws them
// anti-aliased and writes SVG). Image coordinates: x = i + ½ and y = j + ½ at the centre of pixel
// (i, j), y up as the grid (an SVG writer flips it).
//
// Threads: every operator runs on the calling thread only (its cost is the benchmark's: see
// bench/npr_bench.cpp). Values only; no I/O.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gbuf/image_ops.h"
#include "gbuf/raster.h"
#include "render/view.h"

namespace render {

enum class LineKind : uint8_t {
  kProfile,    // depth discontinuities: outlines and silhouettes
  kCrease,     // where the surface bends by more than the crease angle
  kBoundary,   // object and patch boundaries
  kContour,    // iso-height lines (every NprParams::contourIndexEvery-th an index contour)
  kHatch,      // curved hatching
  kPathCut,    // a tool path's feed moves
  kPathRapid,  // its rapids
  kPathPlunge, // its moves down into the material
};
constexpr int kLineKinds = 8;
constexpr uint8_t Bit(LineKind k) { return static_cast<uint8_t>(1u << static_cast<unsigned>(k)); }
const char* LineKindName(LineKind k);  // "profile", "crease", ...

// A line in image coordinates.
struct Polyline {
  std::vector<Eigen::Vector2f> pts;
  bool closed = false;
  LineKind kind = LineKind::kProfile;
  float widthScale = 1;  // index contours are drawn wider
  bool hidden = false;   // a tool path behind the part: drawn faint and dashed
};

struct EdgeParams {
  // Profile: between two neighbouring pixels, each one's tangent plane (its normal) predicts the
  // other's depth. On one smooth surface the actual depth lies between the two predictions (the
  // mean value theorem); at a profile it is beyond both, by at least this many pixel footprints
  // (the surface size of a pixel at that depth, so the threshold does not depend on the depth
  // range, the camera distance or the part's size; a grazing plane is predicted exactly).
  double profileStepPx = 1.5;
  // Crease: the normals of neighbouring pixels differ by more than this (degrees); within one
  // smooth patch of a mesh (its triangles joined below the same angle) only the patch boundary
  // counts, so a finely tessellated curve seen at grazing angles does not fake creases.
  double creaseAngleDeg = 30;
  // Crease from depth alone (the second-order differential of depth along rows and columns: the
  // angle between the secants to the two neighbours): catches creases a flat-shaded normal plane
  // misses (off by default: the normals of every part kind are exact here).
  bool depthCreases = false;
  // Crease pixels given to the profile kind: for a sampled height field seen from the top, which
  // cannot tell a wall from a slope steeper than its pitch resolves. Along a steep rim (a groove's
  // edge, where the surface turns vertical) the profile test fires where a row crosses the rim and
  // the crease test between, so two kinds would chain into dashes; one kind chains into one line.
  bool creasesAsProfiles = false;
  bool objectBoundaries = true;
  // Patch boundaries (a mesh's smooth patches, a CSG tree's primitives) drawn where the normals
  // differ by at least this (degrees), so two primitives of a union that share a plane draw no
  // line across it; 0 draws every patch boundary.
  bool patchBoundaries = true;
  double patchAngleDeg = 1;
};

// Per pixel: bits Bit(kind) for profile, crease and boundary; and the breaks between neighbours
// (bit 0: pixel (i, j) and (i + 1, j) do not lie on one continuous surface; bit 1: (i, j) and
// (i, j + 1)) — the cells contour and hatch lines must not cross.
struct EdgeMaps {
  gbuf::Raster<uint8_t> lines;
  gbuf::Raster<uint8_t> breaks;
};
constexpr uint8_t kBreakRight = 1, kBreakUp = 2;
// Also in `breaks`: the cell between the centres of (i, j), (i+1, j), (i, j+1) and (i+1, j+1)
// has all four hit and no break between them (contour and hatch lines may cross it).
constexpr uint8_t kCellOk = 4;

// Profile, crease and boundary pixels. A line between two pixels is given to the nearer one
// (the occluding side of a profile, the pixel nearer the viewer at a crease), so lines are one
// pixel wide on one side of the edge they mark. A pixel next to the background is a profile
// pixel; so is a mesh's front next to its back (a border edge of an open mesh).
EdgeMaps DetectEdges(const ViewBuffer& vb, const EdgeParams& p);

struct ContourParams {
  double intervalMm = 1;   // > 0
  double baseMm = 0;       // levels at baseMm + k·intervalMm
  int indexEvery = 5;      // every n-th level (k divisible by n) is an index contour (0: none)
  double indexWidth = 1.8; // its widthScale
  // Cells whose surface is steeper than this (degrees from horizontal, at any corner) get no
  // contour line: 90 draws them on walls too (where they bunch into bands), less keeps a map
  // of the slopes and floors only.
  double maxSlopeDeg = 90;
  // Cells with a corner within this many pixels of a profile, crease or boundary pixel get no
  // contour line (0: none kept clear). Where a wall is drawn, the levels it spans would bunch
  // beside its line, and on a steep fillet at its foot they come and go with the slope limit
  // (dashes along the wall); a map shows the wall by its line, as a cliff is drawn on a
  // topographic map.
  double edgeClearancePx = 0;
};
// Iso-lines of the world height (z) of what the view sees, by marching squares on the cells
// between pixel centres whose four corners are hit and continuous (no break between them), each
// crossing interpolated linearly on its cell edge; chained into polylines. A top view of a stock
// or a CL map (HeightFieldView) gives its topographic map.
std::vector<Polyline> ContourLines(const ViewBuffer& vb, const EdgeMaps& edges, const ContourParams& p);

// A nice contour interval for a height range: 1, 2 or 5 × 10^k mm, giving about `lines` levels.
double NiceInterval(double rangeMm, int lines = 20);

// Lambert tone of each hit pixel in [0, 1] (ambient + diffuse from a light given in the view
// frame); background pixels get 1.
struct ToneParams {
  Eigen::Vector3d light = Eigen::Vector3d(-0.45, 0.55, 0.70);  // toward the light, view frame (upper left, in front)
  double ambient = 0.22;
};
gbuf::Raster<float> Tone(const ViewBuffer& vb, const ToneParams& p);

struct HatchParams {
  double spacingPx = 3.5;   // the spacing of the densest hatching on screen, pixels
  double lightTone = 0.82;  // tones above this get no hatching
  bool cross = true;        // cross-hatch the darkest tones (below crossTone)
  double crossTone = 0.42;
  int levels = 3;           // density levels between the lightest and the darkest tone
  double tiltDeg = 50;      // how far the section planes lean toward the view axis
};
// Curved hatching: the lines are sections of the surface by a family of parallel planes whose
// normal leans `tiltDeg` from the picture plane into the view axis, so on screen they bend with
// the surface's shape (on a plane facing the viewer they are straight diagonals). Their spacing
// on screen follows the tone: where the tone needs fewer lines, only every 2nd, 4th, ... level of
// the family is kept, so lines end where the tone lightens instead of changing their spacing.
std::vector<Polyline> HatchLines(const ViewBuffer& vb, const EdgeMaps& edges, const gbuf::Raster<float>& tone,
                                 const HatchParams& p);

struct ToonParams {
  std::vector<float> thresholds = {0.5f, 0.78f};  // tone band limits, ascending
  std::vector<gbuf::Rgb8> colors = {{150, 158, 172}, {196, 203, 214}, {236, 239, 244}};  // dark to light
  gbuf::Rgb8 background{255, 255, 255};
};
// Toon shading: each pixel's tone quantised into bands.
gbuf::Raster<gbuf::Rgb8> ToonShade(const ViewBuffer& vb, const gbuf::Raster<float>& tone, const ToonParams& p);

}  // namespace render

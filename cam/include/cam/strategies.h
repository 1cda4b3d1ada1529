// Tool-path strategies as image operations on the CL map and the stock (issue 5).
//
// Every strategy makes *runs*: continuous cuts, each a chain of tip positions that is safe
// against the strategy's CL model (ClSampler: every chord was checked by ClSampler::ChordGouge
// to the sampling's chord tolerance). LinkRuns then orders the runs, joins them (staying down
// when the straight move is clear of part and stock, else the lowest retract that clears the
// stock), fits arcs and writes the Toolpath.
//
//   raster      passes at any angle, zig-zag or one-way, climb or conventional; optionally only
//               where a mask allows (shallow areas, rest regions); constant scallop adapts the
//               step to the steepest slope across each pass.
//   waterline   contours of the CL map at each level (the tool touching the part at constant z)
//               plus the flat levels of the CL map cleared with contour-parallel rings, so pocket
//               floors are cut; optionally only where a mask allows (steep areas).
//   roughing    z-level clearing: per level the free region {CL + axial ≤ z} (CL dilated by the
//               radial allowance), its rings at step-over spacing from a 2-D distance transform,
//               only where stock stands within reach; entry by helix, ramp or plunge.
//   pencil      along the creases of the CL map (two simultaneous contacts).
//
// Coordinates in mm, tip positions. Directions: with a clockwise spindle, climb milling keeps the
// material on the right of the direction of travel.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "cam/arc_fit.h"
#include "gbuf/contours.h"
#include "cam/inverse_offset.h"
#include "cam/pass_sampling.h"
#include "toolpath/toolpath.h"
#include "gbuf/base/status.h"
#include "gbuf/gbuffer.h"

namespace cam {

struct Run {
  std::vector<Eigen::Vector3d> pts;
  bool reversible = false;  // may be cut backwards (zig-zag rasters; not climb/conventional ones)
  bool closed = false;      // a loop: may start at any of its points (pts.back() == pts.front())
  // Entries (roughing's helix or ramp) are part of pts; the linker goes straight down to pts[0].
  std::string kind;  // "pass", "contour", "floor", "ring", "pencil"
  int group = 0;     // LinkRuns keeps groups in order (z levels: material above goes first)
};

// CL heights at every pixel centre of `grid` from `cl` (parallel). With `where` (a mask on the
// same grid), only there; NaN elsewhere (what contouring counts as below every level).
gbuf::Raster<double> ClMap(const ClSampler& cl, const gbuf::Grid& grid, const gbuf::Mask* where = nullptr);

// Slope (degrees from horizontal) of the part's surface at each pixel of a G-buffer, from its
// normals; NaN where nothing was hit.
gbuf::Raster<double> SlopeDegrees(const gbuf::GBuffer& gb);

struct Bounds2 {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

// --- raster ------------------------------------------------------------------------------------
struct RasterParams {
  Bounds2 region;               // tip positions stay inside
  double angleDeg = 0;          // pass direction from +X, counter-clockwise
  double stepoverMm = 0.5;
  bool zigzag = true;
  bool climb = true;            // one-way: every pass in the climb (or conventional) direction
  PassSampling sampling;
  const gbuf::Mask* mask = nullptr;   // tip positions allowed (1); nullptr: the whole region
  // Constant scallop: > 0 adapts each step so the scallop of a ball of `scallopRadiusMm` stays
  // under this height (normal to the surface) on faces as steep as `scallopMaxSlopeDeg`, judged
  // from `slope` (SlopeDegrees of the part) over the band each step covers. The steps aim at 90%
  // of the target (margin for the CL model's variation along a pass).
  double scallopMm = 0;
  double scallopRadiusMm = 0;
  double scallopMaxSlopeDeg = 80;
  const gbuf::Raster<double>* slope = nullptr;
  // The CL model's map on a grid of the sampling pitch (ClModel::Map). With it, passes along X
  // (angle 0) are placed on its rows, start and end on its columns, and read their samples off
  // it instead of asking the model point by point (chords are still checked against the model).
  const gbuf::Raster<double>* clMap = nullptr;
};

struct RasterStats {
  int passes = 0;
  int64_t mapSamples = 0;  // pass samples read off the CL map
  double minStepMm = 0, maxStepMm = 0;
  PassStats sampling;
};

gbuf::Expected<std::vector<Run>> RasterPasses(const ClSampler& cl, const RasterParams& p, RasterStats* st = nullptr);

// Step-over that keeps a ball's scallop at `scallopMm` (normal to the surface) on a face whose
// slope across the passes is `slopeDeg`: 2·cos α·√(r² − (r − h)²).
double ScallopStep(double radiusMm, double scallopMm, double slopeDeg);
// Scallop height (normal) of a ball of radius r at horizontal step s on a face of cross slope α.
double ScallopHeight(double radiusMm, double stepMm, double slopeDeg);

// --- waterline ---------------------------------------------------------------------------------
struct WaterlineParams {
  Bounds2 region;
  double topZ = 0, bottomZ = 0;  // levels from topZ down to bottomZ (both included when reached)
  double stepdownMm = 0.5;
  bool climb = true;
  double chordTolMm = 0.002;
  double floorStepoverMm = 0;    // > 0: flat levels of the CL map cleared with rings this far apart
  double flatMinAreaMm2 = 1;     // a flat level needs at least this much area at one height
  double flatAboveTopMm = 1e-3;  // flats up to topZ + this count (the CL model's bound above)
  const gbuf::Mask* mask = nullptr;    // tip positions allowed (steep areas); nullptr: everywhere
  double minLoopMm = 0;          // shorter contours are dropped
};

struct WaterlineStats {
  int levels = 0, flatLevels = 0;
  int64_t contours = 0, points = 0, refinements = 0, unresolved = 0;
};

// `clMap` is ClMap(cl, grid) on the grid the contours are traced on.
gbuf::Expected<std::vector<Run>> Waterline(const ClSampler& cl, const gbuf::Raster<double>& clMap,
                                           const WaterlineParams& p, WaterlineStats* st = nullptr);

// --- z-level roughing --------------------------------------------------------------------------
enum class Entry { kHelix, kRamp, kPlunge };

struct RoughingParams {
  Bounds2 region;
  double topZ = 0;               // the highest stock; the first level is one step-down below it
  double bottomZ = 0;            // the deepest level
  double stepdownMm = 2;
  double stepoverMm = 2;
  double radialStockMm = 0, axialStockMm = 0;
  bool climb = true;
  Entry entry = Entry::kHelix;
  double rampAngleDeg = 3;       // helix and ramp descent angle
  double helixRadiusMm = 0;      // 0: 0.4 × tool radius
  bool toolPlunges = false;      // the tool may plunge straight into material (centre cutting)
  double toolRadiusMm = 0;
  double chordTolMm = 0.002;
  const gbuf::Raster<double>* stock = nullptr;  // material top before the operation (kNoHit: none)
  // Flat levels: each flat of the CL map (the part's horizontal faces plus the axial stock, at
  // least this much area) gets a level of its own just above it, so the allowance left on the
  // top and the pocket floors is the axial stock, not up to a step-down. 0: step-downs only.
  double flatMinAreaMm2 = 1;
};

// The heights of the CL map's flats: samples whose four neighbours stand at the same height
// (1e-5 mm), in bottomZ < z <= topZ within `region`, grouped by 1 µm, at least minAreaMm2 of them
// at one height; each height is the group's highest sample. Ascending.
std::vector<double> FlatHeights(const gbuf::Raster<double>& clMap, const Bounds2& region, double bottomZ, double topZ,
                                double minAreaMm2);

struct RoughingStats {
  int levels = 0, flatLevels = 0;
  int64_t rings = 0, entries = 0, helixEntries = 0, rampEntries = 0, plungeEntries = 0;
};

gbuf::Expected<std::vector<Run>> Roughing(const ClSampler& cl, const gbuf::Raster<double>& clMap,
                                          const RoughingParams& p, RoughingStats* st = nullptr);

// Rings parallel to the boundary of `free` (a region of allowed tip positions), from
// `firstOffsetMm` inside it, `stepoverMm` apart, innermost first, each a closed contour.
std::vector<gbuf::Contour> OffsetRings(const gbuf::Mask& free, double firstOffsetMm, double stepoverMm, bool climb);
// The same from the region's distance field (DistanceToOutside(free, true)), when the caller has it.
std::vector<gbuf::Contour> OffsetRings(const gbuf::Raster<double>& distance, double firstOffsetMm, double stepoverMm, bool climb);

// --- pencil -------------------------------------------------------------------------------------
struct PencilParams {
  Bounds2 region;
  double minKinkDeg = 20;    // creases where the CL surface folds by more than this
  double minLengthMm = 1;
  double chordTolMm = 0.002;
  const gbuf::Mask* mask = nullptr;
};
struct PencilStats {
  int64_t creasePixels = 0, chains = 0;
};
gbuf::Expected<std::vector<Run>> Pencil(const ClSampler& cl, const gbuf::Raster<double>& clMap,
                                        const PencilParams& p, PencilStats* st = nullptr);

// --- rest ---------------------------------------------------------------------------------------
// Where material stands more than `thresholdMm` above the part (stock − part), closed by a disc
// of `closeMm` (fills pinholes between detections), as a mask on the stock's grid.
gbuf::Mask RestRegion(const gbuf::Raster<double>& stock, const gbuf::Raster<double>& part, double thresholdMm,
                double closeMm);
// The mask resampled on another grid (nearest pixel centre; outside: 0).
gbuf::Mask ResampleMask(const gbuf::Mask& m, const gbuf::Grid& to);

// --- linking ------------------------------------------------------------------------------------
struct LinkParams {
  double safeZ = 10;             // above everything: the first and last moves, and the fallback
  double retractClearanceMm = 1; // a link retract clears the stock under its corridor by this
  double feedMmPerMin = 1200, plungeMmPerMin = 300;
  double spindleRpm = 12000;
  int toolNumber = 1;
  std::string toolDescription;
  double chordTolMm = 0.002;
  const gbuf::Raster<double>* stock = nullptr;  // stock before the operation, for stay-down links
  Profile profile;               // the cutter, for the stock check
  double stayDownMaxMm = 1e9;    // longer links always retract
  double stayDownMaxCutMm = 0.05;  // a stay-down link may cut at most this deep into the stock
  bool order = true;             // reorder runs (nearest next) to cut air time
  ArcFitOptions arcs;            // arcs.tolMm = 0: no arc fitting
  std::vector<std::string> comments;
};

struct LinkStats {
  int64_t runs = 0, stayDown = 0, retracts = 0;
  double airMm = 0;              // rapid and link length
  ArcFitStats arcs;
  int64_t movesBeforeArcs = 0;
};

// Orders and links runs into a program: tool change, spindle, moves, spindle off. With
// `unfitted`, also the same program without arc fitting (to measure what the arcs save).
gbuf::Expected<toolpath::Toolpath> LinkRuns(std::vector<Run> runs, const ClSampler& cl, const LinkParams& p,
                                  LinkStats* st = nullptr, toolpath::Toolpath* unfitted = nullptr);

}  // namespace cam

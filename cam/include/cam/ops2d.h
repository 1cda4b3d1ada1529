// 2-D and drilling operations as image operations on the part's G-buffer and the CL map (issue 24,
// items 2 and 3): machining boundaries as masks, through holes found in the depth plane, tabs on
// profile contours, drilling cycles, and a constant plane as a CL model (facing: the tip goes no
// lower than the face).
//
// The strategies themselves reuse strategies.h: facing is a raster on max(part CL, face plane);
// a pocket is z-level clearing with the CL map closed outside its boundary; a profile is the
// waterline of the CL map outside the part's silhouette, level by level down to its depth, with
// tabs lifted on the last levels; a chamfer is the waterline of a V cutter's CL map at one level
// (the part model carries the chamfer faces, so the verification holds the cut to them); an
// engraving follows a polyline at a depth below the part's top. Drilling makes canned cycles
// (toolpath::Drill: G81, G82 for a spot, G83 peck) over the holes found.
//
// Units: mm, mm/min, seconds. Masks are on the grid they are given; a Mask is 1 where allowed.
// Threads: pure functions of their inputs, callable concurrently.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "cam/cl_model.h"
#include "cam/strategies.h"
#include "gbuf/base/status.h"
#include "gbuf/contours.h"
#include "gbuf/raster.h"
#include "toolpath/toolpath.h"

namespace cam {

// --- boundaries ---------------------------------------------------------------------------------
// Where the part is (depth hit), on the depth plane's grid.
gbuf::Mask Silhouette(const gbuf::Raster<double>& depth);
// `m` with every 0-region that does not touch the grid's border set to 1 (holes filled).
gbuf::Mask FillEnclosed(const gbuf::Mask& m);
// The 0-regions of `m` that do not touch the grid's border (the holes FillEnclosed fills).
gbuf::Mask Enclosed(const gbuf::Mask& m);
// Where the part's top lies in [zLo, zHi].
gbuf::Mask HeightBand(const gbuf::Raster<double>& depth, double zLo, double zHi);
// Pixel centres inside a closed polygon (even-odd rule; the last point joins the first).
gbuf::Mask PolygonMask(const gbuf::Grid& grid, const std::vector<Eigen::Vector2d>& polygon);

// How the tool keeps to a boundary region: its centre inside it, the whole tool inside it
// (the region eroded by the tool radius), or the tool anywhere it touches the region (dilated).
enum class Containment { kCenter, kInside, kOutside };
const char* ContainmentName(Containment c);  // "center", "inside", "outside"
// The tip positions a boundary allows: `region` grown by `offsetMm` (< 0 shrinks), then held to
// the tool of radius `toolRadiusMm` by `c`.
gbuf::Mask BoundaryTips(const gbuf::Mask& region, double offsetMm, Containment c, double toolRadiusMm);

// --- holes --------------------------------------------------------------------------------------
// A through hole: a region of no-part pixels enclosed by the part that fits a circle.
struct Hole {
  double x = 0, y = 0;       // centre (the region's centroid)
  double diameterMm = 0;     // from the region's area: 2·√(N·h²/π)
  double topZ = 0;           // the part's highest point within 2 pixels around it
  double roundnessMm = 0;    // largest distance of a boundary pixel's centre from the circle
  int64_t pixels = 0;
};
struct HoleSearch {
  double minDiameterMm = 0.5, maxDiameterMm = 1e9;
  // A region is a circle when every centre of its boundary pixels (in it, with a 4-neighbour out
  // of it) lies within [r − √2·h − tol, r + tol] of the centroid, r the area radius: the centres
  // of a disc's rim pixels lie up to a pixel diagonal inside its circle. 0: one pixel.
  double roundTolMm = 0;
};
// Holes of the depth plane's no-hit regions that the part encloses, in scan order of their first
// pixel. Regions that are not round (a slot, the space between two parts) are left out.
std::vector<Hole> FindHoles(const gbuf::Raster<double>& depth, const HoleSearch& s = {});

// Every through hole, round or not: a region of no-part pixels the part encloses (the regions of
// LabelRegions(Enclosed(Silhouette(depth))), in its label order, so index = label).
struct HoleRegion {
  double x = 0, y = 0;            // centroid of its pixel centres
  // The largest circle inside it: 2 × (the deepest pixel centre's distance to the nearest part
  // pixel centre − h/2, the rim lying half a pixel short of that centre). Within about 1.5 h:
  // the deepest centre lies up to half a pixel diagonal off the true circle's centre.
  double inscribedDiameterMm = 0;
  double ix = 0, iy = 0;          // that circle's centre (the deepest pixel's)
  double areaMm2 = 0;
  int64_t pixels = 0;
};
std::vector<HoleRegion> ThroughHoleRegions(const gbuf::Raster<double>& depth);
// Whether an end mill of `toolDiameterMm` can clear a through hole by z-level rings on a CL grid
// of `pitchMm`: the hole's largest inside circle at least the tool's diameter plus 4 pitches —
// the tip's free region (the hole shrunk by the tool radius) must hold the first ring, a pitch
// inside it, with a pixel to spare on each side.
bool ToolFitsHole(const HoleRegion& hole, double toolDiameterMm, double pitchMm);

// --- drilling -----------------------------------------------------------------------------------
enum class DrillKind { kDrill /*G81*/, kSpot /*G82*/, kPeck /*G83*/ };
const char* DrillKindName(DrillKind k);  // "drill", "spot", "peck"
struct DrillParams {
  DrillKind kind = DrillKind::kDrill;
  double safeZ = 10;          // the series' initial level (G98 returns there)
  double retractZ = 1;        // R plane
  double feedMmPerMin = 200;
  double peckMm = 1;          // G83 Q
  double dwellS = 0.2;        // G82 P (spot)
  double spindleRpm = 3000;
  int toolNumber = 1;
  std::string toolDescription;
  std::vector<std::string> comments;
};
// One program: tool change, spindle, one canned cycle per hole at (x, y) to its bottom z (nearest
// hole next from the first), retract to safe Z, spindle off. Holes: x, y, bottom z.
gbuf::Expected<toolpath::Toolpath> DrillProgram(const std::vector<Eigen::Vector3d>& holes, const DrillParams& p);

// --- tabs ---------------------------------------------------------------------------------------
struct TabParams {
  int count = 4;              // per closed contour, evenly spaced along it
  double widthMm = 4;         // along the contour, plus the tool's diameter (the gap the tool leaves)
  double topZ = 0;            // the tab's top: points of a level below it are lifted to it there
  double toolRadiusMm = 0;
};
// Runs with `count` tabs on each closed run whose level is below the tab top: where the contour
// passes a tab, its points stand at topZ (vertical steps at the tab's ends). The tab centres are
// placed at the same XY on every level (the first level's positions, nearest point). Returns the
// tab centres chosen.
std::vector<Eigen::Vector2d> AddTabs(std::vector<Run>& runs, const TabParams& p);

// Lead-in and lead-out arcs: each closed run is opened at its start and gets a quarter circle of
// `radiusMm` tangent to it on the side away from the part (the left for a climb contour around
// an outside boundary), at the run's level, checked against `cl` (skipped where it would cut).
void AddLeads(std::vector<Run>& runs, const ClSampler& cl, double radiusMm, double chordTolMm);

// --- a constant plane ---------------------------------------------------------------------------
// The tip goes no lower than z anywhere (a face to stop at). Exact: kind and bound of nothing.
class PlaneClModel final : public ClModel {
 public:
  explicit PlaneClModel(double z) : z_(z) {}
  double At(double, double) const override { return z_; }
  double ChordGouge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const override;
  ClKind kind() const override { return ClKind::kExact; }
  ClBound bound() const override { return {0, 0, "a plane"}; }

 private:
  double z_;
};

// --- engraving ----------------------------------------------------------------------------------
// The polyline resampled at `stepMm`, each point at the part's top there (read off `depth`,
// bilinear over hit pixels, the highest neighbour where some miss) minus `depthMm`.
gbuf::Expected<Run> EngraveRun(const gbuf::Raster<double>& depth, const std::vector<Eigen::Vector2d>& polyline,
                               double depthMm, double stepMm);
// Distance (mm) from (x, y) to the polyline.
double PolylineDistance(const std::vector<Eigen::Vector2d>& polyline, double x, double y);

}  // namespace cam

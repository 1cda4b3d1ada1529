// Arc fitting: a chain of straight feed moves (tip positions) replaced by G2/G3 arcs in the plane
// of the pass, where an arc stays within a chordal tolerance of the chain and never on the side
// that would cut deeper than the chain itself.
//
// Planes: a pass at constant y fits arcs in XZ (G18), at constant x in YZ (G19), a pass at
// constant z (waterline, z-level) in XY (G17). Points that leave the plane (to 1e-9 mm) end the
// run of fittable points; so do verticals and zero-length steps.
//
// One-sided (XZ, YZ): the chain's points were certified against the part (every chord of the
// chain is safe), and the tool lifted along its axis only moves away from the part; so an arc
// is accepted only if it lies on or above the chain's polyline everywhere over its span (checked
// at every replaced point and at each segment's closest approach) and at most `tolMm` above it.
// XY: an arc in a level has no "above"; it is accepted only if it lies within `tolMm` of the
// chain everywhere and `accept` (when given) approves it — the strategies pass a check of the
// tool swept along the arc against their part model.
//
// How (cam/src/arc_fit.cpp): greedy, from each anchor point the longest span (exponential then
// binary search on its end) that one move can replace. Every candidate arc passes through the
// anchor and the span's end exactly, with its centre on their perpendicular bisector (so the
// radii to start and end agree to rounding, ~1e-12 mm, well inside what LinuxCNC checks); the
// circles through two points are ordered by their bulge, each chain point bounds the bulge from
// one side, and the exact check above then decides. One-sided: the chosen arc is the one of the
// feasible bulges that best meets the constraint the points do not cover (a hill: the lowest arc
// above every point, whose segments can rise least above the chain; a valley: the highest arc
// within tol of every point), so a span is rejected only when no arc through its ends passes.
// One-sided arcs are graphs over the pass (sweep < 180°, no vertical tangent inside); XY arcs
// sweep at most 180° (a full circle takes two or more).
//
// Straight runs (mergeLines, XZ/YZ only): a span the chord from its first to its last point
// covers one-sidedly (on or above every dropped point, at most tolMm above: SimplifyOneSided's
// rule) becomes one Feed, preferred over an arc. In XY a chord is never merged (it is not
// certified against the part). Everything not replaced is kept as one Feed per chain point.
//
// Rounding: "on or above" allows 1e-9 mm, as SimplifyOneSided does. Invalid options (tolerance
// not a finite number ≥ 0, radii not 0 < min ≤ max) leave the chain as Feed moves.
// Threads: none; FitArcs is reentrant (accept is called from the caller's thread).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "toolpath/toolpath.h"

namespace cam {

struct ArcFitOptions {
  double tolMm = 0.005;        // largest distance between arc and chain
  double minRadiusMm = 0.05;   // smaller arcs are not worth a block
  double maxRadiusMm = 1e4;    // flatter than this: a line is as good
  int minPoints = 3;           // chain points an arc must replace (ends included; below 3 counts as 3)
  bool mergeLines = true;      // XZ/YZ: collapse spans a chord covers one-sidedly into one Feed
  // XY only: approves an arc (from its start point) or rejects it. Called for each candidate
  // that passes the tolerance check during the search (O(log n) per emitted arc), not only for
  // the arcs emitted.
  std::function<bool(const toolpath::Point3& from, const toolpath::Arc& arc)> accept;
};

struct ArcFitStats {
  int64_t movesIn = 0, movesOut = 0;
  int64_t arcs = 0;
  int64_t lines = 0;          // Feed moves that replace more than one chain step (mergeLines)
  double maxDeviationMm = 0;  // largest arc–chain (or merged line–chain) distance emitted
};

// Fits arcs to the feed chain `pts` (pts[0] is where the tool is). Returns the moves from pts[1]
// on: Feed (at `feedMmPerMin`) and Arc moves in `plane`, ending exactly at pts.back(). Every
// move ends exactly on a chain point (`to` is copied, never recomputed); an arc's centre has the
// start's axis coordinate. Verticals keep their Feed at `feedMmPerMin` (a caller that plunges
// slower sets the feed of downward verticals itself).
std::vector<toolpath::Move> FitArcs(const std::vector<Eigen::Vector3d>& pts, toolpath::Plane plane, double feedMmPerMin,
                          const ArcFitOptions& opt, ArcFitStats* stats = nullptr);

// The plane of a chain: XZ if every point has the same y, YZ if the same x, XY if the same z
// (first match in that order for a chain that satisfies several), each to 1e-9 mm; false if none
// or if a coordinate is not finite. A chain of fewer than two points is XZ.
bool ChainPlane(const std::vector<Eigen::Vector3d>& pts, toolpath::Plane* plane);

}  // namespace cam

// Sampling the CL surface along a straight pass, safely, and one-sided simplification.
//
// A straight move between two CL samples is safe only where the CL surface between them lies on
// or below the chord. Each chord is checked exactly: the sampler sweeps the tool along it over
// its part model (ClSampler::ChordGouge) and the chord is accepted when it cuts at most
// chordTolMm. Where it bulges (a convex bump) the chord is split at the CL midpoint; where it
// steps (the top of a wall next to the floor beyond it, a thin rib) no chord is safe at any
// spacing, so below minPitchMm the pass goes level at the higher height — raised until that move
// is safe too — and straight up or down at the lower end (ARCHITECTURE.md's accuracy model).
// Every segment of the result is therefore certified against the sampler's model to chordTolMm.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "cam/inverse_offset.h"

namespace cam {

struct PassSampling {
  double pitchMm = 0.1;        // uniform CL sample spacing along the pass
  double minPitchMm = 0.0125;  // refinement stops here; a bulge still there is treated as a step
  double chordTolMm = 0.002;   // deepest cut into the part model a straight move may make
  double simplifyTolMm = 0.002;  // one-sided: a chord may pass at most this far above dropped samples
};

struct PassStats {
  int64_t evaluations = 0;  // CL samples asked of the model (not those read off a map)
  int64_t chordChecks = 0;  // exact chord sweeps
  int64_t refinements = 0;  // intervals split
  int64_t steps = 0;        // intervals turned into a level move plus a vertical
  int64_t pointsBefore = 0, pointsAfter = 0;  // around the simplification
  void Add(const PassStats& o) {
    evaluations += o.evaluations;
    chordChecks += o.chordChecks;
    refinements += o.refinements;
    steps += o.steps;
    pointsBefore += o.pointsBefore;
    pointsAfter += o.pointsAfter;
  }
};

// Tip positions from (a) to (b) in XY along the CL surface of `cl`: uniform samples
// PassIntervals(a, b, pitch) + 1 of them, every chord between them checked and refined. With
// `uniform` (that many CL values at the uniform samples, e.g. read off an exact CL map whose
// samples they are), those values are used instead of asking `cl` (refinement still asks it).
std::vector<Eigen::Vector3d> SamplePass(const ClSampler& cl, const Eigen::Vector2d& a,
                                        const Eigen::Vector2d& b, const PassSampling& opt,
                                        PassStats* stats, const std::vector<double>* uniform = nullptr);
// The number of uniform intervals SamplePass takes from a to b.
int PassIntervals(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double pitchMm);

// One-sided simplification of a polyline given as (position along the pass, z): a point is
// dropped only if the new chord stays on or above every point it replaces and at most `tol`
// above it. Points that share a position (verticals) are always kept. Returns kept indices.
// O(n): the feasible chord slopes from the current anchor are kept as an interval.
std::vector<size_t> SimplifyOneSided(const std::vector<double>& s, const std::vector<double>& z,
                                     double tol);

}  // namespace cam

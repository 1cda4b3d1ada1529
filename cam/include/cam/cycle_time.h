// Cycle time: how long a controller takes to run a program, with acceleration, junction speeds
// and a look-ahead buffer of limited depth — the model of grbl's planner (planner.c), whose
// parameters every profile gives.
//
// Blocks: each straight move is one block; arcs are cut into floor(½·|θ|·r / √(tol·(2r − tol)))
// chords, tol = `arcToleranceMm` (grbl's $12 and mc_arc's count; each chord a block). Per block: nominal speed =
// programmed feed (rapids: the rapid rate), capped by each axis' maximum rate over its share of
// the direction; acceleration = the smallest axis acceleration over its share of the direction.
// Junctions (grbl 1.1): with θ the angle between the blocks' directions (cos θ = −u₁·u₂) and
// s = sin(θ/2), the entry speed is at most √(a_j·δ·s/(1 − s)), δ the junction deviation and a_j
// the acceleration limit along u₂ − u₁; never above either block's nominal speed. Reversals stop.
// Look-ahead: the planner sees `lookahead` blocks from the one executing; the last one it sees must
// end at rest (a controller cannot count on blocks it has not received), so a chain of short
// blocks runs no faster than it can stop within the window. Dwells, spindle and coolant changes,
// tool changes and program pauses empty the buffer (grbl synchronises on them).
// Each block then runs a trapezoid (or triangle) from its entry to its exit speed.
#pragma once

#include <cstdint>
#include <vector>

#include "toolpath/toolpath.h"

namespace cam {

struct Kinematics {
  double accelMmPerS2[3] = {500, 500, 500};
  double maxRateMmPerMin[3] = {5000, 5000, 5000};  // per axis: also the rapid rate
  double junctionDeviationMm = 0.01;                // grbl $11
  double arcToleranceMm = 0.002;                    // grbl $12
  int lookahead = 15;                               // blocks; grbl: BLOCK_BUFFER_SIZE 16 − 1
  double toolChangeS = 0;                           // time per tool change
  double spindleStartS = 0;                         // time to reach speed after M3/M4
};

struct CycleTime {
  double totalS = 0;
  double naiveS = 0;                  // length / feed (capped by the axis rates), rapids at the rapid rate, dwells
  std::vector<double> moveS;          // planned time of each program move (0 for non-motion)
  std::vector<int32_t> moveBlocks;    // planner blocks of each program move (a sender maps a
                                      // controller's planner fill back to the line it executes)
  int64_t blocks = 0;
  double peakMmPerS = 0;              // highest speed reached
  // Program stops the operator resumes (M0, and M1 counted as if the optional stop is on): the
  // time they wait is the operator's, not in totalS. A manual tool change is such a stop.
  int stops = 0, optionalStops = 0;
  // For tests and plots: each block's exit speed (mm/s), in order.
  std::vector<double> exitMmPerS;
};

CycleTime PlanCycleTime(const toolpath::Toolpath& tp, const Kinematics& k);

// Time to run `lengthMm` from speed vi to speed vo (mm/s) with cruise vn and acceleration a:
// trapezoid, or a triangle when the length is too short to reach vn. Exposed for the tests.
double TrapezoidTime(double lengthMm, double vi, double vn, double vo, double a);

}  // namespace cam

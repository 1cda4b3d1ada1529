// Machine profiles: what a particular mill can do. The post refuses a program that leaves the
// travel envelope or exceeds the feed or spindle limits, naming the first move that does.
//
// Travel is given for the tool tip in program (work) coordinates: the envelope of the machine's
// travel shifted by where the program zero sits on it. Built-in profiles are examples with the
// makers' published travels; a shop describes its own machine in a TOML file (app/, see README).
#pragma once

#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "toolpath/toolpath.h"
#include "gbuf/base/status.h"

namespace postproc {

struct Machine {
  std::string name;
  std::string description;
  std::string dialect = "linuxcnc";  // the dialect its controller speaks
  double minMm[3] = {-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                     -std::numeric_limits<double>::infinity()};
  double maxMm[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                     std::numeric_limits<double>::infinity()};
  double maxFeedMmPerMin = std::numeric_limits<double>::infinity();
  double rapidMmPerMin = 5000;  // traverse rate, for time estimates
  double maxRpm = std::numeric_limits<double>::infinity();
  double minRpm = 0;            // a spindle that runs at all runs at least this fast
  // The planner model of the cycle-time estimate (cam/cycle_time.h).
  double accelMmPerS2 = 500;        // X and Y
  double accelZMmPerS2 = 0;         // 0: as X and Y
  double junctionDeviationMm = 0.01;
  double arcToleranceMm = 0.002;    // chords of arcs, each a planner block
  // Blocks the planner sees: 50 is LinuxCNC's [TRAJ]ARC_BLEND_OPTIMIZATION_DEPTH default
  // (emc/ini/initraj.cc); grbl's ring buffer of BLOCK_BUFFER_SIZE 16 holds 15.
  int lookaheadBlocks = 50;
  double toolChangeS = 0;
  // Words the controller takes beyond what its dialect says (a control with the option off):
  // without them the post writes chords, expanded cycles, flood coolant.
  bool arcs = true;
  bool cannedCycles = true;
  bool mistCoolant = true;
  // Where each work offset's zero (G54..G59) sits in machine coordinates, where the shop has
  // measured it: a program in that offset is then checked point by point against the travel
  // (machine coordinates), not only by its extent.
  bool workOffsetKnown[6] = {false, false, false, false, false, false};
  double workOffsetMm[6][3] = {};
};

const Machine* FindMachine(std::string_view name);
std::vector<std::string> MachineNames();

// The first move that exceeds a limit: kMachineLimit naming the move's index, the axis or word,
// the value and the limit. The program's coordinates are work coordinates (G54..): the travel
// limits the range each axis spans (the work offset places it), not the values. Arcs count at
// their true extremes.
// workOffset 1..6 (G54..G59) with Machine::workOffsetKnown: the program's points plus that zero
// must lie within the travel.
gbuf::Status CheckMachine(const toolpath::Toolpath& tp, const Machine& m, int workOffset = 0);

}  // namespace postproc

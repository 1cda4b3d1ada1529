// The job value: a part and its placement, a stock, tools, operations, a post and a machine —
// everything the runner needs, and nothing else (so a job file says all a run did). `gbcam mill
// PART [flags]` builds one (DefaultMillJob) and runs it through the same file text a job file
// gives (JobToml → ParseJob), so the flags and the job its --print-job writes run identically.
//
// Job files (TOML; every key with its unit, default and range in JobKeys(), the reference the
// README links):
//   [job]         part (path relative to the job file, or builtin:relief), up, scale, fit,
//                 keep_holes, iso, name, pitch, verify_pitch, dialect, machine, tool_library,
//                 chord_tolerance, simplify_tolerance, arc_tolerance, clearance, exact_fn
//   [stock]       margin, above, or box = [x0, y0, z0, x1, y1, z1]
//   [setup]       work_offset (G54..G59), origin (program zero: model, or stock|part - corner |
//                 centre | front-left ... [- top | bottom]), retract, park, coolant, helical_arcs
//   [[operation]] name, strategy, tool, tool_number, feed, plunge_feed, rpm, cl, pitch and the
//                 strategy's keys.
// Every key is checked: an unknown key or a bad value is an error naming the file, line and key.
#pragma once

#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "cam/cl_model.h"
#include "cam/cutter.h"
#include "cam/ops2d.h"
#include "cam/strategies.h"
#include "gbuf/base/status.h"
#include "jobs/part.h"
#include "postproc/machine.h"

namespace jobs {

enum class Strategy { kRaster, kWaterline, kSteepShallow, kRoughing, kRest, kPencil,
                      // 2-D and drilling operations (issue 24; cam/ops2d.h)
                      kFacing, kContour, kPocket, kDrill, kChamfer, kEngrave };
const char* StrategyName(Strategy s);

struct OperationSpec {
  std::string name;
  Strategy strategy = Strategy::kRaster;
  std::string toolText;  // as the file gave it (a spec, a library name or T<N>)
  cam::Cutter tool;      // resolved (reach still auto where the spec left it: the runner fixes it)
  int toolNumber = 1;
  double feed = 1200, plunge = 300, rpm = 12000;
  double stepoverMm = 0.5, stepdownMm = 0.5;
  double stockToLeaveMm = 0, stockToLeaveAxialMm = -1;  // axial −1: same as radial
  double angleDeg = 0;
  bool zigzag = true, climb = true;
  double scallopMm = 0;              // constant scallop target (raster, rest, steep_shallow)
  double steepAngleDeg = 45, overlapMm = 1;
  bool floors = true;                // waterline: clear flat levels
  cam::Entry entry = cam::Entry::kHelix;
  double rampAngleDeg = 3, helixRadiusMm = 0;
  bool toolPlunges = false;
  double restThresholdMm = 0.05;     // rest: material above the part that counts
  bool pencil = true;                // rest: pencil along the creases too
  double pencilKinkDeg = 20;
  double pitchMm = 0;                // > 0: this operation's own CL pitch (else the job's)
  // The CL model (cam/cl_model.h); unset: the best the part supports (exact for meshes and CSG
  // parts, certified for volumes).
  std::optional<cam::ClKind> cl;
  std::string coolant;  // "flood", "mist", "off"; "" : the job's ([setup] coolant)

  // Boundary (issue 24, item 3): where the tool may go. kind "" (none), "silhouette" (the part
  // as seen from above, its holes filled), "heights" (where the part's top lies in
  // [boundaryZLo, boundaryZHi]), "polygon" (boundaryPolygon, XY mm), "holes" (the through holes
  // found in the part); grown by boundaryOffsetMm, held to the tool by containment.
  std::string boundaryKind;
  double boundaryZLo = -1e9, boundaryZHi = 1e9;
  std::vector<std::array<double, 2>> boundaryPolygon;
  double boundaryOffsetMm = 0;
  cam::Containment containment = cam::Containment::kCenter;
  // facing: the face z (NaN: the part's top); contour: the depth z (NaN: the stock's floor);
  // pocket: the deepest level (NaN: the floor); engrave: depth below the part's top (mm).
  double zMm = std::nan("");
  double overlapPct = 40;            // facing: overlap between passes, % of the diameter
  std::string side = "outside";      // contour: around the outside of the silhouette or inside it
  int tabs = 0;                      // contour: tabs per loop on the levels below the tab top
  double tabWidthMm = 4, tabHeightMm = 1;
  double leadRadiusMm = 0;           // contour: lead-in / lead-out arc radius (0: none)
  cam::DrillKind drillCycle = cam::DrillKind::kDrill;
  double peckMm = 1, dwellS = 0.2;
  // drill: below the stock's floor (−1: the tool's point, vee); pocket without z: its deepest
  // level this far below the stock's floor (through holes cut into the spoilboard; −1: 0).
  double breakthroughMm = -1;
  double spotDepthMm = 0.5;          // spot: below the hole's top
  double holeMinMm = -1, holeMaxMm = -1;  // drill: hole diameters it drills (−1: the tool's ± 0.25)
  double chamferWidthMm = 0.5, edgeZMm = std::nan(""), extraDepthMm = 1;  // chamfer
  std::vector<std::array<double, 2>> path;  // engrave: the polyline (XY mm)
};

// Where the program's zero lies and how the machine is set up for it ([setup]).
struct Setup {
  int workOffset = 1;             // 1..6: G54..G59, written by every post that has work offsets
  // Program zero: "model" (the part file's own coordinates), or a point of the stock or the part
  // box: "stock-corner" (= front-left: least X and Y), "stock-centre", "part-back-right", ...,
  // with "-top" (default) or "-bottom" for Z.
  std::string origin = "model";
  double retractMm = 1;           // rapids stop this far above the stock before feeding down
  bool park = true;               // the dialect's end-of-program park (G53 Z up, G28)
  std::string coolant = "off";    // flood, mist or off for every operation that does not say
  // Sampled helices (roughing's helix entries) posted as G2/G3 with Z (jobs/helix_fit.h). Off
  // by default until the whole job suite has been verified with it on.
  bool helicalArcs = false;
};

// The program zero of `origin` in the part's coordinates: a point of the stock box or the part's
// box (x0, y0, z0, x1, y1, z1). Errors: an origin that names no point.
gbuf::Expected<std::array<double, 3>> OriginPoint(const std::string& origin, const std::array<double, 6>& stock,
                                                  const std::array<double, 6>& part);
// "G54".."G59" → 1..6; 0 for anything else.
int ParseWorkOffset(const std::string& s);

struct PartRef {
  std::string path;            // as written in the job (relative to it), or builtin:relief
  std::string up = "z";
  double scale = 1, fitMm = 0;
  bool keepHoles = false;
  double iso = std::nan("");
  gbuf::Placement Placement() const;
};

struct JobSpec {
  std::string path;   // the job file ("" for a job given as text)
  std::string name;
  PartRef partRef;
  Part part;          // loaded by ParseJob
  double pitchMm = 0.2, verifyPitchMm = 0;  // verify 0: the pitch
  std::string dialect = "linuxcnc";
  std::string machineName;                  // as written ("" none)
  std::optional<postproc::Machine> machine;
  std::string toolLibraryPath;              // as written ("" none)
  double chordTolMm = 0.002, simplifyTolMm = 0.002, arcTolMm = 0.005;
  double clearanceMm = 5;
  double exactFn = 96;  // fragments per circle of the mesh the exact CL machines a CSG part on
  // Also measure the deviation along the part's normal (issue 26), beside the vertical one.
  bool deviationNormal = false;
  double stockMarginMm = 2, stockAboveMm = 1;
  std::optional<std::array<double, 6>> stockBox;
  Setup setup;
  std::vector<OperationSpec> ops;
  // The job's own verdict (issue 24, item 4): every flat face of the part at most this much above
  // it after the last operation (plus the largest stock_to_leave of the operations), and every
  // through hole cut through. < 0: not checked.
  double leaveToleranceMm = 0.05;
};

// Reads and checks a job file, loads its part, tool library and machine. `dialectOverride`
// (non-empty) replaces the file's dialect.
gbuf::Expected<JobSpec> LoadJob(const std::string& path, const std::string& dialectOverride = "");
// The same from text; `path` names it in messages and anchors relative paths (its folder).
gbuf::Expected<JobSpec> ParseJob(const std::string& text, const std::string& path,
                                 const std::string& dialectOverride = "");

// The job as a job file: every key explicit (defaults written out), paths as given, so ParseJob
// of the text runs the same job. `relativeTo` (a folder, "" none): where the text will live —
// paths are rewritten relative to it.
std::string JobToml(const JobSpec& job, const std::string& relativeTo = "");

// True when a .toml file is a job (has [job] or [[operation]]), not a CSG part.
bool IsJobFile(const std::string& path);

// One job-file key: its table, name, unit, default and range, for the generated reference.
struct JobKey {
  std::string table, key, unit, def, range, what;
};
const std::vector<JobKey>& JobKeys();

// `gbcam mill PART [flags]`: the job a machinist could run from a full block — z-level roughing
// to a stock to leave, then a raster finish — with the flags' values.
struct MillOptions {
  PartRef part;
  std::string tool = "ball:6";
  std::string toolLibrary;
  double stepoverMm = 0.5, pitchMm = 0.2, stockToLeaveMm = 0;
  double feed = 1200, plunge = 300, rpm = 12000, clearance = 5, stockAbove = 1, stockMargin = 2;
  double chordTol = 0.002, simplifyTol = 0.002, arcTol = 0.005;
  double verifyPitch = 0;
  std::string cl;       // "" : the part's best
  double exactFn = 96;
  bool oneWay = false;
  std::string dialect;  // empty: the machine's, else linuxcnc
  std::string machine;  // built-in name or TOML file; empty: none
  // Roughing before the finish: on by default. Its tool (default: the finishing tool), step-down
  // (default half the tool's diameter), step-over (default 40% of it) and the stock it leaves for
  // the finish (radial and axial, default 0.3 mm).
  bool rough = true;
  std::string roughTool;
  // The finish: raster (passes along X, default), steep_shallow (waterline on faces steeper than
  // 45°, level by level from the top, then a raster on the rest: what a tool whose flutes are
  // shorter than the part is tall can cut without its shank meeting a wall) or waterline. A
  // finishing tool given without flute= gets flutes as long as the stock is tall.
  std::string finish = "raster";
  bool rpmGiven = false;  // else the machine's spindle range is respected
  bool feedGiven = false, plungeGiven = false;  // else within the machine's feed limit
  double roughStepdownMm = 0, roughStepoverMm = 0, roughAllowanceMm = 0.3;
  std::string workOffset = "G54", origin = "model";  // [setup]
};

// The job text `gbcam mill PART [flags]` runs (ParseJob reads it; --print-job writes it).
gbuf::Expected<std::string> MillJobToml(const MillOptions& o, const std::string& relativeTo = "");

// `gbcam demo`: the built-in relief from a block, roughed with a 6 mm flat end mill and
// finished with a 6 mm ball at 0.6 mm step-over.
gbuf::Expected<std::string> DemoJobToml(double pitchMm, const std::string& dialect, const std::string& machine);

}  // namespace jobs

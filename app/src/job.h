// Jobs: a part, a stock, tools, and a list of operations in a TOML file, run one after another
// on the stock the previous one left (issue 5). `gbcam mill JOB.toml --out DIR`.
//
//   [job]        part (path, relative to the job file), pitch, verify_pitch, dialect, machine,
//                tool_library, chord_tolerance, simplify_tolerance, arc_tolerance, clearance,
//                exact_fn, up, scale, fit, iso
//   [stock]      margin (around the part in X and Y), above (top over the part's top), or
//                box = [x0, y0, z0, x1, y1, z1]
//   [[operation]] name, strategy (raster, waterline, steep_shallow, roughing, rest, pencil), tool
//                (a library name, T<N>, or a spec), tool_number, feed, plunge_feed, rpm, and the
//                strategy's keys (see samples/README.md and JobKeysHelp()).
//
// Every key is checked: an unknown key or a bad value is an error naming the file, line and key.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cam/cutter.h"
#include "cam/simulate.h"
#include "cam/strategies.h"
#include "pipeline.h"
#include "postproc/machine.h"

namespace app {

enum class Strategy { kRaster, kWaterline, kSteepShallow, kRoughing, kRest, kPencil };
const char* StrategyName(Strategy s);

struct OperationSpec {
  std::string name;
  Strategy strategy = Strategy::kRaster;
  cam::Cutter tool;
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
  // cl: "certified" (default) conservative depth-buffer CL, never below exact; "sampled" point
  // samples (tighter, may gouge between them: the verification measures it); "exact" exact
  // drop-cutter and exact move checks against the part's mesh (cam::MeshSampler; a CSG part is
  // meshed with exact_fn fragments per circle and the tool held its tessellation bound off it):
  // as safe as certified and as tight as the mesh, at a higher cost.
  enum class Cl { kCertified, kSampled, kExact };
  Cl cl = Cl::kCertified;
};

struct JobSpec {
  std::string path;   // the job file
  std::string name;
  Part part;
  double pitchMm = 0.2, verifyPitchMm = 0;
  std::string dialect = "linuxcnc";
  std::optional<postproc::Machine> machine;
  double chordTolMm = 0.002, simplifyTolMm = 0.002, arcTolMm = 0.005;
  double clearanceMm = 5;
  double exactFn = 96;  // fragments per circle of the mesh "exact" operations machine a CSG part on
  double stockMarginMm = 2, stockAboveMm = 1;
  std::optional<std::array<double, 6>> stockBox;
  std::vector<OperationSpec> ops;
};

// Reads and checks a job file (and loads its part, tool library and machine).
gbuf::Expected<JobSpec> LoadJob(const std::string& path, const std::string& dialectOverride);

// True when a .toml file is a job (has [job] or [[operation]]), not a CSG part.
bool IsJobFile(const std::string& path);

struct OperationOutcome {
  std::string program;  // file
  toolpath::Toolpath toolpath;
  toolpath::ToolpathStats stats;
  cam::CycleTime cycle;
  int64_t programBytes = 0, programLines = 0;
  int64_t unfittedMoves = 0, unfittedBytes = 0;  // the same program without arc fitting
  cam::LinkStats link;
  cam::RasterStats raster;
  cam::WaterlineStats waterline;
  cam::RoughingStats roughing;
  cam::PencilStats pencil;
  int64_t restPixels = 0;            // rest: pixels of the region
  // Rest: where the earlier operations left more than 0.5 mm, what this one left (normal to the
  // surface: vertical × cos slope; and vertical).
  int64_t restThickPixels = 0;
  double restAfterMaxNormalMm = 0, restAfterP99NormalMm = 0, restAfterMaxVerticalMm = 0;
  double removedMm3 = 0;
  cam::DeviationStats deviation;     // after this operation
  std::vector<cam::Collision> collisions;
  std::string deviationPng, stockExr;
  gbuf::Raster<double> deviationMap;  // with keepMaps: machined − part on the verification grid
  double deviationRangeMm = 0;
  double seconds = 0;
  std::vector<std::string> notes;
  bool Failed(double tol) const { return deviation.maxGougeMm < -tol || !collisions.empty(); }
};

struct JobOutcome {
  gbuf::Grid grid, verifyGrid;
  gbuf::Raster<double> part;          // with keepMaps: the part's depth on the verification grid
  gbuf::Raster<double> slope;         // with keepMaps: its slope (degrees) on the verification grid
  double stockTop = 0, floorZ = 0, safeZ = 0;
  double gougeTolMm = 0;
  std::vector<OperationOutcome> ops;
  toolpath::ToolpathStats stats;
  cam::CycleTime cycle;
  std::vector<std::string> warnings;
  Outputs outputs;
  bool clCertified = true;
  bool Failed() const {
    for (const auto& o : ops)
      if (o.Failed(gougeTolMm)) return true;
    return false;
  }
};

// keepMaps: each operation's deviation plane stays in its outcome (tests, rest analysis).
gbuf::Expected<JobOutcome> RunJob(const JobSpec& job, const std::string& outDir, Progress& progress, bool keepMaps = false);

std::string JobReportJson(const JobSpec& job, const JobOutcome& out);

// The job keys, for --help and errors.
const char* JobKeysHelp();

}  // namespace app

// The one runner: every operation of a job, in order, on the stock the previous ones left, each
// verified on an independent grid, returned as values (programs with their line → move →
// operation map, stocks, deviation maps, loads, timings). It writes no file: app/ writes what it
// returns. `gbcam mill PART`, `gbcam mill JOB.toml` and `gbcam demo` all run through it.
//
// Per operation: the CL model of its kind (cam/cl_model.h) for its tool (cutter offset by the
// stock to leave, shank and holder rings, and where the tool reaches deeper than its flutes
// below the stock, the shank and holder kept out of the stock the earlier operations left), its
// CL map on the operation's grid (the exact inverse offset for the exact model), the strategy's
// runs (every chord checked against the model), linking, arc fitting, the post, and the
// simulation of the program on the verification stock (exact sweep; collisions of shank, holder,
// rapids, the floor).
//
// Threads: the kernels run on all cores (oneTBB); the runner itself is sequential.
#pragma once

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cam/cl_model.h"
#include "cam/cycle_time.h"
#include "cam/simulate.h"
#include "cam/strategies.h"
#include "cam/verify.h"
#include "gbuf/base/progress.h"
#include "gbuf/gbuffer.h"
#include "jobs/job.h"
#include "postproc/machine.h"
#include "toolpath/program.h"
#include "toolpath/toolpath.h"

namespace jobs {

// Progress of long work: a stage starting (done = false) or ending (done = true, seconds).
using ProgressFn = std::function<void(const std::string& stage, bool done, double seconds)>;

struct RunOptions {
  ProgressFn progress;   // may be empty
  // Steps, their stages and details, and the cancel flag (gbuf/base/progress.h; not owned, may
  // be null). Cancelled: the run returns ErrorCode::kCancelled naming the operations finished.
  gbuf::Progress* reporter = nullptr;
  bool keepMaps = false;  // each operation's deviation map and stock stay in its result
  // The memory budget, bytes (0: DefaultMemLimitBytes()). A job whose grids would exceed it is
  // refused before it allocates them (CheckMemory: kJobBytesPerPixel per pixel of the CL grid
  // and of the verification grid, the part and the programs on top); the runner does not tile.
  int64_t memLimitBytes = 0;
};

// What a job holds per pixel of its CL grid plus its verification grid: every operation's maps,
// the stock before and after, the deviation and its statistics, the pictures. Measured: peak
// RSS of `gbcam mill` on the bunny (ball:6, stepover 2) at pitch 0.2, 0.14 and 0.1 mm rises
// 204–229 B per added pixel; rounded up. Held whatever the grid (the drawings' views, the thread
// pools, the part): the gearwheel (2 444 triangles) peaks at 662 MB with 0.46 M pixels of grids,
// the bunny (69 451) at 791 MB with as many, so about 560 MB, rounded up.
constexpr int64_t kJobBytesPerPixel = 240;
constexpr int64_t kJobFixedBytes = int64_t{576} << 20;

// What an operation was to achieve and whether it did (the honest verdict: a gouge fails it, and
// so does a collision).
struct Verdict {
  bool passed = true;
  std::vector<std::string> why;  // one line per reason it failed (empty when passed)
};

// Deviation along the part's normal (issue 26): at each compared pixel p of `vertical`
// (machined − part, NaN where not compared), the distance from the machined point (p, stock(p))
// to the part's sampled surface — its samples joined into two triangles per cell, so a plane is
// exact at any slope and a wall is a facet one pitch wide (within pitch / 2) — signed as the
// vertical deviation (negative: a gouge). The nearest surface point lies within |vertical|, so a
// window of that radius is exact against the sampled surface; the window is capped at
// `maxWindowPx` pixels, where the value is an upper bound (counted in `cappedPixels`).
struct NormalDeviationStats {
  bool measured = false;
  int64_t pixels = 0;
  double maxGougeMm = 0;     // most negative, ≤ 0
  double maxLeftoverMm = 0;
  double p95LeftoverMm = 0;
  int64_t cappedPixels = 0;  // upper bounds (the window cap reached)
};

struct OperationResult {
  std::string name, tag;  // tag: "01-rough" (program and picture names)
  Strategy strategy = Strategy::kRaster;
  cam::Cutter tool;       // as run (reach fixed for the stock)
  int toolNumber = 1;
  cam::ClKind clKind = cam::ClKind::kExact;
  cam::ClBound clBound;
  double pitchMm = 0;
  toolpath::Toolpath toolpath;
  toolpath::Program program;  // in the job's dialect
  std::string programText;
  toolpath::ToolpathStats stats;
  cam::CycleTime cycle;
  int64_t unfittedMoves = 0, unfittedBytes = 0;  // the same program without arc fitting
  cam::LinkStats link;
  cam::RasterStats raster;
  cam::WaterlineStats waterline;
  cam::RoughingStats roughing;
  cam::PencilStats pencil;
  int64_t restPixels = 0;
  int64_t restThickPixels = 0;
  double restAfterMaxNormalMm = 0, restAfterP99NormalMm = 0, restAfterMaxVerticalMm = 0;
  double removedMm3 = 0;
  cam::DeviationStats deviation;  // after this operation
  // The flat faces the operation claims to finish (roughing: to its axial allowance): where
  // the part is level, the tool stands on it (its CL there is the face plus the allowance,
  // within the model's bound) and the flat is at least 1 mm across. The most material left
  // there, against what the operation allows: the allowance, the cusp of its step-over on a
  // flat (rings: of twice it, for the corners of the offsets), the chord, simplification and
  // arc tolerances and the CL bound. flatPixels = 0: the
  // operation claims no flat (a waterline without floors, rest, pencil, a cutter with no
  // closed-form cusp).
  int64_t flatPixels = 0;
  double flatMaxLeftoverMm = 0, flatAllowedMm = 0;
  double flatX = 0, flatY = 0;  // where the most is left
  std::vector<cam::Collision> collisions;
  std::vector<cam::MoveLoad> loads;  // per move of `toolpath`
  double deviationRangeMm = 0;       // ± range of the deviation picture's colours
  // With JobSpec::deviationNormal: the deviation along the part's normal (NormalDeviation).
  NormalDeviationStats normal;
  gbuf::Raster<double> deviationMap;  // machined − part on the verification grid (keepMaps)
  gbuf::Raster<double> stockAfter;    // the verification stock after this operation (keepMaps)
  Verdict verdict;
  std::vector<std::pair<std::string, double>> timings;  // stage -> seconds
  std::vector<std::string> notes;
  bool noCut = false;  // rest or pencil found nothing to do: no program
  // What a 2-D operation claims beyond flats (issue 24): contour, the band around the part down
  // to its depth (tabs left out); drill, the holes it drilled cut through; chamfer, the chamfer
  // faces; engrave, the groove's bottom. claimPixels = 0: no such claim.
  std::string claimWhat;
  int64_t claimPixels = 0;
  double claimMaxLeftoverMm = 0, claimAllowedMm = 0, claimX = 0, claimY = 0;
  std::vector<cam::Hole> holes;              // drill: the holes it drilled
  std::vector<Eigen::Vector2d> tabCentres;   // contour: where its tabs stand
};

struct JobResult {
  gbuf::Grid grid, verifyGrid;
  gbuf::GBuffer gbuffer;            // the part's G-buffer on `grid` (pictures, gbuffer.exr)
  gbuf::RenderStats render;
  gbuf::Raster<double> partDepth;   // the part on the verification grid
  gbuf::Raster<double> slope;       // its slope, degrees from horizontal (keepMaps)
  gbuf::Raster<double> stock;       // the verification stock after every operation
  gbuf::Raster<double> deviation;   // machined − part after every operation
  gbuf::Raster<double> deviationNormal;  // with JobSpec::deviationNormal: along the normal, after every operation
  double stockTop = 0, floorZ = 0, safeZ = 0;
  // Program zero in the part's coordinates ([setup] origin): the programs' coordinates are the
  // part's minus this; everything else here stays in the part's.
  std::array<double, 3> originMm{0, 0, 0};
  double gougeTolMm = 0;
  double deviationRangeMm = 0;
  std::vector<OperationResult> ops;
  toolpath::Toolpath toolpath;      // every operation, each move with its operation
  toolpath::Program program;
  std::string programText;
  toolpath::ToolpathStats stats;
  cam::CycleTime cycle;
  // CL of the last operation's model against exact drop-cutter on the part's mesh at random
  // points (only where the part has triangles).
  int oracleSamples = 0;
  double clAboveMaxMm = 0, clAboveP99Mm = 0, clBelowMaxMm = 0, clBelowP99Mm = 0;
  std::vector<std::string> warnings;
  std::vector<std::pair<std::string, double>> timings;
  // The job's own verdict (JobSpec::leaveToleranceMm): the through holes of the part (found on
  // the verification grid) all cut through, and every flat face that some operation's tool
  // could stand on left within what that operation allows plus the tolerance.
  std::vector<cam::Hole> holes;
  // Every through hole of the part, round or not (found on the verification grid: regions of
  // no-part pixels the part encloses, at least 3 pixels across), and whether the job cut it
  // through: at most leave_tolerance (0.05 mm when not checked) of material above the stock's
  // floor, a pixel and a half in from its rim. A hole not cut says why: no tool of the job fits
  // it (cam::ToolFitsHole at the job's pitch against every cutting tool; a drill fits a hole
  // down to its diameter − 0.25); or what is left lies only where the hole is narrower than the
  // smallest tool (a keyway, a sharp corner: no disc of its radius inside the hole reaches it);
  // or the job has a tool that fits but no operation cut it.
  struct ThroughHole {
    cam::HoleRegion region;
    double leftMm = 0, leftX = 0, leftY = 0;  // the most material left above the floor, and where
    double leftAreaMm2 = 0;                   // of the hole, where more than the tolerance is left
    bool cut = false;
    bool toolFits = false;
    bool narrowOnly = false;  // not cut, and only where no tool of the job reaches
    std::string why;          // empty when cut
  };
  std::vector<ThroughHole> throughHoles;
  Verdict verdict;
  int64_t flatPixels = 0;
  double flatMaxExcessMm = 0;  // the most any flat pixel stands above what it is allowed
  bool Failed() const {
    if (!verdict.passed) return true;
    for (const auto& o : ops)
      if (!o.verdict.passed) return true;
    return false;
  }
};

gbuf::Raster<double> NormalDeviation(const gbuf::Raster<double>& vertical, const gbuf::Raster<double>& stock,
                                     const gbuf::Raster<double>& part, int maxWindowPx, NormalDeviationStats* stats);

// Runs every operation. Bad parameters and impossible operations are errors (the operation
// named); a verification that finds a gouge or a collision is a result with a failed verdict.
gbuf::Expected<JobResult> RunJob(const JobSpec& job, const RunOptions& opt = {});

// The planner model of a machine profile (cam does not see postproc::Machine).
cam::Kinematics KinematicsOf(const postproc::Machine& m);

// program.ngc (LinuxCNC), program.gcode (Marlin), program.nc (the others).
std::string ProgramFileName(const std::string& dialect);

}  // namespace jobs

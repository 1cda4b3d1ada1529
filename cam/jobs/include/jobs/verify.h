// gbcam verify: any G-code program (ours or foreign, through the strict reader) simulated on a
// stock, compared with the part, timed by the machine's planner model, and optionally
// rescheduled for a target tool load — the rescheduled program written as G-code, read back and
// verified the same way.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cam/cycle_time.h"
#include "cam/feed_control.h"
#include "cam/simulate.h"
#include "gbuf/image_ops.h"
#include "gbuf/raster.h"
#include "jobs/part.h"
#include "jobs/runner.h"
#include "jobs/tool_library.h"
#include "postproc/dialect.h"
#include "postproc/machine.h"

namespace jobs {

struct StockSpec {
  enum class Kind { kBox, kMesh, kSaved };
  Kind kind = Kind::kBox;
  double box[6] = {};    // x0 y0 z0 x1 y1 z1
  std::string path;      // mesh or saved stock (EXR written by verify or mill)
  std::string text;      // as given, for reports
};

// Parses box:X0,Y0,Z0,X1,Y1,Z1, a mesh file (.stl .obj .off .ply) or a saved stock (.exr).
gbuf::Expected<StockSpec> ParseStockSpec(const std::string& s);

// Parses one --tool value: SPEC (every tool the table does not list) or N=SPEC (tool N).
gbuf::Status AddToolArg(const std::string& arg, cam::ToolTable& tools, const ToolLibrary* library = nullptr);

struct VerifyJob {
  std::string programPath;
  std::string from = "linuxcnc";
  std::optional<Part> part;
  StockSpec stock;
  std::optional<double> stockFloorZ;
  cam::ToolTable tools;
  double pitchMm = 0;  // 0: the saved stock's pitch (required otherwise)
  double gougeTolMm = 0.01;
  double arcChordTolMm = 0.001;
  postproc::Machine machine;
  std::string dialect;  // of the rescheduled program: empty → the machine's
  std::optional<cam::FeedControlOptions> feedControl;
  std::optional<toolpath::Point3> start;  // in the program's coordinates
  // Where the program's zero lies on the part: "model" (the program's coordinates are the
  // part's, the default), "X,Y,Z" (mm, in the part's coordinates after its placement), or an
  // origin as [setup] names it (stock-corner, part-centre-bottom, …: ProgramZero). The program is
  // read in its own coordinates and moved by that point before it is simulated, so a program
  // posted with its zero on the stock's corner (a G54 set by probing) is verified on the part
  // and stock as they are. The machine's travel is checked in the program's coordinates.
  std::string origin = "model";
  // Memory budget, bytes (0: none). A verification whose grids exceed it runs in strips of whole
  // rows, each with a halo of the largest tool radius (what the scallop mask looks at), and writes
  // the machined stock and the deviation to `stockExrPath` and `deviationExrPath` a strip at a
  // time (both required then; VerifyOutcome::machined and ::deviation stay empty). Feed control
  // needs the stock in one piece and is refused beyond the budget.
  int64_t memLimitBytes = 0;
  std::string stockExrPath, deviationExrPath;
};

// What a verification holds, bytes: in one piece (per pixel of the grid: the stock before and
// after, the part's G-buffer while rendered, the owner, the deviation and its statistics, the
// scallop mask and its distance transform, the pictures; measured on the bunny at 0.05 mm:
// 126 B a pixel with the program, rounded down for the program's share), and in strips (per pixel
// of a strip with its halo, and 8 B a compared pixel of the whole grid for each exact 95th
// percentile kept: the program's, the scallop's and each operation's).
constexpr int64_t kVerifyBytesPerPixel = 112;
constexpr int64_t kVerifyStripBytesPerPixel = 104;
constexpr int64_t kVerifyFixedBytes = int64_t{64} << 20;

// VerifyJob::origin as a point in the part's coordinates. "stock-…" needs a box stock (its
// corners), "part-…" a part. Errors name the value and what it needs.
gbuf::Expected<toolpath::Point3> ProgramZero(const VerifyJob& job);

// One program, verified.
struct VerifyRun {
  std::string path;
  int workOffset = 0;  // the G54..G59 the program chose, 1..6 (0: none)
  toolpath::Toolpath toolpath;
  int lines = 0;
  std::vector<std::string> warnings;
  cam::SimResult sim;
  bool hasPart = false;
  cam::DeviationStats deviation;
  cam::DeviationStats scallop;  // the same, over the pixels the program cut
  std::vector<cam::Gouge> gouges;
  cam::CycleTime time;
  std::optional<cam::Adherence> adherence, adherenceFine;  // with feed control
  bool Failed() const { return deviation.gougePixels > 0 || !sim.collisions.empty(); }
};

struct VerifyOutcome {
  gbuf::Grid grid;
  toolpath::Point3 programZeroMm;  // ProgramZero(job): the toolpaths below are moved by it
  double floorZ = 0;
  double stockVolumeMm3 = 0;
  int64_t stockBelowPartPixels = 0;  // the stock already lacks material the part needs
  int64_t partOutsideStockPixels = 0;
  VerifyRun program;
  std::optional<VerifyRun> rescheduled;
  cam::FeedControlResult feedControl;
  double deviationRangeMm = 0;
  std::string machineCheck;  // the first move beyond the machine's travel or limits; empty: none
  std::vector<std::pair<std::string, double>> timings;
  // How it ran: 1 strip (in one piece), or strips of `stripRows` rows with `haloRows` either side.
  int strips = 1, stripRows = 0, haloRows = 0;
  int64_t budgetBytes = 0, estimatedBytes = 0;  // the budget and what the run was estimated to hold
  // What app/ writes: the machined stock and the deviation (with a part), the rescheduled program
  // (with feed control) as text and its file name, the loads table and plot.
  gbuf::Raster<double> machined, deviation;
  // In strips (machined and deviation empty): the pictures, made a strip at a time — machined.png's
  // shaded stock, and deviation.png's colours (range deviationRangeMm) before its legend.
  gbuf::Raster<gbuf::Rgb8> machinedPicture, deviationPicture;
  std::string rescheduledName, rescheduledText;
  std::string loadsCsv, loadSvg;
};

// The deviation pictures' scale (issue 26): leftover linear to `rangeMm`, gouges beyond the
// tolerance on their own logarithmic scale to the deepest, the true extremes for the legend.
gbuf::DeviationScale HonestScale(double rangeMm, double gougeTolMm, const cam::DeviationStats& d);

// Reads the program (the strict reader, as `from` reads it), simulates it on the stock, compares
// with the part, plans its time, and with feed control writes the rescheduled program as text,
// reads that back and verifies it the same way. Writes no file.
gbuf::Expected<VerifyOutcome> RunVerify(const VerifyJob& job, const ProgressFn& progress = {});

}  // namespace jobs

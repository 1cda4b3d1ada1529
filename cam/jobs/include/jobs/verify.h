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
  std::optional<toolpath::Point3> start;
};

// One program, verified.
struct VerifyRun {
  std::string path;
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
  // What app/ writes: the machined stock and the deviation (with a part), the rescheduled program
  // (with feed control) as text and its file name, the loads table and plot.
  gbuf::Raster<double> machined, deviation;
  std::string rescheduledName, rescheduledText;
  std::string loadsCsv, loadSvg;
};

// Reads the program (the strict reader, as `from` reads it), simulates it on the stock, compares
// with the part, plans its time, and with feed control writes the rescheduled program as text,
// reads that back and verifies it the same way. Writes no file.
gbuf::Expected<VerifyOutcome> RunVerify(const VerifyJob& job, const ProgressFn& progress = {});

}  // namespace jobs

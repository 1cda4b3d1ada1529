// The subcommands of gbcam, behind the command-line parser (main.cpp). Each returns the process
// exit status: 0 success, 1 bad input or failure (message on stderr, one line).
#pragma once

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "gbuf/mesh.h"

namespace app {

struct GridArg {
  bool given = false;
  double x0 = 0, y0 = 0;
  int nx = 0, ny = 0;
};

// Parses "X0,Y0,NX,NY"; returns an error message or "".
std::string ParseGridArg(const std::string& s, GridArg& out);

struct PartArgs {
  std::string path;
  std::string up = "z";
  double scale = 1;
  double fitMm = 0;
  bool keepHoles = false;  // machine an open mesh as it is (default: holes capped)
  double iso = std::nan("");  // volumes: solid where samples >= iso (NaN: halfway between min and max)
  gbuf::Placement Placement() const;
};

struct GbufferArgs {
  PartArgs part;
  double pitchMm = 0;
  GridArg grid;
  std::string out;
};
int RunGbuffer(const GbufferArgs& a);

struct ClArgs {
  PartArgs part;
  std::string tool;
  double pitchMm = 0;
  std::optional<double> depthPitchMm;  // unset: same as pitch
  GridArg grid;
  std::optional<double> floorZ;
  std::string cl;           // exact | certified | sampled; empty: the part's best
  bool oracle = false;      // exact by per-point drop-cutter (the reference)
  double exactFn = 96;
  std::string toolLibrary;  // TOML file; --tool may then name a tool or T<N>
  std::string out, csv, interval;
  std::string memLimit;     // --mem-limit SIZE; empty: jobs::DefaultMemLimitBytes()
  std::string tile, tiles;  // --tile I,J --tiles NX,NY: one tile job
};
int RunCl(const ClArgs& a);
}  // namespace app
namespace jobs { struct ClMapRequest; }
namespace cam { class Cutter; }
namespace app {
// The map in tiles when the budget asks for it or a tile job is given: the exit status, or −1
// when the map goes in one piece (RunCl's own path; the budget allows it).
int RunClTiles(const ClArgs& a, const jobs::ClMapRequest& rq, const cam::Cutter& tool);

// gbcam cl-merge: tile jobs' outputs into the whole map (app/src/cl_tiles.cpp).
struct ClMergeArgs {
  std::vector<std::string> tiles;
  std::string out;
};
int RunClMerge(const ClMergeArgs& a);

struct MillArgs {
  PartArgs part;
  std::string tool = "ball:6";
  std::string toolLibrary;
  double stepoverMm = 0.5, pitchMm = 0.2, stockToLeaveMm = 0;
  double feed = 1200, plunge = 300, rpm = 12000, clearance = 5, stockAbove = 1, stockMargin = 2;
  double chordTol = 0.002, simplifyTol = 0.002, arcTol = 0.005;
  double verifyPitch = 0;
  std::string clMode;  // empty: the part's best
  double exactFn = 96;
  bool oneWay = false;
  bool noRough = false;
  std::string finish = "raster";
  std::string roughTool;
  double roughStepdown = 0, roughStepover = 0, roughAllowance = 0.3;
  std::string workOffset = "G54", origin = "model";  // the job's [setup]
  std::string dialect;  // empty: the machine's, else linuxcnc
  std::string machine;  // built-in name or TOML file; empty: no limits
  std::string out;
  std::string printJob;  // write the job file instead of running it ("-": stdout)
  std::string memLimit;  // --mem-limit SIZE; empty: jobs::DefaultMemLimitBytes()
  std::vector<std::string> given;  // the options given on the command line (a job file takes none)
};
int RunMill(const MillArgs& a);

struct DemoArgs {
  std::string out = "gbcam-demo";
  std::string dialect;
  std::string machine;
  double pitchMm = 0.1;
};
int RunDemo(const DemoArgs& a);

struct PostArgs {
  std::string program;
  std::string from = "linuxcnc";  // dialect the program was written for (word meanings)
  std::string dialect;            // dialect to write; empty: the machine's, else linuxcnc
  std::string machine;
  std::string out;
  bool inch = false;
};
int RunPost(const PostArgs& a);

struct VerifyArgs {
  std::string program;
  std::string from = "linuxcnc";
  PartArgs part;                     // path optional: without a part, no deviation
  std::string stock;
  std::optional<double> stockFloor;
  std::vector<std::string> tools;    // SPEC or N=SPEC (SPEC may name a library tool)
  std::string toolLibrary;           // TOML file: serves every T number it holds
  double pitchMm = 0;
  double gougeTol = 0.01;
  std::string machine, dialect;
  std::string feedControl;           // mrr=V or chip=F
  std::optional<double> minFeed, maxFeed, airFeed;
  double pieceMm = 1.0;
  std::string start;                 // X,Y,Z
  std::string origin = "model";      // --origin: model, X,Y,Z or a [setup] origin name
  std::string memLimit;              // --mem-limit SIZE; empty: jobs::DefaultMemLimitBytes()
  std::string out;
};
int RunVerify(const VerifyArgs& a);

int RunInfo(const PartArgs& a);

// gbcam phantom: the synthetic skull-like volume, written as NRRD.
struct PhantomArgs {
  std::string out;
  int samples = 128;
  double sizeMm = 80;
  bool raw = false;
};
int RunPhantom(const PhantomArgs& a);

// gbcam tessellate: a CSG part (or any part with triangles) to a closed STL with CGAL.
struct TessellateArgs {
  PartArgs part;
  std::string out;
  double fn = 0;
};
int RunTessellate(const TessellateArgs& a);
// gbcam errors: the error codes and the exit statuses (stable numbers, for scripts).
struct ExitCode {
  int status;
  const char* name;
  const char* meaning;
};
const std::vector<ExitCode>& ExitCodes();
int RunErrors();

// "gbcam: <message>" on stderr; returns 1.
int Fail(const std::string& message);

// The same for a status (file:line:col and code); a status of ErrorCode::kCancelled after a
// Ctrl-C (progress.h CancelFlag) ends the process as the signal does, naming what finished.
int FailWith(const gbuf::Status& s);

// The first failure a command reported, for --json (message; code name and number when a
// status gave it).
struct LastFailure {
  std::string message, code;
  int number = 0;
};
LastFailure& LastFailureRecord();

}  // namespace app

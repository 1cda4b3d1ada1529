// The subcommands of gbcam, behind the command-line parser (main.cpp). Each returns the process
// exit status: 0 success, 1 bad input or failure (message on stderr, one line).
#pragma once

#include <cmath>
#include <optional>
#include <string>
#include <vector>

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
  std::string method = "fast";
  std::string toolLibrary;  // TOML file; --tool may then name a tool or T<N>
  std::string out, csv, interval;
};
int RunCl(const ClArgs& a);

struct MillArgs {
  PartArgs part;
  std::string tool = "ball:6";
  std::string toolLibrary;
  double stepoverMm = 0.5, pitchMm = 0.2, stockToLeaveMm = 0;
  double feed = 1200, plunge = 300, rpm = 12000, clearance = 5, stockAbove = 1;
  double chordTol = 0.002, simplifyTol = 0.002;
  double verifyPitch = 0;
  std::string clMode = "certified";
  double exactFn = 96;
  bool oneWay = false;
  std::string dialect;  // empty: the machine's, else linuxcnc
  std::string machine;  // built-in name or TOML file; empty: no limits
  std::string out;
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
int RunErrors();

// gbcam preview: a picture of a part (or a job's part) from any view; --style picks the
// renderer (npr: line drawings of profile, crease, boundary, contour and hatch lines).
struct PreviewArgs {
  PartArgs part;                 // a part file or a JOB.toml
  std::string style = "npr";
  std::string view = "iso";      // top, front, side, iso, camera:EX,EY,EZ,TX,TY,TZ[,FOV]
  double fovDeg = 0;             // named views: 0 orthographic, else perspective
  std::string lines = "profile,crease,boundary";
  std::string fill = "toon";     // toon, white, tone
  int widthPx = 1200, heightPx = 0;
  double creaseDeg = 30;
  double contourMm = 0;          // 0: automatic
  double hatchPx = 3.5;
  std::string program;           // G-code drawn over the part
  std::vector<std::string> lineStyles;  // KIND=WIDTH[:RRGGBB[:OPACITY]]
  std::string out;               // FILE.png or FILE.svg
};
int RunPreview(const PreviewArgs& a);

// "gbcam: <message>" on stderr; returns 1.
int Fail(const std::string& message);

}  // namespace app

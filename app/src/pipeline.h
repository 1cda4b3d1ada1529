// The chains behind the gbcam subcommands, as library calls (the CLI parses, these compute and
// write). Every output goes through a temporary file and a rename.
#pragma once

#include <chrono>
#include <functional>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cam/cutter.h"
#include "cam/cycle_time.h"
#include "cam/inverse_offset.h"
#include "cam/raster_finish.h"
#include "cam/verify.h"
#include "gbuf/csg.h"
#include "gbuf/gbuffer.h"
#include "gbuf/mesh.h"
#include "gbuf/volume.h"
#include "gbuf/mesh_io.h"
#include "postproc/machine.h"

namespace app {

// Stage lines on stderr ("[gbcam] rendering G-buffer ... 0.12 s") when it is a terminal or when
// forced; silent otherwise so scripts read clean stdout.
class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled) {}
  static Progress ForTerminal();
  void Stage(const std::string& what);
  void Done(double seconds);
  bool enabled() const { return enabled_; }

 private:
  bool enabled_;
};

class Stopwatch {
 public:
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

 private:
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
};

// Runs one stage: progress line, timing entry in `out.timings`.
template <class Out, class F>
auto Timed(Out& out, Progress& pr, const std::string& key, const std::string& what, F&& f) {
  pr.Stage(what);
  Stopwatch sw;
  auto r = f();
  const double s = sw.Seconds();
  pr.Done(s);
  out.timings.emplace_back(key, s);
  return r;
}

// What a part is made of: a mesh, a CSG tree (rendered directly, exact primitives) or a volume
// (iso-surface of a scalar grid). Only meshes have triangles (mesh is empty otherwise).
enum class PartKind { kMesh, kCsg, kVolume };

struct Part {
  std::string source;  // file path or "built-in demo relief"
  std::string format;
  PartKind kind = PartKind::kMesh;
  std::shared_ptr<const gbuf::CsgTree> csg;      // kCsg
  std::shared_ptr<const gbuf::Volume> volume;    // kVolume
  gbuf::Mesh mesh;          // what is machined (holes capped unless kept)
  gbuf::MeshStats stats;    // of `mesh`
  gbuf::MeshStats asRead;   // of the file as read
  int holesCapped = 0;
  std::vector<std::string> warnings;
};

// The mesh the exact CL runs on: a mesh part's own, or a CSG part meshed by CGAL at fn fragments
// per circle (circles with an explicit polygonal $fn kept as they are), and δ, how far it may
// stray from the part (gbuf::CsgTessellationBound; 0 for a mesh part). A volume has none.
struct ExactMesh {
  gbuf::Mesh owned;
  const gbuf::Mesh* mesh = nullptr;
  double delta = 0;
};
gbuf::Status MakeExactMesh(const Part& part, double fn, ExactMesh& out);

// The tool as the CL model sees it: the cutting profile, lifted by `lift`, and the shank and
// holder as flat rings lifted by their heights (less ringDrop) where they are wider than below.
// make(profile, ring) gives the model of one part.
using SamplerFactory = std::function<std::unique_ptr<cam::ClSampler>(const cam::Profile&, bool ring)>;
struct ToolModel {
  std::vector<std::unique_ptr<cam::ClSampler>> owned;
  std::unique_ptr<cam::MaxSampler> all;
  const cam::ClSampler& sampler() const { return *all; }
};
ToolModel MakeToolModel(const cam::Cutter& tool, const cam::Profile& cut, double lift, double ringDrop,
                        const SamplerFactory& make);
// Parts on a depth plane (certified: the conservative plane, each part widened by delta > 0).
// The depth must outlive the samplers.
SamplerFactory DepthSamplers(const gbuf::Raster<double>& depth, double delta, double floorZ);
// Parts on the exact mesh, held its tessellation bound δ off it: the cutter by a sphere of δ, the
// rings by a disc of δ (MakeToolModel's ringDrop = δ lifts them by it). The mesh must outlive them.
SamplerFactory ExactSamplers(const ExactMesh& em, double floorZ);

// Reads and places a part by its extension: .csg (OpenSCAD) or .toml (CSG), .nrrd/.nhdr
// (volume, solid where the samples are ≥ iso; NaN iso: halfway between the smallest and largest
// sample), anything else a mesh. An open mesh's holes are capped (gbuf::CapHoles) unless
// capHoles is false, with a warning either way. For CSG and volume parts stats.bounds holds the
// solid's bounds and the triangle counts are 0.
gbuf::Expected<Part> LoadPart(const std::string& path, const gbuf::Placement& placement,
                              bool capHoles = true, double iso = std::nan(""));

// The part's G-buffer on `grid`: the mesh rasterizer, the direct CSG renderer or the volume ray
// marcher. `conservative` adds the conservative max plane (depthHi) where the part has one
// (meshes, volumes, CSG trees without polyhedra); false is returned where it has none.
bool RenderPartInto(const Part& part, const gbuf::Grid& grid, gbuf::GBuffer& out,
                    gbuf::RenderStats* stats, bool conservative);
gbuf::GBuffer RenderPart(const Part& part, const gbuf::Grid& grid, gbuf::RenderStats* stats = nullptr);
bool HasConservativePlane(const Part& part);
Part MakePart(gbuf::Mesh mesh, std::string source);

// How CL heights are computed from the G-buffer.
enum class ClMode {
  kCertified,  // conservative max plane + widened tool: never below exact drop-cutter (default)
  kSampled,    // point samples only: faster, tighter, errs toward a gouge between samples
  kExact,      // exact drop-cutter and move checks against the part's mesh (cam::MeshSampler)
};


struct MillJob {
  Part part;
  cam::Cutter tool;
  double pitchMm = 0.2;          // G-buffer and CL sampling pitch
  double verifyPitchMm = 0;      // verification grid pitch; 0: the pitch (its centres offset from the CL grid's)
  ClMode clMode = ClMode::kCertified;
  double exactFn = 96;           // kExact on a CSG part: fragments per circle of its mesh
  double stepoverMm = 0.5;
  double stockToLeaveMm = 0;
  double feedMmPerMin = 1200, plungeMmPerMin = 300, spindleRpm = 12000;
  double clearanceMm = 5;        // safe Z above the stock top
  double stockAboveMm = 1;       // box stock top above the part's top
  double chordTolMm = 0.002, simplifyTolMm = 0.002;
  bool zigzag = true;
  std::string dialect = "linuxcnc";
  std::optional<postproc::Machine> machine;  // refuse programs that leave it
  std::string outDir;
  int oracleSamples = 400;       // exact drop-cutter checks of the CL sampling error
};

struct Outputs {
  std::map<std::string, std::string> files;  // role -> path
};

struct MillOutcome {
  toolpath::Toolpath toolpath;  // the path the program was written from
  gbuf::Grid grid;
  gbuf::Grid verifyGrid;
  gbuf::RenderStats render;
  cam::RasterFinishReport raster;
  toolpath::ToolpathStats stats;
  cam::CycleTime cycle;  // the machine's planner model (generic without --machine)
  int64_t programLines = 0;
  int64_t programBytes = 0;
  cam::SweepStats sweep;
  cam::DeviationStats deviation;
  double gougeTolMm = 0;
  double deviationRangeMm = 0;  // ± range of the deviation picture's colour map
  // CL against exact drop-cutter on the mesh at random points: how far above, how far below.
  int oracleSamples = 0;
  double clAboveMaxMm = 0, clAboveP99Mm = 0, clBelowMaxMm = 0, clBelowP99Mm = 0;
  bool clCertified = true;  // false: point-sampled CL (asked for, or a CSG part)
  std::string clModeName = "certified";  // certified, sampled or exact
  std::vector<std::string> warnings;
  bool VerificationFailed() const { return deviation.gougePixels > 0 || !sweep.rapidsIntoStock.empty(); }
  std::vector<std::pair<std::string, double>> timings;
  Outputs outputs;
};

// The planner model of a machine profile (cam does not see postproc::Machine).
cam::Kinematics KinematicsOf(const postproc::Machine& m);

// Creates the output folder (and its parents), or says why it cannot.
gbuf::Status EnsureDir(const std::string& dir);

// program.ngc (LinuxCNC), program.gcode (Marlin), program.nc (the others).
std::string ProgramFileName(const std::string& dialect);

// Checks the job's parameters (not its part): positive pitch, step-over within the tool, etc.
gbuf::Status ValidateMillJob(const MillJob& job);

gbuf::Expected<MillOutcome> RunMill(const MillJob& job, Progress& progress);

const char* PartKindName(PartKind k);  // "mesh", "csg", "volume"

// report.json of a mill run (see README for the fields scripts rely on).
std::string MillReportJson(const MillJob& job, const MillOutcome& out);

}  // namespace app

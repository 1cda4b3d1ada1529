// Jobs: parsing (toml++) and running the operations on a shared stock (job.h).
#include "job.h"

#include "toml_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>

#include "cam/inverse_offset.h"
#include "cam/mesh_sampler.h"
#include "gbuf/csg.h"
#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "gbuf/image_io.h"
#include "gbuf/image_ops.h"
#include "gbuf/rasterize.h"
#include "demo_part.h"
#include "drawings_glue.h"
#include "machine_file.h"
#include "postproc/dialect.h"
#include "postproc/gcode_writer.h"
#include "tool_library.h"

namespace app {

using gbuf::ErrorCode;
using gbuf::SourceLoc;
using gbuf::Status;

const char* StrategyName(Strategy s) {
  switch (s) {
    case Strategy::kRaster: return "raster";
    case Strategy::kWaterline: return "waterline";
    case Strategy::kSteepShallow: return "steep_shallow";
    case Strategy::kRoughing: return "roughing";
    case Strategy::kRest: return "rest";
    case Strategy::kPencil: return "pencil";
  }
  return "?";
}

const char* JobKeysHelp() {
  return "[job] part pitch verify_pitch dialect machine tool_library chord_tolerance simplify_tolerance arc_tolerance clearance exact_fn up scale fit iso; "
         "[stock] margin above box; [[operation]] name strategy tool tool_number feed plunge_feed rpm stepover stepdown "
         "stock_to_leave stock_to_leave_axial angle pattern(zigzag|oneway) direction(climb|conventional) scallop steep_angle overlap "
         "floors entry(helix|ramp|plunge) ramp_angle helix_radius plunge threshold pencil pencil_kink pitch cl(certified|sampled|exact)";
}

namespace {

SourceLoc At(const std::string& path, const toml::node& n) {
  return SourceLoc{path, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
}

// Typed reads with errors naming the key and its line.
struct Reader {
  const std::string& path;
  Status Num(const toml::node& v, const std::string& key, double& out, double lo, double hi) const {
    std::optional<double> d = v.value<double>();
    if (!d || !std::isfinite(*d) || *d < lo || *d > hi)
      return Status(ErrorCode::kInvalidArgument,
                    "'" + key + "' must be a number in [" + gbuf::FormatFixed(lo, 4) + ", " + gbuf::FormatFixed(hi, 4) + "]", At(path, v));
    out = *d;
    return {};
  }
  Status Str(const toml::node& v, const std::string& key, std::string& out) const {
    std::optional<std::string> s = v.value<std::string>();
    if (!s || s->empty()) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be a non-empty string", At(path, v));
    out = *s;
    return {};
  }
  Status Bool(const toml::node& v, const std::string& key, bool& out) const {
    std::optional<bool> b = v.value<bool>();
    if (!b) return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be true or false", At(path, v));
    out = *b;
    return {};
  }
  Status Choice(const toml::node& v, const std::string& key, std::string& out, std::initializer_list<const char*> options) const {
    GBUF_RETURN_IF_ERROR(Str(v, key, out));
    std::string list;
    for (const char* o : options) {
      if (out == o) return {};
      list += std::string(list.empty() ? "" : ", ") + o;
    }
    return Status(ErrorCode::kInvalidArgument, "'" + key + "' must be one of " + list + ", got '" + out + "'", At(path, v));
  }
};

std::string Resolve(const std::string& jobPath, const std::string& p) {
  const std::filesystem::path q(p);
  if (q.is_absolute()) return p;
  return (std::filesystem::path(jobPath).parent_path() / q).lexically_normal().string();
}

}  // namespace

bool IsJobFile(const std::string& path) {
  auto t = ReadTomlFile(path);
  return t && (t->contains("job") || t->contains("operation"));
}

gbuf::Expected<JobSpec> LoadJob(const std::string& path, const std::string& dialectOverride) {
  auto parsed = ReadTomlFile(path);
  if (!parsed) return parsed.status();
  const toml::table& t = *parsed;
  const Reader rd{path};
  JobSpec job;
  job.path = path;
  job.name = std::filesystem::path(path).parent_path().filename().string();
  for (auto&& [k, v] : t)
    if (k.str() != "job" && k.str() != "stock" && k.str() != "operation")
      return Status(ErrorCode::kInvalidArgument, "unknown key '" + std::string(k.str()) + "' (a job has [job], [stock] and [[operation]])", At(path, v));
  const toml::table* jt = t["job"].as_table();
  if (!jt) return Status(ErrorCode::kInvalidArgument, "no [job] table", SourceLoc{path, 1, 1});
  std::string partPath, machine, library, dialect, up = "z";
  gbuf::Placement placement;
  double iso = std::nan("");
  for (auto&& [k, v] : *jt) {
    const std::string key(k.str());
    Status st_;
    if (key == "part") { st_ = rd.Str(v, key, partPath); }
    else if (key == "name") { st_ = rd.Str(v, key, job.name); }
    else if (key == "pitch") { st_ = rd.Num(v, key, job.pitchMm, 0.005, 10); }
    else if (key == "verify_pitch") { st_ = rd.Num(v, key, job.verifyPitchMm, 0.005, 10); }
    else if (key == "dialect") { st_ = rd.Str(v, key, dialect); }
    else if (key == "machine") { st_ = rd.Str(v, key, machine); }
    else if (key == "tool_library") { st_ = rd.Str(v, key, library); }
    else if (key == "chord_tolerance") { st_ = rd.Num(v, key, job.chordTolMm, 0, 1); }
    else if (key == "simplify_tolerance") { st_ = rd.Num(v, key, job.simplifyTolMm, 0, 1); }
    else if (key == "arc_tolerance") { st_ = rd.Num(v, key, job.arcTolMm, 0, 1); }
    else if (key == "clearance") { st_ = rd.Num(v, key, job.clearanceMm, 0.1, 1000); }
    else if (key == "exact_fn") { st_ = rd.Num(v, key, job.exactFn, 8, 1024); }
    else if (key == "up") { st_ = rd.Choice(v, key, up, {"z", "y"}); }
    else if (key == "scale") { st_ = rd.Num(v, key, placement.scale, 1e-6, 1e6); }
    else if (key == "fit") { st_ = rd.Num(v, key, placement.fitMm, 0, 1e5); }
    else if (key == "iso") { st_ = rd.Num(v, key, iso, -1e30, 1e30); }
    else return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [job] (" + JobKeysHelp() + ")", At(path, v));
    GBUF_RETURN_IF_ERROR(st_);
  }
  if (partPath.empty()) return Status(ErrorCode::kInvalidArgument, "[job] needs 'part' (a mesh, CSG or volume file)", At(path, *jt));
  placement.up = up == "y" ? gbuf::UpAxis::kY : gbuf::UpAxis::kZ;
  placement.toOrigin = placement.fitMm > 0;
  if (const toml::node* st = t.get("stock")) {
    const toml::table* s = st->as_table();
    if (!s) return Status(ErrorCode::kInvalidArgument, "'stock' must be a table", At(path, *st));
    for (auto&& [k, v] : *s) {
      const std::string key(k.str());
      Status st_;
      if (key == "margin") { st_ = rd.Num(v, key, job.stockMarginMm, 0, 1000); }
      else if (key == "above") { st_ = rd.Num(v, key, job.stockAboveMm, 0, 1000); }
      else if (key == "box") {
        const toml::array* a = v.as_array();
        std::array<double, 6> b{};
        if (!a || a->size() != 6) return Status(ErrorCode::kInvalidArgument, "'box' must be [x0, y0, z0, x1, y1, z1]", At(path, v));
        for (size_t i = 0; i < 6; ++i) GBUF_RETURN_IF_ERROR(rd.Num(*a->get(i), "box", b[i], -1e6, 1e6));
        if (!(b[3] > b[0] && b[4] > b[1] && b[5] > b[2]))
          return Status(ErrorCode::kInvalidArgument, "'box' corners must satisfy x0 < x1, y0 < y1, z0 < z1", At(path, v));
        job.stockBox = b;
      } else {
        return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [stock] (margin, above, box)", At(path, v));
      }
      GBUF_RETURN_IF_ERROR(st_);
    }
  }
  std::optional<ToolLibrary> lib;
  if (!library.empty()) {
    auto l = LoadToolLibrary(Resolve(path, library));
    if (!l) return l.status();
    lib = std::move(*l);
  }
  if (!machine.empty()) {
    const std::string m = std::filesystem::exists(Resolve(path, machine)) ? Resolve(path, machine) : machine;
    auto mm = LoadMachine(m);
    if (!mm) return mm.status();
    job.machine = *mm;
  }
  job.dialect = !dialectOverride.empty() ? dialectOverride : !dialect.empty() ? dialect : job.machine ? job.machine->dialect : "linuxcnc";
  if (!postproc::FindDialect(job.dialect))
    return Status(ErrorCode::kInvalidArgument, "unknown dialect '" + job.dialect + "' (" + postproc::DialectList() + ")", At(path, *jt));

  const toml::array* ops = t["operation"].as_array();
  if (!ops || ops->empty()) return Status(ErrorCode::kInvalidArgument, "no [[operation]] table", SourceLoc{path, 1, 1});
  int nextNumber = 1;
  if (lib)
    for (const auto& [n, c] : lib->byNumber) nextNumber = std::max(nextNumber, n + 1);
  for (const toml::node& node : *ops) {
    const toml::table* ot = node.as_table();
    if (!ot) return Status(ErrorCode::kInvalidArgument, "'operation' must be a table ([[operation]])", At(path, node));
    OperationSpec op;
    std::string strategy, tool, pattern, direction, entry;
    std::optional<double> number;
    bool stepoverGiven = false, stepdownGiven = false;
    for (auto&& [k, v] : *ot) {
      const std::string key(k.str());
      double d = 0;
      Status st_;
      if (key == "name") { st_ = rd.Str(v, key, op.name); }
      else if (key == "strategy") { st_ = rd.Choice(v, key, strategy, {"raster", "waterline", "steep_shallow", "roughing", "rest", "pencil"}); }
      else if (key == "tool") { st_ = rd.Str(v, key, tool); }
      else if (key == "tool_number") { st_ = rd.Num(v, key, d, 0, 99999); number = d; }
      else if (key == "feed") { st_ = rd.Num(v, key, op.feed, 1, 1e6); }
      else if (key == "plunge_feed") { st_ = rd.Num(v, key, op.plunge, 1, 1e6); }
      else if (key == "rpm") { st_ = rd.Num(v, key, op.rpm, 1, 1e6); }
      else if (key == "stepover") { st_ = rd.Num(v, key, op.stepoverMm, 0.001, 1000); stepoverGiven = true; }
      else if (key == "stepdown") { st_ = rd.Num(v, key, op.stepdownMm, 0.001, 1000); stepdownGiven = true; }
      else if (key == "stock_to_leave") { st_ = rd.Num(v, key, op.stockToLeaveMm, 0, 100); }
      else if (key == "stock_to_leave_axial") { st_ = rd.Num(v, key, op.stockToLeaveAxialMm, 0, 100); }
      else if (key == "angle") { st_ = rd.Num(v, key, op.angleDeg, -360, 360); }
      else if (key == "pattern") { st_ = rd.Choice(v, key, pattern, {"zigzag", "oneway"}); }
      else if (key == "direction") { st_ = rd.Choice(v, key, direction, {"climb", "conventional"}); }
      else if (key == "scallop") { st_ = rd.Num(v, key, op.scallopMm, 0, 10); }
      else if (key == "steep_angle") { st_ = rd.Num(v, key, op.steepAngleDeg, 1, 89); }
      else if (key == "overlap") { st_ = rd.Num(v, key, op.overlapMm, 0, 100); }
      else if (key == "floors") { st_ = rd.Bool(v, key, op.floors); }
      else if (key == "entry") { st_ = rd.Choice(v, key, entry, {"helix", "ramp", "plunge"}); }
      else if (key == "ramp_angle") { st_ = rd.Num(v, key, op.rampAngleDeg, 0.1, 90); }
      else if (key == "helix_radius") { st_ = rd.Num(v, key, op.helixRadiusMm, 0, 1000); }
      else if (key == "plunge") { st_ = rd.Bool(v, key, op.toolPlunges); }
      else if (key == "threshold") { st_ = rd.Num(v, key, op.restThresholdMm, 0.001, 100); }
      else if (key == "pencil") { st_ = rd.Bool(v, key, op.pencil); }
      else if (key == "pencil_kink") { st_ = rd.Num(v, key, op.pencilKinkDeg, 1, 179); }
      else if (key == "pitch") { st_ = rd.Num(v, key, op.pitchMm, 0.005, 10); }
      else if (key == "cl") {
        std::string m;
        st_ = rd.Choice(v, key, m, {"certified", "sampled", "exact"});
        op.cl = m == "sampled" ? OperationSpec::Cl::kSampled : m == "exact" ? OperationSpec::Cl::kExact : OperationSpec::Cl::kCertified;
      }
      else return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [[operation]] (" + JobKeysHelp() + ")", At(path, v));
      GBUF_RETURN_IF_ERROR(st_);
    }
    const SourceLoc here = At(path, node);
    if (strategy.empty()) return Status(ErrorCode::kInvalidArgument, "[[operation]] needs 'strategy'", here);
    if (tool.empty()) return Status(ErrorCode::kInvalidArgument, "[[operation]] needs 'tool'", here);
    op.strategy = strategy == "raster" ? Strategy::kRaster : strategy == "waterline" ? Strategy::kWaterline
                : strategy == "steep_shallow" ? Strategy::kSteepShallow : strategy == "roughing" ? Strategy::kRoughing
                : strategy == "rest" ? Strategy::kRest : Strategy::kPencil;
    auto c = ResolveTool(tool, lib ? &*lib : nullptr);
    if (!c) return Status(c.status().code(), c.status().message(), here);
    op.tool = *c;
    if (number) {
      op.toolNumber = static_cast<int>(*number);
    } else if (lib && tool.find(':') == std::string::npos) {
      op.toolNumber = tool[0] == 'T' || tool[0] == 't' ? std::stoi(tool.substr(1)) : lib->numberOfName.at(tool);
    } else {
      // A spec: the number of an earlier operation with the same tool, else the next free one.
      op.toolNumber = 0;
      for (const auto& o : job.ops)
        if (o.tool.Spec() == op.tool.Spec()) op.toolNumber = o.toolNumber;
      if (op.toolNumber == 0) op.toolNumber = nextNumber++;
    }
    op.zigzag = pattern != "oneway";
    op.climb = direction != "conventional";
    op.entry = entry == "ramp" ? cam::Entry::kRamp : entry == "plunge" ? cam::Entry::kPlunge : cam::Entry::kHelix;
    if (op.name.empty()) op.name = strategy;
    if (op.stockToLeaveAxialMm < 0) op.stockToLeaveAxialMm = op.stockToLeaveMm;
    // Defaults by strategy where the file is silent.
    const double D = op.tool.diameterMm;
    if (!stepoverGiven) op.stepoverMm = op.strategy == Strategy::kRoughing ? 0.4 * D : 0.1 * D;
    if (!stepdownGiven) op.stepdownMm = op.strategy == Strategy::kRoughing ? 0.5 * D : 0.05 * D;
    if (op.stepoverMm > D)
      return Status(ErrorCode::kInvalidArgument, "stepover " + gbuf::FormatFixed(op.stepoverMm, 3) + " mm exceeds the tool diameter " + gbuf::FormatFixed(D, 3) + " mm", here);
    if (op.scallopMm > 0 && op.tool.kind != cam::CutterKind::kBall && op.tool.kind != cam::CutterKind::kBull)
      return Status(ErrorCode::kInvalidArgument, "'scallop' (constant scallop) needs a ball or bull tool", here);
    if (op.strategy == Strategy::kRoughing && op.tool.kind != cam::CutterKind::kFlat && op.tool.kind != cam::CutterKind::kBull &&
        op.tool.kind != cam::CutterKind::kBall)
      return Status(ErrorCode::kInvalidArgument, "roughing needs a flat, bull or ball tool", here);
    if (op.strategy == Strategy::kRest && job.ops.empty())
      return Status(ErrorCode::kInvalidArgument, "a rest operation needs an earlier operation (it machines what that one left)", here);
    job.ops.push_back(op);
  }
  if (partPath == "builtin:relief") {
    job.part = MakePart(DemoPart(0.25), "built-in demo relief");
  } else {
    auto part = LoadPart(Resolve(path, partPath), placement, true, iso);
    if (!part) return part.status();
    job.part = std::move(part).value();
  }
  for (const auto& o : job.ops)
    if (o.cl == OperationSpec::Cl::kExact && job.part.kind == PartKind::kVolume)
      return Status(ErrorCode::kInvalidArgument, "operation '" + o.name + "': cl = \"exact\" needs a mesh or CSG part, not a volume",
                    SourceLoc{path, 1, 1});
  if (job.pitchMm > 0.5 * job.ops.front().tool.radius())
    for (const auto& o : job.ops)
      if (job.pitchMm > o.tool.radius())
        return Status(ErrorCode::kInvalidArgument, "pitch " + gbuf::FormatFixed(job.pitchMm, 3) + " mm is coarser than the radius of tool " + o.tool.Spec(),
                      SourceLoc{path, 1, 1});
  return job;
}

namespace {

// The rest criterion's scale (issue 5: < 0.02 mm where the earlier tool left > 0.5 mm).
constexpr double kRestTargetMm = 0.02;

// The smallest horizontal distance d ≤ dmax (to 1 µm, over 64 directions) at which the part
// stands at least z high, or dmax.
double WallDistance(const Part& part, double x, double y, double z, double dmax) {
  auto top = [&](double qx, double qy) {
    const gbuf::GBuffer g = RenderPart(part, gbuf::Grid::FromSampleOrigin(qx, qy, 1e-3, 1, 1));
    return g.depth.at(0, 0);
  };
  double best = dmax;
  for (int k = 0; k < 64; ++k) {
    const double t = 2 * M_PI * k / 64, ux = std::cos(t), uy = std::sin(t);
    if (!(top(x + best * ux, y + best * uy) >= z)) continue;
    double lo = 0, hi = best;  // the part is as high at hi; find the first such distance
    for (int it = 0; it < 20 && hi - lo > 1e-6; ++it) {
      const double m = 0.5 * (lo + hi);
      (top(x + m * ux, y + m * uy) >= z ? hi : lo) = m;
    }
    best = hi;
  }
  return best;
}

std::string Slug(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) ? static_cast<char>(std::tolower(static_cast<unsigned char>(c))) : '-';
  return o;
}

}  // namespace

gbuf::Expected<JobOutcome> RunJob(const JobSpec& job, const std::string& outDir, Progress& pr, bool keepMaps) {
  GBUF_RETURN_IF_ERROR(EnsureDir(outDir));
  JobOutcome out;
  const gbuf::Bbox3 bb = job.part.stats.bounds;
  double sx0, sy0, sz0, sx1, sy1, sz1;
  if (job.stockBox) {
    const auto& b = *job.stockBox;
    sx0 = b[0], sy0 = b[1], sz0 = b[2], sx1 = b[3], sy1 = b[4], sz1 = b[5];
  } else {
    sx0 = bb.min.x() - job.stockMarginMm, sy0 = bb.min.y() - job.stockMarginMm, sz0 = bb.min.z();
    sx1 = bb.max.x() + job.stockMarginMm, sy1 = bb.max.y() + job.stockMarginMm, sz1 = bb.max.z() + job.stockAboveMm;
  }
  out.stockTop = sz1;
  out.floorZ = sz0;
  out.safeZ = sz1 + job.clearanceMm;
  double Rmax = 0;
  for (const auto& o : job.ops) Rmax = std::max(Rmax, o.tool.radius() + o.stockToLeaveMm);
  const double h = job.pitchMm;
  out.grid = gbuf::Grid::Covering(sx0, sy0, sx1, sy1, h, Rmax + 2 * h);
  GBUF_RETURN_IF_ERROR(out.grid.Validate(int64_t{64} << 20));
  const double hv = job.verifyPitchMm > 0 ? job.verifyPitchMm : 0.5 * h;
  out.verifyGrid = gbuf::Grid::Covering(sx0, sy0, sx1, sy1, hv, hv);
  out.verifyGrid.x0 += 0.37 * hv;
  out.verifyGrid.y0 += 0.37 * hv;
  GBUF_RETURN_IF_ERROR(out.verifyGrid.Validate(int64_t{64} << 20));
  out.gougeTolMm = job.chordTolMm + 1e-6;
  const std::string dir = outDir + "/";
  const bool certified = HasConservativePlane(job.part);
  out.clCertified = certified;
  if (!certified)
    out.warnings.push_back("CSG part with a polyhedron or imported mesh: no conservative max plane, so the CL is point-sampled and may gouge between samples; verification measures it");

  pr.Stage("rendering G-buffer " + std::to_string(out.grid.nx) + " x " + std::to_string(out.grid.ny) + " and the verification grid");
  Stopwatch sw0;
  gbuf::GBuffer gb;
  RenderPartInto(job.part, out.grid, gb, nullptr, certified);
  gbuf::Raster<double> partPicture = gb.depth.Clone();
  gbuf::GBuffer gbV = RenderPart(job.part, out.verifyGrid);
  gbuf::Raster<double> partV = std::move(gbV.depth);
  const gbuf::Raster<double> slopeV = [&] {
    gbV.depth = partV.Clone();
    return cam::SlopeDegrees(gbV);
  }();
  gbuf::Raster<double> stock = cam::BoxStock(out.verifyGrid, sx0, sy0, sx1, sy1, sz1);
  pr.Done(sw0.Seconds());
  // CL models by (pitch, certified): the job's own, and those operations ask for with their own
  // `pitch` or `cl = "sampled"`.
  struct Model {
    gbuf::Grid grid;
    gbuf::GBuffer gb;
    gbuf::Raster<double> slope;
    bool certified = false, exact = false;
    double delta = 0;
    const gbuf::Raster<double>& depth() const { return certified ? gb.depthHi : gb.depth; }
  };
  // The mesh of the "exact" operations: the part's own, or the CSG tree's at exact_fn, and how far
  // it may stray from the part (the tessellation bound, by which the tool is held off it).
  ExactMesh exactM;
  auto exactModel = [&]() -> Status {
    if (exactM.mesh) return {};
    Stopwatch swm;
    if (job.part.kind == PartKind::kCsg)
      pr.Stage("meshing the CSG part for exact CL (" + gbuf::FormatFixed(job.exactFn, 0) + " fragments per circle, CGAL corefinement)");
    GBUF_RETURN_IF_ERROR(MakeExactMesh(job.part, job.exactFn, exactM));
    if (job.part.kind == PartKind::kCsg) pr.Done(swm.Seconds());
    return {};
  };
  // Keyed by (pitch, mode): 0 point-sampled, 1 certified, 2 exact.
  std::map<std::pair<double, int>, std::unique_ptr<Model>> models;
  auto modelFor = [&](double pitch, int mode) -> gbuf::Expected<const Model*> {
    if (mode == 1 && !certified) mode = 0;
    const bool cert = mode == 1;
    if (mode == 2) GBUF_RETURN_IF_ERROR(exactModel());
    auto& m = models[{pitch, mode}];
    if (m) return m.get();
    m = std::make_unique<Model>();
    m->exact = mode == 2;
    if (pitch == h && cert == certified && mode != 2) {
      m->grid = out.grid;
      m->gb = std::move(gb);
      gb = gbuf::GBuffer{};
      m->gb.grid = m->grid;
    } else {
      m->grid = gbuf::Grid::Covering(sx0, sy0, sx1, sy1, pitch, Rmax + 2 * pitch);
      GBUF_RETURN_IF_ERROR(m->grid.Validate(int64_t{64} << 20));
      RenderPartInto(job.part, m->grid, m->gb, nullptr, cert);
    }
    m->slope = cam::SlopeDegrees(m->gb);
    m->certified = cert;
    m->delta = cert ? pitch * std::sqrt(0.5) + 2 * gbuf::kConservativeSlackMm : 0;
    return m.get();
  };
  const cam::Bounds2 region{sx0, sy0, sx1, sy1};
  const cam::Region vregion{sx0, sy0, sx1, sy1};
  const postproc::Dialect& dialect = *postproc::FindDialect(job.dialect);
  toolpath::Toolpath combined;
  bool first = true;
  cam::ToolTable table;

  gbuf::Raster<double> prevDev;  // the deviation the previous operation left
  for (size_t oi = 0; oi < job.ops.size(); ++oi) {
    const OperationSpec& op = job.ops[oi];
    OperationOutcome oo;
    Stopwatch sw;
    const std::string tag = (oi + 1 < 10 ? "0" : "") + std::to_string(oi + 1) + "-" + Slug(op.name);
    // Deviation after this operation: statistics, the map as a picture, the stock as EXR.
    auto MeasureInto = [&](OperationOutcome& o) -> Status {
      gbuf::Raster<double> dev;
      o.deviation = cam::MeasureDeviation(stock, partV, vregion, out.gougeTolMm, &dev);
      const double range = std::max({-o.deviation.maxGougeMm, o.deviation.p95LeftoverMm, 0.005});
      o.deviationRangeMm = range;
      o.deviationPng = dir + tag + "-deviation.png";
      GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(
          gbuf::WithDeviationLegend(gbuf::ColorizeDeviation(dev, range, &stock, gbuf::kNoHit), range, "deviation mm after " + op.name),
          o.deviationPng));
      o.stockExr = dir + tag + "-stock.exr";
      GBUF_RETURN_IF_ERROR(gbuf::WritePlaneExr(stock, "stock", o.stockExr));
      out.outputs.files[tag + "-deviation_png"] = o.deviationPng;
      // Rest: how the region the earlier operations left thick (> 0.5 mm) came out, along the
      // surface normal (vertical deviation × cos slope, or against a wall the distance to it)
      // and vertically.
      if (op.strategy == Strategy::kRest && !prevDev.empty()) {
        std::vector<double> normal;
        for (int j = 0; j < dev.ny(); ++j)
          for (int i = 0; i < dev.nx(); ++i) {
            const double b = prevDev.at(i, j), a = dev.at(i, j);
            if (!(b > 0.5) || std::isnan(a)) continue;
            double a0 = slopeV.at(i, j);
            if (std::isnan(a0)) a0 = 0;
            double n = std::max(0.0, a) * std::cos(a0 * M_PI / 180);
            // Against a wall the slope at the pixel is not the wall's: there the leftover's
            // thickness is at most the horizontal distance to where the part stands as high
            // as the stock (a column of the part within d covers the leftover column).
            // (Up to a slab of 0.25 × target at the top, which is as thick as that at most.)
            // The part is probed only where a pixel within n (plus one) stands that high: else
            // no wall is near enough to matter here and n stands (probing renders the part).
            if (n > 0.5 * kRestTargetMm) {
              const double slab = 0.25 * kRestTargetMm, z = stock.at(i, j) - slab;
              const int w = static_cast<int>(std::ceil(n / dev.grid().h)) + 1;
              bool near = false;
              for (int jj = std::max(0, j - w); jj <= std::min(dev.ny() - 1, j + w) && !near; ++jj)
                for (int ii = std::max(0, i - w); ii <= std::min(dev.nx() - 1, i + w) && !near; ++ii)
                  near = partV.at(ii, jj) >= z;
              if (near) n = std::min(n, std::max(slab, WallDistance(job.part, out.verifyGrid.cx(i), out.verifyGrid.cy(j), z, n)));
            }
            normal.push_back(n);
            o.restAfterMaxVerticalMm = std::max(o.restAfterMaxVerticalMm, a);
          }
        o.restThickPixels = static_cast<int64_t>(normal.size());
        if (!normal.empty()) {
          std::sort(normal.begin(), normal.end());
          o.restAfterMaxNormalMm = normal.back();
          o.restAfterP99NormalMm = normal[static_cast<size_t>(0.99 * static_cast<double>(normal.size() - 1))];
        }
      }
      prevDev = dev.Clone();
      if (keepMaps) o.deviationMap = std::move(dev);
      return {};
    };
    pr.Stage("operation " + std::to_string(oi + 1) + "/" + std::to_string(job.ops.size()) + " " + op.name + " (" +
             StrategyName(op.strategy) + ", " + op.tool.Spec() + ")");
    // The CL model: finishing tools offset by a sphere of the stock to leave; roughing widened by
    // the radial allowance and lifted by the axial one.
    const bool rough = op.strategy == Strategy::kRoughing;
    const cam::Profile cut = rough ? op.tool.profile.Dilate(op.stockToLeaveMm) : op.tool.profile.Offset(op.stockToLeaveMm);
    auto mm = modelFor(op.pitchMm > 0 ? op.pitchMm : h,
                       op.cl == OperationSpec::Cl::kSampled ? 0 : op.cl == OperationSpec::Cl::kExact ? 2 : 1);
    if (!mm) return mm.status();
    const Model& M = **mm;
    const gbuf::Grid& grid = M.grid;
    const gbuf::Raster<double>& slope = M.slope;
    const double hp = grid.h;
    if (!M.certified && !M.exact)
      oo.notes.push_back("CL point-sampled at " + gbuf::FormatFixed(hp, 4) + " mm (cl = \"sampled\" or a part without a conservative plane): it may gouge between samples; the verification measures it");
    const double lift = rough ? -op.stockToLeaveAxialMm : 0;
    ToolModel tm = M.exact ? MakeToolModel(op.tool, cut, lift, exactM.delta, ExactSamplers(exactM, sz0))
                           : MakeToolModel(op.tool, cut, lift, 0, DepthSamplers(M.depth(), M.delta, sz0));
    if (M.exact)
      oo.notes.push_back("CL exact (drop-cutter and move checks against a mesh of " + std::to_string(exactM.mesh->triangles.size()) +
                         " triangles" + (exactM.delta > 0 ? ", the CSG part at " + gbuf::FormatFixed(job.exactFn, 0) + " fragments per circle, tool held its tessellation bound " +
                                                              gbuf::FormatFixed(exactM.delta, 4) + " mm off it" : std::string()) + ")");
    // What carries the cutter must not enter the stock the earlier operations left either (the
    // part model above knows the part only): where the tool could reach deeper than its flutes
    // below the stock's top (a through hole under uncut stock), the shank and the holder as flat
    // rings on the current stock, widened by a verification pixel's half diagonal (the stock is
    // known at pixel centres), lifted by the flute length and the reach.
    double stockTopNow = sz0;
    for (double v : stock.values())
      if (v != gbuf::kNoHit) stockTopNow = std::max(stockTopNow, v);
    std::vector<std::unique_ptr<cam::ClSampler>> stockRings;
    std::vector<const cam::ClSampler*> withStock{&tm.sampler()};
    const double hd = out.verifyGrid.h * std::sqrt(0.5);
    auto stockRing = [&](double radius, double lift) {
      stockRings.push_back(std::make_unique<cam::DepthBufferSampler>(stock, cam::Profile::Flat(radius).Dilate(hd), sz0));
      stockRings.push_back(std::make_unique<cam::LiftedSampler>(*stockRings.back(), lift));
      withStock.push_back(stockRings.back().get());
    };
    if (op.tool.HasShank() && stockTopNow - sz0 > op.tool.fluteLengthMm) stockRing(op.tool.shankRadius(), op.tool.fluteLengthMm);
    if (op.tool.HasHolder() && stockTopNow - sz0 > op.tool.reachMm) stockRing(0.5 * op.tool.holderDiameterMm, op.tool.reachMm);
    const cam::MaxSampler clWithStock(withStock);
    const cam::ClSampler& cl = stockRings.empty() ? tm.sampler() : clWithStock;
    if (!stockRings.empty())
      oo.notes.push_back("the tool can reach deeper than its flutes below the stock: its shank" + std::string(stockRings.size() > 2 ? " and holder" : "") +
                         " kept out of the stock the earlier operations left");
    cam::PassSampling ps;
    ps.pitchMm = hp;
    ps.minPitchMm = hp / 8;
    ps.chordTolMm = job.chordTolMm;
    ps.simplifyTolMm = job.simplifyTolMm;
    std::vector<cam::Run> runs;
    auto add = [&](gbuf::Expected<std::vector<cam::Run>> r, int groupOffset) -> Status {
      if (!r) return r.status();
      for (auto& x : *r) {
        x.group += groupOffset;
        runs.push_back(std::move(x));
      }
      return {};
    };
    gbuf::Raster<double> clMap;
    const gbuf::Mask* mapWhere = nullptr;  // rest: the CL map only where the operation may cut
    gbuf::Mask mapMask;
    auto needMap = [&] {
      if (clMap.empty()) clMap = cam::ClMap(cl, grid, mapWhere);
    };
    auto raster = [&](const gbuf::Mask* mask, int group) -> Status {
      cam::RasterParams rp;
      rp.region = region;
      rp.angleDeg = op.angleDeg;
      rp.stepoverMm = op.stepoverMm;
      rp.zigzag = op.zigzag;
      rp.climb = op.climb;
      rp.sampling = ps;
      rp.mask = mask;
      if (op.scallopMm > 0) {
        rp.scallopMm = op.scallopMm;
        // With a steep/shallow split the waterline takes the steep areas: the raster holds the
        // scallop on faces up to 10° beyond the split (its overlap), else up to 80°.
        if (mask) rp.scallopMaxSlopeDeg = std::min(80.0, op.steepAngleDeg + 10);
        rp.scallopRadiusMm = op.tool.kind == cam::CutterKind::kBull ? op.tool.cornerRadiusMm : op.tool.radius();
        rp.slope = &slope;
      }
      return add(cam::RasterPasses(cl, rp, &oo.raster), group);
    };
    auto waterline = [&](const gbuf::Mask* mask, int group) -> Status {
      needMap();
      cam::WaterlineParams wp;
      wp.region = region;
      wp.topZ = bb.max.z();
      wp.bottomZ = bb.min.z();
      wp.stepdownMm = op.stepdownMm;
      wp.climb = op.climb;
      wp.chordTolMm = job.chordTolMm;
      wp.floorStepoverMm = op.floors ? op.stepoverMm : 0;
      wp.mask = mask;
      wp.minLoopMm = 2 * hp;
      return add(cam::Waterline(cl, clMap, wp, &oo.waterline), group);
    };
    // Steep and shallow areas of the part, widened by the overlap (steep also by the tool
    // radius: the tip stands that far from the wall it touches).
    auto split = [&](const gbuf::Mask* within, gbuf::Mask& shallow, gbuf::Mask& steep) {
      gbuf::Mask sh(grid, 0), st(grid, 0);
      for (size_t k = 0; k < sh.values().size(); ++k) {
        const double a = slope.values()[k];
        sh.values()[k] = std::isnan(a) || a <= op.steepAngleDeg;
        st.values()[k] = !std::isnan(a) && a > op.steepAngleDeg;
      }
      shallow = gbuf::DilateDisc(sh, op.overlapMm);
      steep = gbuf::DilateDisc(st, op.overlapMm + op.tool.radius());
      if (within)
        for (size_t k = 0; k < sh.values().size(); ++k) {
          shallow.values()[k] &= within->values()[k];
          steep.values()[k] &= within->values()[k];
        }
    };
    Status made;
    switch (op.strategy) {
      case Strategy::kRaster: made = raster(nullptr, 0); break;
      case Strategy::kWaterline: made = waterline(nullptr, 0); break;
      case Strategy::kSteepShallow: {
        gbuf::Mask shallow, steep;
        split(nullptr, shallow, steep);
        made = raster(&shallow, 0);
        if (made.ok()) made = waterline(&steep, 1);
        break;
      }
      case Strategy::kRoughing: {
        needMap();
        cam::RoughingParams rp;
        // The tip may stand beyond the stock by almost the tool radius, so the flank clears the
        // stock's outer edges (the CL grid reaches Rmax + 2h beyond it).
        const double grow = op.tool.radius() - 0.5 * hp;
        rp.region = {sx0 - grow, sy0 - grow, sx1 + grow, sy1 + grow};
        double top = -1e300;
        for (double v : stock.values())
          if (v != gbuf::kNoHit) top = std::max(top, v);
        rp.topZ = top;
        rp.bottomZ = sz0;
        rp.stepdownMm = op.stepdownMm;
        rp.stepoverMm = op.stepoverMm;
        rp.climb = op.climb;
        rp.entry = op.entry;
        rp.rampAngleDeg = op.rampAngleDeg;
        rp.helixRadiusMm = op.helixRadiusMm;
        rp.toolPlunges = op.toolPlunges;
        rp.toolRadiusMm = op.tool.radius();
        rp.chordTolMm = job.chordTolMm;
        rp.stock = &stock;
        made = add(cam::Roughing(cl, clMap, rp, &oo.roughing), 0);
        break;
      }
      case Strategy::kRest: {
        // What the earlier operations left: material more than `threshold` above the part,
        // closed over pinholes, widened by this tool's radius (the tip stands off the contact).
        const gbuf::Mask rest = cam::RestRegion(stock, partV, op.restThresholdMm, 2 * hv);
        for (uint8_t v : rest.values()) oo.restPixels += v;
        const gbuf::Mask tip = cam::ResampleMask(gbuf::DilateDisc(rest, op.tool.radius() + 2 * hp), grid);
        mapMask = gbuf::DilateDisc(tip, 3 * hp);
        mapWhere = &mapMask;
        gbuf::Mask shallow, steep;
        split(&tip, shallow, steep);
        made = raster(&shallow, 0);
        if (made.ok()) made = waterline(&steep, 1);
        if (made.ok() && op.pencil) {
          needMap();
          cam::PencilParams pp;
          pp.region = region;
          pp.minKinkDeg = op.pencilKinkDeg;
          pp.chordTolMm = job.chordTolMm;
          pp.mask = &tip;
          made = add(cam::Pencil(cl, clMap, pp, &oo.pencil), 1000000);
        }
        break;
      }
      case Strategy::kPencil: {
        needMap();
        cam::PencilParams pp;
        pp.region = region;
        pp.minKinkDeg = op.pencilKinkDeg;
        pp.chordTolMm = job.chordTolMm;
        made = add(cam::Pencil(cl, clMap, pp, &oo.pencil), 0);
        break;
      }
    }
    if (!made.ok()) return Status(made.code(), "operation '" + op.name + "': " + made.message());
    size_t cuts = 0;
    for (const auto& r : runs) cuts += r.pts.size() >= 2;
    if (cuts == 0) {
      if (op.strategy != Strategy::kRest && op.strategy != Strategy::kPencil)
        return Status(ErrorCode::kEmptyRegion, "operation '" + op.name + "' (" + StrategyName(op.strategy) + ") makes no cut: nothing of the part lies in its region");
      // Rest and pencil may legitimately find nothing left: say so, write no program.
      oo.notes.push_back(op.strategy == Strategy::kRest ? "nothing left above the threshold: no cut" : "no crease found: no cut");
      GBUF_RETURN_IF_ERROR(MeasureInto(oo));
      oo.seconds = sw.Seconds();
      pr.Done(oo.seconds);
      out.ops.push_back(std::move(oo));
      continue;
    }
    cam::LinkParams lp;
    lp.safeZ = out.safeZ;
    lp.retractClearanceMm = 1;
    lp.feedMmPerMin = op.feed;
    lp.plungeMmPerMin = op.plunge;
    lp.spindleRpm = op.rpm;
    lp.toolNumber = op.toolNumber;
    lp.toolDescription = op.tool.Spec();
    lp.chordTolMm = job.chordTolMm;
    lp.stock = &stock;
    lp.profile = op.tool.profile;
    lp.stayDownMaxMm = rough ? 4 * op.stepoverMm + op.tool.diameterMm : std::max(2 * op.stepoverMm, 4 * hp) + 1;
    lp.stayDownMaxCutMm = rough ? 0.05 : std::max(0.05, op.stockToLeaveMm + 0.05);
    if (!rough && oi > 0) lp.stayDownMaxCutMm = 1e9;  // finishing after roughing: links stay within the allowance
    lp.arcs.tolMm = job.arcTolMm;
    lp.comments = {"operation " + std::to_string(oi + 1) + ": " + op.name + " (" + StrategyName(op.strategy) + "), " + op.tool.Spec()};
    toolpath::Toolpath unfitted;
    auto tp = cam::LinkRuns(std::move(runs), cl, lp, &oo.link, lp.arcs.tolMm > 0 ? &unfitted : nullptr);
    if (!tp) return Status(tp.status().code(), "operation '" + op.name + "': " + tp.status().message());
    oo.toolpath = std::move(tp).value();
    oo.stats = oo.toolpath.Stats(job.machine ? job.machine->rapidMmPerMin : 5000.0);
    oo.cycle = cam::PlanCycleTime(oo.toolpath, KinematicsOf(job.machine ? *job.machine : *postproc::FindMachine("generic")));
    postproc::PostOptions po;
    if (job.machine) po.machine = &*job.machine;
    po.headerComments = {"gbcam " GBCAM_VERSION " job " + job.name + ", operation " + std::to_string(oi + 1) + " " + op.name,
                         "part: " + job.part.source};
    auto prog = postproc::WriteProgram(oo.toolpath, dialect, po);
    if (!prog) return Status(prog.status().code(), "operation '" + op.name + "': " + prog.status().message());
    const std::string text = prog->Text();
    oo.programBytes = static_cast<int64_t>(text.size());
    // What arc fitting saved: the same program with every run as straight moves.
    if (!unfitted.empty()) {
      auto raw = postproc::WriteProgram(unfitted, dialect, po);
      if (raw) {
        oo.unfittedBytes = static_cast<int64_t>(raw->Text().size());
        oo.unfittedMoves = unfitted.Stats(5000).moves;
      }
    }
    oo.programLines = static_cast<int64_t>(prog->lines.size());
    const std::string ext = std::filesystem::path(ProgramFileName(dialect.name)).extension().string();
    oo.program = dir + tag + ext;
    GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(oo.program, text));
    out.outputs.files[tag + "-program"] = oo.program;

    // Verification: this operation on the stock the earlier ones left.
    table.tools[op.toolNumber] = op.tool;
    cam::SimOptions so;
    so.floorZ = sz0;
    so.part = &partV;
    so.region = vregion;
    so.gougeTolMm = out.gougeTolMm;
    so.trackOwner = false;
    auto sim = cam::Simulate(stock, oo.toolpath, table, so);
    if (!sim) return Status(sim.status().code(), "operation '" + op.name + "': " + sim.status().message());
    oo.removedMm3 = sim->removedMm3;
    oo.collisions = sim->collisions;
    GBUF_RETURN_IF_ERROR(MeasureInto(oo));
    if (first) {
      combined = oo.toolpath;
      first = false;
    } else {
      combined.Append(oo.toolpath);
    }
    oo.seconds = sw.Seconds();
    pr.Done(oo.seconds);
    out.ops.push_back(std::move(oo));
  }
  out.stats = combined.Stats(job.machine ? job.machine->rapidMmPerMin : 5000.0);
  out.cycle = cam::PlanCycleTime(combined, KinematicsOf(job.machine ? *job.machine : *postproc::FindMachine("generic")));
  postproc::PostOptions po;
  if (job.machine) po.machine = &*job.machine;
  po.headerComments = {"gbcam " GBCAM_VERSION " job " + job.name + ": all operations", "part: " + job.part.source};
  auto prog = postproc::WriteProgram(combined, dialect, po);
  if (!prog) return prog.status();
  out.outputs.files["program"] = dir + ProgramFileName(dialect.name);
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(out.outputs.files["program"], prog->Text()));
  GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(partPicture, gbuf::kNoHit), out.outputs.files["part_png"] = dir + "part.png"));
  GBUF_RETURN_IF_ERROR(gbuf::WriteRgbPng(gbuf::ShadeHeightfield(stock, gbuf::kNoHit), out.outputs.files["machined_png"] = dir + "machined.png"));
  GBUF_RETURN_IF_ERROR(WriteJobDrawings(job, out, partV, outDir, pr));
  out.outputs.files["report"] = dir + "report.json";
  GBUF_RETURN_IF_ERROR(gbuf::WriteFileAtomic(out.outputs.files["report"], JobReportJson(job, out)));
  if (keepMaps) {
    out.part = std::move(partV);
    out.slope = slopeV.Clone();
  }
  return out;
}

}  // namespace app

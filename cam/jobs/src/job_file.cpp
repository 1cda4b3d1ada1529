// Job files: parsing (toml++), writing (every key explicit) and the default mill job (job.h).
#include "toml_file.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "gbuf/base/number_format.h"
#include "gbuf/file_io.h"
#include "jobs/demo_part.h"
#include "jobs/job.h"
#include "jobs/machine_file.h"
#include "jobs/tool_library.h"
#include "postproc/dialect.h"

namespace jobs {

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
    case Strategy::kFacing: return "facing";
    case Strategy::kContour: return "contour";
    case Strategy::kPocket: return "pocket";
    case Strategy::kDrill: return "drill";
    case Strategy::kChamfer: return "chamfer";
    case Strategy::kEngrave: return "engrave";
  }
  return "?";
}

gbuf::Placement PartRef::Placement() const {
  gbuf::Placement p;
  p.up = up == "y" ? gbuf::UpAxis::kY : gbuf::UpAxis::kZ;
  p.scale = scale;
  p.fitMm = fitMm;
  p.toOrigin = fitMm > 0;
  return p;
}

const std::vector<JobKey>& JobKeys() {
  // clang-format off
  static const std::vector<JobKey> kKeys = {
      {"job", "part", "", "(required)", "path", "the part: a mesh (STL, OBJ, OFF, PLY), a CSG tree (.csg, .toml) or a volume (.nrrd, .nhdr), relative to the job file; builtin:relief for the demo part"},
      {"job", "up", "", "z", "z | y", "the axis that points up in the part file"},
      {"job", "scale", "", "1", "[1e-6, 1e6]", "scale applied after up"},
      {"job", "fit", "mm", "0 (none)", "[0, 1e5]", "scale so the largest extent is this long, and move the part to the origin"},
      {"job", "keep_holes", "", "false", "true | false", "machine an open mesh as it is (default: each hole capped)"},
      {"job", "iso", "", "halfway between the smallest and largest sample", "any", "volumes: the solid is where the samples are >= iso"},
      {"job", "name", "", "the job file's folder", "text", "the job's name in reports and programs"},
      {"job", "pitch", "mm", "0.2", "[0.005, 10]", "G-buffer and CL map pitch (each operation's pitch must be at most its tool's radius)"},
      {"job", "verify_pitch", "mm", "the pitch", "[0.005, 10]", "pitch of the verification grid, its centres offset from every CL sample"},
      {"job", "dialect", "", "the machine's, else linuxcnc", "linuxcnc grbl fanuc haas mach3 marlin", "G-code dialect"},
      {"job", "machine", "", "none (no limits)", "haas-vf2 cnc3018 generic router-600 or a TOML file", "machine profile: travel, feed and spindle limits, planner"},
      {"job", "tool_library", "", "none", "TOML file", "tools by name or T<N>"},
      {"job", "chord_tolerance", "mm", "0.002", "[0, 1]", "deepest cut into the part a straight move may make"},
      {"job", "simplify_tolerance", "mm", "0.002", "[0, 1]", "one-sided simplification: a chord at most this above the samples it replaces"},
      {"job", "arc_tolerance", "mm", "0.005", "[0, 1]", "arc fitting, one-sided (0: no arcs)"},
      {"job", "clearance", "mm", "5", "[0.1, 1000]", "safe Z above the stock's top"},
      {"job", "exact_fn", "", "96", "[8, 1024]", "exact CL on a CSG part: fragments per circle of its CGAL mesh"},
      {"job", "deviation_normal", "", "false", "true | false", "also measure the deviation along the part's normal (deviation-normal.png, verification.normal_deviation), beside the vertical one"},
      {"job", "leave_tolerance", "mm", "0.05", "-1 or [0, 100]", "the job's verdict: every flat face at most this (plus the largest stock_to_leave) above the part, every through hole cut through (-1: not checked)"},
      {"stock", "margin", "mm", "2", "[0, 1000]", "box stock: beyond the part in X and Y"},
      {"stock", "above", "mm", "1", "[0, 1000]", "box stock: its top above the part's top"},
      {"stock", "box", "mm", "from margin and above", "[x0, y0, z0, x1, y1, z1]", "box stock by its corners"},
      {"setup", "work_offset", "", "G54", "G54 .. G59", "the work offset the program runs in (written by every post that has work offsets)"},
      {"setup", "origin", "", "model", "model | stock-* | part-*: corner front-left front-right back-left back-right centre, then -top (default) or -bottom", "program zero: the part file's coordinates, or a point of the stock or the part box"},
      {"setup", "retract", "mm", "1", "[0, 100]", "rapids stop this far above the stock before feeding down"},
      {"setup", "park", "", "true", "true | false", "end the program with the dialect's park (G53 Z up, or G28 on Fanuc and Haas)"},
      {"setup", "coolant", "", "off", "flood mist off", "coolant for every operation that does not say"},
      {"setup", "helical_arcs", "", "false", "true | false", "post roughing's helix entries as G2/G3 with Z (within arc_tolerance) instead of short lines"},
      {"operation", "name", "", "the strategy", "text", "the operation's name (programs 01-NAME.ngc, ...)"},
      {"operation", "strategy", "", "(required)", "raster waterline steep_shallow roughing rest pencil facing contour pocket drill chamfer engrave", "what the operation does"},
      {"operation", "tool", "", "(required)", "spec, library name or T<N>", "flat:D ball:D bull:D:R vee:D:ANGLE[:TIP] taperball:D:HALF_ANGLE:BALL_D [,flutes=N,flute=L,shank=D,reach=L,holder=D]"},
      {"operation", "tool_number", "", "the library's, else one per distinct tool", "[0, 99999]", "T number in the program"},
      {"operation", "feed", "mm/min", "1200", "[1, 1e6]", "cutting feed"},
      {"operation", "plunge_feed", "mm/min", "300", "[1, 1e6]", "entry and downward feed"},
      {"operation", "rpm", "rpm", "12000", "[1, 1e6]", "spindle speed"},
      {"operation", "cl", "", "the part's best: exact (mesh, CSG), certified (volume)", "exact certified sampled", "the CL model"},
      {"operation", "pitch", "mm", "the job's", "[0.005, 10]", "this operation's CL pitch"},
      {"operation", "stepover", "mm", "40% D (roughing), 10% D (others)", "[0.001, D]", "distance between passes"},
      {"operation", "stepdown", "mm", "50% D (roughing), 5% D (waterline)", "[0.001, 1000]", "distance between levels"},
      {"operation", "stock_to_leave", "mm", "0", "[0, 100]", "material left on the part (radial for roughing)"},
      {"operation", "stock_to_leave_axial", "mm", "stock_to_leave", "[0, 100]", "roughing: material left on floors"},
      {"operation", "angle", "deg", "0", "[-360, 360]", "raster: pass direction from +X"},
      {"operation", "pattern", "", "zigzag", "zigzag oneway", "raster: pass order"},
      {"operation", "direction", "", "climb", "climb conventional", "one-way rasters, waterline, roughing"},
      {"operation", "scallop", "mm", "0 (fixed step)", "[0, 10]", "constant scallop target (ball or bull)"},
      {"operation", "steep_angle", "deg", "45", "[1, 89]", "steep_shallow, rest: raster below, waterline above"},
      {"operation", "overlap", "mm", "1", "[0, 100]", "steep_shallow, rest: overlap of the two regions"},
      {"operation", "floors", "", "true", "true | false", "waterline: clear flat levels"},
      {"operation", "entry", "", "helix", "helix ramp plunge", "roughing: how the tool enters a level"},
      {"operation", "ramp_angle", "deg", "3", "[0.1, 90]", "roughing: helix and ramp descent"},
      {"operation", "helix_radius", "mm", "40% of the tool radius", "[0, 1000]", "roughing: helix radius (0: default)"},
      {"operation", "plunge", "", "false", "true | false", "roughing: the tool may plunge straight into material"},
      {"operation", "threshold", "mm", "0.05", "[0.001, 100]", "rest: material above the part that counts"},
      {"operation", "pencil", "", "true", "true | false", "rest: pencil passes along the creases too"},
      {"operation", "pencil_kink", "deg", "20", "[1, 179]", "pencil: creases where the CL surface folds by more than this"},
      {"operation", "coolant", "", "the [setup]'s", "flood mist off", "coolant while this operation cuts (M8, M7, none)"},
      {"operation", "boundary", "", "none", "silhouette heights polygon holes", "where the tool may go: the part seen from above (holes filled), where its top lies in z_range, the polygon, the through holes"},
      {"operation", "z_range", "mm", "[-1e9, 1e9]", "[lo, hi]", "boundary = heights: the part's top between these"},
      {"operation", "polygon", "mm", "(required for boundary = polygon)", "[[x, y], ...] (3 or more)", "boundary = polygon: its corners"},
      {"operation", "boundary_offset", "mm", "0", "[-1000, 1000]", "the boundary grown (> 0) or shrunk (< 0)"},
      {"operation", "containment", "", "center", "center inside outside", "the tool's centre in the boundary, the whole tool inside it, or the tool touching it"},
      {"operation", "z", "mm", "facing: the part's top; contour, pocket: the stock's floor", "[-1e6, 1e6]", "facing: the face; contour, pocket: the deepest level"},
      {"operation", "overlap_pct", "%", "40", "[0, 90]", "facing: overlap of passes (stepover = (1 - overlap) x D unless given)"},
      {"operation", "side", "", "outside", "outside inside", "contour: around the outside of the part's silhouette or along the walls inside it"},
      {"operation", "tabs", "", "0", "[0, 100]", "contour: tabs per loop"},
      {"operation", "tab_width", "mm", "4", "[0.1, 1000]", "contour: tab length along the loop (the tool's gap adds its diameter)"},
      {"operation", "tab_height", "mm", "1", "[0.01, 1000]", "contour: tab height above the contour's depth"},
      {"operation", "lead_radius", "mm", "0 (none)", "[0, 100]", "contour: lead-in and lead-out arcs"},
      {"operation", "cycle", "", "drill", "drill peck spot", "drill: G81, G83 (peck), G82 (spot, dwell)"},
      {"operation", "peck", "mm", "1", "[0.01, 100]", "drill, cycle = peck: G83 Q"},
      {"operation", "dwell", "s", "0.2", "[0, 60]", "drill, cycle = spot: G82 P"},
      {"operation", "breakthrough", "mm", "a vee drill's point length, else 0", "[0, 100]", "drill, pocket without z: how far below the stock's floor the tip goes (into the spoilboard; the verification allows it)"},
      {"operation", "spot_depth", "mm", "0.5", "[0.01, 100]", "drill, cycle = spot: below each hole's top"},
      {"operation", "hole_min", "mm", "drill, peck: tool diameter - 0.25; spot: 0", "[0, 1000]", "drill: smallest hole diameter it drills"},
      {"operation", "hole_max", "mm", "drill, peck: tool diameter + 0.25; spot: any", "[0, 1000]", "drill: largest hole diameter it drills"},
      {"operation", "chamfer_width", "mm", "0.5", "[0.01, 100]", "chamfer: horizontal width of the chamfer faces (the part carries them)"},
      {"operation", "edge_z", "mm", "the part's top", "[-1e6, 1e6]", "chamfer: height of the edges"},
      {"operation", "extra_depth", "mm", "1", "[0, 100]", "chamfer: the V tip this far below the chamfer's foot (deeper: the cut stays on the tool's flank)"},
      {"operation", "path", "mm", "(required for engrave)", "[[x, y], ...] (2 or more)", "engrave: the polyline"},
  };
  // clang-format on
  return kKeys;
}

namespace {

SourceLoc At(const std::string& path, const toml::node& n) {
  return SourceLoc{path, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
}

std::string KeysOf(const std::string& table) {
  std::string out;
  for (const JobKey& k : JobKeys())
    if (k.table == table) out += (out.empty() ? "" : " ") + k.key;
  return out;
}

// The schema is the reader's list: a key JobKeys() does not document is refused before the
// table's own reads see it (so a key cannot be accepted without its line in the reference).
Status Documented(const std::string& path, const std::string& table, const std::string& key, const toml::node& v) {
  for (const JobKey& k : JobKeys())
    if (k.table == table && k.key == key) return {};
  const std::string where = table == "operation" ? "[[operation]]" : "[" + table + "]";
  return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in " + where + " (" + KeysOf(table) + ")", At(path, v));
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
  // [[x, y], ...] with n in [minN, maxN] (z_range: one pair given flat, [lo, hi]).
  Status Points(const toml::node& v, const std::string& key, std::vector<std::array<double, 2>>& out, size_t minN, size_t maxN) const {
    const toml::array* a = v.as_array();
    const Status bad(ErrorCode::kInvalidArgument,
                     "'" + key + "' must be " + (maxN == 1 ? std::string("[lo, hi]") : "[[x, y], ...] with at least " + std::to_string(minN) + " points"),
                     At(path, v));
    if (!a) return bad;
    out.clear();
    if (maxN == 1) {
      if (a->size() != 2) return bad;
      std::array<double, 2> p{};
      for (size_t k = 0; k < 2; ++k) GBUF_RETURN_IF_ERROR(Num(*a->get(k), key, p[k], -1e9, 1e9));
      out.push_back(p);
      return {};
    }
    if (a->size() < minN || a->size() > maxN) return bad;
    for (const toml::node& e : *a) {
      const toml::array* q = e.as_array();
      if (!q || q->size() != 2) return Status(ErrorCode::kInvalidArgument, "'" + key + "': each point must be [x, y]", At(path, e));
      std::array<double, 2> p{};
      for (size_t k = 0; k < 2; ++k) GBUF_RETURN_IF_ERROR(Num(*q->get(k), key, p[k], -1e6, 1e6));
      out.push_back(p);
    }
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
  if (q.is_absolute() || jobPath.empty()) return p;
  return (std::filesystem::path(jobPath).parent_path() / q).lexically_normal().string();
}

}  // namespace

int ParseWorkOffset(const std::string& s) {
  if (s.size() == 3 && (s[0] == 'G' || s[0] == 'g') && s[1] == '5' && s[2] >= '4' && s[2] <= '9') return s[2] - '4' + 1;
  return 0;
}

gbuf::Expected<std::array<double, 3>> OriginPoint(const std::string& origin, const std::array<double, 6>& stock,
                                                  const std::array<double, 6>& part) {
  if (origin == "model") return std::array<double, 3>{0, 0, 0};
  const std::string bad = "origin '" + origin + "' names no point: model, or stock- / part- then corner, front-left, "
                          "front-right, back-left, back-right or centre, then -top (default) or -bottom";
  const std::array<double, 6>* box = nullptr;
  std::string rest;
  if (origin.rfind("stock-", 0) == 0) box = &stock, rest = origin.substr(6);
  else if (origin.rfind("part-", 0) == 0) box = &part, rest = origin.substr(5);
  else return Status(ErrorCode::kInvalidArgument, bad);
  bool top = true;
  for (const char* z : {"-top", "-bottom"}) {
    const std::string zs(z);
    if (rest.size() > zs.size() && rest.compare(rest.size() - zs.size(), zs.size(), zs) == 0) {
      top = zs == "-top";
      rest.resize(rest.size() - zs.size());
      break;
    }
  }
  const auto& b = *box;
  const double cx = 0.5 * (b[0] + b[3]), cy = 0.5 * (b[1] + b[4]);
  // Front is least Y (the operator stands at -Y), left least X: the corner a probe finds first.
  std::array<double, 3> p{0, 0, top ? b[5] : b[2]};
  if (rest == "corner" || rest == "front-left") p[0] = b[0], p[1] = b[1];
  else if (rest == "front-right") p[0] = b[3], p[1] = b[1];
  else if (rest == "back-left") p[0] = b[0], p[1] = b[4];
  else if (rest == "back-right") p[0] = b[3], p[1] = b[4];
  else if (rest == "centre" || rest == "center") p[0] = cx, p[1] = cy;
  else return Status(ErrorCode::kInvalidArgument, bad);
  return p;
}

bool IsJobFile(const std::string& path) {
  auto t = ReadTomlFile(path);
  return t && (t->contains("job") || t->contains("operation"));
}

gbuf::Expected<JobSpec> LoadJob(const std::string& path, const std::string& dialectOverride) {
  auto bytes = gbuf::ReadFileBytes(path);
  if (!bytes) return bytes.status();
  return ParseJob(*bytes, path, dialectOverride);
}

gbuf::Expected<JobSpec> ParseJob(const std::string& text, const std::string& path, const std::string& dialectOverride) {
  auto parsed = ParseTomlText(text, path);
  if (!parsed) return parsed.status();
  const toml::table& t = *parsed;
  const Reader rd{path};
  JobSpec job;
  job.path = path;
  job.name = std::filesystem::path(path).parent_path().filename().string();
  for (auto&& [k, v] : t)
    if (k.str() != "job" && k.str() != "stock" && k.str() != "operation" && k.str() != "setup")
      return Status(ErrorCode::kInvalidArgument, "unknown key '" + std::string(k.str()) + "' (a job has [job], [stock], [setup] and [[operation]])", At(path, v));
  const toml::table* jt = t["job"].as_table();
  if (!jt) return Status(ErrorCode::kInvalidArgument, "no [job] table", SourceLoc{path, 1, 1});
  std::string dialect;
  PartRef& pr = job.partRef;
  SourceLoc pitchAt = At(path, *jt);
  for (auto&& [k, v] : *jt) {
    const std::string key(k.str());
    Status st_;
    GBUF_RETURN_IF_ERROR(Documented(path, "job", key, v));
    if (key == "part") { st_ = rd.Str(v, key, pr.path); }
    else if (key == "name") { st_ = rd.Str(v, key, job.name); }
    else if (key == "pitch") { st_ = rd.Num(v, key, job.pitchMm, 0.005, 10); pitchAt = At(path, v); }
    else if (key == "verify_pitch") { st_ = rd.Num(v, key, job.verifyPitchMm, 0.005, 10); }
    else if (key == "dialect") { st_ = rd.Str(v, key, dialect); }
    else if (key == "machine") { st_ = rd.Str(v, key, job.machineName); }
    else if (key == "tool_library") { st_ = rd.Str(v, key, job.toolLibraryPath); }
    else if (key == "chord_tolerance") { st_ = rd.Num(v, key, job.chordTolMm, 0, 1); }
    else if (key == "simplify_tolerance") { st_ = rd.Num(v, key, job.simplifyTolMm, 0, 1); }
    else if (key == "arc_tolerance") { st_ = rd.Num(v, key, job.arcTolMm, 0, 1); }
    else if (key == "clearance") { st_ = rd.Num(v, key, job.clearanceMm, 0.1, 1000); }
    else if (key == "exact_fn") { st_ = rd.Num(v, key, job.exactFn, 8, 1024); }
    else if (key == "deviation_normal") { st_ = rd.Bool(v, key, job.deviationNormal); }
    else if (key == "leave_tolerance") {
      st_ = rd.Num(v, key, job.leaveToleranceMm, -1, 100);
      if (st_.ok() && job.leaveToleranceMm < 0 && job.leaveToleranceMm != -1)
        st_ = Status(ErrorCode::kInvalidArgument, "'leave_tolerance' must be -1 (not checked) or in [0, 100]", At(path, v));
    }
    else if (key == "up") { st_ = rd.Choice(v, key, pr.up, {"z", "y"}); }
    else if (key == "scale") { st_ = rd.Num(v, key, pr.scale, 1e-6, 1e6); }
    else if (key == "fit") { st_ = rd.Num(v, key, pr.fitMm, 0, 1e5); }
    else if (key == "keep_holes") { st_ = rd.Bool(v, key, pr.keepHoles); }
    else if (key == "iso") { st_ = rd.Num(v, key, pr.iso, -1e30, 1e30); }
    else return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [job] (" + KeysOf("job") + ")", At(path, v));
    GBUF_RETURN_IF_ERROR(st_);
  }
  if (pr.path.empty()) return Status(ErrorCode::kInvalidArgument, "[job] needs 'part' (a mesh, CSG or volume file)", At(path, *jt));
  if (const toml::node* st = t.get("stock")) {
    const toml::table* s = st->as_table();
    if (!s) return Status(ErrorCode::kInvalidArgument, "'stock' must be a table", At(path, *st));
    for (auto&& [k, v] : *s) {
      const std::string key(k.str());
      Status st_;
      GBUF_RETURN_IF_ERROR(Documented(path, "stock", key, v));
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
        return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [stock] (" + KeysOf("stock") + ")", At(path, v));
      }
      GBUF_RETURN_IF_ERROR(st_);
    }
  }
  if (const toml::node* su = t.get("setup")) {
    const toml::table* s = su->as_table();
    if (!s) return Status(ErrorCode::kInvalidArgument, "'setup' must be a table", At(path, *su));
    for (auto&& [k, v] : *s) {
      const std::string key(k.str());
      Status st_;
      if (key == "work_offset") {
        std::string w;
        st_ = rd.Choice(v, key, w, {"G54", "G55", "G56", "G57", "G58", "G59"});
        if (st_.ok()) job.setup.workOffset = ParseWorkOffset(w);
      } else if (key == "origin") {
        st_ = rd.Str(v, key, job.setup.origin);
        // Checked on unit boxes: the name is what can be wrong here.
        if (st_.ok())
          if (auto o = OriginPoint(job.setup.origin, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}); !o)
            st_ = Status(o.status().code(), o.status().message(), At(path, v));
      } else if (key == "retract") {
        st_ = rd.Num(v, key, job.setup.retractMm, 0, 100);
      } else if (key == "park") {
        st_ = rd.Bool(v, key, job.setup.park);
      } else if (key == "coolant") {
        st_ = rd.Choice(v, key, job.setup.coolant, {"flood", "mist", "off"});
      } else if (key == "helical_arcs") {
        st_ = rd.Bool(v, key, job.setup.helicalArcs);
      } else {
        return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [setup] (" + KeysOf("setup") + ")", At(path, v));
      }
      GBUF_RETURN_IF_ERROR(st_);
    }
  }
  std::optional<ToolLibrary> lib;
  if (!job.toolLibraryPath.empty()) {
    auto l = LoadToolLibrary(Resolve(path, job.toolLibraryPath));
    if (!l) return l.status();
    lib = std::move(*l);
  }
  if (!job.machineName.empty()) {
    const std::string r = Resolve(path, job.machineName);
    std::error_code ec;
    auto mm = LoadMachine(std::filesystem::exists(r, ec) ? r : job.machineName);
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
  std::vector<SourceLoc> opAt;
  for (const toml::node& node : *ops) {
    const toml::table* ot = node.as_table();
    if (!ot) return Status(ErrorCode::kInvalidArgument, "'operation' must be a table ([[operation]])", At(path, node));
    OperationSpec op;
    std::string strategy, pattern, direction, entry;
    std::optional<double> number;
    bool stepoverGiven = false, stepdownGiven = false;
    SourceLoc pitchKey = At(path, node);
    for (auto&& [k, v] : *ot) {
      const std::string key(k.str());
      double d = 0;
      Status st_;
      GBUF_RETURN_IF_ERROR(Documented(path, "operation", key, v));
      if (key == "name") { st_ = rd.Str(v, key, op.name); }
      else if (key == "strategy") {
        st_ = rd.Choice(v, key, strategy, {"raster", "waterline", "steep_shallow", "roughing", "rest", "pencil", "facing", "contour", "pocket",
                                           "drill", "chamfer", "engrave"});
      }
      else if (key == "tool") { st_ = rd.Str(v, key, op.toolText); }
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
      else if (key == "coolant") { st_ = rd.Choice(v, key, op.coolant, {"flood", "mist", "off"}); }
      else if (key == "pitch") { st_ = rd.Num(v, key, op.pitchMm, 0.005, 10); pitchKey = At(path, v); }
      else if (key == "boundary") { st_ = rd.Choice(v, key, op.boundaryKind, {"silhouette", "heights", "polygon", "holes"}); }
      else if (key == "z_range") {
        std::vector<std::array<double, 2>> r;
        st_ = rd.Points(v, key, r, 1, 1);
        if (st_.ok()) op.boundaryZLo = r[0][0], op.boundaryZHi = r[0][1];
        if (st_.ok() && !(op.boundaryZLo <= op.boundaryZHi)) st_ = Status(ErrorCode::kInvalidArgument, "'z_range' must be [lo, hi] with lo <= hi", At(path, v));
      }
      else if (key == "polygon") { st_ = rd.Points(v, key, op.boundaryPolygon, 3, 100000); }
      else if (key == "boundary_offset") { st_ = rd.Num(v, key, op.boundaryOffsetMm, -1000, 1000); }
      else if (key == "containment") {
        std::string c;
        st_ = rd.Choice(v, key, c, {"center", "inside", "outside"});
        op.containment = c == "inside" ? cam::Containment::kInside : c == "outside" ? cam::Containment::kOutside : cam::Containment::kCenter;
      }
      else if (key == "z") { st_ = rd.Num(v, key, op.zMm, -1e6, 1e6); }
      else if (key == "overlap_pct") { st_ = rd.Num(v, key, op.overlapPct, 0, 90); }
      else if (key == "side") { st_ = rd.Choice(v, key, op.side, {"outside", "inside"}); }
      else if (key == "tabs") { st_ = rd.Num(v, key, d, 0, 100); op.tabs = static_cast<int>(d); }
      else if (key == "tab_width") { st_ = rd.Num(v, key, op.tabWidthMm, 0.1, 1000); }
      else if (key == "tab_height") { st_ = rd.Num(v, key, op.tabHeightMm, 0.01, 1000); }
      else if (key == "lead_radius") { st_ = rd.Num(v, key, op.leadRadiusMm, 0, 100); }
      else if (key == "cycle") {
        std::string c;
        st_ = rd.Choice(v, key, c, {"drill", "peck", "spot"});
        op.drillCycle = c == "peck" ? cam::DrillKind::kPeck : c == "spot" ? cam::DrillKind::kSpot : cam::DrillKind::kDrill;
      }
      else if (key == "peck") { st_ = rd.Num(v, key, op.peckMm, 0.01, 100); }
      else if (key == "dwell") { st_ = rd.Num(v, key, op.dwellS, 0, 60); }
      else if (key == "breakthrough") { st_ = rd.Num(v, key, op.breakthroughMm, 0, 100); }
      else if (key == "spot_depth") { st_ = rd.Num(v, key, op.spotDepthMm, 0.01, 100); }
      else if (key == "hole_min") { st_ = rd.Num(v, key, op.holeMinMm, 0, 1000); }
      else if (key == "hole_max") { st_ = rd.Num(v, key, op.holeMaxMm, 0, 1000); }
      else if (key == "chamfer_width") { st_ = rd.Num(v, key, op.chamferWidthMm, 0.01, 100); }
      else if (key == "edge_z") { st_ = rd.Num(v, key, op.edgeZMm, -1e6, 1e6); }
      else if (key == "extra_depth") { st_ = rd.Num(v, key, op.extraDepthMm, 0, 100); }
      else if (key == "path") { st_ = rd.Points(v, key, op.path, 2, 100000); }
      else if (key == "cl") {
        std::string m;
        st_ = rd.Choice(v, key, m, {"exact", "certified", "sampled"});
        if (st_.ok()) op.cl = *cam::ParseClKind(m);
      }
      else return Status(ErrorCode::kInvalidArgument, "unknown key '" + key + "' in [[operation]] (" + KeysOf("operation") + ")", At(path, v));
      GBUF_RETURN_IF_ERROR(st_);
    }
    const SourceLoc here = At(path, node);
    if (strategy.empty()) return Status(ErrorCode::kInvalidArgument, "[[operation]] needs 'strategy'", here);
    if (op.toolText.empty()) return Status(ErrorCode::kInvalidArgument, "[[operation]] needs 'tool'", here);
    op.strategy = strategy == "raster" ? Strategy::kRaster : strategy == "waterline" ? Strategy::kWaterline
                : strategy == "steep_shallow" ? Strategy::kSteepShallow : strategy == "roughing" ? Strategy::kRoughing
                : strategy == "rest" ? Strategy::kRest : strategy == "pencil" ? Strategy::kPencil
                : strategy == "facing" ? Strategy::kFacing : strategy == "contour" ? Strategy::kContour
                : strategy == "pocket" ? Strategy::kPocket : strategy == "drill" ? Strategy::kDrill
                : strategy == "chamfer" ? Strategy::kChamfer : Strategy::kEngrave;
    auto c = ResolveTool(op.toolText, lib ? &*lib : nullptr);
    if (!c) return Status(c.status().code(), c.status().message(), here);
    op.tool = *c;
    const std::string& tool = op.toolText;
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
    const bool clearing = op.strategy == Strategy::kRoughing || op.strategy == Strategy::kPocket;
    if (!stepoverGiven)
      op.stepoverMm = clearing ? 0.4 * D : op.strategy == Strategy::kFacing ? (1 - 0.01 * op.overlapPct) * D : 0.1 * D;
    if (!stepdownGiven) op.stepdownMm = clearing || op.strategy == Strategy::kFacing || op.strategy == Strategy::kContour ? 0.5 * D : 0.05 * D;
    // The 2-D operations' own checks.
    if (op.boundaryKind == "polygon" && op.boundaryPolygon.empty())
      return Status(ErrorCode::kInvalidArgument, "boundary = \"polygon\" needs 'polygon' = [[x, y], ...]", here);
    if (!op.boundaryPolygon.empty() && op.boundaryKind != "polygon")
      return Status(ErrorCode::kInvalidArgument, "'polygon' is given but boundary is not \"polygon\"", here);
    if (op.strategy == Strategy::kEngrave && op.path.empty()) return Status(ErrorCode::kInvalidArgument, "engrave needs 'path' = [[x, y], ...]", here);
    if (op.strategy == Strategy::kEngrave && std::isnan(op.zMm)) op.zMm = 0.2;
    if (op.strategy == Strategy::kEngrave && !(op.zMm > 0))
      return Status(ErrorCode::kInvalidArgument, "engrave: 'z' is the depth below the part's top and must be > 0", here);
    // A pocket of the through holes has no floor for a ball to leave scallops on (its
    // break-through takes the ball's full diameter below the stock's floor): a ball may cut it.
    const bool throughPocket = op.strategy == Strategy::kPocket && op.boundaryKind == "holes" && op.tool.kind == cam::CutterKind::kBall;
    if ((op.strategy == Strategy::kFacing || op.strategy == Strategy::kPocket || op.strategy == Strategy::kContour) &&
        op.tool.kind != cam::CutterKind::kFlat && op.tool.kind != cam::CutterKind::kBull && !throughPocket)
      return Status(ErrorCode::kInvalidArgument, std::string(StrategyName(op.strategy)) +
                                                     " needs a flat or bull tool (a pocket with boundary = \"holes\" also a ball)", here);
    if (op.strategy == Strategy::kPocket && op.breakthroughMm < 0) op.breakthroughMm = 0;
    if (op.strategy == Strategy::kPocket && op.breakthroughMm > 0 && !std::isnan(op.zMm))
      return Status(ErrorCode::kInvalidArgument, "pocket: give 'z' (the deepest level) or 'breakthrough' (below the stock's floor), not both", here);
    if (op.strategy == Strategy::kChamfer && op.tool.kind != cam::CutterKind::kVee)
      return Status(ErrorCode::kInvalidArgument, "chamfer needs a V tool (vee:D:ANGLE)", here);
    if (op.strategy == Strategy::kDrill && op.tool.kind != cam::CutterKind::kFlat && op.tool.kind != cam::CutterKind::kVee)
      return Status(ErrorCode::kInvalidArgument, "drill needs a flat (a flat-bottom drill) or V tool (a pointed drill, vee:D:118; a spot drill, vee:D:90)", here);
    if (op.strategy == Strategy::kDrill) {
      const bool spot = op.drillCycle == cam::DrillKind::kSpot;
      if (op.holeMinMm < 0) op.holeMinMm = spot ? 0 : std::max(0.0, D - 0.25);
      if (op.holeMaxMm < 0) op.holeMaxMm = spot ? 1000 : D + 0.25;
      if (op.breakthroughMm < 0)
        op.breakthroughMm = spot || op.tool.kind != cam::CutterKind::kVee ? 0 : 0.5 * D / std::tan(0.5 * op.tool.angleDeg * M_PI / 180) + 0.2;
      if (!(op.holeMinMm <= op.holeMaxMm)) return Status(ErrorCode::kInvalidArgument, "hole_min is above hole_max", here);
    }
    if (op.strategy == Strategy::kContour && op.side == "inside" && op.tabs > 0)
      return Status(ErrorCode::kInvalidArgument, "contour: tabs hold a part cut free from the outside (side = \"outside\")", here);
    if (op.stepoverMm > D)
      return Status(ErrorCode::kInvalidArgument, "stepover " + gbuf::FormatFixed(op.stepoverMm, 3) + " mm exceeds the tool diameter " + gbuf::FormatFixed(D, 3) + " mm", here);
    if (op.scallopMm > 0 && op.tool.kind != cam::CutterKind::kBall && op.tool.kind != cam::CutterKind::kBull)
      return Status(ErrorCode::kInvalidArgument, "'scallop' (constant scallop) needs a ball or bull tool", here);
    if (op.strategy == Strategy::kRoughing && op.tool.kind != cam::CutterKind::kFlat && op.tool.kind != cam::CutterKind::kBull &&
        op.tool.kind != cam::CutterKind::kBall)
      return Status(ErrorCode::kInvalidArgument, "roughing needs a flat, bull or ball tool", here);
    if (op.strategy == Strategy::kRoughing && op.stepdownMm > op.tool.fluteLengthMm)
      return Status(ErrorCode::kInvalidArgument, "stepdown " + gbuf::FormatFixed(op.stepdownMm, 3) + " mm is deeper than the flutes of " +
                                                     op.tool.Spec() + ": the shank would cut", here);
    if (op.strategy == Strategy::kRest && job.ops.empty())
      return Status(ErrorCode::kInvalidArgument, "a rest operation needs an earlier operation (it machines what that one left)", here);
    // Every operation's pitch against its own tool: a coarser pitch misses features between samples.
    const double pitch = op.pitchMm > 0 ? op.pitchMm : job.pitchMm;
    if (pitch > op.tool.radius())
      return Status(ErrorCode::kInvalidArgument, "pitch " + gbuf::FormatFixed(pitch, 4) + " mm (" + (op.pitchMm > 0 ? "the operation's" : "the job's") +
                                                     ") is coarser than the radius of tool " + op.tool.Spec() + " of operation '" + op.name + "'",
                    op.pitchMm > 0 ? pitchKey : pitchAt);
    opAt.push_back(here);
    job.ops.push_back(op);
  }
  if (pr.path == "builtin:relief") {
    job.part = MakePart(DemoPart(0.25), "built-in demo relief (90 x 60 mm plate)");
  } else {
    auto part = LoadPart(Resolve(path, pr.path), pr.Placement(), !pr.keepHoles, pr.iso);
    if (!part) return part.status();
    job.part = std::move(part).value();
  }
  for (size_t i = 0; i < job.ops.size(); ++i)
    if (job.ops[i].cl == cam::ClKind::kExact && job.part.kind == PartKind::kVolume)
      return Status(ErrorCode::kInvalidArgument, "operation '" + job.ops[i].name + "': cl = \"exact\" needs a mesh or CSG part, not a volume", opAt[i]);
  return job;
}

namespace {

// The shortest decimal that reads back as the same double (never exponent notation in TOML
// when it can be avoided: fixed for the magnitudes jobs use).
std::string Num(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15) return gbuf::FormatFixed(v, 1);
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed);
  return std::string(buf, r.ptr);
}

std::string Quote(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}

std::string Rel(const std::string& p, const std::string& relativeTo) {
  if (relativeTo.empty() || p.empty() || p.rfind("builtin:", 0) == 0) return p;
  std::error_code ec;
  const std::filesystem::path abs = std::filesystem::absolute(p, ec);
  const std::filesystem::path base = std::filesystem::absolute(relativeTo, ec);
  return abs.lexically_normal().lexically_relative(base.lexically_normal()).string();
}

}  // namespace

std::string JobToml(const JobSpec& job, const std::string& relativeTo) {
  // Paths in `job` are relative to job.path's folder; written relative to `relativeTo`.
  auto path = [&](const std::string& p) {
    if (p.empty() || p.rfind("builtin:", 0) == 0) return p;
    return relativeTo.empty() ? p : Rel(Resolve(job.path, p), relativeTo);
  };
  std::string s = "# gbcam job: every key explicit (gbcam mill JOB.toml --out DIR runs it)\n[job]\n";
  s += "name = " + Quote(job.name) + "\n";
  s += "part = " + Quote(path(job.partRef.path)) + "\n";
  s += "up = " + Quote(job.partRef.up) + "\n";
  s += "scale = " + Num(job.partRef.scale) + "\n";
  s += "fit = " + Num(job.partRef.fitMm) + "\n";
  s += std::string("keep_holes = ") + (job.partRef.keepHoles ? "true" : "false") + "\n";
  if (!std::isnan(job.partRef.iso)) s += "iso = " + Num(job.partRef.iso) + "\n";
  s += "pitch = " + Num(job.pitchMm) + "\n";
  s += "verify_pitch = " + Num(job.verifyPitchMm > 0 ? job.verifyPitchMm : job.pitchMm) + "\n";
  s += "dialect = " + Quote(job.dialect) + "\n";
  if (!job.machineName.empty()) {
    std::error_code ec;
    const std::string r = Resolve(job.path, job.machineName);
    s += "machine = " + Quote(std::filesystem::exists(r, ec) ? path(job.machineName) : job.machineName) + "\n";
  }
  if (!job.toolLibraryPath.empty()) s += "tool_library = " + Quote(path(job.toolLibraryPath)) + "\n";
  s += "chord_tolerance = " + Num(job.chordTolMm) + "\n";
  s += "simplify_tolerance = " + Num(job.simplifyTolMm) + "\n";
  s += "arc_tolerance = " + Num(job.arcTolMm) + "\n";
  s += "clearance = " + Num(job.clearanceMm) + "\n";
  s += "exact_fn = " + Num(job.exactFn) + "\n";
  if (job.deviationNormal) s += "deviation_normal = true\n";
  s += "leave_tolerance = " + Num(job.leaveToleranceMm) + "\n";
  s += "\n[stock]\n";
  if (job.stockBox) {
    const auto& b = *job.stockBox;
    s += "box = [" + Num(b[0]) + ", " + Num(b[1]) + ", " + Num(b[2]) + ", " + Num(b[3]) + ", " + Num(b[4]) + ", " + Num(b[5]) + "]\n";
  } else {
    s += "margin = " + Num(job.stockMarginMm) + "\nabove = " + Num(job.stockAboveMm) + "\n";
  }
  s += "\n[setup]\n";
  s += "work_offset = \"G" + std::to_string(53 + job.setup.workOffset) + "\"\n";
  s += "origin = " + Quote(job.setup.origin) + "\n";
  s += "retract = " + Num(job.setup.retractMm) + "\n";
  s += std::string("park = ") + (job.setup.park ? "true" : "false") + "\n";
  s += "coolant = " + Quote(job.setup.coolant) + "\n";
  s += std::string("helical_arcs = ") + (job.setup.helicalArcs ? "true" : "false") + "\n";
  for (const OperationSpec& op : job.ops) {
    s += "\n[[operation]]\n";
    s += "name = " + Quote(op.name) + "\n";
    s += std::string("strategy = ") + Quote(StrategyName(op.strategy)) + "\n";
    s += "tool = " + Quote(op.toolText.empty() ? op.tool.Spec() : op.toolText) + "\n";
    s += "tool_number = " + std::to_string(op.toolNumber) + "\n";
    s += "feed = " + Num(op.feed) + "\nplunge_feed = " + Num(op.plunge) + "\nrpm = " + Num(op.rpm) + "\n";
    if (op.cl) s += std::string("cl = ") + Quote(cam::ClKindName(*op.cl)) + "\n";
    if (op.pitchMm > 0) s += "pitch = " + Num(op.pitchMm) + "\n";
    s += "stepover = " + Num(op.stepoverMm) + "\nstepdown = " + Num(op.stepdownMm) + "\n";
    s += "stock_to_leave = " + Num(op.stockToLeaveMm) + "\nstock_to_leave_axial = " + Num(op.stockToLeaveAxialMm) + "\n";
    s += "angle = " + Num(op.angleDeg) + "\n";
    s += std::string("pattern = ") + (op.zigzag ? "\"zigzag\"" : "\"oneway\"") + "\n";
    s += std::string("direction = ") + (op.climb ? "\"climb\"" : "\"conventional\"") + "\n";
    s += "scallop = " + Num(op.scallopMm) + "\nsteep_angle = " + Num(op.steepAngleDeg) + "\noverlap = " + Num(op.overlapMm) + "\n";
    s += std::string("floors = ") + (op.floors ? "true" : "false") + "\n";
    s += std::string("entry = ") + (op.entry == cam::Entry::kRamp ? "\"ramp\"" : op.entry == cam::Entry::kPlunge ? "\"plunge\"" : "\"helix\"") + "\n";
    s += "ramp_angle = " + Num(op.rampAngleDeg) + "\nhelix_radius = " + Num(op.helixRadiusMm) + "\n";
    s += std::string("plunge = ") + (op.toolPlunges ? "true" : "false") + "\n";
    s += "threshold = " + Num(op.restThresholdMm) + "\n";
    s += std::string("pencil = ") + (op.pencil ? "true" : "false") + "\n";
    s += "pencil_kink = " + Num(op.pencilKinkDeg) + "\n";
    if (!op.coolant.empty()) s += "coolant = " + Quote(op.coolant) + "\n";
    auto points = [&](const std::vector<std::array<double, 2>>& v) {
      std::string o = "[";
      for (size_t k = 0; k < v.size(); ++k) o += (k ? ", [" : "[") + Num(v[k][0]) + ", " + Num(v[k][1]) + "]";
      return o + "]";
    };
    if (!op.boundaryKind.empty()) {
      s += "boundary = " + Quote(op.boundaryKind) + "\n";
      if (op.boundaryKind == "heights") s += "z_range = [" + Num(op.boundaryZLo) + ", " + Num(op.boundaryZHi) + "]\n";
      if (op.boundaryKind == "polygon") s += "polygon = " + points(op.boundaryPolygon) + "\n";
      s += "boundary_offset = " + Num(op.boundaryOffsetMm) + "\n";
      s += std::string("containment = ") + Quote(cam::ContainmentName(op.containment)) + "\n";
    }
    switch (op.strategy) {
      case Strategy::kFacing:
        if (!std::isnan(op.zMm)) s += "z = " + Num(op.zMm) + "\n";
        s += "overlap_pct = " + Num(op.overlapPct) + "\n";
        break;
      case Strategy::kContour:
        if (!std::isnan(op.zMm)) s += "z = " + Num(op.zMm) + "\n";
        s += "side = " + Quote(op.side) + "\ntabs = " + std::to_string(op.tabs) + "\ntab_width = " + Num(op.tabWidthMm) +
             "\ntab_height = " + Num(op.tabHeightMm) + "\nlead_radius = " + Num(op.leadRadiusMm) + "\n";
        break;
      case Strategy::kPocket:
        if (!std::isnan(op.zMm)) s += "z = " + Num(op.zMm) + "\n";
        else s += "breakthrough = " + Num(std::max(0.0, op.breakthroughMm)) + "\n";
        break;
      case Strategy::kDrill:
        s += std::string("cycle = ") + Quote(cam::DrillKindName(op.drillCycle)) + "\npeck = " + Num(op.peckMm) + "\ndwell = " + Num(op.dwellS) +
             "\nbreakthrough = " + Num(op.breakthroughMm) + "\nspot_depth = " + Num(op.spotDepthMm) + "\nhole_min = " + Num(op.holeMinMm) +
             "\nhole_max = " + Num(op.holeMaxMm) + "\n";
        break;
      case Strategy::kChamfer:
        s += "chamfer_width = " + Num(op.chamferWidthMm) + "\n";
        if (!std::isnan(op.edgeZMm)) s += "edge_z = " + Num(op.edgeZMm) + "\n";
        s += "extra_depth = " + Num(op.extraDepthMm) + "\n";
        break;
      case Strategy::kEngrave:
        s += "z = " + Num(op.zMm) + "\npath = " + points(op.path) + "\n";
        break;
      default: break;
    }
  }
  return s;
}

gbuf::Expected<std::string> MillJobToml(const MillOptions& o, const std::string& relativeTo) {
  JobSpec job;
  job.path = "";  // paths as given (relative to the working folder)
  job.name = std::filesystem::path(o.part.path).stem().string();
  job.partRef = o.part;
  job.pitchMm = o.pitchMm;
  job.verifyPitchMm = o.verifyPitch;
  job.machineName = o.machine;
  job.toolLibraryPath = o.toolLibrary;
  // The dialect: the flag's, else the machine's (ParseJob resolves it; written explicitly here).
  if (!o.dialect.empty()) {
    job.dialect = o.dialect;
  } else if (!o.machine.empty()) {
    auto m = LoadMachine(o.machine);
    if (!m) return m.status();
    job.dialect = m->dialect;
  }
  // Defaults within the machine's limits (a 10 000 rpm, 1000 mm/min router gets those); a value
  // given on the command line is kept, and the post refuses it if the machine cannot.
  double rpm = o.rpm, feed = o.feed, plunge = o.plunge;
  if (!o.machine.empty()) {
    auto m = LoadMachine(o.machine);
    if (!m) return m.status();
    if (!o.rpmGiven) rpm = std::clamp(rpm, m->minRpm, m->maxRpm);
    if (!o.feedGiven) feed = std::min(feed, m->maxFeedMmPerMin);
    if (!o.plungeGiven) plunge = std::min(plunge, feed);
  }
  job.setup.workOffset = ParseWorkOffset(o.workOffset);
  if (job.setup.workOffset == 0) return Status(ErrorCode::kInvalidArgument, "--work-offset must be G54 .. G59, got '" + o.workOffset + "'");
  job.setup.origin = o.origin;
  if (auto p = OriginPoint(o.origin, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}); !p) return p.status();
  job.chordTolMm = o.chordTol;
  job.simplifyTolMm = o.simplifyTol;
  job.arcTolMm = o.arcTol;
  job.clearanceMm = o.clearance;
  job.exactFn = o.exactFn;
  job.stockMarginMm = o.stockMargin;
  job.stockAboveMm = o.stockAbove;
  std::optional<cam::ClKind> cl;
  if (!o.cl.empty()) {
    auto k = cam::ParseClKind(o.cl);
    if (!k) return k.status();
    cl = *k;
  }
  std::optional<ToolLibrary> lib;
  if (!o.toolLibrary.empty()) {
    auto l = LoadToolLibrary(o.toolLibrary);
    if (!l) return l.status();
    lib = std::move(*l);
  }
  auto finishTool = ResolveTool(o.tool, lib ? &*lib : nullptr);
  if (!finishTool) return finishTool.status();
  // A finishing tool given without its flute length (a spec with no flute=): flutes as long as
  // the stock is tall, written into the job (so --print-job shows it). A real tool shorter than
  // the part's walls would rub its shank on what the roughing leaves on them; with flute= the
  // verification checks exactly that.
  std::string finishText = o.tool;
  // The part's through holes (issue 24's verdict: a rough and a raster never cut them): found in
  // its depth at the job's pitch, as the runner finds them. Built-in parts have none.
  std::optional<Part> part;
  std::vector<cam::HoleRegion> holes;
  if (o.part.path.rfind("builtin:", 0) != 0) {
    auto p = LoadPart(o.part.path, o.part.Placement(), !o.part.keepHoles, o.part.iso);
    if (!p) return p.status();
    part = std::move(*p);
    const auto& b = part->stats.bounds;
    const gbuf::Grid g = gbuf::Grid::Covering(b.min.x() - o.stockMargin, b.min.y() - o.stockMargin, b.max.x() + o.stockMargin,
                                              b.max.y() + o.stockMargin, o.pitchMm, 2 * o.pitchMm);
    GBUF_RETURN_IF_ERROR(g.Validate(int64_t{64} << 20));
    holes = cam::ThroughHoleRegions(RenderPart(*part, g).depth);
  }
  // How far a hole pocket cuts below the stock's floor: 0.5 mm into the spoilboard, so no skin is
  // left at the floor, plus a ball's or bull's corner radius, so its full diameter reaches below
  // the floor and the wall stands straight down to it.
  auto breakthrough = [](const cam::Cutter& t) {
    const double corner = t.kind == cam::CutterKind::kBall ? t.radius() : t.kind == cam::CutterKind::kBull ? t.cornerRadiusMm : 0;
    return corner + 0.5;
  };
  auto fits = [&](const cam::Cutter& t) {
    int64_t k = 0;
    const bool pockets = t.kind == cam::CutterKind::kFlat || t.kind == cam::CutterKind::kBull || t.kind == cam::CutterKind::kBall;
    for (const cam::HoleRegion& hr : holes) k += pockets && cam::ToolFitsHole(hr, t.diameterMm, o.pitchMm);
    return k;
  };
  if (!lib && o.tool.find("flute=") == std::string::npos && part) {
    // Flutes down to the hole pocket's break-through where it will cut with this tool.
    const double height = part->stats.bounds.size().z() + o.stockAbove + (fits(*finishTool) > 0 ? breakthrough(*finishTool) : 0);
    if (height > finishTool->fluteLengthMm) {
      finishText += ",flute=" + Num(std::ceil(height));
      auto t = ResolveTool(finishText, nullptr);
      if (!t) return t.status();
      finishTool = std::move(t);
    }
  }
  if (o.rough) {
    OperationSpec r;
    r.name = "rough";
    r.strategy = Strategy::kRoughing;
    // Roughing with the finishing tool by default: the same tool (its flutes as the finish has them).
    r.toolText = o.roughTool.empty() ? finishText : o.roughTool;
    auto rt = ResolveTool(r.toolText, lib ? &*lib : nullptr);
    if (!rt) return rt.status();
    r.tool = *rt;
    r.toolNumber = 1;
    const double D = rt->diameterMm;
    r.stepdownMm = o.roughStepdownMm > 0 ? o.roughStepdownMm : 0.5 * D;
    r.stepoverMm = o.roughStepoverMm > 0 ? o.roughStepoverMm : 0.4 * D;
    r.stockToLeaveMm = r.stockToLeaveAxialMm = o.roughAllowanceMm + o.stockToLeaveMm;
    r.feed = feed;
    r.plunge = plunge;
    r.rpm = rpm;
    r.cl = cl;
    job.ops.push_back(r);
  }
  // A tool's number: that of an earlier operation with the same tool, else the next free one.
  auto numberFor = [&](const std::string& text) {
    int next = 1;
    for (const OperationSpec& op : job.ops) {
      if (op.toolText == text) return op.toolNumber;
      next = std::max(next, op.toolNumber + 1);
    }
    return next;
  };
  // The through holes: a pocket inside them after the roughing, down through the stock's floor by
  // the break-through, entering by helix (or a ramp where the hole is too narrow for one). A CAM
  // engineer bores such holes as an operation of their own, on the holes only, rather than let a
  // 3-D roughing dive to the floor everywhere; the job file shows it and can drop or change it.
  // The tool: of the roughing's and the finish's, the one that fits the most holes, then the
  // smaller (it reaches further into a hole's corners and keyways), then the roughing's. Holes
  // neither fits stay uncut, and the job's verdict names them.
  {
    std::vector<std::pair<std::string, cam::Cutter>> cands;
    if (o.rough) cands.emplace_back(job.ops[0].toolText, job.ops[0].tool);
    cands.emplace_back(finishText, *finishTool);
    size_t best = 0;
    for (size_t k = 1; k < cands.size(); ++k)
      if (fits(cands[k].second) > fits(cands[best].second) ||
          (fits(cands[k].second) == fits(cands[best].second) && cands[k].second.diameterMm < cands[best].second.diameterMm))
        best = k;
    if (fits(cands[best].second) > 0) {
      const cam::Cutter& t = cands[best].second;
      OperationSpec hp;
      hp.name = "holes";
      hp.strategy = Strategy::kPocket;
      hp.toolText = cands[best].first;
      hp.tool = t;
      hp.toolNumber = numberFor(hp.toolText);
      hp.boundaryKind = "holes";
      hp.containment = cam::Containment::kCenter;  // the CL map keeps the tool off the hole's wall
      hp.breakthroughMm = breakthrough(t);
      hp.stepdownMm = o.roughStepdownMm > 0 ? o.roughStepdownMm : 0.5 * t.diameterMm;
      hp.stepoverMm = o.roughStepoverMm > 0 ? std::min(o.roughStepoverMm, t.diameterMm) : 0.4 * t.diameterMm;
      hp.stockToLeaveMm = hp.stockToLeaveAxialMm = o.stockToLeaveMm;
      hp.entry = cam::Entry::kHelix;
      hp.feed = feed;
      hp.plunge = plunge;
      hp.rpm = rpm;
      hp.cl = cl;
      job.ops.push_back(hp);
    }
  }
  OperationSpec f;
  f.name = "finish";
  if (o.finish == "raster") f.strategy = Strategy::kRaster;
  else if (o.finish == "waterline") f.strategy = Strategy::kWaterline;
  else if (o.finish == "steep_shallow") f.strategy = Strategy::kSteepShallow;
  else return Status(ErrorCode::kInvalidArgument, "--finish must be steep_shallow, raster or waterline, got '" + o.finish + "'");
  f.toolText = finishText;
  f.tool = *finishTool;
  f.toolNumber = numberFor(finishText);
  f.stepoverMm = o.stepoverMm;
  f.stepdownMm = 0.05 * finishTool->diameterMm;
  f.stockToLeaveMm = f.stockToLeaveAxialMm = o.stockToLeaveMm;
  f.zigzag = !o.oneWay;
  f.feed = feed;
  f.plunge = plunge;
  f.rpm = rpm;
  f.cl = cl;
  job.ops.push_back(f);
  return JobToml(job, relativeTo);
}

gbuf::Expected<std::string> DemoJobToml(double pitchMm, const std::string& dialect, const std::string& machine) {
  MillOptions o;
  o.part.path = "builtin:relief";
  o.tool = "ball:6";
  o.roughTool = "flat:6";
  o.stepoverMm = 0.6;
  o.pitchMm = pitchMm;
  o.dialect = dialect;
  o.machine = machine;
  auto text = MillJobToml(o);
  if (!text) return text;
  // Its name, not the part path's stem.
  const std::string from = "name = \"relief\"";
  if (const size_t at = text->find(from); at != std::string::npos) text->replace(at, from.size(), "name = \"demo\"");
  return text;
}

}  // namespace jobs

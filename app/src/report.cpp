// report.json (the only translation unit that includes nlohmann/json: ~7 CPU-s to compile). The
// job report's schema: cam/jobs/REPORT.md.
#include <nlohmann/json.hpp>

#include <cmath>

#include "commands.h"
#include "job_outputs.h"
#include "jobs/verify.h"

namespace app {

namespace {

using Json = nlohmann::ordered_json;

Json Bbox(const gbuf::Bbox3& b) {
  return Json{{"min", {b.min.x(), b.min.y(), b.min.z()}}, {"max", {b.max.x(), b.max.y(), b.max.z()}}};
}

// A figure that may be unbounded: null with the reason instead of a number that means nothing.
Json Bound(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

namespace {

Json DeviationJson(const cam::DeviationStats& d) {
  return Json{{"pixels_compared", d.pixels},       {"max_gouge_mm", d.maxGougeMm},
              {"max_gouge_at", {d.gougeX, d.gougeY}}, {"gouge_pixels", d.gougePixels},
              {"max_leftover_mm", d.maxLeftoverMm}, {"p95_leftover_mm", d.p95LeftoverMm},
              {"mean_leftover_mm", d.meanLeftoverMm}};
}

Json ToolJson(int number, const cam::Cutter& c) {
  return Json{{"number", number},
              {"spec", c.Spec()},
              {"diameter_mm", c.diameterMm},
              {"flutes", c.flutes},
              {"flute_length_mm", c.HasShank() ? Json(c.fluteLengthMm) : Json(nullptr)},
              {"shank_diameter_mm", 2 * c.shankRadius()},
              {"reach_mm", std::isfinite(c.reachMm) ? Json(c.reachMm) : Json(nullptr)},
              {"holder_diameter_mm", c.HasHolder() ? Json(c.holderDiameterMm) : Json(nullptr)}};
}

// The figures of one verified program.
Json RunJson(const jobs::VerifyJob& job, const jobs::VerifyRun& r) {
  Json j;
  const toolpath::ToolpathStats st = r.toolpath.Stats(job.machine.rapidMmPerMin);
  j["program"] = {{"path", r.path}, {"lines", r.lines}, {"moves", st.moves}, {"feed_length_mm", st.feedLengthMm},
                  {"rapid_length_mm", st.rapidLengthMm}, {"warnings", r.warnings}};
  j["passed"] = !r.Failed();
  if (r.hasPart) {
    j["max_gouge_mm"] = r.deviation.maxGougeMm;
    j["max_leftover_mm"] = r.deviation.maxLeftoverMm;
    j["p95_leftover_mm"] = r.deviation.p95LeftoverMm;
  } else {
    j["max_gouge_mm"] = nullptr;
    j["max_leftover_mm"] = nullptr;
    j["p95_leftover_mm"] = nullptr;
  }
  j["removed_volume_mm3"] = r.sim.removedMm3;
  j["cycle_time_s"] = r.time.totalS;
  j["naive_cycle_time_s"] = r.time.naiveS;
  Json cols = Json::array();
  for (const cam::Collision& c : r.sim.collisions)
    cols.push_back({{"kind", cam::CollisionKindName(c.kind)}, {"move", c.move}, {"line", c.line},
                    {"at", {c.x, c.y}}, {"depth_mm", c.depthMm}});
  j["collisions"] = cols;
  j["shank_checked"] = r.sim.shankChecked;
  j["holder_checked"] = r.sim.holderChecked;
  if (r.hasPart) {
    j["deviation"] = DeviationJson(r.deviation);
    j["deviation"]["gouge_tolerance_mm"] = job.gougeTolMm;
    j["scallop"] = {{"note", "leftover where the program cut, farther than a tool radius from stock it left uncut: "
                             "the cusps between passes, not uncut stock nor the tool's flank beside it"},
                    {"pixels", r.scallop.pixels},
                    {"max_mm", r.scallop.maxLeftoverMm},
                    {"p95_mm", r.scallop.p95LeftoverMm},
                    {"mean_mm", r.scallop.meanLeftoverMm}};
    Json gs = Json::array();
    for (const cam::Gouge& g : r.gouges)
      gs.push_back({{"depth_mm", g.depthMm},
                    {"at", {g.x, g.y}},
                    {"pixels", g.pixels},
                    {"bbox", {g.x0, g.y0, g.x1, g.y1}},
                    {"move", g.move},
                    {"line", g.move >= 0 ? r.toolpath.line(static_cast<size_t>(g.move)) : -1}});
    j["gouges"] = gs;
  }
  Json ops = Json::array();
  for (const cam::Operation& o : r.sim.operations) {
    Json oj = {{"tool", o.tool},         {"tool_spec", o.toolSpec},         {"first_line", o.firstLine},
               {"moves", o.endMove - o.firstMove}, {"removed_volume_mm3", o.removedMm3},
               {"cutting_time_s", o.cuttingTimeS}, {"feed_time_s", o.feedTimeS}, {"max_mrr_mm3_per_min", o.maxMrrMm3PerMin}};
    if (o.deviation) oj["deviation_after"] = DeviationJson(*o.deviation);
    ops.push_back(oj);
  }
  j["operations"] = ops;
  double maxMrr = 0, maxChip = 0, maxAp = 0, maxAe = 0, cutTime = 0;
  for (const cam::MoveLoad& L : r.sim.moves) {
    maxMrr = std::max(maxMrr, L.mrrMm3PerMin);
    maxChip = std::max(maxChip, L.chipThicknessMm);
    maxAp = std::max(maxAp, L.axialDepthMm);
    maxAe = std::max(maxAe, L.radialWidthMm);
    if (L.removedMm3 > 0 && !L.rapid) cutTime += L.timeS;
  }
  j["load"] = {{"max_mrr_mm3_per_min", maxMrr},
               {"max_chip_thickness_mm", maxChip},
               {"max_axial_depth_mm", maxAp},
               {"max_radial_width_mm", maxAe},
               {"cutting_time_nominal_s", cutTime},
               {"per_move", "loads.csv"}};
  j["cycle"] = {{"planned_s", r.time.totalS},
                {"naive_s", r.time.naiveS},
                {"planned_over_naive", r.time.naiveS > 0 ? r.time.totalS / r.time.naiveS : 1.0},
                {"planner_blocks", r.time.blocks},
                {"peak_speed_mm_per_s", r.time.peakMmPerS},
                {"operator_stops", r.time.stops},
                {"optional_stops", r.time.optionalStops},
                {"not_timed", "the operator's time at program stops (M0, M1): manual tool changes, checks"}};
  j["sweep"] = {{"segments", r.sim.segments}, {"envelope_evaluations", r.sim.pixelUpdates},
                {"arc_sagitta_mm", r.sim.maxSagittaMm}};
  if (r.adherence)
    j["load_on_target"] = {{"tolerance", 0.15},
                           {"cutting_time_s", r.adherence->cuttingTimeS},
                           {"fraction_per_move", r.adherence->Fraction()},
                           {"fraction_fine", r.adherenceFine ? r.adherenceFine->Fraction() : 0.0}};
  return j;
}

}  // namespace

std::string VerifyReportJson(const jobs::VerifyJob& job, const jobs::VerifyOutcome& out, const Outputs& files) {
  Json j;
  j["gbcam_version"] = GBCAM_VERSION;
  j["command"] = "verify";
  const Json run = RunJson(job, out.program);
  // The headline figures first, as scripts read them.
  for (const char* k : {"passed", "max_gouge_mm", "max_leftover_mm", "p95_leftover_mm", "removed_volume_mm3",
                        "cycle_time_s", "naive_cycle_time_s", "collisions"})
    j[k] = run[k];
  j["sign_convention"] = "deviation = machined - part: max_gouge_mm <= 0 is the deepest cut below the part";
  j["program"] = run["program"];
  j["program"]["read_as"] = job.from;
  // Where the program's zero is on the part (--origin): every position below, and the pictures,
  // are in the part's coordinates.
  j["program"]["origin"] = job.origin;
  j["program"]["zero_in_part_mm"] = {out.programZeroMm.x, out.programZeroMm.y, out.programZeroMm.z};
  j["program"]["work_offset"] = out.program.workOffset > 0 ? Json("G5" + std::to_string(3 + out.program.workOffset)) : Json(nullptr);
  j["stock"] = {{"spec", job.stock.text},
                {"grid", {{"x0", out.grid.x0}, {"y0", out.grid.y0}, {"pitch_mm", out.grid.h}, {"nx", out.grid.nx}, {"ny", out.grid.ny}}},
                {"floor_z", std::isfinite(out.floorZ) ? Json(out.floorZ) : Json(nullptr)},
                {"volume_mm3", out.stockVolumeMm3},
                {"below_part_pixels", out.stockBelowPartPixels},
                {"part_outside_stock_pixels", out.partOutsideStockPixels}};
  j["memory"] = {{"budget_bytes", out.budgetBytes},
                 {"estimated_bytes", out.estimatedBytes},
                 {"strips", out.strips},
                 {"strip_rows", out.strips > 1 ? Json(out.stripRows) : Json(nullptr)},
                 {"halo_rows", out.strips > 1 ? Json(out.haloRows) : Json(nullptr)}};
  if (job.part)
    j["part"] = {{"source", job.part->source}, {"triangles", job.part->stats.triangles}, {"warnings", job.part->warnings}};
  else
    j["part"] = nullptr;
  Json tools = Json::array();
  if (job.tools.fallback) tools.push_back(ToolJson(0, *job.tools.fallback));
  for (const auto& [n, c] : job.tools.tools) tools.push_back(ToolJson(n, c));
  j["tools"] = tools;
  const postproc::Machine& m = job.machine;
  j["machine"] = {{"name", m.name},
                  {"rapid_mm_per_min", m.rapidMmPerMin},
                  {"accel_mm_per_s2", m.accelMmPerS2},
                  {"accel_z_mm_per_s2", m.accelZMmPerS2 > 0 ? m.accelZMmPerS2 : m.accelMmPerS2},
                  {"junction_deviation_mm", m.junctionDeviationMm},
                  {"arc_tolerance_mm", m.arcToleranceMm},
                  {"lookahead_blocks", m.lookaheadBlocks},
                  {"tool_change_s", m.toolChangeS},
                  {"limits_exceeded", out.machineCheck.empty() ? Json(nullptr) : Json(out.machineCheck)}};
  for (const char* k : {"shank_checked", "holder_checked", "deviation", "scallop", "gouges", "operations", "load", "cycle", "sweep",
                        "load_on_target"})
    if (run.contains(k)) j[k] = run[k];
  j["accuracy"] = {
      {"sweep", "exact lower envelope of the swept tool at every pixel centre (closed forms for ball and flat, "
                "golden section to 1e-10 of the segment otherwise); arcs as chords of sagitta d <= arc_sagitta_mm: "
                "within d of exact along the surface normal, d*sqrt(1+slope^2) in z"},
      {"pixel_pitch_mm", out.grid.h},
      {"note", "figures are at pixel centres: a feature narrower than the pitch can fall between them"}};
  if (out.rescheduled) {
    const cam::FeedControlOptions& o = *job.feedControl;
    j["feed_control"] = {
        {"target", o.target == cam::FeedTarget::kRemovalRate ? "removal_rate_mm3_per_min" : "chip_thickness_mm"},
        {"value", o.value},
        {"min_feed_mm_per_min", o.minFeedMmPerMin},
        {"max_feed_mm_per_min", o.maxFeedMmPerMin},
        {"air_feed_mm_per_min", o.airFeedMmPerMin > 0 ? o.airFeedMmPerMin : o.maxFeedMmPerMin},
        {"piece_mm", o.pieceMm},
        {"pieces", out.feedControl.piecesScheduled},
        {"pieces_in_air", out.feedControl.inAir},
        {"pieces_clamped_low", out.feedControl.clampedLow},
        {"pieces_clamped_high", out.feedControl.clampedHigh},
        {"on_target_as_programmed", run.contains("load_on_target") ? run["load_on_target"] : Json(nullptr)},
        {"rescheduled", RunJson(job, *out.rescheduled)}};
  }
  Json t = Json::object();
  double total = 0;
  for (const auto& [k, v] : out.timings) {
    t[k] = v;
    total += v;
  }
  t["total"] = total;
  j["timings_s"] = t;
  Json o = Json::object();
  for (const auto& [k, v] : files.files) o[k] = v;
  j["outputs"] = o;
  return j.dump(2) + "\n";
}

namespace {

Json Deviation(const cam::DeviationStats& d, double tol) {
  if (d.pixels == 0)  // nothing compared: no figure, the reason
    return Json{{"pixels", 0},
                {"pixels_compared", 0},
                {"max_gouge_mm", nullptr},
                {"max_gouge_at", nullptr},
                {"gouge_pixels", 0},
                {"gouge_tolerance_mm", tol},
                {"max_leftover_mm", nullptr},
                {"p95_leftover_mm", nullptr},
                {"mean_leftover_mm", nullptr},
                {"not_run", "no pixel of the part lies inside the verified region"}};
  return Json{{"pixels", d.pixels},
              {"pixels_compared", d.pixels},
              {"max_gouge_mm", d.maxGougeMm},
              {"max_gouge_at", {d.gougeX, d.gougeY}},
              {"gouge_pixels", d.gougePixels},
              {"gouge_tolerance_mm", tol},
              {"max_leftover_mm", d.maxLeftoverMm},
              {"p95_leftover_mm", d.p95LeftoverMm},
              {"mean_leftover_mm", d.meanLeftoverMm}};
}

// The deviation along the part's normal (jobs::NormalDeviation), when the job asks for it.
Json NormalJson(const jobs::NormalDeviationStats& n) {
  if (n.pixels == 0) return Json{{"pixels", 0}, {"not_run", "no pixel of the part lies inside the verified region"}};
  return Json{{"method", "distance from each machined point to the part's sampled surface (two triangles per cell), "
                         "signed as the vertical deviation; exact within a window of 8 pixels, an upper bound beyond"},
              {"pixels", n.pixels},
              {"max_gouge_mm", n.maxGougeMm},
              {"max_leftover_mm", n.maxLeftoverMm},
              {"p95_leftover_mm", n.p95LeftoverMm},
              {"upper_bound_pixels", n.cappedPixels}};
}

Json Timings(const std::vector<std::pair<std::string, double>>& t) {
  Json j = Json::object();
  double total = 0;
  for (const auto& [k, v] : t) {
    j[k] = j.contains(k) ? j[k].get<double>() + v : v;
    total += v;
  }
  j["total"] = total;
  return j;
}

Json ToolOf(const cam::Cutter& c, int number) {
  return Json{{"number", number},
              {"spec", c.Spec()},
              {"diameter_mm", c.diameterMm},
              {"flute_length_mm", Bound(c.fluteLengthMm)},
              {"shank_diameter_mm", 2 * c.shankRadius()},
              {"reach_mm", Bound(c.reachMm)},
              {"holder_diameter_mm", c.holderDiameterMm},
              {"shank_checked", c.HasShank()},
              {"holder_checked", c.HasHolder()}};
}

}  // namespace

std::string JobReportJson(const jobs::JobSpec& job, const jobs::JobResult& r, const Outputs& files, double wallS) {
  const gbuf::MeshStats& ms = job.part.asRead;  // the file's own figures
  Json j;
  j["gbcam_version"] = GBCAM_VERSION;
  j["job"] = {{"file", job.path}, {"name", job.name}, {"dialect", job.dialect},
              {"machine", job.machine ? job.machine->name : std::string("generic")},
              {"pitch_mm", job.pitchMm}, {"verify_pitch_mm", r.verifyGrid.h},
              {"chord_tolerance_mm", job.chordTolMm}, {"simplify_tolerance_mm", job.simplifyTolMm},
              {"arc_tolerance_mm", job.arcTolMm}};
  j["part"] = {{"source", job.part.source},
               {"format", job.part.format},
               {"kind", jobs::PartKindName(job.part.kind)},
               {"bbox", Bbox(job.part.stats.bounds)},
               {"triangles", ms.triangles},
               {"vertices", ms.vertices},
               {"boundary_edges", ms.boundaryEdges},
               {"non_manifold_edges", ms.nonManifoldEdges},
               {"degenerate_triangles", ms.degenerateTriangles},
               {"closed", ms.closed()},
               {"holes_capped", job.part.holesCapped},
               {"triangles_machined", job.part.stats.triangles},
               {"warnings", job.part.warnings}};
  if (job.part.kind != jobs::PartKind::kMesh) {
    // A CSG tree or a volume has no triangles of its own: no mesh figures (not zeros).
    for (const char* k : {"triangles", "vertices", "boundary_edges", "non_manifold_edges", "degenerate_triangles", "closed",
                          "triangles_machined"})
      j["part"][k] = nullptr;
    j["part"]["triangles_why"] = job.part.kind == jobs::PartKind::kCsg
                                     ? "a CSG tree: rendered from its primitives, no triangles of its own (the exact CL meshes it with CGAL)"
                                     : "a volume: rendered from its samples, no triangles of its own";
  }
  if (job.part.volume)
    j["part"]["volume"] = {{"samples", {job.part.volume->nx, job.part.volume->ny, job.part.volume->nz}},
                           {"spacing_mm", {job.part.volume->spacing.x(), job.part.volume->spacing.y(), job.part.volume->spacing.z()}},
                           {"iso", job.part.volume->iso}};
  j["stock"] = {{"kind", "box"}, {"top_mm", r.stockTop}, {"floor_mm", r.floorZ}, {"safe_z_mm", r.safeZ}};
  // Where the programs' zero is (their coordinates are the part's minus origin_mm).
  j["setup"] = {{"work_offset", "G" + std::to_string(53 + job.setup.workOffset)}, {"origin", job.setup.origin},
                {"origin_mm", {r.originMm[0], r.originMm[1], r.originMm[2]}}, {"retract_mm", job.setup.retractMm},
                {"park", job.setup.park}, {"coolant", job.setup.coolant}};
  j["warnings"] = r.warnings;
  j["grid"] = {{"x0", r.grid.x0},
               {"y0", r.grid.y0},
               {"pitch_mm", r.grid.h},
               {"nx", r.grid.nx},
               {"ny", r.grid.ny},
               {"convention", "pixel (i,j) centre = (x0+(i+0.5)*pitch, y0+(j+0.5)*pitch)"},
               {"pixels_hit", r.render.pixelsHit},
               {"back_facing_pixels", r.render.backFacingPixels},
               {"edge_on_triangles", r.render.trianglesEdgeOn},
               {"verify_pitch_mm", r.verifyGrid.h},
               {"verify_nx", r.verifyGrid.nx},
               {"verify_ny", r.verifyGrid.ny}};
  Json ops = Json::array();
  for (size_t i = 0; i < r.ops.size(); ++i) {
    const jobs::OperationSpec& op = job.ops[i];
    const jobs::OperationResult& o = r.ops[i];
    Json e;
    e["name"] = o.name;
    e["strategy"] = jobs::StrategyName(o.strategy);
    e["tool"] = ToolOf(o.tool, o.toolNumber);
    e["cl"] = {{"kind", cam::ClKindName(o.clKind)},
               {"below_exact_at_most_mm", Bound(o.clBound.belowMm)},
               {"above_exact_at_most_mm", Bound(o.clBound.aboveMm)},
               {"bound", o.clBound.what},
               {"pitch_mm", o.pitchMm}};
    e["parameters"] = {{"stepover_mm", op.stepoverMm}, {"stepdown_mm", op.stepdownMm}, {"stock_to_leave_mm", op.stockToLeaveMm},
                       {"stock_to_leave_axial_mm", op.stockToLeaveAxialMm}, {"angle_deg", op.angleDeg},
                       {"pattern", op.zigzag ? "zigzag" : "oneway"}, {"direction", op.climb ? "climb" : "conventional"},
                       {"scallop_mm", op.scallopMm}, {"feed_mm_min", op.feed}, {"plunge_mm_min", op.plunge}, {"rpm", op.rpm}};
    e["program"] = RoleOf(files, o.tag + "-program");
    e["moves"] = o.stats.moves;
    e["program_lines"] = static_cast<int64_t>(o.program.lines.size());
    e["program_bytes"] = static_cast<int64_t>(o.programText.size());
    e["arcs"] = o.stats.arcs;
    e["feed_length_mm"] = o.stats.feedLengthMm;
    e["rapid_length_mm"] = o.stats.rapidLengthMm;
    e["time_s"] = o.cycle.totalS;
    e["naive_time_s"] = o.stats.naiveTimeS;
    e["removed_mm3"] = o.removedMm3;
    e["output_quality"] = {{"moves_without_arcs", o.unfittedMoves}, {"bytes_without_arcs", o.unfittedBytes},
                           {"moves", o.stats.moves}, {"bytes", static_cast<int64_t>(o.programText.size())},
                           {"arc_tolerance_mm", job.arcTolMm}, {"simplify_tolerance_mm", job.simplifyTolMm},
                           {"pass_points_before_simplification", o.raster.sampling.pointsBefore},
                           {"pass_points_after_simplification", o.raster.sampling.pointsAfter}};
    e["linking"] = {{"runs", o.link.runs}, {"stay_down", o.link.stayDown}, {"retracts", o.link.retracts}, {"air_mm", o.link.airMm},
                    {"moves_before_arcs", o.link.movesBeforeArcs}, {"arc_moves_in", o.link.arcs.movesIn},
                    {"arc_moves_out", o.link.arcs.movesOut}, {"arcs", o.link.arcs.arcs}, {"arc_max_deviation_mm", o.link.arcs.maxDeviationMm}};
    switch (o.strategy) {
      case jobs::Strategy::kRaster:
      case jobs::Strategy::kSteepShallow:
      case jobs::Strategy::kRest:
        e["raster"] = {{"passes", o.raster.passes}, {"min_step_mm", o.raster.minStepMm}, {"max_step_mm", o.raster.maxStepMm},
                       {"cl_evaluations", o.raster.sampling.evaluations}, {"cl_map_samples", o.raster.mapSamples},
                       {"chord_checks", o.raster.sampling.chordChecks}, {"refined_intervals", o.raster.sampling.refinements},
                       {"steps", o.raster.sampling.steps}};
        break;
      default: break;
    }
    if (o.strategy == jobs::Strategy::kWaterline || o.strategy == jobs::Strategy::kSteepShallow || o.strategy == jobs::Strategy::kRest)
      e["waterline"] = {{"levels", o.waterline.levels}, {"flat_levels", o.waterline.flatLevels}, {"contours", o.waterline.contours},
                        {"refinements", o.waterline.refinements}, {"unresolved", o.waterline.unresolved}};
    if (o.strategy == jobs::Strategy::kRoughing)
      e["roughing"] = {{"levels", o.roughing.levels}, {"rings", o.roughing.rings}, {"entries", o.roughing.entries},
                       {"helix_entries", o.roughing.helixEntries}, {"ramp_entries", o.roughing.rampEntries},
                       {"plunge_entries", o.roughing.plungeEntries}};
    if (o.strategy == jobs::Strategy::kPencil || o.strategy == jobs::Strategy::kRest)
      e["pencil"] = {{"crease_pixels", o.pencil.creasePixels}, {"chains", o.pencil.chains}};
    if (o.strategy == jobs::Strategy::kRest)
      e["rest"] = {{"region_pixels", o.restPixels},
                   {"previously_over_0_5mm_pixels", o.restThickPixels},
                   {"there_max_leftover_normal_mm", o.restAfterMaxNormalMm},
                   {"there_p99_leftover_normal_mm", o.restAfterP99NormalMm},
                   {"there_max_leftover_vertical_mm", o.restAfterMaxVerticalMm},
                   {"previous_deviation_png", i > 0 ? RoleOf(files, r.ops[i - 1].tag + "-deviation_png") : std::string()},
                   {"deviation_png", RoleOf(files, o.tag + "-deviation_png")}};
    Json col = Json::array();
    for (const auto& c : o.collisions)
      col.push_back({{"kind", cam::CollisionKindName(c.kind)}, {"move", c.move}, {"at", {c.x, c.y}}, {"depth_mm", c.depthMm}});
    e["verification"] = Deviation(o.deviation, r.gougeTolMm);
    e["verification"]["collisions"] = col;
    if (o.flatPixels > 0)
      e["verification"]["flats"] = {{"pixels", o.flatPixels}, {"max_leftover_mm", o.flatMaxLeftoverMm},
                                    {"allowed_mm", o.flatAllowedMm}, {"max_at", {o.flatX, o.flatY}}};
    if (o.normal.measured) e["verification"]["normal_deviation"] = NormalJson(o.normal);
    if (o.claimPixels > 0)
      e["verification"]["claim"] = {{"what", o.claimWhat}, {"pixels", o.claimPixels}, {"max_leftover_mm", o.claimMaxLeftoverMm},
                                    {"allowed_mm", o.claimAllowedMm}, {"max_at", {o.claimX, o.claimY}}};
    if (!o.holes.empty()) {
      Json hs = Json::array();
      for (const auto& h : o.holes)
        hs.push_back({{"at", {h.x, h.y}}, {"diameter_mm", h.diameterMm}, {"top_mm", h.topZ}, {"roundness_mm", h.roundnessMm}});
      e["holes"] = hs;
    }
    if (!o.tabCentres.empty()) {
      Json ts = Json::array();
      for (const auto& c : o.tabCentres) ts.push_back({c.x(), c.y()});
      e["tabs"] = ts;
    }
    e["verification"]["passed"] = o.verdict.passed;
    e["verification"]["why"] = o.verdict.why;
    e["verification"]["deviation_png"] = RoleOf(files, o.tag + "-deviation_png");
    e["verification"]["deviation_range_mm"] = o.deviationRangeMm;
    e["verification"]["stock_exr"] = RoleOf(files, o.tag + "-stock_exr");
    e["notes"] = o.notes;
    e["timings_s"] = Timings(o.timings);
    double seconds = 0;
    for (const auto& [k, v] : o.timings) seconds += v;
    e["seconds"] = seconds;
    ops.push_back(e);
  }
  j["operations"] = ops;
  // The finish (the last operation) and the job as a whole, under the keys scripts read.
  const jobs::OperationResult& last = r.ops.back();
  j["tool"] = ToolOf(last.tool, last.toolNumber);
  j["tool"]["stock_to_leave_mm"] = job.ops.back().stockToLeaveMm;
  j["toolpath"] = {{"moves", r.stats.moves},
                   {"feed_moves", r.stats.feeds},
                   {"rapid_moves", r.stats.rapids},
                   {"length_mm", r.stats.feedLengthMm},
                   {"rapid_length_mm", r.stats.rapidLengthMm},
                   {"naive_time_s", r.stats.naiveTimeS},
                   {"cycle_time_s", r.cycle.totalS},
                   {"operator_stops", r.cycle.stops + r.cycle.optionalStops},
                   {"cycle_time_model", "planner of machine '" + (job.machine ? job.machine->name : std::string("generic")) +
                                            "' (acceleration, junction deviation, look-ahead), see gbcam verify"}};
  j["program"] = {{"dialect", job.dialect},
                  {"machine", job.machine ? job.machine->name : "generic"},
                  {"lines", static_cast<int64_t>(r.program.lines.size())},
                  {"bytes", static_cast<int64_t>(r.programText.size())}};
  Json rapids = Json::array();
  for (const auto& o : r.ops)
    for (const auto& c : o.collisions)
      if (c.kind == cam::Collision::Kind::kRapid) rapids.push_back(c.move);
  j["verification"] = Deviation(last.deviation, r.gougeTolMm);
  j["verification"]["pitch_mm"] = r.verifyGrid.h;
  j["verification"]["grid"] = {{"x0", r.verifyGrid.x0}, {"y0", r.verifyGrid.y0}, {"nx", r.verifyGrid.nx}, {"ny", r.verifyGrid.ny}};
  j["verification"]["passed"] = !r.Failed();
  // The job's own verdict (issue 24): through holes cut through, flats within what is allowed.
  {
    Json hs = Json::array();
    for (const auto& h : r.holes)
      hs.push_back({{"at", {h.x, h.y}}, {"diameter_mm", h.diameterMm}, {"top_mm", h.topZ}, {"roundness_mm", h.roundnessMm}});
    j["verification"]["holes"] = hs;
    j["verification"]["job"] = {{"passed", r.verdict.passed}, {"why", r.verdict.why}, {"leave_tolerance_mm", job.leaveToleranceMm},
                                {"flat_pixels", r.flatPixels}, {"flat_max_excess_mm", r.flatMaxExcessMm}};
  }
  j["verification"]["stock"] = {{"kind", "box"}, {"top_mm", r.stockTop}};
  j["verification"]["rapids_into_stock"] = rapids;
  j["verification"]["deviation_picture_range_mm"] = r.deviationRangeMm;
  if (last.normal.measured) j["verification"]["normal_deviation"] = NormalJson(last.normal);
  Json acc = {{"note", "verification runs on its own grid, offset from the CL samples; cl_vs_exact_drop_cutter "
                       "compares the last operation's CL model with exact drop-cutter on the mesh at random points"},
              {"cl_mode", cam::ClKindName(last.clKind)},
              {"cl_bound", last.clBound.what},
              {"path_chord_tolerance_mm", job.chordTolMm},
              {"simplification_tolerance_mm", job.simplifyTolMm}};
  if (r.oracleSamples > 0)
    acc["cl_vs_exact_drop_cutter"] = {{"samples", r.oracleSamples},
                                      {"above_max_mm", r.clAboveMaxMm},
                                      {"above_p99_mm", r.clAboveP99Mm},
                                      {"below_max_mm", r.clBelowMaxMm},
                                      {"below_p99_mm", r.clBelowP99Mm}};
  else
    acc["cl_vs_exact_drop_cutter"] = {{"samples", 0}, {"not_run", "the part has no triangles to run exact drop-cutter on (a CSG or volume part)"}};
  j["accuracy"] = acc;
  j["total"] = {{"moves", r.stats.moves}, {"time_s", r.cycle.totalS}, {"feed_length_mm", r.stats.feedLengthMm}, {"passed", !r.Failed()}};
  Json t = Timings(r.timings);
  for (const auto& o : r.ops)
    for (const auto& [k, v] : o.timings) t[k] = t.contains(k) ? t[k].get<double>() + v : v;
  double total = 0;
  for (auto it = t.begin(); it != t.end(); ++it)
    if (it.key() != "total") total += it.value().get<double>();
  t["total"] = total;
  t["wall"] = wallS;
  j["timings_s"] = t;
  Json out = Json::object();
  for (const auto& [role, path] : files.files) out[role] = path;
  j["outputs"] = out;
  return j.dump(2) + "\n";
}

}  // namespace app

namespace app {

std::string& LastReportJson() {
  static std::string s;
  return s;
}

std::string CommandJson(const std::string& command, int exitCode, const std::string& printed) {
  Json j;
  if (!LastReportJson().empty()) {
    j = Json::parse(LastReportJson(), nullptr, false);
    if (j.is_discarded() || !j.is_object()) j = Json::object();
  } else {
    j["gbcam_version"] = GBCAM_VERSION;
    // What the command printed for people, one entry a line (its figures and the files it wrote).
    Json lines = Json::array();
    size_t at = 0;
    while (at < printed.size()) {
      const size_t nl = printed.find('\n', at);
      const std::string line = printed.substr(at, nl == std::string::npos ? std::string::npos : nl - at);
      if (!line.empty()) lines.push_back(line);
      if (nl == std::string::npos) break;
      at = nl + 1;
    }
    j["printed"] = lines;
  }
  j["command"] = command;
  j["exit_code"] = exitCode;
  for (const ExitCode& e : ExitCodes())
    if (e.status == exitCode) j["exit"] = e.name;
  const LastFailure& f = LastFailureRecord();
  if (exitCode != 0 && !f.message.empty())
    j["error"] = {{"message", f.message}, {"code", f.code.empty() ? Json(nullptr) : Json(f.code)},
                  {"number", f.code.empty() ? Json(nullptr) : Json(f.number)}};
  else
    j["error"] = nullptr;
  return j.dump(2) + "\n";
}

}  // namespace app

// report.json (the only translation unit that includes nlohmann/json: ~7 CPU-s to compile).
#include <nlohmann/json.hpp>

#include "job.h"
#include "pipeline.h"
#include "verify_job.h"

namespace app {

namespace {

using Json = nlohmann::ordered_json;

Json Bbox(const gbuf::Bbox3& b) {
  return Json{{"min", {b.min.x(), b.min.y(), b.min.z()}}, {"max", {b.max.x(), b.max.y(), b.max.z()}}};
}

}  // namespace

const char* PartKindName(PartKind k) {
  return k == PartKind::kCsg ? "csg" : k == PartKind::kVolume ? "volume" : "mesh";
}

std::string MillReportJson(const MillJob& job, const MillOutcome& out) {
  const gbuf::MeshStats& ms = job.part.asRead;  // the file's own figures
  Json j;
  j["gbcam_version"] = GBCAM_VERSION;
  j["part"] = {{"source", job.part.source},
               {"format", job.part.format},
               {"kind", PartKindName(job.part.kind)},
               {"bbox", Bbox(ms.bounds)},
               {"triangles", ms.triangles},
               {"vertices", ms.vertices},
               {"boundary_edges", ms.boundaryEdges},
               {"non_manifold_edges", ms.nonManifoldEdges},
               {"degenerate_triangles", ms.degenerateTriangles},
               {"closed", ms.closed()},
               {"holes_capped", job.part.holesCapped},
               {"triangles_machined", job.part.stats.triangles},
               {"warnings", job.part.warnings}};
  if (job.part.volume)
    j["part"]["volume"] = {{"samples", {job.part.volume->nx, job.part.volume->ny, job.part.volume->nz}},
                           {"spacing_mm", {job.part.volume->spacing.x(), job.part.volume->spacing.y(), job.part.volume->spacing.z()}},
                           {"iso", job.part.volume->iso}};
  j["warnings"] = out.warnings;
  j["grid"] = {{"x0", out.grid.x0},
               {"y0", out.grid.y0},
               {"pitch_mm", out.grid.h},
               {"nx", out.grid.nx},
               {"ny", out.grid.ny},
               {"convention", "pixel (i,j) centre = (x0+(i+0.5)*pitch, y0+(j+0.5)*pitch)"},
               {"pixels_hit", out.render.pixelsHit},
               {"back_facing_pixels", out.render.backFacingPixels},
               {"edge_on_triangles", out.render.trianglesEdgeOn}};
  j["tool"] = {{"spec", job.tool.Spec()},
               {"diameter_mm", job.tool.diameterMm},
               {"stock_to_leave_mm", job.stockToLeaveMm}};
  j["strategy"] = {{"name", "raster"},
                   {"direction", "x"},
                   {"zigzag", job.zigzag},
                   {"stepover_requested_mm", job.stepoverMm},
                   {"stepover_used_mm", out.raster.stepoverUsedMm},
                   {"passes", out.raster.passes},
                   {"cl_method", out.clModeName == "exact"
                                     ? "exact: drop-cutter and move checks against the part's mesh (cam::MeshSampler)"
                                     : out.clCertified
                                     ? "certified: brute-force inverse offset of the conservative max plane, tool widened by the cell half diagonal"
                                     : "sampled: brute-force inverse offset of the point-sampled depth"},
                   {"cl_evaluations", out.raster.sampling.evaluations},
                   {"refined_intervals", out.raster.sampling.refinements},
                   {"steps", out.raster.sampling.steps},
                   {"points_before_simplification", out.raster.sampling.pointsBefore},
                   {"points_after_simplification", out.raster.sampling.pointsAfter},
                   {"chord_tol_mm", job.chordTolMm},
                   {"simplify_tol_mm", job.simplifyTolMm}};
  j["toolpath"] = {{"moves", out.stats.moves},
                   {"feed_moves", out.stats.feeds},
                   {"rapid_moves", out.stats.rapids},
                   {"length_mm", out.stats.feedLengthMm},
                   {"rapid_length_mm", out.stats.rapidLengthMm},
                   {"naive_time_s", out.stats.naiveTimeS},
                   {"cycle_time_s", out.cycle.totalS},
                   {"cycle_time_model", "planner of machine '" + (job.machine ? job.machine->name : std::string("generic")) +
                                            "' (acceleration, junction deviation, look-ahead), see gbcam verify"}};
  j["program"] = {{"dialect", job.dialect},
                  {"machine", job.machine ? job.machine->name : "generic"},
                  {"lines", out.programLines},
                  {"bytes", out.programBytes}};
  Json rapids = Json::array();
  for (int64_t m : out.sweep.rapidsIntoStock) rapids.push_back(m);
  j["verification"] = {
      {"pitch_mm", out.verifyGrid.h},
      {"grid", {{"x0", out.verifyGrid.x0}, {"y0", out.verifyGrid.y0}, {"nx", out.verifyGrid.nx}, {"ny", out.verifyGrid.ny}}},
      {"passed", !out.VerificationFailed()},
      {"stock", {{"kind", "box"}, {"top_mm", ms.bounds.max.z() + job.stockAboveMm}}},
      {"pixels_compared", out.deviation.pixels},
      {"max_gouge_mm", out.deviation.maxGougeMm},
      {"max_gouge_at", {out.deviation.gougeX, out.deviation.gougeY}},
      {"gouge_tolerance_mm", out.gougeTolMm},
      {"gouge_pixels", out.deviation.gougePixels},
      {"max_leftover_mm", out.deviation.maxLeftoverMm},
      {"p95_leftover_mm", out.deviation.p95LeftoverMm},
      {"mean_leftover_mm", out.deviation.meanLeftoverMm},
      {"rapids_into_stock", rapids},
      {"swept_segments", out.sweep.segments},
      {"envelope_evaluations", out.sweep.pixelUpdates},
      {"deviation_picture_range_mm", out.deviationRangeMm}};
  j["accuracy"] = {
      {"note", "verification runs on its own grid, offset from the CL samples; cl_vs_exact_drop_cutter "
               "compares the path's CL model with exact drop-cutter on the mesh at random points"},
      {"cl_mode", out.clModeName},
      {"cl_vs_exact_drop_cutter",
       {{"samples", out.oracleSamples},
        {"above_max_mm", out.clAboveMaxMm},
        {"above_p99_mm", out.clAboveP99Mm},
        {"below_max_mm", out.clBelowMaxMm},
        {"below_p99_mm", out.clBelowP99Mm}}},
      {"path_chord_tolerance_mm", job.chordTolMm},
      {"simplification_tolerance_mm", job.simplifyTolMm}};
  Json t = Json::object();
  double total = 0;
  for (const auto& [k, v] : out.timings) {
    t[k] = v;
    total += v;
  }
  t["total"] = total;
  j["timings_s"] = t;
  Json o = Json::object();
  for (const auto& [k, v] : out.outputs.files) o[k] = v;
  j["outputs"] = o;
  return j.dump(2) + "\n";
}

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
Json RunJson(const VerifyJob& job, const VerifyRun& r) {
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
                {"peak_speed_mm_per_s", r.time.peakMmPerS}};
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

std::string VerifyReportJson(const VerifyJob& job, const VerifyOutcome& out) {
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
  j["stock"] = {{"spec", job.stock.text},
                {"grid", {{"x0", out.grid.x0}, {"y0", out.grid.y0}, {"pitch_mm", out.grid.h}, {"nx", out.grid.nx}, {"ny", out.grid.ny}}},
                {"floor_z", std::isfinite(out.floorZ) ? Json(out.floorZ) : Json(nullptr)},
                {"volume_mm3", out.stockVolumeMm3},
                {"below_part_pixels", out.stockBelowPartPixels},
                {"part_outside_stock_pixels", out.partOutsideStockPixels}};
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
  for (const auto& [k, v] : out.outputs.files) o[k] = v;
  j["outputs"] = o;
  return j.dump(2) + "\n";
}

namespace {

Json Deviation(const cam::DeviationStats& d, double tol) {
  return Json{{"pixels", d.pixels},
              {"max_gouge_mm", d.maxGougeMm},
              {"gouge_at", {d.gougeX, d.gougeY}},
              {"gouge_pixels", d.gougePixels},
              {"gouge_tolerance_mm", tol},
              {"max_leftover_mm", d.maxLeftoverMm},
              {"p95_leftover_mm", d.p95LeftoverMm},
              {"mean_leftover_mm", d.meanLeftoverMm}};
}

}  // namespace

std::string JobReportJson(const JobSpec& job, const JobOutcome& out) {
  Json j;
  j["gbcam_version"] = GBCAM_VERSION;
  j["job"] = {{"file", job.path}, {"name", job.name}, {"dialect", job.dialect},
              {"machine", job.machine ? job.machine->name : std::string("generic")}};
  j["part"] = {{"source", job.part.source}, {"format", job.part.format}, {"kind", PartKindName(job.part.kind)},
               {"bbox", Bbox(job.part.stats.bounds)}, {"triangles", job.part.stats.triangles}, {"warnings", job.part.warnings}};
  j["stock"] = {{"top_mm", out.stockTop}, {"floor_mm", out.floorZ}, {"safe_z_mm", out.safeZ}};
  j["grid"] = {{"pitch_mm", out.grid.h}, {"nx", out.grid.nx}, {"ny", out.grid.ny},
               {"verify_pitch_mm", out.verifyGrid.h}, {"verify_nx", out.verifyGrid.nx}, {"verify_ny", out.verifyGrid.ny},
               {"cl_method", out.clCertified ? "certified (conservative max plane, tool widened by the cell half diagonal)" : "point-sampled"}};
  j["warnings"] = out.warnings;
  Json ops = Json::array();
  for (size_t i = 0; i < out.ops.size(); ++i) {
    const OperationSpec& op = job.ops[i];
    const OperationOutcome& o = out.ops[i];
    Json e;
    e["name"] = op.name;
    e["strategy"] = StrategyName(op.strategy);
    e["tool"] = {{"number", op.toolNumber}, {"spec", op.tool.Spec()}, {"diameter_mm", op.tool.diameterMm}};
    e["parameters"] = {{"stepover_mm", op.stepoverMm}, {"stepdown_mm", op.stepdownMm}, {"stock_to_leave_mm", op.stockToLeaveMm},
                       {"stock_to_leave_axial_mm", op.stockToLeaveAxialMm}, {"angle_deg", op.angleDeg},
                       {"pattern", op.zigzag ? "zigzag" : "oneway"}, {"direction", op.climb ? "climb" : "conventional"},
                       {"scallop_mm", op.scallopMm}, {"feed_mm_min", op.feed}, {"plunge_mm_min", op.plunge}, {"rpm", op.rpm}};
    e["program"] = o.program;
    e["moves"] = o.stats.moves;
    e["program_lines"] = o.programLines;
    e["program_bytes"] = o.programBytes;
    e["arcs"] = o.stats.arcs;
    e["feed_length_mm"] = o.stats.feedLengthMm;
    e["rapid_length_mm"] = o.stats.rapidLengthMm;
    e["time_s"] = o.cycle.totalS;
    e["naive_time_s"] = o.stats.naiveTimeS;
    e["removed_mm3"] = o.removedMm3;
    e["output_quality"] = {{"moves_without_arcs", o.unfittedMoves}, {"bytes_without_arcs", o.unfittedBytes},
                           {"moves", o.stats.moves}, {"bytes", o.programBytes},
                           {"arc_tolerance_mm", job.arcTolMm}, {"simplify_tolerance_mm", job.simplifyTolMm},
                           {"pass_points_before_simplification", o.raster.sampling.pointsBefore},
                           {"pass_points_after_simplification", o.raster.sampling.pointsAfter}};
    e["linking"] = {{"runs", o.link.runs}, {"stay_down", o.link.stayDown}, {"retracts", o.link.retracts}, {"air_mm", o.link.airMm},
                    {"moves_before_arcs", o.link.movesBeforeArcs}, {"arc_moves_in", o.link.arcs.movesIn},
                    {"arc_moves_out", o.link.arcs.movesOut}, {"arcs", o.link.arcs.arcs}, {"arc_max_deviation_mm", o.link.arcs.maxDeviationMm}};
    switch (op.strategy) {
      case Strategy::kRaster:
      case Strategy::kSteepShallow:
      case Strategy::kRest:
        e["raster"] = {{"passes", o.raster.passes}, {"min_step_mm", o.raster.minStepMm}, {"max_step_mm", o.raster.maxStepMm},
                       {"cl_evaluations", o.raster.sampling.evaluations}};
        break;
      default: break;
    }
    if (op.strategy == Strategy::kWaterline || op.strategy == Strategy::kSteepShallow || op.strategy == Strategy::kRest)
      e["waterline"] = {{"levels", o.waterline.levels}, {"flat_levels", o.waterline.flatLevels}, {"contours", o.waterline.contours},
                        {"refinements", o.waterline.refinements}, {"unresolved", o.waterline.unresolved}};
    if (op.strategy == Strategy::kRoughing)
      e["roughing"] = {{"levels", o.roughing.levels}, {"rings", o.roughing.rings}, {"entries", o.roughing.entries},
                       {"helix_entries", o.roughing.helixEntries}, {"ramp_entries", o.roughing.rampEntries},
                       {"plunge_entries", o.roughing.plungeEntries}};
    if (op.strategy == Strategy::kPencil || op.strategy == Strategy::kRest)
      e["pencil"] = {{"crease_pixels", o.pencil.creasePixels}, {"chains", o.pencil.chains}};
    if (op.strategy == Strategy::kRest)
      e["rest"] = {{"region_pixels", o.restPixels},
                   {"previously_over_0_5mm_pixels", o.restThickPixels},
                   {"there_max_leftover_normal_mm", o.restAfterMaxNormalMm},
                   {"there_p99_leftover_normal_mm", o.restAfterP99NormalMm},
                   {"there_max_leftover_vertical_mm", o.restAfterMaxVerticalMm},
                   {"previous_deviation_png", i > 0 ? out.ops[i - 1].deviationPng : std::string()},
                   {"deviation_png", o.deviationPng}};
    Json col = Json::array();
    for (const auto& c : o.collisions)
      col.push_back({{"kind", cam::CollisionKindName(c.kind)}, {"move", c.move}, {"at", {c.x, c.y}}, {"depth_mm", c.depthMm}});
    e["verification"] = Deviation(o.deviation, out.gougeTolMm);
    e["verification"]["collisions"] = col;
    e["verification"]["passed"] = !o.Failed(out.gougeTolMm);
    e["verification"]["deviation_png"] = o.deviationPng;
    e["verification"]["deviation_range_mm"] = o.deviationRangeMm;
    e["verification"]["stock_exr"] = o.stockExr;
    e["notes"] = o.notes;
    e["seconds"] = o.seconds;
    ops.push_back(e);
  }
  j["operations"] = ops;
  j["total"] = {{"moves", out.stats.moves}, {"time_s", out.cycle.totalS}, {"feed_length_mm", out.stats.feedLengthMm},
                {"passed", !out.Failed()}};
  Json o = Json::object();
  for (const auto& [role, path] : out.outputs.files) o[role] = path;
  j["outputs"] = o;
  return j.dump(2) + "\n";
}

}  // namespace app

// report.json (the only translation unit that includes nlohmann/json: ~7 CPU-s to compile).
#include <nlohmann/json.hpp>

#include "pipeline.h"

namespace app {

namespace {

using Json = nlohmann::ordered_json;

Json Bbox(const gbuf::Bbox3& b) {
  return Json{{"min", {b.min.x(), b.min.y(), b.min.z()}}, {"max", {b.max.x(), b.max.y(), b.max.z()}}};
}

}  // namespace

std::string MillReportJson(const MillJob& job, const MillOutcome& out) {
  const gbuf::MeshStats& ms = job.part.stats;
  Json j;
  j["gbcam_version"] = GBCAM_VERSION;
  j["part"] = {{"source", job.part.source},
               {"format", job.part.format},
               {"bbox", Bbox(ms.bounds)},
               {"triangles", ms.triangles},
               {"vertices", ms.vertices},
               {"boundary_edges", ms.boundaryEdges},
               {"non_manifold_edges", ms.nonManifoldEdges},
               {"degenerate_triangles", ms.degenerateTriangles},
               {"closed", ms.closed()},
               {"warnings", job.part.warnings}};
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
                   {"cl_method", job.clMode == ClMode::kCertified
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
                   {"naive_time_s", out.stats.naiveTimeS}};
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
      {"cl_mode", job.clMode == ClMode::kCertified ? "certified" : "sampled"},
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

}  // namespace app

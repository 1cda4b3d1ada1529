#include "cam/raster_finish.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <string>

namespace cam {

using toolpath::Feed;
using toolpath::Point3;
using toolpath::Rapid;
using toolpath::Spindle;
using toolpath::SpindleDir;
using toolpath::ToolChange;
using toolpath::Toolpath;
using toolpath::kAxisZ;

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

Status Positive(double v, const char* name) {
  if (!std::isfinite(v) || v <= 0)
    return {ErrorCode::kInvalidArgument,
            std::string(name) + " must be a positive number of mm (or mm/min), got " + std::to_string(v)};
  return {};
}

Status Validate(const RasterFinishParams& p) {
  GBUF_RETURN_IF_ERROR(Positive(p.stepoverMm, "step-over"));
  GBUF_RETURN_IF_ERROR(Positive(p.sampling.pitchMm, "sample pitch"));
  GBUF_RETURN_IF_ERROR(Positive(p.sampling.minPitchMm, "minimum sample pitch"));
  GBUF_RETURN_IF_ERROR(Positive(p.feedMmPerMin, "feed"));
  GBUF_RETURN_IF_ERROR(Positive(p.plungeMmPerMin, "plunge feed"));
  if (!(p.sampling.chordTolMm >= 0) || !(p.sampling.simplifyTolMm >= 0))
    return {ErrorCode::kInvalidArgument, "tolerances must be >= 0 mm"};
  for (double v : {p.xMin, p.xMax, p.yMin, p.yMax, p.safeZ})
    if (!std::isfinite(v)) return {ErrorCode::kNonFinite, "region or safe Z is not finite"};
  if (!(p.xMax > p.xMin) || !(p.yMax >= p.yMin))
    return {ErrorCode::kEmptyRegion, "raster region is empty"};
  const double passes = std::ceil((p.yMax - p.yMin) / p.stepoverMm);
  if (passes > 1e6 || (p.xMax - p.xMin) / p.sampling.pitchMm > 1e7)
    return {ErrorCode::kTooLarge, "raster needs more than 1e6 passes or 1e7 samples per pass; "
                                  "raise the step-over or the pitch"};
  return {};
}

}  // namespace

gbuf::Expected<Toolpath> RasterFinishX(const ClSampler& cl, const RasterFinishParams& p,
                                       RasterFinishReport* report) {
  GBUF_RETURN_IF_ERROR(Validate(p));
  const int n = std::max(1, static_cast<int>(std::ceil((p.yMax - p.yMin) / p.stepoverMm - 1e-9)));
  const double step = (p.yMax - p.yMin) / n;
  const int passes = p.yMax > p.yMin ? n + 1 : 1;

  // Passes are independent: sample them in parallel, then link in order.
  std::vector<std::vector<Eigen::Vector3d>> pass(static_cast<size_t>(passes));
  std::vector<PassStats> stats(static_cast<size_t>(passes));
  tbb::parallel_for(0, passes, [&](int k) {
    const double y = k == passes - 1 ? p.yMax : p.yMin + k * step;
    const bool reverse = p.zigzag && (k % 2 == 1);
    const Eigen::Vector2d a(reverse ? p.xMax : p.xMin, y), b(reverse ? p.xMin : p.xMax, y);
    pass[static_cast<size_t>(k)] = SamplePass(cl, a, b, p.sampling, &stats[static_cast<size_t>(k)]);
  });

  RasterFinishReport rep;
  rep.passes = passes;
  rep.stepoverUsedMm = passes > 1 ? step : 0;
  for (const PassStats& s : stats) rep.sampling.Add(s);

  // Zig-zag: one continuous cut, passes joined by CL-following links along Y at the region's
  // ends. One-way: each pass on its own, with a retract to safe Z between.
  std::vector<std::vector<Eigen::Vector3d>> runs;
  if (p.zigzag) {
    std::vector<Eigen::Vector3d> path;
    for (int k = 0; k < passes; ++k) {
      const auto& cur = pass[static_cast<size_t>(k)];
      if (k > 0) {
        const Eigen::Vector2d a(path.back().x(), path.back().y()), b(cur.front().x(), cur.front().y());
        PassStats ls;
        const auto link = SamplePass(cl, a, b, p.sampling, &ls);
        rep.sampling.Add(ls);
        path.insert(path.end(), link.begin() + 1, link.end() - 1);
      }
      path.insert(path.end(), cur.begin(), cur.end());
    }
    runs.push_back(std::move(path));
  } else {
    runs = std::move(pass);
  }

  rep.maxTipZ = runs.front().front().z();
  for (const auto& run : runs)
    for (const auto& q : run) rep.maxTipZ = std::max(rep.maxTipZ, q.z());
  if (p.safeZ <= rep.maxTipZ)
    return Status(ErrorCode::kInvalidArgument,
                  "safe Z " + std::to_string(p.safeZ) + " mm does not clear the path's highest tip "
                  "position " + std::to_string(rep.maxTipZ) + " mm");

  const Eigen::Vector3d& first = runs.front().front();
  Toolpath tp(Point3{first.x(), first.y(), p.safeZ});
  tp.Add(ToolChange{p.toolNumber, p.toolDescription});
  // Up to safe Z first, commanding Z alone: where the machine stands in X and Y is not known,
  // so nothing may move diagonally before the tool is clear.
  tp.Add(Rapid{{first.x(), first.y(), p.safeZ}, kAxisZ});
  tp.Add(Spindle{SpindleDir::kCw, p.spindleRpm});
  for (const auto& run : runs) {
    tp.Add(Rapid{{run.front().x(), run.front().y(), p.safeZ}});
    tp.Add(Feed{{run.front().x(), run.front().y(), run.front().z()}, p.plungeMmPerMin});
    for (size_t q = 1; q < run.size(); ++q) {
      const Eigen::Vector3d &from = run[q - 1], &to = run[q];
      const bool down = to.z() < from.z() && to.x() == from.x() && to.y() == from.y();
      tp.Add(Feed{{to.x(), to.y(), to.z()}, down ? p.plungeMmPerMin : p.feedMmPerMin});
    }
    tp.Add(Rapid{{run.back().x(), run.back().y(), p.safeZ}});
  }
  tp.Add(Spindle{SpindleDir::kOff, 0});
  if (report) *report = rep;
  return tp;
}

}  // namespace cam

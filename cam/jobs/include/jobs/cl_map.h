// `gbcam cl`: the CL map of a part for a tool on a grid, through the one CL model
// (cam/cl_model.h) — the same model every operation of the runner uses.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "cam/cl_model.h"
#include "cam/cutter.h"
#include "cam/exact_offset.h"
#include "gbuf/raster.h"
#include "jobs/part.h"

namespace jobs {

struct ClMapRequest {
  const Part* part = nullptr;
  cam::Cutter tool;          // reach auto: fixed for the part's height (+5 mm)
  cam::ClKind kind = cam::ClKind::kExact;
  gbuf::Grid grid;           // samples at pixel centres
  double floorZ = 0;
  double depthPitchMm = 0;   // certified, sampled: the depth plane's pitch (0: the grid's)
  double exactFn = 96;       // exact on a CSG part: fragments per circle of its mesh
  bool oracle = false;       // exact: per-point drop-cutter against every triangle (the reference)
  bool interval = false;     // also the certified interval [lo, hi] of every sample
};

struct ClMapResult {
  gbuf::Raster<double> cl, lo, hi;   // lo/hi only with `interval`
  cam::ClKind kind = cam::ClKind::kExact;
  cam::ClBound bound;
  cam::ExactOffsetStats stats;       // the exact inverse offset's counts (exact, not oracle)
  int64_t ringRaised = 0;            // samples the shank or holder raise above the cutter's CL
  bool shankRing = false, holderRing = false;
  int64_t meshTriangles = 0;         // the mesh the exact CL ran on
  double meshDeltaMm = 0;            // CSG: its tessellation bound
  std::vector<std::string> notes;
};

gbuf::Expected<ClMapResult> ComputeClMap(const ClMapRequest& r);

}  // namespace jobs

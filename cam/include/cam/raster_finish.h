// Raster (zig-zag) finishing along X: passes at constant y, CL sampled along each pass, linked
// at the region's ends by CL-following moves along Y (zig-zag) or by retracts (one-way).
//
// The tool tip stays within [xMin, xMax] × [yMin, yMax]. Passes are spread evenly so the real
// step-over never exceeds the requested one. Stock to leave is the sampler's business (it is
// built with the profile offset by the stock, see Profile::Offset).
#pragma once

#include "cam/pass_sampling.h"
#include "toolpath/toolpath.h"
#include "gbuf/base/status.h"

namespace cam {

struct RasterFinishParams {
  double xMin = 0, xMax = 0, yMin = 0, yMax = 0;  // region of tip positions, mm
  double stepoverMm = 0.5;
  PassSampling sampling;
  double safeZ = 10;             // rapid height, mm (must clear the whole path)
  double feedMmPerMin = 1200;
  double plungeMmPerMin = 300;   // entry and downward verticals
  double spindleRpm = 12000;
  bool zigzag = true;
  int toolNumber = 1;
  std::string toolDescription;
};

struct RasterFinishReport {
  int passes = 0;
  double stepoverUsedMm = 0;
  double maxTipZ = 0;
  PassStats sampling;
};

gbuf::Expected<toolpath::Toolpath> RasterFinishX(const ClSampler& cl, const RasterFinishParams& p,
                                       RasterFinishReport* report = nullptr);

}  // namespace cam

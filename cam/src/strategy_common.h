// Helpers the strategy translation units share (private to cam/src).
#pragma once

#include <cmath>
#include <string>

#include "gbuf/contours.h"
#include "gbuf/base/status.h"

namespace cam::detail {

inline gbuf::Status Positive(double v, const char* name) {
  if (!std::isfinite(v) || v <= 0)
    return {gbuf::ErrorCode::kInvalidArgument, std::string(name) + " must be > 0, got " + std::to_string(v)};
  return {};
}

// The mask's value at the pixel containing (x, y); outside the grid: false.
inline bool MaskAt(const gbuf::Mask& m, double x, double y) {
  const gbuf::Grid& g = m.grid();
  const int i = static_cast<int>(std::floor((x - g.x0) / g.h)), j = static_cast<int>(std::floor((y - g.y0) / g.h));
  return g.contains(i, j) && m.at(i, j) != 0;
}

}  // namespace cam::detail

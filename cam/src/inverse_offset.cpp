#include "cam/inverse_offset.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "cam/envelope.h"

namespace cam {

using gbuf::Grid;
using gbuf::kNoHit;
using gbuf::Raster;

double ClBruteForceAt(const Raster<double>& depth, const Profile& prof, double x, double y,
                      double floorZ) {
  const Grid& g = depth.grid();
  const double R = prof.radius();
  const int i0 = gbuf::ClampIndex(std::floor((x - R - g.x0) / g.h - 0.5), 0, g.nx - 1);
  const int i1 = gbuf::ClampIndex(std::ceil((x + R - g.x0) / g.h - 0.5), -1, g.nx - 1);
  const int j0 = gbuf::ClampIndex(std::floor((y - R - g.y0) / g.h - 0.5), 0, g.ny - 1);
  const int j1 = gbuf::ClampIndex(std::ceil((y + R - g.y0) / g.h - 0.5), -1, g.ny - 1);
  double best = floorZ;
  const double R2 = R * R;
  for (int j = j0; j <= j1; ++j) {
    const double dy = g.cy(j) - y;
    const double* row = depth.row(j);
    for (int i = i0; i <= i1; ++i) {
      const double z = row[i];
      if (z == kNoHit || z - prof.TipHeight() <= best) continue;  // t ≥ t(0): cannot win
      const double dx = g.cx(i) - x;
      const double d2 = dx * dx + dy * dy;
      if (d2 > R2) continue;
      best = std::max(best, z - prof.Height(std::sqrt(d2)));
    }
  }
  return best;
}

gbuf::Expected<Raster<double>> InverseOffsetBruteForce(const Raster<double>& depth,
                                                       const Profile& prof, const Grid& out,
                                                       double floorZ) {
  const Grid& g = depth.grid();
  const double si = (out.x0 - g.x0) / g.h, sj = (out.y0 - g.y0) / g.h;
  if (out.h != g.h || std::fabs(si - std::round(si)) > 1e-6 || std::fabs(sj - std::round(sj)) > 1e-6)
    return gbuf::Status(gbuf::ErrorCode::kInvalidArgument,
                        "inverse offset kernel needs the CL grid aligned with the depth grid");
  const int oi = static_cast<int>(std::lround(si)), oj = static_cast<int>(std::lround(sj));
  // Kernel: the pixel offsets within R and t at their exact distance, in row order (rows are
  // contiguous in memory).
  struct K {
    int di, dj;
    double t;
  };
  std::vector<K> kernel;
  const double R = prof.radius();
  const int r = static_cast<int>(std::ceil(R / g.h));
  for (int dj = -r; dj <= r; ++dj)
    for (int di = -r; di <= r; ++di) {
      const double d = std::hypot(di * g.h, dj * g.h);
      if (d <= R) kernel.push_back({di, dj, prof.Height(d)});
    }
  Raster<double> cl(out, floorZ);
  tbb::parallel_for(0, out.ny, [&](int j) {
    double* orow = cl.row(j);
    const int dj0 = j + oj;
    for (int i = 0; i < out.nx; ++i) {
      const int di0 = i + oi;
      double best = floorZ;
      for (const K& k : kernel) {
        const int a = di0 + k.di, b = dj0 + k.dj;
        if (a < 0 || b < 0 || a >= g.nx || b >= g.ny) continue;
        const double z = depth.row(b)[a];
        if (z == kNoHit) continue;
        best = std::max(best, z - k.t);
      }
      orow[i] = best;
    }
  });
  return cl;
}

Raster<double> InverseOffsetBruteForceAnyGrid(const Raster<double>& depth, const Profile& prof,
                                              const Grid& out, double floorZ) {
  Raster<double> cl(out, floorZ);
  tbb::parallel_for(0, out.ny, [&](int j) {
    for (int i = 0; i < out.nx; ++i) cl.at(i, j) = ClBruteForceAt(depth, prof, out.cx(i), out.cy(j), floorZ);
  });
  return cl;
}

double ChordGougeOnDepth(const Raster<double>& depth, const Profile& prof,
                         const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Grid& g = depth.grid();
  const double R = prof.radius();
  const double zLow = std::min(a.z(), b.z());
  const double dx = b.x() - a.x(), dy = b.y() - a.y(), L2 = dx * dx + dy * dy;
  const int i0 = gbuf::ClampIndex(std::floor((std::min(a.x(), b.x()) - R - g.x0) / g.h - 0.5), 0, g.nx - 1);
  const int i1 = gbuf::ClampIndex(std::ceil((std::max(a.x(), b.x()) + R - g.x0) / g.h - 0.5), -1, g.nx - 1);
  const int j0 = gbuf::ClampIndex(std::floor((std::min(a.y(), b.y()) - R - g.y0) / g.h - 0.5), 0, g.ny - 1);
  const int j1 = gbuf::ClampIndex(std::ceil((std::max(a.y(), b.y()) + R - g.y0) / g.h - 0.5), -1, g.ny - 1);
  double worst = 0;
  for (int j = j0; j <= j1; ++j) {
    const double* row = depth.row(j);
    const double qy = g.cy(j);
    for (int i = i0; i <= i1; ++i) {
      const double z = row[i];
      if (z == kNoHit) continue;
      // Cheap bound first: no point of the swept tool above q is lower than the chord's low end
      // plus the profile at q's distance from the chord.
      const double qx = g.cx(i);
      const double t = L2 > 0 ? std::clamp(((qx - a.x()) * dx + (qy - a.y()) * dy) / L2, 0.0, 1.0) : 0.0;
      const double rho = std::hypot(qx - a.x() - t * dx, qy - a.y() - t * dy);
      if (rho > R || z - (zLow + prof.Height(rho)) <= worst) continue;
      const double env = SegmentLowerEnvelope(prof, qx, qy, a, b).value;
      worst = std::max(worst, z - env);
    }
  }
  return worst;
}

}  // namespace cam

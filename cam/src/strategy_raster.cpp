// Raster finishing at any angle, on a mask, with constant scallop (strategies.h).
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "cam/strategies.h"
#include "strategy_common.h"

namespace cam {

using gbuf::Mask;

using gbuf::ErrorCode;
using gbuf::Status;

gbuf::Raster<double> ClMap(const ClSampler& cl, const gbuf::Grid& grid, const Mask* where) {
  gbuf::Raster<double> out(grid, std::nan(""));
  tbb::parallel_for(0, grid.ny, [&](int j) {
    double* row = out.row(j);
    for (int i = 0; i < grid.nx; ++i)
      if (!where || where->at(i, j)) row[i] = cl.At(grid.cx(i), grid.cy(j));
  });
  return out;
}

gbuf::Raster<double> SlopeDegrees(const gbuf::GBuffer& gb) {
  gbuf::Raster<double> out(gb.grid, std::nan(""));
  const double kDeg = 180.0 / M_PI;
  for (int j = 0; j < gb.grid.ny; ++j)
    for (int i = 0; i < gb.grid.nx; ++i) {
      if (!gb.hit(i, j)) continue;
      const gbuf::Normal3f& n = gb.normal.at(i, j);
      const double len = std::sqrt(double(n.x) * n.x + double(n.y) * n.y + double(n.z) * n.z);
      if (!(len > 0)) continue;
      // Facing down (an inverted or vertical facet seen edge-on): as steep as it gets.
      const double c = std::clamp(std::abs(double(n.z)) / len, 0.0, 1.0);
      out.at(i, j) = std::acos(c) * kDeg;
    }
  return out;
}

double ScallopHeight(double r, double s, double slopeDeg) {
  const double d = s / std::cos(slopeDeg * M_PI / 180.0);
  if (d >= 2 * r) return r;
  return r - std::sqrt(r * r - 0.25 * d * d);
}

double ScallopStep(double r, double h, double slopeDeg) {
  h = std::min(h, r);
  return 2 * std::cos(slopeDeg * M_PI / 180.0) * std::sqrt(std::max(0.0, r * r - (r - h) * (r - h)));
}

namespace {

using detail::MaskAt;
using detail::Positive;

}  // namespace

gbuf::Expected<std::vector<Run>> RasterPasses(const ClSampler& cl, const RasterParams& p, RasterStats* st) {
  GBUF_RETURN_IF_ERROR(Positive(p.stepoverMm, "step-over"));
  GBUF_RETURN_IF_ERROR(Positive(p.sampling.pitchMm, "sample pitch"));
  GBUF_RETURN_IF_ERROR(Positive(p.sampling.minPitchMm, "minimum sample pitch"));
  if (!std::isfinite(p.angleDeg)) return Status(ErrorCode::kNonFinite, "raster angle is not finite");
  const Bounds2& b = p.region;
  for (double v : {b.x0, b.y0, b.x1, b.y1})
    if (!std::isfinite(v)) return Status(ErrorCode::kNonFinite, "raster region is not finite");
  if (!(b.x1 > b.x0) || !(b.y1 > b.y0)) return Status(ErrorCode::kEmptyRegion, "raster region is empty");
  if (p.scallopMm > 0) {
    GBUF_RETURN_IF_ERROR(Positive(p.scallopRadiusMm, "scallop tool radius"));
    if (!p.slope) return Status(ErrorCode::kInvalidArgument, "constant scallop needs the part's slope plane");
    if (!(p.scallopMaxSlopeDeg > 0 && p.scallopMaxSlopeDeg < 89.9))
      return Status(ErrorCode::kInvalidArgument, "scallop max slope must be in (0, 89.9) degrees");
  }
  const double th = p.angleDeg * M_PI / 180.0;
  // Pass direction d, across-direction n (left of d): passes at n = const, progressing along +n.
  const Eigen::Vector2d d(std::cos(th), std::sin(th)), n(-std::sin(th), std::cos(th));
  double s0 = 1e300, s1 = -1e300, n0 = 1e300, n1 = -1e300;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d c(k & 1 ? b.x1 : b.x0, k & 2 ? b.y1 : b.y0);
    s0 = std::min(s0, c.dot(d)), s1 = std::max(s1, c.dot(d));
    n0 = std::min(n0, c.dot(n)), n1 = std::max(n1, c.dot(n));
  }
  // Tiny guard so passes on the region's edge do not fall outside it by rounding.
  const double guard = 1e-9 * (1 + std::abs(n0) + std::abs(n1));
  n0 += guard, n1 -= guard;
  // Passes along X on the rows of the CL map (its pitch the sampling pitch, the angle 0).
  const gbuf::Raster<double>* map = p.clMap;
  const bool onRows = map && !map->empty() && std::fmod(p.angleDeg, 360.0) == 0 &&
                      std::fabs(map->grid().h - p.sampling.pitchMm) <= 1e-12 * p.sampling.pitchMm;
  const gbuf::Grid* mg = onRows ? &map->grid() : nullptr;  // null again when the passes cannot follow the rows

  // Pass positions along n.
  std::vector<double> pos;
  // Constant scallop: the step from the pass at `at`, the smallest the steepest slopes in the
  // band it would cover allow (one bin of margin), per bin of one pixel across the passes.
  std::vector<double> binMax;
  double bw = 1;
  auto scallopStep = [&](double at) {
    // Aim at 90% of the target: the CL model's own variation along a pass (its certified
    // offset moves with the samples' place in their cells) adds up to a few % on steep faces.
    const double aim = 0.9 * p.scallopMm;
    const int nb = static_cast<int>(binMax.size());
    double step = std::min(p.stepoverMm, ScallopStep(p.scallopRadiusMm, aim, 0));
    for (int it = 0; it < 3; ++it) {
      const int k0 = std::max(0, static_cast<int>(std::floor((at - n0) / bw)) - 1);
      const int k1 = std::min(nb - 1, static_cast<int>(std::floor((at + step - n0) / bw)) + 1);
      double worst = 0;
      for (int k = k0; k <= k1; ++k) worst = std::max(worst, binMax[static_cast<size_t>(k)]);
      step = std::min(step, ScallopStep(p.scallopRadiusMm, aim, worst));
    }
    return std::max(step, p.sampling.minPitchMm);
  };
  if (p.scallopMm > 0) {
    // Steepest slope in bins of one pixel across the passes (inside the region and mask).
    const gbuf::Raster<double>& sl = *p.slope;
    const gbuf::Grid& g = sl.grid();
    bw = g.h;
    const int nb = std::max(1, static_cast<int>(std::ceil((n1 - n0) / bw)) + 1);
    if (nb > 10'000'000) return Status(ErrorCode::kTooLarge, "raster region too wide for its pixel pitch");
    binMax.assign(static_cast<size_t>(nb), 0.0);
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double a = sl.at(i, j);
        if (std::isnan(a)) continue;
        const double x = g.cx(i), y = g.cy(j);
        if (x < b.x0 - g.h || x > b.x1 + g.h || y < b.y0 - g.h || y > b.y1 + g.h) continue;
        if (p.mask && !MaskAt(*p.mask, x, y)) continue;
        const int k = std::clamp(static_cast<int>(std::floor((Eigen::Vector2d(x, y).dot(n) - n0) / bw)), 0, nb - 1);
        binMax[static_cast<size_t>(k)] = std::max(binMax[static_cast<size_t>(k)], std::min(a, p.scallopMaxSlopeDeg));
      }
    double at = n0;
    pos.push_back(at);
    while (at < n1) {
      at = std::min(n1, at + scallopStep(at));
      pos.push_back(at);
      if (pos.size() > 1'000'000) return Status(ErrorCode::kTooLarge, "constant scallop needs more than 1e6 passes");
    }
  } else {
    const int cnt = std::max(1, static_cast<int>(std::ceil((n1 - n0) / p.stepoverMm - 1e-9)));
    if (cnt > 1'000'000) return Status(ErrorCode::kTooLarge, "raster needs more than 1e6 passes; raise the step-over");
    for (int k = 0; k <= cnt; ++k) pos.push_back(k == cnt ? n1 : n0 + (n1 - n0) * k / cnt);
  }
  if (onRows) {
    // Each pass on a row of the map, no farther from the one before than its own step (the
    // step-over, or the constant-scallop step): the first on the first row in the region, each
    // next on the last row within its step of the previous pass, the last row of the region
    // closing. A step under one row pitch cannot be kept on rows: then the passes stay where
    // they are and sample the model.
    const int jlo = std::max(0, static_cast<int>(std::ceil((n0 - mg->y0) / mg->h - 0.5 - 1e-9)));
    const int jhi = std::min(mg->ny - 1, static_cast<int>(std::floor((n1 - mg->y0) / mg->h - 0.5 + 1e-9)));
    std::vector<double> rows;
    bool fits = jlo <= jhi;
    if (fits) {
      int j = jlo;
      rows.push_back(mg->cy(j));
      // Constant scallop: each next row within the step the row the pass is on allows.
      while (p.scallopMm > 0 && j < jhi && fits) {
        const int m = static_cast<int>(std::floor(scallopStep(mg->cy(j)) / mg->h + 1e-9));
        if (m < 1) fits = false;
        else rows.push_back(mg->cy(j = std::min(jhi, j + m)));
      }
      for (size_t k = 1; p.scallopMm <= 0 && k < pos.size() && j < jhi; ++k) {
        // The requested step-over (the even division of the region is for passes off the rows).
        const double step = p.stepoverMm;
        const int m = static_cast<int>(std::floor(step / mg->h + 1e-9));
        if (m < 1) {
          fits = false;
          break;
        }
        j = std::min(jhi, j + m);
        rows.push_back(mg->cy(j));
        // Passes the snapping fell behind by: keep stepping at the last step until the region ends.
        if (k + 1 == pos.size())
          while (j < jhi) {
            j = std::min(jhi, j + m);
            rows.push_back(mg->cy(j));
          }
      }
    }
    if (fits) pos = std::move(rows);
    else mg = nullptr;
  }

  // Each pass: the line n = pos[k] clipped to the region, split where the mask forbids.
  struct Span {
    Eigen::Vector2d a, b;
    int pass;
  };
  std::vector<Span> spans;
  const double hm = p.mask ? 0.5 * p.mask->grid().h : 0;
  for (size_t k = 0; k < pos.size(); ++k) {
    const Eigen::Vector2d o = pos[k] * n;  // point of the pass at s = 0
    double lo = s0, hi = s1;
    // Clip s to the rectangle: x = o.x + s·d.x within [x0, x1], same for y.
    auto clip = [&](double oc, double dc, double c0, double c1) {
      if (std::abs(dc) < 1e-15) {
        if (oc < c0 - 1e-9 || oc > c1 + 1e-9) lo = 1, hi = 0;
        return;
      }
      double t0 = (c0 - oc) / dc, t1 = (c1 - oc) / dc;
      if (t0 > t1) std::swap(t0, t1);
      lo = std::max(lo, t0), hi = std::min(hi, t1);
    };
    clip(o.x(), d.x(), b.x0, b.x1);
    clip(o.y(), d.y(), b.y0, b.y1);
    if (mg) {  // ends on the map's columns, inside the region
      lo = mg->cx(std::max(0, static_cast<int>(std::ceil((lo - mg->x0) / mg->h - 0.5 - 1e-9))));
      hi = mg->cx(std::min(mg->nx - 1, static_cast<int>(std::floor((hi - mg->x0) / mg->h - 0.5 + 1e-9))));
    }
    if (!(hi > lo)) continue;
    if (!p.mask) {
      spans.push_back({o + lo * d, o + hi * d, static_cast<int>(k)});
      continue;
    }
    const int steps = std::max(1, static_cast<int>(std::ceil((hi - lo) / hm)));
    double start = 0;
    bool in = false;
    for (int q = 0; q <= steps; ++q) {
      const double s = lo + (hi - lo) * q / steps;
      const Eigen::Vector2d xy = o + s * d;
      const bool ok = MaskAt(*p.mask, xy.x(), xy.y());
      if (ok && !in) start = s, in = true;
      if ((!ok || q == steps) && in) {
        double a0 = start, a1 = ok ? s : lo + (hi - lo) * (q - 1) / steps;
        if (mg) {  // inward onto the map's columns
          a0 = mg->cx(std::max(0, static_cast<int>(std::ceil((a0 - mg->x0) / mg->h - 0.5 - 1e-9))));
          a1 = mg->cx(std::min(mg->nx - 1, static_cast<int>(std::floor((a1 - mg->x0) / mg->h - 0.5 + 1e-9))));
        }
        if (a1 - a0 >= p.sampling.minPitchMm) spans.push_back({o + a0 * d, o + a1 * d, static_cast<int>(k)});
        in = false;
      }
    }
  }

  std::vector<Run> runs(spans.size());
  std::vector<PassStats> ps(spans.size());
  std::vector<int64_t> mapRead(spans.size(), 0);
  tbb::parallel_for(size_t{0}, spans.size(), [&](size_t k) {
    const Span& sp = spans[k];
    // Zig-zag: odd passes backwards. One-way: climb keeps the uncut side (+n, where the next
    // pass goes) on the right of travel: travel along −d (right of −d is +n); conventional +d.
    bool reverse = p.zigzag ? (sp.pass % 2 == 1) : p.climb;
    const Eigen::Vector2d a = reverse ? sp.b : sp.a, e = reverse ? sp.a : sp.b;
    std::vector<double> uniform;
    if (mg) {
      const int j = gbuf::ClampIndex(std::round((a.y() - mg->y0) / mg->h - 0.5), 0, mg->ny - 1);
      const int ia = gbuf::ClampIndex(std::round((a.x() - mg->x0) / mg->h - 0.5), 0, mg->nx - 1);
      const int ie = gbuf::ClampIndex(std::round((e.x() - mg->x0) / mg->h - 0.5), 0, mg->nx - 1);
      const int n = PassIntervals(a, e, p.sampling.pitchMm);
      if (std::abs(ie - ia) == n) {
        const int step = ie >= ia ? 1 : -1;
        for (int q = 0; q <= n; ++q) uniform.push_back(map->at(ia + step * q, j));
        for (double v : uniform)
          if (std::isnan(v)) uniform.clear();  // outside the map's mask: ask the model
      }
    }
    runs[k].pts = SamplePass(cl, a, e, p.sampling, &ps[k], uniform.empty() ? nullptr : &uniform);
    mapRead[k] = static_cast<int64_t>(uniform.size());
    runs[k].reversible = p.zigzag;
    runs[k].kind = "pass";
  });
  if (st) {
    *st = {};
    st->passes = static_cast<int>(pos.size());
    st->minStepMm = 1e300, st->maxStepMm = 0;
    // The last step only closes on the region's edge: not a step the scallop chose.
    for (size_t k = 1; k + (pos.size() > 2 ? 1 : 0) < pos.size(); ++k) {
      st->minStepMm = std::min(st->minStepMm, pos[k] - pos[k - 1]);
      st->maxStepMm = std::max(st->maxStepMm, pos[k] - pos[k - 1]);
    }
    if (pos.size() < 2) st->minStepMm = 0;
    for (const PassStats& s : ps) st->sampling.Add(s);
    for (int64_t v : mapRead) st->mapSamples += v;
  }
  return runs;
}

}  // namespace cam

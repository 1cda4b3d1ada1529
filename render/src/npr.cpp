#include "render/npr.h"

#include <algorithm>
#include <bit>
#include <cmath>

#include "iso_segments.h"

namespace render {

using Eigen::Vector3d;

const char* LineKindName(LineKind k) {
  switch (k) {
    case LineKind::kProfile: return "profile";
    case LineKind::kCrease: return "crease";
    case LineKind::kBoundary: return "boundary";
    case LineKind::kContour: return "contour";
    case LineKind::kHatch: return "hatch";
    case LineKind::kPathCut: return "path-cut";
    case LineKind::kPathRapid: return "path-rapid";
    case LineKind::kPathPlunge: return "path-plunge";
  }
  return "?";
}

namespace {

struct PixelView {
  // Per pixel: view point, normal, the toward-viewer ray vector (unnormalised: (−u, −v, 1) in
  // perspective, (0, 0, 1) orthographic).
  const ViewBuffer& vb;
  bool persp;
  double h;
  explicit PixelView(const ViewBuffer& b) : vb(b), persp(b.view.rays.perspective), h(b.view.grid.h) {}
  Vector3d W(int i, int j) const {
    return persp ? Vector3d(-vb.view.grid.cx(i), -vb.view.grid.cy(j), 1) : Vector3d(0, 0, 1);
  }
};

}  // namespace

EdgeMaps DetectEdges(const ViewBuffer& vb, const EdgeParams& p) {
  const gbuf::Grid& g = vb.view.grid;
  EdgeMaps e;
  e.lines = gbuf::Raster<uint8_t>(g, 0);
  e.breaks = gbuf::Raster<uint8_t>(g, 0);
  const PixelView pv(vb);
  const double cosCrease = std::cos(p.creaseAngleDeg * M_PI / 180);
  const double cosPatch = std::cos(p.patchAngleDeg * M_PI / 180);
  const double tanCrease = std::tan(std::min(p.creaseAngleDeg, 89.9) * M_PI / 180);
  const bool persp = vb.view.rays.perspective;
  const double* depth = vb.gb.depth.values().data();
  const gbuf::Normal3f* normal = vb.gb.normal.values().data();
  const int32_t* object = vb.gb.object.values().data();
  const int32_t* patch = vb.patch.values().data();
  const uint8_t* back = vb.back.values().data();
  uint8_t* lines = e.lines.values().data();
  uint8_t* breaks = e.breaks.values().data();
  const size_t nSmooth = vb.smoothPatch.size();
  // The depth pixel b's tangent plane predicts on pixel a's line of sight.
  auto predict = [&](size_t b, double ub, double vb_, double ua, double va, bool& grazing) {
    const gbuf::Normal3f& n = normal[b];
    const double zb = depth[b];
    if (!persp) {
      // Orthographic: z = zb − (nx (ua − ub) + ny (va − vb)) / nz.
      if (std::fabs(n.z) < 1e-6) {
        grazing = true;
        return 0.0;
      }
      return zb - (n.x * (ua - ub) + n.y * (va - vb_)) / n.z;
    }
    // Perspective: the plane n·(X − Pb) = 0 meets the ray (−z ua, −z va, z) at
    // z = n·Pb / n·(−ua, −va, 1).
    const double nP = n.x * (-zb * ub) + n.y * (-zb * vb_) + n.z * zb;
    const double den = n.z - n.x * ua - n.y * va;
    if (std::fabs(den) < 1e-6) {
      grazing = true;
      return 0.0;
    }
    return nP / den;
  };
  auto dot = [](const gbuf::Normal3f& a, const gbuf::Normal3f& b) {
    return static_cast<double>(a.x) * b.x + static_cast<double>(a.y) * b.y + static_cast<double>(a.z) * b.z;
  };
  for (int j = 0; j < g.ny; ++j) {
    const double vj = g.cy(j);
    for (int i = 0; i < g.nx; ++i) {
      const size_t a = static_cast<size_t>(g.index(i, j));
      const bool ha = depth[a] != gbuf::kNoHit;
      const double ui = g.cx(i);
      for (int dir = 0; dir < 2; ++dir) {
        const int qi = i + (dir == 0), qj = j + (dir == 1);
        if (qi >= g.nx || qj >= g.ny) continue;  // the picture's edge is no line of the part
        const size_t b = static_cast<size_t>(g.index(qi, qj));
        const bool hb = depth[b] != gbuf::kNoHit;
        const uint8_t br = dir == 0 ? kBreakRight : kBreakUp;
        if (!ha && !hb) continue;
        if (ha != hb) {
          lines[ha ? a : b] |= Bit(LineKind::kProfile);
          breaks[a] |= br;
          continue;
        }
        const size_t nearer = depth[b] > depth[a] ? b : a;
        if (object[a] != object[b]) {
          breaks[a] |= br;
          if (p.objectBoundaries) lines[nearer] |= Bit(LineKind::kBoundary);
          // An object in front of another may also be a profile; fall through to test it.
        }
        if (back[a] != back[b]) {
          // A mesh's front next to its back: a border edge (or an inverted patch).
          breaks[a] |= br;
          lines[back[a] ? b : a] |= Bit(LineKind::kProfile);
          continue;
        }
        const double uq = g.cx(qi), vq = g.cy(qj);
        bool grazA = false, grazB = false;
        const double ra = depth[b] - predict(a, ui, vj, uq, vq, grazA);  // b above a's plane
        const double rb = depth[a] - predict(b, uq, vq, ui, vj, grazB);  // a above b's plane
        const double foot = persp ? g.h * -std::max(depth[a], depth[b]) : g.h;
        const double tau = p.profileStepPx * foot;
        bool profile;
        if (grazA && grazB) profile = false;
        else if (grazA) profile = std::fabs(rb) > tau;
        else if (grazB) profile = std::fabs(ra) > tau;
        else profile = ra * rb < 0 && std::min(std::fabs(ra), std::fabs(rb)) > tau;
        if (profile) {
          lines[nearer] |= Bit(LineKind::kProfile);
          breaks[a] |= br;
          continue;
        }
        if (object[a] != object[b]) continue;
        const double c = dot(normal[a], normal[b]);
        const int32_t pa = patch[a], pb = patch[b];
        const bool samePatch = pa == pb;
        const bool smooth = samePatch && pa >= 0 && static_cast<size_t>(pa) < nSmooth && vb.smoothPatch[static_cast<size_t>(pa)];
        if (c < cosCrease && !smooth) {
          lines[nearer] |= Bit(LineKind::kCrease);
        } else if (!samePatch && p.patchBoundaries && c <= cosPatch) {
          lines[nearer] |= Bit(LineKind::kBoundary);
        }
      }
    }
  }
  if (p.depthCreases) {
    // Second-order differential of depth: along each row and column, the angle between the
    // secants to the two neighbours (in units of the pixel footprint), where all three pixels lie
    // on one continuous surface. tan(θ2 − θ1) = (s2 − s1) / (1 + s1 s2).
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const size_t c = static_cast<size_t>(g.index(i, j));
        if (depth[c] == gbuf::kNoHit) continue;
        const double foot = persp ? g.h * -depth[c] : g.h;
        for (int dir = 0; dir < 2; ++dir) {
          const int di = dir == 0, dj = dir == 1;
          if (i - di < 0 || j - dj < 0 || i + di >= g.nx || j + dj >= g.ny) continue;
          const size_t m = static_cast<size_t>(g.index(i - di, j - dj)), q = static_cast<size_t>(g.index(i + di, j + dj));
          const uint8_t br = dir == 0 ? kBreakRight : kBreakUp;
          if ((breaks[m] & br) || (breaks[c] & br) || depth[m] == gbuf::kNoHit || depth[q] == gbuf::kNoHit) continue;
          const double s1 = (depth[c] - depth[m]) / foot, s2 = (depth[q] - depth[c]) / foot;
          const double den = 1 + s1 * s2;
          const double t = den > 0 ? std::fabs(s2 - s1) / den : INFINITY;
          if (t > tanCrease) lines[c] |= Bit(LineKind::kCrease);
        }
      }
  }
  return e;
}

double NiceInterval(double rangeMm, int lines) {
  if (!(rangeMm > 0) || !std::isfinite(rangeMm)) return 1;
  const double raw = rangeMm / std::max(1, lines);
  const double p10 = std::pow(10, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p10 >= raw) return m * p10;
  return 10 * p10;
}

namespace {

// Cells whose four corners are hit and pairwise continuous.
inline bool CellOk(const ViewBuffer& vb, const EdgeMaps& e, int i, int j) {
  const gbuf::Grid& g = vb.view.grid;
  if (i + 1 >= g.nx || j + 1 >= g.ny) return false;
  if (!vb.hit(i, j) || !vb.hit(i + 1, j) || !vb.hit(i, j + 1) || !vb.hit(i + 1, j + 1)) return false;
  return !(e.breaks.at(i, j) & (kBreakRight | kBreakUp)) && !(e.breaks.at(i + 1, j) & kBreakUp) &&
         !(e.breaks.at(i, j + 1) & kBreakRight);
}

}  // namespace

std::vector<Polyline> ContourLines(const ViewBuffer& vb, const EdgeMaps& edges, const ContourParams& p) {
  std::vector<Polyline> out;
  if (!(p.intervalMm > 0) || !std::isfinite(p.intervalMm) || !std::isfinite(p.baseMm)) return out;
  const gbuf::Grid& g = vb.view.grid;
  // World z of every hit pixel, in units of the interval above the base (levels are integers).
  const Eigen::RowVector3d zRow = vb.view.rays.R.row(2);
  const double oz = vb.view.rays.origin.z();
  std::vector<double> f(static_cast<size_t>(g.size()), 0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      if (vb.hit(i, j)) f[static_cast<size_t>(g.index(i, j))] = (zRow.dot(vb.ViewPoint(i, j)) + oz - p.baseMm) / p.intervalMm;
  detail::IsoSegments iso(g.nx);
  for (int j = 0; j + 1 < g.ny; ++j)
    for (int i = 0; i + 1 < g.nx; ++i) {
      if (!CellOk(vb, edges, i, j)) continue;
      const double c[4] = {f[static_cast<size_t>(g.index(i, j))], f[static_cast<size_t>(g.index(i + 1, j))],
                           f[static_cast<size_t>(g.index(i + 1, j + 1))], f[static_cast<size_t>(g.index(i, j + 1))]};
      const double lo = std::min({c[0], c[1], c[2], c[3]}), hi = std::max({c[0], c[1], c[2], c[3]});
      // Levels L with lo < L ≤ hi: some corner below, some at or above.
      const double k0 = std::floor(lo) + 1, k1 = std::floor(hi);
      for (double k = k0; k <= k1; ++k) iso.Cell(i, j, c, k, static_cast<int64_t>(k));
    }
  for (detail::Chain& ch : iso.Chains()) {
    Polyline pl;
    pl.pts = std::move(ch.pts);
    pl.closed = ch.closed;
    pl.kind = LineKind::kContour;
    if (p.indexEvery > 0 && ch.level % p.indexEvery == 0) pl.widthScale = static_cast<float>(p.indexWidth);
    out.push_back(std::move(pl));
  }
  return out;
}

gbuf::Raster<float> Tone(const ViewBuffer& vb, const ToneParams& p) {
  const gbuf::Grid& g = vb.view.grid;
  gbuf::Raster<float> t(g, 1.0f);
  const Vector3d l = p.light.normalized();
  const float lx = static_cast<float>(l.x()), ly = static_cast<float>(l.y()), lz = static_cast<float>(l.z());
  const float amb = static_cast<float>(p.ambient);
  const double* depth = vb.gb.depth.values().data();
  const gbuf::Normal3f* n = vb.gb.normal.values().data();
  float* out = t.values().data();
  for (size_t k = 0; k < static_cast<size_t>(g.size()); ++k) {
    if (depth[k] == gbuf::kNoHit) continue;
    const float d = std::max(0.0f, n[k].x * lx + n[k].y * ly + n[k].z * lz);
    out[k] = amb + (1 - amb) * d;
  }
  return t;
}

std::vector<Polyline> HatchLines(const ViewBuffer& vb, const EdgeMaps& edges, const gbuf::Raster<float>& tone,
                                 const HatchParams& p) {
  std::vector<Polyline> out;
  const gbuf::Grid& g = vb.view.grid;
  const int levels = std::clamp(p.levels, 0, 12);
  if (!(p.spacingPx > 0) || g.empty()) return out;
  // Reference footprint: at the mean depth of what is seen.
  double zSum = 0;
  int64_t nHit = 0;
  for (double z : vb.gb.depth.values())
    if (z != gbuf::kNoHit) zSum += z, ++nHit;
  if (nHit == 0) return out;
  const double foot = vb.view.FootprintMm(zSum / static_cast<double>(nHit));
  const double tilt = std::clamp(p.tiltDeg, 0.0, 89.0) * M_PI / 180;
  const double c = std::cos(tilt), s = std::sin(tilt);
  // The finest level's spacing in f (mm): on a plane facing the viewer f changes by c·foot per
  // pixel across the lines, so the finest lines are spacingPx apart there.
  const double finest = p.spacingPx * c * foot;
  const double kHalfSqrt2 = std::sqrt(0.5);
  for (int fam = 0; fam < (p.cross ? 2 : 1); ++fam) {
    const double top = fam == 0 ? p.lightTone : p.crossTone;
    if (!(top > 0)) continue;
    const Vector3d a(c * kHalfSqrt2, (fam == 0 ? 1 : -1) * c * kHalfSqrt2, s);
    std::vector<double> f(static_cast<size_t>(g.size()), 0);
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i)
        if (vb.hit(i, j)) f[static_cast<size_t>(g.index(i, j))] = a.dot(vb.ViewPoint(i, j)) / finest;
    detail::IsoSegments iso(g.nx);
    for (int j = 0; j + 1 < g.ny; ++j)
      for (int i = 0; i + 1 < g.nx; ++i) {
        const float t = 0.25f * (tone.at(i, j) + tone.at(i + 1, j) + tone.at(i, j + 1) + tone.at(i + 1, j + 1));
        if (!(t < top) || !CellOk(vb, edges, i, j)) continue;
        const double cv[4] = {f[static_cast<size_t>(g.index(i, j))], f[static_cast<size_t>(g.index(i + 1, j))],
                              f[static_cast<size_t>(g.index(i + 1, j + 1))], f[static_cast<size_t>(g.index(i, j + 1))]};
        // Screen gradient of f (levels per pixel) and the darkness of the cell.
        const double gx = 0.5 * ((cv[1] - cv[0]) + (cv[2] - cv[3])), gy = 0.5 * ((cv[3] - cv[0]) + (cv[2] - cv[1]));
        const double grad = std::hypot(gx, gy);
        if (!(grad > 0)) continue;
        const double dark = (top - t) / top;
        // Level m keeps lines 2^(levels−m) finest steps apart, (2^(levels−m))/grad pixels on
        // screen; the tone asks for spacingPx·2^(levels·(1−dark)): keep m ≤ mAllowed.
        const double mAllowed = std::log2(1 / grad) + levels * dark;
        if (mAllowed < 0) continue;
        const int m = std::min(levels, static_cast<int>(std::floor(mAllowed)));
        const int64_t step = int64_t{1} << (levels - m);
        const double lo = std::min({cv[0], cv[1], cv[2], cv[3]}), hi = std::max({cv[0], cv[1], cv[2], cv[3]});
        // Multiples of step with lo < L ≤ hi.
        const double k0 = (std::floor(lo / static_cast<double>(step)) + 1) * static_cast<double>(step);
        for (double k = k0; k <= hi; k += static_cast<double>(step)) iso.Cell(i, j, cv, k, static_cast<int64_t>(k));
      }
    for (detail::Chain& ch : iso.Chains()) {
      Polyline pl;
      pl.pts = std::move(ch.pts);
      pl.closed = ch.closed;
      pl.kind = LineKind::kHatch;
      out.push_back(std::move(pl));
    }
  }
  return out;
}

gbuf::Raster<gbuf::Rgb8> ToonShade(const ViewBuffer& vb, const gbuf::Raster<float>& tone, const ToonParams& p) {
  const gbuf::Grid& g = vb.view.grid;
  gbuf::Raster<gbuf::Rgb8> img(g, p.background);
  if (p.colors.empty()) return img;
  const double* depth = vb.gb.depth.values().data();
  const float* t = tone.values().data();
  gbuf::Rgb8* out = img.values().data();
  for (size_t k = 0; k < static_cast<size_t>(g.size()); ++k) {
    if (depth[k] == gbuf::kNoHit) continue;
    size_t band = 0;
    while (band < p.thresholds.size() && band + 1 < p.colors.size() && t[k] >= p.thresholds[band]) ++band;
    out[k] = p.colors[band];
  }
  return img;
}

}  // namespace render

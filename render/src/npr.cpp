#include "render/npr.h"

#include <algorithm>
#include <bit>
#include <cmath>

#include "gbuf/contours.h"
#include "gbuf/large_alloc.h"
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

// One pair of neighbouring pixels a, b (b to the right of or above a): lines and breaks.
// kPersp: the view's rays meet at the eye, so a tangent plane's prediction is along b's ray.
template <bool kPersp>
void DetectEdgesT(const ViewBuffer& vb, const EdgeParams& p, EdgeMaps& e) {
  const gbuf::Grid& g = vb.view.grid;
  const int nx = g.nx, ny = g.ny;
  const double cosCrease = std::cos(p.creaseAngleDeg * M_PI / 180);
  const double cosPatch = std::cos(p.patchAngleDeg * M_PI / 180);
  const double* depth = vb.gb.depth.values().data();
  const gbuf::Normal3f* normal = vb.gb.normal.values().data();
  const int32_t* object = vb.gb.object.values().data();
  const int32_t* patch = vb.patch.values().data();
  const uint8_t* back = vb.back.values().data();
  const uint8_t* smoothPatch = vb.smoothPatch.data();
  const int32_t nSmooth = static_cast<int32_t>(vb.smoothPatch.size());
  uint8_t* lines = e.lines.values().data();
  uint8_t* breaks = e.breaks.values().data();
  std::vector<double> us(static_cast<size_t>(nx)), vs(static_cast<size_t>(ny));
  for (int i = 0; i < nx; ++i) us[static_cast<size_t>(i)] = g.cx(i);
  for (int j = 0; j < ny; ++j) vs[static_cast<size_t>(j)] = g.cy(j);
  const double h = g.h, tau0 = p.profileStepPx * h;
  // The depth pixel b's tangent plane predicts on the line of sight through (ua, va); `grazing`
  // when that plane holds the line of sight (it predicts nothing).
  auto predict = [&](size_t b, double ub, double vb_, double ua, double va, bool& grazing) {
    const gbuf::Normal3f& n = normal[b];
    const double zb = depth[b];
    if constexpr (!kPersp) {
      // Orthographic: z = zb − (nx (ua − ub) + ny (va − vb)) / nz.
      if (std::fabs(n.z) < 1e-6f) {
        grazing = true;
        return 0.0;
      }
      return zb - (n.x * (ua - ub) + n.y * (va - vb_)) / n.z;
    } else {
      // Perspective: the plane n·(X − Pb) = 0 meets the ray (−z ua, −z va, z) at
      // z = n·Pb / n·(−ua, −va, 1).
      const double nP = zb * (n.z - n.x * ub - n.y * vb_);
      const double den = n.z - n.x * ua - n.y * va;
      if (std::fabs(den) < 1e-6) {
        grazing = true;
        return 0.0;
      }
      return nP / den;
    }
  };
  auto pair = [&](size_t a, size_t b, double ua, double va, double ub, double vb_, uint8_t br) {
    const double za = depth[a], zb = depth[b];
    const bool ha = za != gbuf::kNoHit, hb = zb != gbuf::kNoHit;
    if (!ha && !hb) return;
    if (ha != hb) {
      lines[ha ? a : b] |= Bit(LineKind::kProfile);
      breaks[a] |= br;
      return;
    }
    const size_t nearer = zb > za ? b : a;
    const bool otherObject = object[a] != object[b];
    if (otherObject) {
      breaks[a] |= br;
      if (p.objectBoundaries) lines[nearer] |= Bit(LineKind::kBoundary);
    }
    if (back[a] != back[b]) {
      // A mesh's front next to its back: a border edge (or an inverted patch).
      breaks[a] |= br;
      lines[back[a] ? b : a] |= Bit(LineKind::kProfile);
      return;
    }
    bool grazA = false, grazB = false;
    const double ra = zb - predict(a, ua, va, ub, vb_, grazA);  // b above a's plane
    const double rb = za - predict(b, ub, vb_, ua, va, grazB);  // a above b's plane
    // The threshold in pixel footprints at the nearer depth.
    const double tau = kPersp ? tau0 * -std::max(za, zb) : tau0;
    bool profile;
    if (grazA && grazB) profile = false;
    else if (grazA) profile = std::fabs(rb) > tau;
    else if (grazB) profile = std::fabs(ra) > tau;
    else profile = ra * rb < 0 && std::min(std::fabs(ra), std::fabs(rb)) > tau;
    if (profile) {
      lines[nearer] |= Bit(LineKind::kProfile);
      breaks[a] |= br;
      return;
    }
    if (otherObject) return;
    const gbuf::Normal3f &na = normal[a], &nb = normal[b];
    const double c = static_cast<double>(na.x) * nb.x + static_cast<double>(na.y) * nb.y + static_cast<double>(na.z) * nb.z;
    if (c >= cosPatch && p.patchAngleDeg > 0) return;  // the surface hardly bends here: no line of any kind
    const int32_t pa = patch[a], pb = patch[b];
    const bool samePatch = pa == pb;
    const bool smooth = samePatch && pa >= 0 && pa < nSmooth && smoothPatch[pa];
    if (c < cosCrease && !smooth) lines[nearer] |= Bit(LineKind::kCrease);
    else if (!samePatch && p.patchBoundaries) lines[nearer] |= Bit(LineKind::kBoundary);
  };
  for (int j = 0; j < ny; ++j) {
    const double vj = vs[static_cast<size_t>(j)];
    const size_t row = static_cast<size_t>(j) * nx;
    for (int i = 0; i < nx; ++i) {
      const size_t a = row + static_cast<size_t>(i);
      const double ui = us[static_cast<size_t>(i)];
      if (i + 1 < nx) pair(a, a + 1, ui, vj, us[static_cast<size_t>(i + 1)], vj, kBreakRight);
      if (j + 1 < ny) pair(a, a + static_cast<size_t>(nx), ui, vj, ui, vs[static_cast<size_t>(j + 1)], kBreakUp);
    }
  }
}

}  // namespace

EdgeMaps DetectEdges(const ViewBuffer& vb, const EdgeParams& p) {
  const gbuf::Grid& g = vb.view.grid;
  EdgeMaps e;
  e.lines = gbuf::Raster<uint8_t>(g, 0);
  e.breaks = gbuf::Raster<uint8_t>(g, 0);
  if (g.empty()) return e;
  if (vb.view.rays.perspective) DetectEdgesT<true>(vb, p, e);
  else DetectEdgesT<false>(vb, p, e);
  const bool persp = vb.view.rays.perspective;
  const double* depth = vb.gb.depth.values().data();
  uint8_t* lines = e.lines.values().data();
  uint8_t* breaks = e.breaks.values().data();
  if (p.depthCreases) {
    // Second-order differential of depth: along each row and column, the angle between the
    // secants to the two neighbours (in units of the pixel footprint), where all three pixels lie
    // on one continuous surface. tan(θ2 − θ1) = (s2 − s1) / (1 + s1 s2).
    const double tanCrease = std::tan(std::min(p.creaseAngleDeg, 89.9) * M_PI / 180);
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
  if (p.creasesAsProfiles) {
    const uint8_t crease = Bit(LineKind::kCrease), profile = Bit(LineKind::kProfile);
    for (uint8_t& l : e.lines.values())
      if (l & crease) l = static_cast<uint8_t>((l & ~crease) | profile);
  }
  // Cells (between the centres of (i, j), (i+1, j), (i, j+1), (i+1, j+1)) on one continuous surface.
  const int nx = g.nx;
  for (int j = 0; j + 1 < g.ny; ++j) {
    const size_t row = static_cast<size_t>(j) * nx;
    for (int i = 0; i + 1 < nx; ++i) {
      const size_t a = row + static_cast<size_t>(i), b = a + 1, c = a + static_cast<size_t>(nx), d = c + 1;
      if (depth[a] == gbuf::kNoHit || depth[b] == gbuf::kNoHit || depth[c] == gbuf::kNoHit || depth[d] == gbuf::kNoHit) continue;
      if ((breaks[a] & (kBreakRight | kBreakUp)) | (breaks[b] & kBreakUp) | (breaks[c] & kBreakRight)) continue;
      breaks[a] |= kCellOk;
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

// Per pixel of a row: f = a·P + c for the view point P (an affine function of the surface
// point), and floor(f + kOnLevel) (IsoSegments counts values within kOnLevel below a level as on
// it). Rows are made as the cell loops reach them (two at a time), not stored for the picture.
constexpr double kOnLevel = 1e-7;
constexpr double kMaxLevelsPerCell = 4096;
class FieldRows {
 public:
  FieldRows(const ViewBuffer& vb, const Eigen::Vector3d& a, double c)
      : vb_(vb), a_(a), c_(c), persp_(vb.view.rays.perspective) {}
  void Row(int j, double* f, double* band) const {
    const gbuf::Grid& g = vb_.view.grid;
    const double v = g.cy(j);
    const double* depth = vb_.gb.depth.row(j);
    // Orthographic: f = a·(u, v, z) + c; perspective: f = z·(a_z − a_x u − a_y v) + c.
    const double base = c_ + a_.y() * v;
    for (int i = 0; i < g.nx; ++i) {
      const double z = depth[i];
      if (z == gbuf::kNoHit) {
        f[i] = 0;
        band[i] = 0;
        continue;
      }
      const double u = g.cx(i);
      f[i] = persp_ ? z * (a_.z() - a_.x() * u - a_.y() * v) + c_ : a_.x() * u + a_.z() * z + base;
      band[i] = std::floor(f[i] + kOnLevel);
    }
  }

 private:
  const ViewBuffer& vb_;
  Eigen::Vector3d a_;
  double c_;
  bool persp_;
};

}  // namespace

std::vector<Polyline> ContourLines(const ViewBuffer& vb, const EdgeMaps& edges, const ContourParams& p) {
  std::vector<Polyline> out;
  if (!(p.intervalMm > 0) || !std::isfinite(p.intervalMm) || !std::isfinite(p.baseMm)) return out;
  const gbuf::Grid& g = vb.view.grid;
  // World z in units of the interval above the base (levels are integers).
  const Eigen::Vector3d zRow = vb.view.rays.R.row(2).transpose() / p.intervalMm;
  const FieldRows rows(vb, zRow, (vb.view.rays.origin.z() - p.baseMm) / p.intervalMm);
  const size_t nx = static_cast<size_t>(g.nx);
  std::vector<double> f0(nx), b0(nx), f1(nx), b1(nx);
  const uint8_t* cells = edges.breaks.values().data();
  // Steep cells: a corner's normal less upward (world z) than cos(maxSlope).
  const bool slopeLimit = p.maxSlopeDeg < 90;
  const double minUp = std::cos(std::clamp(p.maxSlopeDeg, 0.0, 90.0) * M_PI / 180);
  const Eigen::RowVector3d up = vb.view.rays.R.row(2);
  const gbuf::Normal3f* normal = vb.gb.normal.values().data();
  auto steep = [&](size_t k) { return up.x() * normal[k].x + up.y() * normal[k].y + up.z() * normal[k].z < minUp; };
  // Pixels too near an edge line (EdgeParams' kinds): a disc dilation of the line pixels.
  gbuf::Mask nearEdge;
  if (p.edgeClearancePx > 0) {
    gbuf::Mask lineMask(g, 0);
    const uint8_t edgeKinds = Bit(LineKind::kProfile) | Bit(LineKind::kCrease) | Bit(LineKind::kBoundary);
    for (size_t k = 0; k < lineMask.values().size(); ++k) lineMask.values()[k] = (edges.lines.values()[k] & edgeKinds) != 0;
    nearEdge = gbuf::DilateDisc(lineMask, p.edgeClearancePx * g.h);
  }
  const uint8_t* near = nearEdge.empty() ? nullptr : nearEdge.values().data();
  detail::IsoSegments iso(g.nx);
  if (g.ny > 0) rows.Row(0, f0.data(), b0.data());
  for (int j = 0; j + 1 < g.ny; ++j) {
    rows.Row(j + 1, f1.data(), b1.data());
    const uint8_t* cr = cells + static_cast<size_t>(j) * nx;
    for (int i = 0; i + 1 < g.nx; ++i) {
      if (!(cr[i] & kCellOk)) continue;
      if (slopeLimit) {
        const size_t k = static_cast<size_t>(j) * nx + static_cast<size_t>(i);
        if (steep(k) || steep(k + 1) || steep(k + nx) || steep(k + nx + 1)) continue;
      }
      if (near) {
        const size_t k = static_cast<size_t>(j) * nx + static_cast<size_t>(i);
        if (near[k] | near[k + 1] | near[k + nx] | near[k + nx + 1]) continue;
      }
      const double q0 = b0[static_cast<size_t>(i)], q1 = b0[static_cast<size_t>(i + 1)], q2 = b1[static_cast<size_t>(i + 1)],
                   q3 = b1[static_cast<size_t>(i)];
      const double lo = std::min({q0, q1, q2, q3}), hi = std::max({q0, q1, q2, q3});
      if (lo == hi) continue;  // no level between the corners
      // Levels are counted in doubles: beyond 2^52 a level plus one is the same double, and a
      // cell crossing more than kMaxLevelsPerCell levels would be a solid smear of lines (an
      // interval far below the surface's relief). Neither is drawn.
      if (!(std::fabs(lo) < 0x1p52 && std::fabs(hi) < 0x1p52) || hi - lo > kMaxLevelsPerCell) continue;
      const double c[4] = {f0[static_cast<size_t>(i)], f0[static_cast<size_t>(i + 1)], f1[static_cast<size_t>(i + 1)], f1[static_cast<size_t>(i)]};
      for (double k = lo + 1; k <= hi; ++k) iso.Cell(i, j, c, k, static_cast<int64_t>(k));
    }
    f0.swap(f1);
    b0.swap(b1);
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
  const gbuf::Normal3f* n = vb.ShadingNormals().values().data();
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
  // pixel across the lines, so the finest lines are spacingPx apart there. f is measured in
  // finest steps (levels are integers).
  const double finest = p.spacingPx * c * foot;
  const double spacing2 = p.spacingPx * p.spacingPx;
  const double kHalfSqrt2 = std::sqrt(0.5);
  const uint8_t* cells = edges.breaks.values().data();
  const float* t = tone.values().data();
  const size_t nx = static_cast<size_t>(g.nx);
  std::vector<double> f0(nx), b0(nx), f1(nx), b1(nx);
  for (int fam = 0; fam < (p.cross ? 2 : 1); ++fam) {
    const float top = static_cast<float>(fam == 0 ? p.lightTone : p.crossTone);
    if (!(top > 0)) continue;
    const Eigen::Vector3d a = Eigen::Vector3d(c * kHalfSqrt2, (fam == 0 ? 1 : -1) * c * kHalfSqrt2, s) / finest;
    const FieldRows rows(vb, a, 0);
    detail::IsoSegments iso(g.nx);
    if (g.ny > 0) rows.Row(0, f0.data(), b0.data());
    for (int j = 0; j + 1 < g.ny; ++j) {
      rows.Row(j + 1, f1.data(), b1.data());
      const size_t row = static_cast<size_t>(j) * nx;
      for (int i = 0; i + 1 < g.nx; ++i) {
        const size_t k = row + static_cast<size_t>(i);
        if (!(cells[k] & kCellOk)) continue;
        const size_t ii = static_cast<size_t>(i);
        const double q0 = b0[ii], q1 = b0[ii + 1], q2 = b1[ii + 1], q3 = b1[ii];
        const double lo = std::min({q0, q1, q2, q3}), hi = std::max({q0, q1, q2, q3});
        if (lo == hi) continue;  // no line of the finest level crosses this cell
        const float tc = 0.25f * (t[k] + t[k + 1] + t[k + 1 + nx] + t[k + nx]);
        if (!(tc < top)) continue;
        const double cv[4] = {f0[ii], f0[ii + 1], f1[ii + 1], f1[ii]};
        // Screen gradient of f (finest steps per pixel) and the darkness of the cell.
        const double gx = 0.5 * ((cv[1] - cv[0]) + (cv[2] - cv[3])), gy = 0.5 * ((cv[3] - cv[0]) + (cv[2] - cv[1]));
        const double grad2 = gx * gx + gy * gy;
        const double dark = (top - tc) / top;
        // Level m keeps every 2^(levels−m)-th finest line, 2^(levels−m)/grad pixels apart on
        // screen; the tone asks for at least spacingPx·2^(levels·(1−dark)):
        // m ≤ levels·dark − log2(spacingPx·grad) (on a plane facing the viewer grad = 1/spacingPx).
        const double mAllowed = levels * dark - 0.5 * std::log2(grad2 * spacing2);
        if (!(mAllowed >= 0)) continue;
        const int m = std::min(levels, static_cast<int>(mAllowed));
        const double step = static_cast<double>(int64_t{1} << (levels - m));
        // Multiples of step among the levels lo + 1 .. hi.
        for (double L = std::ceil((lo + 1) / step) * step; L <= hi; L += step) iso.Cell(i, j, cv, L, static_cast<int64_t>(L));
      }
      f0.swap(f1);
      b0.swap(b1);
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

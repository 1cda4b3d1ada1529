#include "render/ray_buffer.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>

#include "gbuf/predicates.h"

namespace render {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2 * std::numbers::pi;
constexpr int kBins = 64;  // α/β bins: one 64-bit occupancy word per row

float Down(double v) {
  float f = static_cast<float>(v);
  if (static_cast<double>(f) > v) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
  return f;
}
float Up(double v) {
  float f = static_cast<float>(v);
  if (static_cast<double>(f) < v) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

uint64_t LowMask(int b) { return b >= 63 ? ~uint64_t{0} : ((uint64_t{1} << (b + 1)) - 1); }

// Uniform bins over [lo, hi]; values outside clamp to the end bins (conservative both ways:
// a value below lo lands in bin 0, which holds only entries whose bound is ≥ lo anyway).
struct Bins {
  double lo = 0, scale = 0;
  int n = 1;
  void Set(double l, double h, int count) {
    n = count;
    lo = l;
    scale = h > l ? count / (h - l) : 0;
  }
  int operator()(double v) const {
    const double x = (v - lo) * scale;
    if (!(x > 0)) return 0;
    if (x >= n - 1) return n - 1;
    return static_cast<int>(x);
  }
};

// Bins at the quantiles of the values they will hold: equal counts per bin whatever the spread
// (a floor far wider than the part would otherwise squeeze the part into a few uniform bins).
// Monotone, so a bound in a lower bin is never above a value in a higher one.
struct QuantileBins {
  std::vector<double> edges;  // count − 1 increasing thresholds
  int n = 1;
  void Set(std::vector<double> values, int count) {
    n = count;
    edges.clear();
    if (values.empty()) return;
    std::sort(values.begin(), values.end());
    for (int k = 1; k < count; ++k) edges.push_back(values[values.size() * static_cast<size_t>(k) / static_cast<size_t>(count)]);
  }
  int operator()(double v) const {
    return static_cast<int>(std::upper_bound(edges.begin(), edges.end(), v) - edges.begin());
  }
};

double WrapTwoPi(double a) {
  a = std::fmod(a, kTwoPi);
  if (a < 0) a += kTwoPi;
  return a;
}

// Cylindrical bounds of a triangle about a line through `origin` with unit direction `axis`
// (e1, e2 complete the frame): exact φ-range (or `full` when the line's projection lies in the
// triangle's), exact distance range [rMin, rMax] to the line, and the range of s along it.
struct Cyl {
  bool full = false;
  double phiLo = 0, phiSpan = 0;  // φ in [phiLo, phiLo + phiSpan] (phiSpan < π)
  double rMin = 0, rMax = 0, sMin = 0, sMax = 0;
};

double PointSegDist(const Vec2& a, const Vec2& b) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double l2 = dx * dx + dy * dy;
  double t = l2 > 0 ? -(a.x * dx + a.y * dy) / l2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(a.x + t * dx, a.y + t * dy);
}

Cyl CylBounds(const SceneGeometry& g, int32_t t, const Vec3& origin, const Vec3& axis, const Vec3& e1,
              const Vec3& e2) {
  Cyl c;
  Vec2 w[3];
  double s[3];
  for (int k = 0; k < 3; ++k) {
    const Vec3 d = g.v(t, k) - origin;
    s[k] = axis.dot(d);
    w[k] = {e1.dot(d), e2.dot(d)};
  }
  c.sMin = std::min({s[0], s[1], s[2]});
  c.sMax = std::max({s[0], s[1], s[2]});
  c.rMax = std::max({std::hypot(w[0].x, w[0].y), std::hypot(w[1].x, w[1].y), std::hypot(w[2].x, w[2].y)});
  const int o0 = gbuf::Orient2dSign(w[0].x, w[0].y, w[1].x, w[1].y, 0, 0);
  const int o1 = gbuf::Orient2dSign(w[1].x, w[1].y, w[2].x, w[2].y, 0, 0);
  const int o2 = gbuf::Orient2dSign(w[2].x, w[2].y, w[0].x, w[0].y, 0, 0);
  if ((o0 >= 0 && o1 >= 0 && o2 >= 0) || (o0 <= 0 && o1 <= 0 && o2 <= 0)) {
    c.full = true;  // the line pierces the triangle (or grazes it): every angle
    c.rMin = 0;
    c.phiLo = -kPi;
    c.phiSpan = kTwoPi;
    return c;
  }
  c.rMin = std::min({PointSegDist(w[0], w[1]), PointSegDist(w[1], w[2]), PointSegDist(w[2], w[0])});
  const double th0 = std::atan2(w[0].y, w[0].x);
  double lo = 0, hi = 0;
  for (int k = 1; k < 3; ++k) {
    double dlt = std::atan2(w[k].y, w[k].x) - th0;
    if (dlt > kPi) dlt -= kTwoPi;
    if (dlt < -kPi) dlt += kTwoPi;
    lo = std::min(lo, dlt);
    hi = std::max(hi, dlt);
  }
  c.phiLo = th0 + lo;
  c.phiSpan = hi - lo;
  return c;
}

// Lower bound of atan2(r, s) over the box [rMin, rMax] × (−∞.., sMax]: the angle from the +s axis.
double MinAngle(double rMin, double rMax, double sMax) {
  return sMax > 0 ? std::atan2(rMin, sMax) : std::atan2(rMax, sMax);
}
double MaxAngle(double rMin, double rMax, double sMin) {
  return sMin < 0 ? std::atan2(rMin, sMin) : std::atan2(rMax, sMin);
}

// The covered part of the circle by a set of arcs: start and length of the smallest arc holding
// them all (the complement of the largest gap), on a 4096-bin discretization padded by one bin.
void CoveredArc(const std::vector<std::array<double, 2>>& arcs, double& start, double& length) {
  constexpr int kN = 4096;
  if (arcs.empty()) {
    start = 0;
    length = kTwoPi;
    return;
  }
  std::vector<uint8_t> cov(kN, 0);
  for (const auto& a : arcs) {
    const double b0 = WrapTwoPi(a[0]) / kTwoPi * kN;
    const int i0 = static_cast<int>(std::floor(b0)) - 1;
    const int cnt = static_cast<int>(std::ceil(a[1] / kTwoPi * kN)) + 3;
    for (int k = 0; k < cnt && k < kN; ++k) cov[static_cast<size_t>(((i0 + k) % kN + kN) % kN)] = 1;
  }
  int best = 0, bestEnd = -1, run = 0;
  for (int k = 0; k < 2 * kN; ++k) {
    if (cov[static_cast<size_t>(k % kN)]) {
      run = 0;
    } else if (++run > best) {
      best = std::min(run, kN);
      bestEnd = k % kN;
    }
  }
  if (best == 0 || best >= kN) {
    start = 0;
    length = kTwoPi;
    return;
  }
  start = (bestEnd + 1) * kTwoPi / kN;
  length = kTwoPi * (kN - best) / kN;
}

// CSR lists over cells plus occupancy masks.
template <class Entry>
struct Cells {
  std::vector<int32_t> offset;  // size cells + 1
  std::vector<Entry> entries;
  void Build(size_t cells, const std::vector<std::pair<int32_t, Entry>>& items) {
    offset.assign(cells + 1, 0);
    for (const auto& it : items) ++offset[static_cast<size_t>(it.first) + 1];
    for (size_t c = 0; c < cells; ++c) offset[c + 1] += offset[c];
    entries.resize(items.size());
    std::vector<int32_t> fill(offset.begin(), offset.end() - 1);
    for (const auto& it : items) entries[static_cast<size_t>(fill[static_cast<size_t>(it.first)]++)] = it.second;
  }
};

bool FacesAwayFromAll(const SceneGeometry& g, int32_t t, const Vec3* pts, int n) {
  if (!g.closed[static_cast<size_t>(t)]) return false;
  const Vec3& nt = g.normals[static_cast<size_t>(t)];
  const Vec3& x0 = g.v(t, 0);
  for (int k = 0; k < n; ++k)
    if (nt.dot(pts[k] - x0) > 0) return false;
  return true;
}

bool Degenerate(const SceneGeometry& g, int32_t t) {
  const Vec3& n = g.normals[static_cast<size_t>(t)];
  return n.x() == 0 && n.y() == 0 && n.z() == 0;
}

// ---------------------------------------------------------------------------------- area light
class AreaBuffer final : public RayBuffer {
 public:
  struct Entry {
    int32_t tri;
    float au, bu, av, bv;
  };

  AreaBuffer(const AreaLightFrame& l, const SceneGeometry& g) : l_(l) {
    std::vector<Vec3> lv;
    for (const Vec2& p : l.polygon) lv.push_back(l.origin + p.x * l.e1 + p.y * l.e2);
    std::vector<std::pair<Entry, int>> kept;
    for (int32_t t = 0; t < g.size(); ++t) {
      if (Degenerate(g, t)) continue;
      if (FacesAwayFromAll(g, t, lv.data(), static_cast<int>(lv.size()))) continue;
      // (X, Y, z) in the light's frame; clip to z ≥ 0 (only that part can hide the light).
      Vec3 q[3];
      for (int k = 0; k < 3; ++k) {
        const Vec3 d = g.v(t, k) - l.origin;
        q[k] = {l.e1.dot(d), l.e2.dot(d), l.normal.dot(d)};
      }
      if (q[0].z() <= 0 && q[1].z() <= 0 && q[2].z() <= 0) continue;
      Vec3 c[4];
      int nc = 0;
      for (int k = 0; k < 3; ++k) {
        const Vec3& a = q[k];
        const Vec3& b = q[(k + 1) % 3];
        if (a.z() >= 0) c[nc++] = a;
        if ((a.z() >= 0) != (b.z() >= 0)) {
          const double tt = a.z() / (a.z() - b.z());
          Vec3 x = a + tt * (b - a);
          x.z() = 0;
          c[nc++] = x;
        }
      }
      double m[4] = {kPi, kPi, kPi, kPi};
      for (int k = 0; k < nc; ++k)
        for (int i = 0; i < 4; ++i) m[i] = std::min(m[i], Angles(c[k], i));
      kept.push_back({Entry{t, Down(m[0]), Down(m[1]), Down(m[2]), Down(m[3])}, t});
    }
    for (int i = 0; i < 3; ++i) {
      std::vector<double> vals;
      vals.reserve(kept.size());
      for (const auto& [e, t] : kept) vals.push_back(i == 0 ? e.au : i == 1 ? e.bu : e.av);
      bins_[i].Set(std::move(vals), kBins);
    }
    std::vector<std::pair<int32_t, Entry>> items;
    items.reserve(kept.size());
    for (const auto& [e, t] : kept) {
      const int j = bins_[0](e.au), k = bins_[1](e.bu), c = bins_[2](e.av);
      items.push_back({(j * kBins + k) * kBins + c, e});
      maskK_[j] |= uint64_t{1} << k;
      maskL_[static_cast<size_t>(j * kBins + k)] |= uint64_t{1} << c;
    }
    stored_ = static_cast<int64_t>(kept.size());
    cells_.Build(static_cast<size_t>(kBins) * kBins * kBins, items);
    // Each cell sorted by its fourth bound, so a query stops at the first entry above the point's:
    // the entries that pass the three binned bounds and fail only this one (a strip of the scene
    // along the light's x axis beyond the point) are never read.
    for (size_t c = 0; c + 1 < cells_.offset.size(); ++c)
      std::sort(cells_.entries.begin() + cells_.offset[c], cells_.entries.begin() + cells_.offset[c + 1],
                [](const Entry& a, const Entry& b) { return a.bv < b.bv; });
  }

  // The four ray angles of a point (X, Y, z) in the light's frame.
  double Angles(const Vec3& q, int i) const {
    switch (i) {
      case 0: return std::atan2(q.z(), q.y() - l_.y0);
      case 1: return std::atan2(q.z(), l_.y1 - q.y());
      case 2: return std::atan2(q.z(), q.x() - l_.x0);
      default: return std::atan2(q.z(), l_.x1 - q.x());
    }
  }

  void Candidates(const Vec3& p, std::vector<int32_t>& out, int64_t* listed) const override {
    out.clear();
    const Vec3 d = p - l_.origin;
    const Vec3 q{l_.e1.dot(d), l_.e2.dot(d), l_.normal.dot(d)};
    if (!(q.z() > 0)) return;
    const double a[4] = {Angles(q, 0), Angles(q, 1), Angles(q, 2), Angles(q, 3)};
    const int jp = bins_[0](a[0]), kp = bins_[1](a[1]), lp = bins_[2](a[2]);
    int64_t n = 0;
    for (int j = 0; j <= jp; ++j) {
      uint64_t mk = maskK_[j] & LowMask(kp);
      while (mk) {
        const int k = std::countr_zero(mk);
        mk &= mk - 1;
        uint64_t ml = maskL_[static_cast<size_t>(j * kBins + k)] & LowMask(lp);
        while (ml) {
          const int c = std::countr_zero(ml);
          ml &= ml - 1;
          const size_t cell = static_cast<size_t>((j * kBins + k) * kBins + c);
          const int32_t e0 = cells_.offset[cell], e1 = cells_.offset[cell + 1];
          for (int32_t e = e0; e < e1; ++e) {
            const Entry& en = cells_.entries[static_cast<size_t>(e)];
            if (en.bv > a[3]) break;
            ++n;
            if (en.au <= a[0] && en.bu <= a[1] && en.av <= a[2]) out.push_back(en.tri);
          }
        }
      }
    }
    if (listed) *listed = n;
  }
  int64_t Entries() const override { return static_cast<int64_t>(cells_.entries.size()); }
  int64_t Stored() const override { return stored_; }

 private:
  AreaLightFrame l_;
  QuantileBins bins_[3];
  uint64_t maskK_[kBins] = {};
  std::vector<uint64_t> maskL_ = std::vector<uint64_t>(static_cast<size_t>(kBins) * kBins, 0);
  Cells<Entry> cells_;
  int64_t stored_ = 0;
};

// -------------------------------------------------------------------------------- linear light
class LinearBuffer final : public RayBuffer {
 public:
  struct Entry {
    int32_t tri;
    float phiLo, phiHi;  // relative to start_, rounded outward
    float al, be;        // lower bounds of α, β, rounded down
  };

  LinearBuffer(const LinearLightFrame& l, const SceneGeometry& g) : l_(l) {
    const Vec3 any = std::fabs(l.u.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    e1_ = l.u.cross(any).normalized();
    e2_ = l.u.cross(e1_);
    const Vec3 ends[2] = {l.a, l.a + l.length * l.u};
    struct Kept {
      int32_t tri;
      Cyl c;
      double al, be;
    };
    std::vector<Kept> kept;
    std::vector<std::array<double, 2>> arcs;
    for (int32_t t = 0; t < g.size(); ++t) {
      if (Degenerate(g, t) || FacesAwayFromAll(g, t, ends, 2)) continue;
      const Cyl c = CylBounds(g, t, l.a, l.u, e1_, e2_);
      const double al = MinAngle(c.rMin, c.rMax, c.sMax);
      const double be = MinAngle(c.rMin, c.rMax, l.length - c.sMin);
      kept.push_back({t, c, al, be});
      if (!c.full) arcs.push_back({c.phiLo, c.phiSpan});
    }
    CoveredArc(arcs, start_, span_);
    phiBins_.Set(0, span_, kSectors);
    {
      std::vector<double> av, bv;
      for (const Kept& k : kept) {
        av.push_back(k.al);
        bv.push_back(k.be);
      }
      aBins_.Set(std::move(av), kBins);
      bBins_.Set(std::move(bv), kBins);
    }
    std::vector<std::pair<int32_t, Entry>> items;
    for (const Kept& k : kept) {
      Entry e{k.tri, 0, 0, Down(k.al), Down(k.be)};
      if (k.c.full) {
        global_.push_back(e);
        continue;
      }
      const double rel = WrapTwoPi(k.c.phiLo - start_);
      e.phiLo = Down(rel);
      e.phiHi = Up(rel + k.c.phiSpan);
      const int i0 = phiBins_(rel), i1 = phiBins_(rel + k.c.phiSpan);
      const int j = aBins_(k.al), kk = bBins_(k.be);
      for (int i = i0; i <= i1; ++i) {
        items.push_back({(i * kBins + j) * kBins + kk, e});
        mask_[static_cast<size_t>(i * kBins + j)] |= uint64_t{1} << kk;
      }
    }
    stored_ = static_cast<int64_t>(kept.size());
    cells_.Build(static_cast<size_t>(kSectors) * kBins * kBins, items);
  }

  void Candidates(const Vec3& p, std::vector<int32_t>& out, int64_t* listed) const override {
    out.clear();
    const Vec3 d = p - l_.a;
    const double s = l_.u.dot(d);
    const double wx = e1_.dot(d), wy = e2_.dot(d);
    const double r = std::hypot(wx, wy);
    if (!(r > 0)) return;
    const double al = std::atan2(r, s), be = std::atan2(r, l_.length - s);
    int64_t n = static_cast<int64_t>(global_.size());
    for (const Entry& e : global_)
      if (e.al <= al && e.be <= be) out.push_back(e.tri);
    const double rel = WrapTwoPi(std::atan2(wy, wx) - start_);
    if (rel <= span_) {
      const int i = phiBins_(rel), jp = aBins_(al), kp = bBins_(be);
      for (int j = 0; j <= jp; ++j) {
        uint64_t mk = mask_[static_cast<size_t>(i * kBins + j)] & LowMask(kp);
        while (mk) {
          const int k = std::countr_zero(mk);
          mk &= mk - 1;
          const size_t cell = static_cast<size_t>((i * kBins + j) * kBins + k);
          const int32_t e0 = cells_.offset[cell], e1 = cells_.offset[cell + 1];
          n += e1 - e0;
          for (int32_t x = e0; x < e1; ++x) {
            const Entry& e = cells_.entries[static_cast<size_t>(x)];
            if (e.al <= al && e.be <= be && e.phiLo <= rel && rel <= e.phiHi) out.push_back(e.tri);
          }
        }
      }
    }
    if (listed) *listed = n;
  }
  int64_t Entries() const override { return static_cast<int64_t>(cells_.entries.size() + global_.size()); }
  int64_t Stored() const override { return stored_; }

 private:
  static constexpr int kSectors = 256;
  LinearLightFrame l_;
  Vec3 e1_, e2_;
  double start_ = 0, span_ = kTwoPi;
  Bins phiBins_;
  QuantileBins aBins_, bBins_;
  std::vector<uint64_t> mask_ = std::vector<uint64_t>(static_cast<size_t>(kSectors) * kBins, 0);
  Cells<Entry> cells_;
  std::vector<Entry> global_;
  int64_t stored_ = 0;
};

// --------------------------------------------------------------------------------- point light
class PointBuffer final : public RayBuffer {
 public:
  struct Entry {
    int32_t tri;
    float phiLo, phiHi, thLo, thHi, dMin;
  };

  PointBuffer(const Vec3& pos, const SceneGeometry& g) : pos_(pos) {
    Vec3 c = Vec3::Zero();
    for (const Vec3& v : g.vertices) c += v;
    if (!g.vertices.empty()) c /= static_cast<double>(g.vertices.size());
    Vec3 dir = c - pos;
    if (!(dir.norm() > 0)) dir = Vec3::UnitZ();
    dir.normalize();
    const Vec3 any = std::fabs(dir.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    axis_ = dir.cross(any).normalized();  // ⟂ to the scene's direction: the scene sits near θ = π/2
    e1_ = dir;
    e2_ = axis_.cross(e1_);
    struct Kept {
      int32_t tri;
      Cyl c;
      double thLo, thHi, dMin;
    };
    std::vector<Kept> kept;
    std::vector<std::array<double, 2>> arcs;
    double tLo = kPi, tHi = 0;
    for (int32_t t = 0; t < g.size(); ++t) {
      if (Degenerate(g, t) || FacesAwayFromAll(g, t, &pos_, 1)) continue;
      const Cyl cy = CylBounds(g, t, pos_, axis_, e1_, e2_);
      const double s0 = (cy.sMin <= 0 && cy.sMax >= 0) ? 0 : std::min(std::fabs(cy.sMin), std::fabs(cy.sMax));
      Kept k{t, cy, MinAngle(cy.rMin, cy.rMax, cy.sMax), MaxAngle(cy.rMin, cy.rMax, cy.sMin),
             std::sqrt(cy.rMin * cy.rMin + s0 * s0)};
      kept.push_back(k);
      if (!cy.full) arcs.push_back({cy.phiLo, cy.phiSpan});
      tLo = std::min(tLo, k.thLo);
      tHi = std::max(tHi, k.thHi);
    }
    CoveredArc(arcs, start_, span_);
    phiBins_.Set(0, span_, kPhi);
    thBins_.Set(tLo, tHi, kTheta);
    std::vector<std::pair<int32_t, Entry>> items;
    for (const Kept& k : kept) {
      Entry e{k.tri, 0, 0, Down(k.thLo), Up(k.thHi), Down(k.dMin)};
      if (k.c.full) {
        global_.push_back(e);
        continue;
      }
      const double rel = WrapTwoPi(k.c.phiLo - start_);
      e.phiLo = Down(rel);
      e.phiHi = Up(rel + k.c.phiSpan);
      const int i0 = phiBins_(rel), i1 = phiBins_(rel + k.c.phiSpan);
      const int j0 = thBins_(k.thLo), j1 = thBins_(k.thHi);
      for (int i = i0; i <= i1; ++i)
        for (int j = j0; j <= j1; ++j) items.push_back({i * kTheta + j, e});
    }
    stored_ = static_cast<int64_t>(kept.size());
    cells_.Build(static_cast<size_t>(kPhi) * kTheta, items);
  }

  void Candidates(const Vec3& p, std::vector<int32_t>& out, int64_t* listed) const override {
    out.clear();
    const Vec3 d = p - pos_;
    const double dist = d.norm();
    const double s = axis_.dot(d), wx = e1_.dot(d), wy = e2_.dot(d);
    const double th = std::atan2(std::hypot(wx, wy), s);
    int64_t n = static_cast<int64_t>(global_.size());
    for (const Entry& e : global_)
      if (e.thLo <= th && th <= e.thHi && e.dMin < dist) out.push_back(e.tri);
    const double rel = WrapTwoPi(std::atan2(wy, wx) - start_);
    if (rel <= span_) {
      const size_t cell = static_cast<size_t>(phiBins_(rel) * kTheta + thBins_(th));
      const int32_t e0 = cells_.offset[cell], e1 = cells_.offset[cell + 1];
      n += e1 - e0;
      for (int32_t x = e0; x < e1; ++x) {
        const Entry& e = cells_.entries[static_cast<size_t>(x)];
        if (e.phiLo <= rel && rel <= e.phiHi && e.thLo <= th && th <= e.thHi && e.dMin < dist)
          out.push_back(e.tri);
      }
    }
    if (listed) *listed = n;
  }
  int64_t Entries() const override { return static_cast<int64_t>(cells_.entries.size() + global_.size()); }
  int64_t Stored() const override { return stored_; }

 private:
  static constexpr int kPhi = 256, kTheta = 128;
  Vec3 pos_, axis_, e1_, e2_;
  double start_ = 0, span_ = kTwoPi;
  Bins phiBins_, thBins_;
  Cells<Entry> cells_;
  std::vector<Entry> global_;
  int64_t stored_ = 0;
};

class AllPolygons final : public RayBuffer {
 public:
  explicit AllPolygons(const SceneGeometry& g) {
    for (int32_t t = 0; t < g.size(); ++t)
      if (!Degenerate(g, t)) all_.push_back(t);
  }
  void Candidates(const Vec3&, std::vector<int32_t>& out, int64_t* listed) const override {
    out = all_;
    if (listed) *listed = static_cast<int64_t>(all_.size());
  }
  int64_t Entries() const override { return static_cast<int64_t>(all_.size()); }
  int64_t Stored() const override { return static_cast<int64_t>(all_.size()); }

 private:
  std::vector<int32_t> all_;
};

}  // namespace

std::unique_ptr<RayBuffer> BuildAreaBuffer(const AreaLightFrame& light, const SceneGeometry& geom) {
  return std::make_unique<AreaBuffer>(light, geom);
}
std::unique_ptr<RayBuffer> BuildLinearBuffer(const LinearLightFrame& light, const SceneGeometry& geom) {
  return std::make_unique<LinearBuffer>(light, geom);
}
std::unique_ptr<RayBuffer> BuildPointBuffer(const Vec3& position, const SceneGeometry& geom) {
  return std::make_unique<PointBuffer>(position, geom);
}
std::unique_ptr<RayBuffer> BuildAllPolygons(const SceneGeometry& geom) {
  return std::make_unique<AllPolygons>(geom);
}

}  // namespace render

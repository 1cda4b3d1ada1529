// Rest regions and pencil paths along the creases of the CL map (strategies.h).
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "cam/strategies.h"

namespace cam {

using gbuf::CloseDisc;
using gbuf::Mask;

using gbuf::ErrorCode;
using gbuf::Status;

Mask RestRegion(const gbuf::Raster<double>& stock, const gbuf::Raster<double>& part, double thresholdMm, double closeMm) {
  Mask m(stock.grid(), 0);
  for (size_t k = 0; k < m.values().size(); ++k) {
    const double s = stock.values()[k], z = part.values()[k];
    m.values()[k] = z != gbuf::kNoHit && s != gbuf::kNoHit && s - z > thresholdMm;
  }
  return closeMm > 0 ? CloseDisc(m, closeMm) : std::move(m);
}

Mask ResampleMask(const Mask& m, const gbuf::Grid& to) {
  Mask out(to, 0);
  const gbuf::Grid& g = m.grid();
  for (int j = 0; j < to.ny; ++j)
    for (int i = 0; i < to.nx; ++i) {
      const int a = static_cast<int>(std::floor((to.cx(i) - g.x0) / g.h)), b = static_cast<int>(std::floor((to.cy(j) - g.y0) / g.h));
      out.at(i, j) = g.contains(a, b) ? m.at(a, b) : 0;
    }
  return out;
}

namespace {

// Zhang–Suen thinning of a binary image (in place).
void Thin(Mask& m) {
  const int nx = m.nx(), ny = m.ny();
  auto at = [&](int i, int j) -> int { return (i >= 0 && j >= 0 && i < nx && j < ny) ? m.at(i, j) : 0; };
  bool changed = true;
  std::vector<std::pair<int, int>> del;
  for (int guard = 0; changed && guard < 1000; ++guard) {
    changed = false;
    for (int pass = 0; pass < 2; ++pass) {
      del.clear();
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          if (!m.at(i, j)) continue;
          const std::array<int, 8> q{at(i, j + 1), at(i + 1, j + 1), at(i + 1, j), at(i + 1, j - 1),
                                     at(i, j - 1), at(i - 1, j - 1), at(i - 1, j), at(i - 1, j + 1)};
          int b = 0, a = 0;
          for (int k = 0; k < 8; ++k) {
            b += q[k];
            a += (q[k] == 0 && q[(k + 1) % 8] == 1);
          }
          if (b < 2 || b > 6 || a != 1) continue;
          if (pass == 0 && (q[0] * q[2] * q[4] != 0 || q[2] * q[4] * q[6] != 0)) continue;
          if (pass == 1 && (q[0] * q[2] * q[6] != 0 || q[0] * q[4] * q[6] != 0)) continue;
          del.emplace_back(i, j);
        }
      for (auto [i, j] : del) m.at(i, j) = 0;
      changed = changed || !del.empty();
    }
  }
}

}  // namespace

gbuf::Expected<std::vector<Run>> Pencil(const ClSampler& cl, const gbuf::Raster<double>& C, const PencilParams& p,
                                        PencilStats* st) {
  if (!(p.minKinkDeg > 0 && p.minKinkDeg < 180)) return Status(ErrorCode::kInvalidArgument, "pencil: min kink must be in (0, 180) degrees");
  const gbuf::Grid& g = C.grid();
  const double kink = p.minKinkDeg * M_PI / 180.0;
  Mask crease(g, 0);
  const int dirs[4][2] = {{1, 0}, {0, 1}, {1, 1}, {1, -1}};
  tbb::parallel_for(1, std::max(1, g.ny - 1), [&](int j) {
    for (int i = 1; i < g.nx - 1; ++i) {
      const double x = g.cx(i), y = g.cy(j);
      if (x < p.region.x0 || x > p.region.x1 || y < p.region.y0 || y > p.region.y1) continue;
      if (p.mask && !p.mask->at(i, j)) continue;
      const double c = C.at(i, j);
      for (const auto& d : dirs) {
        const double a = C.at(i - d[0], j - d[1]), b = C.at(i + d[0], j + d[1]);
        if (!(c <= a && c <= b)) continue;
        const double L = g.h * std::hypot(d[0], d[1]);
        if (std::atan((b - c) / L) - std::atan((c - a) / L) > kink) {
          crease.at(i, j) = 1;
          break;
        }
      }
    }
  });
  PencilStats ps;
  for (uint8_t v : crease.values()) ps.creasePixels += v;
  Thin(crease);
  // Chains of 8-connected skeleton pixels, from ends first, then what is left (loops).
  auto nb = [&](int i, int j, std::vector<std::pair<int, int>>& out) {
    out.clear();
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di)
        if ((di || dj) && g.contains(i + di, j + dj) && crease.at(i + di, j + dj)) out.emplace_back(i + di, j + dj);
  };
  std::vector<std::vector<std::pair<int, int>>> chains;
  std::vector<std::pair<int, int>> n;
  for (int pass = 0; pass < 2; ++pass)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        if (!crease.at(i, j)) continue;
        nb(i, j, n);
        if (pass == 0 && n.size() != 1) continue;
        std::vector<std::pair<int, int>> chain{{i, j}};
        crease.at(i, j) = 0;
        int ci = i, cj = j;
        for (;;) {
          nb(ci, cj, n);
          if (n.empty()) break;
          // Prefer 4-neighbours (straighter chains).
          auto best = n.front();
          for (auto q : n)
            if (q.first == ci || q.second == cj) best = q;
          ci = best.first, cj = best.second;
          crease.at(ci, cj) = 0;
          chain.push_back(best);
        }
        if (chain.size() >= 2) chains.push_back(std::move(chain));
      }
  std::vector<std::vector<Run>> per(chains.size());
  tbb::parallel_for(size_t{0}, chains.size(), [&](size_t k) {
    const auto& ch = chains[k];
    if (static_cast<double>(ch.size()) * g.h < p.minLengthMm) return;
    std::vector<Eigen::Vector3d> pts;
    auto flush = [&] {
      if (pts.size() >= 2) {
        Run r;
        r.pts = std::move(pts);
        r.reversible = true;
        r.kind = "pencil";
        per[k].push_back(std::move(r));
      }
      pts.clear();
    };
    for (auto [i, j] : ch) {
      const Eigen::Vector3d q(g.cx(i), g.cy(j), C.at(i, j));
      if (!pts.empty()) {
        // The chord must be safe; else one midpoint, else the chain breaks here.
        const Eigen::Vector3d a = pts.back();
        if (cl.ChordGouge(a, q) > p.chordTolMm) {
          const Eigen::Vector2d m = 0.5 * (a.head<2>() + q.head<2>());
          const Eigen::Vector3d mid(m.x(), m.y(), cl.At(m.x(), m.y()));
          if (cl.ChordGouge(a, mid) <= p.chordTolMm && cl.ChordGouge(mid, q) <= p.chordTolMm) {
            pts.push_back(mid);
          } else {
            flush();
          }
        }
      }
      pts.push_back(q);
    }
    flush();
  });
  std::vector<Run> runs;
  for (auto& v : per)
    for (auto& r : v) runs.push_back(std::move(r));
  ps.chains = static_cast<int64_t>(runs.size());
  if (st) *st = ps;
  return runs;
}

}  // namespace cam

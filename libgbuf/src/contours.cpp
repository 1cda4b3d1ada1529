#include "gbuf/contours.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

namespace gbuf {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

// Squared distances (pixel units) of the lower envelope of the parabolas (q − p)² + f[p], for
// q = 0..n−1 (Felzenszwalb & Huttenlocher 2012). Sites with f = +inf are skipped; with `border`,
// sites −1 and n with f = 0 are added. Every value is an integer below 2⁵³, so the result is exact.
// `v`, `fv`, `z` are scratch of at least n + 3 entries. Without a finite site, d = +inf.
void Edt1d(const double* f, int64_t stride, int n, bool border, double* d, int64_t dstride,
           std::vector<double>& v, std::vector<double>& fv, std::vector<double>& z) {
  int k = -1;
  auto add = [&](double q, double fq) {
    double s = -kInf;
    while (k >= 0) {
      s = ((fq + q * q) - (fv[k] + v[k] * v[k])) / (2 * q - 2 * v[k]);
      if (s > z[k]) break;
      --k;
    }
    ++k;
    v[k] = q;
    fv[k] = fq;
    z[k] = k == 0 ? -kInf : s;
    z[k + 1] = kInf;
  };
  if (border) add(-1, 0);
  for (int q = 0; q < n; ++q)
    if (f[q * stride] != kInf) add(q, f[q * stride]);
  if (border) add(n, 0);
  if (k < 0) {
    for (int q = 0; q < n; ++q) d[q * dstride] = kInf;
    return;
  }
  int e = 0;
  for (int q = 0; q < n; ++q) {
    while (z[e + 1] < q) ++e;
    d[q * dstride] = (q - v[e]) * (q - v[e]) + fv[e];
  }
}

// Squared distance (pixel units) from each centre to the nearest centre where m is 0.
std::vector<double> SquaredEdt(const Mask& m, bool border) {
  const int nx = m.nx(), ny = m.ny();
  std::vector<double> g(static_cast<size_t>(m.grid().size()));
  const int n = std::max(nx, ny) + 3;
  tbb::parallel_for(tbb::blocked_range<int>(0, ny), [&](const tbb::blocked_range<int>& r) {
    std::vector<double> f(static_cast<size_t>(nx)), v(n), fv(n), z(n + 1);
    for (int j = r.begin(); j < r.end(); ++j) {
      const uint8_t* row = m.row(j);
      for (int i = 0; i < nx; ++i) f[i] = row[i] ? kInf : 0.0;
      Edt1d(f.data(), 1, nx, border, g.data() + static_cast<int64_t>(j) * nx, 1, v, fv, z);
    }
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, nx), [&](const tbb::blocked_range<int>& r) {
    std::vector<double> col(static_cast<size_t>(ny)), v(n), fv(n), z(n + 1);
    for (int i = r.begin(); i < r.end(); ++i) {
      for (int j = 0; j < ny; ++j) col[j] = g[static_cast<size_t>(j) * nx + i];
      // The padding row beyond the grid is all outside: its row transform is 0 everywhere.
      Edt1d(col.data(), 1, ny, border, g.data() + i, nx, v, fv, z);
    }
  });
  return g;
}

// 1 where the distance to the nearest 0 of `m` is ≤ r (`within`) or > r (!`within`), with a
// 1e-9·h tolerance on the distance so a centre at exactly r counts as within. r < 0 acts as 0.
Mask Threshold(const Mask& m, double radiusMm, bool within) {
  const double rPx = std::max(radiusMm, 0.0) / m.grid().h + 1e-9;
  const double r2 = rPx * rPx;
  const std::vector<double> d2 = SquaredEdt(m, false);
  Mask out(m.grid(), 0);
  auto& o = out.values();
  for (size_t k = 0; k < d2.size(); ++k) o[k] = (d2[k] <= r2) == within;
  return out;
}

Mask Complement(const Mask& m) {
  Mask c(m.grid(), 0);
  const auto& s = m.values();
  auto& o = c.values();
  for (size_t k = 0; k < s.size(); ++k) o[k] = s[k] ? 0 : 1;
  return c;
}

// --- marching squares -------------------------------------------------------------------------

// A directed cell segment between two crossed lattice edges; the low side is on its left.
struct Segment {
  int64_t from, to;
};

// The lattice of centres, padded by one ring when `pad`. Edge ids: 2·(node index) + 0 for the
// edge from centre (I, J) to (I+1, J), + 1 for the edge to (I, J+1), nodes indexed over the
// (nx+2) × (ny+2) padded lattice in scan order, so sorting by id is scan order.
class Lattice {
 public:
  Lattice(const gbuf::Raster<double>& f, double level, bool pad)
      : f_(f), level_(level), pad_(pad), w_(int64_t{f.nx()} + 2) {}

  int lo() const { return pad_ ? -1 : 0; }
  int hiX() const { return pad_ ? f_.nx() : f_.nx() - 1; }
  int hiY() const { return pad_ ? f_.ny() : f_.ny() - 1; }

  bool Inside(int i, int j) const { return i >= 0 && j >= 0 && i < f_.nx() && j < f_.ny(); }
  // +inf stands for a padding centre: it is above and not finite, exactly what it should be.
  double Value(int i, int j) const { return Inside(i, j) ? f_.at(i, j) : kInf; }
  bool Above(int i, int j) const { return !Inside(i, j) || f_.at(i, j) >= level_; }

  int64_t EdgeId(int i, int j, int dir) const { return 2 * ((j + 1) * w_ + (i + 1)) + dir; }

  // The crossing on an edge: linear interpolation clamped to the edge when both ends are
  // finite, the midpoint when either is not (NaN, ±inf, padding).
  Eigen::Vector2d Crossing(int64_t id) const {
    const int dir = static_cast<int>(id & 1);
    const int64_t node = id >> 1;
    const int i = static_cast<int>(node % w_) - 1, j = static_cast<int>(node / w_) - 1;
    const int i2 = i + (dir == 0), j2 = j + (dir == 1);
    const gbuf::Grid& g = f_.grid();
    const double ax = g.cx(i), ay = g.cy(j), bx = g.cx(i2), by = g.cy(j2);
    const double fa = Value(i, j), fb = Value(i2, j2);
    double t = 0.5;
    if (std::isfinite(fa) && std::isfinite(fb)) t = std::clamp((level_ - fa) / (fb - fa), 0.0, 1.0);
    const double x = std::clamp(ax + t * (bx - ax), std::min(ax, bx), std::max(ax, bx));
    const double y = std::clamp(ay + t * (by - ay), std::min(ay, by), std::max(ay, by));
    return {x, y};
  }

  // The directed segments of cell (i, j) (corners (i..i+1) × (j..j+1)).
  void Cell(int i, int j, std::vector<Segment>& out) const {
    // Corners counter-clockwise; edge k runs from corner k to corner k+1.
    const int ci[4] = {i, i + 1, i + 1, i}, cj[4] = {j, j, j + 1, j + 1};
    bool up[4];
    int nUp = 0;
    for (int k = 0; k < 4; ++k) {
      up[k] = Above(ci[k], cj[k]);
      nUp += up[k];
    }
    if (nUp == 0 || nUp == 4) return;
    const int64_t edge[4] = {EdgeId(i, j, 0), EdgeId(i + 1, j, 1), EdgeId(i, j + 1, 0),
                             EdgeId(i, j, 1)};
    bool centreLow = false;
    if (nUp == 2 && up[0] == up[2]) {  // saddle: the mean of the finite corners decides
      double sum = 0;
      int cnt = 0;
      for (int k = 0; k < 4; ++k) {
        const double v = Value(ci[k], cj[k]);
        if (std::isfinite(v)) sum += v, ++cnt;
      }
      centreLow = !(cnt > 0 && sum / cnt >= level_);
    }
    for (int k = 0; k < 4; ++k) {
      if (up[k] || !up[(k + 1) % 4]) continue;  // start edges run from low to high
      int end;
      if (centreLow) {
        end = (k + 1) % 4;  // cut off the lone high corner k+1
      } else {
        end = (k + 3) % 4;  // back to the first corner of the low run
        while (!up[end]) end = (end + 3) % 4;
      }
      out.push_back({edge[k], edge[end]});
    }
  }

 private:
  const gbuf::Raster<double>& f_;
  double level_;
  bool pad_;
  int64_t w_;
};

// Appends p unless it repeats the last point.
void Push(std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& p) {
  if (pts.empty() || (pts.back() - p).norm() >= 1e-12) pts.push_back(p);
}

}  // namespace

gbuf::Raster<double> DistanceToOutside(const Mask& m, bool borderIsOutside) {
  gbuf::Raster<double> out(m.grid(), 0.0);
  const std::vector<double> d2 = SquaredEdt(m, borderIsOutside);
  const double h = m.grid().h;
  auto& o = out.values();
  for (size_t k = 0; k < d2.size(); ++k) o[k] = std::sqrt(d2[k]) * h;  // sqrt(+inf) = +inf
  return out;
}

Mask DilateDisc(const Mask& m, double radiusMm) { return Threshold(Complement(m), radiusMm, true); }

Mask ErodeDisc(const Mask& m, double radiusMm) { return Threshold(m, radiusMm, false); }

Mask CloseDisc(const Mask& m, double radiusMm) {
  return ErodeDisc(DilateDisc(m, radiusMm), radiusMm);
}

Mask OpenDisc(const Mask& m, double radiusMm) {
  return DilateDisc(ErodeDisc(m, radiusMm), radiusMm);
}

Regions LabelRegions(const Mask& m) {
  Regions r;
  r.label = gbuf::Raster<int32_t>(m.grid(), -1);
  const int nx = m.nx(), ny = m.ny();
  std::vector<int64_t> stack;
  for (int j0 = 0; j0 < ny; ++j0)
    for (int i0 = 0; i0 < nx; ++i0) {
      if (!m.at(i0, j0) || r.label.at(i0, j0) >= 0) continue;
      const int id = r.count++;
      int64_t n = 0;
      r.label.at(i0, j0) = id;
      stack.push_back(m.grid().index(i0, j0));
      while (!stack.empty()) {
        const int64_t k = stack.back();
        stack.pop_back();
        ++n;
        const int i = static_cast<int>(k % nx), j = static_cast<int>(k / nx);
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const int a = i + di, b = j + dj;
            if (!m.grid().contains(a, b) || !m.at(a, b) || r.label.at(a, b) >= 0) continue;
            r.label.at(a, b) = id;
            stack.push_back(m.grid().index(a, b));
          }
      }
      r.pixels.push_back(n);
    }
  return r;
}

std::vector<Contour> IsoContours(const gbuf::Raster<double>& f, double level, bool outsideAbove,
                                 double minLengthMm) {
  std::vector<Contour> result;
  if (f.empty() || !std::isfinite(level)) return result;
  const Lattice lat(f, level, outsideAbove);
  const int lo = lat.lo(), hiX = lat.hiX(), hiY = lat.hiY();
  if (hiX <= lo || hiY <= lo) return result;  // no cell

  // Cells row by row in parallel, then sorted by start edge (scan order: deterministic).
  const int rows = hiY - lo;
  std::vector<std::vector<Segment>> perRow(static_cast<size_t>(rows));
  tbb::parallel_for(0, rows, [&](int r) {
    const int j = lo + r;
    for (int i = lo; i < hiX; ++i) lat.Cell(i, j, perRow[r]);
  });
  std::vector<Segment> segs;
  for (const auto& v : perRow) segs.insert(segs.end(), v.begin(), v.end());
  perRow.clear();
  tbb::parallel_sort(segs.begin(), segs.end(),
                     [](const Segment& a, const Segment& b) { return a.from < b.from; });

  // Each crossed edge starts at most one segment and ends at most one.
  const size_t n = segs.size();
  std::vector<int64_t> next(n, -1);
  std::vector<uint8_t> hasPred(n, 0), used(n, 0);
  for (size_t k = 0; k < n; ++k) {
    auto it = std::lower_bound(segs.begin(), segs.end(), segs[k].to,
                               [](const Segment& s, int64_t id) { return s.from < id; });
    if (it != segs.end() && it->from == segs[k].to) {
      next[k] = it - segs.begin();
      hasPred[next[k]] = 1;
    }
  }

  auto trace = [&](size_t k0, bool closed) {
    Contour c;
    c.closed = closed;
    for (int64_t k = static_cast<int64_t>(k0); k >= 0 && !used[k]; k = next[k]) {
      used[k] = 1;
      Push(c.pts, lat.Crossing(segs[k].from));
      if (!closed && next[k] < 0) Push(c.pts, lat.Crossing(segs[k].to));
    }
    if (closed)
      while (c.pts.size() > 1 && (c.pts.back() - c.pts.front()).norm() < 1e-12) c.pts.pop_back();
    if (closed ? c.pts.size() < 3 || Length(c) < minLengthMm : c.pts.size() < 2) return;
    result.push_back(std::move(c));
  };
  for (size_t k = 0; k < n; ++k)  // open chains start on a border edge nothing leads into
    if (!hasPred[k]) trace(k, false);
  for (size_t k = 0; k < n; ++k)
    if (!used[k]) trace(k, true);
  return result;
}

double SignedArea(const Contour& c) {
  const size_t n = c.pts.size();
  if (n < 3) return 0;
  double a = 0;  // relative to the first point, so far-off coordinates keep their precision
  for (size_t k = 1; k + 1 < n; ++k) {
    const Eigen::Vector2d p = c.pts[k] - c.pts[0], q = c.pts[k + 1] - c.pts[0];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

double Length(const Contour& c) {
  const size_t n = c.pts.size();
  if (n < 2) return 0;
  double len = 0;
  for (size_t k = 0; k + 1 < n; ++k) len += (c.pts[k + 1] - c.pts[k]).norm();
  if (c.closed) len += (c.pts.front() - c.pts.back()).norm();
  return len;
}

}  // namespace gbuf

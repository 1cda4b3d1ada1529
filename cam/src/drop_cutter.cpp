#include "cam/drop_cutter.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "cam/envelope.h"

#include <tbb/parallel_for.h>

namespace cam {

namespace {
constexpr double kNegInf = -std::numeric_limits<double>::infinity();

// The bin of a coordinate (in cells), clamped before the cast.
int Bin(double v, int n) { return gbuf::ClampIndex(v, 0, n - 1); }

// (q − p) × (x − p) with p, q taken in lexicographic order, negated when swapped.
double EdgeSide(double x, double y, const Eigen::Vector3d& p, const Eigen::Vector3d& q) {
  const bool swap = q.x() < p.x() || (q.x() == p.x() && q.y() < p.y());
  const Eigen::Vector3d& s = swap ? q : p;
  const Eigen::Vector3d& t = swap ? p : q;
  const double d = (t.x() - s.x()) * (y - s.y()) - (t.y() - s.y()) * (x - s.x());
  return swap ? -d : d;
}

}  // namespace

bool InsideTriangleXY(double x, double y, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c) {
  const double d1 = EdgeSide(x, y, a, b), d2 = EdgeSide(x, y, b, c), d3 = EdgeSide(x, y, c, a);
  return (d1 >= 0 && d2 >= 0 && d3 >= 0) || (d1 <= 0 && d2 <= 0 && d3 <= 0);
}

DropResult DropOnTriangle(const Profile& prof, double px, double py, const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  DropResult best{kNegInf, ContactKind::kNone, -1};
  // Facet: the plane's upward normal n; the tool touches it at radius ρ* = RhoAtSlope(|n_xy|/n_z),
  // on the uphill side of p, i.e. at p − ρ*·n_xy/|n_xy|.
  Eigen::Vector3d n = (b - a).cross(c - a);
  if (n.z() != 0) {
    if (n.z() < 0) n = -n;
    const double nxy = std::sqrt(n.x() * n.x() + n.y() * n.y());
    const double slope = nxy / n.z();
    const double rho = prof.RhoAtSlope(slope);
    const double cx = nxy > 0 ? px - rho * n.x() / nxy : px;
    const double cy = nxy > 0 ? py - rho * n.y() / nxy : py;
    if (InsideTriangleXY(cx, cy, a, b, c)) {
      // The plane at the contact, kept within the triangle's own z range: on a nearly vertical
      // facet a contact that rounding put a hair outside would otherwise extrapolate far away.
      const double zc = a.z() - (n.x() * (cx - a.x()) + n.y() * (cy - a.y())) / n.z();
      const double lo = std::min({a.z(), b.z(), c.z()}), hi = std::max({a.z(), b.z(), c.z()});
      best = {std::clamp(zc, lo, hi) - prof.Height(rho), ContactKind::kFacet, -1, cx, cy};
    }
  }
  // Edges, with z negated: the highest touching tip is minus the lower envelope.
  const Eigen::Vector3d na(a.x(), a.y(), -a.z()), nb(b.x(), b.y(), -b.z()), nc(c.x(), c.y(), -c.z());
  const Eigen::Vector3d* v[3] = {&na, &nb, &nc};
  for (int k = 0; k < 3; ++k) {
    const EnvelopeHit h = SegmentLowerEnvelope(prof, px, py, *v[k], *v[(k + 1) % 3]);
    if (-h.value > best.z) {
      const bool atVertex = h.s == 0.0 || h.s == 1.0;
      const Eigen::Vector3d& e0 = *v[k];
      const Eigen::Vector3d& e1 = *v[(k + 1) % 3];
      best = {-h.value, atVertex ? ContactKind::kVertex : ContactKind::kEdge, -1, e0.x() + h.s * (e1.x() - e0.x()),
              e0.y() + h.s * (e1.y() - e0.y())};
    }
  }
  return best;
}

void TriangleBins::Build(const gbuf::Mesh& mesh, double cellSize, int maxCells) {
  *this = TriangleBins{};
  const gbuf::Bbox3 bb = mesh.Bounds();
  if (bb.empty) return;
  const double ext = std::max(bb.size().x(), bb.size().y());
  cell = std::max({cellSize, ext / maxCells, 1e-9});
  x0 = bb.min.x();
  y0 = bb.min.y();
  nx = static_cast<int>(std::min(maxCells + 1.0, std::ceil(bb.size().x() / cell) + 1));
  ny = static_cast<int>(std::min(maxCells + 1.0, std::ceil(bb.size().y() / cell) + 1));
  auto range = [&](int t, int& i0, int& i1, int& j0, int& j1) {
    double xmin = mesh.v(t, 0).x(), xmax = xmin, ymin = mesh.v(t, 0).y(), ymax = ymin;
    for (int k = 1; k < 3; ++k) {
      xmin = std::min(xmin, mesh.v(t, k).x());
      xmax = std::max(xmax, mesh.v(t, k).x());
      ymin = std::min(ymin, mesh.v(t, k).y());
      ymax = std::max(ymax, mesh.v(t, k).y());
    }
    Range(xmin, ymin, xmax, ymax, 0, i0, i1, j0, j1);
  };
  std::vector<int32_t> count(static_cast<size_t>(nx) * ny + 1, 0);
  const int nt = static_cast<int>(mesh.triangles.size());
  for (int t = 0; t < nt; ++t) {
    int i0, i1, j0, j1;
    range(t, i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) ++count[Index(i, j) + 1];
  }
  for (size_t k = 1; k < count.size(); ++k) count[k] += count[k - 1];
  start = count;
  items.resize(static_cast<size_t>(count.back()));
  for (int t = 0; t < nt; ++t) {
    int i0, i1, j0, j1;
    range(t, i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) items[static_cast<size_t>(count[Index(i, j)]++)] = t;
  }
}

void TriangleBins::Range(double bx0, double by0, double bx1, double by1, double r, int& i0, int& i1, int& j0,
                         int& j1) const {
  i0 = Bin((bx0 - r - x0) / cell, nx);
  i1 = Bin((bx1 + r - x0) / cell, nx);
  j0 = Bin((by0 - r - y0) / cell, ny);
  j1 = Bin((by1 + r - y0) / cell, ny);
}

DropCutterOracle::DropCutterOracle(const gbuf::Mesh& mesh, Profile profile)
    : mesh_(mesh), prof_(std::move(profile)) {
  // Cells about the tool's size, capped so the table stays small.
  bins_.Build(mesh, prof_.radius(), 512);
}

DropResult DropCutterOracle::At(double x, double y, double floorZ) const {
  DropResult best{floorZ, ContactKind::kNone, -1};
  const double R = prof_.radius();
  // A point beyond the bins by more than R (or NaN) touches nothing.
  if (bins_.empty() || !bins_.Meets(x, y, x, y, R)) return best;
  int i0, i1, j0, j1;
  bins_.Range(x, y, x, y, R, i0, i1, j0, j1);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const size_t cell = bins_.Index(i, j);
      for (int32_t k = bins_.start[cell]; k < bins_.start[cell + 1]; ++k) {
        const int t = bins_.items[static_cast<size_t>(k)];
        const DropResult r = DropOnTriangle(prof_, x, y, mesh_.v(t, 0), mesh_.v(t, 1), mesh_.v(t, 2));
        if (r.z > best.z) best = {r.z, r.contact, t};
      }
    }
  return best;
}

gbuf::Raster<double> DropCutterGrid(const DropCutterOracle& oracle, const gbuf::Grid& grid,
                                    double floorZ) {
  gbuf::Raster<double> out(grid, floorZ);
  tbb::parallel_for(0, grid.ny, [&](int j) {
    for (int i = 0; i < grid.nx; ++i) out.at(i, j) = oracle.At(grid.cx(i), grid.cy(j), floorZ).z;
  });
  return out;
}

}  // namespace cam

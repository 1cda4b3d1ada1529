// The exact grid engine on meshes as CAD exporters write them (CL-model issue): plateaus split
// into many coplanar triangles, near-level slivers (slopes 1e-6 to 1e-1) at their edges, open
// boundaries, OpenSCAD's STL exports of the samples/csg models, and the six-triangle excerpt of
// a CAD mesh where the engine was 0.019 mm (4.94 mm on the whole mesh) below exact drop-cutter
// for a flat cutter. Every cutter, every sample, against the oracle within 1e-9 mm (both evaluate
// closed forms or the same envelope on the same numbers; only the order of the max differs), and
// on a subset against an independent reference that shares no code with either: the tool's
// profile written here in closed form, each triangle's contact found by nested golden-section
// search of the concave z(q) − t(|q − p|) over the triangle.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <filesystem>
#include <limits>
#include <random>
#include <string>

#include "../peers.h"
#include "../test_meshes.h"
#include "cam/drop_cutter.h"
#include "cam/exact_offset.h"
#include "gbuf/mesh_io.h"

using cam::Profile;
using Eigen::Vector2d;
using Eigen::Vector3d;
using gbuf::Grid;
using gbuf::Raster;

namespace {

// ---- The independent reference ----

// A cutter's profile t(ρ) in closed form, written from the tool's geometry (not cam::Profile).
struct RefTool {
  std::string name;
  enum Kind { kFlat, kBall, kBull, kVee, kTaperBall } kind;
  double R = 3, corner = 0, halfAngleDeg = 0, tipR = 0;

  double T(double rho) const {
    if (rho > R) return std::numeric_limits<double>::infinity();
    switch (kind) {
      case kFlat:
        return 0;
      case kBall:
        return R - std::sqrt(std::max(0.0, R * R - rho * rho));
      case kBull: {
        const double c = R - corner;  // the torus' centre circle
        if (rho <= c) return 0;
        const double d = rho - c;
        return corner - std::sqrt(std::max(0.0, corner * corner - d * d));
      }
      case kVee:  // a cone of half-angle α from a flat tip of radius tipR
        return rho <= tipR ? 0 : (rho - tipR) / std::tan(halfAngleDeg * M_PI / 180);
      case kTaperBall: {  // a ball of radius tipR tangent to a cone of half-angle α
        const double a = halfAngleDeg * M_PI / 180;
        const double r0 = tipR * std::cos(a);  // where the sphere's slope reaches the cone's, cot α
        if (rho <= r0) return tipR - std::sqrt(std::max(0.0, tipR * tipR - rho * rho));
        return tipR - tipR * std::sin(a) + (rho - r0) / std::tan(a);
      }
    }
    return INFINITY;
  }
};

// The same tools as cam profiles (what the engine and the oracle are given).
Profile ProfileOf(const RefTool& t) {
  switch (t.kind) {
    case RefTool::kFlat:
      return Profile::Flat(t.R);
    case RefTool::kBall:
      return Profile::Ball(t.R);
    case RefTool::kBull:
      return Profile::Bull(t.R, t.corner);
    case RefTool::kVee:
      return Profile::Vee(t.R, 2 * t.halfAngleDeg, t.tipR);
    case RefTool::kTaperBall:
      return Profile::TaperBall(t.R, t.halfAngleDeg, t.tipR);
  }
  return Profile::Flat(t.R);
}

std::vector<RefTool> SixTools(double R) {
  return {{"flat", RefTool::kFlat, R},
          {"ball", RefTool::kBall, R},
          {"bull", RefTool::kBull, R, R / 3},
          {"vee90", RefTool::kVee, R, 0, 45, 0},
          {"vee60-tip", RefTool::kVee, R, 0, 30, R / 3},
          {"taperball", RefTool::kTaperBall, R, 0, 10, R / 3}};
}

// max over x in [lo, hi] of a concave f (−∞ allowed only outside [lo, hi]): golden section to a
// bracket of 1e-15 of the interval, then the best point seen.
template <class F>
double GoldenMax(F&& f, double lo, double hi) {
  const double g = 0.5 * (std::sqrt(5.0) - 1);
  double a = lo, b = hi;
  double x1 = b - g * (b - a), x2 = a + g * (b - a);
  double f1 = f(x1), f2 = f(x2);
  double best = std::max({static_cast<double>(f(lo)), static_cast<double>(f(hi)), f1, f2});
  for (int it = 0; it < 80 && b - a > 1e-15 * (1 + std::fabs(hi - lo)); ++it) {
    if (f1 < f2) {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + g * (b - a);
      f2 = f(x2);
      best = std::max(best, f2);
    } else {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - g * (b - a);
      f1 = f(x1);
      best = std::max(best, f1);
    }
  }
  return best;
}

// The highest tip height at p against triangle ABC: max of z(q) − t(|q − p|) over the triangle,
// q = A + s·(B − A) + u·(C − A), s ∈ [0, 1], u ∈ [0, 1 − s]. For fixed s the points within R of
// p form a u-interval (a quadratic); the s where it is not empty form an interval found by
// bisection from a feasible s. The inner maximum is concave in s (a partial maximum of a
// concave function over a convex set).
double RefDropOnTriangle(const RefTool& tool, const Vector2d& p, const Vector3d& A, const Vector3d& B,
                         const Vector3d& C) {
  const Vector3d e1 = B - A, e2 = C - A;
  const double R2 = tool.R * tool.R;
  // u-interval of the line s at distance ≤ R from p, within [0, 1 − s].
  auto uRange = [&](double s, double& u0, double& u1) {
    const Vector2d o(A.x() + s * e1.x() - p.x(), A.y() + s * e1.y() - p.y());
    const Vector2d d(e2.x(), e2.y());
    const double qa = d.squaredNorm(), qb = 2 * o.dot(d), qc = o.squaredNorm() - R2;
    double lo = 0, hi = 1 - s;
    if (qa <= 1e-300) {
      if (qc > 0) return false;
    } else {
      const double disc = qb * qb - 4 * qa * qc;
      if (disc < 0) return false;
      const double sq = std::sqrt(disc);
      lo = std::max(lo, (-qb - sq) / (2 * qa));
      hi = std::min(hi, (-qb + sq) / (2 * qa));
    }
    if (lo > hi) return false;
    u0 = lo;
    u1 = hi;
    return true;
  };
  auto F = [&](double s, double u) {
    const Vector3d q = A + s * e1 + u * e2;
    const double rho = std::hypot(q.x() - p.x(), q.y() - p.y());
    return q.z() - tool.T(std::min(rho, tool.R));
  };
  auto inner = [&](double s) {
    double u0, u1;
    if (!uRange(s, u0, u1)) return -std::numeric_limits<double>::infinity();
    return GoldenMax([&](double u) { return F(s, u); }, u0, u1);
  };
  // A feasible s: scan, then bisect each end of the feasible interval.
  constexpr int kScan = 400;
  double sf = -1, du0, du1;
  for (int k = 0; k <= kScan && sf < 0; ++k)
    if (uRange(static_cast<double>(k) / kScan, du0, du1)) sf = static_cast<double>(k) / kScan;
  if (sf < 0) {
    // A feasible set narrower than the scan: the closest point of the triangle decides.
    return -INFINITY;
  }
  auto edge = [&](double in, double out) {
    for (int it = 0; it < 100; ++it) {
      const double m = 0.5 * (in + out);
      (uRange(m, du0, du1) ? in : out) = m;
    }
    return in;
  };
  const double slo = uRange(0, du0, du1) ? 0.0 : edge(sf, 0.0);
  const double shi = uRange(1, du0, du1) ? 1.0 : edge(sf, 1.0);
  return GoldenMax(inner, slo, shi);
}

double RefDrop(const RefTool& tool, const gbuf::Mesh& m, const Vector2d& p, double floorZ) {
  double best = floorZ;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Vector3d &a = m.v(static_cast<int32_t>(t), 0), &b = m.v(static_cast<int32_t>(t), 1),
                   &c = m.v(static_cast<int32_t>(t), 2);
    const double x0 = std::min({a.x(), b.x(), c.x()}), x1 = std::max({a.x(), b.x(), c.x()});
    const double y0 = std::min({a.y(), b.y(), c.y()}), y1 = std::max({a.y(), b.y(), c.y()});
    if (p.x() < x0 - tool.R || p.x() > x1 + tool.R || p.y() < y0 - tool.R || p.y() > y1 + tool.R) continue;
    if (std::max({a.z(), b.z(), c.z()}) <= best) continue;  // cannot beat it (t ≥ 0)
    best = std::max(best, RefDropOnTriangle(tool, p, a, b, c));
  }
  return best;
}

// ---- Meshes ----

// The six triangles of the CL-model issue (mm): a plateau corner at (66.041, 6.566) whose edges
// are level or fall away through near-level slivers.
gbuf::Mesh SixTriangles() {
  const double v[6][9] = {
      {59.9560776, 8.79465961, 122.814789, 62.0307503, 6.56556988, 122.814789, 60.9907837, 8.78358841, 122.814789},
      {66.0410233, 6.56556988, 122.814789, 64.0053101, 9.8077631, 122.814789, 63.0630226, 9.29542065, 122.814789},
      {64.0053101, 9.8077631, 122.814789, 66.0410233, 6.56556988, 122.814789, 64.7914429, 10.4213285, 122.814789},
      {66.0410233, 6.56556988, 122.814789, 66.0410233, 12.0064907, 122.814789, 65.4899063, 11.1757641, 122.814789},
      {64.0358887, 6.38490629, 122.810562, 66.0410233, 6.56556988, 122.814789, 62.0307503, 6.56556988, 122.814789},
      {66.0410233, 6.18385744, 122.795898, 66.4227371, 6.56556988, 122.795898, 66.0410233, 6.56556988, 122.814789}};
  gbuf::Mesh m;
  for (const auto& t : v) testmesh::AddTri(m, {t[0], t[1], t[2]}, {t[3], t[4], t[5]}, {t[6], t[7], t[8]});
  return gbuf::WeldExact(m);
}

// A plateau as a CAD exporter writes it: the convex polygon `poly` (counter-clockwise) at height
// z, its edges cut into `cuts` pieces, fanned from an off-centre point (coplanar slivers along
// the boundary); around it a lip `lip` mm wide falling by slope·lip (near-level slivers), then a
// vertical wall down to z = 0. Open: no floor, nothing below.
void AddPlateau(gbuf::Mesh& m, const std::vector<Vector2d>& poly, double z, int cuts, double lip, double slope,
                std::mt19937_64& rng) {
  std::vector<Vector2d> ring;
  for (size_t k = 0; k < poly.size(); ++k)
    for (int c = 0; c < cuts; ++c)
      ring.push_back(poly[k] + (poly[(k + 1) % poly.size()] - poly[k]) * (static_cast<double>(c) / cuts));
  Vector2d centre(0, 0);
  for (const Vector2d& q : poly) centre += q / static_cast<double>(poly.size());
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  const Vector2d apex = centre + Vector2d(jitter(rng), jitter(rng)) * (poly[0] - centre).norm();
  const size_t n = ring.size();
  for (size_t k = 0; k < n; ++k)
    testmesh::AddTri(m, {apex.x(), apex.y(), z}, {ring[k].x(), ring[k].y(), z},
                     {ring[(k + 1) % n].x(), ring[(k + 1) % n].y(), z});
  // The lip: each ring point pushed out along the bisector of its polygon corner (or edge normal).
  std::vector<Vector2d> outer(n);
  for (size_t k = 0; k < n; ++k) {
    const Vector2d prev = ring[(k + n - 1) % n], next = ring[(k + 1) % n];
    const Vector2d t = (next - prev).normalized();
    outer[k] = ring[k] + lip * Vector2d(t.y(), -t.x());
  }
  const double zl = z - slope * lip;
  for (size_t k = 0; k < n; ++k) {
    const size_t k1 = (k + 1) % n;
    testmesh::AddTri(m, {ring[k].x(), ring[k].y(), z}, {outer[k].x(), outer[k].y(), zl}, {outer[k1].x(), outer[k1].y(), zl});
    testmesh::AddTri(m, {ring[k].x(), ring[k].y(), z}, {outer[k1].x(), outer[k1].y(), zl}, {ring[k1].x(), ring[k1].y(), z});
    // The wall.
    testmesh::AddTri(m, {outer[k].x(), outer[k].y(), zl}, {outer[k].x(), outer[k].y(), 0}, {outer[k1].x(), outer[k1].y(), 0});
    testmesh::AddTri(m, {outer[k].x(), outer[k].y(), zl}, {outer[k1].x(), outer[k1].y(), 0}, {outer[k1].x(), outer[k1].y(), zl});
  }
}

// Plateaus of every kind on an open floor split into long slivers; `weld`: shared vertices (as
// an exporter writes an indexed mesh), else a triangle soup (as STL is read before welding).
gbuf::Mesh CadPlateaus(uint64_t seed, bool weld = true) {
  std::mt19937_64 rng(seed);
  gbuf::Mesh m;
  // The floor: a strip triangulation of long thin coplanar triangles, open at its border.
  for (int k = 0; k < 12; ++k) {
    const double x0 = 40.0 * k / 12, x1 = 40.0 * (k + 1) / 12;
    testmesh::AddTri(m, {x0, 0, 0}, {x1, 0, 0}, {x1, 40, 0});
    testmesh::AddTri(m, {x0, 0, 0}, {x1, 40, 0}, {x0, 40, 0});
  }
  const double slopes[] = {1e-6, 1e-4, 1e-2, 1e-1};
  const double lips[] = {0.05, 0.4, 0.02, 1.0};
  auto rect = [](double x0, double y0, double x1, double y1) {
    return std::vector<Vector2d>{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  };
  auto ngon = [](double cx, double cy, double r, int n, double a0) {
    std::vector<Vector2d> p;
    for (int k = 0; k < n; ++k) p.emplace_back(cx + r * std::cos(a0 + 2 * M_PI * k / n), cy + r * std::sin(a0 + 2 * M_PI * k / n));
    return p;
  };
  AddPlateau(m, rect(3, 3, 14, 9), 5, 7, lips[0], slopes[0], rng);
  AddPlateau(m, ngon(27, 8, 5, 6, 0.3), 8.25, 5, lips[1], slopes[1], rng);
  AddPlateau(m, rect(5, 20, 12.5, 34), 12.5, 9, lips[2], slopes[2], rng);
  AddPlateau(m, ngon(28, 28, 6, 9, 0.1), 7, 3, lips[3], slopes[3], rng);
  // A plateau flush beside another at the same height (a shared level wall top).
  AddPlateau(m, rect(14.5, 12, 20, 18), 5, 4, 0.03, 1e-5, rng);
  return weld ? gbuf::WeldExact(m) : m;
}

std::string Describe(const Grid& g, int i, int j) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "sample (%d, %d) at (%.4f, %.4f)", i, j, g.cx(i), g.cy(j));
  return buf;
}

// Engine against oracle at every sample; the independent reference at `nRef` random samples.
void CheckEverywhere(const gbuf::Mesh& m, const Grid& g, double floorZ, const std::string& what, int nRef,
                     uint64_t seed, double refTol) {
  std::mt19937_64 rng(seed);
  for (const RefTool& tool : SixTools(3)) {
    const Profile prof = ProfileOf(tool);
    const Raster<double> fast = cam::InverseOffsetExact(m, prof, g, floorZ);
    const cam::DropCutterOracle oracle(m, prof);
    const Raster<double> ref = cam::DropCutterGrid(oracle, g, floorZ);
    double worst = 0;
    int wi = 0, wj = 0, bad = 0;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double d = std::fabs(fast.at(i, j) - ref.at(i, j));
        if (d > 1e-9) ++bad;
        if (!(d <= worst)) worst = d, wi = i, wj = j;
      }
    EXPECT_LE(worst, 1e-9) << what << ", " << tool.name << ": " << bad << " of " << g.nx * g.ny
                           << " samples off the oracle, worst " << Describe(g, wi, wj) << ": engine "
                           << fast.at(wi, wj) << ", oracle " << ref.at(wi, wj);
    // The oracle (and so the engine) against the independent reference.
    std::uniform_int_distribution<int> ui(0, g.nx - 1), uj(0, g.ny - 1);
    double refWorst = 0;
    for (int k = 0; k < nRef; ++k) {
      const int i = ui(rng), j = uj(rng);
      const double r = RefDrop(tool, m, {g.cx(i), g.cy(j)}, floorZ);
      const double d = ref.at(i, j) - r;
      refWorst = std::max(refWorst, std::fabs(d));
      ASSERT_NEAR(ref.at(i, j), r, refTol) << what << ", " << tool.name << " " << Describe(g, i, j);
    }
  }
}

}  // namespace

// The issue's own case: the flat cutter's bottom covers the plateau corner at (68, 4.5) (2.85 mm
// away), so the CL is the plateau's height, 122.814789; the engine gave the lip's 122.795898.
TEST(CadMeshes, SixTrianglePlateauCornerForEveryCutter) {
  const gbuf::Mesh m = SixTriangles();
  for (const double h : {0.1, 0.05, 0.2, 0.25, 0.5}) {
    const Grid one{68 - 0.5 * h, 4.5 - 0.5 * h, h, 1, 1};
    const Raster<double> cl = cam::InverseOffsetExact(m, Profile::Flat(3), one, 0);
    EXPECT_DOUBLE_EQ(cl.at(0, 0), 122.814789) << "pitch " << h;
  }
  // Every sample around it, at a pitch the old engine failed on.
  CheckEverywhere(m, Grid::Covering(55, 0, 72, 16, 0.1), 100, "six triangles", 150, 1, 1e-9);
}

TEST(CadMeshes, SplitPlateausWithNearLevelLipsForEveryCutter) {
  for (const bool weld : {true, false}) {
    const uint64_t seed = weld ? 3 : 11;
    const gbuf::Mesh m = CadPlateaus(seed, weld);
    CheckEverywhere(m, Grid::Covering(-3, -3, 43, 43, 0.27), 0,
                    std::string(weld ? "welded" : "soup") + " plateaus seed " + std::to_string(seed), 40, seed, 1e-9);
  }
}

// The same plateaus far from the origin and placed by a rotation about z: every coordinate
// rounded, the plateaus level only to the last bits.
TEST(CadMeshes, RotatedAndTranslatedPlateausForEveryCutter) {
  gbuf::Mesh m = CadPlateaus(5);
  const double c = std::cos(0.7), s = std::sin(0.7);
  for (Vector3d& v : m.vertices) v = Vector3d(1000 + c * v.x() - s * v.y(), -500 + s * v.x() + c * v.y(), v.z() + 250);
  CheckEverywhere(m, Grid::Covering(950, -500, 1010, -440, 0.31), 250, "rotated plateaus", 40, 5, 1e-8);
}

// OpenSCAD's own STL of each samples/csg model (ASCII, 6 significant digits: its rounding leaves
// near-level slivers and coplanar fans on every flat face), at 64 fragments per circle.
TEST(CadMeshes, OpenScadExportsOfTheSamplesForEveryCutter) {
  GBCAM_NEED_PEER(std::string(GBCAM_OPENSCAD).find("NOTFOUND") == std::string::npos && !std::string(GBCAM_OPENSCAD).empty(),
                  "openscad");
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("gbcam_cad_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (const char* name : {"bracket", "flange", "housing"}) {
    const std::string scad = std::string(PROJECT_SOURCE) + "/samples/csg/" + name + ".scad";
    const std::string stl = (dir / (std::string(name) + ".stl")).string();
    const std::string cmd = std::string(GBCAM_OPENSCAD) + " -q -D '$fn=64' -o " + stl + " " + scad + " 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    auto file = gbuf::ReadMesh(stl);
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    const gbuf::Mesh& mesh = file->mesh;
    const gbuf::Bbox3 bb = mesh.Bounds();
    const Grid g = Grid::Covering(bb.min.x() - 2, bb.min.y() - 2, bb.max.x() + 2, bb.max.y() + 2, 0.9);
    CheckEverywhere(mesh, g, bb.min.z(), name, 25, 7, 1e-9);
  }
  std::filesystem::remove_all(dir);
}

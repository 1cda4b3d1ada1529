// G-buffers of CSG trees and volumes from any view (gbuf::RenderCsgView, RenderVolumeView): the
// top orthographic view is the tool-axis render bit for bit; other views are held against
// references that share nothing with the view code — the tree's vertical interval lists
// (CsgIntervalsAt, the tool-axis path) as an inside test along each view ray, the tool-axis
// volume renderer on an axis-permuted copy of the lattice, and a brute-force march of
// Volume::Sample along each ray.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "csg_builders.h"
#include "gbuf/csg.h"
#include "gbuf/view_rays.h"
#include "gbuf/volume.h"

namespace gbuf {
namespace {

using Eigen::Vector3d;
using namespace testing_csg;

// A part with every primitive kind: a plate with a through hole, a sphere, a torus, an extruded
// triangle, a revolved circle and a polyhedron (a tetrahedron) standing on it.
CsgTree MixedPart() {
  std::vector<CsgNode> add;
  add.push_back(Op(CsgNode::Kind::kDifference, {Box(40, 30, 8), [] {
    CsgNode c;
    c.kind = CsgNode::Kind::kCylinder;
    c.r1 = c.r2 = 5;
    c.h = 20;
    return Moved(c, Affine3::Translate(12, 15, -1));
  }()}));
  CsgNode sphere;
  sphere.kind = CsgNode::Kind::kSphere;
  sphere.r = 6;
  add.push_back(Moved(sphere, Affine3::Translate(30, 15, 8)));
  CsgNode torus;
  torus.kind = CsgNode::Kind::kTorus;
  torus.r1 = 7;
  torus.r2 = 1.5;
  add.push_back(Moved(torus, Affine3::Translate(12, 15, 8)));
  CsgNode ext;
  ext.kind = CsgNode::Kind::kLinearExtrude;
  ext.h = 5;
  ext.shape.kind = Shape2::Kind::kPolygon;
  ext.shape.loops = {{{0, 0}, {8, 0}, {0, 6}}};
  add.push_back(Moved(ext, Affine3::Translate(28, 2, 8)));
  CsgNode rev;
  rev.kind = CsgNode::Kind::kRotateExtrude;
  rev.shape.kind = Shape2::Kind::kCircle;
  rev.shape.r = 1.2;
  rev.shape.b = Eigen::Vector2d(3, 0);
  add.push_back(Moved(rev, Affine3::Translate(34, 25, 9.2)));
  CsgNode tet;
  tet.kind = CsgNode::Kind::kPolyhedron;
  tet.mesh.vertices = {{0, 0, 0}, {6, 0, 0}, {0, 6, 0}, {0, 0, 6}};
  tet.mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  add.push_back(Moved(tet, Affine3::Translate(2, 20, 8)));
  return Tree(Op(CsgNode::Kind::kUnion, std::move(add)));
}

// The view frame looking from `back` (toward the viewer) with world Z up on screen.
ViewRays Frame(const Vector3d& back, bool perspective, const Vector3d& eye) {
  ViewRays r;
  const Vector3d b = back.normalized();
  const Vector3d right = Vector3d::UnitZ().cross(b).normalized();
  r.R.col(0) = right;
  r.R.col(1) = b.cross(right);
  r.R.col(2) = b;
  r.perspective = perspective;
  if (perspective) {
    r.origin = eye;
    r.nearMm = 1e-3;
  }
  return r;
}

// An image-plane grid covering the box's projection.
Grid Cover(const ViewRays& r, const Bbox3& b, int nx) {
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
  for (int k = 0; k < 8; ++k) {
    const Vector3d p(k & 1 ? b.max.x() : b.min.x(), k & 2 ? b.max.y() : b.min.y(), k & 4 ? b.max.z() : b.min.z());
    Vector3d q = r.ToView(p);
    if (r.perspective) q = Vector3d(q.x() / -q.z(), q.y() / -q.z(), 0);
    u0 = std::min(u0, q.x()), u1 = std::max(u1, q.x()), v0 = std::min(v0, q.y()), v1 = std::max(v1, q.y());
  }
  const double h = (u1 - u0) * 1.1 / nx;
  return Grid{u0 - 0.05 * (u1 - u0), v0 - 0.05 * (v1 - v0), h, nx, static_cast<int>(std::ceil((v1 - v0) * 1.1 / h))};
}

// Inside test of the tree at a world point from its vertical interval list, with a margin:
// +1 inside by more than `m`, −1 outside by more than `m` (vertically), 0 undecided.
int Inside(const CsgTree& t, const Vector3d& p, double m) {
  for (const auto& [lo, hi] : CsgIntervalsAt(t, p.x(), p.y())) {
    if (p.z() > lo + m && p.z() < hi - m) return 1;
    if (p.z() > lo - m && p.z() < hi + m) return 0;
  }
  return -1;
}

TEST(CsgView, TopOrthographicViewIsTheToolAxisRenderBitForBit) {
  const CsgTree t = MixedPart();
  const Grid g = Grid::Covering(-1, -1, 41, 31, 0.25);
  const GBuffer a = RenderCsg(t, g), b = RenderCsgView(t, ViewRays{}, g);
  ASSERT_EQ(a.depth.values().size(), b.depth.values().size());
  int64_t hits = 0;
  for (size_t k = 0; k < a.depth.values().size(); ++k) {
    ASSERT_EQ(a.depth.values()[k], b.depth.values()[k]) << k;
    ASSERT_EQ(a.face.values()[k], b.face.values()[k]) << k;
    hits += a.depth.values()[k] != kNoHit;
  }
  EXPECT_GT(hits, g.size() / 2);
}

// Along every sampled pixel's ray: the hit point has outside just before it and inside just
// after it, and no point of the ray between the viewer and the hit (or anywhere, for a miss)
// is inside. Margins: 1e-3 mm along the ray (the regularization moves faces by ~1e-8 mm here),
// samples every 0.2 mm (thinner than every feature of the part: the torus tube is 3 mm).
void CheckAgainstIntervals(const CsgTree& t, const ViewRays& rays, int nx) {
  const Bbox3 b = CsgBounds(t);
  const Grid g = Cover(rays, b, nx);
  const GBuffer buf = RenderCsgView(t, rays, g);
  int64_t hits = 0, checked = 0;
  for (int j = 0; j < g.ny; j += 3)
    for (int i = 0; i < g.nx; i += 3) {
      const double u = g.cx(i), v = g.cy(j);
      // The ray away from the viewer in world coordinates: o + s·away (the view point at view z
      // lies at s = −z·|dv|).
      const Vector3d dv = rays.perspective ? Vector3d(u, v, -1) : Vector3d(0, 0, -1);
      const Vector3d o = rays.perspective ? rays.origin : rays.ToWorld(Vector3d(u, v, 0));
      const Vector3d away = (rays.R * dv).normalized();
      const double z = buf.depth.at(i, j);
      const Vector3d c = 0.5 * (b.min + b.max);
      const double sStart = rays.perspective ? 0.0 : (c - o).dot(away) - b.diagonal();
      double sEnd = (c - o).dot(away) + b.diagonal();
      if (z != kNoHit) {
        ++hits;
        const double sHit = -z * dv.norm();
        sEnd = sHit - 1e-3;
        const Normal3f& n = buf.normal.at(i, j);
        const double facing = std::fabs(Vector3d(n.x, n.y, n.z).dot(rays.TowardViewer(u, v)));
        if (facing > 0.1) {
          const Vector3d w = o + sHit * away;
          EXPECT_EQ(Inside(t, w - 1e-3 * away, 1e-5), -1) << "before the hit, pixel " << i << "," << j;
          EXPECT_EQ(Inside(t, w + 1e-3 * away, 1e-5), 1) << "after the hit, pixel " << i << "," << j;
          ++checked;
        }
      }
      // Points in front of the hit (or on the whole ray through the box, for a miss): outside.
      for (double s = sStart; s < sEnd; s += 0.2) {
        const Vector3d p = o + s * away;
        if (p.x() < b.min.x() || p.y() < b.min.y() || p.z() < b.min.z() || p.x() > b.max.x() || p.y() > b.max.y() || p.z() > b.max.z())
          continue;
        ASSERT_NE(Inside(t, p, 1e-5), 1) << "ray " << i << "," << j << " passes inside at s = " << s << " before its hit";
      }
    }
  EXPECT_GT(hits, 200);
  EXPECT_GT(checked, 150);
}

TEST(CsgView, OrthographicIsoViewAgreesWithTheVerticalIntervals) {
  CheckAgainstIntervals(MixedPart(), Frame(Vector3d(1, -1, 1), false, Vector3d::Zero()), 120);
}

TEST(CsgView, PerspectiveViewAgreesWithTheVerticalIntervals) {
  CheckAgainstIntervals(MixedPart(), Frame(Vector3d(1, -1.3, 0.8), true, Vector3d(20, 15, 5) + 70 * Vector3d(1, -1.3, 0.8).normalized()), 120);
}

TEST(CsgView, NearPlaneCutsASolidAroundTheEye) {
  // The eye inside a box: every pixel sees the cut at the near distance, facing the viewer.
  const CsgTree t = Tree(Moved(Box(10, 10, 10), Affine3::Translate(-5, -5, -5)));
  ViewRays r = Frame(Vector3d(0, 0, 1), true, Vector3d(0, 0, 0));
  r.nearMm = 0.5;
  const Grid g{-0.5, -0.5, 0.1, 10, 10};
  const GBuffer b = RenderCsgView(t, r, g);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      EXPECT_EQ(b.depth.at(i, j), -0.5);
      EXPECT_EQ(b.normal.at(i, j).z, 1.0f);
    }
}

TEST(ViewRays, ValidateRejectsNonRotationsAndMissingNear) {
  ViewRays r;
  EXPECT_TRUE(r.Validate().ok());
  r.R(0, 0) = 2;
  EXPECT_EQ(r.Validate().code(), ErrorCode::kInvalidArgument);
  r = ViewRays{};
  r.R.col(0) = -r.R.col(0);  // a mirror
  EXPECT_EQ(r.Validate().code(), ErrorCode::kInvalidArgument);
  r = ViewRays{};
  r.perspective = true;
  EXPECT_EQ(r.Validate().code(), ErrorCode::kInvalidArgument);
  r.nearMm = 0.1;
  EXPECT_TRUE(r.Validate().ok());
  r.origin.x() = NAN;
  EXPECT_EQ(r.Validate().code(), ErrorCode::kNonFinite);
}

// ---- Volumes ----

TEST(VolumeView, TopOrthographicViewIsTheToolAxisRenderBitForBit) {
  const Volume v = MakeSkullPhantom(40, 60);
  const Bbox3 b = v.Bounds();
  const Grid g = Grid::Covering(b.min.x(), b.min.y(), b.max.x(), b.max.y(), 0.5);
  const GBuffer a = RenderVolume(v, g), c = RenderVolumeView(v, ViewRays{}, g);
  for (size_t k = 0; k < a.depth.values().size(); ++k) ASSERT_EQ(a.depth.values()[k], c.depth.values()[k]);
}

// The front view (looking along +Y) against the tool-axis renderer on a copy of the lattice
// whose axes are permuted into the view frame: x' = x, y' = z, z' = −y. Along the front view's
// rays the interpolant is linear within each cell, as along the copy's vertical lines, so the
// two agree to rounding (1e-9 mm; normals to 1e-6).
TEST(VolumeView, FrontViewEqualsTheToolAxisRenderOfThePermutedLattice) {
  const Volume v = MakeSkullPhantom(40, 60);
  Volume p;
  p.nx = v.nx, p.ny = v.nz, p.nz = v.ny;
  p.spacing = Vector3d(v.spacing.x(), v.spacing.z(), v.spacing.y());
  p.origin = Vector3d(v.origin.x(), v.origin.z(), -(v.origin.y() + (v.ny - 1) * v.spacing.y()));
  p.iso = v.iso;
  p.values.resize(v.values.size());
  for (int k = 0; k < p.nz; ++k)
    for (int j = 0; j < p.ny; ++j)
      for (int i = 0; i < p.nx; ++i)
        p.values[static_cast<size_t>((static_cast<int64_t>(k) * p.ny + j) * p.nx + i)] = v.at(i, v.ny - 1 - k, j);
  const Bbox3 b = p.Bounds();
  // Centres off the lattice planes (0.37 of a pixel), so neither renderer sits on a cell face.
  Grid g = Grid::Covering(b.min.x(), b.min.y(), b.max.x(), b.max.y(), 0.4);
  g.x0 += 0.37 * 0.4;
  g.y0 += 0.37 * 0.4;
  const GBuffer ref = RenderVolume(p, g);
  const GBuffer got = RenderVolumeView(v, Frame(Vector3d(0, -1, 0), false, Vector3d::Zero()), g);
  int64_t hits = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double a = ref.depth.at(i, j), c = got.depth.at(i, j);
      ASSERT_EQ(a == kNoHit, c == kNoHit) << i << "," << j;
      if (a == kNoHit) continue;
      ++hits;
      ASSERT_NEAR(a, c, 1e-9) << i << "," << j;
      const Normal3f &na = ref.normal.at(i, j), &nc = got.normal.at(i, j);
      EXPECT_NEAR(na.x, nc.x, 1e-6);
      EXPECT_NEAR(na.y, nc.y, 1e-6);
      EXPECT_NEAR(na.z, nc.z, 1e-6);
    }
  EXPECT_GT(hits, g.size() / 3);
}

// General views against a brute-force march of Volume::Sample (steps of 0.02 mm from where the
// ray enters the lattice, the bracketing step bisected): the first crossing agrees within 1e-6 mm
// along the ray, on every 5th pixel.
void CheckVolumeBruteForce(const Volume& v, const ViewRays& rays, int nx) {
  const Grid g = Cover(rays, v.Bounds(), nx);
  const GBuffer buf = RenderVolumeView(v, rays, g);
  const Bbox3 b = v.Bounds();
  int64_t hits = 0;
  for (int j = 0; j < g.ny; j += 3)
    for (int i = 0; i < g.nx; i += 3) {
      const double u = g.cx(i), w = g.cy(j);
      const Vector3d o = rays.perspective ? rays.origin : rays.ToWorld(Vector3d(u, w, 0));
      const Vector3d dv = rays.perspective ? Vector3d(u, w, -1) : Vector3d(0, 0, -1);  // view z = −s
      const Vector3d d = rays.R * dv;
      auto at = [&](double s) { return v.Sample(o + s * d); };
      double s = rays.perspective ? rays.nearMm : -(b.diagonal() + (o - b.min).norm());
      const double sEnd = s + 3 * (b.diagonal() + (o - b.min).norm());
      double found = NAN;
      double prev = at(s);
      if (prev >= v.iso) found = s;
      const double step = 0.02 / d.norm();
      while (std::isnan(found) && s < sEnd) {
        const double s2 = s + step, f = at(s2);
        if (f >= v.iso) {
          double lo = s, hi = s2;
          if (!(prev > kNoHit)) lo = s2;  // entering the lattice: the face itself
          for (int it = 0; it < 100 && prev > kNoHit; ++it) {
            const double m = 0.5 * (lo + hi);
            (at(m) >= v.iso ? hi : lo) = m;
          }
          found = hi;
        }
        prev = f;
        s = s2;
      }
      const double z = buf.depth.at(i, j);
      if (std::isnan(found)) {
        EXPECT_EQ(z, kNoHit) << i << "," << j;
        continue;
      }
      ASSERT_NE(z, kNoHit) << i << "," << j;
      ++hits;
      EXPECT_NEAR(z, -found, 1e-6 * d.norm() + 1e-9) << i << "," << j;
    }
  EXPECT_GT(hits, 100);
}

TEST(VolumeView, OrthographicIsoViewAgreesWithBruteForceMarching) {
  CheckVolumeBruteForce(MakeSkullPhantom(32, 60), Frame(Vector3d(1, -1, 1), false, Vector3d::Zero()), 90);
}

TEST(VolumeView, PerspectiveViewAgreesWithBruteForceMarching) {
  const Volume v = MakeSkullPhantom(32, 60);
  CheckVolumeBruteForce(v, Frame(Vector3d(-0.6, -1, 0.7), true, Vector3d(0, 0, 20) + 110 * Vector3d(-0.6, -1, 0.7).normalized()), 90);
}

}  // namespace
}  // namespace gbuf

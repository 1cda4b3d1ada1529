// NPR operators (render/npr.h, lines.h) against analytic references: profiles that do not depend
// on the camera distance or the depth range and never appear on grazing planes, creases on each
// side of the crease angle, contour lines on their heights, hatching whose direction and spacing
// follow the formulas of its contract, toon bands and tone, pixel chaining, anti-aliased coverage
// and the SVG text.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <regex>
#include <map>
#include <set>

#include "../peers.h"
#include "../test_meshes.h"
#include "gbuf/csg.h"
#include "gbuf/mesh_io.h"
#include "npr_oracle.h"
#include "npr_parts.h"
#include "render/drawings.h"
#include "render/lines.h"
#include "render/npr.h"
#include "render/view.h"

namespace {

using Eigen::Vector3d;
using render::Bit;
using render::LineKind;

render::ViewBuffer Render(const std::vector<render::ViewObject>& objs, const render::View& v) {
  auto vb = render::RenderView(objs, v);
  EXPECT_TRUE(vb.ok()) << vb.status().ToString();
  return std::move(vb).value();
}

std::set<int64_t> Pixels(const gbuf::Raster<uint8_t>& lines, uint8_t bits) {
  std::set<int64_t> s;
  for (size_t k = 0; k < lines.values().size(); ++k)
    if (lines.values()[k] & bits) s.insert(static_cast<int64_t>(k));
  return s;
}

// Line pixels that touch no background pixel (4-neighbours): inside the part's outline.
int64_t InteriorProfiles(const render::ViewBuffer& vb, const render::EdgeMaps& e) {
  const gbuf::Grid& g = vb.grid();
  int64_t n = 0;
  for (int j = 1; j + 1 < g.ny; ++j)
    for (int i = 1; i + 1 < g.nx; ++i)
      if ((e.lines.at(i, j) & Bit(LineKind::kProfile)) && vb.hit(i - 1, j) && vb.hit(i + 1, j) && vb.hit(i, j - 1) && vb.hit(i, j + 1))
        ++n;
  return n;
}

gbuf::CsgTree Sphere(const Vector3d& c, double r) {
  gbuf::CsgTree t;
  t.root.kind = gbuf::CsgNode::Kind::kSphere;
  t.root.r = r;
  t.root.transform = gbuf::Affine3::Translate(c.x(), c.y(), c.z());
  return t;
}

// A height field's sharp edges are unbroken lines. A flat disc (z = 6, radius 30) with a
// half-torus groove (tube radius 2.5 round a circle of radius 22), sampled at 0.1 mm: at both
// rims (radius 19.5 and 24.5) the surface turns vertical, so from the top each rim is a crease,
// and the disc's edge is a profile. Where a pixel row crosses a rim the sampled surface looks like
// a step there and like a bend between, so the profile and crease tests take turns along it; the
// map's lines must still follow each circle all round: the drawn profile and crease segments near
// each circle add up to at least 97% of its circumference (dashes lose a quarter or more), every
// sample of the circle (every 0.5°) lies within 2 pixels of a segment (the line sits on the pixel
// next to the edge, up to a pixel off it, and the chained outline cuts the stairs of a circle's
// pixels by up to about half a pixel more), and every drawn vertex lies within 2 pixels of one of
// the three circles (nothing else is an edge).
TEST(HeightFields, SharpRimsOfAGrooveAreUnbrokenLinesInTheContourMap) {
  const gbuf::Grid g{0, 0, 0.1, 640, 640};
  gbuf::Raster<double> z(g, 6.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double rho = std::hypot(g.cx(i) - 32, g.cy(j) - 32), d = rho - 22;
      if (std::fabs(d) < 2.5) z.at(i, j) = 6 - std::sqrt(6.25 - d * d);
      if (rho > 30) z.at(i, j) = gbuf::kNoHit;
    }
  const render::Drawing map = render::ContourMap(z, gbuf::kNoHit, 0.5, "groove");
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segs;
  for (const render::Polyline& l : map.lines) {
    if (l.kind != LineKind::kProfile && l.kind != LineKind::kCrease) continue;
    for (size_t k = 0; k < l.pts.size(); ++k) {
      const size_t n = k + 1 < l.pts.size() ? k + 1 : (l.closed ? 0 : k);
      segs.push_back({l.pts[k].cast<double>(), l.pts[n].cast<double>()});
    }
  }
  ASSERT_FALSE(segs.empty());
  auto segDist = [](const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    const Eigen::Vector2d ab = b - a;
    const double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
    return (a + t * ab - p).norm();
  };
  // Circles in pixel coordinates: centre (320, 320), radii in pixels.
  for (double radiusPx : {195.0, 245.0, 300.0}) {
    double length = 0;
    for (const auto& [s0, s1] : segs) {
      const double r0 = std::hypot(s0.x() - 320, s0.y() - 320), r1 = std::hypot(s1.x() - 320, s1.y() - 320);
      if (std::fabs(r0 - radiusPx) <= 2 && std::fabs(r1 - radiusPx) <= 2) length += (s1 - s0).norm();
    }
    EXPECT_GE(length, 0.97 * 2 * M_PI * radiusPx) << "radius " << radiusPx << " px";
    int far = 0;
    double worst = 0;
    for (int k = 0; k < 720; ++k) {
      const double a = k * M_PI / 360;
      const Eigen::Vector2d p(320 + radiusPx * std::cos(a), 320 + radiusPx * std::sin(a));
      double best = INFINITY;
      for (const auto& [s0, s1] : segs) best = std::min(best, segDist(p, s0, s1));
      worst = std::max(worst, best);
      far += best > 2;
    }
    EXPECT_EQ(far, 0) << "radius " << radiusPx << " px: " << far << " of 720 samples off the lines (worst " << worst << " px)";
  }
  int stray = 0;
  for (const render::Polyline& l : map.lines) {
    if (l.kind != LineKind::kProfile && l.kind != LineKind::kCrease) continue;
    for (const auto& q : l.pts) {
      const double rho = std::hypot(q.x() - 320.0, q.y() - 320.0);
      stray += std::min({std::fabs(rho - 195), std::fabs(rho - 245), std::fabs(rho - 300)}) > 2;
    }
  }
  EXPECT_EQ(stray, 0);
}

// ---- Profiles ----

// The camera 10× farther with the field of view narrowed to frame the part alike: the profile
// lines stay where they were. The perspective itself changes the picture (points off the target
// plane move by pixels between 4 and 40 part sizes away), so the sets are compared through the
// part: each profile pixel's surface point, projected into the other view (the test's own
// projection), must meet a profile pixel there within one pixel; under 2% do not, each way.
// (The profile threshold is in pixel footprints, which the framing keeps at the target.)
// The bracket (OpenSCAD's mesh of samples/csg/bracket.scad): its walls are not edge-on from the
// iso direction, so no face turns from visible to hidden between the two eyes. (On the gearwheel
// some of its 80 tooth flanks are always within the perspective's spread of edge-on, and the
// lines along them move by the flank's width: geometry, not the operator.)
TEST(Profiles, TenTimesFartherChangesUnderTwoPercent) {
  nprtest::SamplePart part;
  std::string why;
  if (!nprtest::LoadSample("bracket", GBCAM_STL_MODELS_DIR, GBCAM_OPENSCAD, PROJECT_SOURCE, testing::TempDir() + "/npr_parts", part, why)) {
    GBCAM_NEED_PEER(false, why);
    return;
  }
  const gbuf::Mesh& gear = part.mesh;
  const gbuf::Bbox3 b = gear.Bounds();
  const Vector3d c = 0.5 * (b.min + b.max), dir = Vector3d(1, -1, 1).normalized();
  std::vector<render::ViewBuffer> vbs;
  std::vector<render::EdgeMaps> edges;
  double hs[2];
  for (int k = 0; k < 2; ++k) {
    render::CameraSpec cam;
    cam.kind = render::ViewKind::kCamera;
    const double dist = (k == 0 ? 4 : 40) * b.diagonal();
    cam.eye = c + dist * dir;
    cam.target = c;
    // tan(fov/2) · dist the same: the same part of the scene fills the picture.
    cam.fovDeg = 2 * std::atan(0.45 * b.diagonal() / dist) * 180 / M_PI;  // the part well inside
    auto v = render::FrameView(cam, b, 700, 525);
    ASSERT_TRUE(v.ok());
    hs[k] = v->grid.h * dist;
    vbs.push_back(Render({{&gear, nullptr, nullptr, 0}}, *v));
    edges.push_back(render::DetectEdges(vbs.back(), {}));
  }
  EXPECT_NEAR(hs[0], hs[1], 1e-9 * hs[0]);  // the same footprint at the target
  for (int a = 0; a < 2; ++a) {
    const int o = 1 - a;
    const oracle::Camera oc = nprtest::OracleCamera(vbs[static_cast<size_t>(o)].view);
    const gbuf::Raster<uint8_t>& other = edges[static_cast<size_t>(o)].lines;
    int64_t n = 0, lost = 0;
    const gbuf::Grid& g = vbs[static_cast<size_t>(a)].grid();
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        if (!(edges[static_cast<size_t>(a)].lines.at(i, j) & Bit(LineKind::kProfile))) continue;
        ++n;
        double px, py, d;
        ASSERT_TRUE(oc.Project(vbs[static_cast<size_t>(a)].WorldPoint(i, j), px, py, d));
        bool found = false;
        for (int dj = -1; dj <= 1 && !found; ++dj)
          for (int di = -1; di <= 1 && !found; ++di) {
            const int x = static_cast<int>(std::floor(px)) + di, y = static_cast<int>(std::floor(py)) + dj;
            found = other.grid().contains(x, y) && (other.at(x, y) & Bit(LineKind::kProfile));
          }
        lost += !found;
      }
    const double frac = static_cast<double>(lost) / static_cast<double>(n);
    std::printf("view %d: %lld profile pixels, %lld without a counterpart (%.3f%%)\n", a, static_cast<long long>(n),
                static_cast<long long>(lost), 100 * frac);
    EXPECT_GT(n, 1000);
    EXPECT_LT(frac, 0.02);
  }
}

// Orthographic: moving the camera farther only shifts the depth range; scaling the part and the
// pitch together scales it. Neither changes the profile pixels (exactly, and to 0.1%).
TEST(Profiles, OrthographicDepthRangeDoesNotMatter) {
  const gbuf::Mesh a = testmesh::Concat(testmesh::Box({0, 0, 0}, {40, 30, 5}), testmesh::Box({10, 8, 5}, {25, 20, 12}));
  render::CameraSpec iso;
  auto v = render::FrameView(iso, a.Bounds(), 500);
  ASSERT_TRUE(v.ok());
  const auto base = Pixels(render::DetectEdges(Render({{&a, nullptr, nullptr, 0}}, *v), {}).lines, Bit(LineKind::kProfile));
  render::View far = *v;
  far.rays.origin -= 1e4 * far.rays.R.col(2);  // the depth of everything grows by 10 km
  const auto shifted = Pixels(render::DetectEdges(Render({{&a, nullptr, nullptr, 0}}, far), {}).lines, Bit(LineKind::kProfile));
  EXPECT_EQ(base, shifted);
  gbuf::Mesh big = a;
  for (auto& p : big.vertices) p *= 10;
  render::View scaled = *v;
  scaled.grid = gbuf::Grid{10 * v->grid.x0, 10 * v->grid.y0, 10 * v->grid.h, v->grid.nx, v->grid.ny};
  const auto bigSet = Pixels(render::DetectEdges(Render({{&big, nullptr, nullptr, 0}}, scaled), {}).lines, Bit(LineKind::kProfile));
  int64_t changed = 0;
  for (int64_t p : base) changed += !bigSet.count(p);
  for (int64_t p : bigSet) changed += !base.count(p);
  EXPECT_LE(changed, static_cast<int64_t>(base.size() / 1000));
  EXPECT_GT(base.size(), 500u);
}

// Planes seen ever closer to edge-on, orthographic and perspective: profile lines only along their
// outline against the background, none inside, however steep the depth gradient.
TEST(Profiles, GrazingPlanesHaveNoFalseProfiles) {
  const gbuf::Mesh plane = testmesh::Plane(-50, -50, 50, 50, 0, 0, 0);
  for (double incidence : {80.0, 85.0, 88.0, 89.5})
    for (double fov : {0.0, 40.0}) {
      render::CameraSpec cam;
      cam.kind = render::ViewKind::kCamera;
      const double e = (90 - incidence) * M_PI / 180;
      cam.eye = 300 * Vector3d(0, -std::cos(e), std::sin(e));
      cam.target = Vector3d::Zero();
      cam.fovDeg = fov;
      gbuf::Bbox3 b = plane.Bounds();
      auto v = fov > 0 ? render::FrameView(cam, b, 400, 300) : render::FrameView(cam, b, 400);
      ASSERT_TRUE(v.ok());
      const render::ViewBuffer vb = Render({{&plane, nullptr, nullptr, 0}}, *v);
      const render::EdgeMaps e2 = render::DetectEdges(vb, {});
      int64_t hits = 0;
      for (int j = 0; j < vb.grid().ny; ++j)
        for (int i = 0; i < vb.grid().nx; ++i) hits += vb.hit(i, j);
      ASSERT_GT(hits, 100) << incidence;
      EXPECT_EQ(InteriorProfiles(vb, e2), 0) << "incidence " << incidence << "°, fov " << fov;
      EXPECT_EQ(Pixels(e2.lines, Bit(LineKind::kCrease) | Bit(LineKind::kBoundary)).size(), 0u) << incidence;
    }
  // A sphere (exact CSG): its rim turns edge-on smoothly; the only profile is its outline.
  const gbuf::CsgTree s = Sphere({0, 0, 0}, 20);
  for (double fov : {0.0, 50.0}) {
    render::CameraSpec cam;
    cam.fovDeg = fov;
    auto v = render::FrameView(cam, gbuf::CsgBounds(s), 400);
    const render::ViewBuffer vb = Render({{nullptr, &s, nullptr, 0}}, *v);
    const render::EdgeMaps e2 = render::DetectEdges(vb, {});
    EXPECT_EQ(InteriorProfiles(vb, e2), 0) << fov;
    EXPECT_GT(Pixels(e2.lines, Bit(LineKind::kProfile)).size(), 500u);
  }
}

// A step twice the profile threshold (1.5 pixel footprints) is a profile; one below it is not.
// (A box on a plane seen from the top: its walls are edge-on, so the step is a pure jump.)
TEST(Profiles, StepsBelowTheThresholdAreNoProfile) {
  const gbuf::Grid g{0, 0, 0.1, 60, 40};
  for (double step : {1.0, 2.0}) {
    const gbuf::Mesh m = testmesh::Concat(testmesh::Plane(-1, -1, 7, 5, 0, 0, 0), testmesh::Box({3, -1, -1}, {7, 5, step * g.h}));
    const render::ViewBuffer vb = Render({{&m, nullptr, nullptr, 0}}, render::TopView(g));
    const size_t n = Pixels(render::DetectEdges(vb, {}).lines, Bit(LineKind::kProfile)).size();
    if (step > 1.5) {
      EXPECT_EQ(n, 40u) << step;  // one pixel per row, on the upper side
    } else {
      EXPECT_EQ(n, 0u) << step;
    }
  }
}

// ---- Creases ----

// A roof of two planes whose normals differ by 25° or 35°, seen from the top: with a crease angle
// of 30° only the 35° roof gets a line, and it lies within one pixel of the ridge. The same
// roof as an exact CSG prism (a linear_extrude of its cross-section): the same.
TEST(Creases, OnlyBendsAboveTheCreaseAngleAreDrawn) {
  for (double bendDeg : {25.0, 35.0}) {
    const double slope = std::tan(0.5 * bendDeg * M_PI / 180);
    gbuf::Mesh roof = testmesh::Concat(testmesh::Plane(0, 0, 20, 30, 0, slope, 0), testmesh::Plane(20, 0, 40, 30, 40 * slope, -slope, 0));
    roof = gbuf::WeldExact(roof);
    gbuf::CsgTree prism;
    prism.root.kind = gbuf::CsgNode::Kind::kLinearExtrude;
    prism.root.h = 30;
    prism.root.shape.kind = gbuf::Shape2::Kind::kPolygon;
    prism.root.shape.loops = {{{0, 0}, {40, 0}, {20, 20 * slope}, {0, 0.0001}}};
    prism.root.shape.loops[0].pop_back();
    // The prism's profile lies in XZ: rotate its extrusion axis onto +Y.
    prism.root.transform = gbuf::Affine3::Translate(0, 30, 0) * gbuf::Affine3::RotateDeg(90, 0, 0);
    const gbuf::Grid g = gbuf::Grid::Covering(-2, -2, 42, 32, 0.1);
    for (int kind = 0; kind < 2; ++kind) {
      const render::ViewBuffer vb = kind == 0 ? Render({{&roof, nullptr, nullptr, 0}}, render::TopView(g))
                                              : Render({{nullptr, &prism, nullptr, 0}}, render::TopView(g));
      const render::EdgeMaps e = render::DetectEdges(vb, {});
      const auto creases = Pixels(e.lines, Bit(LineKind::kCrease));
      if (bendDeg < 30) {
        EXPECT_EQ(creases.size(), 0u) << (kind ? "csg" : "mesh");
        continue;
      }
      EXPECT_GE(creases.size(), 290u) << (kind ? "csg" : "mesh");  // the 30 mm ridge at 0.1 mm
      for (int64_t k : creases) EXPECT_LE(std::fabs(g.cx(static_cast<int>(k % g.nx)) - 20), g.h) << k;
    }
  }
}

// ---- Contours ----

// A tilted plane in an iso view: its world height is affine across the picture, so every contour
// point, taken back to the plane along its pixel ray (the test's own ray-plane intersection),
// lies at its level (1e-6 mm); and levels are where the interval puts them.
TEST(Contours, PointsLieOnTheirLevelsOnATiltedPlane) {
  const gbuf::Mesh plane = testmesh::Plane(0, 0, 50, 40, 3, 0.2, 0.1);
  render::CameraSpec cam;
  auto v = render::FrameView(cam, plane.Bounds(), 500);
  ASSERT_TRUE(v.ok());
  const render::ViewBuffer vb = Render({{&plane, nullptr, nullptr, 0}}, *v);
  render::ContourParams cp;
  cp.intervalMm = 0.5;
  const auto lines = render::ContourLines(vb, render::DetectEdges(vb, {}), cp);
  // z from 3 to 3 + 10 + 4: levels 3.5 .. 16.5 → 27 lines (the corners 3 and 17 are not crossed).
  std::set<long> levels;
  std::map<long, double> lengthPx;
  const Vector3d n = Vector3d(-0.2, -0.1, 1);
  for (const auto& pl : lines) {
    ASSERT_GE(pl.pts.size(), 2u);
    double level = NAN;
    for (const auto& p : pl.pts) {
      const double u = v->grid.x0 + p.x() * v->grid.h, w = v->grid.y0 + p.y() * v->grid.h;
      // Orthographic: the ray origin R(u, w, 0), direction R(0, 0, −1); plane n·x = 3.
      const Vector3d o = v->rays.R * Vector3d(u, w, 0), d = -v->rays.R.col(2);
      const double s = (3 - n.dot(o)) / n.dot(d);
      const double z = (o + s * d).z();
      if (std::isnan(level)) level = std::round(z / 0.5) * 0.5;
      EXPECT_NEAR(z, level, 1e-6);
    }
    levels.insert(std::lround(level * 2));
    double len = 0;
    for (size_t k = 1; k < pl.pts.size(); ++k) len += (pl.pts[k] - pl.pts[k - 1]).norm();
    lengthPx[std::lround(level * 2)] += len;
  }
  EXPECT_EQ(levels.size(), 27u);
  EXPECT_EQ(*levels.begin(), 7);
  EXPECT_EQ(*levels.rbegin(), 33);
  // Each level's line runs across the plane: its pieces add up to the projected segment of
  // 0.2x + 0.1y = z − 3 inside the plane, less at most 2 pixels at each end (the cells on the
  // outline are broken).
  const oracle::Camera oc = nprtest::OracleCamera(*v);
  for (long k2 : levels) {
    const double c = 0.5 * k2 - 3;
    std::vector<Vector3d> ends;
    for (double x : {0.0, 50.0}) {
      const double y = (c - 0.2 * x) / 0.1;
      if (y >= 0 && y <= 40) ends.emplace_back(x, y, 0.5 * k2);
    }
    for (double y : {0.0, 40.0}) {
      const double x = (c - 0.1 * y) / 0.2;
      if (x > 0 && x < 50) ends.emplace_back(x, y, 0.5 * k2);
    }
    ASSERT_EQ(ends.size(), 2u) << k2;
    double ax = 0, ay = 0, bx = 0, by = 0, d = 0;
    ASSERT_TRUE(oc.Project(ends[0], ax, ay, d));
    ASSERT_TRUE(oc.Project(ends[1], bx, by, d));
    const double want = std::hypot(bx - ax, by - ay);
    EXPECT_GT(lengthPx[k2], want - 4) << k2;
    EXPECT_LT(lengthPx[k2], want + 0.5) << k2;
  }
  EXPECT_LE(lines.size(), 27u + 10);  // a few pieces where a level skims the outline
}

// A box whose top lies exactly on a level: the samples of the top scatter around it by rounding,
// yet no contour runs inside the top (they would speckle); the rim carries the level's line.
TEST(Contours, AFlatFaceOnALevelDoesNotSpeckle) {
  const gbuf::Mesh box = testmesh::Box({0, 0, 0}, {30, 20, 10});
  render::CameraSpec cam;
  auto v = render::FrameView(cam, box.Bounds(), 500);
  const render::ViewBuffer vb = Render({{&box, nullptr, nullptr, 0}}, *v);
  render::ContourParams cp;
  cp.intervalMm = 1;
  const auto lines = render::ContourLines(vb, render::DetectEdges(vb, {}), cp);
  const oracle::Camera oc = nprtest::OracleCamera(*v);
  // The top's projection, shrunk by 2 pixels: no contour point inside.
  int64_t inside = 0, points = 0;
  for (const auto& pl : lines)
    for (const auto& p : pl.pts) {
      ++points;
      // Back to the top plane z = 10 along the pixel's ray.
      const double u = v->grid.x0 + p.x() * v->grid.h, w = v->grid.y0 + p.y() * v->grid.h;
      const Vector3d o = v->rays.R * Vector3d(u, w, 0), d = -v->rays.R.col(2);
      const Vector3d q = o + ((10 - o.z()) / d.z()) * d;
      const double margin = 2 * v->grid.h / 0.5;
      inside += q.x() > margin && q.x() < 30 - margin && q.y() > margin && q.y() < 20 - margin;
    }
  EXPECT_GT(points, 100);
  EXPECT_EQ(inside, 0);
  (void)oc;
}

// Contours keep clear of edge lines by ContourParams::edgeClearancePx. A plane rising 0.05 mm per
// mm along x (a contour every 0.02 mm: one every 4 pixels at 0.1 mm pitch, straight lines x = const)
// with a 3 mm step up at x = 32.13: the step's profile pixels are a column next to it, and without
// the clearance contours run within 2 pixels of them (at x = 32.0 and 32.4). With a
// clearance of 2.5 pixels no contour point comes within 2.5 − √2/2 pixels of a line pixel's centre
// (the cell's corners are all farther than 2.5: a point inside the cell is at most half its
// diagonal nearer), while the contours 4 or more pixels away are exactly the ones drawn without
// the clearance (the same points, compared bit for bit).
TEST(Contours, EdgeClearanceKeepsContoursOffTheWallsOnly) {
  const gbuf::Grid g{0, 0, 0.1, 640, 200};
  gbuf::Raster<double> z(g, 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) z.at(i, j) = 0.05 * g.cx(i) + (g.cx(i) > 32.13 ? 3 : 0);
  const render::ViewBuffer vb = render::HeightFieldView(z);
  const render::EdgeMaps e = render::DetectEdges(vb, {});
  std::vector<Eigen::Vector2d> linePx;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      if (e.lines.at(i, j) & Bit(LineKind::kProfile)) linePx.push_back({i + 0.5, j + 0.5});
  ASSERT_GE(linePx.size(), static_cast<size_t>(g.ny));  // the step is drawn
  auto nearest = [&](const Eigen::Vector2f& q) {
    double best = INFINITY;
    for (const auto& c : linePx) best = std::min(best, (q.cast<double>() - c).norm());
    return best;
  };
  render::ContourParams cp;
  cp.intervalMm = 0.02;
  const std::vector<render::Polyline> all = render::ContourLines(vb, e, cp);
  cp.edgeClearancePx = 2.5;
  const std::vector<render::Polyline> clear = render::ContourLines(vb, e, cp);
  std::set<std::pair<float, float>> farAll, farClear;
  int64_t tooNear = 0, points = 0;
  for (const auto& pl : clear)
    for (const auto& q : pl.pts) {
      ++points;
      const double d = nearest(q);
      tooNear += d < 2.5 - std::sqrt(0.5);
      if (d >= 4) farClear.insert({q.x(), q.y()});
    }
  int64_t nearWithout = 0;
  for (const auto& pl : all)
    for (const auto& q : pl.pts) {
      const double d = nearest(q);
      nearWithout += d < 2;
      if (d >= 4) farAll.insert({q.x(), q.y()});
    }
  EXPECT_GT(nearWithout, 100);  // the case tests something
  EXPECT_GT(points, 1000);
  EXPECT_EQ(tooNear, 0);
  EXPECT_GT(farAll.size(), 1000u);
  EXPECT_TRUE(farAll == farClear) << farAll.size() << " points 4+ px off the wall without clearance, " << farClear.size() << " with";
}

// A sphere (exact CSG) from the top: the contour at height z is the circle of radius
// sqrt(R² − (z − c)²); marching squares' linear interpolation keeps each point within 0.05 pixel
// of it where the level's circle is larger than 10 pixels.
TEST(Contours, SphereContoursAreCircles) {
  const gbuf::CsgTree s = Sphere({0, 0, 0}, 20);
  const gbuf::Grid g = gbuf::Grid::Covering(-21, -21, 21, 21, 0.1);
  const render::ViewBuffer vb = Render({{nullptr, &s, nullptr, 0}}, render::TopView(g));
  render::ContourParams cp;
  cp.intervalMm = 2;
  int checked = 0;
  for (const auto& pl : render::ContourLines(vb, render::DetectEdges(vb, {}), cp)) {
    const double x0 = g.x0 + pl.pts[0].x() * g.h, y0 = g.y0 + pl.pts[0].y() * g.h;
    const double r0 = std::hypot(x0, y0), level = std::round(std::sqrt(std::max(0.0, 400 - r0 * r0)) / 2) * 2;
    // Near the outline (the rim, level 0) cells are broken by the profile and the level's line
    // is in pieces under the profile line: check the circles inside 18.5 mm (levels 8 to 18).
    if (r0 > 18.5) continue;
    EXPECT_TRUE(pl.closed) << level;
    const double r = std::sqrt(400 - level * level);
    // Linear interpolation of z = √(R² − ρ²) along a cell edge of length h errs in position by
    // at most |z''| h² / 8 / |z'| = R² h² / (8 ρ z²) (plus the edge's slant: ×√2).
    const double tol = std::sqrt(2.0) * 400 * g.h * g.h / (8 * r * level * level) + 1e-9;
    for (const auto& p : pl.pts) {
      const double x = g.x0 + p.x() * g.h, y = g.y0 + p.y() * g.h;
      EXPECT_NEAR(std::hypot(x, y), r, tol) << level;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
}

// ---- Hatching ----

// A plane facing the viewer at a known tone: straight hatch lines at 45° whose spacing is the
// contract's spacingPx·2^(levels − m), m = ⌊levels·dark⌋, dark = (lightTone − tone)/lightTone.
TEST(Hatching, SpacingOnAFacingPlaneFollowsTheTone) {
  const gbuf::Mesh sq = testmesh::Plane(0, 0, 100, 100, 0, 0, 0);
  const gbuf::Grid g{0, 0, 0.1, 1000, 1000};
  const render::ViewBuffer vb = render::RenderView({{&sq, nullptr, nullptr, 0}}, render::TopView(g)).value();
  const render::EdgeMaps e = render::DetectEdges(vb, {});
  render::HatchParams hp;
  hp.cross = false;
  for (double tone : {0.1, 0.3, 0.5, 0.7}) {
    gbuf::Raster<float> t(g, static_cast<float>(tone));
    const auto lines = render::HatchLines(vb, e, t, hp);
    const double dark = (hp.lightTone - tone) / hp.lightTone;
    const int m = std::min(hp.levels, static_cast<int>(std::floor(hp.levels * dark)));
    const double expected = hp.spacingPx * std::pow(2, hp.levels - m);
    // Lines x + y = const: their offsets along the diagonal (x + y)/√2, in pixels.
    std::vector<double> offsets;
    for (const auto& pl : lines) {
      ASSERT_GE(pl.pts.size(), 2u);
      const Eigen::Vector2f d = pl.pts.back() - pl.pts.front();
      if (d.norm() < 100) continue;  // corners of the square
      EXPECT_NEAR(std::atan2(d.y(), d.x()) * 180 / M_PI, d.x() > 0 ? -45 : 135, 0.5);
      offsets.push_back((pl.pts.front().x() + pl.pts.front().y()) / std::sqrt(2.0));
    }
    std::sort(offsets.begin(), offsets.end());
    ASSERT_GE(offsets.size(), 10u) << tone;
    for (size_t k = 1; k < offsets.size(); ++k) EXPECT_NEAR(offsets[k] - offsets[k - 1], expected, 0.02 * expected) << tone;
  }
  gbuf::Raster<float> light(g, 0.9f);
  EXPECT_TRUE(render::HatchLines(vb, e, light, hp).empty());  // above lightTone: no hatching
}

// On a plane tilted about X the lines follow the surface: the section of the plane by the
// hatching's planes (normal a) runs along a × n, projected to the screen.
TEST(Hatching, DirectionFollowsTheSurface) {
  const double slope = 1.2;
  const gbuf::Mesh sq = testmesh::Plane(0, 0, 100, 100, 0, 0, slope);
  const gbuf::Grid g{0, 0, 0.1, 1000, 1000};
  const render::ViewBuffer vb = render::RenderView({{&sq, nullptr, nullptr, 0}}, render::TopView(g)).value();
  render::HatchParams hp;
  hp.cross = false;
  gbuf::Raster<float> t(g, 0.2f);
  const auto lines = render::HatchLines(vb, render::DetectEdges(vb, {}), t, hp);
  const double tilt = hp.tiltDeg * M_PI / 180;
  const Vector3d a(std::cos(tilt) * std::sqrt(0.5), std::cos(tilt) * std::sqrt(0.5), std::sin(tilt));
  const Vector3d n = Vector3d(0, -slope, 1).normalized();
  const Vector3d dir = a.cross(n);
  const double expected = std::atan2(dir.y(), dir.x());
  int checked = 0;
  for (const auto& pl : lines) {
    const Eigen::Vector2f d = pl.pts.back() - pl.pts.front();
    if (d.norm() < 100) continue;
    double ang = std::atan2(d.y(), d.x()) - expected;
    while (ang > M_PI / 2) ang -= M_PI;
    while (ang < -M_PI / 2) ang += M_PI;
    EXPECT_NEAR(ang * 180 / M_PI, 0, 0.5);
    ++checked;
  }
  EXPECT_GT(checked, 10);
  // Not the facing plane's 45°: the direction really turned with the surface.
  EXPECT_GT(std::fabs(std::fabs(expected * 180 / M_PI) - 45), 10);
}

// ---- Tone and toon ----

TEST(Shading, ToneIsLambertAndToonBandsFollowIt) {
  const gbuf::CsgTree s = Sphere({0, 0, 0}, 20);
  const gbuf::Grid g = gbuf::Grid::Covering(-21, -21, 21, 21, 0.2);
  const render::ViewBuffer vb = Render({{nullptr, &s, nullptr, 0}}, render::TopView(g));
  render::ToneParams tp;
  const gbuf::Raster<float> t = render::Tone(vb, tp);
  render::ToonParams toon;
  const gbuf::Raster<gbuf::Rgb8> img = render::ToonShade(vb, t, toon);
  const Vector3d l = tp.light.normalized();
  int64_t bands[3] = {0, 0, 0};
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      if (!vb.hit(i, j)) {
        EXPECT_EQ(img.at(i, j), toon.background);
        continue;
      }
      const Vector3d p(g.cx(i), g.cy(j), vb.gb.depth.at(i, j));
      const double want = tp.ambient + (1 - tp.ambient) * std::max(0.0, p.normalized().dot(l));
      ASSERT_NEAR(t.at(i, j), want, 1e-4) << i << "," << j;
      const int band = t.at(i, j) < toon.thresholds[0] ? 0 : t.at(i, j) < toon.thresholds[1] ? 1 : 2;
      EXPECT_EQ(img.at(i, j), toon.colors[static_cast<size_t>(band)]);
      ++bands[band];
    }
  EXPECT_GT(bands[0], 100);
  EXPECT_GT(bands[1], 100);
  EXPECT_GT(bands[2], 100);
}

// ---- Chaining, strokes, SVG ----

TEST(Lines, ChainingTracesLoopsJunctionsAndThinsThickLines) {
  const gbuf::Grid g{0, 0, 1, 80, 80};
  gbuf::Raster<uint8_t> m(g, 0);
  // A one-pixel circle of radius 20 around (40, 40).
  for (int a = 0; a < 2000; ++a) {
    const double t = 2 * M_PI * a / 2000;
    m.at(static_cast<int>(std::floor(40 + 20 * std::cos(t))), static_cast<int>(std::floor(40 + 20 * std::sin(t)))) |= Bit(LineKind::kProfile);
  }
  auto lines = render::ChainLinePixels(m, Bit(LineKind::kProfile));
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_TRUE(lines[0].closed);
  for (const auto& p : lines[0].pts) EXPECT_NEAR(std::hypot(p.x() - 40, p.y() - 40), 20, 0.75);
  // A T of crease pixels (3 pixels thick) and an isolated pixel.
  gbuf::Raster<uint8_t> t(g, 0);
  for (int i = 10; i < 70; ++i)
    for (int w = 0; w < 3; ++w) t.at(i, 40 + w) |= Bit(LineKind::kCrease);
  for (int j = 10; j < 40; ++j)
    for (int w = 0; w < 3; ++w) t.at(39 + w, j) |= Bit(LineKind::kCrease);
  t.at(5, 75) |= Bit(LineKind::kCrease);
  const gbuf::Raster<uint8_t> thin = render::ThinLinePixels(t, Bit(LineKind::kCrease));
  int64_t n = 0;
  for (uint8_t v : thin.values()) n += v != 0;
  EXPECT_LT(n, 60 + 30 + 10);  // one pixel wide (was 270)
  lines = render::ChainLinePixels(t, Bit(LineKind::kCrease));
  ASSERT_EQ(lines.size(), 3u);  // three branches from the junction; the lone pixel dropped
  for (const auto& l : lines) EXPECT_EQ(l.kind, LineKind::kCrease);
}

// The coverage a stroke adds equals its area (width × length, round caps) within 5%, and a dash
// pattern halves it.
TEST(Lines, StrokeCoverageIsItsArea) {
  for (double width : {1.0, 2.5}) {
    const gbuf::Grid g{0, 0, 1, 200, 60};
    gbuf::Raster<gbuf::Rgb8> img(g, {255, 255, 255});
    render::Polyline pl;
    pl.kind = LineKind::kProfile;
    pl.pts = {{20.3f, 30.2f}, {180.7f, 31.9f}};
    render::LineStyles st = render::LineStyles::Default();
    st.at(LineKind::kProfile) = {width, {0, 0, 0}, 1, 0};
    render::DrawPolylines(img, {pl}, st);
    double cov = 0;
    for (const auto& p : img.values()) cov += (255 - p[0]) / 255.0;
    const double len = (pl.pts[1] - pl.pts[0]).norm();
    const double area = width * len + M_PI * 0.25 * width * width;
    EXPECT_NEAR(cov, area, 0.05 * area) << width;
    gbuf::Raster<gbuf::Rgb8> dashed(g, {255, 255, 255});
    st.at(LineKind::kProfile).dashPx = 4;
    render::DrawPolylines(dashed, {pl}, st);
    double dcov = 0;
    for (const auto& p : dashed.values()) dcov += (255 - p[0]) / 255.0;
    EXPECT_NEAR(dcov, 0.5 * width * len, 0.1 * width * len);
  }
}

// The SVG holds every polyline's points with y flipped (2 decimals) in groups by kind.
TEST(Lines, SvgHoldsThePolylinesFlipped) {
  std::vector<render::Polyline> lines(3);
  lines[0].kind = LineKind::kProfile;
  lines[0].pts = {{1.25f, 2.5f}, {10, 20}};
  lines[1].kind = LineKind::kContour;
  lines[1].closed = true;
  lines[1].widthScale = 2;
  lines[1].pts = {{5, 5}, {6, 5}, {6, 6}};
  lines[2].kind = LineKind::kPathRapid;
  lines[2].hidden = true;
  lines[2].pts = {{0, 0}, {3, 4}};
  const std::string svg = render::Svg(100, 50, lines, render::LineStyles::Default(), {255, 255, 255}, "a <b> & c");
  EXPECT_NE(svg.find("<polyline points=\"1.25,47.50 10.00,30.00\"/>"), std::string::npos) << svg;
  EXPECT_NE(svg.find("<polygon stroke-width=\"1.60\" points=\"5.00,45.00 6.00,45.00 6.00,44.00\"/>"), std::string::npos) << svg;
  EXPECT_NE(svg.find("<g id=\"profile\""), std::string::npos);
  EXPECT_NE(svg.find("<g id=\"path-rapid-hidden\""), std::string::npos);
  EXPECT_NE(svg.find("stroke-dasharray"), std::string::npos);
  EXPECT_NE(svg.find("<title>a &lt;b&gt; &amp; c</title>"), std::string::npos);
  EXPECT_NE(svg.find("viewBox=\"0 0 100 50\""), std::string::npos);
}

TEST(Lines, ParseLineKindsNamesTheUnknownWord) {
  EXPECT_EQ(*render::ParseLineKinds("profile,crease"), Bit(LineKind::kProfile) | Bit(LineKind::kCrease));
  EXPECT_EQ(*render::ParseLineKinds("none"), 0);
  EXPECT_EQ(*render::ParseLineKinds("all") & Bit(LineKind::kHatch), Bit(LineKind::kHatch));
  auto bad = render::ParseLineKinds("profile,silhouette");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("'silhouette'"), std::string::npos);
}

TEST(Lines, LineStylesParseAndNameTheBadField) {
  render::LineStyles st = render::LineStyles::Default();
  ASSERT_TRUE(render::ApplyLineStyle("profile=3:1a1a80", st).ok());
  EXPECT_EQ(st.at(LineKind::kProfile).widthPx, 3);
  EXPECT_EQ(st.at(LineKind::kProfile).color, (gbuf::Rgb8{0x1a, 0x1a, 0x80}));
  ASSERT_TRUE(render::ApplyLineStyle("path-rapid=1.5::0.25", st).ok());
  EXPECT_EQ(st.at(LineKind::kPathRapid).opacity, 0.25);
  EXPECT_EQ(st.at(LineKind::kPathRapid).color, render::LineStyles::Default().at(LineKind::kPathRapid).color);
  for (const char* bad : {"profile", "outline=2", "profile=0", "profile=x", "profile=2:12345", "profile=2:zzzzzz", "profile=2:000000:2",
                          "profile=2:000000:1:9"})
    EXPECT_EQ(render::ApplyLineStyle(bad, st).code(), gbuf::ErrorCode::kInvalidArgument) << bad;
  EXPECT_NE(render::ApplyLineStyle("crease=2:abc", st).message().find("'abc'"), std::string::npos);
}

TEST(MeshView, NonFiniteVerticesAreRefused) {
  gbuf::Mesh m = testmesh::Box({0, 0, 0}, {1, 1, 1});
  m.vertices[3].y() = NAN;
  auto vb = render::RenderView({{&m, nullptr, nullptr, 0}}, render::TopView(gbuf::Grid{0, 0, 0.1, 10, 10}));
  EXPECT_EQ(vb.status().code(), gbuf::ErrorCode::kNonFinite);
}

// A path passing behind a box is split into visible and hidden runs where the box covers it; a
// tool tip lying on the surface stays visible.
TEST(Lines, PathsBehindThePartAreHidden) {
  const gbuf::Mesh box = testmesh::Box({-10, -10, 0}, {10, 10, 10});
  render::CameraSpec cam;
  cam.kind = render::ViewKind::kFront;
  gbuf::Bbox3 b = box.Bounds();
  b.Add(Vector3d(-30, 20, 0));
  b.Add(Vector3d(30, 20, 5));
  auto v = render::FrameView(cam, b, 300);
  const render::ViewBuffer vb = Render({{&box, nullptr, nullptr, 0}}, *v);
  render::PathPolyline behind{{{-30, 20, 5}, {30, 20, 5}}, render::PathKind::kCut};
  render::PathPolyline onTop{{{-8, -8, 10}, {8, 8, 10}}, render::PathKind::kRapid};
  const auto runs = render::ProjectPaths(vb, {behind, onTop});
  double hidden = 0, visible = 0;
  for (const auto& r : runs) {
    const double len = (r.pts.back() - r.pts.front()).norm() * v->grid.h;  // mm
    if (r.kind == LineKind::kPathCut) (r.hidden ? hidden : visible) += len;
    if (r.kind == LineKind::kPathRapid) {
      EXPECT_FALSE(r.hidden);
    }
  }
  EXPECT_NEAR(hidden, 20, 2 * v->grid.h);
  EXPECT_NEAR(visible, 40, 2 * v->grid.h);
}

// The whole drawing of a view: each line kind asked for is there, and only those.
TEST(Drawings, DrawNprDrawsTheKindsAskedFor) {
  const gbuf::Mesh a = testmesh::Concat(testmesh::Box({0, 0, 0}, {40, 30, 5}), testmesh::Sphere({20, 15, 5}, 8, 24, 48));
  render::CameraSpec cam;
  auto v = render::FrameView(cam, a.Bounds(), 400);
  const render::ViewBuffer vb = Render({{&a, nullptr, nullptr, 0}}, *v);
  render::NprStyle st;
  st.lines = *render::ParseLineKinds("all");
  const render::Drawing d = render::DrawNpr(vb, st);
  std::set<LineKind> kinds;
  for (const auto& l : d.lines) kinds.insert(l.kind);
  for (LineKind k : {LineKind::kProfile, LineKind::kCrease, LineKind::kContour, LineKind::kHatch}) EXPECT_TRUE(kinds.count(k)) << render::LineKindName(k);
  EXPECT_GT(d.contourIntervalMm, 0);
  st.lines = Bit(LineKind::kProfile);
  st.fill = render::Fill::kWhite;
  const render::Drawing p = render::DrawNpr(vb, st);
  for (const auto& l : p.lines) EXPECT_EQ(l.kind, LineKind::kProfile);
  int64_t dark = 0;
  for (const auto& px : p.image.values()) dark += px[0] < 128;
  EXPECT_GT(dark, 500);
  EXPECT_EQ(p.image.nx(), v->grid.nx);
}

}  // namespace

// A part whose seen surface is one plane (the gearwheel's top at z = 19.175383 after --fit 100,
// with its bore), its samples differing by rounding only (a few ulps, 3.6e-15 mm): the map has
// no level to draw and must return. (The mill's topographic map hung on it: an interval chosen
// for a range of 1e-14 mm put the levels near 2e16, where adding one to a double changes nothing.)
TEST(HeightFields, AContourMapOfOnePlaneWithAHoleHasNoContour) {
  const gbuf::Grid g{-5, -5, 0.2, 550, 550};
  gbuf::Raster<double> z(g, 19.175383);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double rho = std::hypot(g.cx(i) - 50, g.cy(j) - 50);
      if ((i + j) % 3 == 0) z.at(i, j) = std::nextafter(std::nextafter(19.175383, 20.0), 20.0);
      if (rho > 50 || rho < 12) z.at(i, j) = gbuf::kNoHit;
    }
  const render::Drawing map = render::ContourMap(z, gbuf::kNoHit, 0, "one plane");
  int contours = 0;
  for (const render::Polyline& l : map.lines) contours += l.kind == LineKind::kContour;
  EXPECT_EQ(contours, 0);
  EXPECT_GT(map.lines.size(), 0u) << "the disc's outline and the bore are profiles";
}

// Issue 21 yardsticks: the closed forms and the light clipper against analytic references and a
// brute-force quadrature of the visible light (tests/render/reference.h, independent code).
#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "reference.h"
#include "render/geometry.h"
#include "render/light_clip.h"
#include "render/light_integrals.h"

namespace {

using render::Vec3;
constexpr double kPi = std::numbers::pi;

gbuf::Mesh TriMesh(std::initializer_list<Vec3> pts) {
  gbuf::Mesh m;
  for (const Vec3& p : pts) m.vertices.push_back(p);
  for (int32_t k = 0; k + 2 < static_cast<int32_t>(m.vertices.size()); k += 3) m.triangles.push_back({k, k + 1, k + 2});
  return m;
}

// A closed box with outward normals, placed by R·x + t.
gbuf::Mesh Box(const Vec3& lo, const Vec3& hi, const Eigen::Matrix3d& r = Eigen::Matrix3d::Identity(),
               const Vec3& t = Vec3::Zero()) {
  gbuf::Mesh m;
  for (int k = 0; k < 8; ++k)
    m.vertices.push_back(r * Vec3(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z()) + t);
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.triangles.push_back({f[0], f[1], f[2]});
    m.triangles.push_back({f[0], f[2], f[3]});
  }
  return m;
}

struct Occluders {
  render::Scene scene;
  render::SceneGeometry geom;
  std::vector<refq::Tri> tris;
  std::vector<int32_t> all;
};

Occluders MakeOccluders(const std::vector<gbuf::Mesh>& meshes) {
  Occluders o;
  for (const auto& m : meshes) {
    render::Object obj;
    obj.mesh = m;
    o.scene.objects.push_back(obj);
    for (const auto& t : m.triangles) o.tris.push_back({m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]});
  }
  o.geom = render::BuildGeometry(o.scene);
  for (int32_t t = 0; t < o.geom.size(); ++t) o.all.push_back(t);
  return o;
}

render::Light AreaLight(std::vector<Vec3> v) {
  render::Light l;
  l.type = render::LightType::kArea;
  l.vertices = std::move(v);
  l.radiance = render::Rgb(1, 1, 1);
  return l;
}

// The light of most cases: [0, 2] × [0, 1.5] at z = 4, emitting downward.
render::Light DownRect() { return AreaLight({{0, 0, 4}, {0, 1.5, 4}, {2, 1.5, 4}, {2, 0, 4}}); }

double ExactForm(const render::Light& light, const Occluders& occ, const Vec3& p, const Vec3& n,
                 render::ClipStats* st = nullptr) {
  auto f = render::MakeAreaLightFrame(light);
  EXPECT_TRUE(f.ok()) << f.status().ToString();
  render::ClipScratch s(occ.geom.size());
  std::vector<render::EdgeRay> vis;
  Vec3 foot;
  render::ShadePoint q;
  q.p = p;
  q.n = n.normalized();
  render::VisibleArea(*f, occ.geom, occ.all, q, s, vis, foot, st);
  return render::CosineIntegral(vis, q.n) / kPi;
}

TEST(LambertFormula, ParallelRectangleClosedForm) {
  // Rectangles offset every way from the point's foot (corners above it, beside it, far away):
  // the classical corner-rectangle formula by superposition. Tolerance: 1e-13 relative, a few
  // ulps of the O(1) edge terms.
  const Occluders none = MakeOccluders({});
  const double offs[][4] = {{0, 1, 0, 2}, {-1, 1, -0.5, 0.7}, {0.3, 2.5, 1.1, 1.6}, {-3, -2, 4, 9}, {-0.01, 0.02, -5, 5}};
  for (double h : {0.05, 1.5, 40.0})
    for (const auto& o : offs) {
      const Vec3 p(0.37, -0.21, 0);
      const render::Light l = AreaLight({{p.x() + o[0], p.y() + o[2], h}, {p.x() + o[0], p.y() + o[3], h},
                                         {p.x() + o[1], p.y() + o[3], h}, {p.x() + o[1], p.y() + o[2], h}});
      const double ref = refq::ParallelRectangle(o[0], o[1], o[2], o[3], h);
      EXPECT_NEAR(ExactForm(l, none, p, {0, 0, 1}), ref, 1e-13 * (1 + ref)) << "h " << h << " x0 " << o[0];
    }
}

TEST(LambertFormula, UnoccludedPolygonMatchesQuadrature) {
  // A tilted convex pentagon and a concave L, receivers tilted so the horizon cuts the light;
  // reference: the kernel cos⁺θ_p cos⁺θ_l / (π r²) integrated by 40 × 40 Gauss points on each
  // triangle of the light clipped to the horizon (smooth there). Tolerance 1e-11 absolute.
  const Occluders none = MakeOccluders({});
  const Vec3 c(0.5, 0.4, 3.0);
  const Vec3 u = Vec3(1, 0.2, 0.3).normalized();
  const Vec3 nl = u.cross(Vec3(0.1, 1, -0.2)).normalized();  // the pentagon's plane normal
  const Vec3 v = nl.cross(u);
  std::vector<Vec3> pent;
  for (int k = 0; k < 5; ++k) {
    const double a = 2 * kPi * k / 5;
    pent.push_back(c + 0.9 * std::cos(a) * u + 0.6 * std::sin(a) * v);
  }
  // Emit toward the receivers below: order it clockwise about nl if nl points up.
  if (nl.z() > 0) std::reverse(pent.begin(), pent.end());
  const Vec3 nEmit = nl.z() > 0 ? Vec3(-nl) : nl;
  const Vec3 ps[] = {{0, 0, 0}, {1.5, -0.7, 0.5}, {-1.2, 0.9, 1.0}};
  const Vec3 ns[] = {{0, 0, 1}, {0.8, 0.1, 0.4}, {-0.3, -0.9, 0.2}};
  for (const Vec3& p : ps)
    for (const Vec3& n0 : ns) {
      const Vec3 n = n0.normalized();
      const auto clipped = refq::ClipConvex(pent, [&](const Vec3& x) { return n.dot(x - p); });
      const double ref = clipped.size() < 3 ? 0 : refq::ConvexIntegral([&](const Vec3& l) { return refq::FormFactorKernel(p, n, nEmit, l); }, clipped);
      EXPECT_NEAR(ExactForm(AreaLight(pent), none, p, n), ref, 1e-11) << p.transpose() << " / " << n.transpose();
    }
  // Concave L at z = 4, counter-clockwise about −z; reference over its two rectangles.
  const std::vector<Vec3> ell = {{0, 1.5, 4}, {0.8, 1.5, 4}, {0.8, 0.6, 4}, {2, 0.6, 4}, {2, 0, 4}, {0, 0, 4}};
  const std::vector<std::vector<Vec3>> parts = {{{0, 0, 4}, {0.8, 0, 4}, {0.8, 1.5, 4}, {0, 1.5, 4}},
                                                {{0.8, 0, 4}, {2, 0, 4}, {2, 0.6, 4}, {0.8, 0.6, 4}}};
  for (const Vec3& p : ps)
    for (const Vec3& n0 : ns) {
      const Vec3 n = n0.normalized();
      double ref = 0;
      for (const auto& part : parts) {
        const auto clipped = refq::ClipConvex(part, [&](const Vec3& x) { return n.dot(x - p); });
        if (clipped.size() >= 3)
          ref += refq::ConvexIntegral([&](const Vec3& l) { return refq::FormFactorKernel(p, n, Vec3(0, 0, -1), l); }, clipped);
      }
      EXPECT_NEAR(ExactForm(AreaLight(ell), none, p, n), ref, 1e-11) << "L " << p.transpose() << " / " << n.transpose();
    }
}

TEST(LightClip, RectangleOccluderParallelToRectangleLight) {
  // A rectangle occluder (two triangles sharing a diagonal) parallel to the light, at height z_o:
  // from p it projects to the rectangle scaled by h / z_o about p's foot, so the visible form
  // factor is F(light) − F(light ∩ projection), both parallel rectangles in closed form.
  // Points in the penumbra and in full light. Tolerance 1e-12 absolute.
  const double h = 4, zo = 2.5;
  const double ox0 = 0.5, ox1 = 1.3, oy0 = 0.2, oy1 = 0.9;
  const Occluders occ = MakeOccluders({TriMesh({{ox0, oy0, zo}, {ox1, oy0, zo}, {ox1, oy1, zo},
                                               {ox0, oy0, zo}, {ox1, oy1, zo}, {ox0, oy1, zo}})});
  const render::Light light = DownRect();
  int penumbra = 0, lit = 0;
  for (int i = 0; i <= 12; ++i)
    for (int j = 0; j <= 12; ++j) {
      const Vec3 p(-3 + 8.5 * i / 12 + 0.013, -0.8 + 2.6 * j / 12 + 0.007, 0);
      const double s = h / zo;
      // Projection of the occluder, relative to p's foot.
      const double px0 = s * (ox0 - p.x()), px1 = s * (ox1 - p.x()), py0 = s * (oy0 - p.y()), py1 = s * (oy1 - p.y());
      const double lx0 = -p.x(), lx1 = 2 - p.x(), ly0 = -p.y(), ly1 = 1.5 - p.y();
      const double ix0 = std::max(lx0, px0), ix1 = std::min(lx1, px1), iy0 = std::max(ly0, py0), iy1 = std::min(ly1, py1);
      const double full = refq::ParallelRectangle(lx0, lx1, ly0, ly1, h);
      const double hidden = (ix1 > ix0 && iy1 > iy0) ? refq::ParallelRectangle(ix0, ix1, iy0, iy1, h) : 0;
      const double ref = full - hidden;
      if (hidden > 0 && ref > 1e-6) ++penumbra;
      if (hidden == 0) ++lit;
      EXPECT_NEAR(ExactForm(light, occ, p, {0, 0, 1}), ref, 1e-12) << p.transpose();
    }
  EXPECT_GT(penumbra, 20);
  EXPECT_GT(lit, 10);
}

// The hard cases of the issue, each with penumbra points checked against brute force.
struct Case {
  const char* name;
  std::vector<gbuf::Mesh> meshes;
  render::Light light;
  Vec3 n;
  std::vector<Vec3> points;  // scanned for penumbra points
};

std::vector<Case> HardCases() {
  std::vector<Case> c;
  const Eigen::Matrix3d rot = (Eigen::AngleAxisd(0.35, Vec3::UnitZ()) * Eigen::AngleAxisd(0.2, Vec3::UnitX())).toRotationMatrix();
  auto line = [](Vec3 a, Vec3 b, int n) {
    std::vector<Vec3> v;
    for (int k = 0; k < n; ++k) v.push_back(a + (b - a) * (k + 0.5) / n);
    return v;
  };
  c.push_back({"overlapping occluders",
               {TriMesh({{0.2, 0.1, 2}, {1.4, 0.2, 2.1}, {0.6, 1.2, 1.9}}), TriMesh({{0.8, 0.0, 2.6}, {1.8, 0.9, 2.4}, {0.5, 0.9, 2.5}})},
               DownRect(), {0, 0, 1}, line({-0.5, -0.3, 0}, {2.4, 1.8, 0}, 24)});
  gbuf::Mesh strip;
  strip.vertices = {{0.3, 0.2, 2.0}, {1.2, 0.1, 2.2}, {1.3, 1.0, 2.4}, {0.4, 1.1, 2.1}, {1.9, 0.6, 2.9}};
  strip.triangles = {{0, 1, 2}, {0, 2, 3}, {1, 4, 2}};
  c.push_back({"shared edges", {strip}, DownRect(), {0, 0, 1}, line({-0.6, 0.9, 0}, {2.6, 0.2, 0}, 24)});
  c.push_back({"occluder crossing the shaded point's plane",
               {TriMesh({{0.9, -0.5, -1}, {0.9, 2.0, -1}, {1.0, 0.7, 3.0}})}, DownRect(), {0, 0, 1},
               line({0.2, 0.7, 0}, {1.6, 0.75, 0}, 24)});
  c.push_back({"occluder crossing the light's plane",
               {TriMesh({{0.2, 0.3, 3.0}, {1.6, 0.4, 3.5}, {1.0, 1.2, 5.5}})}, DownRect(), {0, 0, 1},
               line({-0.4, -0.2, 0}, {2.2, 1.6, 0}, 24)});
  c.push_back({"closed box (polygon and edge reduction)", {Box({-0.35, -0.3, -0.25}, {0.35, 0.3, 0.25}, rot, {0.95, 0.7, 2.0})},
               DownRect(), {0, 0, 1}, line({-0.8, 0.7, 0}, {2.8, 0.8, 0}, 24)});
  c.push_back({"concave light, tilted receiver",
               {TriMesh({{0.2, 0.1, 2}, {1.4, 0.2, 2.1}, {0.6, 1.2, 1.9}})},
               AreaLight({{0, 1.5, 4}, {0.8, 1.5, 4}, {0.8, 0.6, 4}, {2, 0.6, 4}, {2, 0, 4}, {0, 0, 4}}),
               Vec3(0.6, 0.25, 0.55), line({-0.3, -0.1, 0}, {2.0, 1.4, 0.3}, 24)});
  c.push_back({"coincident and coplanar occluders",
               {TriMesh({{0.3, 0.3, 2}, {1.5, 0.4, 2}, {0.9, 1.3, 2}}), TriMesh({{0.3, 0.3, 2}, {1.5, 0.4, 2}, {0.9, 1.3, 2}}),
                TriMesh({{0.8, 0.2, 2}, {1.7, 1.0, 2}, {0.6, 1.1, 2}})},
               DownRect(), {0, 0, 1}, line({-0.5, 0.2, 0}, {2.5, 1.2, 0}, 24)});
  return c;
}

TEST(LightClip, PenumbraOfHardCasesMatchesBruteForce) {
  // Brute force: the visible light integrated by adaptive Gauss–Kronrod over one light axis and,
  // along the other, Gauss on the pieces between visibility changes located by ray casts and
  // bisection (tests/render/reference.h). Tolerance 1e-9 absolute on the form factor (~0.1):
  // the reference's own error is ~1e-11 (its adaptive tolerance); the clipper is exact up to
  // rounding.
  for (const Case& cs : HardCases()) {
    const Occluders occ = MakeOccluders(cs.meshes);
    const Occluders none = MakeOccluders({});
    const Vec3 n = cs.n.normalized();
    refq::LightChart chart;
    chart.o = Vec3(0, 0, 4);
    chart.eu = Vec3::UnitX();
    chart.ev = Vec3::UnitY();
    const bool ell = cs.light.vertices.size() == 6;
    chart.uBreaks = ell ? std::vector<double>{0, 0.8, 2} : std::vector<double>{0, 2};
    chart.chords = [ell](double u) {
      return std::vector<std::array<double, 2>>{{0, ell && u > 0.8 ? 0.6 : 1.5}};
    };
    int checked = 0;
    for (const Vec3& p : cs.points) {
      const double f = ExactForm(cs.light, occ, p, n);
      const double f0 = ExactForm(cs.light, none, p, n);
      if (!(f > 0.03 * f0 && f < 0.97 * f0)) continue;  // penumbra points only
      ++checked;
      auto cuts = [&](double u) {
        std::vector<double> v;
        const double dn = n.dot(chart.ev);
        if (dn != 0) v.push_back(-n.dot(chart.o + u * chart.eu - p) / dn);  // the horizon
        return v;
      };
      const double ref = refq::BruteForce(chart, occ.tris, p, [&](const Vec3& l) { return refq::FormFactorKernel(p, n, Vec3(0, 0, -1), l); }, cuts, 1e-12);
      EXPECT_NEAR(f, ref, 1e-9) << cs.name << " at " << p.transpose() << " (unoccluded " << f0 << ")";
    }
    EXPECT_GE(checked, 4) << cs.name << ": too few penumbra points";
  }
}

TEST(LightClip, ManyOverlappingOccludersMatchBruteForce) {
  // 36 random triangles between the floor and the light: more than 32 projected edges, so the
  // arrangement runs on its uniform grid. Same reference and tolerance as the hard cases.
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<gbuf::Mesh> meshes;
  for (int k = 0; k < 36; ++k) {
    const Vec3 c(-0.2 + 2.4 * u(rng), -0.2 + 1.9 * u(rng), 1.2 + 1.8 * u(rng));
    meshes.push_back(TriMesh({c + Vec3(0.25 * u(rng), 0.25 * u(rng), 0.2 * u(rng) - 0.1),
                              c + Vec3(-0.25 * u(rng), 0.1 * u(rng), 0.2 * u(rng) - 0.1),
                              c + Vec3(0.1 * u(rng), -0.25 * u(rng), 0.2 * u(rng) - 0.1)}));
  }
  const Occluders occ = MakeOccluders(meshes);
  const Occluders none = MakeOccluders({});
  refq::LightChart chart;
  chart.o = Vec3(0, 0, 4);
  chart.eu = Vec3::UnitX();
  chart.ev = Vec3::UnitY();
  chart.uBreaks = {0, 2};
  chart.chords = [](double) { return std::vector<std::array<double, 2>>{{0, 1.5}}; };
  int checked = 0;
  for (const Vec3& p : {Vec3(0.9, 0.7, 0), Vec3(0.3, 1.1, 0.2)}) {
    render::ClipStats st;
    const double f = ExactForm(DownRect(), occ, p, {0, 0, 1}, &st);
    const double f0 = ExactForm(DownRect(), none, p, {0, 0, 1});
    ASSERT_GT(st.edges, 32);
    ASSERT_GT(f, 0.02 * f0);
    ASSERT_LT(f, 0.98 * f0);
    const double ref = refq::BruteForce(chart, occ.tris, p, [&](const Vec3& l) { return refq::FormFactorKernel(p, Vec3(0, 0, 1), Vec3(0, 0, -1), l); },
                                        [](double) { return std::vector<double>{}; }, 1e-12);
    EXPECT_NEAR(f, ref, 1e-9) << p.transpose() << " edges " << st.edges;
    ++checked;
  }
  EXPECT_EQ(checked, 2);
}

TEST(LightClip, ClosedMeshUsesFewerEdges) {
  // Polygon and edge reduction on a closed box: only faces seen from behind, and only the outline
  // of those wholly inside the pyramid, are projected — against every face as its own loop.
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.35, Vec3::UnitZ()).toRotationMatrix();
  gbuf::Mesh box = Box({-0.2, -0.2, -0.2}, {0.2, 0.2, 0.2}, rot, {1.0, 0.75, 2.0});  // inside the pyramid
  const Occluders closed = MakeOccluders({box});
  // The same triangles as separate open objects: no reduction applies.
  std::vector<gbuf::Mesh> loose;
  for (const auto& t : box.triangles) loose.push_back(TriMesh({box.vertices[t[0]], box.vertices[t[1]], box.vertices[t[2]]}));
  const Occluders open = MakeOccluders(loose);
  render::ClipStats sc, so;
  const Vec3 p(1.05, 0.8, 0);  // under the box: umbra
  const double fc = ExactForm(DownRect(), closed, p, {0, 0, 1}, &sc);
  const double fo = ExactForm(DownRect(), open, p, {0, 0, 1}, &so);
  EXPECT_NEAR(fc, fo, 1e-13);
  EXPECT_EQ(so.edges, 36);  // 12 loose triangles, 3 edges each
  // p lies under the box's footprint, so it sees the top and all four sides from behind: their
  // outline is the bottom's square, 4 edges.
  EXPECT_EQ(sc.edges, 4);
}

TEST(PhongLobe, PolygonMatchesQuadrature) {
  // ∫ max(0, R·ω)^n (N·ω)⁺ dω over a rectangle light for several R (some cutting the light with
  // R's horizon, so ClipRegionToHemisphere is used) and exponents; reference: Gauss points on the
  // light clipped to both hemispheres, in the area measure (dω = cosθ_l dA / r²).
  const Occluders none = MakeOccluders({});
  const render::Light light = DownRect();
  auto frame = render::MakeAreaLightFrame(light);
  ASSERT_TRUE(frame.ok());
  const Vec3 p(0.4, 0.3, 0);
  const Vec3 n = Vec3(0.2, 0.1, 1).normalized();
  const Vec3 rs[] = {Vec3(0.3, 0.2, 1).normalized(), Vec3(1, 0.1, 0.25).normalized(), Vec3(-0.2, 1, 0.05).normalized()};
  render::ClipScratch s(0);
  std::vector<render::EdgeRay> vis, spec;
  std::vector<double> work;
  Vec3 foot;
  render::ShadePoint q;
  q.p = p;
  q.n = n;
  render::VisibleArea(*frame, none.geom, none.all, q, s, vis, foot);
  const std::vector<Vec3> rect = light.vertices;
  for (const Vec3& r : rs)
    for (int e : {0, 1, 2, 5, 40, 200}) {
      render::ClipRegionToHemisphere(vis, r, foot, spec);
      const double got = render::PhongCosine(spec, r, n, e, foot, work);
      auto c1 = refq::ClipConvex(rect, [&](const Vec3& x) { return n.dot(x - p); });
      auto c2 = refq::ClipConvex(c1, [&](const Vec3& x) { return r.dot(x - p); });
      const double ref = c2.size() < 3 ? 0 : refq::ConvexIntegral([&](const Vec3& l) {
        const Vec3 w = l - p;
        const double d = w.norm();
        return std::pow(r.dot(w) / d, e) * (n.dot(w) / d) * (-Vec3(0, 0, -1).dot(w) / d) / (d * d);
      }, c2, 60);
      EXPECT_NEAR(got, ref, 1e-11 * (1 + std::fabs(ref))) << "R " << r.transpose() << " n " << e;
    }
}

double SegmentRef(const Vec3& p, const Vec3& n, const Vec3& a, const Vec3& u, double t0, double t1,
                  const std::function<double(const Vec3&)>& extra) {
  // Gauss on [t0, t1] split where N·ω changes sign; integrand extra(ω) (N·ω)⁺ / r².
  auto f = [&](double t) {
    const Vec3 w = a + t * u - p;
    const double r = w.norm();
    const double c = n.dot(w) / r;
    return c > 0 ? extra(w / r) * c / (r * r) : 0.0;
  };
  std::vector<double> b{t0, t1};
  const double den = n.dot(u);
  if (den != 0) {
    const double tz = -n.dot(a - p) / den;
    if (tz > t0 && tz < t1) b.insert(b.begin() + 1, tz);
  }
  double s = 0;
  for (size_t k = 0; k + 1 < b.size(); ++k) s += refq::Adaptive(f, b[k], b[k + 1], 1e-15);
  return s;
}

TEST(LinearLight, DiffuseClosedFormAndOccluder) {
  // Unoccluded: ∫ (N·ω)/r² dt against the antiderivative in τ = t − t* (a different closed form:
  // (N·w) τ / (h² √(h² + τ²)) − (N·û) / √(h² + τ²)) and adaptive quadrature. Occluded by a
  // horizontal rectangle halfway up: the blocked interval is known exactly. Tolerance 1e-13.
  const Vec3 a(-1, 0.2, 4), b(3, 0.2, 4);
  const Vec3 u = (b - a).normalized();
  const double len = (b - a).norm();
  const Vec3 ps[] = {{0, 0.2, 0}, {0.7, -1.1, 0.3}, {4.5, 2.0, -1}};
  const Vec3 ns[] = {{0, 0, 1}, {0.5, 0.3, 0.8}};
  for (const Vec3& p : ps)
    for (const Vec3& n0 : ns) {
      const Vec3 n = n0.normalized();
      const double got = render::SegmentCosine(p, a, u, 0, len, n);
      const double ts = (p - a).dot(u);
      const Vec3 w = a + ts * u - p;
      const double hh = w.norm();
      auto prim = [&](double t) {
        const double tau = t - ts;
        return n.dot(w) * tau / (hh * hh * std::sqrt(hh * hh + tau * tau)) - n.dot(u) / std::sqrt(hh * hh + tau * tau);
      };
      // The closed form needs the whole segment above p's horizon (N·ω ≥ 0 along it).
      const bool above = n.dot(a - p) >= 0 && n.dot(b - p) >= 0;
      if (above) {
        EXPECT_NEAR(got, prim(len) - prim(0), 1e-13 * (1 + std::fabs(got)));
      }
      EXPECT_NEAR(got, SegmentRef(p, n, a, u, 0, len, [](const Vec3&) { return 1.0; }), 1e-12);
    }
  // Occluder: rectangle x ∈ [0.5, 1.2] at z = 2 (all y), p at (0, 0.2, 0): from p the cut is x ∈
  // [0.5, 1.2] at half height, so x ∈ [1.0, 2.4] of the light is hidden, i.e. t ∈ [2.0, 3.4].
  const Occluders occ = MakeOccluders({TriMesh({{0.5, -5, 2}, {1.2, -5, 2}, {1.2, 5, 2}, {0.5, -5, 2}, {1.2, 5, 2}, {0.5, 5, 2}})});
  render::Light l;
  l.type = render::LightType::kLinear;
  l.a = a;
  l.b = b;
  auto f = render::MakeLinearLightFrame(l);
  ASSERT_TRUE(f.ok());
  render::ClipScratch s(occ.geom.size());
  std::vector<std::array<double, 2>> vis;
  render::ShadePoint q;
  q.p = Vec3(0, 0.2, 0);
  q.n = Vec3(0, 0, 1);
  render::VisibleSegment(*f, occ.geom, occ.all, q, s, vis);
  ASSERT_EQ(vis.size(), 2u);
  EXPECT_NEAR(vis[0][0], 0, 1e-15);
  EXPECT_NEAR(vis[0][1], 2.0, 1e-14);
  EXPECT_NEAR(vis[1][0], 3.4, 1e-14);
  EXPECT_NEAR(vis[1][1], len, 1e-15);
  double e = 0;
  for (const auto& iv : vis) e += render::SegmentCosine(q.p, a, u, iv[0], iv[1], q.n);
  const double ref = SegmentRef(q.p, q.n, a, u, 0, 2.0, [](const Vec3&) { return 1.0; }) +
                     SegmentRef(q.p, q.n, a, u, 3.4, len, [](const Vec3&) { return 1.0; });
  EXPECT_NEAR(e, ref, 1e-13);
}

TEST(LinearLight, PenumbraMatchesBruteForce) {
  // Overlapping occluders, one crossing p's plane, and a closed box under a tilted tube: the
  // visible set along the tube from ray casts (scan + bisection), integrated by Gauss. 1e-10.
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.5, Vec3(0.2, 0.3, 1).normalized()).toRotationMatrix();
  const std::vector<gbuf::Mesh> meshes = {TriMesh({{0.2, -0.4, 2}, {1.4, 0.3, 2.1}, {0.6, 1.2, 1.9}}),
                                          TriMesh({{0.8, -0.6, 2.6}, {1.8, 0.9, 2.4}, {0.5, 0.9, 2.5}}),
                                          TriMesh({{2.2, -1.0, -1}, {2.2, 1.5, -1}, {2.3, 0.2, 3.0}}),
                                          Box({-0.2, -0.25, -0.2}, {0.2, 0.25, 0.2}, rot, {-0.3, 0.1, 2.2})};
  const Occluders occ = MakeOccluders(meshes);
  render::Light l;
  l.type = render::LightType::kLinear;
  l.a = Vec3(-1.5, 0.1, 4.2);
  l.b = Vec3(3.5, 0.6, 3.8);
  auto f = render::MakeLinearLightFrame(l);
  ASSERT_TRUE(f.ok());
  const Vec3 u = f->u;
  render::ClipScratch s(occ.geom.size());
  std::vector<std::array<double, 2>> vis;
  int checked = 0;
  for (int k = 0; k < 40; ++k) {
    render::ShadePoint q;
    q.p = Vec3(-1.0 + 4.0 * (k + 0.5) / 40, 0.3 - 0.4 * k / 40, 0.05 * std::sin(k));
    q.n = Vec3(0.1 * std::cos(k), 0.15, 1).normalized();
    render::VisibleSegment(*f, occ.geom, occ.all, q, s, vis);
    double got = 0;
    for (const auto& iv : vis) got += render::SegmentCosine(q.p, l.a, u, iv[0], iv[1], q.n);
    const double full = render::SegmentCosine(q.p, l.a, u, 0, f->length, q.n);
    if (!(got > 0.02 * full && got < 0.98 * full)) continue;
    ++checked;
    // Reference: the tube cut wherever the ray crosses an occluder edge's plane through p; each
    // piece visible or hidden by one ray cast at its middle, visible pieces by quadrature.
    std::vector<double> pts{0, f->length};
    refq::EdgePlaneCrossings(occ.tris, q.p, l.a, u, pts);
    std::sort(pts.begin(), pts.end());
    double ref = 0;
    for (size_t i = 0; i + 1 < pts.size(); ++i) {
      const double t0 = std::max(0.0, pts[i]), t1 = std::min(f->length, pts[i + 1]);
      if (!(t1 > t0) || !refq::Visible(occ.tris, q.p, l.a + 0.5 * (t0 + t1) * u)) continue;
      ref += SegmentRef(q.p, q.n, l.a, u, t0, t1, [](const Vec3&) { return 1.0; });
    }
    EXPECT_NEAR(got, ref, 1e-10) << "point " << k;
  }
  EXPECT_GE(checked, 8);
}

TEST(LinearLight, PhongMatchesQuadrature) {
  const Vec3 a(-1, 0.2, 4), b(3, 0.2, 4);
  const Vec3 u = (b - a).normalized();
  const double len = (b - a).norm();
  const Vec3 p(0.4, -0.5, 0);
  const Vec3 n = Vec3(0.1, 0.2, 1).normalized();
  for (const Vec3& r0 : {Vec3(0.2, 0.1, 1), Vec3(1, 0.3, 0.2), Vec3(-1, 0.5, 0.1)})
    for (int e : {0, 1, 3, 30, 300}) {
      const Vec3 r = r0.normalized();
      const double got = render::SegmentPhongCosine(p, a, u, 0, len, r, n, e);
      const double ref = SegmentRef(p, n, a, u, 0, len, [&](const Vec3& w) {
        const double c = r.dot(w);
        return c > 0 ? std::pow(c, e) : (e == 0 ? 1.0 : 0.0);
      });
      EXPECT_NEAR(got, ref, 1e-11 * (1 + std::fabs(ref))) << r.transpose() << " n " << e;
    }
}

TEST(AreaLight, BadPolygonsAreRefused) {
  EXPECT_FALSE(render::MakeAreaLightFrame(AreaLight({{0, 0, 0}, {1, 0, 0}})).ok());
  EXPECT_FALSE(render::MakeAreaLightFrame(AreaLight({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}})).ok());          // zero area
  EXPECT_FALSE(render::MakeAreaLightFrame(AreaLight({{0, 0, 0}, {1, 0, 0}, {1, 1, 0.1}, {0, 1, 0}})).ok());  // warped
  EXPECT_FALSE(render::MakeAreaLightFrame(AreaLight({{0, 0, 0}, {1, 1, 0}, {1, 0, 0}, {0, 1, 0}})).ok());    // bow tie
  EXPECT_TRUE(render::MakeAreaLightFrame(AreaLight({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}})).ok());
}

}  // namespace

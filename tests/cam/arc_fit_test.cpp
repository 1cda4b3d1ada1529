// Arc fitting against analytic circles and brute force. Every emitted move is sampled densely
// (arcs through toolpath::ArcPointsN, i.e. by the toolpath's own arc geometry, not the fitter's) and
// compared with the chain's polyline: one-sided planes at the same position along the pass
// (−1e-9 ≤ arc − chain ≤ tol + 1e-9 mm, the fitter's stated rounding slack), XY by distance both
// ways. Chains are built with fixed seeds.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include "cam/arc_fit.h"
#include "postproc/gcode_writer.h"

// cam_tests does not get the rs274 path from CMake (postproc_tests and app_tests do): look it up
// on PATH at run time instead.
#ifndef GBCAM_RS274
#define GBCAM_RS274 "rs274"
#endif
#include "../peers.h"
#include "../rs274.h"

namespace {

using toolpath::Arc;
using toolpath::Feed;
using toolpath::Move;
using toolpath::Plane;
using Chain = std::vector<Eigen::Vector3d>;
constexpr double kPi = std::numbers::pi;
constexpr double kSlack = 1e-9;  // the fitter's rounding slack (arc_fit.h)

toolpath::Point3 P(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

// (position along the pass, height) of a one-sided plane: XZ along x, YZ along y.
double Along(const toolpath::Point3& p, Plane plane) { return plane == Plane::kXZ ? p.x : p.y; }

struct Span {
  size_t from, to;  // chain indices of a move's start and end
};

// Each move must end exactly on a later chain point, the last on the chain's end.
std::vector<Span> Spans(const Chain& pts, const std::vector<Move>& moves) {
  std::vector<Span> sp;
  size_t at = 0;
  for (const Move& m : moves) {
    const toolpath::Point3 to = toolpath::EndOf(m, P(pts[at]));
    size_t k = at + 1;
    while (k < pts.size() && !(P(pts[k]) == to)) ++k;
    EXPECT_LT(k, pts.size()) << "a move does not end on a chain point";
    if (k >= pts.size()) return sp;
    sp.push_back({at, k});
    at = k;
  }
  EXPECT_EQ(at + 1, pts.size()) << "the moves stop before the chain's end";
  return sp;
}

// The chain's polyline height at position s along the pass, within a span (s is monotone there).
double ChainAt(const Chain& pts, const Span& sp, Plane plane, double s) {
  const double sign = Along(P(pts[sp.to]), plane) > Along(P(pts[sp.from]), plane) ? 1 : -1;
  size_t lo = sp.from, hi = sp.to;
  while (hi > lo + 1) {
    const size_t mid = (lo + hi) / 2;
    (sign * (Along(P(pts[mid]), plane) - s) <= 0 ? lo : hi) = mid;
  }
  const double s0 = Along(P(pts[lo]), plane), s1 = Along(P(pts[hi]), plane);
  const double t = std::clamp((s - s0) / (s1 - s0), 0.0, 1.0);
  return pts[lo].z() + t * (pts[hi].z() - pts[lo].z());
}

// Points strictly inside a move: `n` samples of an arc by its own geometry, or of a line.
std::vector<toolpath::Point3> Inside(const toolpath::Point3& from, const Move& m, int n) {
  std::vector<toolpath::Point3> out;
  if (const Arc* a = std::get_if<Arc>(&m)) {
    out = toolpath::ArcPointsN(from, *a, n);
    out.pop_back();
  } else {
    const toolpath::Point3 to = toolpath::EndOf(m, from);
    for (int k = 1; k < n; ++k) {
      const double t = static_cast<double>(k) / n;
      out.push_back({from.x + t * (to.x - from.x), from.y + t * (to.y - from.y), from.z + t * (to.z - from.z)});
    }
  }
  return out;
}

struct Check {
  double minDev = 0, maxDev = 0;
  int arcs = 0, lines = 0;  // arcs, and Feed moves that replace more than one step
};

// Every arc: radii to start and end agree, radius within the options, one turn. One-sided
// planes: every arc and merged line lies on or above the chain and at most tol above it.
// XY: every sample of an arc within tol of the chain, every replaced point within tol of the arc.
Check CheckMoves(const Chain& pts, Plane plane, const std::vector<Move>& moves, const cam::ArcFitOptions& opt,
                 int samples = 2000) {
  Check c;
  const std::vector<Span> spans = Spans(pts, moves);
  EXPECT_EQ(spans.size(), moves.size());
  for (size_t q = 0; q < spans.size(); ++q) {
    const Span& sp = spans[q];
    const toolpath::Point3 from = P(pts[sp.from]);
    const Arc* arc = std::get_if<Arc>(&moves[q]);
    if (!arc) {
      EXPECT_TRUE(std::holds_alternative<Feed>(moves[q]));
      if (sp.to == sp.from + 1) continue;
      ++c.lines;
      EXPECT_NE(plane, Plane::kXY) << "a chord in XY is never merged";
    } else {
      ++c.arcs;
      EXPECT_EQ(arc->plane, plane);
      EXPECT_EQ(arc->turns, 1);
      EXPECT_GE(static_cast<int>(sp.to - sp.from) + 1, opt.minPoints);
      const toolpath::PlaneCoords s = toolpath::ToPlane(from, plane), e = toolpath::ToPlane(arc->to, plane),
                             o = toolpath::ToPlane(arc->center, plane);
      const double r0 = std::hypot(s.u - o.u, s.v - o.v), r1 = std::hypot(e.u - o.u, e.v - o.v);
      EXPECT_NEAR(r0, r1, 1e-9);
      EXPECT_GE(r0, opt.minRadiusMm * (1 - 1e-12));
      EXPECT_LE(r0, opt.maxRadiusMm * (1 + 1e-12));
      EXPECT_LT(toolpath::ArcSweep(from, *arc), plane == Plane::kXY ? kPi + 1e-9 : kPi);
    }
    if (plane != Plane::kXY) {
      for (const toolpath::Point3& x : Inside(from, moves[q], arc ? samples : 50)) {
        const double d = x.z - ChainAt(pts, sp, plane, Along(x, plane));
        c.minDev = std::min(c.minDev, d);
        c.maxDev = std::max(c.maxDev, d);
      }
    } else {
      for (const toolpath::Point3& x : Inside(from, moves[q], samples)) {
        double best = 1e300;
        for (size_t k = sp.from; k < sp.to; ++k) {
          const Eigen::Vector2d a(pts[k].x(), pts[k].y()), b(pts[k + 1].x(), pts[k + 1].y()), p(x.x, x.y);
          const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
          best = std::min(best, (a + t * (b - a) - p).norm());
        }
        c.maxDev = std::max(c.maxDev, best);
      }
      for (size_t k = sp.from + 1; k < sp.to; ++k)
        c.maxDev = std::max(c.maxDev, std::fabs(std::hypot(pts[k].x() - arc->center.x, pts[k].y() - arc->center.y) -
                                                std::hypot(from.x - arc->center.x, from.y - arc->center.y)));
    }
  }
  EXPECT_GE(c.minDev, -kSlack) << "a move passes below the chain";
  EXPECT_LE(c.maxDev, opt.tolMm + kSlack);
  return c;
}

// A point in `plane` from its in-pass coordinates: XY (x, y) at height w; XZ (x, z) at y = w;
// YZ (y, z) at x = w.
Eigen::Vector3d InPlane(Plane plane, double s, double t, double w) {
  switch (plane) {
    case Plane::kXY: return {s, t, w};
    case Plane::kXZ: return {s, w, t};
    case Plane::kYZ: return {w, s, t};
  }
  return {};
}

// Points of a circle of radius r about (cs, ct) from angle a0 to a1, n steps, in the plane's
// (s, t) coordinates above.
Chain CirclePoints(Plane plane, double cs, double ct, double r, double a0, double a1, int n, double w = 1.25) {
  Chain c;
  for (int k = 0; k <= n; ++k) {
    const double a = a0 + (a1 - a0) * k / n;
    c.push_back(InPlane(plane, cs + r * std::cos(a), ct + r * std::sin(a), w));
  }
  return c;
}

const char* Name(Plane p) { return p == Plane::kXY ? "XY" : p == Plane::kXZ ? "XZ" : "YZ"; }

}  // namespace

// Points on a 120° arc of radius 10 mm, 0.6° apart (chord sagitta 1.37e-4 mm): one arc with the
// circle's centre and radius. Directions: XY counter-clockwise by angle. A hill along +x in XZ
// is G3: in (u, v) = (z, x), seen from +y, the path runs up v and bulges to +u, turning left.
// Along +y in YZ, (u, v) = (y, z): it bulges up while moving right, turning right (G2). Along −x
// in XZ it turns the other way.
TEST(ArcFit, CircleInEachPlaneIsOneArc) {
  struct Case {
    Plane plane;
    double a0, a1;
    bool clockwise;
  };
  for (const Case& cs :
       {Case{Plane::kXY, 0.3, 0.3 + 2 * kPi / 3, false}, Case{Plane::kXY, 2.0, 2.0 - 2 * kPi / 3, true},
        Case{Plane::kXZ, 5 * kPi / 6, kPi / 6, false}, Case{Plane::kXZ, kPi / 6, 5 * kPi / 6, true},
        Case{Plane::kYZ, 5 * kPi / 6, kPi / 6, true}, Case{Plane::kYZ, kPi / 6, 5 * kPi / 6, false}}) {
    SCOPED_TRACE(Name(cs.plane));
    const Chain pts = CirclePoints(cs.plane, 3.1, -2.7, 10, cs.a0, cs.a1, 200);
    cam::ArcFitOptions opt;
    cam::ArcFitStats st;
    const auto moves = cam::FitArcs(pts, cs.plane, 900, opt, &st);
    ASSERT_EQ(moves.size(), 1u);
    const Arc* arc = std::get_if<Arc>(&moves[0]);
    ASSERT_NE(arc, nullptr);
    EXPECT_EQ(arc->clockwise, cs.clockwise);
    EXPECT_EQ(arc->feedMmPerMin, 900);
    EXPECT_EQ(arc->to, P(pts.back()));
    const Eigen::Vector3d centre = InPlane(cs.plane, 3.1, -2.7, 1.25);
    const toolpath::PlaneCoords got = toolpath::ToPlane(arc->center, cs.plane), want = toolpath::ToPlane(P(centre), cs.plane);
    EXPECT_NEAR(got.u, want.u, 1e-7);
    EXPECT_NEAR(got.v, want.v, 1e-7);
    EXPECT_NEAR(toolpath::ArcSweep(P(pts.front()), *arc), 2 * kPi / 3, 1e-9);
    EXPECT_NEAR(toolpath::ArcLength(P(pts.front()), *arc), 10 * 2 * kPi / 3, 1e-6);
    EXPECT_EQ(st.arcs, 1);
    EXPECT_EQ(st.movesIn, 200);
    EXPECT_EQ(st.movesOut, 1);
    // The chords' sagitta 10·(1 − cos 0.3°) = 1.37e-4 mm; one-sided planes measure it vertically,
    // up to 1/cos 60° times that at the arc's ends (XY: radially, about half of it either way).
    EXPECT_LE(st.maxDeviationMm, cs.plane == Plane::kXY ? 1.38e-4 : 2.75e-4);
    CheckMoves(pts, cs.plane, moves, opt);
  }
}

// A valley (concave up) of radius 10 mm sampled every 0.1 mm along x: the circle through the
// samples runs below every chord (by up to 0.1²/(8·10) = 1.25e-4 mm), so the naive fit gouges.
// The fitted arcs must be flatter: on or above the chain at 10 000 points each.
TEST(ArcFit, ValleyInXZIsNeverBelowTheChain) {
  Chain pts;
  for (int k = 0; k <= 100; ++k) {
    const double x = -5 + 0.1 * k;
    pts.emplace_back(x, 2.0, 10 - std::sqrt(100 - x * x));
  }
  // The naive circle (through the samples: the valley itself) dips below the chord.
  const double mid = 10 - std::sqrt(100 - 0.05 * 0.05), chord = 0.5 * (pts[50].z() + pts[51].z());
  EXPECT_LT(mid - chord, -1e-4);
  cam::ArcFitOptions opt;
  cam::ArcFitStats st;
  const auto moves = cam::FitArcs(pts, Plane::kXZ, 1000, opt, &st);
  const Check c = CheckMoves(pts, Plane::kXZ, moves, opt, 10000);
  EXPECT_GE(c.arcs, 1);
  EXPECT_LT(moves.size(), 20u);  // the one-sided bound admits spans of ~8·R·tol/pitch = 4 mm
  for (const Move& m : moves)
    if (const Arc* a = std::get_if<Arc>(&m)) {
      EXPECT_TRUE(a->clockwise) << "a valley along +x in XZ turns right in (u, v) = (z, x): G2";
      EXPECT_GT(std::hypot(a->to.z - a->center.z, a->to.x - a->center.x), 10.0) << "flatter than the valley";
    }
  EXPECT_EQ(st.movesOut, static_cast<int64_t>(moves.size()));
}

// Random CL-like chains (sums of sines with steps), XZ and YZ, both directions, three
// tolerances: every arc and merged line brute-forced.
TEST(ArcFit, RandomChainsStayOnOrAboveWithinTolerance) {
  std::mt19937 rng(20261217);
  std::uniform_real_distribution<double> U(0, 1);
  int64_t in = 0, out = 0, arcs = 0;
  for (int trial = 0; trial < 36; ++trial) {
    const Plane plane = trial % 2 ? Plane::kYZ : Plane::kXZ;
    const bool reverse = (trial / 2) % 2;
    const double tol = std::array{0.002, 0.005, 0.01}[static_cast<size_t>(trial / 4) % 3];
    double a[4], f[4], ph[4];
    for (int k = 0; k < 4; ++k) {
      a[k] = 0.2 + 3 * U(rng);
      f[k] = 0.05 + 0.45 * U(rng);  // curvature a·f² up to 0.75/mm: radii from ~1.3 mm
      ph[k] = 2 * kPi * U(rng);
    }
    Chain pts;
    double lift = 0;
    for (int k = 0; k <= 600; ++k) {
      const double s = reverse ? 60 - 0.1 * k : 0.1 * k;
      double z = lift;
      for (int q = 0; q < 4; ++q) z += a[q] * std::sin(f[q] * s + ph[q]);
      if (k > 0 && U(rng) < 0.01) {  // a step: a vertical at this position
        lift += (U(rng) - 0.5) * 8;
        pts.push_back(InPlane(plane, s, z, -7.5));
        z = lift;
        for (int q = 0; q < 4; ++q) z += a[q] * std::sin(f[q] * s + ph[q]);
      }
      pts.push_back(InPlane(plane, s, z, -7.5));
    }
    cam::ArcFitOptions opt;
    opt.tolMm = tol;
    cam::ArcFitStats st;
    const auto moves = cam::FitArcs(pts, plane, 1000, opt, &st);
    SCOPED_TRACE(testing::Message() << "trial " << trial << " " << Name(plane) << " tol " << tol);
    const Check c = CheckMoves(pts, plane, moves, opt);
    EXPECT_EQ(c.arcs, st.arcs);
    EXPECT_EQ(c.lines, st.lines);
    EXPECT_LE(st.maxDeviationMm, tol + kSlack);
    in += st.movesIn;
    out += st.movesOut;
    arcs += st.arcs;
  }
  EXPECT_GT(arcs, 0);
  EXPECT_LT(out * 4, in) << "in " << in << " out " << out;  // smooth chains compress well
}

// XY: a waterline-like wavy curve and a circle, two-sided within tol.
TEST(ArcFit, XYChainsWithinToleranceBothWays) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0, 1);
  for (int trial = 0; trial < 12; ++trial) {
    Chain pts;
    if (trial == 0) {
      pts = CirclePoints(Plane::kXY, 1, 2, 6, 0, 2 * kPi, 400, -3);  // closed: ends coincide
    } else {
      const double a = 0.5 + 3 * U(rng), f = 0.1 + U(rng), ph = 2 * kPi * U(rng);
      for (int k = 0; k <= 500; ++k) {
        const double t = 0.1 * k;
        pts.emplace_back(t + 0.3 * std::sin(0.7 * t), a * std::sin(f * t + ph), -3);
      }
    }
    cam::ArcFitOptions opt;
    opt.tolMm = trial % 2 ? 0.002 : 0.005;
    cam::ArcFitStats st;
    const auto moves = cam::FitArcs(pts, Plane::kXY, 1000, opt, &st);
    SCOPED_TRACE(testing::Message() << "trial " << trial);
    const Check c = CheckMoves(pts, Plane::kXY, moves, opt);
    EXPECT_GT(c.arcs, 0);
    EXPECT_EQ(c.lines, 0);
    if (trial == 0) {
      EXPECT_LE(moves.size(), 4u) << "a full circle takes a few arcs of at most 180°";
    }
  }
}

// XY arcs need the strategy's approval: rejecting everything leaves every chain step a Feed.
TEST(ArcFit, XYAcceptRejectingEverythingGivesLines) {
  const Chain pts = CirclePoints(Plane::kXY, 0, 0, 5, 0, kPi, 100, 2);
  cam::ArcFitOptions opt;
  int calls = 0;
  opt.accept = [&](const toolpath::Point3& from, const Arc& arc) {
    ++calls;
    EXPECT_EQ(from.z, 2);
    EXPECT_EQ(arc.plane, Plane::kXY);
    return false;
  };
  cam::ArcFitStats st;
  const auto moves = cam::FitArcs(pts, Plane::kXY, 700, opt, &st);
  EXPECT_GT(calls, 0);
  ASSERT_EQ(moves.size(), pts.size() - 1);
  for (size_t k = 0; k < moves.size(); ++k) {
    const Feed* f = std::get_if<Feed>(&moves[k]);
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->to, P(pts[k + 1]));
    EXPECT_EQ(f->feedMmPerMin, 700);
  }
  EXPECT_EQ(st.arcs, 0);
  // Approving only arcs of at most 90°: the half circle takes two or more.
  opt.accept = [&](const toolpath::Point3& from, const Arc& arc) { return toolpath::ArcSweep(from, arc) <= kPi / 2 + 1e-9; };
  const auto halves = cam::FitArcs(pts, Plane::kXY, 700, opt, &st);
  EXPECT_GE(st.arcs, 2);
  CheckMoves(pts, Plane::kXY, halves, opt);
}

// The last move ends bit for bit on the chain's last point, whatever the rounding of the fit.
TEST(ArcFit, EndsExactlyOnTheLastPoint) {
  for (Plane plane : {Plane::kXY, Plane::kXZ, Plane::kYZ}) {
    Chain pts = CirclePoints(plane, std::sqrt(2.0), std::numbers::e, 7.3, 0.4 * kPi, 0.6 * kPi, 77, std::numbers::pi);
    if (plane == Plane::kXY) pts = CirclePoints(plane, std::sqrt(2.0), std::numbers::e, 7.3, 0.1, 2.9, 77, kPi);
    const auto moves = cam::FitArcs(pts, plane, 1000, {});
    ASSERT_FALSE(moves.empty());
    EXPECT_EQ(toolpath::EndOf(moves.back(), {}), P(pts.back())) << Name(plane);
    CheckMoves(pts, plane, moves, {});
  }
}

// A helix (the axis coordinate changes every step) and a chain that leaves the plane: lines.
TEST(ArcFit, HelixAndOutOfPlaneChainsGiveLines) {
  Chain helix;
  for (int k = 0; k <= 100; ++k)
    helix.emplace_back(5 * std::cos(0.05 * k), 5 * std::sin(0.05 * k), -0.01 * k);
  Chain tilted = CirclePoints(Plane::kXZ, 0, 0, 10, 0.8 * kPi, 0.2 * kPi, 100);
  for (size_t k = 0; k < tilted.size(); ++k) tilted[k].y() += 1e-6 * static_cast<double>(k);
  for (const auto& [pts, plane] : {std::pair{helix, Plane::kXY}, std::pair{tilted, Plane::kXZ}}) {
    cam::ArcFitStats st;
    const auto moves = cam::FitArcs(pts, plane, 1000, {}, &st);
    ASSERT_EQ(moves.size(), pts.size() - 1);
    for (size_t k = 0; k < moves.size(); ++k) {
      ASSERT_TRUE(std::holds_alternative<Feed>(moves[k]));
      EXPECT_EQ(std::get<Feed>(moves[k]).to, P(pts[k + 1]));
    }
    EXPECT_EQ(st.arcs, 0);
  }
  Plane plane;
  EXPECT_FALSE(cam::ChainPlane(helix, &plane));
  EXPECT_FALSE(cam::ChainPlane(tilted, &plane));
}

// Straight, a bump of radius 4 mm (not tangent), straight, a vertical step, straight again:
// lines where the chain is straight, an arc over the bump, the vertical kept as it is, and the
// moves reproduce the chain end to end.
TEST(ArcFit, MixedLinesAndArcsReproduceTheChain) {
  Chain pts;
  for (int k = 0; k <= 50; ++k) pts.emplace_back(0.1 * k, 3, 0.2 * 0.1 * k);  // slope 0.2
  const double x0 = 5, z0 = 1;
  for (int k = 1; k <= 60; ++k) {  // a hill of radius 4 over 6 mm
    const double x = x0 + 0.1 * k;
    pts.emplace_back(x, 3, z0 + std::sqrt(16 - (x - 8) * (x - 8)) - std::sqrt(16 - 9.0));
  }
  const double x1 = pts.back().x(), z1 = pts.back().z();
  for (int k = 1; k <= 40; ++k) pts.emplace_back(x1 + 0.1 * k, 3, z1);  // level
  pts.emplace_back(pts.back().x(), 3, z1 + 2.5);                        // vertical up
  const double x2 = pts.back().x();
  for (int k = 1; k <= 40; ++k) pts.emplace_back(x2 + 0.1 * k, 3, z1 + 2.5 - 0.05 * 0.1 * k);
  cam::ArcFitOptions opt;
  cam::ArcFitStats st;
  const auto moves = cam::FitArcs(pts, Plane::kXZ, 1000, opt, &st);
  const Check c = CheckMoves(pts, Plane::kXZ, moves, opt);
  EXPECT_EQ(c.arcs, 1);
  EXPECT_EQ(c.lines, 3);
  ASSERT_EQ(moves.size(), 5u);  // line, arc, line, vertical, line
  EXPECT_TRUE(std::holds_alternative<Feed>(moves[0]));
  EXPECT_TRUE(std::holds_alternative<Arc>(moves[1]));
  EXPECT_EQ(toolpath::EndOf(moves[0], {}), P(pts[50]));
  EXPECT_EQ(toolpath::EndOf(moves[1], {}), P(pts[110]));
  EXPECT_EQ(toolpath::EndOf(moves[3], {}), P(pts[151]));
  const Arc& bump = std::get<Arc>(moves[1]);
  EXPECT_NEAR(bump.center.x, 8, 1e-6);
  EXPECT_NEAR(bump.center.z, z0 - std::sqrt(7.0), 1e-6);
  // Lines off: the straight runs stay one Feed per step, the arc is the same.
  opt.mergeLines = false;
  const auto arcsOnly = cam::FitArcs(pts, Plane::kXZ, 1000, opt, &st);
  const Check c2 = CheckMoves(pts, Plane::kXZ, arcsOnly, opt);
  EXPECT_EQ(c2.arcs, 1);
  EXPECT_EQ(c2.lines, 0);
  EXPECT_EQ(arcsOnly.size(), pts.size() - 1 - 59);
}

// Radius limits and the point count: a circle the options exclude stays lines.
TEST(ArcFit, OptionsLimitTheArcs) {
  // Tolerance 1e-4 mm (the chords' sagitta is 2.5e-5): arcs of radius ≥ 0.05 follow the
  // radius-0.04 chain over a few steps, never all of it (CheckMoves holds every radius to the limit).
  const Chain small = CirclePoints(Plane::kXY, 0, 0, 0.04, 0, 0.9 * kPi, 40);
  cam::ArcFitOptions opt;
  opt.tolMm = 1e-4;
  cam::ArcFitStats st;
  CheckMoves(small, Plane::kXY, cam::FitArcs(small, Plane::kXY, 1000, opt, &st), opt);
  EXPECT_GT(st.movesOut, 3) << "radius 0.04 < minRadiusMm 0.05";
  opt.minRadiusMm = 0.01;
  CheckMoves(small, Plane::kXY, cam::FitArcs(small, Plane::kXY, 1000, opt, &st), opt);
  EXPECT_EQ(st.arcs, 1);

  // 400 steps: the chords' sagitta 50·(1 − cos 0.045°) = 1.5e-5 mm is inside the tolerance.
  const Chain big = CirclePoints(Plane::kXZ, 0, 0, 50, 0.6 * kPi, 0.4 * kPi, 400);
  opt = {};
  opt.tolMm = 1e-4;
  opt.maxRadiusMm = 20;
  // Radius-20 arcs can follow the radius-50 chain over a few steps within 1e-4 mm, never all of
  // it (CheckMoves holds every radius to the limit).
  CheckMoves(big, Plane::kXZ, cam::FitArcs(big, Plane::kXZ, 1000, opt, &st), opt);
  EXPECT_GT(st.movesOut, 10) << "radius 50 > maxRadiusMm 20";
  opt.maxRadiusMm = 100;
  cam::FitArcs(big, Plane::kXZ, 1000, opt, &st);
  EXPECT_EQ(st.arcs, 1);

  const Chain few = CirclePoints(Plane::kYZ, 0, 0, 10, 0.6 * kPi, 0.4 * kPi, 20);
  opt = {};
  opt.minPoints = 30;
  opt.mergeLines = false;  // two steps' chord (sagitta 4.9e-3 mm) would pass as a line
  EXPECT_EQ(cam::FitArcs(few, Plane::kYZ, 1000, opt, &st).size(), 20u);
  EXPECT_EQ(st.arcs, 0) << "21 points < minPoints 30";

  opt = {};
  opt.tolMm = std::nan("");
  EXPECT_EQ(cam::FitArcs(few, Plane::kYZ, 1000, opt, &st).size(), 20u) << "invalid options: lines";
  EXPECT_TRUE(cam::FitArcs({}, Plane::kXY, 1000, {}).empty());
  EXPECT_TRUE(cam::FitArcs({Eigen::Vector3d(1, 2, 3)}, Plane::kXY, 1000, {}).empty());
}

TEST(ArcFit, ChainPlanePicksTheFirstMatch) {
  Plane plane = Plane::kXY;
  EXPECT_TRUE(cam::ChainPlane({{0, 1, 0}, {1, 1, 2}, {3, 1, 1}}, &plane));
  EXPECT_EQ(plane, Plane::kXZ);
  EXPECT_TRUE(cam::ChainPlane({{4, 0, 0}, {4, 1, 2}, {4 + 1e-10, 3, 1}}, &plane));
  EXPECT_EQ(plane, Plane::kYZ);
  EXPECT_TRUE(cam::ChainPlane({{0, 0, 5}, {1, 1, 5}, {3, 2, 5}}, &plane));
  EXPECT_EQ(plane, Plane::kXY);
  EXPECT_TRUE(cam::ChainPlane({{0, 0, 5}, {1, 0, 5}}, &plane));  // a line along x: XZ first
  EXPECT_EQ(plane, Plane::kXZ);
  EXPECT_TRUE(cam::ChainPlane({{0, 0, 5}}, &plane));
  EXPECT_EQ(plane, Plane::kXZ);
  EXPECT_FALSE(cam::ChainPlane({{0, 0, 0}, {1, 1, 1}, {2, 3, 1}}, &plane));
  EXPECT_FALSE(cam::ChainPlane({{0, 0, 0}, {1, 0, std::nan("")}}, &plane));
}

// End to end: fitted arcs in all three planes, posted for LinuxCNC, are accepted by its own
// interpreter, and it reads back as many arcs as the posted path has.
TEST(ArcFit, Rs274AcceptsAProgramOfFittedArcs) {
  GBCAM_NEED_PEER(std::system("command -v " GBCAM_RS274 " >/dev/null 2>&1") == 0, "rs274 (Debian linuxcnc-uspace)");
  std::vector<std::pair<Chain, Plane>> chains;
  for (Plane plane : {Plane::kXZ, Plane::kYZ}) {
    Chain c;
    for (int k = 0; k <= 400; ++k) {
      const double s = 0.1 * k;
      c.push_back(
          InPlane(plane, s, 5 + 2 * std::sin(0.3 * s) + 0.7 * std::sin(1.1 * s + 1), plane == Plane::kXZ ? 3 : 50));
    }
    chains.emplace_back(c, plane);
  }
  chains.emplace_back(CirclePoints(Plane::kXY, 20, 20, 8, 0, 1.9 * kPi, 300, 4), Plane::kXY);
  toolpath::Toolpath tp(toolpath::Point3{0, 0, 30});
  tp.Add(toolpath::ToolChange{1, "6 mm ball"});
  tp.Add(toolpath::Rapid{{0, 0, 30}, toolpath::kAxisZ});
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kCw, 12000});
  int64_t fitted = 0;
  for (const auto& [pts, plane] : chains) {
    tp.Add(toolpath::Rapid{{pts[0].x(), pts[0].y(), 30}});
    tp.Add(toolpath::Feed{P(pts[0]), 300});
    cam::ArcFitStats st;
    for (const Move& m : cam::FitArcs(pts, plane, 1200, {}, &st)) tp.Add(m);
    fitted += st.arcs;
    tp.Add(toolpath::Rapid{{pts.back().x(), pts.back().y(), 30}});
  }
  tp.Add(toolpath::Spindle{toolpath::SpindleDir::kOff, 0});
  ASSERT_GT(fitted, 3);
  auto prog = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"));
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  int64_t posted = 0;
  for (const Move& m : prog->said.path.moves()) posted += std::holds_alternative<Arc>(m);
  EXPECT_GT(posted, 3);
  const std::string path = (std::filesystem::temp_directory_path() / "arcfit-rs274.ngc").string();
  std::ofstream(path) << prog->Text();
  const rs274::Run run = rs274::Execute(path);
  EXPECT_EQ(run.rc, 0) << run.errors;
  EXPECT_EQ(run.errors, "");
  int64_t read = 0;
  for (const Move& m : run.motions.moves()) read += std::holds_alternative<Arc>(m);
  EXPECT_EQ(read, posted);
}

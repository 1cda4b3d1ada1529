// The cross scan buffer (issue 22) against an independent exact-coverage reference: per-pixel
// polygon booleans on scaled integers (coverage_reference.h, Clipper 1). Hard cases: fans and
// stars with shared edges, near-axis edges, slivers under 0.1 px, T-junctions, interpenetrating
// triangles, a random soup; re-sampling at 8× and seams.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <numbers>
#include <random>

#include "coverage_reference.h"
#include "render/cross_scan.h"

namespace {

using render::Vec2;
constexpr double kPi = std::numbers::pi;

// A scene under construction: triangles of their own vertices, or sharing indexed vertices.
struct Builder {
  render::XsScene s;
  int Vertex(double x, double y) {
    s.vertices.push_back({x, y});
    return static_cast<int>(s.vertices.size()) - 1;
  }
  void Tri(int a, int b, int c, double da, double db, double dc) {
    s.triangles.push_back({a, b, c});
    s.depth.push_back({da, db, dc});
  }
  void Tri(Vec2 a, Vec2 b, Vec2 c, double da, double db, double dc) {
    const int i = Vertex(a.x, a.y), j = Vertex(b.x, b.y), k = Vertex(c.x, c.y);
    Tri(i, j, k, da, db, dc);
  }
  std::vector<covref::Tri2> Reference() const {
    std::vector<covref::Tri2> r;
    for (size_t t = 0; t < s.triangles.size(); ++t) {
      covref::Tri2 q;
      for (int k = 0; k < 3; ++k) {
        const Vec2& v = s.vertices[static_cast<size_t>(s.triangles[t][k])];
        q.v[static_cast<size_t>(k)] = {v.x, v.y};
      }
      q.depth = s.depth[t];
      r.push_back(q);
    }
    return r;
  }
};

// A colour per triangle (fixed hash), so a wrong area shows in a pixel's value.
double Colour(int t, int ch) {
  uint64_t h = static_cast<uint64_t>(t) * 0x9e3779b97f4a7c15ull + static_cast<uint64_t>(ch) * 0xbf58476d1ce4e5b9ull;
  h ^= h >> 31;
  h *= 0x94d049bb133111ebull;
  h ^= h >> 29;
  return static_cast<double>(h >> 11) * 0x1p-53;
}

struct Errors {
  double area = 0;   // max over (pixel, triangle) of |area − reference|
  double value = 0;  // max over pixels and channels of |Σ area · colour − reference|
  double coverage = 0;
  int64_t fragments = 0;
};

// Compares every pixel of the buffer with the reference.
Errors Compare(const render::XsScene& scene, const render::CrossScanBuffer& b, const std::vector<covref::Tri2>& ref) {
  Errors e;
  const auto cand = covref::BucketByPixel(ref, scene.width, scene.height);
  for (int y = 0; y < scene.height; ++y)
    for (int x = 0; x < scene.width; ++x) {
      const auto want = covref::PixelAreas(ref, cand[static_cast<size_t>(y) * scene.width + x], x, y);
      std::vector<double> got(ref.size(), 0.0);
      const size_t i = b.PixelIndex(x, y);
      double cov = 0, covRef = 0;
      for (int64_t f = b.pixelStart[i]; f < b.pixelStart[i + 1]; ++f) {
        const render::XsFragment& fr = b.fragments[static_cast<size_t>(f)];
        got[static_cast<size_t>(fr.triangle)] += fr.area;
        cov += fr.area;
        ++e.fragments;
      }
      std::vector<double> wantAll(ref.size(), 0.0);
      for (const auto& [t, a] : want) {
        wantAll[static_cast<size_t>(t)] = a;
        covRef += a;
      }
      double val[3] = {0, 0, 0};
      for (size_t t = 0; t < ref.size(); ++t) {
        if (got[t] == 0 && wantAll[t] == 0) continue;
        e.area = std::max(e.area, std::fabs(got[t] - wantAll[t]));
        for (int ch = 0; ch < 3; ++ch) val[ch] += (got[t] - wantAll[t]) * Colour(static_cast<int>(t), ch);
      }
      for (double v : val) e.value = std::max(e.value, std::fabs(v));
      if (std::fabs(cov - covRef) > 1e-6 && e.coverage <= 1e-6) {
        std::printf("pixel %d %d: coverage %.9g, reference %.9g\n", x, y, cov, covRef);
        for (size_t t = 0; t < ref.size(); ++t)
          if (got[t] != 0 || wantAll[t] != 0) std::printf("  tri %zu: %.9g vs %.9g\n", t, got[t], wantAll[t]);
      }
      e.coverage = std::max(e.coverage, std::fabs(cov - covRef));
    }
  return e;
}

// The acceptance bound (issue 22): max per-pixel error under 1e-6 with constant colours.
// Measured errors are ~1e-13: the reference's own integer rounding (2^-41 px per vertex).
constexpr double kTol = 1e-6;

// The fragments-only scan (XsOptions::pieces = false, kept in the buffer or handed to onPixel)
// sums each fragment's area and first moments in closed form, the full scan from its pieces'
// polygons: the same fragments, areas and moments to rounding. Tolerances: 1e-12 px² for the
// area and 1e-12 px³ for the moments about the pixel's corner (each side is within a few ulps
// of window coordinates ≤ 1e3 px per piece: 8·2^-53·1e3 ≈ 1e-12 over a pixel).
void ExpectFragmentsOnlyAgree(const char* what, const render::XsScene& scene, const render::CrossScanBuffer& full) {
  render::XsOptions o;
  o.pieces = false;
  const render::CrossScanBuffer kept = render::CrossScan(scene, o);
  std::vector<std::vector<render::XsFragment>> streamed(static_cast<size_t>(scene.width) * scene.height);
  std::mutex m;
  o.onPixel = [&](int x, int y, const render::XsFragment* f, int n) {
    std::lock_guard<std::mutex> lock(m);
    streamed[static_cast<size_t>(y) * scene.width + x].assign(f, f + n);
  };
  const render::CrossScanBuffer none = render::CrossScan(scene, o);
  EXPECT_TRUE(none.fragments.empty()) << what;
  EXPECT_TRUE(kept.points.empty() && kept.pieces.empty()) << what;
  double worstArea = 0, worstMoment = 0;
  int64_t mismatched = 0;
  for (int y = 0; y < scene.height; ++y)
    for (int x = 0; x < scene.width; ++x) {
      const size_t i = full.PixelIndex(x, y);
      const auto& str = streamed[static_cast<size_t>(y) * scene.width + x];
      const int64_t n = full.pixelStart[i + 1] - full.pixelStart[i];
      if (kept.pixelStart[i + 1] - kept.pixelStart[i] != n || static_cast<int64_t>(str.size()) != n) {
        ++mismatched;
        continue;
      }
      for (int64_t k = 0; k < n; ++k) {
        const render::XsFragment& a = full.fragments[static_cast<size_t>(full.pixelStart[i] + k)];
        for (const render::XsFragment* b : {&kept.fragments[static_cast<size_t>(kept.pixelStart[i] + k)], &str[static_cast<size_t>(k)]}) {
          if (b->triangle != a.triangle) ++mismatched;
          worstArea = std::max(worstArea, std::fabs(b->area - a.area));
          worstMoment = std::max({worstMoment, std::fabs(b->area * (b->centroid.x - x) - a.area * (a.centroid.x - x)),
                                  std::fabs(b->area * (b->centroid.y - y) - a.area * (a.centroid.y - y))});
        }
      }
    }
  std::printf("[%s] fragments only: %zu fragments, max area difference %.3g, moment %.3g\n", what, kept.fragments.size(),
              worstArea, worstMoment);
  EXPECT_EQ(mismatched, 0) << what;
  EXPECT_LT(worstArea, 1e-12) << what;
  EXPECT_LT(worstMoment, 1e-12) << what;
}

void ExpectExact(const char* what, const Builder& bld, double tol = kTol) {
  render::XsStats st;
  const render::CrossScanBuffer b = render::CrossScan(bld.s, {}, &st);
  ExpectFragmentsOnlyAgree(what, bld.s, b);
  const Errors e = Compare(bld.s, b, bld.Reference());
  EXPECT_LT(e.area, tol) << what;
  EXPECT_LT(e.value, tol) << what;
  EXPECT_LT(e.coverage, tol) << what;
  std::printf("[%s] %zu triangles, %lld cells (%lld shared), %lld crossings, %lld splits, %lld pieces: "
              "max area error %.3g, value %.3g, coverage %.3g\n",
              what, bld.s.triangles.size(), static_cast<long long>(st.cells), static_cast<long long>(st.sharedCells),
              static_cast<long long>(st.crossings), static_cast<long long>(st.splits), static_cast<long long>(st.pieces),
              e.area, e.value, e.coverage);
}

// A background of two triangles far behind everything (depth −100), covering the window.
void Background(Builder& b, int w, int h) {
  b.s.width = w;
  b.s.height = h;
  const int a = b.Vertex(-0.5, -0.5), c = b.Vertex(w + 0.5, -0.5), d = b.Vertex(w + 0.5, h + 0.5), e = b.Vertex(-0.5, h + 0.5);
  b.Tri(a, c, d, 0.01, 0.02, -100);
  b.Tri(a, d, e, 0.01, 0.02, -100);
}

TEST(CrossScan, FanWithSharedEdgesAroundAnOffGridCentre) {
  Builder b;
  Background(b, 12, 10);
  const int centre = b.Vertex(5.3, 4.7);
  const int n = 97;
  std::vector<int> rim;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * (i + 0.5 + jitter(rng)) / n;
    rim.push_back(b.Vertex(5.3 + 4.1 * std::cos(a), 4.7 + 4.1 * std::sin(a)));
  }
  for (int i = 0; i < n; ++i) b.Tri(centre, rim[static_cast<size_t>(i)], rim[static_cast<size_t>((i + 1) % n)], 0.01 * i, -0.02, 1);
  ExpectExact("fan", b);
}

TEST(CrossScan, OverlappingStarsWithSharedEdges) {
  // Two seven-pointed stars (non-convex), each a fan of 14 triangles from its centre, the second
  // rotated, offset and tilted so it lies in front on one side and behind on the other.
  Builder b;
  Background(b, 14, 14);
  for (int s = 0; s < 2; ++s) {
    const double cx = 6.6 + 0.9 * s, cy = 7.1 - 0.4 * s, rot = 0.37 * s;
    const int c = b.Vertex(cx, cy);
    std::vector<int> ring;
    for (int i = 0; i < 14; ++i) {
      const double r = (i % 2 == 0) ? 5.7 : 2.2, a = rot + 2 * kPi * i / 14;
      ring.push_back(b.Vertex(cx + r * std::cos(a), cy + r * std::sin(a)));
    }
    for (int i = 0; i < 14; ++i) b.Tri(c, ring[static_cast<size_t>(i)], ring[static_cast<size_t>((i + 1) % 14)], s ? 0.3 : 0.0, s ? -0.1 : 0.05, s ? -1.5 : 0.0);
  }
  ExpectExact("stars", b);
}

TEST(CrossScan, NearAxisEdgesAndEdgesOnPixelLines) {
  Builder b;
  Background(b, 10, 10);
  // Edges exactly on pixel lines, through pixel corners, and within 1e-12 of horizontal/vertical.
  b.Tri({1, 1}, {7, 1}, {1, 6}, 0, 0, 1);
  b.Tri({7, 1}, {7, 6}, {1, 6}, 0, 0, 0.5);
  b.Tri({2.5, 7.25}, {9.5, 7.25 + 1e-12}, {2.5, 8.75}, 0, 0, 2);
  b.Tri({8.25, 0.5}, {8.25 + 1e-12, 9.5}, {9.75, 4}, 0, 0, 2);
  b.Tri({0.5, 9.0}, {6.0, 9.0 - 3e-13}, {3.3, 9.9}, 0, 0, 2);
  b.Tri({3, 3}, {5, 3}, {5, 5}, 0.1, 0.1, 3);  // vertices on pixel corners, a diagonal through them
  ExpectExact("near-axis", b);
}

TEST(CrossScan, SliversUnderATenthOfAPixel) {
  Builder b;
  Background(b, 12, 8);
  // Long triangles 1e-1 .. 1e-12 px wide, across many pixels and crossing each other.
  const double widths[] = {0.09, 1e-3, 1e-7, 1e-12};
  for (int i = 0; i < 4; ++i) {
    const double y = 1.3 + 1.7 * i;
    b.Tri({0.2, y}, {11.7, y + 0.9}, {11.7, y + 0.9 + widths[i]}, 0, 0, 1 + i);
    b.Tri({1.1 + 2.6 * i, 0.1}, {1.6 + 2.6 * i + widths[i], 7.9}, {1.6 + 2.6 * i, 7.9}, 0.01, 0, 0.5);
  }
  // A fan of slivers sharing edges: 40 triangles in a 0.05 px wide wedge.
  const int c = b.Vertex(6.05, 4.02);
  std::vector<int> rim;
  for (int i = 0; i <= 40; ++i) rim.push_back(b.Vertex(11.9, 4.0 + 0.05 * i / 40));
  for (int i = 0; i < 40; ++i) b.Tri(c, rim[static_cast<size_t>(i)], rim[static_cast<size_t>(i + 1)], 0, 0, 6);
  ExpectExact("slivers", b);
}

TEST(CrossScan, TJunctions) {
  Builder b;
  Background(b, 10, 8);
  // A's edge (1, 1)–(9, 5) carries vertex V = (5, 3) of B and C, exactly on it.
  b.Tri({1, 1}, {9, 5}, {9, 1}, 0, 0, 1);
  const int p = b.Vertex(1, 1), v = b.Vertex(5, 3), q = b.Vertex(9, 5), w = b.Vertex(3, 7);
  b.Tri(p, w, v, 0, 0, 1);
  b.Tri(v, w, q, 0, 0, 1);
  // A second T: a vertex exactly on the midpoint of a slanted shared edge, off the pixel grid.
  b.Tri({0.3, 7.7}, {4.7, 5.1}, {0.3, 5.1}, 0, 0, 1);
  b.Tri({0.3, 7.7}, {2.5, 6.4}, {4.9, 7.9}, 0, 0, 1);
  b.Tri({2.5, 6.4}, {4.7, 5.1}, {4.9, 7.9}, 0, 0, 1);
  ExpectExact("T-junctions", b);
}

TEST(CrossScan, InterpenetratingTriangles) {
  Builder b;
  Background(b, 12, 12);
  // Two triangles crossing in depth along a line through the middle of several pixels.
  b.Tri({1, 1}, {10, 2}, {4, 10}, 0.2, 0.0, -1.0);
  b.Tri({2, 9}, {11, 8}, {6, 0.5}, -0.2, 0.05, 0.7);
  // The classic cyclic overlap: three bars, each in front of the next.
  for (int i = 0; i < 3; ++i) {
    const double a = 2 * kPi * i / 3;
    const Vec2 c{8.5, 8.5};
    const Vec2 d{std::cos(a), std::sin(a)}, n{-std::sin(a), std::cos(a)};
    const Vec2 p0{c.x - 3 * d.x - 0.6 * n.x, c.y - 3 * d.y - 0.6 * n.y};
    const Vec2 p1{c.x + 3 * d.x, c.y + 3 * d.y};
    const Vec2 p2{c.x - 3 * d.x + 0.6 * n.x, c.y - 3 * d.y + 0.6 * n.y};
    // Depth rises along the bar: its tip is in front of the next bar's base.
    b.Tri(p0, p1, p2, 0.5 * d.x, 0.5 * d.y, 2 - 0.5 * (d.x * c.x + d.y * c.y));
  }
  ExpectExact("interpenetrating", b);
}

TEST(CrossScan, RandomSoupWithCrossingsAndInterpenetration) {
  Builder b;
  b.s.width = b.s.height = 16;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 17), d(-1, 1);
  for (int i = 0; i < 300; ++i) {
    const Vec2 p{u(rng), u(rng)};
    std::uniform_real_distribution<double> o(-3, 3);
    b.Tri(p, {p.x + o(rng), p.y + o(rng)}, {p.x + o(rng), p.y + o(rng)}, 0.3 * d(rng), 0.3 * d(rng), d(rng) * 3);
  }
  ExpectExact("soup", b);
}

TEST(CrossScan, AbuttingTrianglesOfOneColourLeaveNoSeam) {
  // A triangulated square [2, 18] × [2, 14] (a fan, a strip and slivers, all sharing edges) in
  // front of nothing: every pixel inside the square is covered exactly once, so its coverage is
  // 1 to rounding (the float image shows 1 exactly); outside, the reference.
  Builder b;
  b.s.width = 20;
  b.s.height = 16;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  const int nx = 9, ny = 7;
  std::vector<int> id(static_cast<size_t>((nx + 1) * (ny + 1)));
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      double x = 2 + 16.0 * i / nx, y = 2 + 12.0 * j / ny;
      if (i > 0 && i < nx && j > 0 && j < ny) {
        x += 0.8 * (u(rng) - 0.5);
        y += 0.8 * (u(rng) - 0.5);
      }
      id[static_cast<size_t>(j * (nx + 1) + i)] = b.Vertex(x, y);
    }
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int a = id[static_cast<size_t>(j * (nx + 1) + i)], c = id[static_cast<size_t>(j * (nx + 1) + i + 1)];
      const int d = id[static_cast<size_t>((j + 1) * (nx + 1) + i + 1)], e = id[static_cast<size_t>((j + 1) * (nx + 1) + i)];
      b.Tri(a, c, d, 0, 0, 1);
      b.Tri(a, d, e, 0, 0, 1);
    }
  const render::CrossScanBuffer buf = render::CrossScan(b.s);
  double worst = 0;
  for (int y = 2; y < 14; ++y)
    for (int x = 2; x < 18; ++x) {
      worst = std::max(worst, std::fabs(buf.Coverage(x, y) - 1));
      EXPECT_EQ(static_cast<float>(buf.Coverage(x, y)), 1.0f) << x << " " << y;
    }
  // Rounding only: a few ulps of the pixel coordinates (< 20) per piece.
  EXPECT_LT(worst, 1e-13);
  std::printf("[seam] inside the square, max |coverage - 1| = %.3g\n", worst);
  ExpectExact("seam", b);
}

TEST(CrossScan, ResampledAtEightTimesIsExactCoverageThere) {
  Builder b;
  Background(b, 8, 8);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 8.5), d(-1, 1);
  for (int i = 0; i < 25; ++i) {
    const Vec2 p{u(rng), u(rng)};
    b.Tri(p, {u(rng), u(rng)}, {u(rng), u(rng)}, 0.2 * d(rng), 0.2 * d(rng), d(rng));
  }
  const render::CrossScanBuffer coarse = render::CrossScan(b.s);
  // The whole frame at 8x (64 x 64) and a crop: 3 x 2 source pixels from (2.5, 4) at 8x.
  const render::CrossScanBuffer fine = render::Resample(coarse, 8, {0, 0}, 64, 64);
  Builder fb;
  fb.s = b.s;
  fb.s.width = fb.s.height = 64;
  for (Vec2& v : fb.s.vertices) v = {8 * v.x, 8 * v.y};
  for (auto& dp : fb.s.depth) dp = {dp[0] / 8, dp[1] / 8, dp[2]};
  const Errors e = Compare(fb.s, fine, fb.Reference());
  EXPECT_LT(e.area, kTol);
  EXPECT_LT(e.value, kTol);
  std::printf("[resample 8x] %lld fragments, max area error %.3g, value %.3g\n", static_cast<long long>(e.fragments), e.area, e.value);
  const render::CrossScanBuffer crop = render::Resample(coarse, 8, {2.5, 4}, 24, 16);
  Builder cb;
  cb.s = b.s;
  cb.s.width = 24;
  cb.s.height = 16;
  for (Vec2& v : cb.s.vertices) v = {8 * (v.x - 2.5), 8 * (v.y - 4)};
  for (auto& dp : cb.s.depth) dp = {dp[0] / 8, dp[1] / 8, dp[2] + dp[0] * 2.5 + dp[1] * 4};
  const Errors ec = Compare(cb.s, crop, cb.Reference());
  EXPECT_LT(ec.area, kTol);
  std::printf("[resample crop] max area error %.3g\n", ec.area);
}

}  // namespace

// One-sided simplification and certified pass sampling.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../test_meshes.h"
#include "cam/pass_sampling.h"
#include "independent_reference.h"
#include "gbuf/rasterize.h"

TEST(SimplifyOneSided, EveryDroppedPointIsUnderItsChordWithinTolerance) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<double> s, z;
    double zz = 0;
    for (int k = 0; k < 400; ++k) {
      s.push_back(0.1 * k);
      zz += 0.01 * n(rng) + (trial % 3 == 0 ? 0.002 : 0);
      z.push_back(trial % 2 ? std::sin(0.02 * k) : zz);
    }
    const double tol = 0.005;
    const auto keep = cam::SimplifyOneSided(s, z, tol);
    ASSERT_GE(keep.size(), 2u);
    EXPECT_EQ(keep.front(), 0u);
    EXPECT_EQ(keep.back(), s.size() - 1);
    for (size_t a = 0; a + 1 < keep.size(); ++a) {
      const size_t i = keep[a], j = keep[a + 1];
      ASSERT_LT(i, j);
      for (size_t k = i + 1; k < j; ++k) {
        const double chord = z[i] + (z[j] - z[i]) * (s[k] - s[i]) / (s[j] - s[i]);
        EXPECT_GE(chord, z[k] - 1e-9) << "chord below a dropped sample: a gouge";
        EXPECT_LE(chord, z[k] + tol + 1e-9) << "chord too far above a dropped sample";
      }
    }
  }
}

TEST(SimplifyOneSided, LinesCollapseAndVerticalsStay) {
  std::vector<double> s, z;
  for (int k = 0; k <= 100; ++k) {
    s.push_back(k);
    z.push_back(0.5 * k);
  }
  EXPECT_EQ(cam::SimplifyOneSided(s, z, 0.0).size(), 2u);
  // A step: level, up at s = 5, level.
  const std::vector<double> s2 = {0, 1, 2, 3, 4, 5, 5, 6, 7, 8};
  const std::vector<double> z2 = {0, 0, 0, 0, 0, 0, 3, 3, 3, 3};
  const auto k2 = cam::SimplifyOneSided(s2, z2, 0.01);
  EXPECT_EQ(k2, (std::vector<size_t>{0, 5, 6, 9}));
}

// A block on a plate seen by a ball: the CL steps at the block's walls. A naive chord across a
// step cuts into the wall; certified sampling must not cut deeper than its tolerance anywhere.
TEST(SamplePass, StepsAreCertifiedNotChorded) {
  gbuf::Mesh m = testmesh::Concat(testmesh::Box({0, 0, 0}, {40, 20, 5}), testmesh::Box({15, 5, 5}, {25, 15, 15}));
  const gbuf::GBuffer b = gbuf::RenderMesh(m, gbuf::Grid::Covering(-5, -5, 45, 25, 0.1));
  const cam::DepthBufferSampler cl(b.depth, cam::Profile::Ball(3), 0);
  cam::PassSampling opt;
  opt.pitchMm = 0.5;
  opt.minPitchMm = 0.05;
  opt.chordTolMm = 0.002;
  cam::PassStats st;
  const auto pts = cam::SamplePass(cl, {0, 10}, {40, 10}, opt, &st);
  ASSERT_GT(pts.size(), 4u);
  EXPECT_GE(st.steps, 2);  // up the near wall, down the far one
  for (size_t k = 0; k + 1 < pts.size(); ++k)
    EXPECT_LE(cl.ChordGouge(pts[k], pts[k + 1]), opt.chordTolMm + 1e-9) << "segment " << k;
  // Judged independently of the sampler that certified it: the sampler's part is the depth
  // buffer's point samples, so stamp the nominal ball (tests/cam/independent_reference.h, no cam
  // code) along every accepted segment and require each depth sample within reach to stay below
  // the swept tool but for the chord tolerance. Stamps are real tool positions (the swept tool
  // is never above them by more than the stamping's loss, < 1e-7 mm with its refinement).
  const ref::Tool ball = ref::Ball(3);
  const gbuf::Grid& dg = b.depth.grid();
  double deepest = 0;
  for (int j = 0; j < dg.ny; ++j) {
    const double y = dg.y0 + (j + 0.5) * dg.h;
    if (std::abs(y - 10) > 3) continue;
    for (int i = 0; i < dg.nx; ++i) {
      const double x = dg.x0 + (i + 0.5) * dg.h, z = b.depth.at(i, j);
      if (!std::isfinite(z)) continue;
      double low = INFINITY;
      for (size_t k = 0; k + 1 < pts.size(); ++k) {
        if (std::min(pts[k].x(), pts[k + 1].x()) > x + 3 || std::max(pts[k].x(), pts[k + 1].x()) < x - 3) continue;
        low = std::min(low, ref::SweptLowest(ball, pts[k], pts[k + 1], x, y, 200));
      }
      deepest = std::max(deepest, z - low);
    }
  }
  EXPECT_LE(deepest, opt.chordTolMm + 1e-7) << "the certified pass cuts a depth sample deeper than its tolerance";
  // The naive path, chords between the uniform samples, gouges the block by millimetres.
  double naive = 0;
  for (double x = 0; x < 40; x += 0.5)
    naive = std::max(naive, cl.ChordGouge({x, 10, cl.At(x, 10)}, {x + 0.5, 10, cl.At(x + 0.5, 10)}));
  EXPECT_GT(naive, 1.0);
}

// One-sided simplification and certified pass sampling.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../test_meshes.h"
#include "cam/pass_sampling.h"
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
  // The naive path, chords between the uniform samples, gouges the block by millimetres.
  double naive = 0;
  for (double x = 0; x < 40; x += 0.5)
    naive = std::max(naive, cl.ChordGouge({x, 10, cl.At(x, 10)}, {x + 0.5, 10, cl.At(x + 0.5, 10)}));
  EXPECT_GT(naive, 1.0);
}

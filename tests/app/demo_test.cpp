// The demo chain through the library: no gouge on the demo part beyond the stated tolerance, the
// scallop where the relief is flat, and every output written.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "demo_part.h"
#include "pipeline.h"

namespace fs = std::filesystem;

TEST(Demo, PartIsClosedAndWoundConsistently) {
  const gbuf::MeshStats s = gbuf::AnalyzeMesh(app::DemoPart(0.5));
  EXPECT_TRUE(s.closed());
  EXPECT_EQ(s.inconsistentEdges, 0);
  EXPECT_EQ(s.degenerateTriangles, 0);
}

TEST(Demo, NoGougeBeyondTheStatedToleranceAndScallopAsPredicted) {
  const fs::path dir = fs::temp_directory_path() / "gbcam-demo-test";
  fs::remove_all(dir);
  app::MillJob job;
  job.part = app::MakePart(app::DemoPart(0.5), "demo");
  job.tool = cam::MakeBall(6);
  job.pitchMm = 0.2;
  job.stepoverMm = 0.6;
  job.outDir = dir.string();
  app::Progress quiet(false);
  auto r = app::RunMill(job, quiet);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  // The stated tolerance: every chord is certified to cut at most chordTol into the depth
  // samples the verification compares against (plus 1 nm of rounding).
  EXPECT_NEAR(r->gougeTolMm, job.chordTolMm + 1e-6, 1e-15);
  EXPECT_GE(r->deviation.maxGougeMm, -r->gougeTolMm);
  EXPECT_EQ(r->deviation.gougePixels, 0);
  EXPECT_TRUE(r->sweep.rapidsIntoStock.empty());
  // Most of the relief is gently curved: the median-ish leftover is the flat-floor scallop
  // R − √(R² − (s/2)²) = 0.0151 mm, bent by curvature; p95 stays within a factor of two of it.
  const double cusp = 3 - std::sqrt(9 - 0.09);
  EXPECT_GT(r->deviation.p95LeftoverMm, 0.5 * cusp);
  EXPECT_LT(r->deviation.p95LeftoverMm, 2.0 * cusp);
  for (const auto& [role, path] : r->outputs.files) EXPECT_TRUE(fs::exists(path)) << role << " " << path;
  EXPECT_EQ(r->outputs.files.count("program"), 1u);
}

// The demo chain through the library: no gouge on the demo part beyond the stated tolerance, the
// scallop where the relief is flat, and every output written.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../compare.h"
#include "../peers.h"
#include "../rs274.h"
#include "demo_part.h"
#include "postproc/gcode_writer.h"
#include "pipeline.h"

namespace fs = std::filesystem;

TEST(Demo, PartIsClosedAndWoundConsistently) {
  const gbuf::MeshStats s = gbuf::AnalyzeMesh(app::DemoPart(0.5));
  EXPECT_TRUE(s.closed());
  EXPECT_EQ(s.inconsistentEdges, 0);
  EXPECT_EQ(s.degenerateTriangles, 0);
}

namespace {

// LinuxCNC's interpreter takes the program the chain wrote, and its canonical moves match the
// Toolpath it was written from within 1e-4 mm (4 decimals written, 4 printed).
void ExpectRs274Agrees(const app::MillOutcome& r) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const rs274::Run run = rs274::Execute(r.outputs.files.at("program"));
  EXPECT_EQ(run.rc, 0) << run.errors;
  EXPECT_EQ(run.errors, "");
  auto prog = postproc::WriteProgram(r.toolpath, *postproc::FindDialect("linuxcnc"));
  ASSERT_TRUE(prog.ok());
  cmp::Tolerance tol;
  tol.commandedAxesOnly = true;
  tol.mm = tol.arcCentreMm = 1e-4 + 1e-9;
  tol.feed = 0.05 + 5e-5;
  tol.seconds = 5e-4;
  cmp::ExpectSame(rs274::Motions(prog->said.path), run.motions, tol);
}

gbuf::Expected<app::MillOutcome> MillDemo(double pitch, app::ClMode mode, const std::string& dir) {
  fs::remove_all(dir);
  app::MillJob job;
  job.part = app::MakePart(app::DemoPart(0.5), "demo");
  job.tool = cam::MakeBall(6);
  job.pitchMm = pitch;
  job.stepoverMm = 0.6;
  job.clMode = mode;
  job.outDir = dir;
  app::Progress quiet(false);
  return app::RunMill(job, quiet);
}

}  // namespace

// The demo's settings: certified CL at 0.1 mm. Verification runs on its own grid, whose centres
// avoid every CL sample, against the mesh's exact depth there.
TEST(Demo, NoGougeBeyondTheStatedToleranceOnAnIndependentGrid) {
  const std::string dir = (fs::temp_directory_path() / "gbcam-demo-test").string();
  auto r = MillDemo(0.1, app::ClMode::kCertified, dir);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const double off = std::fmod(r->verifyGrid.x0 - r->grid.x0, r->grid.h);
  EXPECT_GT(std::fabs(off), 0.1 * r->grid.h) << "verification centres must not coincide with CL samples";
  // The stated tolerance: every chord is certified to cut at most chordTol into a model that is
  // never below the mesh (plus 1 nm of rounding).
  EXPECT_NEAR(r->gougeTolMm, 0.002 + 1e-6, 1e-15);
  EXPECT_GE(r->deviation.maxGougeMm, -r->gougeTolMm);
  EXPECT_EQ(r->deviation.gougePixels, 0);
  EXPECT_TRUE(r->sweep.rapidsIntoStock.empty());
  EXPECT_FALSE(r->VerificationFailed());
  EXPECT_LE(r->clBelowMaxMm, 1e-9) << "certified CL below exact drop-cutter";
  // Leftover: the scallop of a 6 mm ball at 0.6 mm, R − √(R² − (s/2)²) = 0.0151 mm, plus what
  // the certified model keeps the tool above exact (its measured p99).
  const double cusp = 3 - std::sqrt(9 - 0.09);
  EXPECT_GT(r->deviation.p95LeftoverMm, cusp);
  EXPECT_LT(r->deviation.p95LeftoverMm, cusp + 2 * r->clAboveP99Mm);
  for (const auto& [role, path] : r->outputs.files) EXPECT_TRUE(fs::exists(path)) << role << " " << path;
  EXPECT_EQ(r->outputs.files.count("program"), 1u);
  ExpectRs274Agrees(*r);
}

// Sampled CL is tighter but errs toward a gouge between samples: the independent verification
// must see it (this is what a verification on the CL samples themselves would hide).
TEST(Demo, SampledClGougesAndVerificationSaysSo) {
  const std::string dir = (fs::temp_directory_path() / "gbcam-demo-test-sampled").string();
  auto r = MillDemo(0.2, app::ClMode::kSampled, dir);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_GT(r->clBelowMaxMm, 0.005);
  EXPECT_LT(r->deviation.maxGougeMm, -r->gougeTolMm);
  EXPECT_GT(r->deviation.gougePixels, 0);
  EXPECT_TRUE(r->VerificationFailed());
  ExpectRs274Agrees(*r);
}

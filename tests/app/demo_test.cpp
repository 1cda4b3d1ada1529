// The demo chain through the library's runner: the demo job (the relief from a block: roughing,
// then a ball raster finish) leaves no gouge beyond the stated tolerance, the finish leaves the
// scallop the formula gives, the report names each operation's CL kind and bound, and every
// output is written; LinuxCNC's rs274 runs the program as written.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../compare.h"
#include "../peers.h"
#include "../rs274.h"
#include "job_outputs.h"
#include "jobs/demo_part.h"
#include "jobs/job.h"
#include "postproc/gcode_writer.h"

namespace fs = std::filesystem;

TEST(Demo, PartIsClosedAndWoundConsistently) {
  const gbuf::MeshStats s = gbuf::AnalyzeMesh(jobs::DemoPart(0.5));
  EXPECT_TRUE(s.closed());
  EXPECT_EQ(s.inconsistentEdges, 0);
  EXPECT_EQ(s.degenerateTriangles, 0);
}

namespace {

// LinuxCNC's interpreter takes the program the chain wrote, and its canonical moves match the
// Toolpath it was written from within 1e-4 mm (4 decimals written, 4 printed).
void ExpectRs274Agrees(const jobs::JobResult& r, const std::string& program) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const rs274::Run run = rs274::Execute(program);
  EXPECT_EQ(run.rc, 0) << run.errors;
  EXPECT_EQ(run.errors, "");
  cmp::Tolerance tol;
  tol.commandedAxesOnly = true;
  tol.mm = tol.arcCentreMm = 1e-4 + 1e-9;
  tol.feed = 0.05 + 5e-5;
  tol.seconds = 5e-4;
  // The program's moves, then the park (LinuxCNC: G53 G0 Z0, one traverse in Z alone).
  const toolpath::Toolpath want = rs274::Motions(r.program.said.path);
  ASSERT_EQ(run.motions.size(), want.size() + 1);
  cmp::ExpectSame(want, rs274::Head(run.motions, want.size()), tol);
  const auto& park = std::get<toolpath::Rapid>(run.motions.moves().back());
  const toolpath::Point3 before = toolpath::EndOf(run.motions.moves()[want.size() - 1], {});
  EXPECT_NEAR(park.to.x, before.x, 1e-9);
  EXPECT_NEAR(park.to.y, before.y, 1e-9);
}

struct Demo {
  jobs::JobSpec job;
  jobs::JobResult r;
  app::Outputs files;
};

// The demo job at `pitch`, every operation on CL kind `cl` ("" : the part's best).
Demo RunDemo(double pitch, const std::string& cl, const std::string& dir) {
  fs::remove_all(dir);
  jobs::MillOptions o;
  o.part.path = "builtin:relief";
  o.tool = "ball:6";
  o.roughTool = "flat:6";
  o.stepoverMm = 0.6;
  o.pitchMm = pitch;
  o.cl = cl;
  auto text = cl.empty() ? jobs::DemoJobToml(pitch, "", "") : jobs::MillJobToml(o);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  auto job = jobs::ParseJob(*text, "demo.job.toml");
  EXPECT_TRUE(job.ok()) << job.status().ToString();
  Demo d;
  auto r = app::RunJobInto(*job, dir, d.files);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  d.job = std::move(*job);
  d.r = std::move(*r);
  return d;
}

}  // namespace

// The demo's own settings (exact CL, 0.1 mm). Verification runs on its own grid, whose centres
// avoid every CL sample, against the mesh's exact depth there.
TEST(Demo, NoGougeBeyondTheStatedToleranceAndTheFinishLeavesTheScallop) {
  const std::string dir = (fs::temp_directory_path() / "gbcam-demo-test").string();
  Demo d = RunDemo(0.1, "", dir);
  const jobs::JobResult& r = d.r;
  ASSERT_EQ(r.ops.size(), 2u);
  const double off = std::fmod(r.verifyGrid.x0 - r.grid.x0, r.grid.h);
  EXPECT_GT(std::fabs(off), 0.1 * r.grid.h) << "verification centres must not coincide with CL samples";
  // The stated tolerance: every chord is certified to cut at most chordTol into the exact model
  // (plus 1 nm of rounding).
  EXPECT_NEAR(r.gougeTolMm, 0.002 + 1e-6, 1e-15);
  for (const auto& o : r.ops) {
    SCOPED_TRACE(o.name);
    EXPECT_EQ(o.clKind, cam::ClKind::kExact);
    EXPECT_GE(o.deviation.maxGougeMm, -r.gougeTolMm);
    EXPECT_EQ(o.deviation.gougePixels, 0);
    EXPECT_TRUE(o.collisions.empty());
    EXPECT_TRUE(o.verdict.passed) << (o.verdict.why.empty() ? "" : o.verdict.why.front());
  }
  EXPECT_FALSE(r.Failed());
  // The exact CL equals exact drop-cutter at the report's random points (rounding only).
  EXPECT_GT(r.oracleSamples, 0);
  EXPECT_LE(r.clBelowMaxMm, 1e-6);
  EXPECT_LE(r.clAboveMaxMm, 1e-6);
  // Leftover after the finish: the scallop of a 6 mm ball at 0.6 mm, R − √(R² − (s/2)²) =
  // 0.0151 mm, rising on the relief's slopes (s/cos α across them); the CL-model issue asks p95 ≤
  // 0.03 mm.
  const double cusp = 3 - std::sqrt(9 - 0.09);
  EXPECT_GT(r.ops[1].deviation.p95LeftoverMm, 0.5 * cusp);
  EXPECT_LE(r.ops[1].deviation.p95LeftoverMm, 0.03);
  // The roughing left its allowance: the finish had something to cut everywhere.
  EXPECT_GT(r.ops[0].deviation.p95LeftoverMm, 0.2);
  for (const auto& [role, path] : d.files.files) EXPECT_TRUE(fs::exists(path)) << role << " " << path;
  // The report names the CL kind and its bound per operation.
  std::ifstream in(app::RoleOf(d.files, "report"));
  const nlohmann::json rep = nlohmann::json::parse(in);
  for (const auto& e : rep["operations"]) {
    EXPECT_EQ(e["cl"]["kind"].get<std::string>(), "exact");
    EXPECT_FALSE(e["cl"]["bound"].get<std::string>().empty());
    EXPECT_LE(e["cl"]["below_exact_at_most_mm"].get<double>(), 1e-6);
  }
  EXPECT_EQ(rep["accuracy"]["cl_mode"].get<std::string>(), "exact");
  ExpectRs274Agrees(r, app::RoleOf(d.files, "program"));
}

// Sampled CL is tighter but errs toward a gouge between samples: the independent verification
// must see it (this is what a verification on the CL samples themselves would hide).
TEST(Demo, SampledClGougesAndVerificationSaysSo) {
  const std::string dir = (fs::temp_directory_path() / "gbcam-demo-test-sampled").string();
  Demo d = RunDemo(0.2, "sampled", dir);
  const jobs::JobResult& r = d.r;
  ASSERT_EQ(r.ops.size(), 2u);
  const auto& fin = r.ops[1];
  EXPECT_EQ(fin.clKind, cam::ClKind::kSampled);
  EXPECT_GT(r.clBelowMaxMm, 0.005);
  EXPECT_LT(fin.deviation.maxGougeMm, -r.gougeTolMm);
  EXPECT_GT(fin.deviation.gougePixels, 0);
  EXPECT_FALSE(fin.verdict.passed);
  EXPECT_TRUE(r.Failed());
  ExpectRs274Agrees(r, app::RoleOf(d.files, "program"));
}

// The default `gbcam mill PART` job cuts the part's through holes (a pocket of them after the
// roughing, through the stock's floor): a plate with a round hole and a slot (a non-round hole)
// the tool fits passes the job's verdict, the stock under each hole checked against the stock's
// floor over the analytic hole shape; a hole smaller than every tool of the job is named, with
// why, and fails the job.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "gbuf/base/number_format.h"
#include "jobs/job.h"
#include "jobs/runner.h"

namespace fs = std::filesystem;

namespace {

// A 40 x 24 x 3 plate: a Ø8 round hole about (8, 12), a 6 mm wide slot from (18, 12) to (28, 12)
// (round ends, radius 3), and, with `small`, a Ø2 hole about (35, 5). Their walls are exact
// cylinders and planes (the CSG renders from its primitives).
constexpr double kRoundX = 8, kRoundY = 12, kRoundR = 4;
constexpr double kSlotX0 = 18, kSlotX1 = 28, kSlotY = 12, kSlotR = 3;
constexpr double kSmallX = 35, kSmallY = 5, kSmallR = 1;

std::string WritePlate(const fs::path& dir, bool small) {
  fs::create_directories(dir);
  const std::string p = (dir / "plate.toml").string();
  std::ofstream(p) << "[part]\ncsg = { difference = [\n  { box = [40, 24, 3] },\n"
                   << "  { cylinder = { h = 5, r = 4 }, translate = [8, 12, -1] },\n"
                   << "  { union = [ { box = [10, 6, 5], translate = [18, 9, -1] },\n"
                   << "              { cylinder = { h = 5, r = 3 }, translate = [18, 12, -1] },\n"
                   << "              { cylinder = { h = 5, r = 3 }, translate = [28, 12, -1] } ] },\n"
                   << (small ? "  { cylinder = { h = 5, r = 1 }, translate = [35, 5, -1] },\n" : "") << "] }\n";
  return p;
}

// The default job for the plate with `tool` (MillJobToml, as `gbcam mill PART --tool ...` makes
// it), read back as its job file and run.
struct DefaultRun {
  jobs::JobSpec spec;
  jobs::JobResult result;
};
DefaultRun DefaultJob(const fs::path& dir, bool small, const std::string& tool) {
  jobs::MillOptions o;
  o.part.path = WritePlate(dir, small);
  o.tool = tool;
  o.stepoverMm = 1;
  o.pitchMm = 0.25;
  auto text = jobs::MillJobToml(o);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  auto spec = jobs::ParseJob(*text, (dir / "job.toml").string());
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  auto r = jobs::RunJob(*spec);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return {std::move(spec).value(), std::move(r).value()};
}

// Distance from (x, y) into the slot (> 0 inside): its radius less the distance to its axis.
double IntoSlot(double x, double y) {
  const double t = std::clamp(x, kSlotX0, kSlotX1);
  return kSlotR - std::hypot(x - t, y - kSlotY);
}

}  // namespace

TEST(DefaultHoles, RoundHoleAndSlotAreCutThroughAndTheJobPasses) {
  const DefaultRun run = DefaultJob(fs::temp_directory_path() / "gbcam-default-holes-pass", false, "ball:3");
  const jobs::JobResult& r = run.result;
  // The job: roughing, the holes' pocket (a ball: its radius plus 0.5 mm below the floor, so its
  // full diameter reaches below the plate), the raster finish.
  ASSERT_EQ(run.spec.ops.size(), 3u);
  EXPECT_EQ(run.spec.ops[1].name, "holes");
  EXPECT_EQ(run.spec.ops[1].strategy, jobs::Strategy::kPocket);
  EXPECT_EQ(run.spec.ops[1].boundaryKind, "holes");
  EXPECT_DOUBLE_EQ(run.spec.ops[1].breakthroughMm, 1.5 + 0.5);
  for (const auto& op : r.ops) EXPECT_TRUE(op.verdict.passed) << op.name << ": " << (op.verdict.why.empty() ? "" : op.verdict.why.front());
  EXPECT_TRUE(r.verdict.passed) << (r.verdict.why.empty() ? "" : r.verdict.why.front());
  ASSERT_EQ(r.throughHoles.size(), 2u);
  for (const auto& th : r.throughHoles) EXPECT_TRUE(th.cut) << th.why;
  // Against the analytic holes, not the verdict's masks: every verification pixel whose centre
  // lies more than 0.6 mm inside a hole's wall is cut down to the stock's floor (z = 0; the tool
  // went 2 mm below it). 0.6 mm: the pocket's outermost ring runs a CL pitch (0.25) inside the
  // tip's free region, the CL is held the CSG mesh's tessellation bound off the wall, and a
  // verification pixel is 0.25 mm wide — what lies nearer the wall the finish's flats and the
  // operations' gouge checks judge, not this.
  const gbuf::Grid& vg = r.verifyGrid;
  const double sz0 = 0;
  int64_t round = 0, slot = 0;
  for (int j = 0; j < vg.ny; ++j)
    for (int i = 0; i < vg.nx; ++i) {
      const double x = vg.cx(i), y = vg.cy(j);
      const bool inRound = kRoundR - std::hypot(x - kRoundX, y - kRoundY) > 0.6, inSlot = IntoSlot(x, y) > 0.6;
      if (!inRound && !inSlot) continue;
      (inRound ? round : slot) += 1;
      EXPECT_LE(r.stock.at(i, j), sz0) << "at (" << x << ", " << y << ")";
    }
  // The areas the check covered: π·3.4² and the slot's 10 × 4.8 + π·2.4², ±5% for pixel counting.
  EXPECT_NEAR(static_cast<double>(round) * vg.h * vg.h, M_PI * 3.4 * 3.4, 0.05 * M_PI * 3.4 * 3.4);
  EXPECT_NEAR(static_cast<double>(slot) * vg.h * vg.h, 48 + M_PI * 2.4 * 2.4, 0.05 * (48 + M_PI * 2.4 * 2.4));
  // The plate between the holes is not cut into: the stock on the plate's top stays at its
  // surface (z = 3) within the finish's allowance of a flat (the verdict's, independently: the
  // chord, simplification and arc tolerances and the CL bound, under 0.02 mm).
  const int i = static_cast<int>(std::floor((14 - vg.x0) / vg.h)), j = static_cast<int>(std::floor((12 - vg.y0) / vg.h));
  EXPECT_NEAR(r.stock.at(i, j), 3, 0.02);
}

TEST(DefaultHoles, AHoleSmallerThanEveryToolIsNamedAndFailsTheJob) {
  const DefaultRun run = DefaultJob(fs::temp_directory_path() / "gbcam-default-holes-small", true, "flat:3");
  const jobs::JobResult& r = run.result;
  ASSERT_EQ(run.spec.ops.size(), 3u);
  EXPECT_DOUBLE_EQ(run.spec.ops[1].breakthroughMm, 0.5);  // a flat: 0.5 mm into the spoilboard
  EXPECT_FALSE(r.verdict.passed);
  EXPECT_TRUE(r.Failed());
  ASSERT_EQ(r.throughHoles.size(), 3u);
  int cut = 0;
  const jobs::JobResult::ThroughHole* small = nullptr;
  for (const auto& th : r.throughHoles) {
    cut += th.cut;
    if (std::hypot(th.region.x - kSmallX, th.region.y - kSmallY) < 0.5) small = &th;
  }
  EXPECT_EQ(cut, 2);
  ASSERT_NE(small, nullptr);
  EXPECT_FALSE(small->cut);
  EXPECT_FALSE(small->toolFits);
  // Its largest inside circle: Ø2 within 1.5 verification pixels (0.375 mm): the deepest pixel
  // centre lies up to half a diagonal off the circle's centre and the rim within a pixel of the
  // last centre inside it.
  EXPECT_NEAR(small->region.inscribedDiameterMm, 2 * kSmallR, 1.5 * r.verifyGrid.h);
  // The plate's full 3 mm stands over it (the roughing's tip never reaches in), less nothing.
  EXPECT_NEAR(small->leftMm, 3, 0.02);
  // The verdict says which hole and why, by its size.
  ASSERT_EQ(r.verdict.why.size(), 1u);
  const std::string& why = r.verdict.why.front();
  EXPECT_NE(why.find("no tool of this job fits a hole of diameter"), std::string::npos) << why;
  EXPECT_NE(why.find("flat:3"), std::string::npos) << why;
  EXPECT_NE(why.find("about (" + gbuf::FormatFixed(small->region.ix, 3) + ", " + gbuf::FormatFixed(small->region.iy, 3) + ")"), std::string::npos) << why;
  EXPECT_NE(why.find("diameter " + gbuf::FormatFixed(small->region.inscribedDiameterMm, 2) + " mm"), std::string::npos) << why;
}

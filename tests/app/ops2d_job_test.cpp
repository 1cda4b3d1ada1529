// 2-D operations in jobs (issue 24): the plate sample runs from its job file, finds and drills
// every through hole, and every operation verifies and is read by LinuxCNC's rs274; the same job
// with the facing removed fails its verdict (the plate's top left 3 mm high); an undrilled hole
// shows in the verdict; a 4 mm ball finishing a dome inside a heights boundary never drops into
// the plate's 5 mm holes (and without the boundary it does: the check can fail).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../peers.h"
#include "../rs274.h"
#include "job_outputs.h"
#include "jobs/job.h"
#include "jobs/runner.h"

namespace fs = std::filesystem;

namespace {

const std::string kPlateDir = std::string(PROJECT_SOURCE) + "/samples/plate";

std::string Slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The plate's job text with `edit` applied: a key replaced throughout, or an operation removed.
std::string PlateJob(const std::string& dropOperation, double pitch, double verifyPitch) {
  std::string s = Slurp(kPlateDir + "/job.toml");
  auto replaceLine = [&](const std::string& key, const std::string& value) {
    const size_t at = s.find("\n" + key + " = ");
    EXPECT_NE(at, std::string::npos) << key;
    const size_t end = s.find('\n', at + 1);
    s.replace(at + 1, end - at - 1, key + " = " + value);
  };
  replaceLine("pitch", std::to_string(pitch));
  replaceLine("verify_pitch", std::to_string(verifyPitch));
  if (!dropOperation.empty()) {
    const size_t at = s.find("name = \"" + dropOperation + "\"");
    EXPECT_NE(at, std::string::npos);
    const size_t begin = s.rfind("[[operation]]", at), end = s.find("[[operation]]", at);
    s.erase(begin, end == std::string::npos ? std::string::npos : end - begin);
  }
  return s;
}

jobs::JobResult RunText(const std::string& text, const std::string& path) {
  auto spec = jobs::ParseJob(text, path);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  auto out = jobs::RunJob(*spec);
  EXPECT_TRUE(out.ok()) << out.status().ToString();
  return std::move(out).value();
}

// The plate's holes (samples/plate/plate.toml): Ø5 at these centres.
const double kHoles[4][2] = {{5, 55}, {75, 55}, {75, 5}, {48, 8}};

}  // namespace

TEST(Jobs, PlateSampleDrillsEveryHoleAndEveryOperationVerifiesAndRs274ReadsIt) {
  auto spec = jobs::LoadJob(kPlateDir + "/job.toml", "");
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  const fs::path d = fs::temp_directory_path() / "gbcam-plate-sample";
  fs::remove_all(d);
  fs::create_directories(d);
  app::Outputs files;
  auto r = app::RunJobInto(*spec, d.string(), files);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  // Every operation passes, and so does the job (holes through, flats within tolerance).
  for (const auto& o : r->ops) {
    SCOPED_TRACE(o.name);
    EXPECT_TRUE(o.verdict.passed) << (o.verdict.why.empty() ? "" : o.verdict.why[0]);
    EXPECT_TRUE(o.collisions.empty());
    EXPECT_GE(o.deviation.maxGougeMm, -r->gougeTolMm);
  }
  EXPECT_TRUE(r->verdict.passed) << (r->verdict.why.empty() ? "" : r->verdict.why[0]);
  // The four holes, found in the G-buffer: centres within a pixel, diameters within one
  // (FindHoles: the area's diameter of the pixel centres in the hole, at 0.2 mm).
  const jobs::OperationResult* drill = nullptr;
  for (const auto& o : r->ops)
    if (o.strategy == jobs::Strategy::kDrill) drill = &o;
  ASSERT_NE(drill, nullptr);
  ASSERT_EQ(drill->holes.size(), 4u);
  for (const auto& c : kHoles) {
    bool found = false;
    for (const auto& h : drill->holes)
      if (std::hypot(h.x - c[0], h.y - c[1]) < r->grid.h) {
        found = true;
        EXPECT_NEAR(h.diameterMm, 5, r->grid.h);
        EXPECT_NEAR(h.topZ, 10, 1e-6);  // CSG booleans grow each operand by 1e-9 of the size
      }
    EXPECT_TRUE(found) << c[0] << ", " << c[1];
  }
  // Every hole drilled through: its pixels (less a pixel at the wall) at the floor.
  ASSERT_GT(drill->claimPixels, 4 * 100);
  EXPECT_LE(drill->claimMaxLeftoverMm, 1e-9);
  // The contour has its four tabs: the band around the part is cut to the floor away from them,
  // and at each tab the stock stands at the tab's top (1.5 mm) beside the part.
  const jobs::OperationResult& contour = r->ops.back();
  ASSERT_EQ(contour.tabCentres.size(), 4u);
  EXPECT_GT(contour.claimPixels, 1000);
  const gbuf::Grid& vg = r->verifyGrid;
  for (const auto& c : contour.tabCentres) {
    const int i = static_cast<int>(std::floor((c.x() - vg.x0) / vg.h)), j = static_cast<int>(std::floor((c.y() - vg.y0) / vg.h));
    ASSERT_TRUE(vg.contains(i, j));
    // The tab's top, at the tool's centre line (a flat end mill leaves it exactly level).
    EXPECT_NEAR(r->stock.at(i, j), 1.5, 1e-6) << c.x() << ", " << c.y();
  }
  // rs274 reads every operation's program and the whole one; the drill's has G83.
  const std::string drillProgram = Slurp(app::RoleOf(files, drill->tag + "-program"));
  EXPECT_NE(drillProgram.find("G83"), std::string::npos);
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  for (const auto& o : r->ops) {
    const rs274::Run run = rs274::Execute(app::RoleOf(files, o.tag + "-program"));
    EXPECT_EQ(run.rc, 0) << o.name << ": " << run.errors;
    EXPECT_EQ(run.errors, "") << o.name;
  }
  const rs274::Run all = rs274::Execute(app::RoleOf(files, "program"));
  EXPECT_EQ(all.rc, 0) << all.errors;
  // The report lists the holes.
  std::ifstream in(app::RoleOf(files, "report"));
  const nlohmann::json rep = nlohmann::json::parse(in);
  EXPECT_EQ(rep["verification"]["holes"].size(), 4u);
  EXPECT_TRUE(rep["verification"]["job"]["passed"].get<bool>());
}

// The same job without its facing: the top of the plate stays where the stock stood (13 mm, the
// dome's top plus 1), 3 mm above the plate's top at 10, and the job fails on it. Coarser pitches
// keep the test short (every tool's radius is at least 2 mm).
TEST(Jobs, PlateWithoutItsFacingFailsItsVerdict) {
  const jobs::JobResult r = RunText(PlateJob("face", 0.4, 0.2), kPlateDir + "/job.toml");
  ASSERT_EQ(r.ops.size(), 5u);
  EXPECT_TRUE(r.Failed());
  EXPECT_FALSE(r.verdict.passed);
  bool flats = false;
  for (const auto& w : r.verdict.why) flats |= w.find("flat faces left uncut") != std::string::npos;
  EXPECT_TRUE(flats);
  // On the plate's top away from every operation's reach, the stock's top is untouched: 13 mm.
  const gbuf::Grid& vg = r.verifyGrid;
  const int i = static_cast<int>(std::floor((65 - vg.x0) / vg.h)), j = static_cast<int>(std::floor((20 - vg.y0) / vg.h));
  EXPECT_DOUBLE_EQ(r.stock.at(i, j), 13);
  EXPECT_NEAR(r.partDepth.at(i, j), 10, 1e-6);  // CSG booleans grow each operand by 1e-9 of the size
  // 3 mm left there, less leave_tolerance (0.05) and what the operations allow (under 0.1 mm:
  // tolerances, the CSG mesh's bound, a flat's zero cusp).
  EXPECT_GE(r.flatMaxExcessMm, 3 - 0.05 - 0.1);
  EXPECT_LE(r.flatMaxExcessMm, 3 - 0.05);
}

// Only the facing: the holes stay full (10 mm of material over the floor, the face's height) and
// the job's verdict names each of the four; the operation's deviation counts them as leftover.
TEST(Jobs, AnUndrilledHoleShowsInTheVerdict) {
  std::string text = PlateJob("", 0.4, 0.2);
  const size_t second = text.find("[[operation]]", text.find("[[operation]]") + 1);
  text.erase(second);
  const jobs::JobResult r = RunText(text, kPlateDir + "/job.toml");
  ASSERT_EQ(r.ops.size(), 1u);
  EXPECT_TRUE(r.ops[0].verdict.passed);
  EXPECT_FALSE(r.verdict.passed);
  int holes = 0;
  for (const auto& w : r.verdict.why)
    if (w.find("through hole is not cut through: 10.0") != std::string::npos) ++holes;
  EXPECT_EQ(holes, 4);
  EXPECT_EQ(r.holes.size(), 4u);
  // The facing left the holes at z = 10 (its tool rides over them), within its CL bound.
  EXPECT_NEAR(r.ops[0].deviation.maxLeftoverMm, 10, 0.05);
}

// Issue 24's acceptance: a 4 mm ball finishing a dome on a plate with 5 mm holes, the boundary
// the dome (the part's top above the plate), never goes below the plate's top and keeps within
// the dome's foot; the same raster without the boundary drops into the holes.
TEST(Jobs, DomeBoundaryKeepsTheBallOutOfTheHoles) {
  const fs::path d = fs::temp_directory_path() / "gbcam-dome-boundary";
  fs::create_directories(d);
  // Plate 40 x 30 x 5; a sphere of radius 8 about (20, 15, 0) meets its top in a circle of radius
  // √(64 − 25) = 6.245; four 5 mm holes 9 mm from the dome's axis (0.255 mm off its foot).
  std::ofstream(d / "dome.toml") << R"([part]
[part.csg]
difference = [
  { union = [ { box = [40, 30, 5] }, { intersection = [ { sphere = 8, translate = [20, 15, 0] }, { box = [40, 30, 10] } ] } ] },
  { cylinder = { h = 7, r = 2.5 }, translate = [29, 15, -1] },
  { cylinder = { h = 7, r = 2.5 }, translate = [11, 15, -1] },
  { cylinder = { h = 7, r = 2.5 }, translate = [20, 24, -1] },
  { cylinder = { h = 7, r = 2.5 }, translate = [20, 6, -1] },
]
)";
  auto job = [&](const std::string& boundary) {
    return "[job]\npart = \"dome.toml\"\npitch = 0.25\nleave_tolerance = -1\n[stock]\nmargin = 2\nabove = 1\n"
           "[[operation]]\nname = \"dome\"\nstrategy = \"raster\"\ntool = \"ball:4,flute=12\"\nstepover = 0.5\n" +
           boundary;
  };
  const double foot = std::sqrt(64.0 - 25.0);
  auto tips = [](const jobs::JobResult& r) {
    std::vector<Eigen::Vector3d> p;
    for (const auto& m : r.ops[0].toolpath.moves()) {
      if (const auto* f = std::get_if<toolpath::Feed>(&m)) p.emplace_back(f->to.x, f->to.y, f->to.z);
      if (const auto* a = std::get_if<toolpath::Arc>(&m)) p.emplace_back(a->to.x, a->to.y, a->to.z);
    }
    return p;
  };
  const jobs::JobResult bounded = RunText(job("boundary = \"heights\"\nz_range = [5.01, 100]\n"), (d / "job.toml").string());
  EXPECT_TRUE(bounded.ops[0].verdict.passed);
  const auto p = tips(bounded);
  ASSERT_GT(p.size(), 100u);
  double lowest = 1e9, farthest = 0;
  for (const auto& q : p) {
    lowest = std::min(lowest, q.z());
    // Cuts: below the stock's top (9); links and descents above it may pass anywhere.
    if (q.z() < 9) farthest = std::max(farthest, std::hypot(q.x() - 20, q.y() - 15));
  }
  // The ball's tip on the dome or on the plate's top at its foot: never below z = 5 (the CL
  // model's bound for the CSG mesh is under 0.02 mm, above the part, never below).
  EXPECT_GE(lowest, 5 - 1e-9);
  // Tips within the dome's foot plus a CL pixel (the mask is known at pixel centres).
  EXPECT_LE(farthest, foot + std::sqrt(2.0) * 0.25);
  // Without the boundary the same raster goes down the holes (the 4 mm ball fits a 5 mm hole).
  const jobs::JobResult free = RunText(job(""), (d / "job.toml").string());
  double deepest = 1e9;
  for (const auto& q : tips(free)) deepest = std::min(deepest, q.z());
  EXPECT_LT(deepest, 1);
}

// Engraving: a 1 mm flat along an L-shaped path 0.3 mm into a block's top (z = 10) leaves the
// groove's bottom at 9.7 on the path, the top untouched 1 mm beside it, and passes its verdict
// (the groove is out of the gouge check by design, and claimed to its depth).
TEST(Jobs, EngraveCutsItsGrooveToItsDepth) {
  const fs::path d = fs::temp_directory_path() / "gbcam-engrave";
  fs::create_directories(d);
  std::ofstream(d / "block.toml") << "[part]\n[part.csg]\nbox = [30, 20, 10]\n";
  const std::string text =
      "[job]\npart = \"block.toml\"\npitch = 0.25\nverify_pitch = 0.1\nleave_tolerance = -1\n[stock]\nmargin = 1\nabove = 0\n"
      "[[operation]]\nname = \"engrave\"\nstrategy = \"engrave\"\ntool = \"flat:1,flute=3\"\nz = 0.3\n"
      "path = [[5, 5], [25, 5], [25, 15]]\n";
  const jobs::JobResult r = RunText(text, (d / "job.toml").string());
  ASSERT_EQ(r.ops.size(), 1u);
  const auto& o = r.ops[0];
  EXPECT_TRUE(o.verdict.passed) << (o.verdict.why.empty() ? "" : o.verdict.why[0]);
  EXPECT_GT(o.claimPixels, 100);
  const gbuf::Grid& vg = r.verifyGrid;
  auto at = [&](double x, double y) {
    return r.stock.at(static_cast<int>(std::floor((x - vg.x0) / vg.h)), static_cast<int>(std::floor((y - vg.y0) / vg.h)));
  };
  // On the path (within 0.05 mm of it at these pixel centres): the flat's bottom at 9.7; the
  // block's top 1 mm off the path untouched (CSG growth: 1e-9 of the size).
  EXPECT_NEAR(at(15.01, 5.01), 9.7, 1e-6);
  EXPECT_NEAR(at(25.01, 10.01), 9.7, 1e-6);
  EXPECT_NEAR(at(15.01, 6.01), 10, 1e-6);
}

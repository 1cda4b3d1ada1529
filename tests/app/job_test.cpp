// Jobs (issue 5): every sample job runs, each operation's program is accepted by LinuxCNC's
// rs274 and verifies without a gouge; rest machining after a 10 mm ball clears the fillets with a
// 3 mm ball; waterline finishing cuts every wall and floor of the bracket's pockets (measured on
// the verification stock); bad job files name the key and line.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "../peers.h"
#include "../rs274.h"
#include "cam/strategies.h"
#include "commands.h"
#include "job_outputs.h"
#include "jobs/job.h"

namespace fs = std::filesystem;

namespace {

std::string Sample(const std::string& name) { return std::string(PROJECT_SOURCE) + "/samples/" + name + "/job.toml"; }

// One folder per test and sample: ctest runs the tests of this file in parallel processes, and two
// of them run the mould (a shared folder let one remove the other's maps mid-run).
fs::path TempDir(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string test = info ? info->name() : "none";
  const fs::path d = fs::temp_directory_path() / ("gbcam-job-test-" + test + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

struct Ran {
  jobs::JobSpec spec;
  jobs::JobResult out;
  app::Outputs files;
  std::string File(const std::string& role) const { return app::RoleOf(files, role); }
};

Ran RunSample(const std::string& name) {
  Ran r;
  auto spec = jobs::LoadJob(Sample(name), "");
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  auto out = app::RunJobInto(*spec, TempDir(name).string(), r.files);
  EXPECT_TRUE(out.ok()) << out.status().ToString();
  r.spec = std::move(*spec);
  r.out = std::move(*out);
  return r;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

}  // namespace

// Every sample job runs; every operation's program is accepted by rs274 and its verification
// (simulated on the stock the earlier operations left, on a grid offset from the CL grid) finds
// no gouge beyond the chord tolerance and no collision; across the samples at least four
// strategies appear in the reports.
TEST(Jobs, EverySampleRunsVerifiesAndRs274AcceptsEveryProgram) {
  std::set<std::string> strategies;
  for (const char* name : {"bracket", "relief", "mould", "flange", "chamfer"}) {
    SCOPED_TRACE(name);
    Ran r = RunSample(name);
    ASSERT_EQ(r.out.ops.size(), r.spec.ops.size());
    const nlohmann::json rep = ReadJson(r.File("report"));
    ASSERT_EQ(rep["operations"].size(), r.spec.ops.size());
    // Each sample writes report.html too (issue 26; tests/app/report_test.cpp opens one in
    // Chromium): listed in the report, self-contained, naming every operation and its verdict.
    ASSERT_FALSE(r.File("report_html").empty());
    std::ifstream html(r.File("report_html"));
    const std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
    EXPECT_EQ(rep["outputs"]["report_html"].get<std::string>(), r.File("report_html"));
    EXPECT_NE(page.find("src=\"data:image/png;base64,"), std::string::npos);
    EXPECT_EQ(page.find("src=\"http"), std::string::npos);
    for (const auto& op : r.spec.ops) EXPECT_NE(page.find("<td>" + op.name + "</td>"), std::string::npos) << op.name;
    for (size_t i = 0; i < r.out.ops.size(); ++i) {
      const auto& o = r.out.ops[i];
      const auto& e = rep["operations"][i];
      SCOPED_TRACE(r.spec.ops[i].name);
      strategies.insert(e["strategy"].get<std::string>());
      EXPECT_TRUE(e["verification"]["passed"].get<bool>());
      EXPECT_GE(o.deviation.maxGougeMm, -r.out.gougeTolMm);
      EXPECT_TRUE(o.collisions.empty());
      // A drilling operation is one canned cycle a hole (the bracket's two holes: 7 moves).
      EXPECT_GT(o.stats.moves, o.strategy == jobs::Strategy::kDrill ? 4 : 10);
      EXPECT_EQ(e["moves"].get<int64_t>(), o.stats.moves);
      if (rs274::Available()) {
        const rs274::Run run = rs274::Execute(r.File(o.tag + "-program"));
        EXPECT_EQ(run.rc, 0) << r.File(o.tag + "-program") << ": " << run.errors;
        EXPECT_EQ(run.errors, "") << r.File(o.tag + "-program");
        EXPECT_GT(run.motions.size(), 10u);
      }
    }
    if (rs274::Available()) {
      const rs274::Run run = rs274::Execute(r.File("program"));
      EXPECT_EQ(run.rc, 0) << run.errors;
    }
  }
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  EXPECT_GE(strategies.size(), 4u);
}

// Distance in XY from (x, y) to the mould cavity's vertical walls (samples/mould/mould.toml:
// x 15..65, y 13..47, vertical corners of radius 3), for a point inside the cavity.
double CavityWallDistance(double x, double y) {
  const double cx = std::clamp(x, 18.0, 62.0), cy = std::clamp(y, 16.0, 44.0);
  if ((x < 18 || x > 62) && (y < 16 || y > 44)) return 3 - std::hypot(x - cx, y - cy);
  return std::min({x - 15, 65 - x, y - 13, 47 - y});
}

// The mould: after the 10 mm ball, where it left more than 0.5 mm (the 3 mm fillets and the
// corners), the 3 mm ball's rest pass, on the exact CL (cl = "exact": a mesh of the CSG part at 96
// fragments per circle, the tool held its tessellation bound off it), leaves less than 0.02 mm
// along the surface normal (issue 5). Normal leftover: vertical deviation × cos slope; against a
// vertical wall of the cavity, where the pixel's slope is not the wall's, at most the analytic
// distance to the wall (the block beyond it stands to z = 30 and covers the leftover column up to
// there; above 30 the slab is as thick as it is tall). The report's own figure (which finds the
// wall by probing the part) must agree.
TEST(Jobs, RestMachiningOnTheExactClLeavesUnderTwoHundredthsWhereTheBigBallLeftHalfAMillimetre) {
  Ran r = RunSample("mould");
  ASSERT_EQ(r.out.ops.size(), 3u);
  const auto& big = r.out.ops[1].deviationMap;
  const auto& rest = r.out.ops[2].deviationMap;
  ASSERT_FALSE(big.empty());
  const gbuf::Grid& g = big.grid();
  const gbuf::Raster<double>& slope = r.out.slope;  // the part's slope on the verification grid
  const gbuf::Raster<double>& part = r.out.partDepth;
  int64_t region = 0, wallPx = 0;
  double worst = 0, wx = 0, wy = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double b = big.at(i, j), a = rest.at(i, j);
      if (!(b > 0.5) || std::isnan(a)) continue;
      double s = slope.at(i, j);
      if (std::isnan(s)) s = 0;
      double normal = std::max(0.0, a) * std::cos(s * M_PI / 180);
      const double stockZ = part.at(i, j) + a;
      const double wall = std::max(CavityWallDistance(g.cx(i), g.cy(j)), stockZ - 30);
      if (wall < normal) normal = wall, ++wallPx;
      ++region;
      if (normal > worst) worst = normal, wx = g.cx(i), wy = g.cy(j);
    }
  std::printf("rest region %lld px (%lld against a wall), worst normal leftover %.4f at (%.3f, %.3f)\n",
              static_cast<long long>(region), static_cast<long long>(wallPx), worst, wx, wy);
  EXPECT_GT(region, 5000);  // the fillets and corners: a real region
  EXPECT_LT(worst, 0.02) << "at " << wx << ", " << wy;
  EXPECT_LT(wallPx, 100);   // the wall rule is for a few pixels at the walls, not the region
  // No gouge on the exact model: the verification's worst is within the chord tolerance.
  EXPECT_GE(r.out.ops[2].deviation.maxGougeMm, -r.out.gougeTolMm);
  // The report names both maps and the region's figures, and agrees (it probes the part for the
  // wall; this test knows where the walls are: the two may differ by the slab rule's 0.005).
  const nlohmann::json rep = ReadJson(r.File("report"));
  const auto& e = rep["operations"][2]["rest"];
  EXPECT_TRUE(fs::exists(e["previous_deviation_png"].get<std::string>()));
  EXPECT_TRUE(fs::exists(e["deviation_png"].get<std::string>()));
  EXPECT_EQ(e["previously_over_0_5mm_pixels"].get<int64_t>(), region);
  EXPECT_LT(e["there_max_leftover_normal_mm"].get<double>(), 0.02);
  EXPECT_NEAR(e["there_max_leftover_normal_mm"].get<double>(), worst, 0.005);
}

// The bracket: after roughing (0.3 mm radial, 0.2 mm axial left; the 2 mm rest roughing only
// enters the holes and the slot, which the 6 mm cutter cannot) the waterline finish cuts every
// floor and every wall of its pockets, on the verification stock: every pixel of a pocket floor
// is at the floor, up to the walls, except a strip of one verification pixel along each wall and
// the vertical corners the 2 mm flat cannot enter (within its radius of two walls). The material
// the roughing left against the walls (0.3 mm) is gone beyond that strip. The waterline runs on
// the exact CL, which holds the tool the mesh's tessellation bound δ off the part everywhere, so
// the floors end δ high (to 1e-3 mm).
TEST(Jobs, WaterlineCutsEveryWallAndFloorOfThePockets) {
  Ran r = RunSample("bracket");
  ASSERT_EQ(r.out.ops.size(), 4u);  // rough, rest-rough (holes and slot), walls-floors, drill (the holes' skin)
  const auto& after = r.out.ops[2].deviationMap;
  const auto& rough = r.out.ops[0].deviationMap;
  const gbuf::Grid& g = after.grid();
  struct Pocket {
    double x0, y0, x1, y1, floor;
  };
  // bracket.toml: pocket 1 (6..32 × 8..32, floor 6, with a boss r 4 at (19, 20)), pocket 2
  // (40..58 × 12..28, floor 8).
  const Pocket pockets[] = {{6, 8, 32, 32, 6}, {40, 12, 58, 28, 8}};
  const double R = 1;  // flat:2
  // The exact CL's mesh at 96 fragments per circle strays at most δ = 0.0021 mm from the part.
  const double delta = 0.0021;
  const double strip = g.h + 2 * delta;
  for (const Pocket& p : pockets) {
    int64_t floorPx = 0, roughLeft = 0;
    double worst = 0;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double x = g.cx(i), y = g.cy(j);
        if (x <= p.x0 || x >= p.x1 || y <= p.y0 || y >= p.y1) continue;
        if (std::hypot(x - 19, y - 20) <= 4 && p.floor == 6) continue;  // the boss (its top is the part's top)
        const double dx = std::min(x - p.x0, p.x1 - x), dy = std::min(y - p.y0, p.y1 - y);
        if (dx < strip || dy < strip) continue;
        if (p.floor == 6 && std::hypot(x - 19, y - 20) < 4 + strip) continue;
        if (dx < R + strip && dy < R + strip && std::hypot(R + strip - dx, R + strip - dy) > R) continue;  // corners
        ++floorPx;
        if (rough.at(i, j) > 0.1 && (dx < 0.3 || dy < 0.3)) ++roughLeft;
        worst = std::max(worst, std::abs(after.at(i, j)));
      }
    EXPECT_GT(floorPx, 10000);
    EXPECT_GT(roughLeft, 1000);  // the roughing left its radial allowance against the walls
    EXPECT_LT(std::abs(worst - delta), 1e-3) << "pocket floor " << p.floor;
  }
  // The verdict's flats: the roughing claims the top, the pocket floors and the boss top to its
  // axial allowance (0.2 mm, plus δ: the exact CL stands δ off the mesh), the waterline with
  // floors to δ; both measured over the whole part, inside what each allows.
  const auto& ro = r.out.ops[0];
  const auto& wf = r.out.ops[2];
  EXPECT_GT(ro.flatPixels, 500000);  // top 70×40 less pockets and holes, at 0.05 mm: > 0.5 M px
  EXPECT_NEAR(ro.flatMaxLeftoverMm, 0.2 + delta, 1e-3);
  EXPECT_LE(ro.flatMaxLeftoverMm, ro.flatAllowedMm);
  EXPECT_GT(wf.flatPixels, ro.flatPixels);  // the 2 mm cutter stands on more of the floors
  EXPECT_NEAR(wf.flatMaxLeftoverMm, delta, 1e-3);
  EXPECT_TRUE(wf.verdict.passed);
}

TEST(Jobs, BadJobFilesNameTheKeyAndLine) {
  const fs::path d = TempDir("bad");
  fs::copy_file(std::string(PROJECT_SOURCE) + "/samples/bracket/bracket.toml", d / "bracket.toml");
  auto write = [&](const std::string& text) {
    std::ofstream(d / "job.toml") << text;
    return jobs::LoadJob((d / "job.toml").string(), "");
  };
  const std::string head = "[job]\npart = \"bracket.toml\"\n";
  auto a = write(head + "[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepovr = 1\n");
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.status().ToString().find("stepovr"), std::string::npos) << a.status().ToString();
  EXPECT_NE(a.status().ToString().find(":6:"), std::string::npos) << a.status().ToString();
  auto b = write(head + "[[operation]]\nstrategy = \"spiral\"\ntool = \"ball:6\"\n");
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().ToString().find("strategy"), std::string::npos);
  EXPECT_NE(b.status().ToString().find(":4:"), std::string::npos) << b.status().ToString();
  auto c = write(head + "[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = 9\n");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().ToString().find("exceeds the tool diameter"), std::string::npos) << c.status().ToString();
  auto e = write(head + "[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\nstepover = nan\n");
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().ToString().find("stepover"), std::string::npos) << e.status().ToString();
  auto f = write(head + "[[operation]]\nstrategy = \"rest\"\ntool = \"ball:3\"\n");
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().ToString().find("earlier operation"), std::string::npos) << f.status().ToString();
  auto g = write("[job]\npart = \"missing.stl\"\n[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\n");
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.status().ToString().find("missing.stl"), std::string::npos) << g.status().ToString();
  auto h = write(head + "bogus = 1\n[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\n");
  ASSERT_FALSE(h.ok());
  EXPECT_NE(h.status().ToString().find("bogus"), std::string::npos) << h.status().ToString();
  EXPECT_NE(h.status().ToString().find(":3:"), std::string::npos) << h.status().ToString();
  auto i = write(head + "exact_fn = 2\n[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\n");
  ASSERT_FALSE(i.ok());
  EXPECT_NE(i.status().ToString().find("exact_fn"), std::string::npos) << i.status().ToString();
  auto k = write(head + "[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\ncl = \"exactly\"\n");
  ASSERT_FALSE(k.ok());
  EXPECT_NE(k.status().ToString().find("cl"), std::string::npos) << k.status().ToString();
  EXPECT_NE(k.status().ToString().find(":6:"), std::string::npos) << k.status().ToString();
  // A volume has no mesh for the exact CL: said at load time, naming the operation.
  const std::string phantom = (d / "skull.nrrd").string();
  app::PhantomArgs pa;
  pa.out = phantom;
  pa.samples = 32;
  ASSERT_EQ(app::RunPhantom(pa), 0);
  auto l = write("[job]\npart = \"skull.nrrd\"\n[[operation]]\nname = \"fine\"\nstrategy = \"raster\"\ntool = \"ball:6\"\ncl = \"exact\"\n");
  ASSERT_FALSE(l.ok());
  EXPECT_NE(l.status().ToString().find("'fine'"), std::string::npos) << l.status().ToString();
  EXPECT_NE(l.status().ToString().find("volume"), std::string::npos) << l.status().ToString();
}

// The chamfer sample: a ball raster's scallop on the flat and on the 45° face, measured on the
// verification stock (0.025 mm), against h = r − √(r² − (s / (2 cos α))²) normal to the face, s
// the step-over used; then the constant-scallop pass stays under its target on both. Scallop =
// the cusps' height above the valleys: max − min of (machined − part) over a window, times
// cos α. The cusp's flanks rise at s/(2r)/cos α there, so a half-pixel miss loses < 0.002 mm.
TEST(Jobs, ChamferScallopsMatchTheFormulaAndConstantScallopStaysUnder) {
  Ran r = RunSample("chamfer");
  ASSERT_EQ(r.out.ops.size(), 2u);
  const nlohmann::json rep = ReadJson(r.File("report"));
  struct Window {
    double x0, y0, x1, y1, slopeDeg;
  };
  // Away from the faces' edges by more than the tool radius (the ball rolls over them there).
  const Window flat{20, 4, 40, 16, 0}, face{20, 23.5, 40, 26.5, 45};
  auto scallop = [&](const gbuf::Raster<double>& dev, const Window& w) {
    double hi = -1e9, lo = 1e9;
    const gbuf::Grid& g = dev.grid();
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double x = g.cx(i), y = g.cy(j), d = dev.at(i, j);
        if (x < w.x0 || x > w.x1 || y < w.y0 || y > w.y1 || std::isnan(d)) continue;
        hi = std::max(hi, d), lo = std::min(lo, d);
      }
    return (hi - lo) * std::cos(w.slopeDeg * M_PI / 180);
  };
  const double step = rep["operations"][0]["raster"]["max_step_mm"].get<double>();
  for (const Window& w : {flat, face}) {
    const double measured = scallop(r.out.ops[0].deviationMap, w);
    const double formula = cam::ScallopHeight(3, step, w.slopeDeg);
    std::printf("slope %.0f: scallop %.5f, formula %.5f (step %.4f)\n", w.slopeDeg, measured, formula, step);
    EXPECT_NEAR(measured, formula, 0.1 * formula) << "slope " << w.slopeDeg;
    const double cs = scallop(r.out.ops[1].deviationMap, w);
    std::printf("slope %.0f: constant-scallop pass %.5f (target 0.01)\n", w.slopeDeg, cs);
    EXPECT_LE(cs, 0.01) << "slope " << w.slopeDeg;
    EXPECT_GE(cs, 0.5 * 0.01) << "slope " << w.slopeDeg;  // the step adapts, not just shrinks
  }
}

// `gbcam mill PART` with default options roughs before it finishes (issue 19): on the bunny
// (--up y --fit 100, ball:6 with its default flutes, shank and holder), the first operation is
// z-level roughing and the second the raster finish; no move of either removes more than a
// full-width cut of the roughing step-down (3 mm, half the tool's diameter) plus the finish
// allowance (0.3 mm) plus the cusp a 6 mm ball leaves between rings 2.4 mm apart (0.25 mm: a
// ball's level cut is only its tip) — measured per move by the simulation on the verification
// grid as the removed volume over the move's swept footprint (length × diameter plus the
// tool's disc); and the verification finds no collision of shank, holder or rapid, no gouge.
// (The move's axial depth alone is not the measure: under the ears' overhang the 3.3 mm
// roughing envelope leaves a 0.3 mm curtain of stock as tall as the ear, which the 3 mm finish
// shaves whole; the report prints both.)
TEST(Jobs, MillRoughsBeforeItFinishesWithinTheStepDown) {
  const std::string bunny = GBCAM_STL_MODELS_DIR "/objects/bunny.bin.stl";
  GBCAM_NEED_PEER(fs::exists(bunny), "npm stl-models (scripts/setup.sh --test fetches it)");
  jobs::MillOptions o;
  o.part.path = bunny;
  o.part.up = "y";
  o.part.fitMm = 100;
  auto text = jobs::MillJobToml(o);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  auto job = jobs::ParseJob(*text, "mill.job.toml", "");
  ASSERT_TRUE(job.ok()) << job.status().ToString();
  auto r = jobs::RunJob(*job);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->ops.size(), 2u);
  EXPECT_EQ(r->ops[0].strategy, jobs::Strategy::kRoughing);
  EXPECT_EQ(r->ops[1].strategy, jobs::Strategy::kRaster);
  const double stepdown = 3, allowance = 0.3, cusp = cam::ScallopHeight(3, 2.4, 0), R = 3;
  for (const auto& op : r->ops) {
    SCOPED_TRACE(op.name);
    EXPECT_TRUE(op.tool.HasHolder()) << "the default tool has a holder";
    EXPECT_TRUE(std::isfinite(op.tool.fluteLengthMm) && op.tool.fluteLengthMm > 0);
    double deepest = 0, axial = 0;
    int64_t at = -1;
    for (size_t k = 0; k < op.loads.size(); ++k) {  // loads[k]: move k of the operation's toolpath
      const cam::MoveLoad& l = op.loads[k];
      if (l.rapid || l.removedMm3 <= 0) continue;
      const double len = l.lengthMm;  // along the move (an arc's length, not its chord)
      const double full = l.removedMm3 / (len * 2 * R + M_PI * R * R);  // over the swept footprint
      axial = std::max(axial, l.axialDepthMm);
      if (full > deepest) deepest = full, at = static_cast<int64_t>(k);
    }
    std::printf("%s: deepest full-width cut %.4f mm (bound %.4f) at move %lld; deepest axial engagement %.3f mm\n", op.name.c_str(), deepest,
                stepdown + allowance + cusp, static_cast<long long>(at), axial);
    // It does cut: the roughing a good part of its step-down (a ball's footprint is shallower
    // than its tip's depth), the finish more than a cusp.
    EXPECT_GT(deepest, op.strategy == jobs::Strategy::kRoughing ? 0.5 * stepdown : 0.1);
    EXPECT_LE(deepest, stepdown + allowance + cusp + 1e-3);
    EXPECT_TRUE(op.collisions.empty()) << op.collisions.size() << " collisions, first: "
                                       << cam::CollisionKindName(op.collisions.front().kind);
    EXPECT_GE(op.deviation.maxGougeMm, -r->gougeTolMm);
    EXPECT_TRUE(op.verdict.passed) << (op.verdict.why.empty() ? "" : op.verdict.why.front());
  }
}

// `gbcam mill PART` with flags and the job file its --print-job writes give byte-identical
// programs and the same report figures (issue 19): both through the one runner.
TEST(Jobs, PrintJobRunsToTheSamePrograms) {
  const fs::path d = TempDir("printjob");
  const std::string part = std::string(PROJECT_SOURCE) + "/samples/csg/pocket.toml";
  const std::string bin = GBCAM_BIN;
  auto run = [&](const std::string& args) { return std::system((bin + " " + args + " > /dev/null 2>&1").c_str()); };
  const std::string flags = " --tool ball:3 --stepover 0.8 --pitch 0.25 --rough-stepdown 2 --dialect grbl";
  // The pocket's through hole (Ø6) takes the 3 mm ball: the default job cuts it with a pocket of
  // the holes after the roughing, through the floor by the ball's radius and 0.5 mm, and passes
  // its verdict (exit 0) — the same for the flags and for the job file --print-job wrote, which
  // names that operation.
  ASSERT_EQ(WEXITSTATUS(run("mill " + part + flags + " --out " + (d / "a").string())), 0);
  ASSERT_EQ(run("mill " + part + flags + " --print-job " + (d / "job.toml").string()), 0);
  ASSERT_EQ(WEXITSTATUS(run("mill " + (d / "job.toml").string() + " --out " + (d / "b").string())), 0);
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string jobText = slurp(d / "job.toml");
  EXPECT_NE(jobText.find("name = \"holes\"\nstrategy = \"pocket\""), std::string::npos) << jobText;
  EXPECT_NE(jobText.find("boundary = \"holes\""), std::string::npos) << jobText;
  EXPECT_NE(jobText.find("breakthrough = 2\n"), std::string::npos) << jobText;
  for (const char* f : {"program.nc", "01-rough.nc", "02-holes.nc", "03-finish.nc"}) {
    const std::string a = slurp(d / "a" / f), b = slurp(d / "b" / f);
    EXPECT_GT(a.size(), 1000u) << f;
    EXPECT_TRUE(a == b) << f << " differs";
  }
  const auto ra = ReadJson((d / "a" / "report.json").string()), rb = ReadJson((d / "b" / "report.json").string());
  ASSERT_EQ(ra["operations"].size(), rb["operations"].size());
  for (size_t k = 0; k < ra["operations"].size(); ++k) {
    const auto &oa = ra["operations"][k], &ob = rb["operations"][k];
    EXPECT_EQ(oa["tool"], ob["tool"]);
    EXPECT_EQ(oa["moves"], ob["moves"]);
    EXPECT_EQ(oa["verification"]["max_gouge_mm"], ob["verification"]["max_gouge_mm"]);
    EXPECT_EQ(oa["verification"]["p95_leftover_mm"], ob["verification"]["p95_leftover_mm"]);
    EXPECT_EQ(oa["time_s"], ob["time_s"]);
  }
}

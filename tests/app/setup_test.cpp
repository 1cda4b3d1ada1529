// The job's setup (issue 24, item 1): [setup] keys read, checked and written back; program zero
// at a point of the stock or the part; the work offset in the program; a sample job per machine
// profile, run by the command line and accepted by LinuxCNC's rs274 with that offset set in its
// parameter file; and no output folder left behind by a run that fails.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "../peers.h"
#include "../rs274.h"
#include "jobs/helix_fit.h"
#include "jobs/job.h"
#include "postproc/gcode_reader.h"

#include "cli_util.h"

namespace fs = std::filesystem;

namespace {

using clitest::Result;
using clitest::Slurp;

Result Gbcam(const std::string& args) { return clitest::Run(args, GBCAM_BIN, "gbcam-setup"); }

fs::path TempDir(const std::string& name) { return clitest::FreshPath("gbcam-setup", name); }

const std::string kSamples = std::string(PROJECT_SOURCE) + "/samples/";

}  // namespace

// Each origin is the corner or centre of the box it names, by hand: stock (0..100, 0..50,
// −10..5), part (10..90, 5..45, −10..0).
TEST(Setup, OriginPointsAreTheNamedPointsOfTheBox) {
  const std::array<double, 6> stock{0, 0, -10, 100, 50, 5}, part{10, 5, -10, 90, 45, 0};
  struct Case {
    const char* name;
    std::array<double, 3> want;
  };
  for (const Case& c : {Case{"model", {0, 0, 0}}, Case{"stock-corner", {0, 0, 5}}, Case{"stock-front-left-bottom", {0, 0, -10}},
                        Case{"stock-back-right", {100, 50, 5}}, Case{"stock-front-right-top", {100, 0, 5}},
                        Case{"stock-back-left", {0, 50, 5}}, Case{"stock-centre", {50, 25, 5}},
                        Case{"part-centre-top", {50, 25, 0}}, Case{"part-center-bottom", {50, 25, -10}},
                        Case{"part-corner", {10, 5, 0}}}) {
    auto p = jobs::OriginPoint(c.name, stock, part);
    ASSERT_TRUE(p.ok()) << c.name << ": " << p.status().ToString();
    EXPECT_EQ(*p, c.want) << c.name;
  }
  for (const char* bad : {"corner", "stock", "stock-middle", "part-centre-up", "stock-top"})
    EXPECT_FALSE(jobs::OriginPoint(bad, stock, part).ok()) << bad;
}

TEST(Setup, TheSetupTableIsReadCheckedAndWrittenBack) {
  const std::string head = "[job]\nname = \"s\"\npart = \"builtin:relief\"\npitch = 0.5\n";
  const std::string ops = "\n[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\n";
  auto job = jobs::ParseJob(head + "[setup]\nwork_offset = \"G57\"\norigin = \"stock-back-right-bottom\"\nretract = 2.5\n"
                                   "park = false\ncoolant = \"mist\"\n" + ops + "coolant = \"flood\"\n",
                            "setup.toml");
  ASSERT_TRUE(job.ok()) << job.status().ToString();
  EXPECT_EQ(job->setup.workOffset, 4);
  EXPECT_EQ(job->setup.origin, "stock-back-right-bottom");
  EXPECT_EQ(job->setup.retractMm, 2.5);
  EXPECT_FALSE(job->setup.park);
  EXPECT_EQ(job->setup.coolant, "mist");
  EXPECT_EQ(job->ops[0].coolant, "flood");
  // Written back, every key explicit, the same job.
  auto again = jobs::ParseJob(jobs::JobToml(*job), "again.toml");
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(again->setup.workOffset, 4);
  EXPECT_EQ(again->setup.origin, job->setup.origin);
  EXPECT_EQ(again->setup.retractMm, 2.5);
  EXPECT_EQ(again->setup.coolant, "mist");
  EXPECT_EQ(again->ops[0].coolant, "flood");
  // Bad values name the file, line and key.
  struct Bad {
    std::string text, what;
    int line;
  };
  for (const Bad& b : {Bad{"[setup]\nwork_offset = \"G60\"\n", "work_offset", 6}, Bad{"[setup]\norigin = \"stock-middle\"\n", "stock-middle", 6},
                       Bad{"[setup]\nretract = -1\n", "retract", 6}, Bad{"[setup]\nspeed = 1\n", "speed", 6}}) {
    auto r = jobs::ParseJob(head + b.text + ops, "bad.toml");
    ASSERT_FALSE(r.ok()) << b.text;
    EXPECT_NE(r.status().message().find(b.what), std::string::npos) << r.status().ToString();
    EXPECT_EQ(r.status().loc().line, b.line) << r.status().ToString();
  }
}

// The acceptance runs: each machine's sample job (the bracket in G55, program zero on the stock)
// through `gbcam mill`, its program read by rs274 with G55 set 100 / 50 / −200 mm from machine
// zero: accepted, in G55, and the first cut where the origin puts it.
TEST(Setup, EachMachinesSampleJobRunsInG55AndRs274TakesIt) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const char* var = "5220 1\n5241 3.937007874015748\n5242 1.968503937007874\n5243 -7.874015748031496\n";
  for (const std::string m : {"router-600", "haas-vf2", "cnc3018"}) {
    SCOPED_TRACE(m);
    const fs::path out = TempDir(m);
    const Result r = Gbcam("mill " + kSamples + "setup/" + m + ".toml --out " + out.string());
    ASSERT_EQ(r.rc, 0) << r.err << r.out;
    const std::string program = (out / "program.nc").string();  // grbl and Haas programs are .nc
    ASSERT_TRUE(fs::exists(program)) << r.out;
    const std::string text = Slurp(program);
    EXPECT_NE(text.find("G55"), std::string::npos);
    // helical_arcs: the roughing's helix entries are G2/G3 moves that change Z.
    bool helix = false;
    {
      std::istringstream lines(text);
      const std::regex g23(R"(^(N\d+ )?(G17 )?G[23] .*Z)");
      for (std::string l; std::getline(lines, l);) helix = helix || std::regex_search(l, g23);
    }
    EXPECT_TRUE(helix) << "no helical arc in " << program;
    // One tool for both operations: one change (grbl: one pause for it).
    if (m == "haas-vf2") {
      ASSERT_NE(text.find("T1 M6"), std::string::npos);
      EXPECT_EQ(text.find("T1 M6"), text.rfind("T1 M6")) << "the second operation changes no tool";
    }
    std::string forRs274;
    std::istringstream in(text);
    for (std::string l; std::getline(in, l);)
      if (l.rfind("O", 0) != 0) forRs274 += l + "\n";
    const fs::path copy = out / "for-rs274.ngc";
    std::ofstream(copy) << forRs274;
    const rs274::Run run = rs274::Execute(copy.string(), var);
    EXPECT_EQ(run.rc, 0) << run.errors;
    EXPECT_EQ(run.errors, "");
    ASSERT_GE(run.coordinateSystems.size(), 2u);
    EXPECT_EQ(run.coordinateSystems[1], 2);
    // Program coordinates: the stock's top is Z0 (origin ...-top), so no feed goes above the
    // retract plane's 5 mm clearance and every cut is at or below Z0 + the allowance.
    double minZ = 1e9, maxFeedZ = -1e9;
    for (const auto& mv : run.motions.moves())
      if (auto* f = std::get_if<toolpath::Feed>(&mv)) {
        minZ = std::min(minZ, f->to.z);
        maxFeedZ = std::max(maxFeedZ, f->to.z);
      }
    EXPECT_LE(maxFeedZ, 1.0 + 1e-9);    // feeds start at most the retract (1 mm) above the stock top
    // The stock is 13 mm tall; the drill's tip goes through its floor by the 118° point's length
    // (2.5 / tan 59° = 1.502 mm), so the holes are cut through to their full diameter.
    // (the drill operation adds up to a verification pixel, 0.25 mm, of clearance below that).
    const double through = -13.0 - 2.5 / std::tan(59.0 * M_PI / 180.0);
    EXPECT_LE(minZ, through + 1e-6);
    EXPECT_GE(minZ, through - 0.25 - 1e-6);
    fs::remove_all(out);
  }
}

// A run that fails (here: the post refuses 30 000 rpm on the 10 000 rpm cnc3018) leaves no
// output folder, for a job file and for `demo`.
TEST(Setup, ARunThatFailsLeavesNoFolder) {
  const fs::path dir = TempDir("fails");
  fs::create_directories(dir);
  const fs::path job = dir / "job.toml";
  std::ofstream(job) << "[job]\npart = \"builtin:relief\"\npitch = 2.5\nmachine = \"cnc3018\"\n"
                        "[[operation]]\nstrategy = \"raster\"\ntool = \"ball:6\"\nrpm = 30000\nfeed = 800\nplunge_feed = 300\n";
  const fs::path out = dir / "out";
  const Result r = Gbcam("mill " + job.string() + " --out " + out.string());
  EXPECT_EQ(r.rc, 1) << r.err;
  EXPECT_NE(r.err.find("30000 rpm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out)) << "a failed run left " << out;
  fs::remove_all(dir);
}

// A roughing helix as the strategy samples it (48 points a turn, 1.2 mm radius, 0.4 mm a turn
// down, two turns, then a level turn): G2/G3 helices of 180° each that pass through every point
// they replace (the helix by hand: centre + r·(cos θ, sin θ), z linear in θ); a chain with one
// point 1 µm off the circle is not a sampled helix there, and stays straight.
TEST(Setup, SampledHelicesBecomeHelicalArcs) {
  const double cx = 10, cy = 5, r = 1.2, z0 = 3, pitch = 0.4;
  const int per = 48, turns = 2;
  auto at = [&](int k) {
    const double a = 2 * M_PI * k / per;
    return toolpath::Point3{cx + r * std::cos(a), cy + r * std::sin(a), z0 - pitch * k / per};
  };
  toolpath::Toolpath tp(at(0));
  for (int k = 1; k <= turns * per; ++k) tp.Add(toolpath::Feed{at(k), 400});
  int64_t replaced = 0;
  const toolpath::Toolpath fit = jobs::FitHelices(tp, 0.005, &replaced);
  EXPECT_EQ(replaced, turns * per);
  ASSERT_EQ(fit.size(), static_cast<size_t>(2 * turns));  // 180° each
  toolpath::Point3 from = fit.start();
  for (size_t i = 0; i < fit.size(); ++i) {
    const auto& a = std::get<toolpath::Arc>(fit.moves()[i]);
    EXPECT_FALSE(a.clockwise);
    EXPECT_NEAR(a.center.x, cx, 1e-9);
    EXPECT_NEAR(a.center.y, cy, 1e-9);
    const toolpath::Point3 want = at(static_cast<int>((i + 1) * per / 2));
    EXPECT_NEAR(a.to.x, want.x, 1e-12);
    EXPECT_NEAR(a.to.y, want.y, 1e-12);
    EXPECT_NEAR(a.to.z, want.z, 1e-12);
    EXPECT_NEAR(toolpath::ArcSweep(from, a), M_PI, 1e-9);
    from = a.to;
  }
  // The sagitta of one 7.5° chord on 1.2 mm is 2.57 µm: with a tolerance under it, no arc.
  EXPECT_EQ(jobs::FitHelices(tp, 0.002).size(), tp.size());
  // One point 1 µm off (radially): the helix is split around it, that point kept as a line end.
  toolpath::Toolpath bent(at(0));
  for (int k = 1; k <= per; ++k) {
    toolpath::Point3 p = at(k);
    if (k == 20) p.x += 1e-3 * std::cos(2 * M_PI * k / per), p.y += 1e-3 * std::sin(2 * M_PI * k / per);
    bent.Add(toolpath::Feed{p, 400});
  }
  const toolpath::Toolpath b = jobs::FitHelices(bent, 0.005);
  bool kept = false;
  for (const auto& m : b.moves())
    if (auto* f = std::get_if<toolpath::Feed>(&m)) kept = kept || std::fabs(f->to.x - (at(20).x + 1e-3 * std::cos(2 * M_PI * 20 / per))) < 1e-12;
  EXPECT_TRUE(kept);
  EXPECT_LT(b.size(), bent.size());  // the rest still fitted
}

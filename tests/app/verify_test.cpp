// gbcam verify as a user runs it: the pocket sample removes its analytic volume, feed control
// on the roughing sample keeps the load on target and writes a program LinuxCNC's rs274 runs,
// a gouge and a shank collision are reported with their program lines (exit 3), a saved stock
// carries on where the first program stopped, and bad input fails with one line.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../compare.h"
#include "../peers.h"
#include "../rs274.h"
#include "../test_meshes.h"
#include "gbuf/image_io.h"
#include "gbuf/mesh_io.h"
#include "postproc/gcode_reader.h"

#include "cli_util.h"

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

using clitest::Result;
using clitest::Slurp;

Result Gbcam(const std::string& args) { return clitest::Run(args, GBCAM_BIN, "gbcam-verify-test"); }

fs::path TempDir(const std::string& name) { return clitest::TempDir("gbcam-verify-test", name); }

Json Report(const fs::path& dir) { return Json::parse(Slurp(dir / "report.json")); }

const std::string kSamples = std::string(PROJECT_SOURCE) + "/samples/programs/";

}  // namespace

TEST(Verify, PocketSampleRemovesTheAnalyticVolume) {
  const fs::path dir = TempDir("pocket");
  const Result r = Gbcam("verify " + kSamples + "pocket.ngc --stock box:0,0,0,50,40,10 --tool flat:6 --pitch 0.05 --out " +
                         dir.string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const Json j = Report(dir);
  // Walls X7..43 Y7..33 with R3 corners, 5 mm deep: 5·(30·20 + 2·3·(30 + 20) + 9π).
  const double want = 5.0 * (600 + 300 + 9 * M_PI);
  EXPECT_NEAR(j["removed_volume_mm3"].get<double>(), want, want * 0.005);
  EXPECT_NEAR(j["removed_volume_mm3"].get<double>(), want, want * 1e-4);
  EXPECT_TRUE(j["passed"].get<bool>());
  EXPECT_TRUE(j["collisions"].empty());
  EXPECT_TRUE(j["max_gouge_mm"].is_null()) << "no part given";
  // Acceleration only adds time; the naive figure is length / feed.
  EXPECT_GT(j["cycle_time_s"].get<double>(), j["naive_cycle_time_s"].get<double>());
  for (const char* f : {"machined.png", "stock.exr", "loads.csv", "load.svg", "report.json"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  // One CSV row per motion move; the volumes add up to the total.
  std::istringstream csv(Slurp(dir / "loads.csv"));
  std::string line;
  std::getline(csv, line);
  double sum = 0;
  int rows = 0;
  while (std::getline(csv, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) f.push_back(c);
    ASSERT_EQ(f.size(), 16u) << line;
    sum += std::stod(f[8]);
    ++rows;
  }
  auto read = postproc::ReadGcode(Slurp(kSamples + "pocket.ngc"), "pocket.ngc");
  ASSERT_TRUE(read.ok());
  int motions = 0;
  for (const toolpath::Move& m : read->toolpath.moves()) motions += toolpath::IsMotion(m) ? 1 : 0;
  EXPECT_EQ(rows, motions);
  EXPECT_NEAR(sum, j["removed_volume_mm3"].get<double>(), 1e-3);
}

// --origin: a program in its own coordinates (zero where a machinist set the work offset) is
// verified on a stock that lies elsewhere in the part's coordinates. The pocket sample (zero at
// its stock's front-left bottom corner) on the same stock moved to (-100, -200, -10) must remove
// the same closed-form volume, whether the zero is given as a point or by name; without --origin
// every move lies beside the moved stock and removes nothing.
TEST(Verify, OriginPlacesAProgramInItsOwnCoordinatesOnTheStock) {
  const std::string stock = " --stock box:-100,-200,-10,-50,-160,0 --tool flat:6 --pitch 0.05 --out ";
  const double want = 5.0 * (600 + 300 + 9 * M_PI);  // as PocketSampleRemovesTheAnalyticVolume
  for (const std::string origin : {"-100,-200,-10", "stock-corner-bottom", "stock-front-left-bottom"}) {
    const fs::path dir = TempDir("origin");
    const Result r = Gbcam("verify " + kSamples + "pocket.ngc --origin " + origin + stock + dir.string());
    ASSERT_EQ(r.rc, 0) << origin << ": " << r.err;
    const Json j = Report(dir);
    EXPECT_NEAR(j["removed_volume_mm3"].get<double>(), want, want * 1e-4) << origin;
    EXPECT_TRUE(j["collisions"].empty()) << origin;
    EXPECT_EQ(j["program"]["zero_in_part_mm"], Json::array({-100.0, -200.0, -10.0})) << origin;
    EXPECT_EQ(j["program"]["origin"], origin);
  }
  const fs::path dir = TempDir("origin");
  const Result none = Gbcam("verify " + kSamples + "pocket.ngc" + stock + dir.string());
  ASSERT_EQ(none.rc, 0) << none.err;
  EXPECT_EQ(Report(dir)["removed_volume_mm3"].get<double>(), 0.0) << "without --origin the moves miss the stock";
  // What an origin needs, said in one line naming the value.
  for (const auto& [args, want] : std::vector<std::pair<std::string, std::string>>{
           {"--origin 1,2" + stock, "--origin '1,2'"},
           {"--origin 1,2,nan" + stock, "--origin '1,2,nan'"},
           {"--origin part-centre" + stock, "needs --part"},
           {"--origin stock-middle" + stock, "names no point"}}) {
    const fs::path bad = TempDir("origin-bad");
    fs::remove_all(bad);
    const Result r = Gbcam("verify " + kSamples + "pocket.ngc " + args + bad.string());
    EXPECT_EQ(r.rc, 1) << args;
    EXPECT_NE(r.err.find(want), std::string::npos) << args << ": " << r.err;
    EXPECT_FALSE(fs::exists(bad)) << "a refused run leaves no folder";
  }
  // A mesh stock has no corners to name.
  const fs::path mesh = TempDir("origin-mesh");
  std::ofstream(mesh / "stock.stl") << "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                                       "endloop\nendfacet\nendsolid s\n";
  const Result m = Gbcam("verify " + kSamples + "pocket.ngc --origin stock-corner --stock " + (mesh / "stock.stl").string() +
                         " --tool flat:6 --pitch 0.05 --out " + (mesh / "out").string());
  EXPECT_EQ(m.rc, 1);
  EXPECT_NE(m.err.find("needs a box stock"), std::string::npos) << m.err;
}

TEST(Verify, FeedControlOnTheRoughingSampleStaysOnTargetAndRs274RunsIt) {
  const fs::path dir = TempDir("rough");
  const Result r = Gbcam("verify " + kSamples + "roughing.ngc --stock box:0,0,0,60,40,10 --tool 1=flat:10,flutes=2 " +
                         "--pitch 0.1 --feed-control mrr=6000 --min-feed 50 --max-feed 3000 --air-feed 4000 --out " +
                         dir.string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const Json j = Report(dir);
  const Json& fc = j["feed_control"];
  const Json& re = fc["rescheduled"];
  // ±15 % of the target on ≥ 90 % of the cutting time, measured on the rescheduled program read
  // back from its G-code — per move and on pieces a quarter of the schedule's.
  EXPECT_GE(re["load_on_target"]["fraction_per_move"].get<double>(), 0.9);
  EXPECT_GE(re["load_on_target"]["fraction_fine"].get<double>(), 0.9);
  EXPECT_LT(fc["on_target_as_programmed"]["fraction_fine"].get<double>(), 0.5);
  EXPECT_NEAR(re["removed_volume_mm3"].get<double>(), j["removed_volume_mm3"].get<double>(), 1e-6 * 14400);
  EXPECT_NEAR(j["removed_volume_mm3"].get<double>(), 14400, 14400 * 1e-4);  // 60 × 40 × 6
  EXPECT_TRUE(re["passed"].get<bool>());
  const std::string svg = Slurp(dir / "load.svg");
  EXPECT_GE(std::count(svg.begin(), svg.end(), '\n'), 5);
  EXPECT_NE(svg.find("<polyline"), std::string::npos);
  // LinuxCNC's interpreter runs the rescheduled program and makes the moves we verified.
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const rs274::Run run = rs274::Execute((dir / "rescheduled.ngc").string());
  ASSERT_EQ(run.rc, 0) << run.errors;
  EXPECT_TRUE(run.errors.empty()) << run.errors;
  auto ours = postproc::ReadGcode(Slurp(dir / "rescheduled.ngc"), "rescheduled.ngc");
  ASSERT_TRUE(ours.ok());
  cmp::Tolerance tol;
  tol.mm = 1e-4;
  tol.feed = 0.05;  // rs274 prints feeds with 4 decimals of mm/min, the program holds 1
  tol.commandedAxesOnly = true;  // rs274 starts at the origin; the first retract names Z only
  cmp::ExpectSame(rs274::Motions(ours->toolpath), run.motions, tol);
}

// On a grbl machine the rescheduled program changes tools by hand (M0, no T word): read back, it
// is still verified with the tool that cuts each move.
TEST(Verify, FeedControlOnAGrblMachine) {
  const fs::path dir = TempDir("grbl");
  const Result r = Gbcam("verify " + kSamples + "roughing.ngc --stock box:0,0,0,60,40,10 --tool 1=flat:10,flutes=2 " +
                         "--pitch 0.1 --machine cnc3018 --feed-control mrr=3000 --out " + dir.string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const std::string prog = Slurp(dir / "rescheduled.nc");
  EXPECT_EQ(prog.find("M6"), std::string::npos);
  EXPECT_NE(prog.find("M0"), std::string::npos);
  const Json j = Report(dir);
  const Json& re = j["feed_control"]["rescheduled"];
  EXPECT_GE(re["load_on_target"]["fraction_fine"].get<double>(), 0.9);
  EXPECT_NEAR(re["removed_volume_mm3"].get<double>(), 14400, 14400 * 1e-4);
  EXPECT_EQ(re["operations"].size(), 1u);
  EXPECT_EQ(re["operations"][0]["tool"], 1);
  for (const Json& m : {j["machine"]}) EXPECT_EQ(m["lookahead_blocks"], 15);
}

TEST(Verify, GougeAndShankCollisionNameTheirLines) {
  const fs::path dir = TempDir("gouge");
  // Part: a plate with its top at Z5. Program: passes at Z6, one dips to Z4.5 (line 6).
  const std::string part = (dir / "plate.stl").string();
  ASSERT_TRUE(gbuf::WriteStlBinary(testmesh::Box({0, 0, 0}, {50, 40, 5}), part).ok());
  const std::string prog = (dir / "p.ngc").string();
  std::ofstream(prog) << "G21 G90\nS9000 M3\nG0 X-5 Y10 Z6\nG1 X55 F600\nG0 Y20\nG1 X25 Z4.5\nG1 X-5 Z6\nG0 Z20\nM30\n";
  const Result r = Gbcam("verify " + prog + " --part " + part + " --stock box:0,0,0,50,40,10 --tool ball:6,flute=2 " +
                         "--pitch 0.1 --out " + dir.string());
  EXPECT_EQ(r.rc, 3) << r.err;
  EXPECT_NE(r.err.find("verification failed"), std::string::npos);
  const Json j = Report(dir);
  EXPECT_FALSE(j["passed"].get<bool>());
  // The ball's bottom dips to 0.5 below the plate at (25, 20); the nearest pixel centre is
  // 0.05 mm off in x and y, where the tool is ~0.002 mm higher.
  EXPECT_NEAR(j["max_gouge_mm"].get<double>(), -0.5, 0.005);
  EXPECT_NEAR(j["gouges"][0]["at"][0].get<double>(), 25, 0.1);
  EXPECT_NEAR(j["gouges"][0]["at"][1].get<double>(), 20, 0.1);
  EXPECT_EQ(j["gouges"][0]["line"].get<int>(), 6);
  // 2 mm of flutes: at Z6 in a 10 mm block the shank meets 2 mm of material (line 4), at Z4.5
  // 3.5 mm (line 6).
  bool line4 = false, line6 = false;
  for (const Json& c : j["collisions"]) {
    EXPECT_EQ(c["kind"], "shank");
    if (c["line"] == 4) line4 = std::fabs(c["depth_mm"].get<double>() - 2) < 1e-9;
    if (c["line"] == 6) line6 = std::fabs(c["depth_mm"].get<double>() - 3.5) < 0.01;
  }
  EXPECT_TRUE(line4 && line6) << j["collisions"].dump();
  EXPECT_TRUE(fs::exists(dir / "deviation.png"));
}

TEST(Verify, SavedStockCarriesOnWhereTheFirstProgramStopped) {
  const fs::path dir = TempDir("saved");
  const std::string text = Slurp(kSamples + "roughing.ngc");
  // The sample's two levels as two programs, each complete.
  const size_t cut = text.find("G0 X-10 Y2\nG0 Z4");
  ASSERT_NE(cut, std::string::npos);
  std::ofstream(dir / "a.ngc") << text.substr(0, cut) << "M5\nM30\n";
  std::ofstream(dir / "b.ngc") << "G21 G90 G17 G94\nT1 M6\nS10000 M3\nG0 Z20\n" << text.substr(cut);
  const std::string tool = " --tool 1=flat:10 --pitch 0.1 ";
  ASSERT_EQ(Gbcam("verify " + (dir / "a.ngc").string() + " --stock box:0,0,0,60,40,10" + tool + "--out " + (dir / "a").string()).rc, 0);
  const Result b = Gbcam("verify " + (dir / "b.ngc").string() + " --stock " + (dir / "a" / "stock.exr").string() +
                         " --tool 1=flat:10 --stock-floor 0 --out " + (dir / "b").string());
  ASSERT_EQ(b.rc, 0) << b.err;
  ASSERT_EQ(Gbcam("verify " + kSamples + "roughing.ngc --stock box:0,0,0,60,40,10" + tool + "--out " + (dir / "all").string()).rc, 0);
  const double va = Report(dir / "a")["removed_volume_mm3"], vb = Report(dir / "b")["removed_volume_mm3"],
               vall = Report(dir / "all")["removed_volume_mm3"];
  EXPECT_NEAR(va, 7200, 7200 * 1e-4);
  EXPECT_NEAR(va + vb, vall, vall * 1e-9);  // the saved stock keeps the double (value + residual)
  auto sb = gbuf::ReadPlaneExr((dir / "b" / "stock.exr").string(), "stock");
  auto sall = gbuf::ReadPlaneExr((dir / "all" / "stock.exr").string(), "stock");
  ASSERT_TRUE(sb.ok() && sall.ok());
  ASSERT_EQ(sb->values().size(), sall->values().size());
  for (size_t i = 0; i < sb->values().size(); ++i) {
    if (sb->values()[i] != sall->values()[i]) {
      ASSERT_NEAR(sb->values()[i], sall->values()[i], 1e-12);
    }
  }
  // A pitch that does not match the saved stock is refused, naming the right one.
  const Result bad = Gbcam("verify " + (dir / "b.ngc").string() + " --stock " + (dir / "a" / "stock.exr").string() +
                           " --tool 1=flat:10 --pitch 0.2 --out " + (dir / "c").string());
  EXPECT_EQ(bad.rc, 1);
  EXPECT_NE(bad.err.find("--pitch 0.1"), std::string::npos) << bad.err;
}

TEST(Verify, BadInputGivesOneLineError) {
  const fs::path dir = TempDir("bad");
  const std::string prog = (dir / "p.ngc").string();
  std::ofstream(prog) << "G21 G90\nT1 M6\nG0 X0 Y0 Z5\nT2 M6\nG0 X1\nM30\n";
  const std::string syntax = (dir / "s.ngc").string();
  std::ofstream(syntax) << "G21 G90\nG1 X5 Y5 F100\nG1 X10 Q\n";
  const std::string ok = " --stock box:0,0,0,10,10,5 --pitch 0.5 --out " + (dir / "o").string();
  struct Case {
    std::string args, needle;
  };
  for (const Case& c : std::vector<Case>{
           {"verify " + prog + " --tool 1=ball:6" + ok, "line 4: tool T2"},
           {"verify " + syntax + " --tool ball:6" + ok, "s.ngc:3:"},
           {"verify " + prog + " --tool ball:6 --stock box:0,0,0,10,10 --pitch 1 --out x", "six numbers"},
           {"verify " + prog + " --tool ball:6 --stock box:0,0,0,10,10,5,99 --pitch 1 --out x", "six numbers"},
           {"verify " + prog + " --tool foo:1:2:3:4" + ok, "unknown tool kind 'foo'"},
           {"verify " + prog + " --tool ball:6 --stock cylinder:5 --pitch 1 --out x", "--stock 'cylinder:5'"},
           {"verify " + prog + " --tool ball:6 --stock box:0,0,0,10,10,5 --out x", "--pitch"},
           {"verify " + prog + " --tool 1=cone:6" + ok, "unknown tool kind 'cone'"},
           {"verify " + prog + " --tool ball:6,flute=-2" + ok, "flute"},
           {"verify " + prog + " --tool ball:6 --feed-control fast" + ok, "--feed-control 'fast'"},
           {"verify " + prog + " --tool ball:6 --feed-control mrr=100 --min-feed 500 --max-feed 100" + ok, "--min-feed"},
           {"verify /nonexistent.ngc --tool ball:6" + ok, "/nonexistent.ngc"},
           {"verify " + prog + " --tool ball:6 --part /nonexistent.stl" + ok, "/nonexistent.stl"},
       }) {
    const Result r = Gbcam(c.args);
    EXPECT_EQ(r.rc, 1) << c.args << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
  }
}

// A ball raster over part of a plate: the leftover maximum is the uncut stock (1 mm); the
// scallop is the cusp between passes 1 mm apart, R − √(R² − d²) at the pixel centres' largest
// distance d = 0.45 mm from a pass (centres at 0.05 + 0.1k, passes at whole mm).
TEST(Verify, ScallopIsTheCuspBetweenPassesNotUncutStock) {
  const fs::path dir = TempDir("scallop");
  const std::string part = (dir / "plate.stl").string();
  ASSERT_TRUE(gbuf::WriteStlBinary(testmesh::Box({0, 0, 0}, {40, 30, 5}), part).ok());
  std::ostringstream p;
  p << "G21 G90\nS9000 M3\nG0 X-5 Y0 Z5\n";
  for (int y = 0; y <= 15; ++y) p << "G1 X" << (y % 2 ? -5 : 45) << " Y" << y << " F800\nG1 Y" << y + 1 << "\n";
  p << "G0 Z20\nM30\n";
  const std::string prog = (dir / "p.ngc").string();
  std::ofstream(prog) << p.str();
  const Result r = Gbcam("verify " + prog + " --part " + part + " --stock box:0,0,0,40,40,6 --tool ball:6 --pitch 0.1 --out " +
                         dir.string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const Json j = Report(dir);
  EXPECT_NEAR(j["max_leftover_mm"].get<double>(), 1, 1e-9);
  // Cut pixels farther than R from the uncut part (y > 19): y up to ~16 over 40 mm.
  EXPECT_GT(j["scallop"]["pixels"].get<int>(), 50000);
  EXPECT_NEAR(j["scallop"]["max_mm"].get<double>(), 3 - std::sqrt(9 - 0.45 * 0.45), 1e-9);
}

// A tool library serves the program's tool numbers: the roughing sample verified with
// samples/tools/library.toml (T1 = flat-10, 2 flutes) removes what the same tool given by spec
// removes (the analytic 60 × 40 × 6 mm³), and cl finds a tool by name or number exactly as by spec.
// A broken library names its file, line and key.
TEST(Verify, ToolLibraryServesToolNumbersAndNames) {
  const fs::path dir = TempDir("toollib");
  const std::string lib = PROJECT_SOURCE "/samples/tools/library.toml";
  const Result r = Gbcam("verify " + kSamples + "roughing.ngc --stock box:0,0,0,60,40,10 --tool-library " + lib +
                         " --pitch 0.25 --out " + (dir / "v").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NEAR(Report(dir / "v")["removed_volume_mm3"].get<double>(), 14400, 14400 * 1e-3);
  const std::string part = GBCAM_STL_MODELS_DIR "/objects/gearwheel.bin.stl";
  GBCAM_NEED_PEER(fs::exists(part), "npm stl-models (scripts/setup.sh --test)");
  const std::string grid = " --grid 2,3,17,13 --pitch 0.7 --floor -20 --csv ";
  for (const auto& [byName, bySpec] : std::vector<std::pair<std::string, std::string>>{
           {"ball-6", "ball:6"}, {"T3", "bull:8:1"}, {"taper-ball-1", "taperball:6:10:1"}}) {
    const Result a = Gbcam("cl " + part + grid + (dir / "a.csv").string() + " --tool-library " + lib + " --tool " + byName);
    const Result b = Gbcam("cl " + part + grid + (dir / "b.csv").string() + " --tool " + bySpec);
    ASSERT_EQ(a.rc, 0) << a.err;
    ASSERT_EQ(b.rc, 0) << b.err;
    EXPECT_EQ(Slurp(dir / "a.csv"), Slurp(dir / "b.csv")) << byName;
  }
  std::ofstream(dir / "bad.toml") << "[[tool]]\nnumber = 1\nkind = \"ball\"\ndiameter = 6\nflutez = 2\n";
  const Result bad = Gbcam("verify " + kSamples + "roughing.ngc --stock box:0,0,0,60,40,10 --tool-library " +
                           (dir / "bad.toml").string() + " --pitch 0.5 --out " + (dir / "x").string());
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.err.find("bad.toml:5:"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("flutez"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "x" / "report.json"));
}

// Shank and holder take part in the offset: a plate (top z = 0) with a 30 mm pillar at x 30..32,
// y 19..21. A 6 mm ball with a 30 mm holder 20 mm above its tip must stay at z ≥ 30 − 20 = 10
// wherever the holder's 15 mm radius reaches the pillar (analytic: the flat ring rests on the
// pillar's top), and at the plate (0) where it does not; `mill` with the same tool keeps every
// feed move within reach of the pillar at or above 10.
TEST(Verify, HolderRingKeepsTheTipHigh) {
  const fs::path dir = TempDir("holder");
  gbuf::Mesh m = testmesh::Box({0, 0, -5}, {40, 40, 0});
  m = testmesh::Concat(m, testmesh::Box({30, 19, 0}, {32, 21, 30}));
  const std::string part = (dir / "pillar.stl").string();
  ASSERT_TRUE(gbuf::WriteStlBinary(m, part).ok());
  // A necked ball (a 5 mm neck behind the 6 mm cutter): its 12 mm of flutes are shorter than the
  // 30 mm pillar, whose 0.3 mm roughing allowance a full-width shank would meet above them (the
  // raster does not clear the wall from the top down, so the neck must clear the allowance).
  const std::string tool = " --tool ball:6,flute=12,shank=5,reach=20,holder=30";
  const Result r = Gbcam("cl " + part + tool + " --grid 10,20,3,1 --pitch 5 --floor -5 --csv " + (dir / "c.csv").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("shank/holder raise"), std::string::npos) << r.out;
  std::istringstream in(Slurp(dir / "c.csv"));
  std::string line;
  std::getline(in, line);
  std::vector<double> z;
  while (std::getline(in, line)) {
    double x, y, v;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf", &x, &y, &v), 3);
    z.push_back(v);
  }
  ASSERT_EQ(z.size(), 3u);
  EXPECT_NEAR(z[0], 0, 1e-9);   // x = 10: 20 mm from the pillar, beyond the holder
  EXPECT_NEAR(z[1], 10, 1e-9);  // x = 15: the holder (r 15) reaches x = 30
  EXPECT_NEAR(z[2], 10, 1e-9);  // x = 20
  const Result mill = Gbcam("mill " + part + tool + " --stepover 2 --pitch 0.5 --out " + (dir / "m").string());
  // The mill's own verification must pass (exit 3 would be a gouge or a rapid through material).
  ASSERT_EQ(mill.rc, 0) << mill.err;
  auto prog = postproc::ReadGcode(Slurp(dir / "m" / "program.ngc"), "program.ngc");
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  int near = 0;
  for (const toolpath::Move& mv : prog->toolpath.moves()) {
    const auto* f = std::get_if<toolpath::Feed>(&mv);
    if (!f) continue;
    // Distance in XY from the tip to the pillar's footprint.
    const double dx = std::max({30.0 - f->to.x, 0.0, f->to.x - 32.0}), dy = std::max({19.0 - f->to.y, 0.0, f->to.y - 21.0});
    if (std::hypot(dx, dy) < 15 - 0.5) {
      ++near;
      EXPECT_GE(f->to.z, 10 - 1e-3) << "feed to " << f->to.x << ", " << f->to.y;
    }
  }
  EXPECT_GT(near, 10);
}

// Under a memory budget too small for the grid in one piece, the verification runs in strips of
// rows and gives every figure of the run in one piece: the same doubles in report.json (gouge
// regions that cross strips merged, collisions, per-move loads, deviation, scallop, the mean and
// the exact 95th percentile), the same loads.csv and pictures, and stock.exr / deviation.exr equal
// pixel for pixel — for a box stock and for the saved stock a second program carries on from. Reference:
// the same command without the budget (one piece); no tolerance, since strips use the whole grid's
// pixel centres and sum rows in order.
TEST(Verify, InStripsUnderAMemoryBudgetGivesEveryFigureOfOnePiece) {
  const fs::path dir = TempDir("strips");
  // A dome on a plate; a box edge at a pixel centre (y1 = 40.05 with pitch 0.1 from 0: centres at
  // k·0.1 + 0.05), where a strip's own rounding of its origin would drop a row.
  const std::string part = (dir / "dome.stl").string();
  ASSERT_TRUE(gbuf::WriteStlBinary(testmesh::Concat(testmesh::Box({0, 0, 0}, {50, 40, 5}),
                                                    testmesh::Sphere({25, 20, 5}, 12, 24, 48)),
                                   part)
                  .ok());
  // Raster passes in x over the dome at a fixed height (they dip into it: gouge regions that span
  // many strips), a diagonal plunge line, and a short flute (shank collisions).
  std::ostringstream p;
  p << "G21 G90\nS9000 M3\nG0 X-5 Y0 Z14\n";
  for (int k = 0; k <= 40; ++k) p << "G1 X" << (k % 2 ? -5 : 55) << " Y" << k << " Z" << (k % 3 ? 14 : 12.5) << " F900\nG1 Y" << k + 1 << "\n";
  p << "G0 Z30\nG0 X5 Y5\nG1 Z4.7 F300\nG1 X45 Y35 Z4.9 F900\nG0 Z30\nM30\n";
  std::ofstream(dir / "a.ngc") << p.str();
  std::ofstream(dir / "b.ngc") << "G21 G90\nS9000 M3\nG0 X-5 Y3 Z11\nG1 X55 Y37 F900\nG0 Z30\nM30\n";
  const std::string args = " --part " + part + " --stock box:0,0,0,50,40.05,18 --tool ball:6,flute=3 --pitch 0.1";
  // One piece: ~64 MiB + 112 B × 0.2 Mpx; the budget fits the program and a few strips of rows.
  const Result one = Gbcam("verify " + (dir / "a.ngc").string() + args + " --out " + (dir / "one").string());
  const Result strips = Gbcam("verify " + (dir / "a.ngc").string() + args + " --mem-limit 78M --out " + (dir / "strips").string());
  ASSERT_EQ(one.rc, 3) << one.err;  // it gouges, and the shank meets the stock
  ASSERT_EQ(strips.rc, 3) << strips.err;
  Json a = Report(dir / "one"), b = Report(dir / "strips");
  ASSERT_GT(b["memory"]["strips"].get<int>(), 3) << b["memory"].dump();
  EXPECT_EQ(a["memory"]["strips"].get<int>(), 1);
  EXPECT_GT(a["gouges"].size(), 0u);
  EXPECT_GT(a["collisions"].size(), 0u);
  for (Json* j : {&a, &b})
    for (const char* k : {"timings_s", "outputs", "memory"}) j->erase(k);
  EXPECT_EQ(a.dump(), b.dump());
  EXPECT_EQ(Slurp(dir / "one" / "loads.csv"), Slurp(dir / "strips" / "loads.csv"));
  // The pictures, made a strip at a time, byte for byte.
  EXPECT_EQ(Slurp(dir / "one" / "machined.png"), Slurp(dir / "strips" / "machined.png"));
  EXPECT_EQ(Slurp(dir / "one" / "deviation.png"), Slurp(dir / "strips" / "deviation.png"));
  auto samePlanes = [&](const std::string& x, const std::string& y, const std::string& ch) {
    auto p1 = gbuf::ReadPlaneExr(x, ch), p2 = gbuf::ReadPlaneExr(y, ch);
    ASSERT_TRUE(p1.ok() && p2.ok());
    ASSERT_EQ(p1->values().size(), p2->values().size());
    size_t differ = 0;
    for (size_t i = 0; i < p1->values().size(); ++i) {
      const double u = p1->values()[i], v = p2->values()[i];
      if (!(u == v || (std::isnan(u) && std::isnan(v)))) ++differ;
    }
    EXPECT_EQ(differ, 0u) << x;
  };
  samePlanes((dir / "one" / "stock.exr").string(), (dir / "strips" / "stock.exr").string(), "stock");
  samePlanes((dir / "one" / "deviation.exr").string(), (dir / "strips" / "deviation.exr").string(), "deviation");
  // A second program on the saved stock, read a strip at a time.
  const std::string saved = " --part " + part + " --stock " + (dir / "one" / "stock.exr").string() + " --tool ball:6,flute=3";
  const Result one2 = Gbcam("verify " + (dir / "b.ngc").string() + saved + " --out " + (dir / "one2").string());
  const Result strips2 = Gbcam("verify " + (dir / "b.ngc").string() + saved + " --mem-limit 78M --out " + (dir / "strips2").string());
  ASSERT_EQ(one2.rc, strips2.rc) << one2.err << strips2.err;
  Json c = Report(dir / "one2"), d = Report(dir / "strips2");
  ASSERT_GT(d["memory"]["strips"].get<int>(), 3);
  EXPECT_GT(c["removed_volume_mm3"].get<double>(), 100);
  for (Json* j : {&c, &d})
    for (const char* k : {"timings_s", "outputs", "memory"}) j->erase(k);
  EXPECT_EQ(c.dump(), d.dump());
  samePlanes((dir / "one2" / "deviation.exr").string(), (dir / "strips2" / "deviation.exr").string(), "deviation");
  // A budget too small even for strips is refused up front with the number it needs.
  const Result tiny = Gbcam("verify " + (dir / "a.ngc").string() + args + " --mem-limit 65M --out " + (dir / "tiny").string());
  EXPECT_EQ(tiny.rc, 1);
  EXPECT_NE(tiny.err.find("needs at least"), std::string::npos) << tiny.err;
}

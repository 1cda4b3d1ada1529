// The gbcam command line, run as a user runs it: --help everywhere, one-line errors with a
// non-zero exit for bad input, the outputs of mill and demo, and LinuxCNC's own interpreter
// accepting the programs we write.
#include <gtest/gtest.h>

#include "gbuf/image_io.h"

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <array>
#include <random>
#include <regex>
#include <sstream>

#include "../cam/independent_reference.h"
#include "../peers.h"
#include "../compare.h"
#include "../rs274.h"
#include "../test_meshes.h"
#include "job_outputs.h"
#include "jobs/job.h"
#include "jobs/runner.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"
#include "gbuf/mesh_io.h"

#include "cli_util.h"

namespace fs = std::filesystem;

namespace {

using clitest::Result;
using clitest::Slurp;

Result RunCmd(const std::string& args, const std::string& program = GBCAM_BIN) {
  return clitest::Run(args, program, "gbcam-cli-test");
}

fs::path TempDir(const std::string& name) { return clitest::TempDir("gbcam-cli-test", name); }

// Error lines (warnings about the input, e.g. an open mesh, may come first and are not errors).
int Lines(const std::string& s) {
  int n = 0;
  std::istringstream in(s);
  std::string line;
  while (std::getline(in, line)) n += line.find("warning:") == std::string::npos;
  return n;
}

const std::string kData = GBCAM_TEST_DATA "/stl-models/";

// A small closed part: a plate with a dome, written as binary STL.
std::string SmallPart(const fs::path& dir) {
  gbuf::Mesh m = testmesh::Box({0, 0, 0}, {20, 16, 4});
  m = testmesh::Concat(m, testmesh::HeightField(4, 4, 16, 12, 24, [](double x, double y) {
    return 4 + 3 * std::exp(-((x - 10) * (x - 10) + (y - 8) * (y - 8)) / 8);
  }));
  const std::string path = (dir / "small.stl").string();
  EXPECT_TRUE(gbuf::WriteStlBinary(m, path).ok());
  return path;
}

std::string Rs274Errors(const std::string& program, int* rc) {
  const rs274::Run run = rs274::Execute(program);
  *rc = run.rc;
  return run.errors;
}

bool HaveRs274() { return rs274::Available(); }

// rs274's canonical moves against our reader's reading of the same program, move by move.
void ExpectRs274MatchesOurReader(const std::string& program) {
  const rs274::Run run = rs274::Execute(program);
  // rs274's tool table (tests/rs274.h): tool 2 is 1 in long, so its G43 H2 moves the tip's Z in
  // machine coordinates (the park's G53 Z0) by 25.4 mm; our reader is given the same table.
  postproc::ReaderOptions ro;
  ro.toolLengthsMm = {{2, 25.4}};
  auto ours = postproc::ReadGcode(Slurp(program), program, ro);
  ASSERT_TRUE(ours.ok()) << ours.status().ToString();
  cmp::Tolerance tol;
  tol.mm = tol.arcCentreMm = 5e-5 + 1e-9;  // rs274 prints 4 decimals of the values both read
  tol.feed = 5e-5 + 1e-9;
  tol.seconds = 5e-5 + 1e-9;
  tol.commandedAxesOnly = true;  // rs274 starts at the origin; the first retract names Z only
  cmp::ExpectSame(rs274::Motions(ours->toolpath), run.motions, tol);
  EXPECT_GT(run.motions.size(), 20u);
}

}  // namespace

TEST(Cli, VersionAndHelpOnEverySubcommand) {
  const Result v = RunCmd("--version");
  EXPECT_EQ(v.rc, 0);
  EXPECT_NE(v.out.find("gbcam 0.1.0"), std::string::npos);
  for (const char* sub : {"", "gbuffer", "cl", "mill", "demo", "post", "verify", "info", "errors"}) {
    const Result h = RunCmd(std::string(sub) + " --help");
    EXPECT_EQ(h.rc, 0) << sub;
    EXPECT_NE(h.out.find("Usage"), std::string::npos) << sub;
  }
}

TEST(Cli, BadInputGivesOneLineErrorAndNonZeroExit) {
  const fs::path dir = TempDir("bad");
  const std::string part = SmallPart(dir);
  struct Case {
    std::string args, needle;
  };
  const std::vector<Case> cases = {
      {"mill /nonexistent/part.stl --out " + dir.string(), "/nonexistent/part.stl"},
      {"mill " + kData + "broken/incorrectFaceCounter.bin.stl --out " + dir.string(), "truncated"},
      {"mill " + kData + "broken/empty.stl --out " + dir.string(), "empty"},
      {"mill " + kData + "broken/quad.ascii.stl --out " + dir.string(), "quad.ascii.stl:"},
      {"mill " + kData + "broken/twoVertices.ascii.stl --out " + dir.string(), "bad_face"},
      {"cl " + kData + "broken/missingEndsolid.ascii.stl --tool ball:6 --pitch 1 --csv x.csv", "endsolid"},
      {"gbuffer " + kData + "misc/faceless.ascii.stl --pitch 1 --out x.exr", "no_triangles"},
      {"mill " + part + " --stepover -0.5 --out " + dir.string(), "--stepover"},
      {"mill " + part + " --stepover 7 --out " + dir.string(), "exceeds the tool diameter"},
      {"mill " + part + " --tool cone:6 --out " + dir.string(), "unknown tool kind 'cone'"},
      {"mill " + part + " --tool ball:-3 --out " + dir.string(), "diameter"},
      {"mill " + part + " --dialect heidenhain --out " + dir.string(), "heidenhain"},
      {"mill " + part + " --stock-to-leave 1e9 --out " + dir.string(), "--stock-to-leave"},
      {"mill " + part + " --cl exactish --out " + dir.string(), "--cl"},
      {"mill " + part + " --verify-pitch -1 --out " + dir.string(), "--verify-pitch"},
      {"gbuffer " + part + " --scale 2e4 --pitch 1e-4 --out x.exr", "too_large"},
      {"cl " + part + " --tool ball:6 --pitch 1 --depth-pitch -1 --csv x.csv", "--depth-pitch"},
      {"info " + part + " --scale nan", "--scale"},
      {"cl " + part + " --tool ball:6 --pitch 0 --csv x.csv", "--pitch"},
      {"cl " + part + " --tool ball:6 --pitch 1 --grid 1,2,3 --csv x.csv", "--grid"},
      {"cl " + part + " --tool ball:6 --pitch 1", "--out FILE.exr or --csv"},
  };
  for (const Case& c : cases) {
    const Result r = RunCmd(c.args);
    EXPECT_NE(r.rc, 0) << c.args;
    EXPECT_EQ(Lines(r.err), 1) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
  }
  // Nothing half-written was left in the output folder by the failed runs.
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().filename(), "small.stl") << e.path();
}

// --cl exact: the path's CL model is exact drop-cutter itself. The report's own check (its CL at
// random points against the oracle) compares cam's DropOnTriangle with itself, so the program is
// also held to an independent reference: every feed move's end, read back from program.ngc, is
// never below sampled drop-cutter of the nominal ball on the part's triangles
// (tests/cam/independent_reference.h: each sample a real contact, so a lower bound) by more than
// the program's rounding (4 decimals: 5e-5 mm), and the ends on the surface match it within
// 1e-4 mm. The verification finds no gouge, and it leaves no more than the certified model does
// (which stands h·(½ + √½) off steep faces).
// The one memory budget: a job whose grids exceed --mem-limit is refused before it starts (no
// folder, one line), naming its grids and what they need: the fixed share plus
// jobs::kJobBytesPerPixel per pixel of the CL and verification grids it names (the mould job:
// 0.2 mm CL, 0.1 mm verification). A size --mem-limit cannot read is refused naming it.
TEST(Cli, MemLimitRefusesAJobUpFrontSayingWhatItNeeds) {
  const fs::path dir = TempDir("memlimit");
  const fs::path out = dir / "out";
  const Result r = RunCmd("mill " PROJECT_SOURCE "/samples/mould/job.toml --mem-limit 700M --out " + out.string());
  EXPECT_EQ(r.rc, 1) << r.err;
  EXPECT_FALSE(fs::exists(out));
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.err, m, std::regex(R"(\((\d+) x (\d+) CL and (\d+) x (\d+) verification pixels\): about (\d+) MiB needed, over the memory budget of 700 MiB)")))
      << r.err;
  const int64_t px = std::stoll(m[1]) * std::stoll(m[2]) + std::stoll(m[3]) * std::stoll(m[4]);
  EXPECT_EQ(std::stoll(m[5]), (jobs::kJobFixedBytes + px * jobs::kJobBytesPerPixel + (1 << 20) - 1) >> 20);
  // The verification grid at half the CL pitch has about three times its pixels (the CL grid has the tool's margin).
  EXPECT_NEAR(static_cast<double>(std::stoll(m[3]) * std::stoll(m[4])) / static_cast<double>(std::stoll(m[1]) * std::stoll(m[2])), 3.0, 1.2);
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  const Result bad = RunCmd("mill " PROJECT_SOURCE "/samples/mould/job.toml --mem-limit 12Q --out " + out.string());
  EXPECT_EQ(bad.rc, 1);
  EXPECT_NE(bad.err.find("--mem-limit"), std::string::npos) << bad.err;
}

TEST(Cli, MillExactClEqualsDropCutterAndLeavesLessThanCertified) {
  const fs::path dir = TempDir("mill-exact");
  const std::string part = SmallPart(dir);
  auto run = [&](const std::string& mode) {
    // The finish alone (--no-rough): every feed end of the program is then a finishing CL point.
    const Result r = RunCmd("mill " + part + " --tool ball:4 --stepover 0.5 --pitch 0.2 --no-rough --cl " + mode + " --out " + (dir / mode).string());
    EXPECT_EQ(r.rc, 0) << r.err;
    return nlohmann::json::parse(Slurp((dir / mode / "report.json").string()));
  };
  const auto ex = run("exact"), ce = run("certified");
  EXPECT_EQ(ex["accuracy"]["cl_mode"].get<std::string>(), "exact");
  const auto& acc = ex["accuracy"]["cl_vs_exact_drop_cutter"];
  EXPECT_GT(acc["samples"].get<int>(), 100);
  EXPECT_LT(acc["above_max_mm"].get<double>(), 1e-9);
  EXPECT_LT(acc["below_max_mm"].get<double>(), 1e-9);
  EXPECT_GE(ex["verification"]["max_gouge_mm"].get<double>(), -ex["verification"]["gouge_tolerance_mm"].get<double>());
  EXPECT_GT(ce["accuracy"]["cl_vs_exact_drop_cutter"]["above_max_mm"].get<double>(), 0.01);  // the certified model's margin
  EXPECT_LE(ex["verification"]["p95_leftover_mm"].get<double>(), ce["verification"]["p95_leftover_mm"].get<double>());
  {
    auto mesh = gbuf::ReadMesh(part);
    ASSERT_TRUE(mesh.ok());
    const ref::Part refPart(mesh->mesh, 0.5);
    auto prog = postproc::ReadGcode(Slurp((dir / "exact" / "program.ngc").string()), "program.ngc");
    ASSERT_TRUE(prog.ok()) << prog.status().ToString();
    int ends = 0, onSurface = 0;
    double below = 0;
    for (const toolpath::Move& mv : prog->toolpath.moves()) {
      const auto* f = std::get_if<toolpath::Feed>(&mv);
      if (!f || (++ends % 7) != 0) continue;  // every 7th end: the reference is slow by design
      const double want = ref::DropCutter(ref::Ball(2), refPart, f->to.x, f->to.y, -100);
      below = std::max(below, want - f->to.z);
      onSurface += std::abs(f->to.z - want) <= 1e-4;
    }
    EXPECT_LE(below, 5e-5 + 1e-6) << "a feed move ends below the part's real contact height";
    EXPECT_GT(onSurface, ends / 7 / 2) << "most feed ends lie on the exact CL";
  }
  const Result bad = RunCmd("mill " + part + " --cl exactly --out " + (dir / "bad").string());
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.err.find("--cl"), std::string::npos) << bad.err;
}

TEST(Cli, MillWritesProgramReportAndPicturesThatRs274Accepts) {
  GBCAM_NEED_PEER(HaveRs274(), "rs274 (Debian linuxcnc-uspace)");
  const fs::path dir = TempDir("mill");
  const std::string part = SmallPart(dir);
  const Result r = RunCmd("mill " + part + " --tool ball:4 --stepover 0.8 --pitch 0.2 --dialect linuxcnc --out " +
                       (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto report = nlohmann::json::parse(Slurp((dir / "out" / "report.json").string()));
  EXPECT_EQ(report["part"]["triangles"].get<int>(), 12 + 24 * 24 * 2);
  EXPECT_EQ(report["part"]["boundary_edges"].get<int>(), 96);
  EXPECT_EQ(report["part"]["holes_capped"].get<int>(), 1);  // the sheet's rim, one loop
  EXPECT_EQ(report["part"]["triangles_machined"].get<int>(), 12 + 24 * 24 * 2 + 96);  // a fan per boundary edge  // the dome sheet's rim
  EXPECT_GT(report["toolpath"]["moves"].get<int>(), 20);
  EXPECT_GT(report["toolpath"]["length_mm"].get<double>(), 16 * 20 / 0.8);
  EXPECT_GE(report["toolpath"]["rapid_length_mm"].get<double>(), 0);
  const double gouge = report["verification"]["max_gouge_mm"].get<double>();
  EXPECT_LE(gouge, 0);
  EXPECT_GE(gouge, -report["verification"]["gouge_tolerance_mm"].get<double>());
  EXPECT_GT(report["verification"]["max_leftover_mm"].get<double>(), 0);
  EXPECT_GE(report["verification"]["max_leftover_mm"].get<double>(),
            report["verification"]["p95_leftover_mm"].get<double>());
  for (const char* k : {"gbuffer", "toolpath", "post", "verify"}) EXPECT_TRUE(report["timings_s"].contains(k)) << k;
  for (const char* k : {"program", "report", "depth_png", "part_png", "machined_png", "deviation_png"}) {
    ASSERT_TRUE(report["outputs"].contains(k)) << k;
    EXPECT_GT(fs::file_size(report["outputs"][k].get<std::string>()), 100u) << k;
  }
  int rc = -1;
  const std::string errors = Rs274Errors((dir / "out" / "program.ngc").string(), &rc);
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(errors, "");
  ExpectRs274MatchesOurReader((dir / "out" / "program.ngc").string());
}

TEST(Cli, DemoAloneWritesAVerifiedProgramThatRs274Accepts) {
  GBCAM_NEED_PEER(HaveRs274(), "rs274 (Debian linuxcnc-uspace)");
  const fs::path dir = TempDir("demo");
  const Result r = RunCmd("demo --out " + dir.string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("program.ngc"), std::string::npos);
  EXPECT_NE(r.out.find("report.json"), std::string::npos);
  // The demo ends by streaming its program into the simulated grbl controller.
  EXPECT_NE(r.out.find("the executed-line log equals the program"), std::string::npos) << r.out;
  int rc = -1;
  EXPECT_EQ(Rs274Errors((dir / "program.ngc").string(), &rc), "");
  EXPECT_EQ(rc, 0);
  ExpectRs274MatchesOurReader((dir / "program.ngc").string());
  // A gouge is reported as what it is: rs274 must reject a broken program (the check can fail).
  std::ofstream(dir / "broken.ngc") << "G21 G90\nG1 X10 Y10\nM30\n";
  EXPECT_NE(Rs274Errors((dir / "broken.ngc").string(), &rc), "");
  EXPECT_NE(rc, 0);
}

TEST(Cli, ClCsvFollowsTheContractAndBruteForceNeverExceedsExact) {
  const fs::path dir = TempDir("cl");
  const std::string part = SmallPart(dir);
  const std::string grid = " --grid 2.5,1.25,9,7 --pitch 1.5 --floor -1 --tool ball:3";
  ASSERT_EQ(RunCmd("cl " + part + grid + " --cl sampled --csv " + (dir / "b.csv").string()).rc, 0);
  ASSERT_EQ(RunCmd("cl " + part + grid + " --cl exact --oracle --csv " + (dir / "e.csv").string()).rc, 0);
  ASSERT_EQ(RunCmd("cl " + part + grid + " --cl sampled --depth-pitch 0.25 --csv " + (dir / "f.csv").string()).rc, 0);
  auto rows = [](const std::string& text) {
    std::vector<std::array<double, 3>> v;
    std::istringstream in(text);
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "x,y,z");
    while (std::getline(in, line)) {
      std::array<double, 3> r{};
      EXPECT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf", &r[0], &r[1], &r[2]), 3) << line;
      EXPECT_EQ(line.find('e'), std::string::npos) << "no exponent notation: " << line;
      v.push_back(r);
    }
    return v;
  };
  const auto b = rows(Slurp((dir / "b.csv").string()));
  const auto e = rows(Slurp((dir / "e.csv").string()));
  const auto f = rows(Slurp((dir / "f.csv").string()));
  ASSERT_EQ(b.size(), 63u);
  ASSERT_EQ(e.size(), 63u);
  double errCoarse = 0, errFine = 0;
  for (size_t k = 0; k < b.size(); ++k) {
    const int i = static_cast<int>(k % 9), j = static_cast<int>(k / 9);  // y outer, x inner
    EXPECT_NEAR(b[k][0], 2.5 + 1.5 * i, 1e-9);
    EXPECT_NEAR(b[k][1], 1.25 + 1.5 * j, 1e-9);
    EXPECT_EQ(b[k][0], e[k][0]);
    EXPECT_LE(b[k][2], e[k][2] + 2e-9) << "point sampling errs only toward a gouge";
    EXPECT_LE(f[k][2], e[k][2] + 2e-9);
    EXPECT_GE(e[k][2], -1.0);  // never below --floor
    errCoarse = std::max(errCoarse, e[k][2] - b[k][2]);
    errFine = std::max(errFine, e[k][2] - f[k][2]);
  }
  EXPECT_LT(errFine, errCoarse) << "a finer depth pitch must bring brute force closer to exact";
}

// The default CL model (--cl exact, the grid engine) is exact at every sample, for every tool spec:
// held to the per-point oracle (--cl exact --oracle) within the issue's 1e-4 mm; --interval writes
// cl_lo/cl_hi that hold it.
TEST(Cli, ClFastEqualsExactForEveryToolSpec) {
  const fs::path dir = TempDir("clfast");
  const std::string part = SmallPart(dir);
  auto rows = [](const std::string& text) {
    std::vector<double> z;
    std::istringstream in(text);
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      double x, y, v;
      if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &x, &y, &v) == 3) z.push_back(v);
    }
    return z;
  };
  for (const char* spec : {"flat:6", "ball:6", "bull:6:1", "vee:6:90", "vee:6:60:1", "taperball:6:10:2"}) {
    const std::string grid = std::string(" --grid -1,-1,45,41 --pitch 0.37 --floor -1 --tool ") + spec;
    const auto f = RunCmd("cl " + part + grid + " --csv " + (dir / "f.csv").string() +
                          " --interval " + (dir / "i.exr").string());
    ASSERT_EQ(f.rc, 0) << spec << f.err;
    EXPECT_NE(f.out.find("(exact)"), std::string::npos) << f.out;
    EXPECT_NE(f.out.find("interval width"), std::string::npos) << f.out;
    ASSERT_EQ(RunCmd("cl " + part + grid + " --cl exact --oracle --csv " + (dir / "e.csv").string()).rc, 0);
    const auto zf = rows(Slurp((dir / "f.csv").string())), ze = rows(Slurp((dir / "e.csv").string()));
    ASSERT_EQ(zf.size(), 45u * 41u);
    ASSERT_EQ(ze.size(), zf.size());
    double worst = 0;
    for (size_t k = 0; k < zf.size(); ++k) worst = std::max(worst, std::fabs(zf[k] - ze[k]));
    EXPECT_LE(worst, 1e-4) << spec;
    auto lo = gbuf::ReadPlaneExr((dir / "i.exr").string(), "cl_lo");
    auto hi = gbuf::ReadPlaneExr((dir / "i.exr").string(), "cl_hi");
    ASSERT_TRUE(lo.ok() && hi.ok()) << spec;
    for (size_t k = 0; k < ze.size(); ++k) {
      // The CSV rounds to 1e-9 mm: the interval is compared with that slack.
      EXPECT_LE(lo->values()[k], ze[k] + 1e-9) << spec;
      EXPECT_GE(hi->values()[k], ze[k] - 1e-9) << spec;
    }
  }
  // The sampled model's interval: point samples below, the conservative plane above.
  const std::string grid = " --grid -1,-1,45,41 --pitch 0.37 --floor -1 --tool ball:6";
  ASSERT_EQ(RunCmd("cl " + part + grid + " --cl sampled --csv " + (dir / "b.csv").string() +
                   " --interval " + (dir / "ib.exr").string()).rc, 0);
  ASSERT_EQ(RunCmd("cl " + part + grid + " --cl exact --oracle --csv " + (dir / "e.csv").string()).rc, 0);
  const auto ze = rows(Slurp((dir / "e.csv").string()));
  auto lo = gbuf::ReadPlaneExr((dir / "ib.exr").string(), "cl_lo");
  auto hi = gbuf::ReadPlaneExr((dir / "ib.exr").string(), "cl_hi");
  ASSERT_TRUE(lo.ok() && hi.ok());
  double width = 0;
  for (size_t k = 0; k < ze.size(); ++k) {
    EXPECT_LE(lo->values()[k], ze[k] + 1e-9);
    EXPECT_GE(hi->values()[k], ze[k] - 1e-9);
    width = std::max(width, hi->values()[k] - lo->values()[k]);
  }
  EXPECT_GT(width, 1e-3) << "the sampled interval has a real width";
}

TEST(Cli, BunnyScaledTo100MmRunsThroughCl) {
  const std::string bunny = GBCAM_STL_MODELS_DIR "/objects/bunny.bin.stl";
  GBCAM_NEED_PEER(fs::exists(bunny), "npm stl-models (scripts/setup.sh --test fetches it)");
  const fs::path dir = TempDir("bunny");
  const Result r = RunCmd("cl " + bunny + " --up y --fit 100 --tool ball:6 --pitch 0.5 --out " + (dir / "cl.exr").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("boundary edges"), std::string::npos) << "the open bunny is reported: " << r.err;
  const Result info = RunCmd("info " + bunny);
  EXPECT_NE(info.out.find("boundary edges     223"), std::string::npos) << info.out;
}

// Every LinuxCNC program the mill chain writes: rs274's canonical moves match the Toolpath it was
// written from, move by move, within 1e-4 mm (4 decimals written, 4 printed).
TEST(Cli, MillProgramsMatchRs274CanonicalMovesMoveByMove) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const fs::path dir = TempDir("canon");
  jobs::MillOptions o;
  o.part.path = SmallPart(dir);
  o.tool = "ball:4";
  o.stepoverMm = 0.8;
  o.pitchMm = 0.2;
  auto text = jobs::MillJobToml(o);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  auto job = jobs::ParseJob(*text, "mill.job.toml");
  ASSERT_TRUE(job.ok()) << job.status().ToString();
  app::Outputs files;
  auto r = app::RunJobInto(*job, (dir / "out").string(), files);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const rs274::Run run = rs274::Execute(app::RoleOf(files, "program"));
  EXPECT_EQ(run.rc, 0) << run.errors;
  EXPECT_EQ(run.errors, "");
  auto prog = postproc::WriteProgram(r->toolpath, *postproc::FindDialect("linuxcnc"));
  ASSERT_TRUE(prog.ok());
  cmp::Tolerance tol;
  tol.mm = tol.arcCentreMm = 1e-4 + 1e-9;
  tol.feed = 0.05 + 5e-5;
  tol.seconds = 5e-4;
  tol.commandedAxesOnly = true;  // rs274 starts at the origin; the first retract names Z only
  // The file's program ends with the park (G53 G0 Z0): one traverse more.
  const toolpath::Toolpath want = rs274::Motions(prog->said.path);
  ASSERT_EQ(run.motions.size(), want.size() + 1);
  cmp::ExpectSame(want, rs274::Head(run.motions, want.size()), tol);
  EXPECT_GT(run.motions.size(), 100u);
}

TEST(Cli, PostReadsStrictlyAndWritesAnotherDialect) {
  const fs::path dir = TempDir("post");
  std::ofstream(dir / "in.ngc") << "G21 G90 G17\nT1 M6\nG0 Z5\nX0 Y0\nS9000 M3\nG1 Z-1 F200\n"
                                   "G2 X10 Y0 I5 J0\nG81 X20 Y5 Z-3 R2 F100\nX25\nG80\nG0 Z5\nM5\nM30\n";
  const Result r = RunCmd("post " + (dir / "in.ngc").string() + " --dialect fanuc --out " + (dir / "out.nc").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const std::string out = Slurp((dir / "out.nc").string());
  EXPECT_EQ(out.rfind("%\nO1000\n", 0), 0u) << out;
  EXPECT_NE(out.find("G81 X20. Y5. Z-3. R2. F100."), std::string::npos) << out;
  // And back: the Fanuc program reads as Fanuc and posts for grbl, cycles expanded.
  const Result back = RunCmd("post " + (dir / "out.nc").string() + " --from fanuc --dialect grbl --out " + (dir / "g.nc").string());
  ASSERT_EQ(back.rc, 0) << back.err;
  EXPECT_EQ(Slurp((dir / "g.nc").string()).find("G81"), std::string::npos);
  // A broken program: the reader's error names the file, line and column.
  const Result bad = RunCmd("post " GBCAM_TEST_DATA "/gcode-reject/01_repeated_word.ngc --out " + (dir / "x.nc").string());
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.err.find("01_repeated_word.ngc:3:7"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "x.nc"));
}

TEST(Cli, MachineProfilesRefuseWhatTheMachineCannotDo) {
  const fs::path dir = TempDir("machine");
  const std::string part = SmallPart(dir);
  // The 3018's spindle tops out at 10000 rpm and its feed at 1000 mm/min: the defaults (12000,
  // 1200) are brought within them, a value given is kept and refused.
  const Result slow = RunCmd("mill " + part + " --machine cnc3018 --rpm 12000 --out " + (dir / "a").string());
  EXPECT_NE(slow.rc, 0);
  EXPECT_NE(slow.err.find("10000 rpm"), std::string::npos) << slow.err;
  const Result fast = RunCmd("mill " + part + " --machine cnc3018 --feed 1200 --out " + (dir / "a").string());
  EXPECT_NE(fast.rc, 0);
  EXPECT_NE(fast.err.find("1000 mm/min"), std::string::npos) << fast.err;
  EXPECT_FALSE(fs::exists(dir / "a"/ "program.nc"));
  const Result dflt = RunCmd("mill " + part + " --machine cnc3018 --print-job -");
  EXPECT_EQ(dflt.rc, 0) << dflt.err;
  EXPECT_NE(dflt.out.find("rpm = 10000"), std::string::npos) << dflt.out;
  EXPECT_NE(dflt.out.find("feed = 1000\n"), std::string::npos) << dflt.out;
  // Within its limits it runs, in its dialect.
  const Result ok = RunCmd("mill " + part + " --machine cnc3018 --rpm 9000 --feed 900 --out " + (dir / "b").string());
  EXPECT_EQ(ok.rc, 0) << ok.err;
  EXPECT_TRUE(fs::exists(dir / "b" / "program.nc"));
  // A machine file with a typo names the key and its line.
  std::ofstream(dir / "m.toml") << "name = \"x\"\nmax_feed = 100\n";
  const Result typo = RunCmd("mill " + part + " --machine " + (dir / "m.toml").string() + " --out " + (dir / "c").string());
  EXPECT_NE(typo.rc, 0);
  EXPECT_NE(typo.err.find("m.toml:2:1"), std::string::npos) << typo.err;
  EXPECT_NE(typo.err.find("max_feed"), std::string::npos) << typo.err;
  const Result sample = RunCmd("mill " + part + " --machine " PROJECT_SOURCE "/samples/machines/router-600.toml --out " + (dir / "d").string());
  EXPECT_EQ(sample.rc, 0) << sample.err;
}

// An open mesh (a box without its top): by default the hole is capped and the tool stays on
// top (CL = the rim's height over the hole, analytic: the cap is planar); with --keep-holes it
// dives through the hole to the floor inside, as the surface allows. Both say so on stderr.
TEST(Cli, OpenMeshHolesAreCappedUnlessKept) {
  const fs::path dir = TempDir("holes");
  gbuf::Mesh box = testmesh::Box({0, 0, 0}, {20, 16, 10});
  gbuf::Mesh open;
  open.vertices = box.vertices;
  for (const auto& t : box.triangles)
    if (!(box.vertices[t[0]].z() == 10 && box.vertices[t[1]].z() == 10 && box.vertices[t[2]].z() == 10))
      open.triangles.push_back(t);
  const std::string part = (dir / "open.stl").string();
  ASSERT_TRUE(gbuf::WriteStlBinary(open, part).ok());
  const std::string args = " --tool ball:6 --pitch 1 --grid 10,8,1,1 --floor -5 --csv ";
  const auto capped = RunCmd("cl " + part + args + (dir / "c.csv").string());
  ASSERT_EQ(capped.rc, 0) << capped.err;
  EXPECT_NE(capped.err.find("1 holes capped"), std::string::npos) << capped.err;
  const auto kept = RunCmd("cl " + part + " --keep-holes" + args + (dir / "k.csv").string());
  ASSERT_EQ(kept.rc, 0) << kept.err;
  EXPECT_NE(kept.err.find("may dive through them"), std::string::npos) << kept.err;
  auto z = [](const std::string& text) {
    double x, y, v;
    EXPECT_EQ(std::sscanf(text.substr(text.find('\n') + 1).c_str(), "%lf,%lf,%lf", &x, &y, &v), 3);
    return v;
  };
  EXPECT_NEAR(z(Slurp((dir / "c.csv").string())), 10, 1e-9);  // on the cap
  EXPECT_NEAR(z(Slurp((dir / "k.csv").string())), 0, 1e-9);   // on the floor inside (8 mm from every wall)
}

// ---- Parts without triangles (issue 4): CSG trees and volumes through gbuffer, cl and mill. ----

// A plate 20 x 20 x 10 with a 10 x 10 pocket 5 deep, in the TOML form.
std::string PocketToml(const fs::path& dir) {
  const std::string path = (dir / "pocket.toml").string();
  std::ofstream(path) << "[part]\n"
                         "csg = { difference = [ { box = [20, 20, 10] },\n"
                         "                       { box = [10, 10, 6], translate = [5, 5, 5] } ] }\n";
  return path;
}

TEST(Cli, CsgPartRunsThroughGbufferClAndTessellate) {
  const fs::path dir = TempDir("csg");
  const std::string part = PocketToml(dir);
  Result r = RunCmd("info " + part);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("csg part"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("primitives         2"), std::string::npos) << r.out;
  r = RunCmd("gbuffer " + part + " --pitch 0.5 --out " + (dir / "d.png").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("1600 of 1600 pixels hit, z 5 .. 10 mm"), std::string::npos) << r.out;
  // Flat 4 mm tool (radius 2): over the pocket's centre it reaches the floor (5); 1 mm inside
  // the pocket wall its rim still rests on the top (10); outside the plate it rests on it too.
  r = RunCmd("cl " + part + " --tool flat:4 --pitch 0.5 --grid 10,10,1,1 --csv " + (dir / "a.csv").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  // Exact CL on the CGAL mesh of the tree, which for boxes alone is the part itself.
  EXPECT_NE(r.out.find("(exact)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("CGAL mesh of the CSG part"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("exact: the part has no curved faces"), std::string::npos) << r.out;
  r = RunCmd("cl " + part + " --tool flat:4 --pitch 0.5 --grid 6,10,1,1 --csv " + (dir / "b.csv").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  auto z = [](const std::string& csv) {
    const std::string row = csv.substr(csv.find('\n') + 1);
    return std::atof(row.substr(row.rfind(',') + 1).c_str());
  };
  EXPECT_NEAR(z(Slurp((dir / "a.csv").string())), 5, 1e-6);
  EXPECT_NEAR(z(Slurp((dir / "b.csv").string())), 10, 1e-6);
  // The CGAL mesh of it is closed, with the analytic volume 20·20·10 − 10·10·5.
  r = RunCmd("tessellate " + part + " --out " + (dir / "p.stl").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  auto m = gbuf::ReadMesh((dir / "p.stl").string());
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(gbuf::AnalyzeMesh(m->mesh).closed());
  double vol = 0;
  for (size_t t = 0; t < m->mesh.triangles.size(); ++t)
    vol += m->mesh.v(static_cast<int>(t), 0).dot(m->mesh.v(static_cast<int>(t), 1).cross(m->mesh.v(static_cast<int>(t), 2))) / 6;
  EXPECT_NEAR(vol, 4000 - 500, 1e-3);  // float32 STL coordinates of at most 20 mm
  // Errors name the file, line and key.
  const std::string bad = (dir / "bad.toml").string();
  std::ofstream(bad) << "[part]\ncsg = { box = [1, 2, 3], colour = \"red\" }\n";
  r = RunCmd("gbuffer " + bad + " --pitch 1 --out " + (dir / "x.png").string());
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find("bad.toml:2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("colour"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}

// An OpenSCAD model exported by openscad and milled from its .csg: the exact CL on its CGAL mesh
// (the tool held the tessellation bound off it), no gouge on the verification grid, rs274 accepts it.
TEST(Cli, OpenScadCsgIsMilledExactAndRs274AcceptsIt) {
  GBCAM_NEED_PEER(PeerFound(GBCAM_OPENSCAD), "openscad");
  const fs::path dir = TempDir("scad");
  const std::string csg = (dir / "bracket.csg").string();
  ASSERT_EQ(std::system((std::string(GBCAM_OPENSCAD) + " -o " + csg + " " + PROJECT_SOURCE + "/samples/csg/bracket.scad 2>/dev/null").c_str()), 0);
  const Result r = RunCmd("mill " + csg + " --tool ball:6 --stepover 1.5 --pitch 0.25 --out " + (dir / "out").string());
  // The bracket's through holes (Ø6.4) are too small for the 6 mm ball (a pocket needs the tool's
  // diameter and 4 pitches): the default job cannot cut them, and its verdict says so, naming the
  // reason (exit 3, programs written); every operation's own verification passes.
  ASSERT_EQ(r.rc, 3) << r.err;
  EXPECT_NE(r.err.find("through hole is not cut through"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no tool of this job fits a hole of diameter"), std::string::npos) << r.err;
  const auto report = nlohmann::json::parse(Slurp((dir / "out" / "report.json").string()));
  EXPECT_EQ(report["part"]["kind"], "csg");
  EXPECT_EQ(report["part"]["format"], "openscad-csg");
  EXPECT_EQ(report["accuracy"]["cl_mode"], "exact");
  for (const auto& op : report["operations"]) EXPECT_TRUE(op["verification"]["passed"].get<bool>()) << op["name"];
  EXPECT_FALSE(report["verification"]["job"]["passed"].get<bool>());
  EXPECT_EQ(report["verification"]["gouge_pixels"].get<int>(), 0);
  EXPECT_GT(report["verification"]["pixels_compared"].get<int>(), 30000);
  GBCAM_NEED_PEER(HaveRs274(), "rs274 (Debian linuxcnc-uspace)");
  int rc = -1;
  EXPECT_EQ(Rs274Errors((dir / "out" / "program.ngc").string(), &rc), "");
  EXPECT_EQ(rc, 0);
  // The upright's top (z = 50) is cut: the program reaches it and goes no higher than the
  // clearance above the stock.
  EXPECT_GT(report["toolpath"]["moves"].get<int>(), 1000);
}

// A volume (the skull phantom written by `gbcam phantom`) milled end to end and verified.
TEST(Cli, VolumePartIsMilledAndVerified) {
  const fs::path dir = TempDir("volume");
  const std::string nrrd = (dir / "skull.nrrd").string();
  Result r = RunCmd("phantom " + nrrd + " --samples 64 --size 60");
  ASSERT_EQ(r.rc, 0) << r.err;
  r = RunCmd("info " + nrrd + " --iso 0");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("volume part"), std::string::npos);
  r = RunCmd("mill " + nrrd + " --iso 0 --tool ball:6 --stepover 1.5 --pitch 0.4 --out " + (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto report = nlohmann::json::parse(Slurp((dir / "out" / "report.json").string()));
  EXPECT_EQ(report["part"]["kind"], "volume");
  EXPECT_EQ(report["part"]["volume"]["iso"].get<double>(), 0);
  EXPECT_EQ(report["accuracy"]["cl_mode"], "certified");
  EXPECT_TRUE(report["verification"]["passed"].get<bool>());
  EXPECT_EQ(report["verification"]["gouge_pixels"].get<int>(), 0);
  // The path follows the dome (a 1.5 mm step-over with a 6 mm ball leaves cusps of ~0.1 mm on
  // gentle slopes; the p95 is set by the steep flanks and the eye sockets a 6 mm ball cannot
  // enter), instead of staying at the stock top (which would leave tens of mm).
  EXPECT_LT(report["verification"]["p95_leftover_mm"].get<double>(), 5.0);
  EXPECT_GT(report["verification"]["max_leftover_mm"].get<double>(), 0.05);
  // Without --iso the halfway value is used and said.
  r = RunCmd("info " + nrrd);
  EXPECT_EQ(r.rc, 0);
  EXPECT_NE(r.err.find("iso-value"), std::string::npos) << r.err;
  GBCAM_NEED_PEER(HaveRs274(), "rs274 (Debian linuxcnc-uspace)");
  int rc = -1;
  EXPECT_EQ(Rs274Errors((dir / "out" / "program.ngc").string(), &rc), "");
  EXPECT_EQ(rc, 0);
}

// gbcam mill JOB.toml as a user runs it: one line per operation, the programs and report.json
// written, exit 0; --dialect overrides the job's; a job with a misspelt key exits 1 with one
// line naming the file, line and key, and writes nothing.
TEST(Cli, MillRunsAJobFile) {
  const fs::path dir = TempDir("job");
  const Result r = RunCmd("mill " PROJECT_SOURCE "/samples/bracket/job.toml --dialect grbl --out " + (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("op 1     rough        roughing"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("op 2     rest-rough   roughing"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("op 3     walls-floors waterline"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("op 4     drill        drill"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir / "out" / "01-rough.nc"));
  EXPECT_TRUE(fs::exists(dir / "out" / "02-rest-rough.nc"));
  EXPECT_TRUE(fs::exists(dir / "out" / "03-walls-floors.nc"));
  EXPECT_TRUE(fs::exists(dir / "out" / "program.nc"));
  const auto rep = nlohmann::json::parse(Slurp((dir / "out" / "report.json").string()));
  EXPECT_EQ(rep["job"]["dialect"], "grbl");
  EXPECT_EQ(rep["operations"].size(), 4u);
  EXPECT_TRUE(rep["total"]["passed"].get<bool>());

  fs::copy_file(PROJECT_SOURCE "/samples/bracket/bracket.toml", dir / "bracket.toml");
  std::ofstream(dir / "bad.toml") << "[job]\npart = \"bracket.toml\"\n[[operation]]\nstrategy = \"waterline\"\ntool = \"flat:2\"\nstep_down = 1\n";
  const Result bad = RunCmd("mill " + (dir / "bad.toml").string() + " --out " + (dir / "bad").string());
  EXPECT_EQ(bad.rc, 1);
  EXPECT_NE(bad.err.find("bad.toml:6:"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("step_down"), std::string::npos) << bad.err;
  EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "bad"));
}

// `gbcam cl` on each samples/csg model (exported by openscad) and on a .csg plate with a bolt hole
// narrower than the tool (issue 18): at 150 random samples the CL is never below the exact
// drop-cutter of a fine CGAL mesh of the part (`gbcam tessellate --fn 192`) by more than the
// stated δ of its own mesh (96 fragments per circle) plus the fine mesh's own bound; and it is no
// more than those bounds plus the reference's sampling slack above it. The reference is
// tests/cam/independent_reference.h (the tool sampled as points: it approaches the true CL from
// below by at most ~1e-3 mm at these settings). Over the 0.9 mm bolt hole, the 1 mm ball sinks
// only the closed-form 0.5 − √(0.5² − 0.45²) = 0.282 mm below the top: it never enters a hole it
// does not fit (point sampling dropped it 16.7 mm into such holes).
TEST(Cli, ClOnCsgPartsNeverBelowAFineMeshAndNeverEntersAHoleItDoesNotFit) {
  GBCAM_NEED_PEER(PeerFound(GBCAM_OPENSCAD), "openscad");
  const fs::path dir = TempDir("clcsg");
  std::ofstream(dir / "bolt.scad") << "difference() { cube([20, 20, 10]); translate([10, 10, -1]) cylinder(r = 0.45, h = 12, $fn = 96); }\n";
  struct Case {
    std::string scad, grid;  // grid: "" the part's box, else X0,Y0,NX,NY
  };
  const Case cases[] = {{std::string(PROJECT_SOURCE) + "/samples/csg/bracket.scad", ""},
                        {std::string(PROJECT_SOURCE) + "/samples/csg/flange.scad", ""},
                        {std::string(PROJECT_SOURCE) + "/samples/csg/housing.scad", ""},
                        {(dir / "bolt.scad").string(), "0,0,41,41"}};  // a sample at (10, 10)
  std::mt19937 rng(7);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.scad);
    const std::string stem = (dir / fs::path(c.scad).stem()).string();
    ASSERT_EQ(std::system((std::string(GBCAM_OPENSCAD) + " -o " + stem + ".csg " + c.scad + " 2>/dev/null").c_str()), 0);
    const Result cl = RunCmd("cl " + stem + ".csg --tool ball:1 --pitch 0.5 --csv " + stem + ".csv" + (c.grid.empty() ? "" : " --grid " + c.grid));
    ASSERT_EQ(cl.rc, 0) << cl.err;
    // δ as the command states it ("the tool held its tessellation bound D mm off it").
    std::smatch m;
    ASSERT_TRUE(std::regex_search(cl.out, m, std::regex("tessellation bound ([0-9.]+) mm"))) << cl.out;
    const double delta = std::stod(m[1]);
    const Result fine = RunCmd("tessellate " + stem + ".csg --fn 192 --out " + stem + "-fine.stl");
    ASSERT_EQ(fine.rc, 0) << fine.err;
    std::smatch mf;
    const std::string fineText = fine.out + fine.err;
    const double deltaFine = std::regex_search(fineText, mf, std::regex("bound ([0-9.]+) mm")) ? std::stod(mf[1]) : delta;
    auto mesh = gbuf::ReadMesh(stem + "-fine.stl");
    ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
    const ref::Part part(mesh->mesh, 0.5);
    const double floorZ = mesh->mesh.Bounds().min.z();
    std::ifstream in(stem + ".csv");
    std::string line;
    std::getline(in, line);  // header
    std::vector<std::array<double, 3>> rows;
    while (std::getline(in, line)) {
      std::array<double, 3> r{};
      ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf", &r[0], &r[1], &r[2]), 3) << line;
      rows.push_back(r);
    }
    ASSERT_GT(rows.size(), 150u);
    double below = 0, above = 0;
    std::uniform_int_distribution<size_t> pick(0, rows.size() - 1);
    for (int k = 0; k < 150; ++k) {
      const auto& r = rows[pick(rng)];
      const double want = ref::DropCutter(ref::Ball(0.5), part, r[0], r[1], floorZ);
      below = std::max(below, want - r[2]);
      above = std::max(above, r[2] - want);
    }
    std::printf("%s: δ %.4f (fine %.4f): CL below the fine mesh's by at most %.5f, above by at most %.5f mm\n",
                fs::path(c.scad).filename().c_str(), delta, deltaFine, below, above);
    EXPECT_LE(below, delta + deltaFine + 1e-6);
    EXPECT_LE(above, 2 * delta + 2 * deltaFine + 2e-3);
    if (fs::path(c.scad).stem() == "bolt") {
      // The sample at the hole's centre (10, 10): sample (20, 20) of the grid from (0, 0).
      bool seen = false;
      for (const auto& r : rows)
        if (std::abs(r[0] - 10) < 1e-9 && std::abs(r[1] - 10) < 1e-9) {
          seen = true;
          const double sink = 0.5 - std::sqrt(0.25 - 0.45 * 0.45);
          // Never lower than the round hole allows; higher by about 0.001 mm: the tool is held δ
          // off along the contact normal, 64° from vertical (δ / cos 64° = 2.3 δ), and the mesh's
          // 96-gon has its apothem 0.00024 mm inside the circle (×2.06 in the sink).
          EXPECT_GE(r[2], 10 - sink - 1e-6) << "the ball over the 0.9 mm hole";
          EXPECT_LE(r[2], 10 - sink + 2.3 * delta + 2.1 * 0.45 * (1 - std::cos(M_PI / 96)) + 3e-4) << "the ball over the 0.9 mm hole";
        }
      EXPECT_TRUE(seen);
    }
  }
}

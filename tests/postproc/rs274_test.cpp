// LinuxCNC's interpreter accepts our LinuxCNC programs, and the canonical moves it prints match
// our Toolpath move by move within 1e-4 mm: rs274 prints 4 decimals (±5e-5) of a program written
// with 4 decimals (±5e-5), so 1e-4 is the bound the two roundings allow.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../peers.h"
#include "../compare.h"
#include "postproc/gcode_writer.h"
#include "../rs274.h"
#include "sample_paths.h"

namespace {

void ExpectRs274Agrees(const toolpath::Toolpath& tp, const std::string& name, bool inch = false) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const postproc::Dialect& d = *postproc::FindDialect("linuxcnc");
  postproc::PostOptions po;
  po.headerComments = {name};
  po.inch = inch;
  auto prog = postproc::WriteProgram(tp, d, po);
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  const std::string path = (std::filesystem::temp_directory_path() / (name + ".ngc")).string();
  std::ofstream(path) << prog->Text();
  const rs274::Run run = rs274::Execute(path);
  EXPECT_EQ(run.rc, 0) << run.errors;
  EXPECT_EQ(run.errors, "");
  // Motions: the posted path (what the dialect says), cycles expanded as rs274 expands them.
  const toolpath::Toolpath want = rs274::Motions(prog->said.path);
  cmp::Tolerance tol;
  tol.commandedAxesOnly = true;  // rs274 starts at the origin; our first retract commands Z only
  // mm: 4 decimals written, 4 printed. inch: rs274 prints 4 decimals of an inch (±1.27 µm), and
  // computes peck depths R − k·Q from the rounded R and Q (±0.127 µm each, three pecks here):
  // the check cannot be finer than 0.5e-4 in + 4 · 0.5e-5 in.
  tol.mm = inch ? (0.5e-4 + 4 * 0.5e-5) * 25.4 + 1e-9 : 1e-4 + 1e-9;
  tol.arcCentreMm = tol.mm;
  tol.feed = inch ? 0.05 * 25.4 + 1e-9 : 0.05 + 5e-5;  // F written with 1 decimal
  tol.seconds = 5e-4;
  cmp::ExpectSame(want, run.motions, tol);
  // Tool, spindle and coolant events in order. LinuxCNC's M6 and M30 also stop the spindle:
  // those stops are the controller's, not the path's.
  std::vector<std::string> got;
  for (size_t k = 0; k < run.events.size(); ++k) {
    const bool beforeTool = k + 1 < run.events.size() && run.events[k + 1].rfind("tool ", 0) == 0;
    const bool repeatAtEnd = k + 1 == run.events.size() && k > 0 && run.events[k - 1] == "spindle off";
    if (run.events[k] == "spindle off" && (beforeTool || repeatAtEnd)) continue;
    got.push_back(run.events[k]);
  }
  EXPECT_EQ(rs274::Events(tp), got);
}

}  // namespace

TEST(Rs274, AcceptsAndAgreesOnThePlainPath) { ExpectRs274Agrees(samplepath::Plain(), "plain"); }

TEST(Rs274, AcceptsAndAgreesOnArcsInEveryPlaneHelicesAndCycles) {
  ExpectRs274Agrees(samplepath::Rich(), "rich");
}

TEST(Rs274, AcceptsAndAgreesOnTheInchProgram) { ExpectRs274Agrees(samplepath::Rich(), "rich-inch", true); }

TEST(Rs274, RejectsABrokenProgramSoTheCheckCanFail) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const std::string path = (std::filesystem::temp_directory_path() / "broken.ngc").string();
  std::ofstream(path) << "G21 G90\nG1 X10 Y10\nM30\n";  // G1 with no feed
  const rs274::Run run = rs274::Execute(path);
  EXPECT_NE(run.rc, 0);
  EXPECT_NE(run.errors.find("feed"), std::string::npos) << run.errors;
}

// The Fanuc program (R-format arcs, N blocks, decimal points, %), read by LinuxCNC's interpreter
// (which takes all of those; only its O line and Fanuc's millisecond dwells differ): its motions
// match what the post says, an independent check of the R-arc centres.
TEST(Rs274, ReadsOurFanucArcsAsWeMeanThem) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const postproc::Dialect& d = *postproc::FindDialect("fanuc");
  auto prog = postproc::WriteProgram(samplepath::Rich(), d);
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  std::string text;
  for (const auto& l : prog->lines)
    if (l.rfind("O", 0) != 0) text += l + "\n";
  const std::string path = (std::filesystem::temp_directory_path() / "fanuc-for-rs274.ngc").string();
  std::ofstream(path) << text;
  const rs274::Run run = rs274::Execute(path);
  EXPECT_EQ(run.rc, 0) << run.errors;
  cmp::Tolerance tol;
  tol.commandedAxesOnly = true;
  tol.mm = 5e-4 + 5e-5 + 1e-9;  // 3 decimals written, 4 printed
  tol.arcCentreMm = 2e-3;       // from R: ≤ 4·0.0005/sin 7.5° would be 0.015; these sweeps are ≥ 45°
  tol.feed = 0.05 + 5e-5;
  tol.seconds = 1e9;            // Fanuc's P is milliseconds, LinuxCNC's seconds: not compared
  cmp::ExpectSame(rs274::Motions(prog->said.path), run.motions, tol);
}

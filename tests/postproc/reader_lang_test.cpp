// The reader on everyone's G-code (issue 24, item 6): parameters and expressions, O-word
// subroutines and loops, G28/G30, G53, G43.1, G92/G52, and a Fusion-style header — each program
// read by our reader and run by LinuxCNC's rs274 (an independent interpreter), whose canonical
// moves ours must match within 1e-4 mm: rs274 prints 4 decimals (±5e-5 mm) and our values are
// exact (or off by 1e-12 of arithmetic), so 1e-4 is twice the printing's error.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "../compare.h"
#include "../peers.h"
#include "../rs274.h"
#include "postproc/gcode_reader.h"

namespace fs = std::filesystem;
using gbuf::ErrorCode;

namespace {

// rs274's parameter file for these programs (inches, ascending): G28 at machine (1, 2, 3) in,
// G30 at (−0.5, 0.25, 2) in; every work offset zero.
const char* kVar = "5161 1\n5162 2\n5163 3\n5181 -0.5\n5182 0.25\n5183 2\n5220 1\n";
// Its tool table (inches): tool 1 is 6 mm across, tool 2 6.35 mm across and 1 in long.
const char* kTools = "T1 P1 D0.23622047244094488 Z0\nT2 P2 D0.25 Z+1.0\n";

postproc::ReaderOptions Options() {
  postproc::ReaderOptions o;
  o.g28[0] = 25.4, o.g28[1] = 50.8, o.g28[2] = 76.2;
  o.g30[0] = -12.7, o.g30[1] = 6.35, o.g30[2] = 50.8;
  // rs274's tool table (tests/rs274.h): tool 2 is 1 in long, tool 1 has length 0.
  o.toolLengthsMm = {{1, 0.0}, {2, 25.4}};
  o.toolDiametersMm = {{1, 6.0}, {2, 6.35}};
  o.start = toolpath::Point3{0, 0, 0};  // rs274 starts at the origin
  return o;
}

void ExpectSameAsRs274(const std::string& program, const std::string& name) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  auto ours = postproc::ReadGcode(program, name + ".ngc", Options());
  ASSERT_TRUE(ours.ok()) << ours.status().ToString() << "\n" << program;
  const std::string path = (fs::temp_directory_path() / (name + "-" + std::to_string(::getpid()) + ".ngc")).string();
  std::ofstream(path) << program;
  const rs274::Run run = rs274::Execute(path, kVar, kTools, true);
  fs::remove(path);
  ASSERT_EQ(run.rc, 0) << run.errors;
  EXPECT_EQ(run.errors, "");
  cmp::Tolerance tol;
  tol.mm = tol.arcCentreMm = 1e-4;
  tol.feed = 0.05 + 1e-9;
  tol.seconds = 5e-4;
  const toolpath::Toolpath mine = rs274::Motions(ours->toolpath);
  if (mine.size() != run.motions.size()) {
    for (const auto& m : mine.moves()) std::printf("ours   %s\n", cmp::Describe(m).c_str());
    for (const auto& m : run.motions.moves()) std::printf("rs274  %s\n", cmp::Describe(m).c_str());
  }
  cmp::ExpectSame(mine, run.motions, tol);
}

}  // namespace

TEST(ReaderLanguage, ExpressionsFollowLinuxCncsPrecedenceAndFunctions) {
  // Each value written as an X word, read by both; rs274 prints the traverse to it.
  const std::string program =
      "G21 G90\n"
      "#1 = 3\n"
      "#<two> = 2\n"
      "#<_g> = [#1 ** #<two>]\n"           // 9
      "G0 X[1 + 2 * 3] Y[[1 + 2] * 3]\n"   // 7, 9
      "G0 X[2 ** 3 ** 2] Y[10 - 4 - 3]\n"  // left to right: 64, 3
      "G0 X[-7 MOD 3] Y[7 MOD -3]\n"       // LinuxCNC's MOD: 2, 1
      "G0 X[SIN[30] * 10] Y[ATAN[1]/[1]]\n"  // degrees: 5, 45
      "G0 X[SQRT[#<_g>] + ABS[-1.5]] Y[FIX[-2.5] + FUP[2.1] + ROUND[2.5]]\n"  // 4.5, 4
      "G0 X[1 LT 2 AND 3 GT 2] Y[[0.00001 EQ 0] + EXISTS[#<two>] + EXISTS[#<nope>]]\n"  // 1, 2
      "G0 X[ACOS[0.5] + ASIN[1] + LN[EXP[2]]] Y#[1 + 0]\n"  // 152, 3
      "#1 = 5 #2 = [#1 + 1]\n"             // #2 takes #1 before the line: 4
      "G0 X#2 Y#1\n"
      "M30\n";
  ExpectSameAsRs274(program, "expressions");
  auto r = postproc::ReadGcode(program, "e.ngc", Options());
  ASSERT_TRUE(r.ok());
  // Analytic values, independent of rs274: the last traverse is X4 Y5.
  const auto& last = std::get<toolpath::Rapid>(r->toolpath.moves().back());
  EXPECT_DOUBLE_EQ(last.to.x, 4);
  EXPECT_DOUBLE_EQ(last.to.y, 5);
}

TEST(ReaderLanguage, SubroutinesAndLoopsRunAsLinuxCncRunsThem) {
  const std::string program =
      "G21 G90 F500\n"
      "o<square> sub\n"                      // a square of side #1 at depth #2
      "  G0 X0 Y0\n"
      "  G1 Z#2\n"
      "  G1 X#1\n"
      "  G1 Y#1\n"
      "  G1 X0\n"
      "  G1 Y0\n"
      "  #<side> = [#1 * 2]\n"               // local: gone after the call
      "  G0 Z5\n"
      "o<square> endsub\n"
      "G0 Z5\n"
      "#<d> = 0\n"
      "o101 while [#<d> GT -1.5]\n"
      "  #<d> = [#<d> - 0.5]\n"
      "  o<square> call [10 + #<d> * 2] [#<d>]\n"
      "o101 endwhile\n"
      "o102 repeat [3]\n"
      "  G91 G1 X1\n"
      "o102 endrepeat\n"
      "G90\n"
      "#3 = 0\n"
      "o103 do\n"
      "  #3 = [#3 + 1]\n"
      "  o104 if [#3 EQ 2]\n"
      "    G1 Y7\n"
      "  o104 elseif [#3 EQ 3]\n"
      "    G1 Y8\n"
      "  o104 else\n"
      "    G1 Y6\n"
      "  o104 endif\n"
      "  o105 if [#3 GE 4]\n"
      "    o103 break\n"
      "  o105 endif\n"
      "o103 while [1]\n"
      "M30\n";
  ExpectSameAsRs274(program, "subroutines");
  auto r = postproc::ReadGcode(program, "s.ngc", Options());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  // Three squares of 4 sides each (12 feeds + 3 plunges), three X steps, four Y moves.
  int feeds = 0;
  for (const auto& m : r->toolpath.moves()) feeds += std::holds_alternative<toolpath::Feed>(m);
  EXPECT_EQ(feeds, 3 * 5 + 3 + 4);
}

TEST(ReaderLanguage, HomeMachineCoordinatesToolLengthAndAxisOffsetsMatchRs274) {
  const std::string program =
      "G21 G90 G17\n"
      "G0 X10 Y20 Z30\n"
      "G28 Z40\n"             // through Z40 to the G28 Z (76.2 mm)
      "G91 G28 X0 Y0\n"       // X and Y home from where they are
      "G90\n"
      "G30\n"                 // every axis to the G30 position
      "G0 X1 Y2 Z3\n"
      "G28.1\n"               // store this as the G28 position
      "G0 X50 Y50 Z50\n"
      "G28\n"                 // back to (1, 2, 3)
      "G53 G0 X5 Y6 Z-1\n"    // machine coordinates
      "G92 X100 Y100\n"       // here is now X100 Y100
      "G0 X110 Y90\n"
      "G52 X-5\n"             // a local offset replaces G92's X
      "G0 X0\n"
      "G92.1\n"
      "G0 X7 Y8\n"
      "T2 M6\n"
      "G43 H2\n"              // 25.4 mm long: the tip's Z drops by its length
      "G0 X9\n"
      "G43.1 Z1\n"            // a 1 mm length instead
      "G0 Y1\n"
      "G49\n"
      "G0 X0 Y0 Z10\n"
      "M30\n";
  ExpectSameAsRs274(program, "home");
}

// A header as Fusion 360 writes it for LinuxCNC (retract home in Z, work offset, tool length,
// a # parameter for the depth).
TEST(ReaderLanguage, AFusionStyleHeaderReadsAndSimulates) {
  const std::string program =
      "%\n"
      "(1001)\n"
      "(T2 D=3 CR=0 - ZMIN=-2 - FLAT END MILL)\n"
      "G90 G94 G17\n"
      "G21\n"
      "(2D CONTOUR1)\n"
      "G28 G91 Z0\n"
      "G90\n"
      "T2 M6\n"
      "S8000 M3\n"
      "G54\n"
      "M8\n"
      "#<depth> = -2\n"
      "G0 X-5 Y-5\n"
      "G43 Z15 H2\n"
      "G0 Z5\n"
      "G1 Z#<depth> F300\n"
      "G1 X20 F[300 * 2]\n"
      "G3 X25 Y0 I0 J5\n"
      "G1 Y-5\n"
      "G0 Z15\n"
      // A contour with cutter compensation (tool 2: 6.35 mm): lead-in line, outside corners
      // (rounded at the tool's radius), inside corners (line-line, line-arc, arc-line), both
      // arc directions, G40 and a lead-out.
      "G0 X-20 Y-20\n"
      "G1 Z#<depth> F300\n"
      "G41 D2\n"
      "G1 X0 Y0 F600\n"
      "G1 X40\n"
      "G1 Y20\n"
      "G2 X30 Y30 I-10 J0\n"
      "G1 X10\n"
      "G3 X0 Y20 I0 J-10\n"
      "G1 Y0\n"
      "G40\n"
      "G1 X-20 Y-20\n"
      "G42 D2\n"
      "G1 X0 Y5\n"
      "G1 Y20\n"
      "G1 X15 Y25\n"
      "G1 X30 Y20\n"
      "G40 G1 X30 Y-20\n"
      "G0 Z15\n"
      "M9\n"
      "G28 G91 Z0\n"
      "G90\n"
      "M5\n"
      "M30\n"
      "%\n";
  ExpectSameAsRs274(program, "fusion");
}

TEST(ReaderLanguage, WhatStaysUnsupportedFailsWithLineAndColumn) {
  struct Case {
    std::string text;
    ErrorCode code;
    int line, col;
  };
  const std::vector<Case> cases = {
      {"G21\n#<nope> = [#<missing> + 1]\n", ErrorCode::kGcodeBadValue, 2, 12},
      {"G21\nG0 X[1 + ]\n", ErrorCode::kGcodeSyntax, 2, 10},
      {"G21\nG0 X[1 / 0]\n", ErrorCode::kGcodeBadValue, 2, 8},
      {"G21\nG0 X[FOO[1]]\n", ErrorCode::kGcodeUnsupported, 2, 6},
      {"G21\no100 call\n", ErrorCode::kGcodeBadValue, 2, 1},
      {"G21\no101 while [1]\nG0 X1\no101 endwhile\n", ErrorCode::kGcodeBadValue, 2, 1},  // runs away
      {"G21\nG10 L2 P1 X0\n", ErrorCode::kGcodeUnsupported, 2, 1},
      {"G21\nG53 G91 G0 X1\n", ErrorCode::kGcodeBadValue, 2, 1},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    postproc::ReaderOptions o = Options();
    o.maxBlocks = 1000;
    auto r = postproc::ReadGcode(c.text, "bad.ngc", o);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), c.code) << r.status().ToString();
    EXPECT_EQ(r.status().loc().line, c.line) << r.status().ToString();
    EXPECT_EQ(r.status().loc().column, c.col) << r.status().ToString();
  }
  // A line-by-line controller cannot jump: O-word control flow is refused there.
  postproc::LineReader lr("lines.ngc", {});
  std::vector<toolpath::Move> moves;
  EXPECT_TRUE(lr.Read("#1 = 2", 1, moves).ok());
  const gbuf::Status s = lr.Read("o100 repeat [#1]", 2, moves);
  EXPECT_EQ(s.code(), ErrorCode::kGcodeUnsupported);
}

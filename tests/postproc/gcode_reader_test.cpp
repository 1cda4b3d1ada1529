// G-code reader: the reject corpus (one file per rule, the expected error on its first line),
// and what the reader must understand correctly.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "postproc/gcode_reader.h"

namespace fs = std::filesystem;
using gbuf::ErrorCode;

namespace {

postproc::ReadResult Read(const std::string& text, const char* dialect = "linuxcnc") {
  postproc::ReaderOptions o;
  o.dialect = postproc::FindDialect(dialect);
  auto r = postproc::ReadGcode(text, "test.ngc", o);
  EXPECT_TRUE(r.ok()) << r.status().ToString() << "\n" << text;
  return r.ok() ? std::move(r).value() : postproc::ReadResult{};
}

template <class T>
const T& Nth(const toolpath::Toolpath& tp, int n) {
  int k = 0;
  for (const auto& m : tp.moves())
    if (auto* p = std::get_if<T>(&m))
      if (k++ == n) return *p;
  static T none;
  ADD_FAILURE() << "no move #" << n << " of that kind";
  return none;
}

}  // namespace

TEST(GcodeRejectCorpus, EveryFileGivesExactlyItsError) {
  const fs::path dir = fs::path(GBCAM_TEST_DATA) / "gcode-reject";
  const std::regex expect(R"(^\(expect: ([a-z_]+) (\d+):(\d+)( dialect=([a-z0-9]+))?\)$)");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".ngc") continue;
    ++files;
    std::ifstream in(e.path());
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    std::smatch m;
    const std::string first = text.substr(0, text.find('\n'));
    ASSERT_TRUE(std::regex_match(first, m, expect)) << e.path() << ": first line must say what it expects";
    postproc::ReaderOptions o;
    o.dialect = postproc::FindDialect(m[5].matched ? m[5].str() : "linuxcnc");
    ASSERT_NE(o.dialect, nullptr) << e.path();
    auto r = postproc::ReadGcode(text, e.path().filename().string(), o);
    ASSERT_FALSE(r.ok()) << e.path().filename() << " was accepted";
    EXPECT_EQ(gbuf::ErrorCodeName(r.status().code()), m[1].str()) << e.path().filename() << ": " << r.status().ToString();
    EXPECT_EQ(r.status().loc().line, std::stoi(m[2])) << e.path().filename() << ": " << r.status().ToString();
    EXPECT_EQ(r.status().loc().column, std::stoi(m[3])) << e.path().filename() << ": " << r.status().ToString();
  }
  EXPECT_GE(files, 30);
}

TEST(GcodeReader, ArcRadiusToleranceIsLinuxCncs) {
  // Metric: t_abs = 2·0.01·√2 = 0.0283 mm; the end radius may differ by up to that.
  const std::string head = "G21 G90 F100\nG0 X0 Y0 Z1\n";
  EXPECT_TRUE(postproc::ReadGcode(head + "G2 X10.02 Y0 I5 J0\n", "ok.ngc").ok());
  EXPECT_EQ(postproc::ReadGcode(head + "G2 X10.04 Y0 I5 J0\n", "bad.ngc").status().code(), ErrorCode::kGcodeArcRadius);
  // Relative part: a 1000 mm arc may be off by 0.1 % (1 mm), not more.
  EXPECT_TRUE(postproc::ReadGcode(head + "G2 X2000.9 Y0 I1000 J0\n", "big.ngc").ok());
  EXPECT_EQ(postproc::ReadGcode(head + "G2 X2001.2 Y0 I1000 J0\n", "big2.ngc").status().code(), ErrorCode::kGcodeArcRadius);
}

TEST(GcodeReader, InchIsConvertedOnceAndIncrementalAdds) {
  const auto r = Read("G20 G90 F10\nG0 X1 Y2 Z0.5\nG91 G1 X0.5 Y-1\nG90 G1 Z-0.1\nM30\n");
  const auto& f0 = Nth<toolpath::Feed>(r.toolpath, 0);
  EXPECT_NEAR(f0.to.x, 38.1, 1e-12);
  EXPECT_NEAR(f0.to.y, 25.4, 1e-12);
  EXPECT_NEAR(f0.feedMmPerMin, 254, 1e-12);
  EXPECT_NEAR(Nth<toolpath::Feed>(r.toolpath, 1).to.z, -2.54, 1e-12);
  EXPECT_TRUE(r.inch);
}

TEST(GcodeReader, RFormatArcsPickTheShortOrLongWay) {
  // From (0,0) to (10,0) with R 5: a half circle either way; R 10: the short arc's centre is to
  // the right of the chord for G2, left for G3; a negative R takes the long way.
  const auto r = Read("G21 G90 F100\nG0 X0 Y0 Z0\nG2 X10 Y0 R10\nG3 X0 Y0 R10\nG2 X10 Y0 R-10\nM30\n");
  const double h = std::sqrt(100 - 25);
  EXPECT_NEAR(Nth<toolpath::Arc>(r.toolpath, 0).center.y, -h, 1e-12);
  EXPECT_NEAR(Nth<toolpath::Arc>(r.toolpath, 0).center.x, 5, 1e-12);
  EXPECT_NEAR(Nth<toolpath::Arc>(r.toolpath, 1).center.y, -h, 1e-12);  // G3 from (10,0) back: left of that chord
  EXPECT_NEAR(Nth<toolpath::Arc>(r.toolpath, 2).center.y, h, 1e-12);
  EXPECT_GT(toolpath::ArcSweep({0, 0, 0}, Nth<toolpath::Arc>(r.toolpath, 2)), M_PI);
}

TEST(GcodeReader, AbsoluteArcCentresAndPlanes) {
  const auto r = Read("G21 G90 F100\nG0 X0 Y0 Z0\nG90.1 G2 X10 Y0 I5 J0\nG91.1 G18 G3 X0 Z10 I-5 K5\nM30\n");
  EXPECT_NEAR(Nth<toolpath::Arc>(r.toolpath, 0).center.x, 5, 1e-12);
  const auto& xz = Nth<toolpath::Arc>(r.toolpath, 1);
  EXPECT_EQ(xz.plane, toolpath::Plane::kXZ);
  EXPECT_NEAR(xz.center.x, 5, 1e-12);
  EXPECT_NEAR(xz.center.z, 5, 1e-12);
}

TEST(GcodeReader, CannedCyclesRepeatWithStickyWordsAndKeepTheirLines) {
  const auto r = Read("G21 G90\nG0 X0 Y0 Z10\nG98 G83 X5 Y5 Z-6 R2 Q2.5 F100\nX8\nG99 X9 Y1\nG80\nM30\n");
  const auto& d0 = Nth<toolpath::Drill>(r.toolpath, 0);
  const auto& d1 = Nth<toolpath::Drill>(r.toolpath, 1);
  const auto& d2 = Nth<toolpath::Drill>(r.toolpath, 2);
  EXPECT_EQ(d0.cycle, toolpath::DrillCycle::kPeck);
  EXPECT_EQ(d1.x, 8);
  EXPECT_EQ(d1.y, 5);
  EXPECT_EQ(d1.bottomZ, -6);
  EXPECT_EQ(d1.peckMm, 2.5);
  EXPECT_TRUE(d1.returnToInitial);
  EXPECT_FALSE(d2.returnToInitial);
  EXPECT_EQ(r.toolpath.line(2), 4);  // moves map to program lines
}

TEST(GcodeReader, DialectWordsForDwellAndMarlinMessages) {
  // Haas: P with a point is seconds, without milliseconds.
  EXPECT_NEAR(Nth<toolpath::Dwell>(Read("G21\nG4 P2.\nM30\n", "haas").toolpath, 0).seconds, 2, 1e-12);
  EXPECT_NEAR(Nth<toolpath::Dwell>(Read("G21\nG4 P2\nM30\n", "haas").toolpath, 0).seconds, 0.002, 1e-12);
  // M400 and M117 are Marlin's words, nobody else's.
  EXPECT_EQ(postproc::ReadGcode("G21\nM400\nM30\n", "l.ngc").status().code(), ErrorCode::kGcodeUnsupported);
  EXPECT_NEAR(Nth<toolpath::Dwell>(Read("G21\nG4 P500\nM30\n", "fanuc").toolpath, 0).seconds, 0.5, 1e-12);
  EXPECT_NEAR(Nth<toolpath::Dwell>(Read("G21\nG4 X1.5\nM30\n", "fanuc").toolpath, 0).seconds, 1.5, 1e-12);
  EXPECT_NEAR(Nth<toolpath::Dwell>(Read("G21\nG4 P0.5\nM30\n", "linuxcnc").toolpath, 0).seconds, 0.5, 1e-12);
  const auto m = Read("G21\nG4 S2\nM0 Change to tool 2 (3 mm) now\nM400\n", "marlin");
  EXPECT_NEAR(Nth<toolpath::Dwell>(m.toolpath, 0).seconds, 2, 1e-12);
  EXPECT_EQ(Nth<toolpath::Stop>(m.toolpath, 0).message, "Change to tool 2 (3 mm) now");
}

TEST(GcodeReader, UnknownStartTakesTheFirstProgrammedValues) {
  // "G0 Z25" then "X1 Y2": no phantom move from the origin.
  const auto r = Read("G21 G90\nG0 Z25\nX1 Y2\nG1 Z-1 F100\nM30\n");
  EXPECT_EQ(r.toolpath.start(), (toolpath::Point3{1, 2, 25}));
  const auto& first = Nth<toolpath::Rapid>(r.toolpath, 0);
  EXPECT_EQ(first.axes, toolpath::kAxisZ);
  EXPECT_EQ(first.to, (toolpath::Point3{1, 2, 25}));
}

TEST(GcodeReader, ProgramFramingAndWarnings) {
  const auto r = Read("%\nO1000 (PART)\nN10 G21 G90\nN20 G0 X1 Y1. Z1.\nN30 M30\n%\nG0 X5\n", "fanuc");
  EXPECT_TRUE(r.programEnd);
  ASSERT_EQ(r.warnings.size(), 2u);
  EXPECT_NE(r.warnings[0].find("after the program end"), std::string::npos);
  EXPECT_NE(r.warnings[1].find("1 coordinates have no decimal point"), std::string::npos) << r.warnings[1];
  const auto noEnd = Read("G21\nG0 X1 Y1 Z1\n");
  EXPECT_FALSE(noEnd.programEnd);
  EXPECT_NE(noEnd.warnings.back().find("no end"), std::string::npos);
}

// What LinuxCNC accepts, we accept (each checked with rs274 by the reviewer of this code).
TEST(GcodeReader, ReadsWhatLinuxCncReads) {
  const auto sp = Read("G21 G90\nG0 X1 0 Y - 5 Z1\nM30\n");  // blanks inside numbers
  EXPECT_EQ(Nth<toolpath::Rapid>(sp.toolpath, 0).to, (toolpath::Point3{10, -5, 1}));
  Read("G21\nG64 P0.01 Q0.01\nM30\n");
  const auto turns = Read("G21 G90 F100\nG0 X0 Y0 Z0\nG2 X10 Y0 R5 P2\nM30\n");
  EXPECT_EQ(Nth<toolpath::Arc>(turns.toolpath, 0).turns, 2);
  Read("G21 G90\nG80 G0 X1 Y1 Z1\nM30\n");
  Read("G20 G90\nS40000 M3\nM5\nM30\n");  // S is not a length: no inch scaling for the limit
}

// And what LinuxCNC refuses, we refuse.
TEST(GcodeReader, RefusesWhatLinuxCncRefuses) {
  const std::string head = "G21 G90 F100\nG0 X0 Y0 Z5\n";
  // A new cycle takes its R anew.
  EXPECT_EQ(postproc::ReadGcode(head + "G83 X1 Y1 Z-2 R1 Q1\nG81 X3 Z-2\n", "a.ngc").status().code(), ErrorCode::kGcodeMissingWord);
  // R alone drills nothing: it is a word without a use.
  EXPECT_EQ(postproc::ReadGcode(head + "G81 X1 Y1 Z-2 R1\nR2\n", "b.ngc").status().code(), ErrorCode::kGcodeUnusedWord);
  // Coolant off together with coolant on.
  EXPECT_EQ(postproc::ReadGcode("G21\nM7 M8 M9\n", "c.ngc").status().code(), ErrorCode::kGcodeModalConflict);
  EXPECT_TRUE(postproc::ReadGcode("G21\nM7 M8\nM30\n", "d.ngc").ok());
  // An R arc short of half the chord by more than rounding.
  EXPECT_EQ(postproc::ReadGcode(head + "G2 X10 Y0 R4.99\n", "e.ngc").status().code(), ErrorCode::kGcodeArcGeometry);
  // A number no double holds.
  EXPECT_EQ(postproc::ReadGcode("G21\nG0 X" + std::string(320, '9') + "\n", "f.ngc").status().code(), ErrorCode::kGcodeSyntax);
  // Canned cycles drill along Z: not in G18.
  EXPECT_EQ(postproc::ReadGcode(head + "G18\nG81 X1 Y1 Z-2 R1\n", "g.ngc").status().code(), ErrorCode::kGcodeUnsupported);
}

TEST(GcodeReader, WorkOffsetsThatLiveInTheControllerAreRefused) {
  const std::string prog = "G21 G90 F100\nG54 G0 X0 Y0 Z5\nG55 G0 X0 Y0\nM30\n";
  EXPECT_EQ(postproc::ReadGcode(prog, "w.ngc").status().code(), ErrorCode::kGcodeUnsupported);
  postproc::ReaderOptions o;
  o.workOffsetsGiven = true;
  o.workOffsets[1][0] = 100;  // G55 X zero at machine X 100
  auto r = postproc::ReadGcode(prog, "w.ngc", o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(Nth<toolpath::Rapid>(r->toolpath, 1).to.x, 100);
}

TEST(GcodeReader, IncrementalFromAnUnknownStartKeepsItsMove) {
  const auto r = Read("G21 G90\nG0 Z5\nG91 G0 X10\nM30\n");
  EXPECT_EQ(r.toolpath.start().x, 0);  // the assumed start, as warned
  EXPECT_EQ(Nth<toolpath::Rapid>(r.toolpath, 1).to.x, 10);
  EXPECT_NE(r.warnings[0].find("assumed to start at 0"), std::string::npos);
}

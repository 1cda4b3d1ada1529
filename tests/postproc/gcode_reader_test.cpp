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
const T& Nth(const cam::Toolpath& tp, int n) {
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
  const std::regex expect(R"(^\(expect: ([a-z_]+) (\d+):(\d+)\)$)");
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
    auto r = postproc::ReadGcode(text, e.path().filename().string());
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
  const auto& f0 = Nth<cam::Feed>(r.toolpath, 0);
  EXPECT_NEAR(f0.to.x, 38.1, 1e-12);
  EXPECT_NEAR(f0.to.y, 25.4, 1e-12);
  EXPECT_NEAR(f0.feedMmPerMin, 254, 1e-12);
  EXPECT_NEAR(Nth<cam::Feed>(r.toolpath, 1).to.z, -2.54, 1e-12);
  EXPECT_TRUE(r.inch);
}

TEST(GcodeReader, RFormatArcsPickTheShortOrLongWay) {
  // From (0,0) to (10,0) with R 5: a half circle either way; R 10: the short arc's centre is to
  // the right of the chord for G2, left for G3; a negative R takes the long way.
  const auto r = Read("G21 G90 F100\nG0 X0 Y0 Z0\nG2 X10 Y0 R10\nG3 X0 Y0 R10\nG2 X10 Y0 R-10\nM30\n");
  const double h = std::sqrt(100 - 25);
  EXPECT_NEAR(Nth<cam::Arc>(r.toolpath, 0).center.y, -h, 1e-12);
  EXPECT_NEAR(Nth<cam::Arc>(r.toolpath, 0).center.x, 5, 1e-12);
  EXPECT_NEAR(Nth<cam::Arc>(r.toolpath, 1).center.y, -h, 1e-12);  // G3 from (10,0) back: left of that chord
  EXPECT_NEAR(Nth<cam::Arc>(r.toolpath, 2).center.y, h, 1e-12);
  EXPECT_GT(cam::ArcSweep({0, 0, 0}, Nth<cam::Arc>(r.toolpath, 2)), M_PI);
}

TEST(GcodeReader, AbsoluteArcCentresAndPlanes) {
  const auto r = Read("G21 G90 F100\nG0 X0 Y0 Z0\nG90.1 G2 X10 Y0 I5 J0\nG91.1 G18 G3 X0 Z10 I-5 K5\nM30\n");
  EXPECT_NEAR(Nth<cam::Arc>(r.toolpath, 0).center.x, 5, 1e-12);
  const auto& xz = Nth<cam::Arc>(r.toolpath, 1);
  EXPECT_EQ(xz.plane, cam::Plane::kXZ);
  EXPECT_NEAR(xz.center.x, 5, 1e-12);
  EXPECT_NEAR(xz.center.z, 5, 1e-12);
}

TEST(GcodeReader, CannedCyclesRepeatWithStickyWordsAndKeepTheirLines) {
  const auto r = Read("G21 G90\nG0 X0 Y0 Z10\nG98 G83 X5 Y5 Z-6 R2 Q2.5 F100\nX8\nG99 X9 Y1\nG80\nM30\n");
  const auto& d0 = Nth<cam::Drill>(r.toolpath, 0);
  const auto& d1 = Nth<cam::Drill>(r.toolpath, 1);
  const auto& d2 = Nth<cam::Drill>(r.toolpath, 2);
  EXPECT_EQ(d0.cycle, cam::DrillCycle::kPeck);
  EXPECT_EQ(d1.x, 8);
  EXPECT_EQ(d1.y, 5);
  EXPECT_EQ(d1.bottomZ, -6);
  EXPECT_EQ(d1.peckMm, 2.5);
  EXPECT_TRUE(d1.returnToInitial);
  EXPECT_FALSE(d2.returnToInitial);
  EXPECT_EQ(r.toolpath.line(2), 4);  // moves map to program lines
}

TEST(GcodeReader, DialectWordsForDwellAndMarlinMessages) {
  EXPECT_NEAR(Nth<cam::Dwell>(Read("G21\nG4 P500\nM30\n", "fanuc").toolpath, 0).seconds, 0.5, 1e-12);
  EXPECT_NEAR(Nth<cam::Dwell>(Read("G21\nG4 X1.5\nM30\n", "fanuc").toolpath, 0).seconds, 1.5, 1e-12);
  EXPECT_NEAR(Nth<cam::Dwell>(Read("G21\nG4 P0.5\nM30\n", "linuxcnc").toolpath, 0).seconds, 0.5, 1e-12);
  const auto m = Read("G21\nG4 S2\nM0 Change to tool 2 (3 mm) now\nM400\n", "marlin");
  EXPECT_NEAR(Nth<cam::Dwell>(m.toolpath, 0).seconds, 2, 1e-12);
  EXPECT_NE(Nth<cam::Comment>(m.toolpath, 0).text.find("Change to tool 2 (3 mm) now"), std::string::npos);
}

TEST(GcodeReader, UnknownStartTakesTheFirstProgrammedValues) {
  // "G0 Z25" then "X1 Y2": no phantom move from the origin.
  const auto r = Read("G21 G90\nG0 Z25\nX1 Y2\nG1 Z-1 F100\nM30\n");
  EXPECT_EQ(r.toolpath.start(), (cam::Point3{1, 2, 25}));
  const auto& first = Nth<cam::Rapid>(r.toolpath, 0);
  EXPECT_EQ(first.axes, cam::kAxisZ);
  EXPECT_EQ(first.to, (cam::Point3{1, 2, 25}));
}

TEST(GcodeReader, ProgramFramingAndWarnings) {
  const auto r = Read("%\nO1000 (PART)\nN10 G21 G90\nN20 G0 X1 Y1 Z1\nN30 M30\n%\nG0 X5\n", "fanuc");
  EXPECT_TRUE(r.programEnd);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("after the program end"), std::string::npos);
  const auto noEnd = Read("G21\nG0 X1 Y1 Z1\n");
  EXPECT_FALSE(noEnd.programEnd);
  EXPECT_NE(noEnd.warnings.back().find("no end"), std::string::npos);
}

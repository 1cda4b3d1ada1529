// G-code writer: golden programs per dialect, modal suppression, numbers, refusals.
#include <gtest/gtest.h>

#include <cmath>

#include "postproc/gcode_writer.h"

using namespace cam;

namespace {

Toolpath Sample() {
  Toolpath tp({0, 0, 10});
  tp.Add(ToolChange{1, "ball:6"});
  tp.Add(Spindle{SpindleDir::kCw, 12000});
  tp.Add(Rapid{{1, 2, 10}});
  tp.Add(Feed{{1, 2, -0.5}, 300});
  tp.Add(Feed{{11.25, 2, -0.5}, 1200});
  tp.Add(Feed{{11.25, 2.0008, -0.5}, 1200});        // 0.8 µm: written, never as 8e-04
  tp.Add(Feed{{11.25, 2.00080001, -0.5}, 1200});    // nothing changes after rounding: no line
  Arc a;
  a.to = {13.25, 4.0008, -0.5};
  a.center = {11.25, 4.0008, 0};
  a.clockwise = false;
  a.feedMmPerMin = 1200;
  tp.Add(a);
  tp.Add(Dwell{0.5});
  tp.Add(Rapid{{13.25, 4.0008, 10}});
  tp.Add(Spindle{SpindleDir::kOff, 0});
  return tp;
}

std::string Post(const Toolpath& tp, const char* dialect) {
  auto p = postproc::WriteProgram(tp, *postproc::FindDialect(dialect), {{"golden"}});
  EXPECT_TRUE(p.ok()) << p.status().ToString();
  return p.ok() ? p->Text() : "";
}

}  // namespace

TEST(GcodeWriter, LinuxCncGolden) {
  EXPECT_EQ(Post(Sample(), "linuxcnc"),
            "(golden)\n"
            "G21 G90 G17 G94 G40 G49 G80\n"
            "G64 P0.002\n"
            "(tool 1: ball:6)\n"
            "T1 M6\n"
            "G43 H1\n"
            "S12000 M3\n"
            "G0 Z10\n"
            "X1 Y2\n"
            "G1 Z-0.5 F300\n"
            "X11.25 F1200\n"
            "Y2.0008\n"
            "G3 X13.25 Y4.0008 I0 J2\n"
            "G4 P0.5\n"
            "G0 Z10\n"
            "M5\n"
            "M30\n");
}

TEST(GcodeWriter, GrblGolden) {
  EXPECT_EQ(Post(Sample(), "grbl"),
            "(golden)\n"
            "G21 G90 G17 G94\n"
            "(tool 1 ball:6 - change tools by hand, then zero Z)\n"
            "S12000 M3\n"
            "G0 Z10\n"
            "X1 Y2\n"
            "G1 Z-0.5 F300\n"
            "X11.25 F1200\n"
            "Y2.0008\n"
            "G3 X13.25 Y4.0008 I0 J2\n"
            "G4 P0.5\n"
            "G0 Z10\n"
            "M5\n"
            "M30\n");
}

TEST(GcodeWriter, EveryLineMapsToItsMove) {
  auto p = postproc::WriteProgram(Sample(), *postproc::FindDialect("linuxcnc"));
  ASSERT_TRUE(p.ok());
  ASSERT_EQ(p->lines.size(), p->moveOfLine.size());
  EXPECT_EQ(p->moveOfLine[0], -1);                // preamble
  EXPECT_EQ(p->moveOfLine[6], 2);                 // "G0 Z10": the first rapid, split Z first
  EXPECT_EQ(p->moveOfLine[7], 2);                 // "X1 Y2": the same move
  EXPECT_EQ(p->lines[11], "G3 X13.25 Y4.0008 I0 J2");
  EXPECT_EQ(p->moveOfLine[11], 7);
}

TEST(GcodeWriter, RefusesWhatAControllerWouldMisread) {
  Toolpath nan({0, 0, 5});
  nan.Add(Rapid{{0, 0, 5}});
  nan.Add(Feed{{1, std::nan(""), 0}, 100});
  auto r = postproc::WriteProgram(nan, *postproc::FindDialect("grbl"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), gbuf::ErrorCode::kNonFinite);
  EXPECT_NE(r.status().message().find("move 1"), std::string::npos) << r.status().message();

  Toolpath noFeed({0, 0, 5});
  noFeed.Add(Rapid{{0, 0, 5}});
  noFeed.Add(Feed{{1, 0, 0}, 0});
  EXPECT_EQ(postproc::WriteProgram(noFeed, *postproc::FindDialect("linuxcnc")).status().code(),
            gbuf::ErrorCode::kInvalidArgument);

  Toolpath first({0, 0, 5});
  first.Add(Feed{{1, 0, 0}, 100});  // where would it start?
  EXPECT_FALSE(postproc::WriteProgram(first, *postproc::FindDialect("linuxcnc")).ok());
}

TEST(GcodeWriter, LongCommentsFitGrblsLineBuffer) {
  Toolpath tp({0, 0, 5});
  tp.Add(Comment{std::string(300, 'x')});
  auto p = postproc::WriteProgram(tp, *postproc::FindDialect("grbl"));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  for (const auto& l : p->lines) EXPECT_LE(l.size(), 79u) << l;
}

TEST(Dialects, KnownNames) {
  EXPECT_NE(postproc::FindDialect("grbl"), nullptr);
  EXPECT_NE(postproc::FindDialect("linuxcnc"), nullptr);
  EXPECT_EQ(postproc::FindDialect("fanuc"), nullptr);
  EXPECT_EQ(postproc::DialectNames().size(), 2u);
}

// G-code writer: golden programs, numbers that no controller misreads, refusals, line maps.
#include <gtest/gtest.h>

#include <cmath>
#include <regex>

#include "postproc/gcode_writer.h"
#include "sample_paths.h"

using namespace toolpath;

namespace {

std::string Post(const Toolpath& tp, const char* dialect, postproc::PostOptions opt = {{"golden"}}) {
  auto p = postproc::WriteProgram(tp, *postproc::FindDialect(dialect), opt);
  EXPECT_TRUE(p.ok()) << p.status().ToString();
  return p.ok() ? p->Text() : "";
}

}  // namespace

TEST(GcodeWriter, LinuxCncGolden) {
  EXPECT_EQ(Post(samplepath::Plain(), "linuxcnc"),
            "(golden)\n"
            "G21 G90 G17 G94 G40 G49 G80 G91.1\n"
            "G64 P0.002\n"
            "(tool 1: ball:6)\n"
            "T1 M6\n"
            "G43 H1\n"
            "G0 Z25\n"        // Z alone: X and Y are not known yet, nothing moves diagonally
            "S12000 M3\n"
            "M8\n"
            "X1 Y2\n"         // now X and Y, written although the path assumed them
            "Z3\n"
            "G1 Z-0.5 F300\n"
            "X11.25 F1200\n"
            "Y2.0008\n"       // never 8e-04
            "G3 X13.1141 Y3.2761 I0 J2\n"
            "G1 X20 Y10 Z-1.25 F800\n"
            "G4 P0.5\n"
            "G0 Z25\n"
            "M9\n"
            "M5\n"
            "M30\n");
}

TEST(GcodeWriter, GrblGolden) {
  EXPECT_EQ(Post(samplepath::Plain(), "grbl"),
            "(golden)\n"
            "G21 G90 G17 G94 G91.1\n"
            "(change to tool 1 ball:6, zero Z, then resume)\n"
            "M5\n"           // grbl has no M6: stop and wait for the operator
            "M0\n"
            "G0 Z25\n"
            "S12000 M3\n"
            "M8\n"
            "X1 Y2\n"
            "Z3\n"
            "G1 Z-0.5 F300\n"
            "X11.25 F1200\n"
            "Y2.0008\n"
            "G3 X13.1141 Y3.2761 I0 J2\n"
            "G1 X20 Y10 Z-1.25 F800\n"
            "G4 P0.5\n"
            "G0 Z25\n"
            "M9\n"
            "M5\n"
            "M30\n");
}

TEST(GcodeWriter, FanucGoldenWithDecimalPointsBlocksAndR) {
  EXPECT_EQ(Post(samplepath::Plain(), "fanuc"),
            "%\n"
            "O1000\n"
            "N10 (GOLDEN)\n"
            "N20 G21\n"         // units in a block of their own
            "N30 G90 G17 G94 G40 G49 G80\n"
            "N40 (TOOL 1: BALL:6)\n"
            "N50 T1 M6\n"
            "N60 G43 H1\n"
            "N70 G0 Z25.\n"     // "Z25" would be 25 least increments (0.025 mm) on a Fanuc
            "N80 S12000 M3\n"
            "N90 M8\n"
            "N100 X1. Y2.\n"
            "N110 Z3.\n"
            "N120 G1 Z-0.5 F300.\n"
            "N130 X11.25 F1200.\n"
            "N140 Y2.001\n"     // 3 decimals: 0.0008 rounds to 0.001
            "N150 G3 X13.114 Y3.276 R2.\n"
            "N160 G1 X20. Y10. Z-1.25 F800.\n"
            "N170 G4 P500\n"    // milliseconds
            "N180 G0 Z25.\n"
            "N190 M9\n"
            "N200 M5\n"
            "N210 M30\n"
            "%\n");
}

TEST(GcodeWriter, MarlinNeverEndsWithM30) {
  const std::string p = Post(samplepath::Rich(), "marlin");
  EXPECT_EQ(p.find("M30"), std::string::npos) << "Marlin's M30 deletes a file";
  EXPECT_NE(p.find("M0 Change to tool 2 flat:3"), std::string::npos);
  EXPECT_NE(p.find("G4 S0.5"), std::string::npos);
  EXPECT_EQ(p.find("G18"), std::string::npos) << "Marlin takes XY arcs only";
  EXPECT_EQ(p.find("G81"), std::string::npos) << "no canned cycles on Marlin";
}

// No dialect ever writes exponent notation or a line longer than its controller takes.
TEST(GcodeWriter, EveryDialectWritesPlainNumbersInShortLines) {
  for (const std::string& name : postproc::DialectNames()) {
    const postproc::Dialect& d = *postproc::FindDialect(name);
    for (bool inch : {false, true}) {
      if (inch && !d.inch) {
        postproc::PostOptions o;
        o.inch = true;
        EXPECT_EQ(postproc::WriteProgram(samplepath::Plain(), d, o).status().code(), gbuf::ErrorCode::kUnsupported) << name;
        continue;
      }
      postproc::PostOptions o;
      o.inch = inch;
      o.headerComments = {std::string(300, 'c')};
      auto p = postproc::WriteProgram(samplepath::Rich(), d, o);
      ASSERT_TRUE(p.ok()) << name << ": " << p.status().ToString();
      const std::regex number(R"([0-9.]+[eE][+-]?[0-9]+)");
      for (const auto& l : p->lines) {
        if (l.find('(') != std::string::npos || l.find(';') != std::string::npos || l.rfind("M0 ", 0) == 0) continue;
        EXPECT_FALSE(std::regex_search(l, number)) << name << ": " << l;
        EXPECT_LE(static_cast<int>(l.size()), d.maxLineLength) << name << ": " << l;
      }
      for (const auto& l : p->lines) EXPECT_LE(static_cast<int>(l.size()), d.maxLineLength) << name;
      EXPECT_NE(p->Text().find(inch ? "G20" : "G21"), std::string::npos) << name;
    }
  }
}

TEST(GcodeWriter, EveryLineMapsToItsMove) {
  const Toolpath tp = samplepath::Plain();
  auto p = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"));
  ASSERT_TRUE(p.ok());
  ASSERT_EQ(p->lines.size(), p->moveOfLine.size());
  EXPECT_EQ(p->moveOfLine[0], -1);  // preamble
  for (size_t k = 0; k < p->lines.size(); ++k) {
    if (p->lines[k] == "X1 Y2") {
      EXPECT_EQ(p->moveOfLine[k], 4);
    }
    if (p->lines[k].rfind("G3 ", 0) == 0) {
      EXPECT_EQ(p->moveOfLine[k], 10);
    }
  }
}

// Operations travel with the moves: through Append (ids offset by the operations already there)
// into the program's line → operation map, and into the Status of a refused move.
TEST(GcodeWriter, EveryLineNamesItsOperation) {
  Toolpath rough(Point3{0, 0, 10}), finish(Point3{5, 0, 10});
  rough.BeginOperation("rough");
  rough.Add(Rapid{{0, 0, 10}});
  rough.Add(Feed{{5, 0, 10}, 600});
  finish.Add(Comment{"no operation yet"});
  finish.BeginOperation("finish");
  finish.Add(Feed{{5, 5, 10}, 900});
  finish.Add(Feed{{0, 5, 10}, 900});
  Toolpath job(Point3{0, 0, 10});
  job.Append(rough);
  job.Append(finish);
  ASSERT_EQ(job.operations(), (std::vector<std::string>{"rough", "finish"}));
  ASSERT_EQ(job.size(), 5u);
  EXPECT_EQ(job.operation(0), 0);
  EXPECT_EQ(job.operation(1), 0);
  EXPECT_EQ(job.operation(2), -1);  // the comment before finish's BeginOperation
  EXPECT_EQ(job.operation(3), 1);
  EXPECT_EQ(job.OperationName(job.operation(4)), "finish");
  job.Add(Feed{{0, 0, 10}, 900});  // after Append, the last operation continues
  EXPECT_EQ(job.operation(5), 1);

  auto p = postproc::WriteProgram(job, *postproc::FindDialect("linuxcnc"));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  ASSERT_EQ(p->operationOfLine.size(), p->lines.size());
  EXPECT_EQ(p->operations, job.operations());
  for (size_t k = 0; k < p->lines.size(); ++k) {
    const int32_t mv = p->moveOfLine[k];
    EXPECT_EQ(p->operationOfLine[k], mv < 0 ? -1 : job.operation(static_cast<size_t>(mv))) << p->lines[k];
    const int32_t line = static_cast<int32_t>(k) + 1;
    EXPECT_EQ(p->MoveOfLine(line), mv);
  }
  bool sawFinish = false;
  for (size_t k = 0; k < p->lines.size(); ++k)
    if (p->lines[k] == "X0 Y5 F900" || p->lines[k] == "X0") sawFinish |= p->OperationName(p->operationOfLine[k]) == "finish";
  EXPECT_TRUE(sawFinish) << p->Text();
  EXPECT_EQ(p->MoveOfLine(0), -1);
  EXPECT_EQ(p->MoveOfLine(static_cast<int32_t>(p->lines.size()) + 1), -1);

  // A refused move: its index and operation are fields of the Status, not text to parse.
  Toolpath bad = job;
  bad.Add(Feed{{1, 1, 10}, -5});
  auto r = postproc::WriteProgram(bad, *postproc::FindDialect("linuxcnc"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().move(), 6);
  EXPECT_EQ(r.status().operation(), 1);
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

  Toolpath sneaky({0, 0, 5});  // a Z-only move that the path says also moves X
  sneaky.Add(Rapid{{0, 0, 5}});
  sneaky.Add(Rapid{{3, 0, 9}, kAxisZ});
  auto s = postproc::WriteProgram(sneaky, *postproc::FindDialect("linuxcnc"));
  EXPECT_EQ(s.status().code(), gbuf::ErrorCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("without commanding"), std::string::npos);
}

TEST(GcodeWriter, LongCommentsFitGrblsLineBuffer) {
  Toolpath tp({0, 0, 5});
  tp.Add(Comment{std::string(300, 'x')});
  auto p = postproc::WriteProgram(tp, *postproc::FindDialect("grbl"));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  for (const auto& l : p->lines) EXPECT_LE(l.size(), 79u) << l;
}

TEST(GcodeWriter, ArcsTheControllerCannotTakeBecomeChordsWithinTolerance) {
  const Toolpath rich = samplepath::Rich();
  const postproc::PostedPath p = postproc::PrepareForDialect(rich, *postproc::FindDialect("marlin"));
  // Every chord end point lies on its source arc; every chord's midpoint within the tolerance.
  Point3 cur = rich.start();
  size_t k = 0;
  for (size_t m = 0; m < rich.moves().size(); ++m) {
    const auto* arc = std::get_if<Arc>(&rich.moves()[m]);
    if (arc && arc->plane != Plane::kXY) {
      const PlaneCoords c = ToPlane(arc->center, arc->plane), s = ToPlane(cur, arc->plane);
      const double r = std::hypot(s.u - c.u, s.v - c.v);
      Point3 from = cur;
      int chords = 0;
      for (; k < p.origin.size() && p.origin[k] == static_cast<int32_t>(m); ++k, ++chords) {
        const auto& f = std::get<Feed>(p.path.moves()[k]);
        const PlaneCoords e = ToPlane(f.to, arc->plane), a = ToPlane(from, arc->plane);
        EXPECT_NEAR(std::hypot(e.u - c.u, e.v - c.v), r, 1e-9);
        const double mid = std::hypot((a.u + e.u) / 2 - c.u, (a.v + e.v) / 2 - c.v);
        EXPECT_LE(r - mid, 0.001 + 1e-9);
        from = f.to;
      }
      EXPECT_GT(chords, 10);
    }
    while (k < p.origin.size() && p.origin[k] == static_cast<int32_t>(m)) ++k;
    cur = EndOf(rich.moves()[m], cur);
  }
}

TEST(Dialects, KnownNames) {
  for (const char* n : {"grbl", "linuxcnc", "fanuc", "haas", "mach3", "marlin"}) EXPECT_NE(postproc::FindDialect(n), nullptr) << n;
  EXPECT_EQ(postproc::FindDialect("heidenhain"), nullptr);
  EXPECT_EQ(postproc::DialectNames().size(), 6u);
}

// After a tool change every axis is written again: the new tool's length (or the operator's new Z
// zero) makes the old position meaningless, and an XY move must not run at whatever height
// the spindle is left at.
TEST(GcodeWriter, AToolChangeForgetsThePosition) {
  Toolpath tp({0, 0, 25});
  tp.Add(Rapid{{0, 0, 25}, kAxisZ});
  tp.Add(Rapid{{0, 0, 25}});
  tp.Add(ToolChange{2, ""});
  tp.Add(Rapid{{50, 0, 25}});
  for (const char* d : {"linuxcnc", "fanuc", "grbl", "marlin"}) {
    const std::string p = Post(tp, d, {});
    const size_t change = p.find(d == std::string("grbl") || d == std::string("marlin") ? "M0" : "M6");
    ASSERT_NE(change, std::string::npos) << d;
    const std::string after = p.substr(change);
    EXPECT_NE(after.find("Z25"), std::string::npos) << d << ":\n" << p;
  }
}

TEST(GcodeWriter, CyclesGoBackToG17AndRepeatsAlwaysNameTheHole) {
  Toolpath tp({0, 0, 10});
  tp.Add(Rapid{{0, 0, 10}});
  Arc xz;
  xz.plane = Plane::kXZ;
  xz.to = {10, 0, 10};
  xz.center = {5, 0, 10};
  xz.clockwise = true;
  xz.feedMmPerMin = 100;
  tp.Add(xz);
  Drill d;
  d.x = 20, d.y = 5, d.bottomZ = -4, d.retractZ = 2, d.feedMmPerMin = 100;
  tp.Add(d);
  d.feedMmPerMin = 200;  // the same hole again, another feed
  tp.Add(d);
  const std::string p = Post(tp, "linuxcnc", {});
  EXPECT_NE(p.find("G17 G98 G81 X20 Y5 Z-4 R2 F100"), std::string::npos) << p;
  EXPECT_NE(p.find("\nX20 F200\n"), std::string::npos) << p;
}

TEST(GcodeWriter, HaasDwellsCarryADecimalPoint) {
  Toolpath tp({0, 0, 10});
  tp.Add(Rapid{{0, 0, 10}});
  tp.Add(Dwell{2});
  const std::string p = Post(tp, "haas", {});
  EXPECT_NE(p.find("G4 P2."), std::string::npos) << "Haas reads P2 as 2 ms:\n" << p;
}

TEST(GcodeWriter, DrillingStartsAboveTheRetractPlaneEverywhere) {
  Toolpath tp({0, 0, 0.5});
  tp.Add(Rapid{{0, 0, 0.5}});
  Drill d;
  d.x = 5, d.y = 5, d.bottomZ = -3, d.retractZ = 2, d.feedMmPerMin = 100;
  tp.Add(d);
  for (const char* name : {"linuxcnc", "fanuc", "haas"}) {
    const std::string p = Post(tp, name, {});
    const size_t rise = p.find("Z2"), cycle = p.find("G81");
    ASSERT_NE(cycle, std::string::npos) << name;
    EXPECT_LT(rise, cycle) << name << ": rise to R before the cycle\n" << p;
  }
}

// An operation that starts with a Z-only retract leaves X and Y where the previous one ended: in
// the joined path the retract's X, Y are that end (the machine's position), not the operation's
// own start, so the simulator and the said path see the move the machine makes.
TEST(GcodeWriter, AppendedRetractKeepsTheMachinesPosition) {
  Toolpath a(Point3{0, 0, 10});
  a.Add(Feed{{7, 3, 10}, 900});
  Toolpath b(Point3{-2, -2, 10});
  b.Add(Rapid{{-2, -2, 20}, kAxisZ});  // written as "G0 Z20"
  b.Add(Rapid{{-2, -2, 20}});
  b.Add(Feed{{-2, -2, 5}, 300, kAxisZ});
  Toolpath job(Point3{0, 0, 10});
  job.Append(a);
  job.Append(b);
  const auto& r = std::get<Rapid>(job.moves()[1]);
  EXPECT_EQ(r.to.x, 7);
  EXPECT_EQ(r.to.y, 3);
  EXPECT_EQ(r.to.z, 20);
  const auto& f = std::get<Feed>(job.moves()[3]);  // after X, Y were commanded: b's own values
  EXPECT_EQ(f.to.x, -2);
  EXPECT_EQ(f.to.y, -2);
  EXPECT_EQ(f.to.z, 5);
}

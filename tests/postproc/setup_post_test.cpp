// Posts that keep what users write (issue 24, item 5): program stops, coolant, the work offset,
// tool changes only when the tool changes, G43 H, G64 P in the program's units, the header and
// the end park — written by every dialect that has them, read back by our reader, and run by
// LinuxCNC's rs274 (an independent interpreter) with the work offset set in its parameter file.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "../peers.h"
#include "../rs274.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"

namespace fs = std::filesystem;
using namespace toolpath;

namespace {

// Two operations with one tool (the second must not change tools again), a second tool, an
// operator stop and an optional stop, mist and flood coolant, a drilling series.
Toolpath SetupPath() {
  Toolpath tp({0, 0, 30});
  tp.Add(ToolChange{2, "flat:6"});
  tp.Add(Rapid{{0, 0, 30}, kAxisZ});
  tp.Add(Spindle{SpindleDir::kCw, 9000});
  tp.Add(Coolant{CoolantMode::kFlood});
  tp.Add(Rapid{{10, 10, 30}});
  tp.Add(Rapid{{10, 10, 2}});
  tp.Add(Feed{{10, 10, -1}, 300});
  tp.Add(Feed{{40, 10, -1}, 800});
  tp.Add(Rapid{{40, 10, 30}});
  tp.Add(Coolant{CoolantMode::kOff});
  tp.Add(Spindle{SpindleDir::kOff, 0});
  tp.Add(Stop{false, "check the first cut"});
  // The second operation, the same tool.
  tp.Add(ToolChange{2, "flat:6"});
  tp.Add(Spindle{SpindleDir::kCw, 9000});
  tp.Add(Coolant{CoolantMode::kMist});
  tp.Add(Rapid{{40, 20, 30}});
  tp.Add(Rapid{{40, 20, 2}});
  tp.Add(Feed{{10, 20, -1}, 800});
  tp.Add(Rapid{{10, 20, 30}});
  tp.Add(Coolant{CoolantMode::kOff});
  tp.Add(Stop{true, ""});
  // A drill.
  tp.Add(ToolChange{3, "drill:3"});
  tp.Add(Spindle{SpindleDir::kCw, 5000});
  tp.Add(Coolant{CoolantMode::kFlood});
  tp.Add(Rapid{{20, 30, 30}});
  Drill d;
  d.cycle = DrillCycle::kPeck;
  d.x = 20, d.y = 30, d.bottomZ = -6, d.retractZ = 2, d.peckMm = 2, d.feedMmPerMin = 120;
  tp.Add(d);
  d.x = 30;
  d.initialZ = 30;
  tp.Add(d);
  tp.Add(Coolant{CoolantMode::kOff});
  tp.Add(Spindle{SpindleDir::kOff, 0});
  return tp;
}

postproc::PostOptions Setup55(bool inch = false) {
  postproc::PostOptions po;
  po.headerComments = {"setup test"};
  po.workOffset = 2;  // G55
  po.summary = true;
  po.park = true;
  po.inch = inch;
  return po;
}

int Count(const std::string& text, const std::string& line) {
  int n = 0;
  std::istringstream in(text);
  std::string l;
  const std::regex numbered(R"(^N\d+ )");
  while (std::getline(in, l)) n += std::regex_replace(l, numbered, "") == line;
  return n;
}

template <class T>
int CountMoves(const Toolpath& tp) {
  int n = 0;
  for (const auto& m : tp.moves()) n += std::holds_alternative<T>(m);
  return n;
}

std::vector<std::string> Stops(const Toolpath& tp) {
  std::vector<std::string> s;
  for (const auto& m : tp.moves())
    if (auto* st = std::get_if<Stop>(&m)) s.push_back(st->optional ? "M1" : "M0");
  return s;
}

std::vector<std::string> CoolantEvents(const Toolpath& tp) {
  std::vector<std::string> s;
  for (const auto& m : tp.moves())
    if (auto* c = std::get_if<Coolant>(&m)) s.push_back(c->mode == CoolantMode::kOff ? "off" : c->mode == CoolantMode::kMist ? "mist" : "flood");
  return s;
}

// The G55 zero at machine (100, 50, -200) mm, in rs274's parameter file (inches), and the G28
// position at machine (1, 2, 3) in.
const char* kVarG55 = "5161 1\n5162 2\n5163 3\n5220 1\n5241 3.937007874015748\n5242 1.968503937007874\n5243 -7.874015748031496\n";

std::string WriteTemp(const std::string& name, const std::string& text) {
  const std::string path = (fs::temp_directory_path() / (name + "-" + std::to_string(::getpid()) + ".ngc")).string();
  std::ofstream(path) << text;
  return path;
}

// The program as rs274 takes it: Fanuc and Haas programs without their O line (LinuxCNC reads
// O numbers as subroutine labels), everything else as written.
std::string ForRs274(const toolpath::Program& p) {
  std::string t;
  for (const auto& l : p.lines)
    if (l.rfind("O", 0) != 0) t += l + "\n";
  return t;
}

}  // namespace

TEST(SetupPost, EveryDialectKeepsStopsCoolantAndTheWorkOffsetAndChangesToolsOnlyWhenTheyChange) {
  const Toolpath tp = SetupPath();
  for (const std::string& name : postproc::DialectNames()) {
    SCOPED_TRACE(name);
    const postproc::Dialect& d = *postproc::FindDialect(name);
    postproc::PostOptions po = Setup55();
    if (!d.workOffsets) po.workOffset = 1;  // Marlin: G54 only (a comment)
    auto prog = postproc::WriteProgram(tp, d, po);
    ASSERT_TRUE(prog.ok()) << prog.status().ToString();
    const std::string text = prog->Text();
    // Two changes for three ToolChange moves (the second is the tool in the spindle).
    if (d.toolChange == postproc::ToolChangeStyle::kM6WithG43) {
      EXPECT_EQ(Count(text, "T2 M6"), 1) << text;
      EXPECT_EQ(Count(text, "T3 M6"), 1) << text;
      EXPECT_EQ(Count(text, "G43 H2"), 1) << text;
      EXPECT_EQ(Count(text, "G43 H3"), 1) << text;
    }
    // The work offset after the preamble, and in the header.
    if (d.workOffsets) {
      EXPECT_EQ(Count(text, "G55"), 1) << text;
    }
    // Read back: the stops, the coolant and the offset are there.
    postproc::ReaderOptions ro;
    ro.dialect = &d;
    auto back = postproc::ReadGcode(text, name + ".nc", ro);
    ASSERT_TRUE(back.ok()) << back.status().ToString() << "\n" << text;
    std::vector<std::string> stops = Stops(back->toolpath);
    // grbl and Marlin change tools with an M0 of their own: two changes, two more stops.
    const std::vector<std::string> want = d.toolChange == postproc::ToolChangeStyle::kM6WithG43
                                              ? std::vector<std::string>{"M0", "M1"}
                                              : std::vector<std::string>{"M0", "M0", "M1", "M0"};
    EXPECT_EQ(stops, want) << text;
    std::vector<std::string> cool = {"flood", "off", d.mistCoolant ? "mist" : "flood", "off", "flood", "off"};
    EXPECT_EQ(CoolantEvents(back->toolpath), cool) << text;
    EXPECT_EQ(back->workOffset, d.workOffsets ? 2 : 0);
    EXPECT_EQ(CountMoves<ToolChange>(back->toolpath), d.toolChange == postproc::ToolChangeStyle::kM6WithG43 ? 2 : 0);
    EXPECT_EQ(CountMoves<Drill>(back->toolpath), d.cannedDrilling ? 2 : 0);
    // The header: the tools in order of first use, the cycle time and the work offset.
    EXPECT_NE(text.find(d.upperCaseComments ? "T2: FLAT:6" : "T2: flat:6"), std::string::npos) << text;
    EXPECT_NE(text.find(d.upperCaseComments ? "T3: DRILL:3" : "T3: drill:3"), std::string::npos) << text;
    EXPECT_NE(text.find(d.upperCaseComments ? "CYCLE TIME" : "cycle time"), std::string::npos) << text;
    // The park before the end, where the dialect has one.
    for (const std::string& l : d.park) EXPECT_EQ(Count(text, l), 1) << text;
    if (!d.park.empty()) {
      const size_t park = text.rfind(d.park.front()), end = text.rfind(d.programEnd);
      EXPECT_LT(park, end);
    }
  }
}

// The cycle time in the header: length / feed with rapids at the machine's rate, checked by
// hand. Cutting: 3 + 30 + 30 mm... the path's own Stats() is the formula; here against a
// separately summed figure for the first operation alone.
TEST(SetupPost, TheHeaderCycleTimeIsTheLengthOverTheFeed) {
  Toolpath tp({0, 0, 30});
  tp.Add(ToolChange{1, "flat:6"});
  tp.Add(Rapid{{0, 0, 30}, kAxisZ});
  tp.Add(Feed{{0, 0, 0}, 60});     // 30 mm at 60 mm/min: 30 s
  tp.Add(Feed{{120, 0, 0}, 120});  // 120 mm at 120 mm/min: 60 s
  tp.Add(Rapid{{120, 0, 30}});     // 30 mm at 5000 mm/min: 0.36 s
  postproc::PostOptions po;
  po.summary = true;
  auto prog = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"), po);
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  // 90.36 s rounds to 0:01:30.
  EXPECT_NE(prog->Text().find("(cycle time 0:01:30 at programmed feeds)"), std::string::npos) << prog->Text();
  po.cycleTimeS = 3725.4;  // a planner's figure, given: 1:02:05
  prog = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"), po);
  ASSERT_TRUE(prog.ok());
  EXPECT_NE(prog->Text().find("(cycle time 1:02:05 planned)"), std::string::npos) << prog->Text();
}

// G64 P in the program's units: 0.002 mm is 0.0000787 in, written P0.00008 (5 decimals), never
// P0.002 (which in G20 means 0.0508 mm, 25 times looser).
TEST(SetupPost, BlendToleranceIsInTheProgramsUnits) {
  const Toolpath tp = SetupPath();
  auto mm = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"), Setup55(false));
  auto in = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"), Setup55(true));
  ASSERT_TRUE(mm.ok() && in.ok());
  EXPECT_EQ(Count(mm->Text(), "G64 P0.002"), 1);
  EXPECT_EQ(Count(in->Text(), "G64 P0.00008"), 1) << in->Text();
  EXPECT_EQ(in->Text().find("P0.002"), std::string::npos);
  // Read back, the tolerance in mm is within half an output unit (0.5e-5 in) of 0.002 mm.
  auto back = postproc::ReadGcode(in->Text(), "inch.ngc");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  postproc::LineReader lr("inch.ngc", {});
  std::vector<Move> moves;
  int n = 0;
  for (const auto& l : in->lines) {
    ASSERT_TRUE(lr.Read(l, ++n, moves).ok()) << l;
    if (l.rfind("G64", 0) == 0) break;
  }
  EXPECT_NEAR(lr.State().pathP * 25.4, 0.002, 0.5e-5 * 25.4 + 1e-12);
}

// The origin: every coordinate written relative to program zero; the machine's travel checked
// point by point where the shop gave the work offset's machine position.
TEST(SetupPost, TheOriginShiftsEveryCoordinateAndTheTravelIsCheckedInMachineCoordinates) {
  const Toolpath tp = SetupPath();
  postproc::PostOptions po = Setup55();
  po.originMm = {10, 10, -1};  // the first cut's start becomes X0 Y0 Z0
  auto prog = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"), po);
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  auto back = postproc::ReadGcode(prog->Text(), "shifted.ngc");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  size_t firstFeed = 0;
  while (firstFeed < back->toolpath.size() && !std::holds_alternative<Feed>(back->toolpath.moves()[firstFeed])) ++firstFeed;
  ASSERT_LT(firstFeed, back->toolpath.size());
  const auto& f = std::get<Feed>(back->toolpath.moves()[firstFeed]);
  EXPECT_NEAR(f.to.x, 0, 1e-12);
  EXPECT_NEAR(f.to.y, 0, 1e-12);
  EXPECT_NEAR(f.to.z, 0, 1e-12);
  // Drill bottoms and R planes move too: -6 → -5, 2 → 3.
  for (const auto& m : back->toolpath.moves())
    if (auto* d = std::get_if<Drill>(&m)) {
      EXPECT_NEAR(d->bottomZ, -5, 1e-12);
      EXPECT_NEAR(d->retractZ, 3, 1e-12);
    }
  // A machine whose G55 zero sits 5 mm from the end of X travel: the program's X runs to 30
  // (40 − 10), so machine X 1000 + 30 > 1020 is refused, naming G55 and the machine X.
  postproc::Machine m;
  m.name = "test";
  m.minMm[0] = 0, m.maxMm[0] = 1020;
  m.workOffsetKnown[1] = true;
  m.workOffsetMm[1][0] = 1000;
  po.machine = &m;
  auto refused = postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"), po);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("G55"), std::string::npos) << refused.status().ToString();
  EXPECT_NE(refused.status().message().find("machine X 1030 mm"), std::string::npos) << refused.status().ToString();
  m.maxMm[0] = 1030;  // exactly reaches: accepted
  EXPECT_TRUE(postproc::WriteProgram(tp, *postproc::FindDialect("linuxcnc"), po).ok());
}

// rs274 runs each program with G55 set in its parameter file: it accepts it, selects G55
// (SET_G5X_OFFSET(2, ...)), stops where we stop, runs the coolant we ask for, applies tool 2's
// length after the one change (25.4 mm in its table), and parks with the last traverse.
TEST(SetupPost, Rs274RunsEveryProgramWithG55Set) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const Toolpath tp = SetupPath();
  for (const char* name : {"linuxcnc", "mach3", "fanuc", "haas", "grbl"}) {
    SCOPED_TRACE(name);
    const postproc::Dialect& d = *postproc::FindDialect(name);
    auto prog = postproc::WriteProgram(tp, d, Setup55());
    ASSERT_TRUE(prog.ok()) << prog.status().ToString();
    const std::string path = WriteTemp(std::string("setup-") + name, ForRs274(*prog));
    const rs274::Run run = rs274::Execute(path, kVarG55);
    fs::remove(path);
    EXPECT_EQ(run.rc, 0) << run.errors;
    EXPECT_EQ(run.errors, "");
    // G55 in force: the G5X calls after the start-up one say system 2 (M30 resets to 1 at the end).
    ASSERT_GE(run.coordinateSystems.size(), 2u);
    EXPECT_EQ(run.coordinateSystems[1], 2);
    std::vector<std::string> stops;
    for (const auto& e : run.events)
      if (e == "stop" || e == "optional stop") stops.push_back(e);
    if (d.toolChange == postproc::ToolChangeStyle::kM6WithG43) {
      EXPECT_EQ(stops, (std::vector<std::string>{"stop", "optional stop"}));
      EXPECT_EQ(std::count(run.events.begin(), run.events.end(), "tool 2"), 1);
      // rs274's table: tool 2 is 1 in long (after the preamble's G49, which says 0).
      EXPECT_EQ(std::count(run.toolLengthZ.begin(), run.toolLengthZ.end(), 25.4), 1);
    }
    EXPECT_EQ(std::count(run.events.begin(), run.events.end(), "flood"), d.mistCoolant ? 2 : 3);
    // The park: the last motion rises in Z (G53 Z0 / G28 Z from the G55 program's last height).
    ASSERT_FALSE(run.motions.empty());
    const Move& last = run.motions.moves().back();
    ASSERT_TRUE(std::holds_alternative<Rapid>(last));
    EXPECT_GT(std::get<Rapid>(last).to.z, 30.0);
  }
}

// post round trips: programs as users write them (M0/M1, coolant, G55, G43 H, canned cycles)
// keep all of those through our reader and writer in every dialect that has them, and rs274
// reads the results.
TEST(SetupPost, PostRoundTripsKeepWhatTheProgramSaid) {
  const std::string user =
      "(a user's program)\n"
      "G21 G90 G17 G94 G40 G49 G80\n"
      "G55\n"
      "T4 M6\n"
      "G43 H4\n"
      "S8000 M3\n"
      "M7\n"
      "G0 X5 Y5 Z20\n"
      "G0 Z2\n"
      "G1 Z-1 F200\n"
      "G1 X25 F600\n"
      "G0 Z20\n"
      "M0\n"
      "M8\n"
      "G98 G81 X10 Y10 Z-5 R2 F100\n"
      "X20\n"
      "G80\n"
      "M1\n"
      "M9\n"
      "M5\n"
      "M30\n";
  postproc::ReaderOptions ro;
  auto read = postproc::ReadGcode(user, "user.ngc", ro);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_EQ(read->workOffset, 2);
  for (const std::string& name : postproc::DialectNames()) {
    SCOPED_TRACE(name);
    const postproc::Dialect& d = *postproc::FindDialect(name);
    if (!d.workOffsets) continue;  // Marlin has no G55 in its default build (refused: below)
    postproc::PostOptions po;
    po.workOffset = read->workOffset;
    po.summary = true;
    auto prog = postproc::WriteProgram(read->toolpath, d, po);
    ASSERT_TRUE(prog.ok()) << prog.status().ToString();
    const std::string text = prog->Text();
    postproc::ReaderOptions back;
    back.dialect = &d;
    auto again = postproc::ReadGcode(text, name + ".nc", back);
    ASSERT_TRUE(again.ok()) << again.status().ToString() << "\n" << text;
    EXPECT_EQ(again->workOffset, 2);
    const std::vector<std::string> stops = Stops(again->toolpath);
    if (d.toolChange == postproc::ToolChangeStyle::kM6WithG43) {
      EXPECT_EQ(stops, (std::vector<std::string>{"M0", "M1"})) << text;
      EXPECT_EQ(Count(text, "G43 H4"), 1) << text;
    } else {
      EXPECT_EQ(stops, (std::vector<std::string>{"M0", "M0", "M1"})) << text;  // the hand change first
    }
    EXPECT_EQ(CoolantEvents(again->toolpath),
              (std::vector<std::string>{d.mistCoolant ? "mist" : "flood", "flood", "off"})) << text;
    EXPECT_EQ(CountMoves<Drill>(again->toolpath), d.cannedDrilling ? 2 : 0) << text;
    if (d.cannedDrilling) {
      EXPECT_NE(text.find("G81"), std::string::npos);
    }
    if (name == "marlin") continue;
    if (rs274::Available()) {
      const std::string path = WriteTemp("roundtrip-" + name, ForRs274(*prog));
      const rs274::Run run = rs274::Execute(path, kVarG55);
      fs::remove(path);
      EXPECT_EQ(run.rc, 0) << run.errors << text;
      EXPECT_EQ(run.errors, "");
    }
  }
  postproc::PostOptions po;
  po.workOffset = 2;
  auto marlin = postproc::WriteProgram(read->toolpath, *postproc::FindDialect("marlin"), po);
  ASSERT_FALSE(marlin.ok());
  EXPECT_EQ(marlin.status().code(), gbuf::ErrorCode::kUnsupported);
}

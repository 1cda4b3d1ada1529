// PlanResume: resuming a program at line N runs, after its approach, exactly what the whole
// program runs from line N. The judge is LinuxCNC's own interpreter (rs274): the whole program
// and the resumed one (preamble + lines N..end) must give the same canonical moves for the tail,
// position, feed, plane, units and tool length offset included.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../peers.h"
#include "../rs274.h"
#include "postproc/dialect.h"
#include "postproc/gcode_writer.h"
#include "postproc/resume.h"
#include "sample_paths.h"

namespace {

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> v;
  size_t at = 0;
  while (at < text.size()) {
    const size_t nl = text.find('\n', at);
    v.push_back(text.substr(at, nl == std::string::npos ? std::string::npos : nl - at));
    if (nl == std::string::npos) break;
    at = nl + 1;
  }
  return v;
}

bool HasAxisWord(const std::string& l) {
  bool paren = false;
  for (char c : l) {
    if (paren) {
      paren = c != ')';
    } else if (c == '(') {
      paren = true;
    } else if (c == 'X' || c == 'Y' || c == 'Z') {
      return true;
    }
  }
  return false;
}

rs274::Run RunText(const std::string& text, const std::string& name) {
  const std::string path = (std::filesystem::temp_directory_path() / ("gbcam-resume-" + name + ".ngc")).string();
  std::ofstream(path) << text;
  return rs274::Execute(path);
}

// Compares the last motions of the resumed run with the whole run's. mm: rs274 prints 4 decimals
// of what both programs say with 4 decimals (inch: 4 decimals of an inch), so a move matches
// within the two roundings.
void ExpectSameTail(const rs274::Run& whole, const rs274::Run& resumed, size_t approach, double tolMm, int line) {
  const auto& w = whole.motions.moves();
  const auto& r = resumed.motions.moves();
  ASSERT_GE(r.size(), approach) << "line " << line;
  const size_t k = r.size() - approach;
  ASSERT_LE(k, w.size()) << "line " << line;
  for (size_t i = 0; i < k; ++i) {
    const toolpath::Move& a = w[w.size() - k + i];
    const toolpath::Move& b = r[approach + i];
    ASSERT_EQ(a.index(), b.index()) << "line " << line << ", tail move " << i;
    if (toolpath::IsMotion(a)) {
      const toolpath::Point3 pa = toolpath::EndOf(a, {}), pb = toolpath::EndOf(b, {});
      EXPECT_LE(toolpath::Distance(pa, pb), tolMm) << "line " << line << ", tail move " << i;
    }
    if (auto* fa = std::get_if<toolpath::Feed>(&a)) {
      EXPECT_NEAR(fa->feedMmPerMin, std::get<toolpath::Feed>(b).feedMmPerMin, 0.05 * 25.4) << "line " << line;
    }
    if (auto* aa = std::get_if<toolpath::Arc>(&a)) {
      const auto& ab = std::get<toolpath::Arc>(b);
      EXPECT_EQ(aa->plane, ab.plane) << "line " << line;
      EXPECT_EQ(aa->clockwise, ab.clockwise) << "line " << line;
      EXPECT_LE(toolpath::Distance(aa->center, ab.center), tolMm) << "line " << line;
      EXPECT_NEAR(aa->feedMmPerMin, ab.feedMmPerMin, 0.05 * 25.4) << "line " << line;
    }
  }
}

void ExpectResumesAgree(bool inch) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const postproc::Dialect& d = *postproc::FindDialect("linuxcnc");
  postproc::PostOptions po;
  po.inch = inch;
  auto prog = postproc::WriteProgram(samplepath::Rich(), d, po);
  ASSERT_TRUE(prog.ok()) << prog.status().ToString();
  const std::string text = prog->Text();
  const std::vector<std::string> lines = Lines(text);
  const rs274::Run whole = RunText(text, inch ? "whole-inch" : "whole");
  ASSERT_EQ(whole.rc, 0) << whole.errors;
  const double tol = inch ? 2 * 0.5e-4 * 25.4 + 1e-9 : 2 * 0.5e-4 + 1e-9;
  postproc::ResumeOptions ro;
  ro.reader.dialect = &d;
  ro.dialect = &d;
  // Motion lines (where a job stops), every other one: rs274 runs three times per line, and
  // the pick covers both tools, every plane, the arcs and the drilling cycles.
  std::vector<int> picks;
  for (int line = 2; line < static_cast<int>(lines.size()); ++line)
    if (HasAxisWord(lines[static_cast<size_t>(line) - 1])) picks.push_back(line);
  int tested = 0;
  for (size_t i = 0; i < picks.size(); i += 2) {
    const int line = picks[i];
    auto plan = postproc::PlanResume(text, "rich.ngc", line, ro);
    ASSERT_TRUE(plan.ok()) << "line " << line << ": " << plan.status().ToString();
    std::string resumed;
    size_t approach = 0;
    for (const std::string& p : plan->preamble) {
      resumed += p + "\n";
      if (HasAxisWord(p)) ++approach;
    }
    for (size_t i = static_cast<size_t>(plan->line) - 1; i < lines.size(); ++i) resumed += lines[i] + "\n";
    const rs274::Run r = RunText(resumed, "at-" + std::to_string(line));
    ASSERT_EQ(r.rc, 0) << "line " << line << ":\n" << r.errors << resumed;
    ExpectSameTail(whole, r, approach, tol, line);
    // The resumed run switches on what the program had on at the line.
    const postproc::ModalState& s = plan->state;
    auto has = [&](const std::string& e) { return std::find(r.events.begin(), r.events.end(), e) != r.events.end(); };
    if (s.tool > 0) {
      EXPECT_TRUE(has("tool " + std::to_string(s.tool))) << "line " << line;
    }
    // The tool length offset in force after the preamble alone: rs274's table makes tool 2
    // 25.4 mm (1 inch) longer. (The tail's coordinates do not show it: rs274 prints program
    // coordinates and the offset as a call of its own.)
    std::string pre;
    for (const std::string& p : plan->preamble) pre += p + "\n";
    const rs274::Run pr = RunText(pre + "M2\n", "pre-" + std::to_string(line));
    const double tlo = s.toolLength && s.toolLengthH == 2 ? 25.4 : 0.0;
    ASSERT_FALSE(pr.toolLengthZ.empty()) << "line " << line;
    EXPECT_NEAR(pr.toolLengthZ.back(), tlo, 1e-4) << "line " << line;
    if (s.spindle != toolpath::SpindleDir::kOff) {
      const std::string dir = s.spindle == toolpath::SpindleDir::kCw ? "cw " : "ccw ";
      EXPECT_TRUE(has("spindle " + dir + std::to_string(static_cast<int>(s.rpm)))) << "line " << line;
    }
    if (s.flood) {
      EXPECT_TRUE(has("flood")) << "line " << line;
    }
    if (s.mist) {
      EXPECT_TRUE(has("mist")) << "line " << line;
    }
    ++tested;
  }
  EXPECT_GE(tested, 12);
}

}  // namespace

TEST(Resume, EveryMotionLineAgreesWithRs274) { ExpectResumesAgree(false); }
TEST(Resume, EveryMotionLineAgreesWithRs274InInches) { ExpectResumesAgree(true); }

TEST(Resume, ApproachesFromTheSafeHeight) {
  const std::string text =
      "G21 G90 G17 G94\nG0 Z10\nS9000 M3\nM8\nG0 X5 Y5\nG1 Z-2 F300\nG1 X20 F1200\nG1 Y20\nG91\nG1 X1\nG1 Y1\nG90\nM5\nM30\n";
  postproc::ResumeOptions ro;
  ro.spinUpS = 2;
  auto plan = postproc::PlanResume(text, "p.ngc", 8, ro);  // "G1 Y20" from (20, 5, -2)
  ASSERT_TRUE(plan.ok()) << plan.status().ToString();
  const std::vector<std::string>& p = plan->preamble;
  auto at = [&](const std::string& l) { return std::find(p.begin(), p.end(), l) - p.begin(); };
  // Up to the program's clearance (its highest Z so far), spindle and coolant on with a dwell,
  // across at that height, then down at the program's feed; G1 stays active for the line.
  ASSERT_LT(at("G0 Z10"), static_cast<long>(p.size()));
  EXPECT_LT(at("G0 Z10"), at("S9000 M3"));
  EXPECT_LT(at("S9000 M3"), at("M8"));
  EXPECT_LT(at("M8"), at("G4 P2"));
  EXPECT_LT(at("G4 P2"), at("G0 X20 Y5"));
  EXPECT_LT(at("G0 X20 Y5"), at("G1 Z-2 F1200"));
  EXPECT_EQ(p.back(), "G1 Z-2 F1200");
  // Inside the G91 section: the approach is absolute, then G91 comes back last.
  auto inc = postproc::PlanResume(text, "p.ngc", 11, ro);
  ASSERT_TRUE(inc.ok());
  EXPECT_EQ(inc->preamble.back(), "G91");
  EXPECT_NE(std::find(inc->preamble.begin(), inc->preamble.end(), "G0 X21 Y20"), inc->preamble.end());
  // A safe Z of one's own.
  ro.safeZMm = 25;
  auto high = postproc::PlanResume(text, "p.ngc", 8, ro);
  ASSERT_TRUE(high.ok());
  EXPECT_NE(std::find(high->preamble.begin(), high->preamble.end(), "G0 Z25"), high->preamble.end());
}

TEST(Resume, ALineContinuingAnArcModeStartsAtTheLineThatNamesIt) {
  const std::string text = "G21 G90 G17\nG0 X0 Y0 Z1\nG1 Z0 F500\nG2 X2 Y0 I1 J0\nX4 Y0 I1 J0\nX6 Y0 I1 J0\nM30\n";
  auto plan = postproc::PlanResume(text, "a.ngc", 6, {});
  ASSERT_TRUE(plan.ok()) << plan.status().ToString();
  EXPECT_EQ(plan->line, 4);
  ASSERT_EQ(plan->notes.size(), 1u);
  EXPECT_NE(plan->notes[0].find("line 4"), std::string::npos) << plan->notes[0];
}

TEST(Resume, RefusesWhatItCannotResume) {
  const std::string text = "G21 G90\nG0 X0 Y0 Z5\nG1 X1 F100\nM30\nG1 X2\n";
  auto past = postproc::PlanResume(text, "e.ngc", 5, {});
  EXPECT_EQ(past.status().code(), gbuf::ErrorCode::kInvalidArgument);
  EXPECT_NE(past.status().message().find("ends"), std::string::npos) << past.status().ToString();
  EXPECT_EQ(postproc::PlanResume(text, "e.ngc", 0, {}).status().code(), gbuf::ErrorCode::kInvalidArgument);
  EXPECT_EQ(postproc::PlanResume(text, "e.ngc", 99, {}).status().code(), gbuf::ErrorCode::kInvalidArgument);
  // A program the reader refuses before the line: its error, with file and line.
  auto bad = postproc::PlanResume("G21\nG1 X1 Y1 X2 F100\nG1 X3\n", "b.ngc", 3, {});
  EXPECT_EQ(bad.status().code(), gbuf::ErrorCode::kGcodeRepeatedWord);
  EXPECT_EQ(bad.status().loc().line, 2);
}

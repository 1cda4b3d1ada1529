// Posts against the input: every dialect's program, read back by LinuxCNC's rs274 (after a
// dialect-to-LinuxCNC translation written here for the dialects it does not speak), is compared
// with the geometry of the toolpath that went in — not with the writer's record (`said`). So R
// arc splitting, multi-turn splitting, arcs written as chords or lines and the canned cycles'
// motions (the rise to R included) are all held to the input.
//
// Drilling: each hole's initial level is its Drill::initialZ, or the Z the tool is at when that
// is NaN (toolpath.h) — the writer starts a new G98 series there, and LinuxCNC's G98 returns to
// the Z before the series began.
//
// Geometry: both paths become dense point sequences (0.002 mm apart), each point tagged rapid or
// feed; drilling cycles of the input are expanded by LinuxCNC's documented rules, written here
// (not toolpath::ExpandDrill), and arcs are sampled from their centre, sweep and turns here (not
// toolpath::ArcPoints). The comparison is ordered: walking the program's points, each must lie
// within the tolerance of an input point of the same kind at or after the last one matched, and
// the same the other way; dwells must match in order.
//
// Then planted post errors (a drill cycle's R plane dropped, an arc split wrongly) fail this test
// for every dialect that has the feature; and rs274 is a differential peer of the reader: the
// reject corpus and the accept snippets go through both.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "../compare.h"
#include "../peers.h"
#include "../rs274.h"
#include "postproc/gcode_reader.h"
#include "postproc/gcode_writer.h"
#include "sample_paths.h"

namespace {

namespace fs = std::filesystem;
using toolpath::Point3;

constexpr double kSpacingMm = 0.002;  // between the points of the dense sequences
constexpr double kRs274PrintMm = 5e-5;  // rs274 prints 4 decimals

struct Sample {
  double x, y, z;
  bool rapid;
};
struct Geometry {
  std::vector<Sample> points;
  std::vector<double> dwellsS;
};

void AddLine(Geometry& g, const Point3& a, const Point3& b, bool rapid) {
  const double len = std::sqrt((b.x - a.x) * (b.x - a.x) + (b.y - a.y) * (b.y - a.y) + (b.z - a.z) * (b.z - a.z));
  const int n = std::max(1, static_cast<int>(std::ceil(len / kSpacingMm)));
  for (int i = 1; i <= n; ++i) {
    const double u = static_cast<double>(i) / n;
    g.points.push_back({a.x + u * (b.x - a.x), a.y + u * (b.y - a.y), a.z + u * (b.z - a.z), rapid});
  }
}

// In-plane (u, v) and axis w, right-handed per plane (G17: x y | z, G18: z x | y, G19: y z | x).
void ToUvw(const Point3& p, toolpath::Plane pl, double& u, double& v, double& w) {
  if (pl == toolpath::Plane::kXY) u = p.x, v = p.y, w = p.z;
  else if (pl == toolpath::Plane::kXZ) u = p.z, v = p.x, w = p.y;
  else u = p.y, v = p.z, w = p.x;
}
Point3 FromUvw(double u, double v, double w, toolpath::Plane pl) {
  if (pl == toolpath::Plane::kXY) return {u, v, w};
  if (pl == toolpath::Plane::kXZ) return {v, w, u};
  return {w, u, v};
}

// A circular or helical arc from `from`: the angle goes from the start's to the end's around the
// centre, counter-clockwise (seen from +w) unless clockwise, plus a full turn per extra turn;
// the radius and the axis coordinate vary linearly with the angle.
void AddArc(Geometry& g, const Point3& from, const toolpath::Arc& a) {
  double us, vs, ws, ue, ve, we, uc, vc, wc;
  ToUvw(from, a.plane, us, vs, ws);
  ToUvw(a.to, a.plane, ue, ve, we);
  ToUvw(a.center, a.plane, uc, vc, wc);
  const double t0 = std::atan2(vs - vc, us - uc), t1 = std::atan2(ve - vc, ue - uc);
  const double r0 = std::hypot(us - uc, vs - vc), r1 = std::hypot(ue - uc, ve - vc);
  double sweep = a.clockwise ? t0 - t1 : t1 - t0;  // positive amount in the arc's direction
  while (sweep <= 1e-12) sweep += 2 * std::numbers::pi;
  while (sweep > 2 * std::numbers::pi + 1e-12) sweep -= 2 * std::numbers::pi;
  sweep += 2 * std::numbers::pi * (a.turns - 1);
  const double len = std::hypot(sweep * std::max(r0, r1), we - ws);
  const int n = std::max(1, static_cast<int>(std::ceil(len / kSpacingMm)));
  for (int i = 1; i <= n; ++i) {
    const double f = static_cast<double>(i) / n;
    const double t = t0 + (a.clockwise ? -1 : 1) * sweep * f, r = r0 + f * (r1 - r0);
    const Point3 p = FromUvw(uc + r * std::cos(t), vc + r * std::sin(t), ws + f * (we - ws), a.plane);
    g.points.push_back({p.x, p.y, p.z, false});
  }
}

// One hole of a canned cycle by LinuxCNC's rules (G81/G82/G83 in its G-code reference):
// preliminary motion — if Z is below R, rapid up to R; rapid to X Y; rapid down to R; then feed
// to the bottom (G83: feed down by Q, rapid back to R, rapid down to 0.254 mm above the depth
// reached, repeat until the bottom is reached), dwell (G82), and rapid to the clear plane: R
// (G99) or the higher of R and the series' initial level (G98).
void AddHole(Geometry& g, Point3& cur, const toolpath::Drill& d, double initialZ) {
  const double R = d.retractZ;
  if (cur.z < R) {
    AddLine(g, cur, {cur.x, cur.y, R}, true);
    cur.z = R;
  }
  AddLine(g, cur, {d.x, d.y, cur.z}, true);
  cur = {d.x, d.y, cur.z};
  AddLine(g, cur, {d.x, d.y, R}, true);
  cur.z = R;
  if (d.cycle == toolpath::DrillCycle::kPeck) {
    double depth = R;
    for (;;) {
      const double next = std::max(depth - d.peckMm, d.bottomZ);
      AddLine(g, cur, {d.x, d.y, next}, false);
      cur.z = next;
      depth = next;
      if (next <= d.bottomZ) break;
      AddLine(g, cur, {d.x, d.y, R}, true);
      AddLine(g, {d.x, d.y, R}, {d.x, d.y, depth + 0.254}, true);
      cur.z = depth + 0.254;
    }
  } else {
    AddLine(g, cur, {d.x, d.y, d.bottomZ}, false);
    cur.z = d.bottomZ;
  }
  if (d.cycle == toolpath::DrillCycle::kDwell) g.dwellsS.push_back(d.dwellS);
  const double clear = d.returnToInitial ? std::max(R, initialZ) : R;
  AddLine(g, cur, {d.x, d.y, clear}, true);
  cur.z = clear;
}

// The input toolpath's geometry.
Geometry InputGeometry(const toolpath::Toolpath& tp) {
  Geometry g;
  Point3 cur = tp.start();
  for (const auto& m : tp.moves()) {
    if (const auto* d = std::get_if<toolpath::Drill>(&m)) {
      AddHole(g, cur, *d, std::isnan(d->initialZ) ? cur.z : d->initialZ);
      continue;
    }
    if (const auto* r = std::get_if<toolpath::Rapid>(&m)) {
      AddLine(g, cur, r->to, true);
      cur = r->to;
    } else if (const auto* f = std::get_if<toolpath::Feed>(&m)) {
      AddLine(g, cur, f->to, false);
      cur = f->to;
    } else if (const auto* a = std::get_if<toolpath::Arc>(&m)) {
      AddArc(g, cur, *a);
      cur = a->to;
    } else if (const auto* w = std::get_if<toolpath::Dwell>(&m)) {
      g.dwellsS.push_back(w->seconds);
    }
  }
  return g;
}

// rs274's canonical motions (already expanded by the interpreter), from `start`.
Geometry ProgramGeometry(const toolpath::Toolpath& motions, Point3 start) {
  Geometry g;
  Point3 cur = start;
  for (const auto& m : motions.moves()) {
    if (const auto* r = std::get_if<toolpath::Rapid>(&m)) {
      AddLine(g, cur, r->to, true);
      cur = r->to;
    } else if (const auto* f = std::get_if<toolpath::Feed>(&m)) {
      AddLine(g, cur, f->to, false);
      cur = f->to;
    } else if (const auto* a = std::get_if<toolpath::Arc>(&m)) {
      AddArc(g, cur, *a);
      cur = a->to;
    } else if (const auto* w = std::get_if<toolpath::Dwell>(&m)) {
      g.dwellsS.push_back(w->seconds);
    }
  }
  return g;
}

// Ordered match of `got` against `want`: "" when every point of `got`, in order, has a point
// of `want` of the same kind within `tol` at or after the previous match; else what failed.
std::string OrderedMatch(const std::vector<Sample>& got, const std::vector<Sample>& want, double tol,
                         const char* gotName, const char* wantName) {
  size_t j = 0;
  for (size_t k = 0; k < got.size(); ++k) {
    const Sample& p = got[k];
    size_t m = j;
    while (m < want.size() && !(want[m].rapid == p.rapid && std::abs(want[m].x - p.x) <= tol &&
                                std::abs(want[m].y - p.y) <= tol && std::abs(want[m].z - p.z) <= tol &&
                                std::hypot(want[m].x - p.x, want[m].y - p.y, want[m].z - p.z) <= tol))
      ++m;
    if (m == want.size()) {
      std::ostringstream s;
      s << gotName << " point " << k << " of " << got.size() << " (" << (p.rapid ? "rapid" : "feed") << " at " << p.x
        << ", " << p.y << ", " << p.z << ") is not on the " << wantName << " within " << tol << " mm after its point "
        << j << " (" << (j < want.size() ? want[j].x : NAN) << ", " << (j < want.size() ? want[j].y : NAN) << ", "
        << (j < want.size() ? want[j].z : NAN) << ")";
      return s.str();
    }
    j = m;
  }
  return "";
}

std::string CompareGeometry(const Geometry& input, const Geometry& program, double tol, double dwellTolS) {
  // A point of one path lies within tol of the other curve, so within tol + spacing/2 of one of
  // its points.
  const double t = tol + 0.5 * kSpacingMm;
  std::string e = OrderedMatch(program.points, input.points, t, "program", "input path");
  if (e.empty()) e = OrderedMatch(input.points, program.points, t, "input", "program's path");
  if (!e.empty()) return e;
  if (input.dwellsS.size() != program.dwellsS.size())
    return std::to_string(input.dwellsS.size()) + " dwells in, " + std::to_string(program.dwellsS.size()) + " in the program";
  for (size_t k = 0; k < input.dwellsS.size(); ++k)
    if (std::abs(input.dwellsS[k] - program.dwellsS[k]) > dwellTolS)
      return "dwell " + std::to_string(k) + ": " + std::to_string(input.dwellsS[k]) + " s in, " +
             std::to_string(program.dwellsS[k]) + " s in the program";
  return "";
}

// The input: the rich sample path (arcs in three planes, a helix, a full circle, an 8 m arc, a
// 56 nm-sagitta arc, drilling G81/G82/G83 with G98 and G99) plus what the posts split or
// translate: an XY arc of 300° (R format: four pieces), a three-turn helix (LinuxCNC's P word,
// split into turns elsewhere), and a drill series started below its R plane (the rise to R).
toolpath::Toolpath InputPath() {
  using namespace toolpath;
  Toolpath tp = samplepath::Rich();
  tp.Add(Rapid{{80, 8, 1}});
  Arc big;
  big.center = {85, 8, 0};
  const double a = (180.0 - 300.0) * std::numbers::pi / 180;  // clockwise from 180°, 300° on
  big.to = {85 + 5 * std::cos(a), 8 + 5 * std::sin(a), 1};
  big.clockwise = true;
  big.feedMmPerMin = 600;
  tp.Add(big);
  tp.Add(Rapid{{90, 20, 1}});
  Arc turns;
  turns.center = {93, 20, 0};
  turns.to = {90, 20, -2};
  turns.turns = 3;
  turns.feedMmPerMin = 600;
  tp.Add(turns);
  Drill d;
  d.x = 100, d.y = 5, d.bottomZ = -3, d.retractZ = 2, d.feedMmPerMin = 150;  // from z = −2: below R
  tp.Add(d);
  d.x = 104;
  tp.Add(d);
  tp.Add(Rapid{{104, 5, 30}});
  return tp;
}

// Tolerance of the comparison for a dialect, mm, from its sources of difference:
//   q = half a unit of the last written digit, per axis; rs274 prints ±5e-5 per axis;
//   both at a point: √3·(q + 5e-5);
//   arcs posted as chords: sagitta ≤ PostOptions::arcChordTolMm (0.001), and arcs written as
//   lines: sagitta below q;
//   arc centres: I/J/K rounded (≤ q√2 in the plane, and the end radius then differs by as much
//   again: 2q√2); R format: the controller finds the centre from R and the rounded end, which
//   moves it by up to q√2 / sin(sweep/2), sweep ≥ the dialect's minRSweepDeg (smaller pieces
//   use I/J/K).
double Tolerance(const postproc::Dialect& d) {
  const double q = 0.5 * std::pow(10.0, -d.decimalsMm);
  const double centre = d.arcs == postproc::ArcFormat::kR
                            ? q * std::sqrt(2.0) / std::sin(0.5 * d.minRSweepDeg * std::numbers::pi / 180)
                            : 2 * q * std::sqrt(2.0);
  return std::sqrt(3.0) * (q + kRs274PrintMm) + std::max(0.001, q) + centre + 1e-9;
}

// The dialect's program as LinuxCNC reads it: the program's words are LinuxCNC's except
//   %, O numbers (framing), Marlin's ';' comments, M400/M117 and M0 messages (removed),
//   dwells: Fanuc's G4 P in ms, Haas's P without a point in ms, Marlin's G4 S (to G4 P s),
//   Marlin's missing program end (M2 added),
// and the machine starts where the input path starts (a first G0 to it; dropped from the result).
std::string ToLinuxCnc(const std::string& text, const postproc::Dialect& d, const Point3& start) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(6);
  out << "G21 G90 G0 X" << start.x << " Y" << start.y << " Z" << start.z << "\n";
  std::istringstream in(text);
  std::string line;
  // Dwells: G4's P, and G82's (the canned cycle's dwell at the bottom).
  const std::regex pWord(R"((G(?:4|82)\b.*\bP)([0-9.]+))"), sWord(R"(G4\s*S([0-9.]+))");
  while (std::getline(in, line)) {
    if (line == "%" || std::regex_search(line, std::regex(R"(^O\d+)"))) continue;
    if (d.comments == postproc::CommentStyle::kSemicolon) {
      if (const size_t c = line.find(';'); c != std::string::npos) line.erase(c);
      if (line.rfind("M400", 0) == 0 || line.rfind("M117", 0) == 0) continue;
      if (line.rfind("M0 ", 0) == 0 || line.rfind("M1 ", 0) == 0) line = line.substr(0, 2);
    }
    std::smatch m;
    if (d.dwell == postproc::DwellWord::kSSeconds && std::regex_search(line, m, sWord)) {
      line = m.prefix().str() + "G4 P" + m[1].str() + m.suffix().str();
    } else if (std::regex_search(line, m, pWord)) {
      const std::string v = m[2];
      const bool ms = d.dwell == postproc::DwellWord::kPMillis ||
                      (d.dwell == postproc::DwellWord::kPPointSeconds && v.find('.') == std::string::npos);
      if (ms) {
        std::ostringstream s;
        s.setf(std::ios::fixed);
        s.precision(4);
        s << std::stod(v) / 1000;
        line = m.prefix().str() + m[1].str() + s.str() + m.suffix().str();
      }
    }
    out << line << "\n";
  }
  if (d.programEnd != "M30" && d.programEnd != "M2") out << "M2\n";
  return out.str();
}

struct Rs274Motions {
  bool ok = false;
  std::string errors;
  toolpath::Toolpath motions;
};

// rs274 on a LinuxCNC program text; the first motion (to the start) dropped.
Rs274Motions RunRs274(const std::string& text, const std::string& name) {
  const std::string path = (fs::temp_directory_path() / (name + "-" + std::to_string(::getpid()) + ".ngc")).string();
  std::ofstream(path) << text;
  const rs274::Run run = rs274::Execute(path);
  fs::remove(path);
  Rs274Motions r;
  r.ok = run.rc == 0 && run.errors.empty();
  r.errors = run.errors;
  bool first = true;
  for (const auto& m : run.motions.moves()) {
    if (first && toolpath::IsMotion(m)) {
      first = false;
      continue;
    }
    r.motions.Add(m);
  }
  return r;
}

// Writes `tp` in dialect `d`, applies `plant` to the program's lines (a post error), translates,
// runs rs274 and compares with the input: "" when they agree.
using Plant = std::function<bool(std::vector<std::string>&, const postproc::Dialect&)>;
std::string PostAgainstInput(const toolpath::Toolpath& tp, const postproc::Dialect& d, const Plant& plant = {}) {
  auto prog = postproc::WriteProgram(tp, d);
  if (!prog.ok()) return "the post refused: " + prog.status().ToString();
  std::vector<std::string> lines = prog->lines;
  if (plant && !plant(lines, d)) return "PLANT-NOT-APPLICABLE";
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  const Rs274Motions run = RunRs274(ToLinuxCnc(text, d, tp.start()), "post-vs-input-" + d.name);
  if (!run.ok) return "rs274 refused the program: " + run.errors;
  const double dwellTol = d.dwell == postproc::DwellWord::kPMillis ? 0.0005 + 1e-9 : 0.5e-3 + 1e-9;
  return CompareGeometry(InputGeometry(tp), ProgramGeometry(run.motions, tp.start()), Tolerance(d), dwellTol);
}

// The first line at or after `from` that moves to X = x (with or without a decimal point; Y may
// be left out when it does not change).
size_t FindMoveToX(const std::vector<std::string>& lines, int x, size_t from = 0) {
  const std::regex at("X" + std::to_string(x) + R"(\.?0*(\s|$))");
  for (size_t k = from; k < lines.size(); ++k)
    if (std::regex_search(lines[k], at)) return k;
  return lines.size();
}

// Planted errors, as a post could make them.
// A drill cycle's R plane dropped: canned cycles lose their R word (the controller then has no
// R plane), expanded cycles the rapid down to R before the first hole's feed (the input's first
// hole is at X60 Y5).
bool DropRPlane(std::vector<std::string>& lines, const postproc::Dialect& d) {
  if (d.cannedDrilling) {
    const std::regex r(R"(\s*R-?[0-9.]+)");
    for (auto& l : lines)
      if (std::regex_search(l, std::regex(R"(G8[123])")) && std::regex_search(l, r)) {
        l = std::regex_replace(l, r, "", std::regex_constants::format_first_only);
        return true;
      }
    return false;
  }
  const size_t k = FindMoveToX(lines, 60);
  const std::regex rapidZ(R"(^(N\d+ )?(G0 )?Z[-0-9.]+\s*$)"), feedZ(R"(^(N\d+ )?G1 Z)");
  if (k + 2 >= lines.size() || !std::regex_search(lines[k + 1], rapidZ) || !std::regex_search(lines[k + 2], feedZ))
    return false;
  lines.erase(lines.begin() + static_cast<long>(k + 1));
  return true;
}

// An arc split wrongly. The input's 300° arc (from X80 Y8) and three-turn helix (from X90 Y20)
// are what the posts split: R format into ≤ 90° pieces, turns into full circles where the
// dialect has no P word. Where the post wrote pieces, the first piece's end is moved 0.05 mm in
// each of its first two axis words (off the circle: a split point moved along the circle would
// be a valid split, and is rightly accepted); where it wrote LinuxCNC's P word, one turn is
// dropped.
bool MisSplitArc(std::vector<std::string>& lines, const postproc::Dialect&) {
  const size_t from = FindMoveToX(lines, 80);
  const std::regex arc(R"(\bG0?[23]\b)"), pWord(R"(\bP(\d+)\b)");
  const std::regex axis(R"(([XYZ])(-?[0-9]+\.?[0-9]*))"), centre(R"(\b[IJKR]-?[0-9.])");
  for (size_t k = from; k < lines.size(); ++k) {
    std::smatch m;
    if (std::regex_search(lines[k], arc) && std::regex_search(lines[k], m, pWord) && std::stoi(m[1]) > 1) {
      lines[k] = m.prefix().str() + "P" + std::to_string(std::stoi(m[1]) - 1) + m.suffix().str();
      return true;
    }
  }
  // Two arc lines in a row (the second may carry no motion word: G2/G3 are modal).
  for (size_t k = from; k + 1 < lines.size(); ++k) {
    if (!std::regex_search(lines[k], centre) || !std::regex_search(lines[k + 1], centre)) continue;
    std::string out, rest = lines[k];
    int moved = 0;
    std::smatch m;
    while (moved < 2 && std::regex_search(rest, m, axis)) {
      std::ostringstream v;
      v.setf(std::ios::fixed);
      v.precision(3);
      v << std::stod(m[2]) + 0.05;
      out += m.prefix().str() + m[1].str() + v.str();
      rest = m.suffix().str();
      ++moved;
    }
    if (moved < 2) continue;
    lines[k] = out + rest;
    return true;
  }
  return false;
}

}  // namespace

class PostVsInput : public ::testing::TestWithParam<std::string> {};

TEST_P(PostVsInput, Rs274ReadsBackTheInputGeometry) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const postproc::Dialect& d = *postproc::FindDialect(GetParam());
  EXPECT_EQ(PostAgainstInput(InputPath(), d), "") << d.name << ", tolerance " << Tolerance(d) << " mm";
}

TEST_P(PostVsInput, ADroppedRPlaneFails) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const postproc::Dialect& d = *postproc::FindDialect(GetParam());
  const std::string r = PostAgainstInput(InputPath(), d, DropRPlane);
  ASSERT_NE(r, "PLANT-NOT-APPLICABLE") << "every dialect drills (canned or expanded)";
  EXPECT_NE(r, "") << d.name << ": the planted error went unnoticed";
  std::printf("[ post vs input ] %-8s R plane dropped: %s\n", d.name.c_str(), r.substr(0, 160).c_str());
}

TEST_P(PostVsInput, AWronglySplitArcFails) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const postproc::Dialect& d = *postproc::FindDialect(GetParam());
  const std::string r = PostAgainstInput(InputPath(), d, MisSplitArc);
  ASSERT_NE(r, "PLANT-NOT-APPLICABLE") << "every dialect splits the three-turn helix or the 300° arc";
  EXPECT_NE(r, "") << d.name << ": the planted error went unnoticed";
  std::printf("[ post vs input ] %-8s arc split wrongly: %s\n", d.name.c_str(), r.substr(0, 160).c_str());
}

INSTANTIATE_TEST_SUITE_P(EveryDialect, PostVsInput, ::testing::ValuesIn(postproc::DialectNames()),
                         [](const auto& info) { return info.param; });

// rs274 as a differential peer of the reader. The reject corpus: each file is refused by our
// reader (gcode_reader_test); rs274 refuses it too, except the rules where we are stricter than
// LinuxCNC on purpose, each with its reason.
TEST(ReaderVsRs274, TheRejectCorpusIsRefusedByLinuxCncTooOrOnPurposeOnlyByUs) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  // Stricter than LinuxCNC, on purpose:
  const std::map<std::string, std::string> oursOnly = {
      {"13_tool_change_no_tool.ngc", "M6 with no T: LinuxCNC changes to whatever was selected (tool 0 at start)"},
      {"26_axes_without_motion.ngc", "axis words relying on the controller's start-up motion mode"},
      {"15_cutter_comp_no_diameter.ngc", "cutter compensation needs the tool diameters, which our reader is not given here (rs274 has its table)"},
      {"16_unsupported_offset_table.ngc", "G10 writes the controller's offset tables: not in our subset"},
      {"17_unsupported_spindle_sync.ngc", "spindle-synchronized motion (G33) is not in our subset"},
      {"18_unsupported_axis.ngc", "rotary axes are not in our subset"},
      {"31_unsupported_incremental_cycle.ngc", "G91 canned cycles are not in our subset"},
      {"32_bad_value_arc_from_unknown.ngc", "an arc from a position nobody knows (LinuxCNC assumes 0)"},
      {"33_fanuc_dwell_not_whole_ms.ngc", "a Fanuc rule (read as LinuxCNC it is a valid dwell)"},
      {"35_work_offset_change_unknown.ngc", "a change between G54..G59 needs offsets that live in the controller (rs274 takes its var file's zeros)"},
      {"36_too_many_turns.ngc", "more than 1000 turns: a limit of ours against runaway programs"},
  };
  int both = 0, ours = 0;
  for (const auto& e : fs::directory_iterator(fs::path(GBCAM_TEST_DATA) / "gcode-reject")) {
    if (e.path().extension() != ".ngc") continue;
    std::ifstream in(e.path());
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string name = e.path().filename().string();
    const Rs274Motions run = RunRs274("G21 G90 G0 X0 Y0 Z0\n" + ss.str(), "reject-" + name);
    const bool onlyUs = oursOnly.count(name) > 0;
    if (onlyUs) {
      ++ours;
      EXPECT_TRUE(run.ok) << name << ": listed as ours only (" << oursOnly.at(name) << ") but rs274 refuses it too:\n"
                          << run.errors;
    } else {
      ++both;
      EXPECT_FALSE(run.ok) << name << ": our reader refuses it, LinuxCNC takes it, and no reason is listed";
    }
  }
  EXPECT_GE(both, 20);
  std::printf("[ reader vs rs274 ] reject corpus: %d refused by both, %d by us only (listed)\n", both, ours);
}

// Accept snippets: programs both take, whose motions agree within the printing of rs274's four
// decimals (1e-4 mm), and refusals both make.
TEST(ReaderVsRs274, SnippetsBothAcceptMoveTheSameAndBothRefuseTheRest) {
  GBCAM_NEED_PEER(rs274::Available(), "rs274 (Debian linuxcnc-uspace)");
  const std::vector<std::string> accept = {
      "G21 G90\nG0 X1 0 Y - 5 Z1\nM30\n",  // blanks inside numbers
      "G21\nG64 P0.01 Q0.01\nG0 X1 Y1 Z1\nM30\n",
      "G21 G90 F100\nG0 X0 Y0 Z0\nG2 X10 Y0 R5 P2\nM30\n",  // two turns
      "G21 G90\nG80 G0 X1 Y1 Z1\nM30\n",
      "G20 G90\nS40000 M3\nG0 X1 Y1 Z0.5\nM5\nM30\n",
      "G21 G90 F100\nG0 X0 Y0 Z0\nG2 X10 Y0 R10\nG3 X0 Y0 R10\nG2 X10 Y0 R-10\nM30\n",  // short and long ways
      "G21 G90 F100\nG0 X0 Y0 Z0\nG90.1 G2 X10 Y0 I5 J0\nG91.1 G18 G3 X0 Z10 I-5 K5\nM30\n",
      "G21 G90\nG0 X0 Y0 Z10\nG98 G83 X5 Y5 Z-6 R2 Q2.5 F100\nX8\nG99 X9 Y1\nG80\nM30\n",
      "G20 G90 F10\nG0 X1 Y2 Z0.5\nG91 G1 X0.5 Y-1\nG90 G1 Z-0.1\nM30\n",
      "G21 G90 F100\nG0 X0 Y0 Z0\nG2 X10.02 Y0 I5 J0\nM30\n",  // end radius off within tolerance
      "G21 G90 F200\nG0 X0 Y0 Z2\nG17 G3 X0 Y0 Z-1 I4 J0\nG19 G2 Y5 Z-1 J2.5 K0\nM30\n",  // helix, G19
      "g21 g90 f100\ng0 x1 y1 z1 (lower case)\ng1 x2\nm30\n",
      "G21 G90\nG0 X0 Y0 Z5\nG82 X1 Y1 Z-1 R1 P0.5 F80\nG80\nG4 P1.5\nM30\n",
  };
  for (const std::string& prog : accept) {
    SCOPED_TRACE(prog);
    auto ours = postproc::ReadGcode(prog, "snippet.ngc");
    ASSERT_TRUE(ours.ok()) << ours.status().ToString();
    const std::string path = (fs::temp_directory_path() / ("snippet-" + std::to_string(::getpid()) + ".ngc")).string();
    std::ofstream(path) << prog;
    const rs274::Run run = rs274::Execute(path);
    fs::remove(path);
    EXPECT_EQ(run.rc, 0) << run.errors;
    EXPECT_EQ(run.errors, "");
    cmp::Tolerance tol;
    tol.commandedAxesOnly = true;  // rs274 starts at the origin; we start where the program first puts each axis
    tol.mm = (ours->inch ? 0.5e-4 * 25.4 : kRs274PrintMm) * 2 + 1e-9;
    tol.arcCentreMm = tol.mm;
    tol.feed = 0.05 + 1e-9;
    tol.seconds = 5e-4;
    cmp::ExpectSame(rs274::Motions(ours->toolpath), run.motions, tol);
  }
  const std::string head = "G21 G90 F100\nG0 X0 Y0 Z5\n";
  const std::vector<std::string> refuse = {
      head + "G83 X1 Y1 Z-2 R1 Q1\nG81 X3 Z-2\n",  // a new cycle takes its R anew
      "G21\nM7 M8 M9\n",                           // coolant off with coolant on
      head + "G2 X10 Y0 R4.99\n",                  // R short of half the chord
      "G21 G90\nG1 X10 Y10\nM30\n",                // no feed
      head + "G2 X10.04 Y0 I5 J0\n",               // end radius off beyond tolerance
  };
  for (const std::string& prog : refuse) {
    SCOPED_TRACE(prog);
    EXPECT_FALSE(postproc::ReadGcode(prog, "snippet.ngc").ok());
    const Rs274Motions run = RunRs274("G21 G90 G0 X0 Y0 Z0\n" + prog + "M30\n", "refuse");
    EXPECT_FALSE(run.ok) << "rs274 takes what we refuse";
  }
  // Refused by us only, on purpose: canned cycles in G18/G19 (LinuxCNC drills along the plane's
  // axis; our cycles drill along Z).
  const std::string g18 = head + "G18\nG81 X1 Y1 Z-2 R1\n";
  EXPECT_FALSE(postproc::ReadGcode(g18, "g18.ngc").ok());
  EXPECT_TRUE(RunRs274("G21 G90 G0 X0 Y0 Z0\n" + g18 + "M30\n", "g18").ok) << "rs274 drills in G18";
}

#include "postproc/gcode_writer.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <numbers>
#include <optional>

#include "gbuf/base/number_format.h"
#include "gbuf/base/units.h"

namespace postproc {

// Returns the Status of `expr` with the caller's move (and its operation) attached when it fails.
#define RETURN_FOR_MOVE(mi, expr)                                                                   \
  do {                                                                                              \
    ::gbuf::Status st_ = (expr);                                                                    \
    if (!st_.ok()) return std::move(st_).SetMove(mi).SetOperation(tp.operation(static_cast<size_t>(mi))); \
  } while (0)

using toolpath::Point3;
using gbuf::ErrorCode;
using gbuf::Status;

namespace {

constexpr double kPi = std::numbers::pi;

// n equal pieces of an arc (the helix axis moves linearly with the angle; so does the radius
// when the end's differs from the start's, as LinuxCNC moves on such an arc: a spiral).
std::vector<toolpath::Arc> SplitArc(const Point3& from, const toolpath::Arc& a, int64_t n) {
  const toolpath::PlaneCoords s = toolpath::ToPlane(from, a.plane), c = toolpath::ToPlane(a.center, a.plane),
                         e = toolpath::ToPlane(a.to, a.plane);
  const double r0 = std::hypot(s.u - c.u, s.v - c.v), r1 = std::hypot(e.u - c.u, e.v - c.v);
  const double a0 = std::atan2(s.v - c.v, s.u - c.u);
  const double sweep = toolpath::ArcSweep(from, a), dir = a.clockwise ? -1 : 1;
  std::vector<toolpath::Arc> out;
  for (int64_t k = 1; k <= n; ++k) {
    toolpath::Arc p = a;
    p.turns = 1;
    if (k < n) {
      const double ang = a0 + dir * sweep * k / n, r = r0 + (r1 - r0) * static_cast<double>(k) / n;
      p.to = toolpath::FromPlane(c.u + r * std::cos(ang), c.v + r * std::sin(ang), s.w + (e.w - s.w) * k / n, a.plane);
    }
    out.push_back(p);
  }
  return out;
}

// How many chords of sagitta at most tol an arc needs.
int64_t ChordCount(const Point3& from, const toolpath::Arc& a, double tol) {
  const toolpath::PlaneCoords s = toolpath::ToPlane(from, a.plane), c = toolpath::ToPlane(a.center, a.plane);
  const double r = std::hypot(s.u - c.u, s.v - c.v);
  const double sweep = toolpath::ArcSweep(from, a);
  const double step = r > tol ? 2 * std::acos(1 - tol / r) : sweep;
  return std::max<int64_t>(1, static_cast<int64_t>(std::min(1e15, std::ceil(sweep / std::max(step, 1e-15)))));
}

// End points of those chords.
std::vector<Point3> Chords(const Point3& from, const toolpath::Arc& a, int64_t n) {
  std::vector<Point3> pts;
  for (const toolpath::Arc& piece : SplitArc(from, a, n)) pts.push_back(piece.to);
  return pts;
}

double Resolution(const Dialect& d, bool inch) {
  return inch ? 0.5 * std::pow(10.0, -d.decimalsInch) * gbuf::kMmPerInch : 0.5 * std::pow(10.0, -d.decimalsMm);
}

}  // namespace

namespace {

// The dialect as this machine speaks it: features the machine lacks are off.
Dialect Effective(const Dialect& d, const Machine* m) {
  Dialect e = d;
  if (m) {
    if (!m->arcs) e.arcs = ArcFormat::kNone;
    if (!m->cannedCycles) e.cannedDrilling = false;
    if (!m->mistCoolant) e.mistCoolant = false;
  }
  return e;
}

// No program holds an arc as more chords than this (a 1000-turn helix at 0.001 mm, say).
constexpr int64_t kMaxChordsPerArc = 200'000;

}  // namespace

PostedPath PrepareForDialect(const toolpath::Toolpath& tp, const Dialect& dialect, const PostOptions& opt) {
  const Dialect d = Effective(dialect, opt.machine);
  PostedPath out{toolpath::Toolpath(tp.start()), {}, {}};
  auto add = [&](toolpath::Move m, size_t k) {
    out.path.Add(std::move(m), tp.line(k));
    out.origin.push_back(static_cast<int32_t>(k));
  };
  const double res = Resolution(d, opt.inch);
  Point3 cur = tp.start();
  for (size_t k = 0; k < tp.moves().size(); ++k) {
    const toolpath::Move& m = tp.moves()[k];
    if (auto* dr = std::get_if<toolpath::Drill>(&m)) {
      // Below the retract plane, LinuxCNC rises to R first while Fanuc-style controls position
      // at the initial level: rise to R explicitly, so every control does the same thing.
      Point3 at = cur;
      if (cur.z < dr->retractZ) {
        at.z = dr->retractZ;
        add(toolpath::Rapid{at, toolpath::kAxisZ}, k);
      }
      if (d.cannedDrilling) {
        add(m, k);
      } else {
        for (toolpath::Move& e : toolpath::ExpandDrill(at, *dr)) add(std::move(e), k);
      }
    } else if (auto* co = std::get_if<toolpath::Coolant>(&m); co && co->mode == toolpath::CoolantMode::kMist && !d.mistCoolant) {
      add(toolpath::Coolant{toolpath::CoolantMode::kFlood}, k);  // no M7 on this control: flood stands in
    } else if (auto* a = std::get_if<toolpath::Arc>(&m)) {
      const toolpath::PlaneCoords s = toolpath::ToPlane(cur, a->plane), c = toolpath::ToPlane(a->center, a->plane),
                             e = toolpath::ToPlane(a->to, a->plane);
      const double r = std::hypot(s.u - c.u, s.v - c.v);
      const double sweep = toolpath::ArcSweep(cur, *a);
      const double sagitta = sweep >= kPi ? r : r * (1 - std::cos(sweep / 2));
      // An arc whose end radius differs from its start's (a reader takes up to LinuxCNC's
      // t_abs, 2·0.01·√2 mm in G21 but 2·0.001·√2 in in G20) is posted as chords of the
      // spiral when the difference exceeds half the output units' t_abs: written as an arc it
      // could be refused (an inch program's arc read back in mm was, found by fuzzing).
      const double tAbsMm = opt.inch ? 2 * 0.001 * std::sqrt(2.0) * gbuf::kMmPerInch : 2 * 0.01 * std::sqrt(2.0);
      const bool radiiAgree = std::abs(std::hypot(e.u - c.u, e.v - c.v) - r) <= 0.5 * tAbsMm;
      const bool expressible = d.arcs != ArcFormat::kNone && (d.arcsInAllPlanes || a->plane == toolpath::Plane::kXY) &&
                               (d.helicalArcs || e.w == s.w) && r <= d.maxArcRadiusMm && radiiAgree;
      if (!expressible) {
        const int64_t n = ChordCount(cur, *a, opt.arcChordTolMm);
        if (n > kMaxChordsPerArc) {
          out.tooLarge = "move " + std::to_string(k) + ": an arc of radius " + gbuf::FormatFixed(r, 3) +
                         " mm needs " + std::to_string(n) + " chords, more than a program can hold";
          return out;
        }
        for (const Point3& p : Chords(cur, *a, n)) add(toolpath::Feed{p, a->feedMmPerMin}, k);
      } else if (sagitta < res) {
        // So flat that the controller could not tell it from a line, and its I/J would be huge
        // and ill-conditioned: a line is within the output resolution.
        add(toolpath::Feed{a->to, a->feedMmPerMin}, k);
      } else {
        int n = 1;
        if (d.arcs == ArcFormat::kR) n = static_cast<int>(std::ceil(sweep / (kPi / 2) - 1e-9));
        if (a->turns > 1 && !d.multiTurnArcs) n = std::max(n, static_cast<int>(std::min(1e6, std::ceil(sweep / kPi - 1e-9))));
        if (n <= 1) {
          add(*a, k);
        } else {
          for (toolpath::Arc& p : SplitArc(cur, *a, n)) add(p, k);
        }
      }
    } else {
      add(m, k);
    }
    cur = toolpath::EndOf(m, cur);
  }
  return out;
}

namespace {

class Writer {
 public:
  Writer(const Dialect& d, const PostOptions& o, Program& p) : d_(d), o_(o), p_(p) {}

  // A comment in the dialect's style; parentheses inside become brackets, and a text too long
  // for the controller's line buffer is shortened (comments carry no motion).
  std::string Comment(std::string text) const {
    for (char& c : text) {
      if (c == '(') c = '[';
      if (c == ')') c = ']';
      if (c == '\n' || c == '\r' || c == ';') c = ' ';
      if (d_.upperCaseComments && c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
    }
    const size_t room = static_cast<size_t>(d_.maxLineLength) - (d_.lineNumbers ? 8 : 0) - 3;
    if (text.size() > room) text = text.substr(0, room - 3) + "...";
    return d_.comments == CommentStyle::kParens ? "(" + text + ")" : "; " + text;
  }

  Status Emit(std::string line, int32_t move, bool numbered = true) {
    if (d_.lineNumbers && numbered) {
      // Built by appending: GCC 12 warns falsely (-Wrestrict, PR105329) on "N" + ... + line.
      std::string n = "N";
      n += std::to_string(lineNo_);
      n += ' ';
      n += line;
      line = std::move(n);
      lineNo_ += d_.lineNumberStep;
      if (lineNo_ > d_.lineNumberMax) lineNo_ = d_.lineNumberStart;
    }
    if (static_cast<int>(line.size()) > d_.maxLineLength)
      return {ErrorCode::kUnsupported, "line of " + std::to_string(line.size()) + " characters exceeds the " +
                                           d_.name + " limit of " + std::to_string(d_.maxLineLength) + ": " +
                                           line.substr(0, 40) + "..."};
    p_.lines.push_back(std::move(line));
    p_.moveOfLine.push_back(move);
    return {};
  }

  // A length in the output units, or an error naming the move: NaN, inf or beyond ±1e12 never
  // reach a controller.
  Status Length(double mm, int32_t move, const char* word, std::string& out) const {
    return Fixed(o_.inch ? mm / gbuf::kMmPerInch : mm, o_.inch ? d_.decimalsInch : d_.decimalsMm,
                 d_.forceDecimalPoint, move, word, out);
  }

  Status Fixed(double v, int decimals, bool point, int32_t move, const char* word, std::string& out) const {
    if (!gbuf::FormatFixed(v, gbuf::FixedFormat{decimals, true, true}, out))
      return {ErrorCode::kNonFinite,
              "move " + std::to_string(move) + ": " + word + " value " + std::to_string(v) + " cannot be written"};
    if (point && out.find('.') == std::string::npos) out += '.';
    return {};
  }

  // Value the controller will hold after reading `s` (output units converted back to mm).
  double Held(const std::string& s) const {
    double v = 0;
    std::from_chars(s.data(), s.data() + s.size(), v);
    return o_.inch ? v * gbuf::kMmPerInch : v;
  }

  Status Feed(double f, int32_t move, std::string& line) {
    if (!(f > 0))
      return {ErrorCode::kInvalidArgument, "move " + std::to_string(move) + " feeds at " + std::to_string(f) +
                                               " mm/min; a feed must be > 0"};
    std::string s;
    GBUF_RETURN_IF_ERROR(Fixed(o_.inch ? f / gbuf::kMmPerInch : f, d_.decimalsFeed, d_.forceDecimalPoint, move, "F", s));
    if (Held(s) == 0)
      return {ErrorCode::kInvalidArgument, "move " + std::to_string(move) + " feeds at " + std::to_string(f) +
                                               " mm/min, below what " + d_.name + " can write (F0)"};
    if (feed_ != s) {
      line += " F" + s;
      feed_ = s;
    }
    return {};
  }

  std::string Motion(const std::string& g) {
    if (motion_ == g) return "";
    motion_ = g;
    return g;
  }

  // Leaves a canned cycle before any other motion.
  Status EndCycle(int32_t move) {
    if (motion_.rfind("G8", 0) != 0) return {};
    motion_.clear();
    drillKey_.clear();
    return Emit("G80", move);
  }

  // The axis words of a straight move: commanded axes whose value changed or is not known yet.
  // An axis not commanded must not move.
  Status StraightAxes(const Point3& to, uint8_t mask, int32_t move, std::string& words) {
    const double v[3] = {to.x, to.y, to.z};
    const char* names[3] = {"X", "Y", "Z"};
    for (int k = 0; k < 3; ++k) {
      std::string s;
      GBUF_RETURN_IF_ERROR(Length(v[k], move, names[k], s));
      if (!(mask & (1 << k))) {
        if (axis_[k] && *axis_[k] != s)
          return {ErrorCode::kInvalidArgument, "move " + std::to_string(move) + " changes " + names[k] +
                                                   " without commanding it"};
        continue;
      }
      if (!axis_[k] || *axis_[k] != s) {
        words += std::string(" ") + names[k] + s;
        axis_[k] = s;
      }
    }
    return {};
  }

  Status Straight(const Point3& to, uint8_t mask, bool rapid, double feed, int32_t move) {
    std::string words;
    GBUF_RETURN_IF_ERROR(StraightAxes(to, mask, move, words));
    if (words.empty()) return {};  // nothing moves after rounding
    GBUF_RETURN_IF_ERROR(EndCycle(move));
    std::string line = Motion(rapid ? "G0" : "G1") + words;
    if (!rapid) GBUF_RETURN_IF_ERROR(Feed(feed, move, line));
    return Emit(Trim(line), move);
  }

  Status ArcMove(const toolpath::Arc& a, double sweep, int32_t move) {
    for (const auto& ax : axis_)
      if (!ax) return {ErrorCode::kInvalidArgument, "move " + std::to_string(move) + " is an arc from a position not known yet"};
    GBUF_RETURN_IF_ERROR(EndCycle(move));
    std::string line;
    const char* plane = a.plane == toolpath::Plane::kXY ? "G17" : a.plane == toolpath::Plane::kXZ ? "G18" : "G19";
    if (plane_ != plane) {
      line += plane;
      plane_ = plane;
    }
    const std::string g = Motion(a.clockwise ? "G2" : "G3");
    if (!g.empty()) line += (line.empty() ? "" : " ") + g;
    // The start as the controller holds it (rounded), so the centre it computes is within one
    // output unit of ours.
    const Point3 start{Held(*axis_[0]), Held(*axis_[1]), Held(*axis_[2])};
    const double v[3] = {a.to.x, a.to.y, a.to.z};
    const char* names[3] = {"X", "Y", "Z"};
    const int axisOf = a.plane == toolpath::Plane::kXY ? 2 : a.plane == toolpath::Plane::kXZ ? 1 : 0;
    for (int k = 0; k < 3; ++k) {
      std::string s;
      GBUF_RETURN_IF_ERROR(Length(v[k], move, names[k], s));
      // Both in-plane end coordinates always (grbl refuses an arc without axis words; a full
      // circle has none that change); the helix axis when it changes.
      if (k != axisOf || *axis_[k] != s) line += std::string(" ") + names[k] + s;
      axis_[k] = s;
    }
    if (d_.arcs == ArcFormat::kR && sweep >= d_.minRSweepDeg * kPi / 180) {
      const toolpath::PlaneCoords s = toolpath::ToPlane(start, a.plane), c = toolpath::ToPlane(a.center, a.plane);
      std::string r;
      GBUF_RETURN_IF_ERROR(Length(std::hypot(s.u - c.u, s.v - c.v), move, "R", r));
      line += " R" + r;
    } else {
      const double off[3] = {a.center.x - start.x, a.center.y - start.y, a.center.z - start.z};
      const char* ijk[3] = {"I", "J", "K"};
      for (int k = 0; k < 3; ++k) {
        if (k == axisOf) continue;
        std::string s;
        GBUF_RETURN_IF_ERROR(Length(off[k], move, ijk[k], s));
        line += std::string(" ") + ijk[k] + s;
      }
    }
    if (a.turns > 1) line += " P" + std::to_string(a.turns);
    GBUF_RETURN_IF_ERROR(Feed(a.feedMmPerMin, move, line));
    return Emit(Trim(line), move);
  }

  Status DrillMove(const toolpath::Drill& dr, const Point3& end, int32_t move) {
    std::string x, y, z, r, q, p;
    GBUF_RETURN_IF_ERROR(Length(dr.x, move, "X", x));
    GBUF_RETURN_IF_ERROR(Length(dr.y, move, "Y", y));
    GBUF_RETURN_IF_ERROR(Length(dr.bottomZ, move, "Z", z));
    GBUF_RETURN_IF_ERROR(Length(dr.retractZ, move, "R", r));
    const char* g = dr.cycle == toolpath::DrillCycle::kDrill ? "G81" : dr.cycle == toolpath::DrillCycle::kDwell ? "G82" : "G83";
    std::string key = std::string(g) + z + r + (dr.returnToInitial ? "98" : "99");
    if (dr.cycle == toolpath::DrillCycle::kPeck) {
      if (!(dr.peckMm > 0))
        return {ErrorCode::kInvalidArgument, "move " + std::to_string(move) + ": a peck cycle needs a peck > 0 mm"};
      GBUF_RETURN_IF_ERROR(Length(dr.peckMm, move, "Q", q));
      key += "Q" + q;
    }
    if (dr.cycle == toolpath::DrillCycle::kDwell) {
      GBUF_RETURN_IF_ERROR(DwellValue(dr.dwellS, move, p));
      key += "P" + p;
    }
    std::string line;
    // A series continues while the cycle's words stay the same and the hole belongs to the same
    // initial level; anything else ends it (G80) and starts a new one from where the tool is.
    const double held = Held(*axis_[2]);
    const bool same = key == drillKey_ && motion_ == g && (std::isnan(dr.initialZ) || dr.initialZ == seriesIl_);
    if (same) {
      // A repeat needs an axis word (F alone drills nothing): X at least, even when unchanged.
      std::string axes;
      if (*axis_[0] != x) axes += " X" + x;
      if (*axis_[1] != y) axes += " Y" + y;
      if (axes.empty()) axes = " X" + x;
      line += axes;
      GBUF_RETURN_IF_ERROR(Feed(dr.feedMmPerMin, move, line));
    } else {
      GBUF_RETURN_IF_ERROR(EndCycle(move));
      seriesIl_ = held;
      if (plane_ != "G17") {  // canned cycles drill along Z only in G17
        line += " G17";
        plane_ = "G17";
      }
      const std::string ret = dr.returnToInitial ? "G98" : "G99";
      if (retract_ != ret) {
        line += " " + ret;
        retract_ = ret;
      }
      motion_ = g;
      line += std::string(" ") + g + " X" + x + " Y" + y + " Z" + z + " R" + r;
      if (!q.empty()) line += " Q" + q;
      if (!p.empty()) line += " P" + p;
      feed_.clear();  // F is part of the cycle's definition: always written
      GBUF_RETURN_IF_ERROR(Feed(dr.feedMmPerMin, move, line));
      drillKey_ = key;
    }
    GBUF_RETURN_IF_ERROR(Length(end.x, move, "X", x));
    GBUF_RETURN_IF_ERROR(Length(end.y, move, "Y", y));
    GBUF_RETURN_IF_ERROR(Length(end.z, move, "Z", z));
    axis_[0] = x;
    axis_[1] = y;
    axis_[2] = z;
    return Emit(Trim(line), move);
  }

  // A dwell's value in the dialect's word and unit (Fanuc: whole milliseconds, no point).
  Status DwellValue(double seconds, int32_t move, std::string& out) const {
    if (!(seconds >= 0)) return {ErrorCode::kInvalidArgument, "move " + std::to_string(move) + ": negative dwell"};
    if (d_.dwell == DwellWord::kPMillis) return Fixed(std::round(seconds * 1000), 0, false, move, "P", out);
    // Haas reads a P without a decimal point as milliseconds: always write the point there.
    return Fixed(seconds, d_.decimalsSeconds, d_.dwell == DwellWord::kPPointSeconds, move, "P", out);
  }

  Status Dwell(double seconds, int32_t move) {
    GBUF_RETURN_IF_ERROR(EndCycle(move));
    std::string v;
    GBUF_RETURN_IF_ERROR(DwellValue(seconds, move, v));
    return Emit(std::string("G4 ") + (d_.dwell == DwellWord::kSSeconds ? "S" : "P") + v, move);
  }

  static std::string Trim(std::string s) {
    while (!s.empty() && s.front() == ' ') s.erase(s.begin());
    return s;
  }

  const Dialect& d_;
  const PostOptions& o_;
  Program& p_;
  int lineNo_ = 10;
  std::optional<std::string> axis_[3];
  std::string feed_, motion_, plane_ = "G17", retract_, drillKey_;  // retract mode: always said once
  double seriesIl_ = 0;  // initial level of the canned-cycle series in progress
  int tool_ = -1;        // the tool in the spindle (−1: not known)
};

}  // namespace

gbuf::Expected<Program> WriteProgram(const toolpath::Toolpath& tp, const Dialect& dialect, const PostOptions& opt) {
  if (!(opt.workOffset >= 0 && opt.workOffset <= 6))
    return Status(ErrorCode::kInvalidArgument, "work offset " + std::to_string(opt.workOffset) + " is not G54..G59");
  if (opt.workOffset > 1 && !dialect.workOffsets)
    return Status(ErrorCode::kUnsupported, dialect.name + " has no work offsets (G55..G59) in its default build; use G54");
  const bool shift = opt.originMm.x != 0 || opt.originMm.y != 0 || opt.originMm.z != 0;
  // `src`: the path in program coordinates (its operations stay `tp`'s: moves keep their index).
  const toolpath::Toolpath shiftedPath = shift ? tp.Translated({-opt.originMm.x, -opt.originMm.y, -opt.originMm.z}) : toolpath::Toolpath();
  const toolpath::Toolpath& src = shift ? shiftedPath : tp;
  if (opt.machine)
    if (Status s = CheckMachine(src, *opt.machine, opt.workOffset); !s.ok())
      return std::move(s).SetOperation(s.move() >= 0 ? tp.operation(static_cast<size_t>(s.move())) : -1);
  if (opt.inch && !dialect.inch)
    return Status(ErrorCode::kUnsupported, dialect.name + " does not take G20 (inch) in its default build; post in mm");
  const Dialect d = Effective(dialect, opt.machine);
  const PostedPath posted = PrepareForDialect(src, dialect, opt);
  if (!posted.tooLarge.empty()) return Status(ErrorCode::kTooLarge, posted.tooLarge);
  Program prog;
  Writer w(d, opt, prog);
  w.lineNo_ = d.lineNumberStart;
  if (d.percentMarkers) GBUF_RETURN_IF_ERROR(w.Emit("%", -1, false));
  if (!d.programNumber.empty()) GBUF_RETURN_IF_ERROR(w.Emit(d.programNumber, -1, false));
  for (const auto& c : opt.headerComments) GBUF_RETURN_IF_ERROR(w.Emit(w.Comment(c), -1));
  const std::string offsetName = opt.workOffset > 0 ? "G" + std::to_string(53 + opt.workOffset) : "";
  if (opt.summary) {
    // The tools in order of first use, the cycle time and the work offset: what the operator
    // sets up before pressing start.
    std::vector<int> seen;
    for (const toolpath::Move& m : src.moves())
      if (auto* t = std::get_if<toolpath::ToolChange>(&m); t && std::find(seen.begin(), seen.end(), t->number) == seen.end()) {
        seen.push_back(t->number);
        GBUF_RETURN_IF_ERROR(w.Emit(w.Comment("T" + std::to_string(t->number) + (t->description.empty() ? "" : ": " + t->description)), -1));
      }
    const double rapid = opt.machine ? opt.machine->rapidMmPerMin : 5000.0;
    const double secs = opt.cycleTimeS >= 0 ? opt.cycleTimeS : src.Stats(rapid).naiveTimeS;
    const int total = static_cast<int>(std::lround(secs));
    GBUF_RETURN_IF_ERROR(w.Emit(w.Comment("cycle time " + std::to_string(total / 3600) + ":" + (total / 60 % 60 < 10 ? "0" : "") +
                                          std::to_string(total / 60 % 60) + ":" + (total % 60 < 10 ? "0" : "") +
                                          std::to_string(total % 60) + (opt.cycleTimeS >= 0 ? " planned" : " at programmed feeds")), -1));
    if (!offsetName.empty()) GBUF_RETURN_IF_ERROR(w.Emit(w.Comment("work offset " + offsetName), -1));
  }
  for (std::string l : d.preamble) {
    if (opt.inch) {
      const size_t at = l.find("G21");
      if (at != std::string::npos) l.replace(at, 3, "G20");
    }
    GBUF_RETURN_IF_ERROR(w.Emit(l, -1));
  }
  if (d.blendTolMm > 0) {
    // In the program's units: 0.002 mm is P0.00008 in G20, never P0.002 (25 times looser).
    std::string p;
    GBUF_RETURN_IF_ERROR(w.Length(d.blendTolMm, -1, "P", p));
    GBUF_RETURN_IF_ERROR(w.Emit("G64 P" + p, -1));
  }
  if (!offsetName.empty()) {
    if (d.workOffsets) {
      GBUF_RETURN_IF_ERROR(w.Emit(offsetName, -1));
    } else {
      GBUF_RETURN_IF_ERROR(w.Emit(w.Comment("work offset G54: the controller's only coordinate system"), -1));
    }
  }
  const toolpath::Toolpath& path = posted.path;
  prog.said.path = toolpath::Toolpath(path.start());
  Point3 cur = path.start();
  for (size_t k = 0; k < path.moves().size(); ++k) {
    const toolpath::Move& m = path.moves()[k];
    const int32_t mi = posted.origin[k];
    const size_t linesBefore = prog.lines.size();
    if (auto* r = std::get_if<toolpath::Rapid>(&m)) {
      RETURN_FOR_MOVE(mi, w.Straight(r->to, r->axes, true, 0, mi));
    } else if (auto* f = std::get_if<toolpath::Feed>(&m)) {
      RETURN_FOR_MOVE(mi, w.Straight(f->to, f->axes, false, f->feedMmPerMin, mi));
    } else if (auto* a = std::get_if<toolpath::Arc>(&m)) {
      RETURN_FOR_MOVE(mi, w.ArcMove(*a, toolpath::ArcSweep(cur, *a), mi));
    } else if (auto* dr = std::get_if<toolpath::Drill>(&m)) {
      for (int ax = 0; ax < 3; ++ax)
        if (!w.axis_[ax]) return Status(ErrorCode::kInvalidArgument, "move " + std::to_string(mi) + " is a drilling cycle from a position not known yet").SetMove(mi).SetOperation(tp.operation(static_cast<size_t>(mi)));
      RETURN_FOR_MOVE(mi, w.DrillMove(*dr, toolpath::EndOf(m, cur), mi));
    } else if (auto* dw = std::get_if<toolpath::Dwell>(&m)) {
      RETURN_FOR_MOVE(mi, w.Dwell(dw->seconds, mi));
    } else if (auto* sp = std::get_if<toolpath::Spindle>(&m)) {
      if (sp->dir == toolpath::SpindleDir::kOff) {
        RETURN_FOR_MOVE(mi, w.Emit("M5", mi));
      } else {
        std::string s;
        RETURN_FOR_MOVE(mi, w.Fixed(sp->rpm, d.decimalsRpm, false, mi, "S", s));
        RETURN_FOR_MOVE(mi, w.Emit("S" + s + (sp->dir == toolpath::SpindleDir::kCw ? " M3" : " M4"), mi));
      }
    } else if (auto* c = std::get_if<toolpath::Coolant>(&m)) {
      const char* code = c->mode == toolpath::CoolantMode::kOff ? "M9"
                         : c->mode == toolpath::CoolantMode::kMist && d.mistCoolant ? "M7"
                                                                              : "M8";
      RETURN_FOR_MOVE(mi, w.Emit(code, mi));
    } else if (auto* st = std::get_if<toolpath::Stop>(&m)) {
      RETURN_FOR_MOVE(mi, w.EndCycle(mi));
      const std::string code = st->optional ? "M1" : "M0";
      if (d.marlinWords) {
        RETURN_FOR_MOVE(mi, w.Emit(st->message.empty() ? code : code + " " + st->message, mi));
      } else {
        if (!st->message.empty()) RETURN_FOR_MOVE(mi, w.Emit(w.Comment(st->message), mi));
        RETURN_FOR_MOVE(mi, w.Emit(code, mi));
      }
    } else if (auto* t = std::get_if<toolpath::ToolChange>(&m); t && t->number == w.tool_) {
      // The tool in the spindle already: no change (and every axis stays known).
    } else if (auto* t = std::get_if<toolpath::ToolChange>(&m)) {
      w.tool_ = t->number;
      RETURN_FOR_MOVE(mi, w.EndCycle(mi));
      const std::string n = std::to_string(t->number);
      const std::string desc = t->description.empty() ? "" : " " + t->description;
      switch (d.toolChange) {
        case ToolChangeStyle::kM6WithG43:
          if (!desc.empty()) RETURN_FOR_MOVE(mi, w.Emit(w.Comment("tool " + n + ":" + desc), mi));
          RETURN_FOR_MOVE(mi, w.Emit("T" + n + " M6", mi));
          RETURN_FOR_MOVE(mi, w.Emit("G43 H" + n, mi));
          break;
        case ToolChangeStyle::kCommentPause:
          // grbl has no M6: stop the spindle and wait for the operator, who changes the tool and
          // zeroes Z before resuming.
          RETURN_FOR_MOVE(mi, w.Emit(w.Comment("change to tool " + n + desc + ", zero Z, then resume"), mi));
          RETURN_FOR_MOVE(mi, w.Emit("M5", mi));
          RETURN_FOR_MOVE(mi, w.Emit("M0", mi));
          break;
        case ToolChangeStyle::kPause:
          RETURN_FOR_MOVE(mi, w.Emit("M5", mi));
          RETURN_FOR_MOVE(mi, w.Emit("M0 Change to tool " + n + desc + ", zero Z, then resume", mi));
          break;
      }
      // A new tool sits at another height (and a hand change re-zeroes Z): no axis is known, so
      // the next move writes every axis it commands instead of trusting the old position.
      for (auto& ax : w.axis_) ax.reset();
    } else if (auto* cm = std::get_if<toolpath::Comment>(&m)) {
      RETURN_FOR_MOVE(mi, w.Emit(w.Comment(cm->text), mi));
    }
    if (prog.lines.size() > linesBefore) {
      prog.said.path.Add(m, path.line(k));
      prog.said.origin.push_back(mi);
    }
    cur = toolpath::EndOf(m, cur);
  }
  GBUF_RETURN_IF_ERROR(w.EndCycle(-1));
  if (opt.park)
    for (const std::string& l : d.park) GBUF_RETURN_IF_ERROR(w.Emit(l, -1));
  GBUF_RETURN_IF_ERROR(w.Emit(d.programEnd, -1));
  if (d.percentMarkers) GBUF_RETURN_IF_ERROR(w.Emit("%", -1, false));
  prog.operations = tp.operations();
  prog.operationOfLine.reserve(prog.moveOfLine.size());
  for (int32_t mv : prog.moveOfLine) prog.operationOfLine.push_back(mv < 0 ? -1 : tp.operation(static_cast<size_t>(mv)));
  return prog;
}

}  // namespace postproc

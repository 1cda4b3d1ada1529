#include "postproc/gcode_writer.h"

#include <optional>

#include "gbuf/base/number_format.h"

namespace postproc {

using cam::Point3;
using gbuf::ErrorCode;
using gbuf::Status;

std::string Program::Text() const {
  std::string s;
  size_t n = 0;
  for (const auto& l : lines) n += l.size() + 1;
  s.reserve(n);
  for (const auto& l : lines) {
    s += l;
    s += '\n';
  }
  return s;
}

namespace {

class Writer {
 public:
  Writer(const Dialect& d, Program& p) : d_(d), p_(p) {}

  // A comment in the dialect's style; nested parentheses become brackets, and a text too long
  // for the controller's line buffer is shortened (comments carry no motion).
  std::string Comment(std::string text) const {
    for (char& c : text) {
      if (c == '(') c = '[';
      if (c == ')') c = ']';
      if (c == '\n' || c == '\r') c = ' ';
    }
    const size_t room = static_cast<size_t>(d_.maxLineLength) - (d_.lineNumbers ? 8 : 0) - 3;
    if (text.size() > room) text = text.substr(0, room - 3) + "...";
    return d_.comments == CommentStyle::kParens ? "(" + text + ")" : "; " + text;
  }

  Status Emit(std::string line, int32_t move) {
    if (d_.lineNumbers) {
      // Built by appending: GCC 12 warns falsely (-Wrestrict, PR105329) on "N" + ... + line.
      std::string numbered = "N";
      numbered += std::to_string(lineNo_);
      numbered += ' ';
      numbered += line;
      line = std::move(numbered);
      lineNo_ += d_.lineNumberStep;
    }
    if (static_cast<int>(line.size()) > d_.maxLineLength)
      return {ErrorCode::kUnsupported,
              "line of " + std::to_string(line.size()) + " characters exceeds the " + d_.name +
                  " limit of " + std::to_string(d_.maxLineLength) + ": " + line.substr(0, 40) + "..."};
    p_.lines.push_back(std::move(line));
    p_.moveOfLine.push_back(move);
    return {};
  }

  // Formats a number or fails naming the move: NaN, inf or beyond ±1e12 never reach a controller.
  Status Num(double v, int decimals, int32_t move, const char* word, std::string& out) const {
    if (!gbuf::FormatFixed(v, gbuf::FixedFormat{decimals, true, true}, out))
      return {ErrorCode::kNonFinite, std::string("move ") + std::to_string(move) + ": " + word +
                                         " value " + std::to_string(v) + " cannot be written"};
    return {};
  }

  // Appends the axis words that changed since the last motion; returns whether any did.
  Status Axes(const Point3& to, int32_t move, std::string& line, bool& changed) {
    const double v[3] = {to.x, to.y, to.z};
    const char* names[3] = {"X", "Y", "Z"};
    changed = false;
    for (int k = 0; k < 3; ++k) {
      std::string s;
      GBUF_RETURN_IF_ERROR(Num(v[k], d_.decimalsMm, move, names[k], s));
      if (!axis_[k] || *axis_[k] != s) {
        line += std::string(" ") + names[k] + s;
        axis_[k] = s;
        changed = true;
      }
    }
    return {};
  }

  Status Feed(double f, int32_t move, std::string& line) {
    if (!(f > 0))
      return {ErrorCode::kInvalidArgument,
              "move " + std::to_string(move) + " is a feed move with feed " + std::to_string(f) +
                  " mm/min; a feed must be > 0"};
    std::string s;
    GBUF_RETURN_IF_ERROR(Num(f, d_.decimalsFeed, move, "F", s));
    if (feed_ != s) {
      line += " F" + s;
      feed_ = s;
    }
    return {};
  }

  std::string Motion(const char* g) {
    if (motion_ == g) return "";
    motion_ = g;
    return g;
  }

  Status Rapid(const cam::Rapid& r, int32_t move) {
    if (!axis_[2]) {
      // First motion of the program: the position is unknown, so go up (or down) to the
      // requested height first and only then across, as a careful operator would.
      std::string z;
      GBUF_RETURN_IF_ERROR(Num(r.to.z, d_.decimalsMm, move, "Z", z));
      GBUF_RETURN_IF_ERROR(Emit(Motion("G0") + " Z" + z, move));
      axis_[2] = z;
    }
    std::string axes;
    bool changed = false;
    GBUF_RETURN_IF_ERROR(Axes(r.to, move, axes, changed));
    if (!changed) return {};  // nothing moves after rounding
    return Emit(Trim(Motion("G0") + axes), move);
  }

  Status Linear(const cam::Feed& f, int32_t move) {
    if (!axis_[0])
      return {ErrorCode::kInvalidArgument,
              "move " + std::to_string(move) + " is a feed move before any rapid: the start "
              "position would be unknown"};
    std::string axes;
    bool changed = false;
    GBUF_RETURN_IF_ERROR(Axes(f.to, move, axes, changed));
    if (!changed) return {};  // nothing moves after rounding
    std::string line = Motion("G1") + axes;
    GBUF_RETURN_IF_ERROR(Feed(f.feedMmPerMin, move, line));
    return Emit(Trim(line), move);
  }

  Status ArcMove(const cam::Arc& a, const Point3& from, int32_t move) {
    if (!axis_[0])
      return {ErrorCode::kInvalidArgument,
              "move " + std::to_string(move) + " is an arc before any rapid"};
    std::string line;
    const char* plane = a.plane == cam::Plane::kXY ? "G17" : a.plane == cam::Plane::kXZ ? "G18" : "G19";
    if (plane_ != plane) {
      line += plane;
      plane_ = plane;
    }
    const std::string g = Motion(a.clockwise ? "G2" : "G3");
    line += (line.empty() || g.empty() ? "" : " ") + g;
    bool changed = false;
    GBUF_RETURN_IF_ERROR(Axes(a.to, move, line, changed));
    // Centre offsets from the start (incremental, G91.1: the default of both controllers).
    const double off[3] = {a.center.x - from.x, a.center.y - from.y, a.center.z - from.z};
    const char* names[3] = {"I", "J", "K"};
    for (int k = 0; k < 3; ++k) {
      const bool used = (a.plane == cam::Plane::kXY && k != 2) || (a.plane == cam::Plane::kXZ && k != 1) ||
                        (a.plane == cam::Plane::kYZ && k != 0);
      if (!used) continue;
      std::string s;
      GBUF_RETURN_IF_ERROR(Num(off[k], d_.decimalsMm, move, names[k], s));
      line += std::string(" ") + names[k] + s;
    }
    if (a.turns > 1) line += " P" + std::to_string(a.turns);
    GBUF_RETURN_IF_ERROR(Feed(a.feedMmPerMin, move, line));
    return Emit(Trim(line), move);
  }

  static std::string Trim(std::string s) {
    while (!s.empty() && s.front() == ' ') s.erase(s.begin());
    return s;
  }

  const Dialect& d_;
  Program& p_;
  int lineNo_ = 10;
  std::optional<std::string> axis_[3];
  std::string feed_, motion_, plane_ = "G17";
};

}  // namespace

gbuf::Expected<Program> WriteProgram(const cam::Toolpath& tp, const Dialect& d,
                                     const PostOptions& opt) {
  Program prog;
  Writer w(d, prog);
  if (d.percentMarkers) GBUF_RETURN_IF_ERROR(w.Emit("%", -1));
  for (const auto& c : opt.headerComments) GBUF_RETURN_IF_ERROR(w.Emit(w.Comment(c), -1));
  for (const auto& l : d.preamble) GBUF_RETURN_IF_ERROR(w.Emit(l, -1));
  Point3 cur = tp.start();
  for (size_t k = 0; k < tp.moves().size(); ++k) {
    const cam::Move& m = tp.moves()[k];
    const int32_t mi = static_cast<int32_t>(k);
    if (auto* r = std::get_if<cam::Rapid>(&m)) {
      GBUF_RETURN_IF_ERROR(w.Rapid(*r, mi));
    } else if (auto* f = std::get_if<cam::Feed>(&m)) {
      GBUF_RETURN_IF_ERROR(w.Linear(*f, mi));
    } else if (auto* a = std::get_if<cam::Arc>(&m)) {
      GBUF_RETURN_IF_ERROR(w.ArcMove(*a, cur, mi));
    } else if (auto* dw = std::get_if<cam::Dwell>(&m)) {
      std::string s;
      GBUF_RETURN_IF_ERROR(w.Num(dw->seconds, d.decimalsSeconds, mi, "P", s));
      GBUF_RETURN_IF_ERROR(w.Emit("G4 P" + s, mi));
    } else if (auto* sp = std::get_if<cam::Spindle>(&m)) {
      if (sp->dir == cam::SpindleDir::kOff) {
        GBUF_RETURN_IF_ERROR(w.Emit("M5", mi));
      } else {
        std::string s;
        GBUF_RETURN_IF_ERROR(w.Num(sp->rpm, d.decimalsRpm, mi, "S", s));
        GBUF_RETURN_IF_ERROR(w.Emit("S" + s + (sp->dir == cam::SpindleDir::kCw ? " M3" : " M4"), mi));
      }
    } else if (auto* c = std::get_if<cam::Coolant>(&m)) {
      GBUF_RETURN_IF_ERROR(w.Emit(c->mode == cam::CoolantMode::kOff    ? "M9"
                                  : c->mode == cam::CoolantMode::kMist ? "M7"
                                                                       : "M8",
                                  mi));
    } else if (auto* t = std::get_if<cam::ToolChange>(&m)) {
      const std::string n = std::to_string(t->number);
      const std::string desc = t->description.empty() ? "" : " " + t->description;
      if (d.toolChange == ToolChangeStyle::kM6WithG43) {
        if (!desc.empty()) GBUF_RETURN_IF_ERROR(w.Emit(w.Comment("tool " + n + ":" + desc), mi));
        GBUF_RETURN_IF_ERROR(w.Emit("T" + n + " M6", mi));
        GBUF_RETURN_IF_ERROR(w.Emit("G43 H" + n, mi));
      } else {
        GBUF_RETURN_IF_ERROR(w.Emit(w.Comment("tool " + n + desc + " - change tools by hand, then zero Z"), mi));
      }
    } else if (auto* cm = std::get_if<cam::Comment>(&m)) {
      GBUF_RETURN_IF_ERROR(w.Emit(w.Comment(cm->text), mi));
    }
    cur = cam::EndOf(m, cur);
  }
  GBUF_RETURN_IF_ERROR(w.Emit(d.programEnd, -1));
  if (d.percentMarkers) GBUF_RETURN_IF_ERROR(w.Emit("%", -1));
  return prog;
}

}  // namespace postproc

#include "postproc/resume.h"

#include <algorithm>
#include <cmath>

#include "gbuf/base/number_format.h"
#include "gbuf/base/units.h"

namespace postproc {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

std::vector<std::string_view> SplitLines(std::string_view text) {
  std::vector<std::string_view> out;
  size_t at = 0;
  while (at <= text.size()) {
    const size_t nl = text.find('\n', at);
    std::string_view l = text.substr(at, nl == std::string_view::npos ? std::string_view::npos : nl - at);
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    out.push_back(l);
    if (nl == std::string_view::npos) break;
    at = nl + 1;
  }
  if (!out.empty() && out.back().empty() && !text.empty() && text.back() == '\n') out.pop_back();
  return out;
}

// What words a line has, outside comments: whether it names a motion-group G code and whether it
// has axis words. Enough to tell "X10 Y5" (continues the modal motion) from "G1 X10 Y5".
struct LineWords {
  bool motionWord = false;
  bool axisWord = false;
};
LineWords Scan(std::string_view line) {
  LineWords w;
  bool paren = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (paren) {
      paren = c != ')';
      continue;
    }
    if (c == '(') {
      paren = true;
      continue;
    }
    if (c == ';') break;
    const char L = (c >= 'a' && c <= 'z') ? static_cast<char>(c - 32) : c;
    if (L == 'X' || L == 'Y' || L == 'Z') w.axisWord = true;
    if (L == 'G') {
      size_t j = i + 1;
      while (j < line.size() && line[j] == ' ') ++j;
      std::string num;
      while (j < line.size() && ((line[j] >= '0' && line[j] <= '9') || line[j] == '.')) num += line[j++];
      const double v = num.empty() ? -1 : std::atof(num.c_str());
      if (v == 0 || v == 1 || v == 2 || v == 3 || v == 80 || v == 81 || v == 82 || v == 83) w.motionWord = true;
    }
  }
  return w;
}

class Words {
 public:
  Words(const Dialect& d, bool inch) : d_(d), inch_(inch) {}

  std::string Len(double mm) const {
    std::string s = gbuf::FormatFixed(inch_ ? mm / gbuf::kMmPerInch : mm, inch_ ? d_.decimalsInch : d_.decimalsMm);
    if (d_.forceDecimalPoint && s.find('.') == std::string::npos) s += '.';
    return s;
  }
  std::string Feed(double mmPerMin) const {
    std::string s = gbuf::FormatFixed(inch_ ? mmPerMin / gbuf::kMmPerInch : mmPerMin, d_.decimalsFeed);
    if (d_.forceDecimalPoint && s.find('.') == std::string::npos) s += '.';
    return s;
  }
  std::string Rpm(double rpm) const { return gbuf::FormatFixed(rpm, d_.decimalsRpm); }
  std::string Comment(std::string text) const {
    for (char& c : text)
      if (c == '(' || c == ')' || c == ';') c = ' ';
    if (d_.upperCaseComments)
      for (char& c : text)
        if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 32);
    return d_.comments == CommentStyle::kParens ? "(" + text + ")" : "; " + text;
  }
  std::string Dwell(double s) const {
    switch (d_.dwell) {
      case DwellWord::kPMillis: return "G4 P" + gbuf::FormatFixed(std::round(s * 1000), 0);
      case DwellWord::kPPointSeconds: {
        std::string v = gbuf::FormatFixed(s, d_.decimalsSeconds);
        if (v.find('.') == std::string::npos) v += '.';
        return "G4 P" + v;
      }
      case DwellWord::kSSeconds: return "G4 S" + gbuf::FormatFixed(s, d_.decimalsSeconds);
      case DwellWord::kPSeconds: break;
    }
    return "G4 P" + gbuf::FormatFixed(s, d_.decimalsSeconds);
  }

 private:
  const Dialect& d_;
  bool inch_;
};

// The reader's state before line `line` (1-based): lines 1 .. line−1 read.
gbuf::Expected<ModalState> StateBefore(const std::vector<std::string_view>& lines, const std::string& name, int line,
                                       const ReaderOptions& ro) {
  LineReader r(name, ro);
  std::vector<toolpath::Move> moves;
  for (int l = 1; l < line; ++l) {
    if (r.ended())
      return Status(ErrorCode::kInvalidArgument,
                    "the program ends (M2/M30) before line " + std::to_string(line) + ": nothing to resume",
                    gbuf::SourceLoc{name, l - 1, 0});
    GBUF_RETURN_IF_ERROR(r.Read(lines[static_cast<size_t>(l) - 1], l, moves));
  }
  if (r.ended())
    return Status(ErrorCode::kInvalidArgument, "the program ends (M2/M30) before line " + std::to_string(line),
                  gbuf::SourceLoc{name, line - 1, 0});
  return r.State();
}

}  // namespace

gbuf::Expected<ResumePlan> PlanResume(std::string_view text, const std::string& name, int fromLine,
                                      const ResumeOptions& opt) {
  const std::vector<std::string_view> lines = SplitLines(text);
  const int n = static_cast<int>(lines.size());
  if (fromLine < 1 || fromLine > n)
    return Status(ErrorCode::kInvalidArgument, "--from-line " + std::to_string(fromLine) + " is outside the program's " +
                                                   std::to_string(n) + " lines",
                  gbuf::SourceLoc{name, 0, 0});
  const Dialect* d = opt.dialect ? opt.dialect : opt.reader.dialect ? opt.reader.dialect : FindDialect("linuxcnc");
  ResumePlan plan;
  plan.line = fromLine;
  auto st = StateBefore(lines, name, fromLine, opt.reader);
  if (!st) return st.status();
  // A line that moves in a mode it does not name (an arc's or a drilling cycle's) cannot follow
  // the approach, which leaves G0/G1 active: start at the line that names the mode.
  const LineWords w = Scan(lines[static_cast<size_t>(fromLine) - 1]);
  const bool arcOrCycle = st->motion == 20 || st->motion == 30 || (st->motion >= 810 && st->motion <= 830);
  if (w.axisWord && !w.motionWord && arcOrCycle && st->motionLine > 0) {
    plan.notes.push_back("line " + std::to_string(fromLine) + " continues the motion mode of line " +
                         std::to_string(st->motionLine) + " without naming it: resuming at line " +
                         std::to_string(st->motionLine));
    plan.line = st->motionLine;
    st = StateBefore(lines, name, plan.line, opt.reader);
    if (!st) return st.status();
  }
  const ModalState& s = *st;
  plan.state = s;
  const Words words(*d, s.inch);
  auto& pre = plan.preamble;
  pre.push_back(words.Comment("gbcam resume at line " + std::to_string(plan.line)));
  for (const std::string& p : d->preamble) pre.push_back(p);
  std::string modal;
  auto add = [&](const std::string& w) { modal += (modal.empty() ? "" : " ") + w; };
  if (s.inch) add("G20");
  if (s.plane != 17) add("G" + std::to_string(s.plane));
  if (s.coordSet) add("G" + std::to_string(54 + s.coord));
  if (s.arcAbsolute && d->arcDistanceWords) add("G90.1");
  if (!modal.empty()) pre.push_back(modal);
  // The path mode the program set, unless the dialect's own preamble already says it.
  auto once = [&](const std::string& l) {
    if (std::find(pre.begin(), pre.end(), l) == pre.end()) pre.push_back(l);
  };
  if (s.pathMode == 610) once("G61");
  if (s.pathMode == 611) once("G61.1");
  if (s.pathMode == 640) {
    std::string g = "G64";
    if (s.pathP >= 0) g += " P" + words.Len(s.inch ? s.pathP * gbuf::kMmPerInch : s.pathP);
    if (s.pathQ >= 0) g += " Q" + words.Len(s.inch ? s.pathQ * gbuf::kMmPerInch : s.pathQ);
    once(g);
  }
  if (!s.returnToInitial && d->cannedDrilling) pre.push_back("G99");
  // Work coordinates of where the tool stood before the line.
  const double* off = opt.reader.workOffsetsGiven ? opt.reader.workOffsets[s.coord] : nullptr;
  const double x = s.pos.x - (off ? off[0] : 0), y = s.pos.y - (off ? off[1] : 0), z = s.pos.z - (off ? off[2] : 0);
  const double maxZ = s.maxZ > -1e299 ? s.maxZ - (off ? off[2] : 0) : std::nan("");
  double safe = opt.safeZMm ? *opt.safeZMm : maxZ;
  if (std::isfinite(z) && !(safe >= z)) safe = z;
  const bool approach = std::isfinite(safe);
  if (approach) pre.push_back("G0 Z" + words.Len(safe));
  if (s.tool >= 0) {
    const std::string t = std::to_string(s.tool);
    if (d->toolChange == ToolChangeStyle::kM6WithG43) {
      pre.push_back("T" + t + " M6");
      if (s.toolLength) pre.push_back("G43 H" + std::to_string(s.toolLengthH));
    } else {
      pre.push_back(words.Comment("tool T" + t + " must be in the spindle"));
    }
  }
  if (s.spindle != toolpath::SpindleDir::kOff) {
    pre.push_back("S" + words.Rpm(s.rpm) + (s.spindle == toolpath::SpindleDir::kCw ? " M3" : " M4"));
  } else if (s.rpm > 0) {
    pre.push_back("S" + words.Rpm(s.rpm));
  }
  if (s.mist && d->mistCoolant) pre.push_back("M7");
  if (s.flood || (s.mist && !d->mistCoolant)) pre.push_back("M8");
  if (s.spindle != toolpath::SpindleDir::kOff && opt.spinUpS > 0) pre.push_back(words.Dwell(opt.spinUpS));
  if (std::isfinite(x) && std::isfinite(y)) {
    pre.push_back("G0 X" + words.Len(x) + " Y" + words.Len(y));
  } else if (std::isfinite(x)) {
    pre.push_back("G0 X" + words.Len(x));
  } else if (std::isfinite(y)) {
    pre.push_back("G0 Y" + words.Len(y));
  }
  // Down to where the tool stood, in the motion mode the line continues (G1 at the program's
  // feed; a rapid where the program was in rapid mode, i.e. the tool was in the air).
  const bool down = approach && std::isfinite(z) && z < safe;
  const bool feedMode = s.motion == 10 || arcOrCycle;
  if (feedMode && s.feedMmPerMin > 0) {
    pre.push_back(std::string("G1") + (down ? " Z" + words.Len(z) : "") + " F" + words.Feed(s.feedMmPerMin));
  } else {
    if (down) pre.push_back("G0 Z" + words.Len(z));
    if (s.feedMmPerMin > 0) pre.push_back("F" + words.Feed(s.feedMmPerMin));
    if (s.motion == 800 && s.motionSet) pre.push_back("G80");
    if (feedMode)
      plan.notes.push_back("no feed rate is set before line " + std::to_string(plan.line) + ": the line must give its own F");
  }
  if (!s.absolute) pre.push_back("G91");
  return plan;
}

}  // namespace postproc

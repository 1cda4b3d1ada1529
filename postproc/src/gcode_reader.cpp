#include "postproc/gcode_reader.h"

#include <array>
#include <charconv>
#include <cmath>
#include <algorithm>
#include <limits>
#include <map>
#include <memory>
#include <numbers>

#include "gbuf/base/number_format.h"
#include "gbuf/base/units.h"

namespace postproc {

using toolpath::Point3;
using gbuf::ErrorCode;
using gbuf::Status;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMaxValue = 1e6;  // mm, mm/min, rpm, seconds

struct Word {
  char letter;
  double value;
  int col;
  bool point;  // written with a decimal point (Haas: P without one is milliseconds)
};

struct Block {
  int line = 0;
  std::vector<Word> words;
  std::string comment;
  std::string message;  // Marlin M0/M1/M117 text
  bool percent = false;
  bool programNumber = false;
  // Parameter assignments ("#1 = 5", "#<depth> = [#1 * 2]"): applied after the block.
  struct Assign {
    int number = 0;     // > 0: #number
    std::string name;   // else #<name>
    double value = 0;
  };
  std::vector<Assign> assigns;
  // An O-word control line: "o100 sub", "o<loop> while [#1 LT 3]", "o100 call [1] [2]".
  std::string oLabel, oKeyword;
  std::vector<double> oArgs;
  int oCol = 0;
};

// G codes as value·10 (G90.1 = 901), their modal groups, and the ones we refuse by name.
enum Group { kGMotion, kGPlane, kGDistance, kGArcDistance, kGFeedMode, kGUnits, kGCutterComp,
             kGToolLength, kGCoord, kGPath, kGRetract, kGNonModal, kGroups };

int GGroup(int code) {
  switch (code) {
    case 0: case 10: case 20: case 30: case 800: case 810: case 820: case 830: return kGMotion;
    case 170: case 180: case 190: return kGPlane;
    case 900: case 910: return kGDistance;
    case 901: case 911: return kGArcDistance;
    case 940: return kGFeedMode;
    case 200: case 210: return kGUnits;
    case 400: case 410: case 411: case 420: case 421: return kGCutterComp;
    case 430: case 431: case 490: return kGToolLength;
    case 540: case 550: case 560: case 570: case 580: case 590: return kGCoord;
    case 610: case 611: case 640: return kGPath;
    case 980: case 990: return kGRetract;
    case 40: case 280: case 281: case 300: case 301: case 520: case 530: case 920: case 921: case 922: case 923:
      return kGNonModal;
    default: return -1;
  }
}

std::string RefusedG(int code) {
  switch (code) {
    case 100: return " (writes offset tables)";
    case 930: case 950: return " (inverse-time or per-revolution feed)";
    case 730: case 840: case 850: case 860: case 870: case 880: case 890: return " (canned cycle other than G81-G83)";
    default: return "";
  }
}

enum MGroup { kMStop, kMToolChange, kMSpindle, kMCoolant, kMWait, kMGroups };

int MGroup_(int code) {
  switch (code) {
    case 0: case 1: case 2: case 30: return kMStop;
    case 6: return kMToolChange;
    case 3: case 4: case 5: return kMSpindle;
    case 7: case 8: case 9: return kMCoolant;
    default: return -1;
  }
}

std::string GName(int code) {
  std::string s = "G" + std::to_string(code / 10);
  if (code % 10) s += "." + std::to_string(code % 10);
  return s;
}

bool IsDigit(char c) { return c >= '0' && c <= '9'; }

class Reader {
 public:
  Reader(std::string_view text, const std::string& name, const ReaderOptions& opt)
      : text_(text), name_(name), opt_(opt) {
    dialect_ = opt.dialect ? opt.dialect : FindDialect("linuxcnc");
    for (int a = 0; a < 3; ++a) g28_[a] = opt.g28[a], g30_[a] = opt.g30[a];
    if (opt.start) {
      pos_ = {opt.start->x, opt.start->y, opt.start->z};
    } else {
      pos_ = {kNaN, kNaN, kNaN};
    }
  }

  gbuf::Expected<ReadResult> Run() {
    // The program's lines (O-word control flow jumps among them).
    std::vector<std::string_view> lines;
    for (size_t at = 0; at <= text_.size();) {
      const size_t nl = text_.find('\n', at);
      std::string_view line = text_.substr(at, nl == std::string_view::npos ? std::string_view::npos : nl - at);
      at = nl == std::string_view::npos ? text_.size() + 1 : nl + 1;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      lines.push_back(line);
    }
    lines_ = &lines;
    int afterEnd = 0;
    int64_t blocks = 0;
    for (size_t pc = 0; pc < lines.size();) {
      const std::string_view line = lines[pc];
      const int lineNo = static_cast<int>(pc) + 1;
      if (ended_) {
        for (char c : line)
          if (c != ' ' && c != '\t' && c != '%') {
            ++afterEnd;
            break;
          }
        ++pc;
        continue;
      }
      if (++blocks > opt_.maxBlocks)
        return Err(ErrorCode::kGcodeBadValue, lineNo, 1,
                   "the program ran more than " + std::to_string(opt_.maxBlocks) + " blocks (a loop that does not end?)");
      Block b;
      b.line = lineNo;
      GBUF_RETURN_IF_ERROR(Lex(line, b));
      size_t next = pc + 1;
      if (!b.oKeyword.empty()) {
        GBUF_RETURN_IF_ERROR(Control(b, pc, next));
      } else if (skipping_) {
        // Inside a subroutine definition met in the flow: not executed.
      } else {
        GBUF_RETURN_IF_ERROR(Execute(b));
        for (const Block::Assign& a : b.assigns) SetParam(a.number, a.name, a.value);
      }
      pc = next;
    }
    if (!frames_.empty()) return Err(ErrorCode::kGcodeSyntax, static_cast<int>(lines.size()), 1, "the file ends inside a subroutine call");
    result_.lines = static_cast<int>(lines.size());
    if (afterEnd > 0)
      result_.warnings.push_back(std::to_string(afterEnd) + " lines after the program end were not read");
    if (!result_.programEnd) result_.warnings.push_back("the program has no end (M2 or M30)");
    if (noPoint_ > 0)
      result_.warnings.push_back(std::to_string(noPoint_) + " coordinates have no decimal point: read as mm, but a " +
                                 dialect_->name + " control without decimal-point input reads them in least "
                                 "increments (X10 = 0.010 mm)");
    result_.inch = inch_;
    result_.workOffset = coordSet_ ? coord_ + 1 : 0;
    lines_ = nullptr;
    Backfill();
    return std::move(result_);
  }

  // ---- O-word control flow ----------------------------------------------------------------
  struct OLine {
    std::string label, keyword;
  };
  // The label and keyword of an O-word line (empty keyword: none), without evaluating anything.
  static OLine PeekO(std::string_view line) {
    OLine o;
    size_t i = 0;
    auto skip = [&] {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    };
    skip();
    if (i < line.size() && line[i] == '/') ++i;
    skip();
    if (i < line.size() && (line[i] == 'N' || line[i] == 'n')) {
      ++i;
      while (i < line.size() && (IsDigit(line[i]) || line[i] == ' ')) ++i;
    }
    if (i >= line.size() || (line[i] != 'O' && line[i] != 'o')) return o;
    ++i;
    skip();
    if (i < line.size() && line[i] == '<') {
      const size_t close = line.find('>', i);
      if (close == std::string_view::npos) return o;
      for (size_t k = i + 1; k < close; ++k)
        if (line[k] != ' ') o.label += static_cast<char>(std::tolower(static_cast<unsigned char>(line[k])));
      i = close + 1;
    } else {
      while (i < line.size() && (IsDigit(line[i]) || line[i] == ' ')) {
        if (line[i] != ' ') o.label += line[i];
        ++i;
      }
      while (o.label.size() > 1 && o.label[0] == '0') o.label.erase(o.label.begin());
    }
    skip();
    while (i < line.size() && std::isalpha(static_cast<unsigned char>(line[i])))
      o.keyword += static_cast<char>(std::tolower(static_cast<unsigned char>(line[i++])));
    return o;
  }
  // The first line after `from` with this label and one of `keywords`; lines.size() if none.
  size_t FindO(size_t from, const std::string& label, std::initializer_list<const char*> keywords) const {
    const auto& lines = *lines_;
    for (size_t k = from + 1; k < lines.size(); ++k) {
      const OLine o = PeekO(lines[k]);
      if (o.label != label) continue;
      for (const char* kw : keywords)
        if (o.keyword == kw) return k;
    }
    return lines.size();
  }
  // The matching opener before `from` (endwhile → while, endrepeat → repeat).
  size_t FindOBack(size_t from, const std::string& label, const char* keyword) const {
    const auto& lines = *lines_;
    for (size_t k = from; k-- > 0;) {
      const OLine o = PeekO(lines[k]);
      if (o.label == label && o.keyword == keyword) return k;
    }
    return lines.size();
  }

  struct Frame {
    size_t returnTo = 0;
    std::string label;
    std::map<int, double> savedArgs;  // #1..#30 of the caller
  };
  struct Loop {
    std::string label;
    size_t start = 0;  // the while / do / repeat line
    int64_t repeatLeft = 0;
  };

  Status Control(const Block& b, size_t pc, size_t& next) {
    if (!lines_)
      return Err(ErrorCode::kGcodeUnsupported, b.line, b.oCol,
                 "O-word control flow needs the whole program (a line-by-line controller cannot jump)");
    const std::string& kw = b.oKeyword;
    const std::string& L = b.oLabel;
    const size_t n = lines_->size();
    auto missing = [&](const std::string& what) {
      return Err(ErrorCode::kGcodeSyntax, b.line, b.oCol, "o" + L + " " + kw + " has no matching " + what);
    };
    if (skipping_) {
      if (kw == "endsub" && L == skipLabel_) skipping_ = false;
      return {};
    }
    if (kw == "sub") {
      // A definition met in the flow: skip to its endsub.
      skipping_ = true;
      skipLabel_ = L;
      return {};
    }
    if (kw == "call") {
      size_t sub = n;
      for (size_t k = 0; k < n && sub == n; ++k) {
        const OLine o = PeekO((*lines_)[k]);
        if (o.label == L && o.keyword == "sub") sub = k;
      }
      if (sub == n) return Err(ErrorCode::kGcodeBadValue, b.line, b.oCol, "o" + L + " call: no subroutine o" + L + " sub");
      if (frames_.size() >= 64) return Err(ErrorCode::kGcodeBadValue, b.line, b.oCol, "subroutine calls nested deeper than 64");
      Frame f;
      f.returnTo = pc + 1;
      f.label = L;
      for (int k = 1; k <= 30; ++k)
        if (auto it = num_.find(k); it != num_.end()) f.savedArgs[k] = it->second;
      for (int k = 1; k <= 30; ++k) num_.erase(k);
      for (size_t k = 0; k < b.oArgs.size(); ++k) num_[static_cast<int>(k) + 1] = b.oArgs[k];
      frames_.push_back(std::move(f));
      locals_.emplace_back();
      loops_.push_back({});
      next = sub + 1;
      return {};
    }
    if (kw == "endsub" || kw == "return") {
      if (frames_.empty()) {
        // LinuxCNC: a return outside any call ends nothing; an endsub reached in the flow after
        // a definition was skipped is handled above.
        return Err(ErrorCode::kGcodeSyntax, b.line, b.oCol, "o" + L + " " + kw + " outside a subroutine call");
      }
      Frame f = std::move(frames_.back());
      frames_.pop_back();
      locals_.pop_back();
      loops_.pop_back();
      for (int k = 1; k <= 30; ++k) num_.erase(k);
      for (const auto& [k, v] : f.savedArgs) num_[k] = v;
      if (!b.oArgs.empty()) global_["_value"] = b.oArgs[0];
      next = f.returnTo;
      return {};
    }
    auto& loops = loops_.back();
    if (kw == "if" || kw == "elseif" || kw == "else") {
      if (kw != "if") {
        // Reached the end of a branch that ran: on to the endif.
        const size_t end = FindO(pc, L, {"endif"});
        if (end == n) return missing("endif");
        next = end + 1;
        return {};
      }
      size_t at = pc;
      bool take = b.oArgs[0] != 0;
      while (!take) {
        at = FindO(at, L, {"elseif", "else", "endif"});
        if (at == n) return missing("endif");
        const OLine o = PeekO((*lines_)[at]);
        if (o.keyword == "endif" || o.keyword == "else") break;
        Block eb;
        eb.line = static_cast<int>(at) + 1;
        GBUF_RETURN_IF_ERROR(Lex((*lines_)[at], eb));
        take = eb.oArgs.at(0) != 0;
      }
      next = at + 1;
      return {};
    }
    if (kw == "endif") return {};
    if (kw == "do") {
      loops.push_back({L, pc, 0});
      return {};
    }
    if (kw == "while") {
      // The end of a do-loop ("o101 do ... o101 while [..]"), or the head of a while-loop.
      if (!loops.empty() && loops.back().label == L && PeekO((*lines_)[loops.back().start]).keyword == "do") {
        if (b.oArgs[0] != 0) {
          next = loops.back().start + 1;
        } else {
          loops.pop_back();
        }
        return {};
      }
      if (b.oArgs[0] != 0) {
        if (loops.empty() || loops.back().label != L || loops.back().start != pc) loops.push_back({L, pc, 0});
        return {};
      }
      if (!loops.empty() && loops.back().label == L && loops.back().start == pc) loops.pop_back();
      const size_t end = FindO(pc, L, {"endwhile"});
      if (end == n) return missing("endwhile");
      next = end + 1;
      return {};
    }
    if (kw == "endwhile") {
      const size_t head = FindOBack(pc, L, "while");
      if (head == n) return missing("while");
      next = head;
      return {};
    }
    if (kw == "repeat") {
      const double count = std::floor(b.oArgs[0]);
      if (count < 1) {
        const size_t end = FindO(pc, L, {"endrepeat"});
        if (end == n) return missing("endrepeat");
        next = end + 1;
        return {};
      }
      loops.push_back({L, pc, static_cast<int64_t>(std::min(count, 1e15))});
      return {};
    }
    if (kw == "endrepeat") {
      if (loops.empty() || loops.back().label != L) return missing("repeat");
      if (--loops.back().repeatLeft > 0) {
        next = loops.back().start + 1;
      } else {
        loops.pop_back();
      }
      return {};
    }
    if (kw == "break" || kw == "continue") {
      while (!loops.empty() && loops.back().label != L) loops.pop_back();
      if (loops.empty()) return Err(ErrorCode::kGcodeSyntax, b.line, b.oCol, "o" + L + " " + kw + " outside its loop");
      const Loop lp = loops.back();
      const std::string head = PeekO((*lines_)[lp.start]).keyword;
      const char* endKw = head == "while" ? "endwhile" : head == "repeat" ? "endrepeat" : "while";
      const size_t end = FindO(lp.start, L, {endKw});
      if (end == n) return missing(endKw);
      if (kw == "break") {
        loops.pop_back();
        next = end + 1;
      } else {
        next = end;  // the loop's end decides whether to go round again
      }
      return {};
    }
    return Err(ErrorCode::kGcodeUnsupported, b.line, b.oCol, "O-word '" + kw + "' is not supported");
  }

  // One line for LineReader: its moves are taken out of the result afterwards.
  Status Step(std::string_view line, int lineNo) {
    if (ended_) return Err(ErrorCode::kGcodeUnsupported, lineNo, 1, "a line after the program end (M2/M30)");
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    Block b;
    b.line = lineNo;
    GBUF_RETURN_IF_ERROR(Lex(line, b));
    if (!b.oKeyword.empty()) {
      size_t next = 0;
      return Control(b, 0, next);  // refused: no program to jump in
    }
    GBUF_RETURN_IF_ERROR(Execute(b));
    for (const Block::Assign& a : b.assigns) SetParam(a.number, a.name, a.value);
    return {};
  }
  std::vector<toolpath::Move> TakeMoves() {
    std::vector<toolpath::Move> m(result_.toolpath.moves().begin(), result_.toolpath.moves().end());
    result_.toolpath = toolpath::Toolpath(result_.toolpath.start());
    return m;
  }
  bool Ended() const { return ended_; }

  ModalState State() const {
    ModalState m;
    m.inch = inch_;
    m.absolute = absolute_;
    m.arcAbsolute = arcAbsolute_;
    m.plane = plane_ / 10;
    m.coord = coord_;
    m.coordSet = coordSet_;
    m.motion = motion_;
    m.motionSet = motionSet_;
    m.motionLine = motionLine_;
    m.feedMmPerMin = feed_;
    m.rpm = rpm_;
    m.spindle = spindle_;
    m.mist = mist_;
    m.flood = flood_;
    m.tool = tool_;
    m.toolLength = toolLength_;
    m.toolLengthH = toolLengthH_;
    m.pathMode = pathMode_;
    m.pathP = pathP_;
    m.pathQ = pathQ_;
    m.returnToInitial = returnToInitial_;
    m.pos = {pos_[0], pos_[1], pos_[2]};
    m.maxZ = maxZ_;
    return m;
  }

 private:
  Status Err(ErrorCode c, int line, int col, std::string msg) const {
    return Status(c, std::move(msg), gbuf::SourceLoc{name_, line, col});
  }

  // ---- parameters and expressions (LinuxCNC's rules) ------------------------------------
  // A parameter's value: numbered ones default to 0; a named one must have been set.
  Status ParamValue(int line, int col, int number, const std::string& name, double& out) const {
    if (number > 0) {
      auto it = num_.find(number);
      out = it == num_.end() ? 0.0 : it->second;
      return {};
    }
    const std::map<std::string, double>& scope = name[0] == '_' ? global_ : locals_.back();
    auto it = scope.find(name);
    if (it == scope.end()) return Err(ErrorCode::kGcodeBadValue, line, col, "named parameter #<" + name + "> is not defined");
    out = it->second;
    return {};
  }
  bool ParamExists(int number, const std::string& name) const {
    if (number > 0) return true;
    const std::map<std::string, double>& scope = name[0] == '_' ? global_ : locals_.back();
    return scope.count(name) > 0;
  }
  void SetParam(int number, const std::string& name, double v) {
    if (number > 0) {
      num_[number] = v;
    } else {
      (name[0] == '_' ? global_ : locals_.back())[name] = v;
    }
  }

  struct Cursor {
    std::string_view s;
    size_t i = 0;
    int line = 0;
    void Skip() {
      while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    }
    int Col() const { return static_cast<int>(i) + 1; }
  };

  // After '#': the parameter it names (a number, an expression, another parameter, or <name>).
  Status ParamRef(Cursor& c, int& number, std::string& name) {
    c.Skip();
    number = 0;
    name.clear();
    const int col = c.Col();
    if (c.i < c.s.size() && c.s[c.i] == '<') {
      const size_t close = c.s.find('>', c.i + 1);
      if (close == std::string_view::npos) return Err(ErrorCode::kGcodeSyntax, c.line, col, "named parameter without its closing '>'");
      for (size_t k = c.i + 1; k < close; ++k)
        if (c.s[k] != ' ' && c.s[k] != '\t') name += static_cast<char>(std::tolower(static_cast<unsigned char>(c.s[k])));
      if (name.empty()) return Err(ErrorCode::kGcodeSyntax, c.line, col, "named parameter with no name");
      c.i = close + 1;
      return {};
    }
    double v = 0;
    GBUF_RETURN_IF_ERROR(Primary(c, v));
    const double r = std::round(v);
    if (std::fabs(v - r) > 1e-4 || r < 1 || r > 5602)
      return Err(ErrorCode::kGcodeBadValue, c.line, col, "parameter number " + gbuf::FormatFixed(v, 4) + " is not in 1..5602");
    number = static_cast<int>(r);
    return {};
  }

  // A number: optional sign, digits with at most one point; blanks may stand inside (RS274).
  Status Number(Cursor& c, double& v, bool& point, const std::string& what, int col = 0) {
    if (col == 0) col = c.Col();
    std::string num;
    bool digit = false;
    point = false;
    if (c.i < c.s.size() && (c.s[c.i] == '+' || c.s[c.i] == '-')) {
      if (c.s[c.i] == '-') num += '-';
      ++c.i;
      c.Skip();
    }
    while (c.i < c.s.size()) {
      const char d = c.s[c.i];
      if (IsDigit(d) || (d == '.' && !point)) {
        digit = digit || IsDigit(d);
        point = point || d == '.';
        num += d;
        ++c.i;
      } else if (d == ' ' || d == '\t') {
        ++c.i;
      } else {
        break;
      }
    }
    if (!digit) return Err(ErrorCode::kGcodeSyntax, c.line, col, what + " has no number");
    const auto conv = std::from_chars(num.data(), num.data() + num.size(), v);
    if (conv.ec != std::errc() || !std::isfinite(v))
      return Err(ErrorCode::kGcodeSyntax, c.line, col, "the number of " + what + " is out of range");
    return {};
  }

  // A value: a number, #parameter, [expression], a function of one, or a sign before any.
  Status Primary(Cursor& c, double& v) {
    c.Skip();
    const int col = c.Col();
    if (c.i >= c.s.size()) return Err(ErrorCode::kGcodeSyntax, c.line, col, "a value is missing");
    const char ch = c.s[c.i];
    if (ch == '[') {
      ++c.i;
      GBUF_RETURN_IF_ERROR(Expression(c, v));
      c.Skip();
      if (c.i >= c.s.size() || c.s[c.i] != ']') return Err(ErrorCode::kGcodeSyntax, c.line, c.Col(), "expression without its closing ']'");
      ++c.i;
      return {};
    }
    if (ch == '#') {
      ++c.i;
      int number = 0;
      std::string name;
      GBUF_RETURN_IF_ERROR(ParamRef(c, number, name));
      return ParamValue(c.line, col, number, name, v);
    }
    if ((ch == '-' || ch == '+') && c.i + 1 < c.s.size()) {
      size_t k = c.i + 1;
      while (k < c.s.size() && (c.s[k] == ' ' || c.s[k] == '\t')) ++k;
      if (k < c.s.size() && (c.s[k] == '[' || c.s[k] == '#' || std::isalpha(static_cast<unsigned char>(c.s[k])))) {
        c.i = k;
        GBUF_RETURN_IF_ERROR(Primary(c, v));
        if (ch == '-') v = -v;
        return {};
      }
    }
    if (std::isalpha(static_cast<unsigned char>(ch))) {
      std::string fn;
      while (c.i < c.s.size() && std::isalpha(static_cast<unsigned char>(c.s[c.i])))
        fn += static_cast<char>(std::toupper(static_cast<unsigned char>(c.s[c.i++])));
      c.Skip();
      if (c.i >= c.s.size() || c.s[c.i] != '[')
        return Err(ErrorCode::kGcodeSyntax, c.line, col, "function " + fn + " needs its argument in [ ]");
      if (fn == "EXISTS") {
        ++c.i;
        c.Skip();
        if (c.i >= c.s.size() || c.s[c.i] != '#') return Err(ErrorCode::kGcodeSyntax, c.line, c.Col(), "EXISTS takes a parameter");
        ++c.i;
        int number = 0;
        std::string name;
        GBUF_RETURN_IF_ERROR(ParamRef(c, number, name));
        c.Skip();
        if (c.i >= c.s.size() || c.s[c.i] != ']') return Err(ErrorCode::kGcodeSyntax, c.line, c.Col(), "EXISTS without its closing ']'");
        ++c.i;
        v = ParamExists(number, name) ? 1 : 0;
        return {};
      }
      double a = 0;
      GBUF_RETURN_IF_ERROR(Primary(c, a));
      constexpr double kDeg = std::numbers::pi / 180;
      if (fn == "ATAN") {
        c.Skip();
        if (c.i >= c.s.size() || c.s[c.i] != '/') return Err(ErrorCode::kGcodeSyntax, c.line, c.Col(), "ATAN takes [y]/[x]");
        ++c.i;
        double b = 0;
        GBUF_RETURN_IF_ERROR(Primary(c, b));
        v = std::atan2(a, b) / kDeg;
        return {};
      }
      auto domain = [&](bool ok) {
        return ok ? Status() : Err(ErrorCode::kGcodeBadValue, c.line, col, fn + " of " + gbuf::FormatFixed(a, 6) + " is undefined");
      };
      if (fn == "ABS") v = std::fabs(a);
      else if (fn == "ACOS") { GBUF_RETURN_IF_ERROR(domain(a >= -1 && a <= 1)); v = std::acos(a) / kDeg; }
      else if (fn == "ASIN") { GBUF_RETURN_IF_ERROR(domain(a >= -1 && a <= 1)); v = std::asin(a) / kDeg; }
      else if (fn == "COS") v = std::cos(a * kDeg);
      else if (fn == "SIN") v = std::sin(a * kDeg);
      else if (fn == "TAN") v = std::tan(a * kDeg);
      else if (fn == "EXP") v = std::exp(a);
      else if (fn == "LN") { GBUF_RETURN_IF_ERROR(domain(a > 0)); v = std::log(a); }
      else if (fn == "SQRT") { GBUF_RETURN_IF_ERROR(domain(a >= 0)); v = std::sqrt(a); }
      else if (fn == "FIX") v = std::floor(a);
      else if (fn == "FUP") v = std::ceil(a);
      else if (fn == "ROUND") v = std::round(a);
      else return Err(ErrorCode::kGcodeUnsupported, c.line, col, "function " + fn + " is not supported");
      if (!std::isfinite(v)) return domain(false);
      return {};
    }
    bool point = false;
    return Number(c, v, point, "a value");
  }

  // Binary operators by LinuxCNC's precedence (interp_read.cc): ** above * / MOD above + -
  // above the comparisons above AND OR XOR; equal precedence from left to right.
  static int Precedence(const std::string& op) {
    if (op == "**") return 6;
    if (op == "*" || op == "/" || op == "MOD") return 5;
    if (op == "+" || op == "-") return 4;
    if (op == "EQ" || op == "NE" || op == "GT" || op == "GE" || op == "LT" || op == "LE") return 3;
    if (op == "AND" || op == "OR" || op == "XOR") return 2;
    return 0;
  }
  bool PeekOp(Cursor& c, std::string& op, size_t& len) const {
    c.Skip();
    op.clear();
    if (c.i >= c.s.size()) return false;
    const std::string_view r = c.s.substr(c.i);
    if (r.substr(0, 2) == "**") { op = "**"; len = 2; return true; }
    if (r[0] == '*' || r[0] == '/' || r[0] == '+' || r[0] == '-') { op = std::string(1, r[0]); len = 1; return true; }
    for (const char* w : {"MOD", "AND", "XOR", "EQ", "NE", "GT", "GE", "LT", "LE", "OR"}) {
      const size_t n = std::char_traits<char>::length(w);
      if (r.size() < n) continue;
      bool same = true;
      for (size_t k = 0; k < n; ++k) same = same && std::toupper(static_cast<unsigned char>(r[k])) == w[k];
      if (same) { op = w; len = n; return true; }
    }
    return false;
  }
  Status Apply(const std::string& op, double a, double b, int line, int col, double& v) const {
    constexpr double kEqual = 0.0001;  // LinuxCNC's TOLERANCE_EQUAL
    if (op == "**") v = std::pow(a, b);
    else if (op == "*") v = a * b;
    else if (op == "/") {
      if (b == 0) return Err(ErrorCode::kGcodeBadValue, line, col, "division by zero");
      v = a / b;
    } else if (op == "MOD") {
      if (b == 0) return Err(ErrorCode::kGcodeBadValue, line, col, "MOD by zero");
      v = std::fmod(a, b);
      if (v < 0) v += std::fabs(b);
    } else if (op == "+") v = a + b;
    else if (op == "-") v = a - b;
    else if (op == "EQ") v = std::fabs(a - b) < kEqual;
    else if (op == "NE") v = std::fabs(a - b) >= kEqual;
    else if (op == "GT") v = a > b;
    else if (op == "GE") v = a >= b;
    else if (op == "LT") v = a < b;
    else if (op == "LE") v = a <= b;
    else if (op == "AND") v = (a != 0) && (b != 0);
    else if (op == "OR") v = (a != 0) || (b != 0);
    else v = (a != 0) != (b != 0);
    if (!std::isfinite(v)) return Err(ErrorCode::kGcodeBadValue, line, col, "the expression's value is not finite");
    return {};
  }
  // The inside of [ ]: operands and operators to the closing bracket (not consumed).
  Status Expression(Cursor& c, double& v) {
    std::vector<double> vals;
    std::vector<std::pair<std::string, int>> ops;
    double a = 0;
    GBUF_RETURN_IF_ERROR(Primary(c, a));
    vals.push_back(a);
    auto reduce = [&](int prec) -> Status {
      while (!ops.empty() && Precedence(ops.back().first) >= prec) {
        const double y = vals.back();
        vals.pop_back();
        double r = 0;
        GBUF_RETURN_IF_ERROR(Apply(ops.back().first, vals.back(), y, c.line, ops.back().second, r));
        vals.back() = r;
        ops.pop_back();
      }
      return {};
    };
    while (true) {
      std::string op;
      size_t len = 0;
      if (!PeekOp(c, op, len)) break;
      const int col = c.Col();
      c.i += len;
      GBUF_RETURN_IF_ERROR(reduce(Precedence(op)));
      ops.emplace_back(op, col);
      GBUF_RETURN_IF_ERROR(Primary(c, a));
      vals.push_back(a);
    }
    GBUF_RETURN_IF_ERROR(reduce(0));
    v = vals.back();
    return {};
  }

  // ---- lexing: words, comments, markers -------------------------------------------------
  // An O-word line: "o100 sub", "o<name> call [args]", "o101 while [..]"; returns false when the
  // O word is a program number (digits alone).
  Status LexOWord(Cursor& c, Block& b, bool& control) {
    control = false;
    const int col = c.Col();
    ++c.i;  // the O
    c.Skip();
    std::string label;
    if (c.i < c.s.size() && c.s[c.i] == '<') {
      const size_t close = c.s.find('>', c.i);
      if (close == std::string_view::npos) return Err(ErrorCode::kGcodeSyntax, b.line, col, "O-word name without its closing '>'");
      for (size_t k = c.i + 1; k < close; ++k)
        if (c.s[k] != ' ') label += static_cast<char>(std::tolower(static_cast<unsigned char>(c.s[k])));
      c.i = close + 1;
    } else {
      while (c.i < c.s.size() && (IsDigit(c.s[c.i]) || c.s[c.i] == ' ')) {
        if (c.s[c.i] != ' ') label += c.s[c.i];
        ++c.i;
      }
      if (label.empty()) return Err(ErrorCode::kGcodeSyntax, b.line, col, "word O has no number");
      while (label.size() > 1 && label[0] == '0') label.erase(label.begin());
    }
    c.Skip();
    std::string kw;
    while (c.i < c.s.size() && std::isalpha(static_cast<unsigned char>(c.s[c.i])))
      kw += static_cast<char>(std::tolower(static_cast<unsigned char>(c.s[c.i++])));
    if (kw.empty()) return {};  // a program number
    static const char* kKeywords[] = {"sub", "endsub", "return", "call", "if", "elseif", "else", "endif", "while",
                                      "endwhile", "do", "repeat", "endrepeat", "break", "continue"};
    if (std::find_if(std::begin(kKeywords), std::end(kKeywords), [&](const char* k) { return kw == k; }) == std::end(kKeywords))
      return Err(ErrorCode::kGcodeUnsupported, b.line, col, "O-word '" + kw + "' is not supported");
    control = true;
    b.oLabel = label;
    b.oKeyword = kw;
    b.oCol = col;
    // Arguments: [expr] [expr] ... (call: up to 30; if/while/repeat/return/endsub: one).
    while (true) {
      c.Skip();
      if (c.i >= c.s.size() || c.s[c.i] == ';') break;
      if (c.s[c.i] == '(') {
        const size_t close = c.s.find(')', c.i);
        if (close == std::string_view::npos) return Err(ErrorCode::kGcodeSyntax, b.line, c.Col(), "comment opened with '(' is never closed");
        c.i = close + 1;
        continue;
      }
      if (c.s[c.i] != '[') return Err(ErrorCode::kGcodeSyntax, b.line, c.Col(), "O-word " + kw + ": expected [expression]");
      double v = 0;
      GBUF_RETURN_IF_ERROR(Primary(c, v));
      b.oArgs.push_back(v);
    }
    if (kw == "call" && b.oArgs.size() > 30) return Err(ErrorCode::kGcodeBadValue, b.line, col, "a call takes at most 30 arguments");
    const bool needsOne = kw == "if" || kw == "elseif" || kw == "while" || kw == "repeat";
    if (needsOne && b.oArgs.size() != 1)
      return Err(ErrorCode::kGcodeMissingWord, b.line, col, "O-word " + kw + " needs one [expression]");
    return {};
  }

  Status Lex(std::string_view line, Block& b) {
    Cursor c{line, 0, b.line};
    c.Skip();
    if (c.i < line.size() && line[c.i] == '%') {
      b.percent = true;
      return {};
    }
    if (c.i < line.size() && line[c.i] == '/') ++c.i;  // block delete switch is off: run the block
    bool first = true;
    while (true) {
      c.Skip();
      if (c.i >= line.size()) break;
      const char ch = line[c.i];
      const int col = c.Col();
      if (ch == '(') {
        const size_t close = line.find(')', c.i + 1);
        const size_t nested = line.find('(', c.i + 1);
        if (close == std::string_view::npos)
          return Err(ErrorCode::kGcodeSyntax, b.line, col, "comment opened with '(' is never closed");
        if (nested < close) return Err(ErrorCode::kGcodeSyntax, b.line, static_cast<int>(nested) + 1, "nested comment");
        if (!b.comment.empty()) b.comment += ' ';
        b.comment += std::string(line.substr(c.i + 1, close - c.i - 1));
        c.i = close + 1;
        continue;
      }
      if (ch == ';') {
        if (!b.comment.empty()) b.comment += ' ';
        std::string_view rest = line.substr(c.i + 1);
        while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
        b.comment += std::string(rest);
        break;
      }
      if (ch == '#') {
        // "#1 = value": set after the block (values used in it are those before).
        ++c.i;
        Block::Assign a;
        GBUF_RETURN_IF_ERROR(ParamRef(c, a.number, a.name));
        c.Skip();
        if (c.i >= line.size() || line[c.i] != '=')
          return Err(ErrorCode::kGcodeSyntax, b.line, c.Col(), "a parameter at the start of a word must be set ('#1 = value')");
        ++c.i;
        GBUF_RETURN_IF_ERROR(Primary(c, a.value));
        b.assigns.push_back(a);
        first = false;
        continue;
      }
      if (ch == '$') return Err(ErrorCode::kGcodeUnsupported, b.line, col, "grbl system commands ('$') are not G-code");
      const char L = (ch >= 'a' && ch <= 'z') ? static_cast<char>(ch - 'a' + 'A') : ch;
      if (L < 'A' || L > 'Z')
        return Err(ErrorCode::kGcodeSyntax, b.line, col, std::string("unexpected character '") + ch + "'");
      if (L == 'O') {
        if (!b.words.empty() || b.programNumber || !b.assigns.empty())
          return Err(ErrorCode::kGcodeSyntax, b.line, col, "a program number (O) must come first in its block");
        bool control = false;
        GBUF_RETURN_IF_ERROR(LexOWord(c, b, control));
        if (control) return {};
        b.programNumber = true;
        first = false;
        continue;
      }
      ++c.i;
      c.Skip();
      double v = 0;
      bool dot = true;
      if (c.i < line.size() && (line[c.i] == '[' || line[c.i] == '#')) {
        GBUF_RETURN_IF_ERROR(Primary(c, v));
      } else {
        GBUF_RETURN_IF_ERROR(Number(c, v, dot, std::string("word ") + L, col));
      }
      if (L == 'N') {
        if (!first) return Err(ErrorCode::kGcodeSyntax, b.line, col, "a line number (N) must come first in its block");
        first = false;
        continue;
      }
      if (b.programNumber)
        return Err(ErrorCode::kGcodeUnsupported, b.line, col,
                   "O-word subroutines and control flow are not supported (only a program number alone)");
      first = false;
      b.words.push_back({L, v, col, dot});
      // Marlin's M0/M1/M117 take the rest of the line as a message.
      if (dialect_->marlinWords && L == 'M' && (v == 0 || v == 1 || v == 117)) {
        std::string_view rest = line.substr(c.i);
        while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
        b.message = std::string(rest);
        break;
      }
    }
    return {};
  }

  // ---- executing a block ------------------------------------------------------------------
  double Scale() const { return inch_ ? gbuf::kMmPerInch : 1.0; }

  // A dwell's P in seconds, as the dialect means it.
  double PSeconds(const Word& p) const {
    switch (dialect_->dwell) {
      case DwellWord::kPMillis:
      case DwellWord::kSSeconds: return p.value / 1000;  // Marlin's P is milliseconds too
      case DwellWord::kPPointSeconds: return p.point ? p.value : p.value / 1000;
      case DwellWord::kPSeconds: break;
    }
    return p.value;
  }

  Status Execute(const Block& b) {
    if (b.percent) {
      if (sawPercent_) {
        ended_ = true;  // the closing tape marker ends the program
        result_.programEnd = true;
      }
      sawPercent_ = true;
      return {};
    }
    if (b.words.empty()) {
      if (!b.comment.empty()) Add(toolpath::Comment{b.comment}, b.line);
      return {};
    }

    // 1. Validate the whole block before anything changes.
    std::array<const Word*, 26> single{};
    std::array<int, kGroups> g;
    g.fill(-1);
    std::array<const Word*, kGroups> gWord{};
    std::array<int, kMGroups> m;
    m.fill(-1);
    bool m7 = false, m8 = false;
    for (const Word& w : b.words) {
      if (w.letter == 'G') {
        const double tenth = w.value * 10;
        const int code = static_cast<int>(std::lround(tenth));
        if (std::fabs(tenth - code) > 1e-6 || w.value < 0)
          return Err(ErrorCode::kGcodeSyntax, b.line, w.col, "G" + gbuf::FormatFixed(w.value, 4) + " is not a G-code");
        const int grp = GGroup(code);
        if (grp < 0)
          return Err(ErrorCode::kGcodeUnsupported, b.line, w.col, GName(code) + " is not supported" + RefusedG(code));
        // "G80 G0": LinuxCNC takes the cancel and a new motion mode in one block.
        const bool cancelAndMotion = grp == kGMotion && (g[grp] == 800 || code == 800) && g[grp] != code;
        if (g[grp] >= 0 && !cancelAndMotion)
          return Err(ErrorCode::kGcodeModalConflict, b.line, w.col,
                     GName(g[grp]) + " and " + GName(code) + " are in the same modal group");
        if (g[grp] < 0 || code != 800) {
          g[grp] = code;
          gWord[grp] = &w;
        }
      } else if (w.letter == 'M') {
        const int code = static_cast<int>(std::lround(w.value));
        if (w.value != code || code < 0)
          return Err(ErrorCode::kGcodeSyntax, b.line, w.col, "M" + gbuf::FormatFixed(w.value, 4) + " is not an M-code");
        if (dialect_->marlinWords && (code == 400 || code == 117)) continue;  // wait for moves / message
        const int grp = MGroup_(code);
        if (grp < 0) return Err(ErrorCode::kGcodeUnsupported, b.line, w.col, "M" + std::to_string(code) + " is not supported");
        m7 = m7 || code == 7;
        m8 = m8 || code == 8;
        // M7 and M8 may share a block (mist and flood); M9 goes with neither.
        const bool mistAndFlood = grp == kMCoolant && code != 9 && m[grp] != 9;
        if (m[grp] >= 0 && !mistAndFlood)
          return Err(ErrorCode::kGcodeModalConflict, b.line, w.col,
                     "M" + std::to_string(m[grp]) + " and M" + std::to_string(code) + " are in the same modal group");
        m[grp] = code;
      } else {
        const std::string_view known = "XYZIJKRFSTPQHD";
        if (known.find(w.letter) == std::string_view::npos)
          return Err(ErrorCode::kGcodeUnsupported, b.line, w.col, std::string("word ") + w.letter + " is not supported");
        const Word*& slot = single[static_cast<size_t>(w.letter - 'A')];
        if (slot)
          return Err(ErrorCode::kGcodeRepeatedWord, b.line, w.col,
                     std::string("word ") + w.letter + " appears twice (also at column " + std::to_string(slot->col) + ")");
        slot = &w;
      }
    }
    auto W = [&](char c) { return single[static_cast<size_t>(c - 'A')]; };
    const bool dwellHere = g[kGNonModal] == 40;
    // Dialect words for the dwell: Fanuc "G4 X1.5" (seconds), Marlin "G4 S1.5".
    const Word* dwellX = dwellHere && dialect_->dwell == DwellWord::kPMillis && !W('P') ? W('X') : nullptr;
    const Word* dwellS = dwellHere && dialect_->dwell == DwellWord::kSSeconds ? W('S') : nullptr;
    const bool axisWords = (W('X') && !dwellX) || W('Y') || W('Z');
    // Codes that take the axis words for themselves: G28/G30 (the intermediate point), G92 and
    // G52 (offsets), G43.1 (the tool length): then no motion of the block uses them.
    const int nonModal = g[kGNonModal];
    const bool axesTaken = nonModal == 280 || nonModal == 300 || nonModal == 920 || nonModal == 520 || g[kGToolLength] == 431;
    if (axesTaken && axisWords && g[kGMotion] >= 0)
      return Err(ErrorCode::kGcodeModalConflict, b.line, gWord[kGMotion]->col,
                 GName(g[kGMotion]) + " and " + GName(nonModal >= 0 && nonModal != 40 && nonModal != 530 ? nonModal : 431) +
                     " both use the axis words");
    if (g[kGToolLength] == 431 && (W('X') || W('Y')))
      return Err(ErrorCode::kGcodeUnsupported, b.line, (W('X') ? W('X') : W('Y'))->col, "G43.1 takes a Z length only");
    if (g[kGToolLength] == 431 && !W('Z'))
      return Err(ErrorCode::kGcodeMissingWord, b.line, gWord[kGToolLength]->col, "G43.1 needs Z (the tool length)");
    if ((nonModal == 920 || nonModal == 520) && !axisWords)
      return Err(ErrorCode::kGcodeMissingWord, b.line, gWord[kGNonModal]->col, GName(nonModal) + " needs an axis word");
    const bool axes = axisWords && !axesTaken;
    const int motion = g[kGMotion] >= 0 ? g[kGMotion] : motion_;
    const bool arc = motion == 20 || motion == 30;
    const bool cycle = motion >= 810 && motion <= 830;
    const bool cycleRuns = cycle && (g[kGMotion] >= 0 || axes);
    // G0/G1 alone only set the mode; G2/G3 given without axes is an error found below.
    const bool moves = (axes && motion != 800 && !cycle) || (arc && g[kGMotion] >= 0) || cycleRuns;
    if (nonModal == 530) {
      if (!(motion == 0 || motion == 10) || !axes)
        return Err(ErrorCode::kGcodeBadValue, b.line, gWord[kGNonModal]->col, "G53 needs G0 or G1 with axis words");
      if (g[kGDistance] == 910 || (g[kGDistance] < 0 && !absolute_))
        return Err(ErrorCode::kGcodeBadValue, b.line, gWord[kGNonModal]->col, "G53 in G91 (incremental) is not allowed");
    }
    if (axes && motion == 800) {
      const Word* a = W('X') ? W('X') : W('Y') ? W('Y') : W('Z');
      return Err(ErrorCode::kGcodeAxesWithoutMotion, b.line, a->col,
                 std::string("axis word ") + a->letter + " with no motion mode (G0-G3, G81-G83) to use it");
    }
    // Words no command of this block uses.
    auto unused = [&](char c, const char* need) -> Status {
      if (const Word* w = W(c))
        return Err(ErrorCode::kGcodeUnusedWord, b.line, w->col, std::string("word ") + c + " with no " + need + " to use it");
      return {};
    };
    if (!(arc && moves)) {
      GBUF_RETURN_IF_ERROR(unused('I', "G2/G3"));
      GBUF_RETURN_IF_ERROR(unused('J', "G2/G3"));
      GBUF_RETURN_IF_ERROR(unused('K', "G2/G3"));
    }
    if (!(arc && moves) && !cycleRuns) GBUF_RETURN_IF_ERROR(unused('R', "G2/G3 or G81-G83"));
    if (!(cycleRuns && motion == 830) && g[kGPath] != 640) GBUF_RETURN_IF_ERROR(unused('Q', "G83 or G64"));
    if (!(dwellHere || (cycleRuns && motion == 820) || g[kGPath] == 640 || (arc && moves)))
      GBUF_RETURN_IF_ERROR(unused('P', "G4, G82, G64 or G2/G3"));
    if (g[kGToolLength] != 430) GBUF_RETURN_IF_ERROR(unused('H', "G43"));
    if (g[kGCutterComp] < 0 || g[kGCutterComp] == 400) GBUF_RETURN_IF_ERROR(unused('D', "G41/G42"));
    if (nonModal == 281 || nonModal == 301 || nonModal == 921 || nonModal == 922 || nonModal == 923)
      if (axisWords && !moves) {
        const Word* a = W('X') ? W('X') : W('Y') ? W('Y') : W('Z');
        return Err(ErrorCode::kGcodeUnusedWord, b.line, a->col, std::string("word ") + a->letter + " with no motion to use it");
      }
    // Values. No machine travels a kilometre: larger numbers are mistakes (and would make the
    // writer's chords and the verifier's grids explode).
    const bool inchBlock = g[kGUnits] >= 0 ? g[kGUnits] == 200 : inch_;
    for (const Word& w : b.words) {
      const bool length = std::string_view("XYZIJKRQF").find(w.letter) != std::string_view::npos;
      if (std::fabs(w.value) * (length && inchBlock ? gbuf::kMmPerInch : 1.0) > kMaxValue)
        return Err(ErrorCode::kGcodeBadValue, b.line, w.col,
                   std::string("value of ") + w.letter + " beyond ±1e6 (1 km in mm)");
    }
    if (const Word* f = W('F'); f && f->value < 0)
      return Err(ErrorCode::kGcodeBadValue, b.line, f->col, "negative feed rate F" + gbuf::FormatFixed(f->value, 4));
    if (const Word* s = W('S'); s && s->value < 0)
      return Err(ErrorCode::kGcodeBadValue, b.line, s->col, "negative spindle speed S" + gbuf::FormatFixed(s->value, 4));
    for (char c : {'T', 'H'})
      if (const Word* w = W(c); w && (w->value < 0 || w->value != std::floor(w->value) || w->value > 1e6))
        return Err(ErrorCode::kGcodeBadValue, b.line, w->col, std::string(1, c) + " must be a whole number >= 0");
    if (const Word* p = W('P'); p && p->value < 0)
      return Err(ErrorCode::kGcodeBadValue, b.line, p->col, "negative P" + gbuf::FormatFixed(p->value, 4));

    if (dialect_->forceDecimalPoint)
      for (const Word& w : b.words)
        if (!w.point && std::string_view("XYZIJKR").find(w.letter) != std::string_view::npos) ++noPoint_;

    // 2. Execute in RS274 order. Units first: they scale every length word of the block.
    if (g[kGUnits] >= 0) inch_ = g[kGUnits] == 200;
    const double k = Scale();
    if (const Word* f = W('F')) feed_ = f->value * k;
    if (const Word* s = W('S'); s && !dwellS) {
      rpm_ = s->value;
      if (spindle_ != toolpath::SpindleDir::kOff && m[kMSpindle] < 0) Add(toolpath::Spindle{spindle_, rpm_}, b.line);
    }
    if (const Word* t = W('T')) tool_ = static_cast<int>(t->value);
    if (m[kMToolChange] == 6) {
      if (tool_ < 0) return Err(ErrorCode::kGcodeMissingWord, b.line, 1, "M6 with no tool selected (T)");
      Add(toolpath::ToolChange{tool_, ""}, b.line);
    }
    if (m[kMSpindle] >= 0) {
      spindle_ = m[kMSpindle] == 3 ? toolpath::SpindleDir::kCw : m[kMSpindle] == 4 ? toolpath::SpindleDir::kCcw : toolpath::SpindleDir::kOff;
      Add(toolpath::Spindle{spindle_, spindle_ == toolpath::SpindleDir::kOff ? 0.0 : rpm_}, b.line);
    }
    if (m7) Add(toolpath::Coolant{toolpath::CoolantMode::kMist}, b.line);
    if (m8) Add(toolpath::Coolant{toolpath::CoolantMode::kFlood}, b.line);
    if (m[kMCoolant] == 9) Add(toolpath::Coolant{toolpath::CoolantMode::kOff}, b.line);
    mist_ = (mist_ || m7) && m[kMCoolant] != 9;
    flood_ = (flood_ || m8) && m[kMCoolant] != 9;
    if (dwellHere) {
      double seconds = 0;
      if (dwellS) {
        seconds = dwellS->value;
      } else if (dwellX) {
        seconds = dwellX->value;
      } else if (const Word* p = W('P')) {
        if (dialect_->dwell == DwellWord::kPMillis && (p->point || p->value != std::floor(p->value)))
          return Err(ErrorCode::kGcodeBadValue, b.line, p->col, "G4 P is whole milliseconds on " + dialect_->name + " (X takes seconds)");
        seconds = PSeconds(*p);
      } else {
        return Err(ErrorCode::kGcodeMissingWord, b.line, gWord[kGNonModal]->col, "G4 needs a dwell time (P)");
      }
      Add(toolpath::Dwell{seconds}, b.line);
    }
    if (g[kGPlane] >= 0) {
      if (compSide_ != 0 && g[kGPlane] != 170)
        return Err(ErrorCode::kGcodeUnsupported, b.line, gWord[kGPlane]->col, "a plane other than G17 with cutter compensation on");
      plane_ = g[kGPlane];
    }
    if (g[kGCutterComp] >= 0) GBUF_RETURN_IF_ERROR(CompMode(b, W, g[kGCutterComp], gWord[kGCutterComp]->col));
    if (g[kGCoord] >= 0) {
      const int c = (g[kGCoord] - 540) / 10;
      // Without the offsets, the program's one coordinate system is read as it stands (program
      // coordinates); a change to another needs where each lies.
      if (c != coord_ && !opt_.workOffsetsGiven && coordSet_)
        return Err(ErrorCode::kGcodeUnsupported, b.line, gWord[kGCoord]->col,
                   GName(g[kGCoord]) + ": its work offset lives in the controller and is not known here; "
                   "program in one coordinate system");
      coord_ = c;
      coordSet_ = true;
    }
    if (g[kGToolLength] >= 0) {
      toolLength_ = g[kGToolLength] == 430 || g[kGToolLength] == 431;
      toolLengthH_ = g[kGToolLength] == 430 && W('H') ? static_cast<int>(W('H')->value) : toolLength_ ? std::max(tool_, 0) : 0;
      double len = 0;
      if (g[kGToolLength] == 430) {
        for (const auto& [t, l] : opt_.toolLengthsMm)
          if (t == toolLengthH_) len = l;
      } else if (g[kGToolLength] == 431) {
        len = W('Z')->value * k;
      }
      // The spindle stays where it is: the tip it is taken to hold moves by the change.
      if (!std::isnan(pos_[2])) pos_[2] += tlo_ - len;
      tlo_ = len;
    }
    if (g[kGPath] >= 0) {
      pathMode_ = g[kGPath];
      pathP_ = W('P') && g[kGPath] == 640 ? W('P')->value : -1;
      pathQ_ = W('Q') && g[kGPath] == 640 ? W('Q')->value : -1;
    }
    if (g[kGDistance] >= 0) absolute_ = g[kGDistance] == 900;
    if (g[kGArcDistance] >= 0) arcAbsolute_ = g[kGArcDistance] == 901;
    if (g[kGRetract] >= 0) returnToInitial_ = g[kGRetract] == 980;
    if (g[kGMotion] >= 0) {
      const bool wasCycle = motion_ >= 810 && motion_ <= 830;
      if (!(g[kGMotion] >= 810 && g[kGMotion] <= 830)) {
        sticky_ = {};
        inSeries_ = false;
      }
      modeChanged_ = wasCycle && g[kGMotion] != motion_;
      cycleEntered_ = g[kGMotion] >= 810 && g[kGMotion] <= 830 && g[kGMotion] != motion_;
      motion_ = g[kGMotion];
      motionSet_ = true;
      motionLine_ = b.line;
    } else {
      modeChanged_ = cycleEntered_ = false;
    }
    // Home, stored positions and axis offsets, before any motion (RS274 order).
    if (nonModal == 280 || nonModal == 300) {
      GBUF_RETURN_IF_ERROR(Home(b, W, nonModal == 280 ? g28_ : g30_));
    } else if (nonModal == 281 || nonModal == 301) {
      double* store = nonModal == 281 ? g28_ : g30_;
      for (int a = 0; a < 3; ++a) {
        if (std::isnan(pos_[static_cast<size_t>(a)]))
          return Err(ErrorCode::kGcodeBadValue, b.line, gWord[kGNonModal]->col, GName(nonModal) + " stores a position not known yet");
        store[a] = pos_[static_cast<size_t>(a)] + (a == 2 ? tlo_ : 0.0);
      }
    } else if (nonModal == 920 || nonModal == 520) {
      const char letters[3] = {'X', 'Y', 'Z'};
      for (int a = 0; a < 3; ++a) {
        const Word* w = W(letters[a]);
        if (!w) continue;
        if (nonModal == 520) {
          g92_[a] = w->value * k;
        } else {
          if (std::isnan(pos_[static_cast<size_t>(a)]))
            return Err(ErrorCode::kGcodeBadValue, b.line, w->col, "G92 from a position not known yet");
          g92_[a] = pos_[static_cast<size_t>(a)] - opt_.workOffsets[coord_][a] - w->value * k;
        }
        g92Saved_[a] = g92_[a];
      }
    } else if (nonModal == 921 || nonModal == 922) {
      for (int a = 0; a < 3; ++a) {
        g92_[a] = 0;
        if (nonModal == 921) g92Saved_[a] = 0;
      }
    } else if (nonModal == 923) {
      for (int a = 0; a < 3; ++a) g92_[a] = g92Saved_[a];
    }
    if ((nonModal == 280 || nonModal == 300 || (nonModal == 530 && moves)) && result_.machineMoveLine == 0) {
      result_.machineMoveLine = b.line;
      if (!opt_.workOffsetsGiven)
        result_.warnings.push_back("line " + std::to_string(b.line) + ": " + GName(nonModal) +
                                   " moves to a machine position; without the work offsets it is read as if they were zero");
    }
    if (moves) GBUF_RETURN_IF_ERROR(Motion(b, W, motion, dwellX, nonModal == 530));
    if (m[kMStop] == 0 || m[kMStop] == 1) Add(toolpath::Stop{m[kMStop] == 1, b.message}, b.line);
    if (m[kMStop] == 2 || m[kMStop] == 30) {
      CompFlush();
      compSide_ = 0;
      result_.programEnd = true;
      ended_ = true;
    }
    if (!std::isnan(pos_[2])) maxZ_ = std::max(maxZ_, pos_[2]);
    return {};
  }

  // Target of a move: given words (G90 absolute in the active work offset, G91 incremental),
  // other axes where they are. Sets the mask of commanded axes.
  // G28/G30: with axis words, a rapid to that point (in the distance mode in force), then the
  // named axes (all, without words) rapid to the stored position, a machine position of the
  // controlled point.
  template <class WordOf>
  Status Home(const Block& b, WordOf W, const double* home) {
    uint8_t mask = 0;
    const Point3 mid = Target(b, W, nullptr, mask);
    // The intermediate point, where the tool is when no axis is named (LinuxCNC moves there too).
    Add(toolpath::Rapid{mid, mask ? mask : static_cast<uint8_t>(toolpath::kAxesXYZ)}, b.line);
    pos_ = {mid.x, mid.y, mid.z};
    const uint8_t axes = mask ? mask : static_cast<uint8_t>(toolpath::kAxesXYZ);
    std::array<double, 3> t = pos_;
    for (int a = 0; a < 3; ++a)
      if (axes & (1 << a)) {
        t[static_cast<size_t>(a)] = home[a] - (a == 2 ? tlo_ : 0.0);
        if (std::isnan(firstKnown_[a])) firstKnown_[a] = t[static_cast<size_t>(a)];
      }
    Add(toolpath::Rapid{{t[0], t[1], t[2]}, axes}, b.line);
    pos_ = t;
    return {};
  }

  // The offset from program to absolute coordinates on axis a: the work offset and G92/G52.
  double Off(int a) const { return opt_.workOffsets[coord_][a] + g92_[a]; }

  // machine: G53, the words are machine coordinates of the controlled point (the tip is the tool
  // length below it).
  template <class WordOf>
  Point3 Target(const Block& b, WordOf W, const Word* notAxis, uint8_t& mask, bool machine = false) {
    mask = 0;
    std::array<double, 3> t = pos_;
    const char letters[3] = {'X', 'Y', 'Z'};
    for (int a = 0; a < 3; ++a) {
      const Word* w = W(letters[a]);
      if (!w || w == notAxis) continue;
      mask |= static_cast<uint8_t>(1 << a);
      const double v = w->value * Scale();
      if (absolute_) {
        t[static_cast<size_t>(a)] = machine ? v - (a == 2 ? tlo_ : 0.0) : v + Off(a);
      } else {
        if (std::isnan(pos_[static_cast<size_t>(a)])) {
          result_.warnings.push_back("line " + std::to_string(b.line) + ": incremental move on " + letters[a] +
                                     " from an unknown position; assumed to start at 0");
          pos_[static_cast<size_t>(a)] = 0;
          firstKnown_[a] = 0;  // the assumed start, not the first target
        }
        t[static_cast<size_t>(a)] = pos_[static_cast<size_t>(a)] + v;
      }
      if (std::isnan(firstKnown_[a])) firstKnown_[a] = t[static_cast<size_t>(a)];
    }
    return {t[0], t[1], t[2]};
  }

  template <class WordOf>
  Status Motion(const Block& b, WordOf W, int motion, const Word* dwellX, bool machine = false) {
    uint8_t mask = 0;
    const Point3 to = Target(b, W, dwellX, mask, machine);
    const int col = b.words.front().col;
    if (motion == 0) {
      GBUF_RETURN_IF_ERROR(AddMotion(toolpath::Rapid{to, mask}, b.line, col));
    } else if (motion == 10) {
      if (!(feed_ > 0)) return Err(ErrorCode::kGcodeNoFeed, b.line, col, "G1 with no feed rate (F) set");
      GBUF_RETURN_IF_ERROR(AddMotion(toolpath::Feed{to, feed_, mask}, b.line, col));
    } else if (motion == 20 || motion == 30) {
      GBUF_RETURN_IF_ERROR(ArcMove(b, W, motion == 20, to, mask));
    } else {
      GBUF_RETURN_IF_ERROR(Cycle(b, W, motion));
      return {};
    }
    pos_ = {to.x, to.y, to.z};
    return {};
  }

  template <class WordOf>
  Status ArcMove(const Block& b, WordOf W, bool cw, const Point3& to, uint8_t mask) {
    const int col = b.words.front().col;
    if (!(feed_ > 0)) return Err(ErrorCode::kGcodeNoFeed, b.line, col, std::string(cw ? "G2" : "G3") + " with no feed rate (F) set");
    if (mask == 0) return Err(ErrorCode::kGcodeMissingWord, b.line, col, "an arc needs at least one axis word");
    for (double v : pos_)
      if (std::isnan(v)) return Err(ErrorCode::kGcodeBadValue, b.line, col, "an arc from a position not known yet");
    const toolpath::Plane plane = plane_ == 170 ? toolpath::Plane::kXY : plane_ == 180 ? toolpath::Plane::kXZ : toolpath::Plane::kYZ;
    // Offsets in the plane: G17 I J, G18 K I, G19 J K; the third is not allowed.
    const char offU = plane_ == 170 ? 'I' : plane_ == 180 ? 'K' : 'J';
    const char offV = plane_ == 170 ? 'J' : plane_ == 180 ? 'I' : 'K';
    const char offW = plane_ == 170 ? 'K' : plane_ == 180 ? 'J' : 'I';
    if (const Word* w = W(offW))
      return Err(ErrorCode::kGcodeArcGeometry, b.line, w->col,
                 std::string("word ") + offW + " is not in the plane of this arc (" + GName(plane_) + ")");
    const Point3 from{pos_[0], pos_[1], pos_[2]};
    const toolpath::PlaneCoords s = toolpath::ToPlane(from, plane), e = toolpath::ToPlane(to, plane);
    const double k = Scale();
    // LinuxCNC's radius tolerance (see the header).
    const double tAbs = inch_ ? 2 * 0.001 * std::sqrt(2.0) * gbuf::kMmPerInch : 2 * 0.01 * std::sqrt(2.0);
    toolpath::Arc a;
    a.to = to;
    a.plane = plane;
    a.clockwise = cw;
    a.feedMmPerMin = feed_;
    const Word* R = W('R');
    if (R && (W(offU) || W(offV)))
      return Err(ErrorCode::kGcodeArcGeometry, b.line, R->col, "an arc takes either R or I/J/K, not both");
    double cu, cv;
    if (R) {
      const double du = e.u - s.u, dv = e.v - s.v, d = std::hypot(du, dv);
      double r = R->value * k;
      if (d == 0)
        return Err(ErrorCode::kGcodeArcGeometry, b.line, R->col, "R-format arc whose end is its start (a full circle needs I/J/K)");
      // A radius short of half the chord by rounding only (1 µm) is a half circle; more is not.
      if (std::fabs(r) < d / 2) {
        if (d / 2 - std::fabs(r) > 0.001)
          return Err(ErrorCode::kGcodeArcGeometry, b.line, R->col,
                     "R " + gbuf::FormatFixed(std::fabs(r), 4) + " mm is shorter than half the chord (" +
                         gbuf::FormatFixed(d / 2, 4) + " mm)");
        r = std::copysign(d / 2, r);
      }
      // Centre on the perpendicular bisector; right of start→end for a short clockwise arc.
      const double h = std::sqrt(std::max(0.0, r * r - d * d / 4));
      const double side = (cw ? 1 : -1) * (r > 0 ? 1 : -1);
      cu = (s.u + e.u) / 2 + side * h * dv / d;
      cv = (s.v + e.v) / 2 - side * h * du / d;
    } else {
      if (!W(offU) && !W(offV))
        return Err(ErrorCode::kGcodeMissingWord, b.line, col, std::string("an arc needs ") + offU + "/" + offV + " or R");
      const double iu = W(offU) ? W(offU)->value * k : 0, iv = W(offV) ? W(offV)->value * k : 0;
      if (arcAbsolute_) {
        const Point3 off{Off(0), Off(1), Off(2)};
        const toolpath::PlaneCoords o = toolpath::ToPlane(off, plane);
        cu = iu + o.u;
        cv = iv + o.v;
      } else {
        cu = s.u + iu;
        cv = s.v + iv;
      }
      const double r0 = std::hypot(s.u - cu, s.v - cv), r1 = std::hypot(e.u - cu, e.v - cv);
      if (r0 == 0) return Err(ErrorCode::kGcodeArcGeometry, b.line, col, "arc of zero radius (the centre is the start)");
      const double err = std::fabs(r1 - r0), big = std::max(r0, r1);
      if (err > 100 * tAbs || (err > tAbs && err / big > 0.001))
        return Err(ErrorCode::kGcodeArcRadius, b.line, col,
                   "radius to the end " + gbuf::FormatFixed(r1, 4) + " mm differs from radius to the start " +
                       gbuf::FormatFixed(r0, 4) + " mm by " + gbuf::FormatFixed(err, 4) + " mm (tolerance " +
                       gbuf::FormatFixed(tAbs, 4) + " mm and 0.1 %)");
    }
    if (const Word* p = W('P')) {
      if (p->value < 1 || p->value != std::floor(p->value) || p->value > 1000)
        return Err(ErrorCode::kGcodeBadValue, b.line, p->col, "P (turns) must be a whole number in [1, 1000]");
      a.turns = static_cast<int>(p->value);
    }
    a.center = toolpath::FromPlane(cu, cv, s.w, plane);
    return AddMotion(a, b.line, col);
  }

  template <class WordOf>
  Status Cycle(const Block& b, WordOf W, int motion) {
    const int col = b.words.front().col;
    if (compSide_ != 0) return Err(ErrorCode::kGcodeUnsupported, b.line, col, "canned cycles with cutter compensation on");
    if (!absolute_) return Err(ErrorCode::kGcodeUnsupported, b.line, col, "canned cycles in G91 (incremental) are not supported");
    if (plane_ != 170)
      return Err(ErrorCode::kGcodeUnsupported, b.line, col, "canned cycles in " + GName(plane_) + " (only G17: drilling along Z)");
    // Entering a cycle (or changing to another) takes its words anew, as LinuxCNC requires.
    if (cycleEntered_) sticky_ = {};
    const double k = Scale();
    if (const Word* z = W('Z')) sticky_.z = z->value * k + Off(2), sticky_.hasZ = true;
    if (const Word* r = W('R')) sticky_.r = r->value * k + Off(2), sticky_.hasR = true;
    if (const Word* q = W('Q')) {
      if (!(q->value > 0)) return Err(ErrorCode::kGcodeBadValue, b.line, q->col, "G83 peck Q must be > 0");
      sticky_.q = q->value * k, sticky_.hasQ = true;
    }
    if (const Word* p = W('P')) sticky_.p = PSeconds(*p), sticky_.hasP = true;
    if (!sticky_.hasZ) return Err(ErrorCode::kGcodeMissingWord, b.line, col, GName(motion) + " needs Z (the hole bottom)");
    if (!sticky_.hasR) return Err(ErrorCode::kGcodeMissingWord, b.line, col, GName(motion) + " needs R (the retract plane)");
    if (motion == 830 && !sticky_.hasQ) return Err(ErrorCode::kGcodeMissingWord, b.line, col, "G83 needs Q (the peck)");
    if (motion == 820 && !sticky_.hasP) return Err(ErrorCode::kGcodeMissingWord, b.line, col, "G82 needs P (the dwell)");
    if (!(feed_ > 0)) return Err(ErrorCode::kGcodeNoFeed, b.line, col, GName(motion) + " with no feed rate (F) set");
    for (double v : pos_)
      if (std::isnan(v)) return Err(ErrorCode::kGcodeBadValue, b.line, col, "a drilling cycle from a position not known yet");
    if (sticky_.z > sticky_.r)
      return Err(ErrorCode::kGcodeBadValue, b.line, col, "the hole bottom Z is above the retract plane R");
    toolpath::Drill d;
    d.cycle = motion == 810 ? toolpath::DrillCycle::kDrill : motion == 820 ? toolpath::DrillCycle::kDwell : toolpath::DrillCycle::kPeck;
    d.x = W('X') ? W('X')->value * k + Off(0) : pos_[0];
    d.y = W('Y') ? W('Y')->value * k + Off(1) : pos_[1];
    d.bottomZ = sticky_.z;
    d.retractZ = sticky_.r;
    d.peckMm = motion == 830 ? sticky_.q : 0;
    d.dwellS = motion == 820 ? sticky_.p : 0;
    d.feedMmPerMin = feed_;
    d.returnToInitial = returnToInitial_;
    // The series' initial level: the Z where the first hole of a series began (LinuxCNC's
    // cycle_il). Changing from one cycle to another without G80 keeps the series, and LinuxCNC
    // then travels to the new hole at that level, in one move.
    if (!inSeries_) {
      seriesIl_ = pos_[2];
      inSeries_ = true;
    } else if (modeChanged_ && seriesIl_ >= sticky_.r && seriesIl_ != pos_[2]) {
      Add(toolpath::Rapid{{d.x, d.y, seriesIl_}}, b.line);
      pos_ = {d.x, d.y, seriesIl_};
    }
    d.initialZ = seriesIl_;
    const Point3 end = toolpath::EndOf(d, Point3{pos_[0], pos_[1], pos_[2]});
    Add(d, b.line);
    pos_ = {end.x, end.y, end.z};
    return {};
  }

  void Add(toolpath::Move m, int line) {
    if (pending_) {
      deferred_.emplace_back(std::move(m), line);  // after the compensated move it follows
      return;
    }
    Emit(std::move(m), line);
  }
  void Emit(toolpath::Move m, int line) {
    if (auto* r = std::get_if<toolpath::Rapid>(&m)) toolXY_ = {r->to.x, r->to.y};
    if (auto* f = std::get_if<toolpath::Feed>(&m)) toolXY_ = {f->to.x, f->to.y};
    if (auto* a = std::get_if<toolpath::Arc>(&m)) toolXY_ = {a->to.x, a->to.y};
    if (auto* d = std::get_if<toolpath::Drill>(&m)) toolXY_ = {d->x, d->y};
    result_.toolpath.Add(std::move(m), line);
  }

  // ---- cutter radius compensation (LinuxCNC's rules, G17) ----------------------------------
  struct V2 {
    double x = 0, y = 0;
  };
  static V2 Sub(V2 a, V2 b) { return {a.x - b.x, a.y - b.y}; }
  static V2 AddV(V2 a, V2 b) { return {a.x + b.x, a.y + b.y}; }
  static V2 Mul(V2 a, double k) { return {a.x * k, a.y * k}; }
  static double Cross(V2 a, V2 b) { return a.x * b.y - a.y * b.x; }
  static double Dot(V2 a, V2 b) { return a.x * b.x + a.y * b.y; }
  static double Len(V2 a) { return std::hypot(a.x, a.y); }
  static V2 Unit(V2 a) { const double l = Len(a); return l > 0 ? V2{a.x / l, a.y / l} : V2{0, 0}; }
  static V2 Left(V2 t) { return {-t.y, t.x}; }

  // One programmed move under compensation, waiting for the next (its end depends on it).
  struct CompMove {
    toolpath::Move move;  // as programmed (absolute coordinates)
    int line = 0, col = 0;
    V2 start, end;        // programmed XY
    V2 toolStart;         // where the tool begins it
    bool arc = false, cw = false;
    V2 centre;
    double offsetR = 0;   // the tool centre's radius on an arc
  };
  V2 Off(V2 tangent) const { return Mul(Left(tangent), compSide_ * compR_); }
  static V2 TangentAt(const CompMove& m, V2 p) {
    if (!m.arc) return Unit(Sub(m.end, m.start));
    const V2 radial = Unit(Sub(p, m.centre));
    return m.cw ? V2{radial.y, -radial.x} : V2{-radial.y, radial.x};
  }
  // Where the tool would end the move without a next one: square to it at its end.
  V2 NominalEnd(const CompMove& m) const {
    if (!m.arc) return AddV(m.end, Off(Unit(Sub(m.end, m.start))));
    return AddV(m.centre, Mul(Unit(Sub(m.end, m.centre)), m.offsetR));
  }

  template <class WordOf>
  Status CompMode(const Block& b, WordOf W, int code, int col) {
    if (code == 400) {
      CompFlush();
      compSide_ = 0;
      return {};
    }
    if (compSide_ != 0) return Err(ErrorCode::kGcodeModalConflict, b.line, col, "cutter compensation is on already (G40 first)");
    if (plane_ != 170) return Err(ErrorCode::kGcodeUnsupported, b.line, col, "cutter compensation in " + GName(plane_) + " (only G17)");
    double dia = 0;
    if (code == 411 || code == 421) {
      if (!W('D')) return Err(ErrorCode::kGcodeMissingWord, b.line, col, GName(code) + " needs D (the tool diameter)");
      dia = W('D')->value * Scale();
    } else {
      const int t = W('D') ? static_cast<int>(W('D')->value) : tool_;
      bool found = false;
      for (const auto& [n, d] : opt_.toolDiametersMm)
        if (n == t) dia = d, found = true;
      if (!found)
        return Err(ErrorCode::kGcodeBadValue, b.line, W('D') ? W('D')->col : col,
                   GName(code) + ": tool " + std::to_string(t) + " has no diameter (give the tool table)");
    }
    if (!(dia >= 0)) return Err(ErrorCode::kGcodeBadValue, b.line, col, "a negative tool diameter");
    compSide_ = code == 410 || code == 411 ? 1 : -1;
    compR_ = dia / 2;
    compEntry_ = true;
    return {};
  }

  // A motion under compensation (or not).
  Status AddMotion(toolpath::Move m, int line, int col) {
    if (compSide_ == 0 || compR_ == 0) {
      Add(std::move(m), line);
      return {};
    }
    const Point3 to = toolpath::EndOf(m, Point3{pos_[0], pos_[1], pos_[2]});
    for (double v : pos_)
      if (std::isnan(v)) return Err(ErrorCode::kGcodeBadValue, line, col, "cutter compensation from a position not known yet");
    CompMove n;
    n.move = m;
    n.line = line;
    n.col = col;
    n.start = {pos_[0], pos_[1]};
    n.end = {to.x, to.y};
    if (auto* a = std::get_if<toolpath::Arc>(&m)) {
      n.arc = true;
      n.cw = a->clockwise;
      n.centre = {a->center.x, a->center.y};
      const double r = Len(Sub(n.start, n.centre));
      n.offsetR = r + compSide_ * (n.cw ? 1 : -1) * compR_;
      if (!(n.offsetR > 0))
        return Err(ErrorCode::kGcodeArcGeometry, line, col, "the tool's radius is larger than this inside arc's (" + gbuf::FormatFixed(r, 4) + " mm)");
    }
    if (Len(Sub(n.end, n.start)) == 0 && !n.arc) {
      // Z only: it leaves X and Y where the compensated path puts them.
      if (pending_) {
        deferred_.emplace_back(std::move(m), line);
      } else {
        auto set = [&](Point3& p) { p.x = toolXY_.x, p.y = toolXY_.y; };
        if (auto* r = std::get_if<toolpath::Rapid>(&m)) set(r->to);
        if (auto* f = std::get_if<toolpath::Feed>(&m)) set(f->to);
        Emit(std::move(m), line);
      }
      return {};
    }
    if (compEntry_ || !pending_) {
      if (n.arc) return Err(ErrorCode::kGcodeUnsupported, line, col, "cutter compensation's entry move must be a line, not an arc");
      n.toolStart = toolXY_;
      n.start = toolXY_;  // the entry runs from where the tool is
      if (!(Len(Sub(n.end, n.start)) > compR_))
        return Err(ErrorCode::kGcodeBadValue, line, col, "the cutter compensation entry move is not longer than the tool radius");
      compEntry_ = false;
      pending_ = n;
      return {};
    }
    CompMove& p = *pending_;
    const V2 corner = p.end;
    const V2 t1 = TangentAt(p, p.end), t2 = TangentAt(n, n.start);
    const V2 pEnd = AddV(corner, Off(t1)), nStart = AddV(corner, Off(t2));
    double cross = Cross(t1, t2);
    const double dot = Dot(t1, t2);
    if (std::fabs(cross) < 1e-9 && dot < 0) {
      // A reversal: which side the paths part to is decided by how the arcs bend away from it
      // (the tangents a little before the corner and a little after).
      auto bend = [&](const CompMove& m, double sign) {
        return m.arc ? (m.cw ? -1.0 : 1.0) * sign / Len(Sub(m.start, m.centre)) : 0.0;
      };
      const double d = 1e-3;
      const V2 t1b = AddV(t1, Mul(Left(t1), -d * bend(p, 1))), t2b = AddV(t2, Mul(Left(t2), d * bend(n, 1)));
      cross = Cross(t1b, t2b);
    }
    V2 end = pEnd;
    bool arcRound = false;
    if (std::fabs(cross) < 1e-12 && dot > 0) {
      n.toolStart = nStart;
    } else if (compSide_ * cross < 0 || (std::fabs(cross) < 1e-15 && dot < 0)) {
      arcRound = true;  // outside: round the corner at the tool's radius
      n.toolStart = nStart;
    } else {
      // Inside: where the two offset paths cross, the one nearest the corner.
      V2 x;
      if (!Intersect(p, pEnd, n, nStart, corner, x))
        return Err(ErrorCode::kGcodeArcGeometry, n.line, n.col, "cutter compensation: the tool does not fit in this inside corner");
      end = x;
      n.toolStart = x;
    }
    EmitComp(p, end);
    if (arcRound) {
      toolpath::Arc r;
      r.to = {nStart.x, nStart.y, EndZ(p)};
      r.center = {corner.x, corner.y, 0};
      r.clockwise = compSide_ > 0;
      r.feedMmPerMin = feed_ > 0 ? feed_ : FeedOf(p.move);
      Emit(r, n.line);
    }
    FlushDeferred();
    pending_ = n;
    return {};
  }

  static double FeedOf(const toolpath::Move& m) {
    if (auto* f = std::get_if<toolpath::Feed>(&m)) return f->feedMmPerMin;
    if (auto* a = std::get_if<toolpath::Arc>(&m)) return a->feedMmPerMin;
    return 0;
  }
  static double EndZ(const CompMove& m) { return toolpath::EndOf(m.move, {}).z; }

  // The offset path of each move as a line (through a point, along a direction) or a circle.
  bool Intersect(const CompMove& p, V2 pEnd, const CompMove& n, V2 nStart, V2 corner, V2& out) const {
    std::vector<V2> cands;
    auto lineLine = [&](V2 a, V2 da, V2 b, V2 db) {
      const double den = Cross(da, db);
      if (std::fabs(den) < 1e-15) return;
      const double t = Cross(Sub(b, a), db) / den;
      cands.push_back(AddV(a, Mul(da, t)));
    };
    auto lineCircle = [&](V2 a, V2 d, V2 c, double r) {
      d = Unit(d);
      const V2 f = Sub(a, c);
      const double bq = Dot(f, d), cq = Dot(f, f) - r * r, disc = bq * bq - cq;
      if (disc < 0) return;
      const double sq = std::sqrt(disc);
      cands.push_back(AddV(a, Mul(d, -bq - sq)));
      cands.push_back(AddV(a, Mul(d, -bq + sq)));
    };
    auto circleCircle = [&](V2 c0, double r0, V2 c1, double r1) {
      const V2 d = Sub(c1, c0);
      const double l = Len(d);
      if (l == 0 || l > r0 + r1 || l < std::fabs(r0 - r1)) return;
      const double a = (r0 * r0 - r1 * r1 + l * l) / (2 * l), h = std::sqrt(std::max(0.0, r0 * r0 - a * a));
      const V2 m = AddV(c0, Mul(d, a / l)), u = Mul(Left(Unit(d)), h);
      cands.push_back(AddV(m, u));
      cands.push_back(Sub(m, u));
    };
    const V2 pDir = p.arc ? V2{} : Sub(pEnd, p.toolStart);
    const V2 nDir = n.arc ? V2{} : Sub(n.end, n.start);
    if (!p.arc && !n.arc) lineLine(p.toolStart, pDir, nStart, nDir);
    else if (!p.arc) lineCircle(p.toolStart, pDir, n.centre, n.offsetR);
    else if (!n.arc) lineCircle(nStart, nDir, p.centre, p.offsetR);
    else circleCircle(p.centre, p.offsetR, n.centre, n.offsetR);
    if (cands.empty()) return false;
    // The crossing behind the corner along the move that ends there and ahead of it along the
    // one that starts there (of two, the other lies beyond one of the moves); then the nearest.
    const V2 t1 = TangentAt(p, p.end), t2 = TangentAt(n, n.start);
    auto score = [&](V2 c) {
      const V2 d = Sub(c, corner);
      const double tol = 1e-9 * (1 + Len(d));
      return (Dot(d, t1) <= tol ? 0 : 1) + (Dot(d, t2) >= -tol ? 0 : 1);
    };
    out = cands.front();
    for (const V2& c : cands)
      if (score(c) < score(out) || (score(c) == score(out) && Len(Sub(c, corner)) < Len(Sub(out, corner)))) out = c;
    return true;
  }

  // The pending move written, ending at `end` (XY; its own Z).
  void EmitComp(const CompMove& p, V2 end) {
    toolpath::Move m = p.move;
    if (auto* r = std::get_if<toolpath::Rapid>(&m)) r->to.x = end.x, r->to.y = end.y, r->axes |= toolpath::kAxisX | toolpath::kAxisY;
    if (auto* f = std::get_if<toolpath::Feed>(&m)) f->to.x = end.x, f->to.y = end.y, f->axes |= toolpath::kAxisX | toolpath::kAxisY;
    if (auto* a = std::get_if<toolpath::Arc>(&m)) a->to.x = end.x, a->to.y = end.y;
    pending_.reset();
    Emit(std::move(m), p.line);
  }
  void FlushDeferred() {
    std::vector<std::pair<toolpath::Move, int>> d = std::move(deferred_);
    deferred_.clear();
    for (auto& [m, line] : d) {
      auto set = [&](Point3& p) { p.x = toolXY_.x, p.y = toolXY_.y; };
      if (auto* r = std::get_if<toolpath::Rapid>(&m); r && !(r->axes & (toolpath::kAxisX | toolpath::kAxisY))) set(r->to);
      if (auto* f = std::get_if<toolpath::Feed>(&m); f && !(f->axes & (toolpath::kAxisX | toolpath::kAxisY))) set(f->to);
      Emit(std::move(m), line);
    }
  }
  // G40 or the end: the last move ends square to itself at its end.
  void CompFlush() {
    if (pending_) {
      const CompMove p = *pending_;
      EmitComp(p, p.arc ? NominalEnd(p) : AddV(p.end, Off(TangentAt(p, p.end))));
    }
    FlushDeferred();
  }

  // Axes unknown at the start take the value the program first gives them (or the one an
  // incremental move from the unknown was assumed to start at).
  void Backfill() {
    toolpath::Toolpath& tp = result_.toolpath;
    double first[3];
    for (int a = 0; a < 3; ++a) first[a] = std::isnan(firstKnown_[a]) ? 0 : firstKnown_[a];
    const Point3 start = opt_.start ? *opt_.start : Point3{first[0], first[1], first[2]};
    toolpath::Toolpath out(start);
    for (size_t k = 0; k < tp.moves().size(); ++k) {
      toolpath::Move mv = tp.moves()[k];
      auto fill = [&](Point3& p) {
        if (std::isnan(p.x)) p.x = first[0];
        if (std::isnan(p.y)) p.y = first[1];
        if (std::isnan(p.z)) p.z = first[2];
      };
      if (auto* r = std::get_if<toolpath::Rapid>(&mv)) fill(r->to);
      if (auto* f = std::get_if<toolpath::Feed>(&mv)) fill(f->to);
      out.Add(std::move(mv), tp.line(k));
    }
    tp = std::move(out);
  }

  struct Sticky {
    double z = 0, r = 0, q = 0, p = 0;
    bool hasZ = false, hasR = false, hasQ = false, hasP = false;
  };

  std::string_view text_;
  std::string name_;
  const ReaderOptions& opt_;
  const Dialect* dialect_;
  ReadResult result_;
  std::array<double, 3> pos_;
  int motion_ = 800;  // LinuxCNC starts with no motion mode (G80)
  int plane_ = 170;
  int coord_ = 0;
  // returnToInitial_: LinuxCNC's interpreter starts in G99 (rs274 retracts a cycle to R when the
  // program says neither G98 nor G99: tests/postproc/post_vs_input_test.cpp); also the lower
  // retract is the one verification must assume for a controller whose default it does not know.
  bool absolute_ = true, arcAbsolute_ = false, inch_ = false, returnToInitial_ = false;
  double feed_ = 0, rpm_ = 0;
  int tool_ = -1;
  toolpath::SpindleDir spindle_ = toolpath::SpindleDir::kOff;
  Sticky sticky_;
  bool sawPercent_ = false, ended_ = false;
  bool inSeries_ = false, modeChanged_ = false, cycleEntered_ = false;
  int64_t noPoint_ = 0;
  bool coordSet_ = false, motionSet_ = false, mist_ = false, flood_ = false, toolLength_ = false;
  int motionLine_ = 0, toolLengthH_ = 0, pathMode_ = 0;
  double pathP_ = -1, pathQ_ = -1, maxZ_ = -1e300;
  double firstKnown_[3] = {kNaN, kNaN, kNaN};  // the value each axis first had (or was assumed to)
  double seriesIl_ = 0;
  // Parameters: numbered, global named, and one scope of local named ones per call level.
  std::map<int, double> num_;
  std::map<std::string, double> global_;
  std::vector<std::map<std::string, double>> locals_ = {{}};
  // Control flow (ReadGcode only: lines_ is set while Run() reads).
  const std::vector<std::string_view>* lines_ = nullptr;
  std::vector<Frame> frames_;
  std::vector<std::vector<Loop>> loops_ = {{}};
  bool skipping_ = false;
  std::string skipLabel_;
  // Offsets beyond the work offset: G92/G52 (program = absolute − work offset − g92_), the tool
  // length offset in force (mm), G28/G30 positions.
  double g92_[3] = {0, 0, 0}, g92Saved_[3] = {0, 0, 0};
  double tlo_ = 0;
  double g28_[3] = {0, 0, 0}, g30_[3] = {0, 0, 0};
  // Cutter compensation: side (+1 G41 left, −1 G42 right, 0 off), tool radius (mm), the move
  // waiting for its successor, the other moves that came after it, and where the tool is.
  int compSide_ = 0;
  double compR_ = 0;
  bool compEntry_ = false;
  std::optional<CompMove> pending_;
  std::vector<std::pair<toolpath::Move, int>> deferred_;
  V2 toolXY_{kNaN, kNaN};
};

}  // namespace

gbuf::Expected<ReadResult> ReadGcode(std::string_view text, const std::string& name, const ReaderOptions& opt) {
  Reader r(text, name, opt);
  return r.Run();
}

struct LineReader::Impl {
  Impl(const std::string& n, const ReaderOptions& o) : name(n), opt(o), reader(std::make_unique<Reader>("", name, opt)) {}
  std::string name;
  ReaderOptions opt;
  std::unique_ptr<Reader> reader;
};

LineReader::LineReader(const std::string& name, const ReaderOptions& opt) : impl_(new Impl(name, opt)) {}
LineReader::~LineReader() { delete impl_; }

gbuf::Status LineReader::Read(std::string_view line, int lineNo, std::vector<toolpath::Move>& moves) {
  // Validate-then-execute as a whole: a block that fails part-way leaves the state it found.
  Reader backup(*impl_->reader);
  gbuf::Status s = impl_->reader->Step(line, lineNo);
  if (!s.ok()) {
    impl_->reader = std::make_unique<Reader>(backup);
    moves.clear();
    return s;
  }
  moves = impl_->reader->TakeMoves();
  return s;
}

ModalState LineReader::State() const { return impl_->reader->State(); }
bool LineReader::ended() const { return impl_->reader->Ended(); }

}  // namespace postproc

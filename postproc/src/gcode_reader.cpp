#include "postproc/gcode_reader.h"

#include <array>
#include <charconv>
#include <cmath>
#include <limits>
#include <memory>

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
    case 400: return kGCutterComp;
    case 430: case 490: return kGToolLength;
    case 540: case 550: case 560: case 570: case 580: case 590: return kGCoord;
    case 610: case 611: case 640: return kGPath;
    case 980: case 990: return kGRetract;
    case 40: return kGNonModal;
    default: return -1;
  }
}

std::string RefusedG(int code) {
  switch (code) {
    case 280: case 300: return " (return to a home position the program cannot know)";
    case 530: return " (a move in machine coordinates)";
    case 410: case 420: return " (cutter radius compensation: the path must already be the tool's)";
    case 920: return " (coordinate system shift)";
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
    if (opt.start) {
      pos_ = {opt.start->x, opt.start->y, opt.start->z};
    } else {
      pos_ = {kNaN, kNaN, kNaN};
    }
  }

  gbuf::Expected<ReadResult> Run() {
    int lineNo = 0;
    size_t at = 0;
    int afterEnd = 0;
    while (at <= text_.size()) {
      const size_t nl = text_.find('\n', at);
      std::string_view line = text_.substr(at, nl == std::string_view::npos ? std::string_view::npos : nl - at);
      at = nl == std::string_view::npos ? text_.size() + 1 : nl + 1;
      ++lineNo;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (ended_) {
        for (char c : line)
          if (c != ' ' && c != '\t' && c != '%') {
            ++afterEnd;
            break;
          }
        continue;
      }
      Block b;
      b.line = lineNo;
      GBUF_RETURN_IF_ERROR(Lex(line, b));
      GBUF_RETURN_IF_ERROR(Execute(b));
    }
    result_.lines = lineNo;
    if (afterEnd > 0)
      result_.warnings.push_back(std::to_string(afterEnd) + " lines after the program end were not read");
    if (!result_.programEnd) result_.warnings.push_back("the program has no end (M2 or M30)");
    if (noPoint_ > 0)
      result_.warnings.push_back(std::to_string(noPoint_) + " coordinates have no decimal point: read as mm, but a " +
                                 dialect_->name + " control without decimal-point input reads them in least "
                                 "increments (X10 = 0.010 mm)");
    result_.inch = inch_;
    Backfill();
    return std::move(result_);
  }

  // One line for LineReader: its moves are taken out of the result afterwards.
  Status Step(std::string_view line, int lineNo) {
    if (ended_) return Err(ErrorCode::kGcodeUnsupported, lineNo, 1, "a line after the program end (M2/M30)");
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    Block b;
    b.line = lineNo;
    GBUF_RETURN_IF_ERROR(Lex(line, b));
    return Execute(b);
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

  // ---- lexing: words, comments, markers -------------------------------------------------
  Status Lex(std::string_view line, Block& b) {
    size_t i = 0;
    auto skip = [&] {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    };
    skip();
    if (i < line.size() && line[i] == '%') {
      b.percent = true;
      return {};
    }
    if (i < line.size() && line[i] == '/') ++i;  // block delete switch is off: run the block
    bool first = true;
    while (true) {
      skip();
      if (i >= line.size()) break;
      const char c = line[i];
      const int col = static_cast<int>(i) + 1;
      if (c == '(') {
        const size_t close = line.find(')', i + 1);
        const size_t nested = line.find('(', i + 1);
        if (close == std::string_view::npos)
          return Err(ErrorCode::kGcodeSyntax, b.line, col, "comment opened with '(' is never closed");
        if (nested < close) return Err(ErrorCode::kGcodeSyntax, b.line, static_cast<int>(nested) + 1, "nested comment");
        if (!b.comment.empty()) b.comment += ' ';
        b.comment += std::string(line.substr(i + 1, close - i - 1));
        i = close + 1;
        continue;
      }
      if (c == ';') {
        if (!b.comment.empty()) b.comment += ' ';
        std::string_view rest = line.substr(i + 1);
        while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
        b.comment += std::string(rest);
        break;
      }
      if (c == '#' || c == '[')
        return Err(ErrorCode::kGcodeUnsupported, b.line, col, "parameters and expressions ('#', '[') are not supported");
      if (c == '$') return Err(ErrorCode::kGcodeUnsupported, b.line, col, "grbl system commands ('$') are not G-code");
      const char L = (c >= 'a' && c <= 'z') ? static_cast<char>(c - 'a' + 'A') : c;
      if (L < 'A' || L > 'Z')
        return Err(ErrorCode::kGcodeSyntax, b.line, col, std::string("unexpected character '") + c + "'");
      ++i;
      skip();
      // Number: optional sign, digits with at most one point, at least one digit; no exponent.
      // Blanks may stand anywhere inside (RS274, as LinuxCNC reads it: "X1 0" is X10).
      std::string num;
      bool digit = false, dot = false;
      if (i < line.size() && (line[i] == '+' || line[i] == '-')) {
        if (line[i] == '-') num += '-';
        ++i;
        skip();
      }
      while (i < line.size()) {
        const char d = line[i];
        if (IsDigit(d) || (d == '.' && !dot)) {
          digit = digit || IsDigit(d);
          dot = dot || d == '.';
          num += d;
          ++i;
        } else if (d == ' ' || d == '\t') {
          ++i;
        } else {
          break;
        }
      }
      if (!digit) return Err(ErrorCode::kGcodeSyntax, b.line, col, std::string("word ") + L + " has no number");
      double v = 0;
      const auto conv = std::from_chars(num.data(), num.data() + num.size(), v);
      if (conv.ec != std::errc() || !std::isfinite(v))
        return Err(ErrorCode::kGcodeSyntax, b.line, col, std::string("the number of word ") + L + " is out of range");
      if (L == 'N') {
        if (!first) return Err(ErrorCode::kGcodeSyntax, b.line, col, "a line number (N) must come first in its block");
        first = false;
        continue;
      }
      if (L == 'O') {
        if (!b.words.empty() || b.programNumber)
          return Err(ErrorCode::kGcodeSyntax, b.line, col, "a program number (O) must come first in its block");
        b.programNumber = true;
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
        std::string_view rest = line.substr(i);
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
        const std::string_view known = "XYZIJKRFSTPQH";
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
    const bool axes = (W('X') && !dwellX) || W('Y') || W('Z');
    const int motion = g[kGMotion] >= 0 ? g[kGMotion] : motion_;
    const bool arc = motion == 20 || motion == 30;
    const bool cycle = motion >= 810 && motion <= 830;
    const bool cycleRuns = cycle && (g[kGMotion] >= 0 || axes);
    // G0/G1 alone only set the mode; G2/G3 given without axes is an error found below.
    const bool moves = (axes && motion != 800 && !cycle) || (arc && g[kGMotion] >= 0) || cycleRuns;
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
    if (g[kGPlane] >= 0) plane_ = g[kGPlane];
    if (g[kGCoord] >= 0) {
      const int c = (g[kGCoord] - 540) / 10;
      if (c != coord_ && !opt_.workOffsetsGiven)
        return Err(ErrorCode::kGcodeUnsupported, b.line, gWord[kGCoord]->col,
                   GName(g[kGCoord]) + ": its work offset lives in the controller and is not known here; "
                   "program in one coordinate system");
      coord_ = c;
      coordSet_ = true;
    }
    if (g[kGToolLength] >= 0) {
      toolLength_ = g[kGToolLength] == 430;
      toolLengthH_ = toolLength_ && W('H') ? static_cast<int>(W('H')->value) : toolLength_ ? std::max(tool_, 0) : 0;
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
    if (moves) GBUF_RETURN_IF_ERROR(Motion(b, W, motion, dwellX));
    if (m[kMStop] == 0 || m[kMStop] == 1)
      Add(toolpath::Comment{"program pause (M" + std::to_string(m[kMStop]) + ")" + (b.message.empty() ? "" : ": " + b.message)}, b.line);
    if (m[kMStop] == 2 || m[kMStop] == 30) {
      result_.programEnd = true;
      ended_ = true;
    }
    if (!std::isnan(pos_[2])) maxZ_ = std::max(maxZ_, pos_[2]);
    return {};
  }

  // Target of a move: given words (G90 absolute in the active work offset, G91 incremental),
  // other axes where they are. Sets the mask of commanded axes.
  template <class WordOf>
  Point3 Target(const Block& b, WordOf W, const Word* notAxis, uint8_t& mask) {
    mask = 0;
    std::array<double, 3> t = pos_;
    const char letters[3] = {'X', 'Y', 'Z'};
    for (int a = 0; a < 3; ++a) {
      const Word* w = W(letters[a]);
      if (!w || w == notAxis) continue;
      mask |= static_cast<uint8_t>(1 << a);
      const double v = w->value * Scale();
      if (absolute_) {
        t[static_cast<size_t>(a)] = v + opt_.workOffsets[coord_][a];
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
  Status Motion(const Block& b, WordOf W, int motion, const Word* dwellX) {
    uint8_t mask = 0;
    const Point3 to = Target(b, W, dwellX, mask);
    const int col = b.words.front().col;
    if (motion == 0) {
      Add(toolpath::Rapid{to, mask}, b.line);
    } else if (motion == 10) {
      if (!(feed_ > 0)) return Err(ErrorCode::kGcodeNoFeed, b.line, col, "G1 with no feed rate (F) set");
      Add(toolpath::Feed{to, feed_, mask}, b.line);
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
        const Point3 off{opt_.workOffsets[coord_][0], opt_.workOffsets[coord_][1], opt_.workOffsets[coord_][2]};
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
    Add(a, b.line);
    return {};
  }

  template <class WordOf>
  Status Cycle(const Block& b, WordOf W, int motion) {
    const int col = b.words.front().col;
    if (!absolute_) return Err(ErrorCode::kGcodeUnsupported, b.line, col, "canned cycles in G91 (incremental) are not supported");
    if (plane_ != 170)
      return Err(ErrorCode::kGcodeUnsupported, b.line, col, "canned cycles in " + GName(plane_) + " (only G17: drilling along Z)");
    // Entering a cycle (or changing to another) takes its words anew, as LinuxCNC requires.
    if (cycleEntered_) sticky_ = {};
    const double k = Scale();
    if (const Word* z = W('Z')) sticky_.z = z->value * k + opt_.workOffsets[coord_][2], sticky_.hasZ = true;
    if (const Word* r = W('R')) sticky_.r = r->value * k + opt_.workOffsets[coord_][2], sticky_.hasR = true;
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
    d.x = W('X') ? W('X')->value * k + opt_.workOffsets[coord_][0] : pos_[0];
    d.y = W('Y') ? W('Y')->value * k + opt_.workOffsets[coord_][1] : pos_[1];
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

  void Add(toolpath::Move m, int line) { result_.toolpath.Add(std::move(m), line); }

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

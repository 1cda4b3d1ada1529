// The simulated grbl controller's engine: serial line, RX buffer, line handling, planner and
// virtual clock. Written from grbl's documented behaviour (interface.md, commands.md), not its code.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "machines/sim/grbl_sim.h"
#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"

namespace machines::sim {

using gbuf::ErrorCode;
using gbuf::Status;
using toolpath::Point3;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Time to run `L` mm entering at vi, cruising at most vn, leaving at vo (mm/s), acceleration a:
// a trapezoid, or a triangle when L is too short to reach vn.
double Trapezoid(double L, double vi, double vn, double vo, double a) {
  if (!(L > 0)) return 0;
  vi = std::min(vi, vn);
  vo = std::min(vo, vn);
  const double up = (vn * vn - vi * vi) / (2 * a), down = (vn * vn - vo * vo) / (2 * a);
  if (up + down <= L) return (vn - vi) / a + (vn - vo) / a + (L - up - down) / vn;
  const double vp = std::sqrt(std::max({(2 * a * L + vi * vi + vo * vo) / 2, vi * vi, vo * vo}));
  return (vp - vi) / a + (vp - vo) / a;
}

std::string F3(double v) {
  char b[48];
  std::snprintf(b, sizeof b, "%.3f", std::fabs(v) < 5e-4 ? 0.0 : v);
  return b;
}
std::string F0(double v) {
  char b[48];
  std::snprintf(b, sizeof b, "%.0f", std::fabs(v) < 0.5 ? 0.0 : v);
  return b;
}

// The reader's error, as the grbl error code a real controller gives for the same fault.
int GrblCodeFor(const Status& s) {
  const std::string& m = s.message();
  auto has = [&](const char* t) { return m.find(t) != std::string::npos; };
  switch (s.code()) {
    case ErrorCode::kGcodeSyntax: return has("unexpected character") ? 1 : 2;
    case ErrorCode::kGcodeRepeatedWord: return 25;
    case ErrorCode::kGcodeModalConflict: return 21;
    case ErrorCode::kGcodeUnsupported: return 20;
    case ErrorCode::kGcodeNoFeed: return 22;
    case ErrorCode::kGcodeArcRadius: return 33;
    case ErrorCode::kGcodeArcGeometry: return has("not in the plane") ? 35 : 34;
    case ErrorCode::kGcodeMissingWord: return has("axis word") ? 26 : has("I/J") || has("J/K") || has("K/I") ? 35 : 28;
    case ErrorCode::kGcodeBadValue: return has("negative") ? 4 : has("whole number") ? 23 : 33;
    case ErrorCode::kGcodeAxesWithoutMotion: return 31;
    case ErrorCode::kGcodeUnusedWord: return 36;
    default: return 33;
  }
}

// grbl's line pre-processing: blanks and comments removed, letters upper-cased.
std::string Strip(std::string_view raw) {
  std::string out;
  bool paren = false;
  for (char c : raw) {
    if (paren) {
      paren = c != ')';
      continue;
    }
    if (c == '(') {
      paren = true;
      continue;
    }
    if (c == ';') break;
    if (c == ' ' || c == '\t' || static_cast<unsigned char>(c) < 32) continue;
    out += (c >= 'a' && c <= 'z') ? static_cast<char>(c - 32) : c;
  }
  return out;
}

// Words the strict reader executes but grbl 1.1 (default build) refuses with error:20.
bool GrblRefuses(const std::string& stripped, bool& pause) {
  pause = false;
  for (size_t i = 0; i < stripped.size(); ++i) {
    const char L = stripped[i];
    if (L != 'G' && L != 'M') continue;
    size_t j = i + 1;
    std::string num;
    while (j < stripped.size() && (std::isdigit(static_cast<unsigned char>(stripped[j])) || stripped[j] == '.')) num += stripped[j++];
    if (num.empty()) continue;
    const double v = std::atof(num.c_str());
    if (L == 'G') {
      for (double r : {43.0, 61.1, 64.0, 81.0, 82.0, 83.0, 98.0, 99.0, 90.1})
        if (std::fabs(v - r) < 1e-6) return true;
    } else {
      if (v == 6 || v == 7) return true;  // no tool change; M7 needs ENABLE_M7
      if (v == 0) pause = true;
    }
  }
  return false;
}

struct Block {
  Point3 from, to;
  double L = 0;
  double u[3] = {0, 0, 0};
  double vNom = 0;      // mm/s at 100 %
  double entryMax = 0;  // junction limit with the block before it (0: from rest)
  bool rapid = false;
  int64_t line = 0;     // sequence number of its line
  int64_t programLine = 0;  // its line among the program lines received (what faults count)
};

enum class Act { kBlocks, kSync, kDwell, kSpindle, kCoolant, kPause, kProgramEnd, kHome };

struct Action {
  Act kind = Act::kBlocks;
  std::vector<Block> blocks;
  size_t next = 0;  // blocks pushed so far
  double seconds = 0;
  toolpath::SpindleDir dir = toolpath::SpindleDir::kOff;
  double rpm = 0;
  toolpath::CoolantMode coolant = toolpath::CoolantMode::kOff;
  bool started = false;
};

struct LineRec {
  int64_t seq = 0;
  std::string raw;
  ExecutedLine trace;
  int64_t blocksLeft = 0;
  bool done = false;      // its reply went out
  bool rejected = false;  // error:N (not run)
  bool uncounted = false; // a '$' command or a check-mode line: neither run nor refused
};

}  // namespace

struct GrblEngine::Impl {
  GrblEngine& e;
  GrblSimConfig cfg;
  std::vector<Fault> faults;
  double byteS;

  // The serial line, both ways.
  struct WireByte {
    uint8_t b;
    double t;
  };
  std::deque<WireByte> wire;
  double wireFreeAt = 0;
  int64_t wireLines = 0;  // program lines whose end has arrived (for drop-bytes)
  bool wireAtLineStart = true, wireSystemLine = false;
  std::string dropHold;   // bytes of the line a drop-bytes fault waits to cut
  bool holding = false;
  std::deque<std::pair<std::string, double>> tx;
  double txFreeAt = 0;
  bool hostActive = false;
  std::string stalledRealtime;
  int64_t faultLines = 0;  // program lines received (what fault LINE numbers count)

  // RX buffer and line buffer.
  std::deque<char> rx;
  std::string lineRaw;
  int lineStripped = 0;
  bool lineParen = false, lineSemi = false, lineOverflow = false;

  // Parser.
  postproc::ReaderOptions ro;
  std::unique_ptr<postproc::LineReader> reader;
  Point3 parserPos{0, 0, 0};

  // Lines in flight and the action that blocks the protocol.
  std::deque<LineRec> recs;
  std::deque<Action> actions;
  int64_t pendingSeq = 0;  // line whose actions run (0: none)
  bool pendingActive = false;
  double dwellEnd = -1, homeEnd = -1;

  // Planner.
  std::deque<Block> planner;
  bool headActive = false;
  double headRemaining = 0, headDuration = 0, headExitV = 0, lastUpdate = 0;
  double prevExitV = 0;
  bool lastDirValid = false;
  double lastDir[3] = {0, 0, 0};
  double lastVNom = 0;
  Point3 machinePos{0, 0, 0};
  double emptySince = -1;
  bool emptyBySync = false;

  // State.
  bool checkMode = false, criticalAlarm = false, alarm = false;
  int alarmCode = 0;
  bool hold = false;
  double holdDecelEnd = -1;
  bool paused = false;  // M0
  bool homing = false;
  int ovFeed = 100, ovRapid = 100, ovSpindle = 100;
  toolpath::SpindleDir spindle = toolpath::SpindleDir::kOff;
  double spindleRpm = 0;
  bool flood = false;
  int wcoCount = 0, ovCount = 1;
  bool wantDisconnect = false;
  double wantStall = 0;
  std::map<int, std::string> settings;

  explicit Impl(GrblEngine& eng, const GrblSimConfig& c, std::vector<Fault> f)
      : e(eng), cfg(c), faults(std::move(f)), byteS(10.0 / c.baud) {
    ro.dialect = postproc::FindDialect("grbl");
    ro.workOffsetsGiven = true;  // G54..G59 all zero: the simulated machine's offsets
    NewReader();
    settings = {{0, "10"},       {1, "25"},       {2, "0"},       {3, "0"},       {4, "0"},      {5, "0"},
                {6, "0"},        {10, std::to_string(cfg.statusMask)}, {11, F3(cfg.junctionDeviationMm)},
                {12, F3(cfg.arcToleranceMm)}, {13, "0"}, {20, "0"}, {21, "0"}, {22, cfg.homingEnabled ? "1" : "0"},
                {23, "0"},       {24, "25.000"},  {25, "500.000"}, {26, "250"},   {27, "1.000"},  {30, "1000"},
                {31, "0"},       {32, "0"},       {100, "250.000"}, {101, "250.000"}, {102, "250.000"},
                {110, F3(cfg.maxRateMmPerMin)}, {111, F3(cfg.maxRateMmPerMin)}, {112, F3(cfg.maxRateMmPerMin)},
                {120, F3(cfg.accelMmPerS2)}, {121, F3(cfg.accelMmPerS2)}, {122, F3(cfg.accelMmPerS2)},
                {130, "200.000"}, {131, "200.000"}, {132, "200.000"}};
  }

  void NewReader() {
    ro.start = parserPos;
    reader = std::make_unique<postproc::LineReader>("grbl-sim", ro);
  }

  int StatusMask() const { return std::atoi(settings.at(10).c_str()); }

  // ---- output -----------------------------------------------------------------------------
  void Send(const std::string& text) {
    const std::string bytes = text + "\r\n";
    const double t = std::max(txFreeAt, e.now_) + static_cast<double>(bytes.size()) * byteS;
    txFreeAt = t;
    tx.emplace_back(bytes, t);
  }

  void Banner() {
    Send("");
    Send("Grbl " + cfg.version + " ['$' for help]");
    if (alarm) Send("[MSG:'$H'|'$X' to unlock]");
  }

  // ---- state --------------------------------------------------------------------------------
  GrblState State() const {
    if (alarm) return GrblState::kAlarm;
    if (homing) return GrblState::kHome;
    if (checkMode) return GrblState::kCheck;
    if (hold || paused) return GrblState::kHold;
    if (headActive || !planner.empty() || (pendingActive && dwellEnd >= 0)) return GrblState::kRun;
    return GrblState::kIdle;
  }
  void Sync() { e.state_ = State(); }

  double Rate() const {
    if (e.stalled_ || !headActive) return 0;
    if (hold && holdDecelEnd < 0) return 0;
    const Block& b = planner.front();
    const double ov = (b.rapid ? ovRapid : ovFeed) / 100.0;
    return hold ? ov * 0.5 : ov;  // while decelerating to the hold: half speed on average
  }

  double HeadEnd() const {
    const double r = Rate();
    return r > 0 ? e.now_ + headRemaining / r : kInf;
  }

  // Brings the executing block's progress up to now_.
  void Progress() {
    if (headActive) headRemaining = std::max(0.0, headRemaining - (e.now_ - lastUpdate) * Rate());
    lastUpdate = e.now_;
  }

  Point3 Position() const {
    if (!headActive || headDuration <= 0) return machinePos;
    const Block& b = planner.front();
    const double f = std::clamp(1 - headRemaining / headDuration, 0.0, 1.0);
    return {b.from.x + (b.to.x - b.from.x) * f, b.from.y + (b.to.y - b.from.y) * f, b.from.z + (b.to.z - b.from.z) * f};
  }

  // ---- planner ----------------------------------------------------------------------------
  void Append(Block b) {
    // Junction speed (grbl 1.1): θ between the directions, s = sin(θ/2); the entry speed is at
    // most √(a·δ·s/(1−s)); a reversal stops, a straight continuation keeps the speed.
    if (!lastDirValid) {
      b.entryMax = 0;
    } else {
      const double c = -(lastDir[0] * b.u[0] + lastDir[1] * b.u[1] + lastDir[2] * b.u[2]);
      double v;
      if (c > 0.999999) {
        v = 0;
      } else if (c < -0.999999) {
        v = kInf;
      } else {
        const double s = std::sqrt(0.5 * (1 - c));
        v = std::sqrt(cfg.accelMmPerS2 * cfg.junctionDeviationMm * s / (1 - s));
      }
      b.entryMax = std::min({v, b.vNom, lastVNom});
    }
    std::copy(b.u, b.u + 3, lastDir);
    lastDirValid = true;
    lastVNom = b.vNom;
    if (emptySince >= 0 && planner.empty() && !headActive) {
      // The planner was empty: starving unless a sync command emptied it.
      const double gap = e.now_ - emptySince;
      if (!emptyBySync && gap > 0) {
        ++e.stats_.starvations;
        e.stats_.starvedS += gap;
        e.stats_.longestStarveS = std::max(e.stats_.longestStarveS, gap);
      }
      emptySince = -1;
    }
    planner.push_back(std::move(b));
    e.stats_.maxPlannerBlocks = std::max(e.stats_.maxPlannerBlocks, static_cast<int>(planner.size()));
  }

  void StartHead() {
    Block& b = planner.front();
    // Exit speed: the machine must be able to stop by the end of the last block queued.
    double v = 0;
    for (size_t j = planner.size(); j-- > 1;) v = std::min(planner[j].entryMax, std::sqrt(v * v + 2 * cfg.accelMmPerS2 * planner[j].L));
    headExitV = planner.size() > 1 ? v : 0;
    const double entry = std::min(prevExitV, b.entryMax);
    headDuration = Trapezoid(b.L, entry, b.vNom, headExitV, cfg.accelMmPerS2);
    headRemaining = headDuration;
    headActive = true;
    lastUpdate = e.now_;
    if (e.stats_.firstBlockS < 0) e.stats_.firstBlockS = e.now_;
    // An alarm fault fires when its line starts to move.
    for (Fault& f : faults)
      if (!f.fired && f.kind == FaultKind::kAlarm && f.line == b.programLine) {
        f.fired = true;
        ++e.stats_.faultsFired;
        RaiseAlarm(f.arg > 0 ? f.arg : 1, true);
        return;
      }
    Sync();
  }

  void CompleteHead() {
    Block b = planner.front();
    planner.pop_front();
    headActive = false;
    machinePos = b.to;
    prevExitV = headExitV;
    ++e.stats_.blocksExecuted;
    e.stats_.lastBlockEndS = e.now_;
    for (LineRec& r : recs)
      if (r.seq == b.line) {
        --r.blocksLeft;
        break;
      }
    Retire();
    if (!planner.empty() && !hold) {
      StartHead();
    } else if (planner.empty()) {
      prevExitV = 0;
      lastDirValid = false;
      emptySince = e.now_;
      emptyBySync = pendingActive && !actions.empty() && actions.front().kind != Act::kBlocks;
    }
    Sync();
  }

  void Retire() {
    while (!recs.empty() && recs.front().done && recs.front().blocksLeft <= 0) {
      if (recs.front().uncounted) {
        // a system command or a line checked in check mode
      } else if (recs.front().rejected) {
        ++e.stats_.linesRejected;
      } else {
        recs.front().trace.text = recs.front().raw;
        e.trace_.push_back(std::move(recs.front().trace));
        e.executed_.push_back(std::move(recs.front().raw));
        ++e.stats_.linesExecuted;
      }
      recs.pop_front();
    }
  }

  // ---- alarms and resets --------------------------------------------------------------------
  void RaiseAlarm(int code, bool critical) {
    machinePos = Position();
    planner.clear();
    headActive = false;
    actions.clear();
    pendingActive = false;
    dwellEnd = homeEnd = -1;
    AbortLines();
    alarm = true;
    alarmCode = code;
    e.stats_.alarm = code;
    hold = paused = homing = false;
    spindle = toolpath::SpindleDir::kOff;
    flood = false;
    Send("ALARM:" + std::to_string(code));
    if (critical) {
      criticalAlarm = true;
      Send("[MSG:Reset to continue]");
    }
    emptySince = -1;
    Sync();
  }

  void AbortLines() {
    for (LineRec& r : recs)
      if (!r.rejected) ++e.stats_.linesAborted;
    recs.clear();
  }

  void SoftReset() {
    ++e.stats_.resets;
    const bool moving = headActive && (Rate() > 0 || (hold && holdDecelEnd >= 0)) ;
    const bool motion = moving || homing;
    if (motion && !alarm) {
      Progress();
      RaiseAlarm(homing ? 6 : 3, false);
    }
    machinePos = Position();
    planner.clear();
    headActive = false;
    actions.clear();
    pendingActive = false;
    dwellEnd = homeEnd = -1;
    AbortLines();
    rx.clear();
    lineRaw.clear();
    lineStripped = 0;
    lineParen = lineSemi = lineOverflow = false;
    criticalAlarm = false;
    hold = paused = homing = false;
    holdDecelEnd = -1;
    checkMode = false;
    ovFeed = ovRapid = ovSpindle = 100;
    spindle = toolpath::SpindleDir::kOff;
    flood = false;
    prevExitV = 0;
    lastDirValid = false;
    emptySince = -1;
    parserPos = machinePos;
    NewReader();
    wcoCount = 0;
    ovCount = 1;
    Banner();
    Sync();
  }

  // ---- real-time commands -------------------------------------------------------------------
  void Realtime(uint8_t b) {
    ++e.stats_.realtimeBytes;
    if (b == 0x18) {
      SoftReset();
      return;
    }
    if (criticalAlarm) return;  // only a reset is heard
    switch (b) {
      case '?':
        if (!homing) StatusReport();
        break;
      case '!':
        if (!hold && !alarm && !checkMode) {
          Progress();
          hold = true;
          // Deceleration from the current speed at the machine's acceleration.
          if (headActive) {
            const Block& h = planner.front();
            holdDecelEnd = e.now_ + h.vNom * (h.rapid ? ovRapid : ovFeed) / 100.0 / cfg.accelMmPerS2;
          } else {
            holdDecelEnd = -1;
          }
          Sync();
        }
        break;
      case '~':
        if (hold && holdDecelEnd < 0) {
          Progress();
          hold = false;
          if (!headActive && !planner.empty()) StartHead();
          Sync();
        } else if (paused) {
          paused = false;
          Sync();
        }
        break;
      default: {
        Progress();
        auto clamp = [](int v, int lo, int hi) { return std::clamp(v, lo, hi); };
        switch (b) {
          case 0x90: ovFeed = 100; break;
          case 0x91: ovFeed = clamp(ovFeed + 10, 10, 200); break;
          case 0x92: ovFeed = clamp(ovFeed - 10, 10, 200); break;
          case 0x93: ovFeed = clamp(ovFeed + 1, 10, 200); break;
          case 0x94: ovFeed = clamp(ovFeed - 1, 10, 200); break;
          case 0x95: ovRapid = 100; break;
          case 0x96: ovRapid = 50; break;
          case 0x97: ovRapid = 25; break;
          case 0x99: ovSpindle = 100; break;
          case 0x9A: ovSpindle = clamp(ovSpindle + 10, 10, 200); break;
          case 0x9B: ovSpindle = clamp(ovSpindle - 10, 10, 200); break;
          case 0x9C: ovSpindle = clamp(ovSpindle + 1, 10, 200); break;
          case 0x9D: ovSpindle = clamp(ovSpindle - 1, 10, 200); break;
          default: return;  // other extended bytes: ignored, as grbl ignores unknown ones
        }
        ovCount = 0;  // an override change shows in the next report
      }
    }
  }

  void StatusReport() {
    ++e.stats_.statusReports;
    const GrblState st = State();
    std::string s = "<";
    s += GrblStateName(st);
    if (st == GrblState::kHold) s += hold && holdDecelEnd >= 0 ? ":1" : ":0";
    const Point3 p = Position();
    const int mask = StatusMask();
    s += (mask & 1) ? "|MPos:" : "|WPos:";
    s += F3(p.x) + "," + F3(p.y) + "," + F3(p.z);
    if (mask & 2) {
      const int used = static_cast<int>(planner.size());
      s += "|Bf:" + std::to_string(cfg.plannerBlocks - used) + "," + std::to_string(cfg.rxBufferBytes - static_cast<int>(rx.size()));
    }
    double feed = 0;
    if (headActive && Rate() > 0) {
      const Block& b = planner.front();
      feed = b.vNom * 60 * (b.rapid ? ovRapid : ovFeed) / 100.0;
    }
    const double rpm = spindle == toolpath::SpindleDir::kOff ? 0 : spindleRpm * ovSpindle / 100.0;
    s += "|FS:" + F0(feed) + "," + F0(rpm);
    const bool busy = st == GrblState::kRun || st == GrblState::kHold || st == GrblState::kJog || st == GrblState::kHome;
    if (wcoCount <= 0) {
      s += "|WCO:0.000,0.000,0.000";
      wcoCount = busy ? 30 : 10;
      if (ovCount <= 0) ovCount = 1;  // delayed one report
    } else if (ovCount <= 0) {
      s += "|Ov:" + std::to_string(ovFeed) + "," + std::to_string(ovRapid) + "," + std::to_string(ovSpindle);
      std::string a;
      if (spindle == toolpath::SpindleDir::kCw) a += 'S';
      if (spindle == toolpath::SpindleDir::kCcw) a += 'C';
      if (flood) a += 'F';
      if (!a.empty()) s += "|A:" + a;
      ovCount = busy ? 20 : 10;
    }
    --wcoCount;
    --ovCount;
    s += ">";
    Send(s);
  }

  // ---- bytes arriving -----------------------------------------------------------------------
  void Arrive(uint8_t b) {
    ++e.stats_.bytesReceived;
    if (IsRealtimeByte(b)) {
      // A frozen controller's serial interrupt still flags real-time commands; they act when it
      // wakes.
      if (e.stalled_) {
        stalledRealtime += static_cast<char>(b);
      } else {
        Realtime(b);
      }
      return;
    }
    // drop-bytes: the bytes of the chosen line wait here until its line end, then lose N. Lines
    // are counted as faults count them: the host's '$' commands do not count.
    const bool eol = b == '\n' || b == '\r';
    if (wireAtLineStart && b != ' ' && b != '\t' && !eol) {
      wireAtLineStart = false;
      wireSystemLine = b == '$';
    }
    for (Fault& f : faults) {
      if (wireSystemLine || f.fired || f.kind != FaultKind::kDropBytes || wireLines + 1 != f.line) continue;
      dropHold += static_cast<char>(b);
      if (eol) {
        f.fired = true;
        ++e.stats_.faultsFired;
        const size_t n = std::min(dropHold.size(), static_cast<size_t>(std::max(1, f.arg)));
        e.stats_.bytesDropped += static_cast<int64_t>(n);
        dropHold.resize(dropHold.size() - n);
        ++wireLines;
        wireAtLineStart = true;
        for (char c : dropHold) ToRx(static_cast<uint8_t>(c));
        dropHold.clear();
      }
      return;
    }
    if (eol) {
      if (!wireSystemLine) ++wireLines;  // an empty line counts too, as the parser counts it
      wireAtLineStart = true;
      wireSystemLine = false;
    }
    ToRx(b);
  }

  void ToRx(uint8_t b) {
    if (static_cast<int>(rx.size()) >= cfg.rxBufferBytes) {
      ++e.stats_.bytesDropped;  // the ring buffer is full: the byte is lost, as on the board
      return;
    }
    rx.push_back(static_cast<char>(b));
    e.stats_.maxRxBytes = std::max(e.stats_.maxRxBytes, static_cast<int>(rx.size()));
  }

  // ---- the protocol loop ----------------------------------------------------------------------
  void Protocol() {
    while (!e.stalled_ && !criticalAlarm) {
      if (pendingActive) {
        if (!RunActions()) return;
        continue;
      }
      if (homing) return;
      if (rx.empty()) return;
      const char c = rx.front();
      rx.pop_front();
      if (c == '\n' || c == '\r') {
        std::string raw;
        raw.swap(lineRaw);
        const bool overflow = lineOverflow;
        lineStripped = 0;
        lineParen = lineSemi = lineOverflow = false;
        Line(raw, overflow);
        if (wantStall > 0) return;
        continue;
      }
      lineRaw += c;
      if (lineSemi) continue;
      if (lineParen) {
        lineParen = c != ')';
        continue;
      }
      if (c == '(') {
        lineParen = true;
      } else if (c == ';') {
        lineSemi = true;
      } else if (c != ' ' && c != '\t') {
        if (++lineStripped >= cfg.lineChars + 1) lineOverflow = true;
      }
    }
  }

  // One line has arrived complete.
  void Line(std::string raw, bool overflow) {
    const int64_t seq = ++e.stats_.linesReceived;
    // Faults count the lines a program sends: the host's own '$' commands do not count.
    const std::string stripped0 = Strip(raw);
    const bool system = !stripped0.empty() && stripped0[0] == '$';
    if (!system) ++faultLines;
    for (Fault& f : faults) {
      if (system || f.fired || f.line != faultLines) continue;
      if (f.kind == FaultKind::kStall) {
        f.fired = true;
        ++e.stats_.faultsFired;
        wantStall = f.seconds > 0 ? f.seconds : 10;
        e.stalled_ = true;
        // The line is read after the stall: put it back.
        --e.stats_.linesReceived;
        --faultLines;
        f.line = -1;  // fired; the re-read must not fire it again
        rx.push_front('\n');
        for (auto it = raw.rbegin(); it != raw.rend(); ++it) rx.push_front(*it);
        return;
      }
      if (f.kind == FaultKind::kDisconnect) {
        f.fired = true;
        ++e.stats_.faultsFired;
        wantDisconnect = true;
      }
      if (f.kind == FaultKind::kError) {
        f.fired = true;
        ++e.stats_.faultsFired;
        Reject(seq, std::move(raw), f.arg > 0 ? f.arg : 20);
        return;
      }
    }
    const std::string& stripped = stripped0;
    if (overflow) return Reject(seq, std::move(raw), 11);
    if (stripped.empty()) return Accept(seq, std::move(raw));
    if (stripped[0] == '$') return SystemCommand(seq, std::move(raw), stripped);
    if (alarm) return Reject(seq, std::move(raw), 9);
    bool pause = false;
    if (GrblRefuses(stripped, pause)) return Reject(seq, std::move(raw), 20);
    std::vector<toolpath::Move> moves;
    if (Status s = reader->Read(raw, static_cast<int>(seq), moves); !s.ok()) return Reject(seq, std::move(raw), GrblCodeFor(s));
    const bool ended = reader->ended();
    const postproc::ModalState ms = reader->State();
    parserPos = ms.pos;
    if (checkMode) {
      if (ended) NewReader();
      return Accept(seq, std::move(raw));
    }
    // The line's actions, in execution order.
    std::vector<Action> acts;
    Point3 cur = LastTarget();
    for (const toolpath::Move& m : moves) {
      if (std::holds_alternative<toolpath::Drill>(m)) return Reject(seq, std::move(raw), 20);
      if (auto* r = std::get_if<toolpath::Rapid>(&m)) {
        AddBlock(acts, cur, r->to, 0, true, seq);
        cur = r->to;
      } else if (auto* f = std::get_if<toolpath::Feed>(&m)) {
        AddBlock(acts, cur, f->to, f->feedMmPerMin, false, seq);
        cur = f->to;
      } else if (auto* a = std::get_if<toolpath::Arc>(&m)) {
        // grbl's mc_arc: floor(½·|θ|·r / √(tol·(2r − tol))) segments, at least one.
        const toolpath::PlaneCoords ps = toolpath::ToPlane(cur, a->plane), pc = toolpath::ToPlane(a->center, a->plane);
        const double r = std::hypot(ps.u - pc.u, ps.v - pc.v), tol = cfg.arcToleranceMm;
        const double segs = r > 0.5 * tol ? std::floor(0.5 * toolpath::ArcSweep(cur, *a) * r / std::sqrt(tol * (2 * r - tol))) : 1;
        Point3 p = cur;
        for (const Point3& q : toolpath::ArcPointsN(cur, *a, static_cast<int>(std::clamp(segs, 1.0, 1e6)))) {
          AddBlock(acts, p, q, a->feedMmPerMin, false, seq);
          p = q;
        }
        cur = a->to;
      } else if (auto* d = std::get_if<toolpath::Dwell>(&m)) {
        Action x;
        x.kind = Act::kDwell;
        x.seconds = d->seconds;
        acts.push_back(std::move(x));
      } else if (auto* sp = std::get_if<toolpath::Spindle>(&m)) {
        Action x;
        x.kind = Act::kSpindle;
        x.dir = sp->dir;
        x.rpm = sp->rpm;
        acts.push_back(std::move(x));
      } else if (auto* co = std::get_if<toolpath::Coolant>(&m)) {
        Action x;
        x.kind = Act::kCoolant;
        x.coolant = co->mode;
        acts.push_back(std::move(x));
      }
    }
    if (pause) {
      Action x;
      x.kind = Act::kPause;
      acts.push_back(std::move(x));
    }
    if (ended) {
      Action x;
      x.kind = Act::kProgramEnd;
      acts.push_back(std::move(x));
      NewReader();
    }
    LineRec rec;
    rec.seq = seq;
    rec.raw = std::move(raw);
    rec.trace.end = ms.pos;
    rec.trace.feedMmPerMin = ms.feedMmPerMin;
    rec.trace.rpm = ms.rpm;
    rec.trace.spindle = ms.spindle;
    rec.trace.flood = ms.flood;
    rec.trace.inch = ms.inch;
    rec.trace.absolute = ms.absolute;
    rec.trace.plane = ms.plane;
    rec.trace.motion = ms.motion;
    for (const Action& a : acts) rec.blocksLeft += static_cast<int64_t>(a.blocks.size());
    recs.push_back(std::move(rec));
    if (acts.empty()) {
      recs.back().done = true;
      Send("ok");
      Retire();
      return;
    }
    for (Action& a : acts) actions.push_back(std::move(a));
    pendingSeq = seq;
    pendingActive = true;
  }

  Point3 LastTarget() const {
    if (!planner.empty()) return planner.back().to;
    return machinePos;
  }

  void AddBlock(std::vector<Action>& acts, const Point3& a, const Point3& b, double feed, bool rapid, int64_t seq) {
    Block bl;
    bl.from = a;
    bl.to = b;
    const double d[3] = {b.x - a.x, b.y - a.y, b.z - a.z};
    bl.L = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(bl.L > 1e-9)) return;  // no steps: grbl plans nothing
    for (int i = 0; i < 3; ++i) bl.u[i] = d[i] / bl.L;
    const double vmax = cfg.maxRateMmPerMin / 60.0;
    bl.vNom = rapid || !(feed > 0) ? vmax : std::min(feed / 60.0, vmax);
    bl.rapid = rapid;
    bl.line = seq;
    bl.programLine = faultLines;
    if (acts.empty() || acts.back().kind != Act::kBlocks) acts.push_back(Action{});
    acts.back().blocks.push_back(bl);
  }

  // Runs the pending line's actions; false while blocked.
  bool RunActions() {
    while (!actions.empty()) {
      Action& a = actions.front();
      if (a.kind == Act::kBlocks) {
        while (a.next < a.blocks.size() && static_cast<int>(planner.size()) < cfg.plannerBlocks) Append(a.blocks[a.next++]);
        if (a.next < a.blocks.size()) return false;  // planner full: wait for a block to finish
        actions.pop_front();
        continue;
      }
      // Everything else waits for the planner to empty (grbl's protocol_buffer_synchronize).
      if (headActive || !planner.empty()) {
        if (!headActive && !hold) StartHead();  // the cycle starts when the parser waits on it
        return false;
      }
      if (a.kind == Act::kDwell) {
        if (dwellEnd < 0) {
          dwellEnd = e.now_ + a.seconds;
          Sync();
        }
        if (e.now_ < dwellEnd) return false;
        dwellEnd = -1;
      } else if (a.kind == Act::kSpindle) {
        spindle = a.dir;
        spindleRpm = a.rpm;
      } else if (a.kind == Act::kCoolant) {
        flood = a.coolant == toolpath::CoolantMode::kFlood;
      } else if (a.kind == Act::kPause) {
        // M0: the program pauses (Hold:0) until cycle start ('~').
        if (!a.started) {
          a.started = true;
          paused = true;
          Sync();
        }
        if (paused) return false;
      } else if (a.kind == Act::kProgramEnd) {
        spindle = toolpath::SpindleDir::kOff;
        flood = false;
        Send("[MSG:Pgm End]");
      }
      actions.pop_front();
    }
    // The line is done.
    pendingActive = false;
    for (LineRec& r : recs)
      if (r.seq == pendingSeq) r.done = true;
    Send("ok");
    Retire();
    Sync();
    return true;
  }

  void Accept(int64_t seq, std::string raw) {
    LineRec rec;
    rec.seq = seq;
    rec.raw = std::move(raw);
    const postproc::ModalState ms = reader->State();
    rec.trace.end = ms.pos;
    rec.trace.feedMmPerMin = ms.feedMmPerMin;
    rec.trace.rpm = ms.rpm;
    rec.trace.spindle = ms.spindle;
    rec.trace.flood = ms.flood;
    rec.trace.inch = ms.inch;
    rec.trace.absolute = ms.absolute;
    rec.trace.plane = ms.plane;
    rec.trace.motion = ms.motion;
    rec.done = true;
    rec.rejected = checkMode;  // check mode runs nothing
    rec.uncounted = checkMode;
    if (checkMode) ++e.stats_.linesChecked;
    recs.push_back(std::move(rec));
    Send("ok");
    Retire();
  }

  void Reject(int64_t seq, std::string raw, int code) {
    LineRec rec;
    rec.seq = seq;
    rec.raw = std::move(raw);
    rec.done = true;
    rec.rejected = true;
    recs.push_back(std::move(rec));
    Send("error:" + std::to_string(code));
    Retire();
  }

  void SystemCommand(int64_t seq, std::string raw, const std::string& cmd) {
    const GrblState st = State();
    const bool idleish = st == GrblState::kIdle || st == GrblState::kAlarm || st == GrblState::kCheck;
    auto ok = [&] {
      LineRec rec;
      rec.seq = seq;
      rec.raw = raw;
      rec.done = true;
      rec.rejected = true;  // a system command is not a program line that ran
      rec.uncounted = true;
      recs.push_back(std::move(rec));
      Send("ok");
      Retire();
    };
    if (cmd == "$G") {
      const postproc::ModalState m = reader->State();
      std::string g = "[GC:G" + std::to_string(m.motion == 800 ? 80 : m.motion / 10) + " G" + std::to_string(54 + m.coord) +
                      " G" + std::to_string(m.plane) + (m.inch ? " G20" : " G21") + (m.absolute ? " G90" : " G91") +
                      " G94 " + (spindle == toolpath::SpindleDir::kCw ? "M3" : spindle == toolpath::SpindleDir::kCcw ? "M4" : "M5") +
                      (flood ? " M8" : " M9") + " T" + std::to_string(std::max(0, m.tool)) + " F" + F0(m.feedMmPerMin) +
                      " S" + F0(m.rpm) + "]";
      Send(g);
      return ok();
    }
    if (!idleish) return Reject(seq, std::move(raw), 8);
    if (cmd == "$" ) {
      Send("[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]");
      return ok();
    }
    if (cmd == "$$") {
      for (const auto& [k, v] : settings) Send("$" + std::to_string(k) + "=" + v);
      return ok();
    }
    if (cmd == "$#") {
      for (int i = 54; i <= 59; ++i) Send("[G" + std::to_string(i) + ":0.000,0.000,0.000]");
      Send("[G28:0.000,0.000,0.000]");
      Send("[G30:0.000,0.000,0.000]");
      Send("[G92:0.000,0.000,0.000]");
      Send("[TLO:0.000]");
      Send("[PRB:0.000,0.000,0.000:0]");
      return ok();
    }
    if (cmd == "$I") {
      Send("[VER:" + cfg.version + ".20190830:gbcam simulator]");
      Send("[OPT:V," + std::to_string(cfg.plannerBlocks) + "," + std::to_string(cfg.rxBufferBytes + 1) + "]");
      return ok();
    }
    if (cmd == "$N") {
      Send("$N0=");
      Send("$N1=");
      return ok();
    }
    if (cmd == "$X") {
      if (alarm) {
        alarm = false;
        Send("[MSG:Caution: Unlocked]");
        Sync();
      }
      return ok();
    }
    if (cmd == "$H") {
      if (!cfg.homingEnabled) return Reject(seq, std::move(raw), 5);
      homing = true;
      alarm = false;
      homeEnd = e.now_ + cfg.homingS;
      LineRec rec;
      rec.seq = seq;
      rec.raw = raw;
      rec.rejected = true;
      rec.uncounted = true;
      recs.push_back(std::move(rec));
      Sync();
      return;
    }
    if (cmd == "$C") {
      if (alarm) return Reject(seq, std::move(raw), 9);
      if (!checkMode) {
        checkMode = true;
        Send("[MSG:Enabled]");
        ok();
      } else {
        Send("[MSG:Disabled]");
        ok();
        SoftReset();  // grbl resets itself to restore the parser
      }
      Sync();
      return;
    }
    if (cmd.size() > 1 && cmd[1] >= '0' && cmd[1] <= '9') {
      const size_t eq = cmd.find('=');
      if (eq == std::string::npos) return Reject(seq, std::move(raw), 3);
      const int key = std::atoi(cmd.substr(1, eq - 1).c_str());
      if (!settings.count(key) || eq + 1 >= cmd.size()) return Reject(seq, std::move(raw), 3);
      settings[key] = cmd.substr(eq + 1);
      return ok();
    }
    return Reject(seq, std::move(raw), 3);
  }

  void FinishHoming() {
    homing = false;
    homeEnd = -1;
    machinePos = parserPos = {0, 0, 0};
    NewReader();
    for (LineRec& r : recs) r.done = true;
    Send("ok");
    Retire();
    Sync();
  }

  // ---- time -----------------------------------------------------------------------------
  double NextEvent() const {
    double t = kInf;
    if (!wire.empty()) t = std::min(t, wire.front().t);
    if (e.stalled_) return t;
    if (headActive) t = std::min(t, HeadEnd());
    if (hold && holdDecelEnd >= 0) t = std::min(t, holdDecelEnd);
    if (dwellEnd >= 0) t = std::min(t, dwellEnd);
    if (homeEnd >= 0) t = std::min(t, homeEnd);
    return t;
  }

  void MaybeStartCycle() {
    // grbl starts the cycle when the planner is full or no more serial data waits.
    if (!headActive && !planner.empty() && !hold && !criticalAlarm && !e.stalled_ &&
        (static_cast<int>(planner.size()) >= cfg.plannerBlocks || rx.empty()))
      StartHead();
  }

  void Advance(double t) {
    if (!e.stalled_) {
      // Woken from a stall: the real-time commands it heard, then whatever waits in RX.
      std::string rt;
      rt.swap(stalledRealtime);
      for (char c : rt) Realtime(static_cast<uint8_t>(c));
      Protocol();
      MaybeStartCycle();
    }
    while (true) {
      const double te = NextEvent();
      if (te > t) break;
      e.now_ = std::max(e.now_, te);
      Progress();
      while (!wire.empty() && wire.front().t <= e.now_) {
        const uint8_t b = wire.front().b;
        wire.pop_front();
        Arrive(b);
        Protocol();
      }
      if (headActive && headRemaining <= 1e-12 && !e.stalled_) CompleteHead();
      if (hold && holdDecelEnd >= 0 && e.now_ >= holdDecelEnd) {
        holdDecelEnd = -1;
        Sync();
      }
      if (homeEnd >= 0 && e.now_ >= homeEnd) FinishHoming();
      Protocol();
      MaybeStartCycle();
    }
    if (t > e.now_) {
      e.now_ = t;
      Progress();
    }
    e.stats_.virtualS = e.now_;
    Sync();
  }
};

gbuf::Expected<Fault> ParseFault(const std::string& spec) {
  auto bad = [&](const std::string& why) {
    return Status(ErrorCode::kInvalidArgument,
                  "--fault '" + spec + "': " + why +
                      " (drop-bytes:LINE[:N], alarm:LINE[:CODE], error:LINE[:CODE], disconnect:LINE, stall:LINE[:SECONDS])");
  };
  const size_t c1 = spec.find(':');
  if (c1 == std::string::npos) return bad("no line");
  const std::string kind = spec.substr(0, c1);
  Fault f;
  if (kind == "drop-bytes") f.kind = FaultKind::kDropBytes;
  else if (kind == "alarm") f.kind = FaultKind::kAlarm;
  else if (kind == "error") f.kind = FaultKind::kError;
  else if (kind == "disconnect") f.kind = FaultKind::kDisconnect;
  else if (kind == "stall") f.kind = FaultKind::kStall;
  else return bad("unknown kind '" + kind + "'");
  const size_t c2 = spec.find(':', c1 + 1);
  const std::string line = spec.substr(c1 + 1, c2 == std::string::npos ? std::string::npos : c2 - c1 - 1);
  char* end = nullptr;
  const long long n = std::strtoll(line.c_str(), &end, 10);
  if (line.empty() || *end || n < 1) return bad("LINE must be a whole number >= 1");
  f.line = n;
  if (c2 != std::string::npos) {
    const std::string arg = spec.substr(c2 + 1);
    const double v = std::strtod(arg.c_str(), &end);
    if (arg.empty() || *end || !(v > 0) || !std::isfinite(v)) return bad("the argument must be a number > 0");
    if (f.kind == FaultKind::kDisconnect) return bad("disconnect takes no argument");
    if (f.kind == FaultKind::kStall) {
      f.seconds = v;
    } else {
      if (v != std::floor(v) || v > 255) return bad("the argument must be a whole number in 1..255");
      f.arg = static_cast<int>(v);
    }
  }
  return f;
}

GrblEngine::GrblEngine(const GrblSimConfig& cfg, std::vector<Fault> faults)
    : impl_(std::make_unique<Impl>(*this, cfg, std::move(faults))) {}
GrblEngine::~GrblEngine() = default;

void GrblEngine::PowerUp(double t) {
  now_ = t;
  impl_->alarm = impl_->cfg.homingEnabled;
  impl_->Banner();
  impl_->Sync();
}

void GrblEngine::HostWrite(std::string_view bytes, double t) {
  impl_->hostActive = true;
  for (char c : bytes) {
    const double arrive = std::max(impl_->wireFreeAt, t) + impl_->byteS;
    impl_->wireFreeAt = arrive;
    impl_->wire.push_back({static_cast<uint8_t>(c), arrive});
  }
}

void GrblEngine::AdvanceTo(double t) { impl_->Advance(t); }
double GrblEngine::NextEventTime() const { return impl_->NextEvent(); }

std::string GrblEngine::TakeOutput(double t) {
  std::string out;
  while (!impl_->tx.empty() && impl_->tx.front().second <= t) {
    out += impl_->tx.front().first;
    impl_->tx.pop_front();
  }
  return out;
}

double GrblEngine::NextOutputTime() const { return impl_->tx.empty() ? kInf : impl_->tx.front().second; }

void GrblEngine::HostDisconnected(double t) {
  (void)t;
  // Bytes the host wrote before it went arrive (a socket delivers what was sent before its FIN);
  // replies have nobody to go to.
  impl_->tx.clear();
  impl_->txFreeAt = now_;
  impl_->hostActive = false;
}

bool GrblEngine::WaitingOnHost(double now, double until) const {
  const Impl& m = *impl_;
  if (!m.hostActive || stalled_ || m.criticalAlarm || m.alarm || m.checkMode || m.hold || m.paused) return false;
  // The host owes bytes when everything it was told has reached it and the controller has no
  // whole line left to parse: every line it sent was answered, so a host with lines left can
  // send one (its count of bytes in flight is at most a partial line's).
  if (!m.wire.empty() || !m.tx.empty() || m.pendingActive) return false;
  if (std::find(m.rx.begin(), m.rx.end(), '\n') != m.rx.end() || std::find(m.rx.begin(), m.rx.end(), '\r') != m.rx.end())
    return false;
  if (!m.headActive) return false;  // nothing runs: nothing to starve
  // When would the planner be empty?
  double dry = m.HeadEnd();
  for (size_t i = 1; i < m.planner.size(); ++i) dry += m.planner[i].L / m.planner[i].vNom;
  return dry < until + (m.cfg.lineChars + 2) * m.byteS && now <= dry;
}

bool GrblEngine::TakeDisconnectRequest() {
  const bool d = impl_->wantDisconnect;
  impl_->wantDisconnect = false;
  return d;
}

double GrblEngine::TakeStallRequest() {
  const double s = impl_->wantStall;
  impl_->wantStall = 0;
  return s;
}

toolpath::Point3 GrblEngine::position() const { return impl_->Position(); }

}  // namespace machines::sim

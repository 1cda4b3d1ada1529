#include "machines/grbl.h"

#include <charconv>
#include <cmath>

namespace machines {

using gbuf::ErrorCode;
using gbuf::Status;

bool IsRealtimeByte(uint8_t b) { return b == '?' || b == '!' || b == '~' || b == 0x18 || b >= 0x80; }

const char* GrblStateName(GrblState s) {
  switch (s) {
    case GrblState::kIdle: return "Idle";
    case GrblState::kRun: return "Run";
    case GrblState::kHold: return "Hold";
    case GrblState::kJog: return "Jog";
    case GrblState::kAlarm: return "Alarm";
    case GrblState::kDoor: return "Door";
    case GrblState::kCheck: return "Check";
    case GrblState::kHome: return "Home";
    case GrblState::kSleep: return "Sleep";
    case GrblState::kUnknown: break;
  }
  return "Unknown";
}

namespace {

bool ParseDouble(std::string_view s, double& out) {
  if (s.empty()) return false;
  const char* b = s.data();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}

template <class T>
bool ParseIntT(std::string_view s, T& out) {
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// "a,b,c": the first n comma-separated values (grbl with a fourth axis prints four positions:
// the extra ones are ignored). False when fewer than n or one is not a number.
bool ParseVector(std::string_view s, double* out, int n) {
  for (int i = 0; i < n; ++i) {
    const size_t comma = s.find(',');
    if (comma == std::string_view::npos && i < n - 1) return false;
    if (!ParseDouble(s.substr(0, comma), out[i])) return false;
    s = comma == std::string_view::npos ? std::string_view() : s.substr(comma + 1);
  }
  return true;
}

GrblState StateFromName(std::string_view n) {
  const std::pair<std::string_view, GrblState> kStates[] = {
      {"Idle", GrblState::kIdle}, {"Run", GrblState::kRun},     {"Hold", GrblState::kHold},
      {"Jog", GrblState::kJog},   {"Alarm", GrblState::kAlarm}, {"Door", GrblState::kDoor},
      {"Check", GrblState::kCheck}, {"Home", GrblState::kHome}, {"Sleep", GrblState::kSleep}};
  for (const auto& [name, s] : kStates)
    if (n == name) return s;
  return GrblState::kUnknown;
}

}  // namespace

Status ParseStatusReport(std::string_view line, StatusReport& out) {
  auto bad = [&](const std::string& why) {
    return Status(ErrorCode::kProtocol, "status report '" + std::string(line) + "': " + why);
  };
  if (line.size() < 2 || line.front() != '<' || line.back() != '>') return bad("not enclosed in <>");
  std::string_view body = line.substr(1, line.size() - 2);
  StatusReport r;
  bool sawPos = false;
  int field = 0;
  while (true) {
    const size_t bar = body.find('|');
    const std::string_view f = body.substr(0, bar);
    if (field == 0) {
      const size_t colon = f.find(':');
      r.state = StateFromName(f.substr(0, colon));
      if (r.state == GrblState::kUnknown) return bad("unknown state '" + std::string(f.substr(0, colon)) + "'");
      if (colon != std::string_view::npos && !ParseIntT(f.substr(colon + 1), r.subState))
        return bad("bad sub-state '" + std::string(f.substr(colon + 1)) + "'");
    } else {
      const size_t colon = f.find(':');
      if (colon == std::string_view::npos) return bad("field '" + std::string(f) + "' has no ':'");
      const std::string_view key = f.substr(0, colon), val = f.substr(colon + 1);
      if (key == "MPos" || key == "WPos") {
        if (!ParseVector(val, r.pos, 3)) return bad("bad position '" + std::string(val) + "'");
        r.machinePos = key == "MPos";
        sawPos = true;
      } else if (key == "WCO") {
        if (!ParseVector(val, r.wco, 3)) return bad("bad WCO '" + std::string(val) + "'");
        r.hasWco = true;
      } else if (key == "Bf") {
        const size_t c = val.find(',');
        if (c == std::string_view::npos || !ParseIntT(val.substr(0, c), r.plannerFree) ||
            !ParseIntT(val.substr(c + 1), r.rxFree) || r.plannerFree < 0 || r.rxFree < 0)  // free counts (grbl_fuzz)
          return bad("bad Bf '" + std::string(val) + "'");
        r.hasBuffer = true;
      } else if (key == "Ln") {
        if (!ParseIntT(val, r.line)) return bad("bad Ln '" + std::string(val) + "'");
        r.hasLine = true;
      } else if (key == "F") {
        if (!ParseDouble(val, r.feed)) return bad("bad F '" + std::string(val) + "'");
        r.hasFeed = true;
      } else if (key == "FS") {
        double v[2];
        if (!ParseVector(val, v, 2)) return bad("bad FS '" + std::string(val) + "'");
        r.feed = v[0], r.spindleRpm = v[1], r.hasFeed = true;
      } else if (key == "Ov") {
        double v[3];
        // Percentages (grbl: feed and spindle 10..200, rapid 25, 50 or 100): a value beyond any
        // override, or not a number an int holds, is a malformed report (found by grbl_fuzz).
        if (!ParseVector(val, v, 3) || !(v[0] >= 0 && v[0] <= 1000 && v[1] >= 0 && v[1] <= 1000 && v[2] >= 0 && v[2] <= 1000))
          return bad("bad Ov '" + std::string(val) + "'");
        r.ovFeed = static_cast<int>(v[0]), r.ovRapid = static_cast<int>(v[1]), r.ovSpindle = static_cast<int>(v[2]);
        r.hasOverrides = true;
      } else if (key == "Pn") {
        r.pins = std::string(val);
      } else if (key == "A") {
        r.accessories = std::string(val);
      }
      // Other fields (a later firmware's) are skipped, as the interface asks of GUIs.
    }
    ++field;
    if (bar == std::string_view::npos) break;
    body = body.substr(bar + 1);
  }
  if (!sawPos) return bad("no MPos or WPos");
  out = r;
  return {};
}

Reply ParseReply(std::string_view line) {
  Reply r;
  r.text = std::string(line);
  if (line.empty()) {
    r.kind = ReplyKind::kEmpty;
    return r;
  }
  if (line == "ok") {
    r.kind = ReplyKind::kOk;
    return r;
  }
  auto numberAfter = [&](std::string_view prefix, ReplyKind kind) {
    if (line.substr(0, prefix.size()) != prefix) return false;
    int code = 0;
    if (!ParseIntT(line.substr(prefix.size()), code)) return false;
    r.kind = kind;
    r.code = code;
    return true;
  };
  if (numberAfter("error:", ReplyKind::kError) || numberAfter("ALARM:", ReplyKind::kAlarm)) return r;
  if (line.front() == '<') {
    if (ParseStatusReport(line, r.status).ok()) r.kind = ReplyKind::kStatus;
    return r;
  }
  if (line.substr(0, 5) == "Grbl " || line.substr(0, 5) == "grbl ") {
    r.kind = ReplyKind::kWelcome;
    const size_t sp = line.find(' ', 5);
    r.text = std::string(line.substr(5, sp == std::string_view::npos ? std::string_view::npos : sp - 5));
    return r;
  }
  if (line.substr(0, 5) == "[MSG:" && line.back() == ']') {
    r.kind = ReplyKind::kMessage;
    r.text = std::string(line.substr(5, line.size() - 6));
    return r;
  }
  if (line.front() == '[' && line.back() == ']') {
    r.kind = ReplyKind::kFeedback;
    return r;
  }
  if (line.front() == '>') {
    r.kind = ReplyKind::kStartup;
    return r;
  }
  if (line.front() == '$') {
    const size_t eq = line.find('=');
    if (eq != std::string_view::npos && ParseIntT(line.substr(1, eq - 1), r.code)) {
      r.kind = ReplyKind::kSetting;
      r.text = std::string(line.substr(eq + 1));
      return r;
    }
  }
  return r;
}

std::string GrblErrorText(int code) {
  switch (code) {
    case 1: return "G-code words consist of a letter and a value. Letter was not found.";
    case 2: return "Numeric value format is not valid or missing an expected value.";
    case 3: return "Grbl '$' system command was not recognized or supported.";
    case 4: return "Negative value received for an expected positive value.";
    case 5: return "Homing cycle is not enabled via settings.";
    case 6: return "Minimum step pulse time must be greater than 3usec.";
    case 7: return "EEPROM read failed. Reset and restored to default values.";
    case 8: return "Grbl '$' command cannot be used unless Grbl is IDLE.";
    case 9: return "G-code locked out during alarm or jog state.";
    case 10: return "Soft limits cannot be enabled without homing also enabled.";
    case 11: return "Max characters per line exceeded. Line was not processed and executed.";
    case 12: return "Grbl '$' setting value exceeds the maximum step rate supported.";
    case 13: return "Safety door detected as opened and door state initiated.";
    case 14: return "Build info or startup line exceeded EEPROM line length limit.";
    case 15: return "Jog target exceeds machine travel. Command ignored.";
    case 16: return "Jog command with no '=' or contains prohibited g-code.";
    case 17: return "Laser mode disabled. Requires PWM output.";
    case 20: return "Unsupported or invalid g-code command found in block.";
    case 21: return "More than one g-code command from same modal group found in block.";
    case 22: return "Feed rate has not yet been set or is undefined.";
    case 23: return "G-code command in block requires an integer value.";
    case 24: return "Two G-code commands that both require the use of the XYZ axis words were detected in the block.";
    case 25: return "A G-code word was repeated in the block.";
    case 26: return "A G-code command implicitly or explicitly requires XYZ axis words in the block, but none were detected.";
    case 27: return "N line number value is not within the valid range of 1 - 9,999,999.";
    case 28: return "A G-code command was sent, but is missing some required P or L value words in the line.";
    case 29: return "Grbl supports six work coordinate systems G54-G59. G59.1, G59.2, and G59.3 are not supported.";
    case 30: return "The G53 G-code command requires either a G0 seek or G1 feed motion mode to be active.";
    case 31: return "There are unused axis words in the block and G80 motion mode cancel is active.";
    case 32: return "A G2 or G3 arc was commanded but there are no XYZ axis words in the selected plane to trace the arc.";
    case 33: return "The motion command has an invalid target. G2 or G3 generates this error if the arc is impossible to generate.";
    case 34: return "A G2 or G3 arc, traced with the radius definition, had a mathematical error when computing the arc geometry.";
    case 35: return "A G2 or G3 arc, traced with the offset definition, is missing the IJK offset word in the selected plane to trace the arc.";
    case 36: return "There are unused, leftover G-code words that aren't used by any command in the block.";
    case 37: return "The G43.1 dynamic tool length offset command cannot apply an offset to an axis other than its configured axis.";
    case 38: return "Tool number greater than max supported value.";
    default: return "unknown error code " + std::to_string(code);
  }
}

std::string GrblAlarmText(int code) {
  switch (code) {
    case 1: return "Hard limit triggered. Machine position is likely lost due to sudden and immediate halt. Re-homing is highly recommended.";
    case 2: return "G-code motion target exceeds machine travel. Machine position safely retained. Alarm may be unlocked.";
    case 3: return "Reset while in motion. Grbl cannot guarantee position. Lost steps are likely. Re-homing is highly recommended.";
    case 4: return "Probe fail. The probe is not in the expected initial state before starting probe cycle.";
    case 5: return "Probe fail. Probe did not contact the workpiece within the programmed travel.";
    case 6: return "Homing fail. Reset during active homing cycle.";
    case 7: return "Homing fail. Safety door was opened during active homing cycle.";
    case 8: return "Homing fail. Cycle failed to clear limit switch when pulling off.";
    case 9: return "Homing fail. Could not find limit switch within search distance.";
    case 10: return "Homing fail. Second dual axis limit switch failed to trigger within configured search distance after first.";
    default: return "unknown alarm code " + std::to_string(code);
  }
}

bool AlarmLosesPosition(int code) { return code == 1 || code == 3 || (code >= 6 && code <= 10); }

}  // namespace machines

// The grbl 1.1 serial protocol, as its interface documents describe it (gnea/grbl
// doc/markdown/interface.md, commands.md, doc/csv/error_codes_en_US.csv, alarm_codes_en_US.csv):
// the messages a controller sends (response, push and status messages), the real-time command
// bytes, and the error and alarm tables. No I/O here: the streamer (streamer.h) uses it.
//
// Lines arrive terminated by "\r\n"; ParseReply takes one line without its terminator.
// Positions in status reports are in the controller's report units ($13: mm or inch); the
// parser keeps them as given and says which position (MPos or WPos) it saw.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "gbuf/base/status.h"

namespace machines {

// Real-time commands: single bytes picked off the serial stream by the controller as they
// arrive, never put in its RX buffer and never answered with "ok" (commands.md).
enum class Realtime : uint8_t {
  kStatus = '?',
  kFeedHold = '!',
  kCycleStart = '~',
  kSoftReset = 0x18,  // Ctrl-X
  kSafetyDoor = 0x84,
  kJogCancel = 0x85,
  kFeed100 = 0x90,
  kFeedPlus10 = 0x91,
  kFeedMinus10 = 0x92,
  kFeedPlus1 = 0x93,
  kFeedMinus1 = 0x94,
  kRapid100 = 0x95,
  kRapid50 = 0x96,
  kRapid25 = 0x97,
  kSpindle100 = 0x99,
  kSpindlePlus10 = 0x9A,
  kSpindleMinus10 = 0x9B,
  kSpindlePlus1 = 0x9C,
  kSpindleMinus1 = 0x9D,
  kSpindleStopToggle = 0x9E,
  kFloodToggle = 0xA0,
  kMistToggle = 0xA1,
};
// True for every byte the controller treats as a real-time command (grbl 1.1h: '?', '!', '~',
// Ctrl-X and the extended set 0x80–0xFF, which it never passes to the parser).
bool IsRealtimeByte(uint8_t b);

// grbl's RX ring buffer holds RX_BUFFER_SIZE = 128 bytes, of which 127 are usable (a ring
// buffer keeps one slot free to tell full from empty; grbl's stream.py sends while the count
// stays below RX_BUFFER_SIZE − 1). Its line buffer is LINE_BUFFER_SIZE = 80 (79 characters after
// spaces and comments are stripped; longer is error:11). Its planner holds 16 blocks, 15 usable.
constexpr int kGrblRxBufferBytes = 127;
constexpr int kGrblLineChars = 79;
constexpr int kGrblPlannerBlocks = 15;

enum class GrblState { kUnknown, kIdle, kRun, kHold, kJog, kAlarm, kDoor, kCheck, kHome, kSleep };
const char* GrblStateName(GrblState s);  // "Idle", "Run", ... as grbl prints them

// A real-time status report: "<Run|MPos:1.000,2.000,3.000|Bf:15,127|FS:500,8000|Ov:100,100,100>".
// Fields other than the state and the position are optional (interface.md: "assume any
// following data field may or may not exist and can be in any order").
struct StatusReport {
  GrblState state = GrblState::kUnknown;
  int subState = -1;  // Hold:0 (complete), Hold:1 (in progress), Door:0..3; −1 without one
  bool machinePos = true;  // the position is MPos (else WPos)
  double pos[3] = {0, 0, 0};
  bool hasWco = false;
  double wco[3] = {0, 0, 0};
  bool hasBuffer = false;
  int plannerFree = 0, rxFree = 0;  // Bf: available planner blocks and RX bytes
  bool hasLine = false;
  int64_t line = 0;  // Ln: the N number of the executing block
  bool hasFeed = false;
  double feed = 0, spindleRpm = -1;  // F: or FS: (−1: F only)
  bool hasOverrides = false;
  int ovFeed = 100, ovRapid = 100, ovSpindle = 100;
  std::string pins;         // Pn: letters
  std::string accessories;  // A: letters (S, C, F, M)
};

enum class ReplyKind {
  kOk,        // "ok": the line was parsed and executed or queued
  kError,     // "error:N"
  kAlarm,     // "ALARM:N"
  kStatus,    // "<...>"
  kWelcome,   // "Grbl 1.1h ['$' for help]" (after power-up and every reset)
  kMessage,   // "[MSG:...]" feedback not asked for
  kFeedback,  // other "[...]" ([GC:], [HLP:], [VER:], [OPT:], [G54:] ..., [echo:])
  kSetting,   // "$N=value"
  kStartup,   // ">G54G20:ok" — a startup line; its ":ok" is not a reply to a sent line
  kEmpty,
  kOther,     // anything else (an unknown firmware's text)
};

struct Reply {
  ReplyKind kind = ReplyKind::kOther;
  int code = 0;      // error or alarm number; setting number
  std::string text;  // the line; for kMessage the text inside [MSG:...]; kWelcome the version
  StatusReport status;
};

// Never fails: a line that is none of the documented forms is kOther, and a malformed status
// report ("<Run|MPos:1,2>") is kOther with `text` naming what is wrong.
Reply ParseReply(std::string_view line);

// The strict status-report parser behind ParseReply; kProtocol says which field is malformed.
gbuf::Status ParseStatusReport(std::string_view line, StatusReport& out);

// The documented meaning of an error or alarm code ("Unsupported or invalid g-code command found
// in block."); "unknown error code N" for codes the tables do not have.
std::string GrblErrorText(int code);
std::string GrblAlarmText(int code);
// Alarms after which grbl cannot vouch for the machine position (hard limit, reset in motion,
// homing failures): the job must be re-homed, not just unlocked, before it resumes.
bool AlarmLosesPosition(int code);

}  // namespace machines

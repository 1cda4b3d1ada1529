// Streaming a program to a grbl controller over a Link: one "ok" or "error:N" per line, matched
// to the program line, its move and its operation.
//
// Flow control (interface.md): character counting keeps the bytes sent and not yet answered
// within grbl's RX buffer (127 usable bytes), so the controller always has the next lines and
// its planner never waits on the wire; send-response sends one line per reply (slowest, for
// settings and for controllers that do not count). Real-time commands (status query, feed hold,
// resume, reset, overrides) go out of band at any time and never count.
//
// The stream stops at the first error by default, and stopping means stopping: the lines after
// the bad one are already in the controller's RX buffer and would run, so the streamer sends a
// feed hold, waits until the machine stands (Hold:0 — a reset during motion loses position, a
// reset in Hold:0 does not), reads where the planner is, then soft-resets to flush the buffers.
// The result names the first line that has not run (`resumeLine`): the line to give
// `--from-line` with the modal state rebuilt (postproc::PlanResume builds that preamble; this
// module knows no G-code).
//
// Every wait has a limit (StreamOptions, each with its reason). A controller that stops
// answering, a line that gets no reply while the controller is idle (lost on the wire), a link
// that drops, an alarm, an unexpected reset banner: each ends the stream with a Status that names
// the line, its move and operation and says why.
//
// Threads: Stream() runs on the caller's thread. Cancel() and SendRealtime() may be called from
// any other thread (a signal handler may only call Cancel()).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "machines/grbl.h"
#include "machines/link.h"
#include "toolpath/program.h"

namespace machines {

enum class FlowControl { kCharacterCounting, kSendResponse };

struct StreamOptions {
  FlowControl flow = FlowControl::kCharacterCounting;
  int rxBufferBytes = kGrblRxBufferBytes;  // grbl 1.1 on an ATmega328p: 127
  bool checkMode = false;   // $C dry run: the controller parses every line and moves nothing
  // Stop at the first error (hold, reset, report). Check mode reports every error instead: a
  // dry run is for finding all of them.
  bool stopOnError = true;
  bool unlock = false;  // the controller is in alarm: send $X (position not vouched for)
  bool home = false;    // the controller is in alarm: home it ($H) before streaming
  bool stripComments = false;  // send lines without comments and trailing blanks
  // A program pause (M0, e.g. grbl's tool change) holds the machine until cycle start. false:
  // wait for the operator (StreamProgress::paused says so); true: send cycle start at once (a
  // simulation or an unattended test).
  bool resumePauses = false;
  // Lines sent before the first program line and not counted as program lines: the modal state
  // of a resumed job (postproc::PlanResume).
  std::vector<std::string> preamble;
  int firstLine = 1;  // 1-based program line to start at (--from-line)
  // Optional, per program line (index line − 1), from the caller's planner model: execution time
  // in seconds (for the ETA) and planner blocks (for the exact line a controller is executing,
  // from the planner fill its status reports give).
  std::vector<double> lineSeconds;
  std::vector<int32_t> lineBlocks;
  // The caller checked every line with a strict reader: an error on one of them then means the
  // controller read something else (bytes lost or garbled on the wire), and the message says so.
  bool programVerified = false;

  // ---- time limits, each with why it is that long ----
  // The OS must take a write within this: a serial port whose buffer stays full this long has
  // lost its device.
  double writeTimeoutS = 2.0;
  // After opening: an Arduino reset by DTR runs its bootloader ~1.5–2 s before grbl prints its
  // banner, and status queries sent meanwhile are lost.
  double connectWaitS = 2.5;
  // After a soft reset grbl re-initialises and prints its banner within milliseconds; 3 s
  // covers a slow USB adapter.
  double resetTimeoutS = 3.0;
  // grbl answers '?' within 5–20 ms (interface.md). No byte at all for this long, while status
  // queries go out every statusIntervalS, means the controller stopped answering.
  double silenceTimeoutS = 3.0;
  // interface.md recommends polling status at no more than 5 Hz.
  double statusIntervalS = 0.2;
  // A line with no reply while the controller reports Idle (nothing executing, so nothing keeps
  // it from parsing the line) for this long — plus the line's own planned time, e.g. a dwell —
  // was lost on the wire.
  double idleReplyTimeoutS = 5.0;
  // A settings query or $X / $C answer: send-response, a few lines.
  double commandTimeoutS = 3.0;
  // Homing ($H) runs at the homing feed over the whole travel.
  double homeTimeoutS = 180.0;
  // Feed hold: deceleration at the machine's acceleration takes well under a second; 30 s
  // covers a heavy gantry at full feed.
  double holdTimeoutS = 30.0;
  // Progress callbacks at most this often.
  double progressIntervalS = 0.25;
};

struct StreamProgress {
  int firstLine = 1, lastLine = 0;  // the program lines of this stream
  int64_t linesSent = 0, linesAcked = 0;  // program lines
  int executingLine = 0;  // best estimate; 0 before motion
  double elapsedS = 0;
  double etaS = -1;  // −1: no model given
  int bytesInFlight = 0;
  StatusReport status;  // the latest report
  bool hasStatus = false;
  bool paused = false;  // the program paused the machine (M0): it waits for cycle start
  int pausedLine = 0;   // the line that paused it (the first one not yet answered)
};
using ProgressFn = std::function<void(const StreamProgress&)>;

struct LineError {
  int line = 0;  // program line (0: a preamble line)
  int code = 0;  // grbl error:N
  std::string text;
};

enum class StopReason { kNone, kCompleted, kError, kAlarm, kLinkLost, kStall, kLostLine, kReset, kCancelled, kRefused };

struct StreamResult {
  gbuf::Status status;  // ok when every line was acknowledged and the machine came to rest
  StopReason reason = StopReason::kNone;
  std::string firmware;  // "1.1h" from the banner
  int64_t linesAcked = 0;
  int lastAckedLine = 0;
  // The first program line that may not have run completely: give it to --from-line. Exact when
  // the controller's status reports carry the planner fill (Bf, $10 bit 2) and the caller gave
  // lineBlocks; otherwise an earlier, safe line.
  int resumeLine = 0;
  bool resumeExact = false;
  int alarm = 0;                   // ALARM:N seen (0: none)
  bool positionLost = false;       // the alarm (or reset in motion) lost the machine position
  std::vector<LineError> errors;   // every error:N (one, unless check mode)
  std::vector<std::string> messages;  // [MSG:...] the controller pushed
  StatusReport lastStatus;
  double elapsedS = 0;
  int64_t bytesSent = 0;
  int maxBytesInFlight = 0;  // never above the RX buffer in character counting
  int64_t statusReports = 0;
  std::string settingsNote;  // e.g. "status reports carry no Bf ($10=1)"
};

class Streamer {
 public:
  Streamer() = default;

  // Streams program lines options.firstLine .. program.lines.size() (after options.preamble).
  // `programName` names the file in messages ("job.ngc:1234: ...").
  StreamResult Stream(Link& link, const toolpath::Program& program, const std::string& programName,
                      const StreamOptions& options, const ProgressFn& progress = {});

  // Thread-safe. Cancel: hold, reset, report the line to resume at (StopReason::kCancelled).
  void Cancel() { cancel_.store(true); }
  // Queues a real-time byte (feed hold, resume, overrides) to go out at the next chance.
  void SendRealtime(Realtime r);

 private:
  std::atomic<bool> cancel_{false};
  std::atomic<bool> userHold_{false};  // a feed hold the caller sent (not the program's pause)
  std::mutex realtimeMutex_;
  std::string realtimeQueue_;

  friend class StreamRun;
};

// A line as the streamer would send it: with `strip`, without comments and trailing blanks.
// kInvalidArgument when it holds a byte grbl takes as a real-time command (a '?' or '!' inside a
// comment pauses or queries the machine; a non-ASCII byte is an override) or a line break.
gbuf::Expected<std::string> PrepareLine(const std::string& line, bool strip);

const char* StopReasonName(StopReason r);

}  // namespace machines

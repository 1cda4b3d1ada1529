// A simulated grbl 1.1 controller, for tests and the demo: the serial line at its baud rate, the
// 127-byte RX buffer (bytes beyond it are lost, as on the board), grbl's line handling (spaces and
// comments stripped, 79 characters, '\r' or '\n' ends a line), a 15-block planner whose blocks run
// trapezoids at the machine's acceleration with grbl's junction speeds, on a virtual clock;
// status reports in grbl's formats, the real-time commands, alarms, check mode, overrides — and a
// log of the lines it executed. Faults can be injected.
//
// What a line does comes from postproc's strict reader (one line at a time): motion length and
// feed for the clock, modal state for $G. grbl features the reader does not execute (G28, G30,
// G53, G92, G38.x, G10, jogging) are refused here with error:20; grbl's own refusals (G81–G83,
// M6, M7, G43, G64, G98/G99, G90.1) likewise.
//
// Time: the engine runs on virtual seconds. GrblServer couples them to the wall clock at
// `timeScale` virtual seconds per real second (so a 90 s job on the wire at 115 200 baud takes
// 90 / timeScale real seconds), elastically: when the server falls behind (its thread was not
// scheduled), the virtual clock slows instead of jumping, so no event happens "in the past".
// With timeScale > 1 the host's scheduling delays would be multiplied too; so that a fast host is
// simulated as a fast host, the clock waits (at most `hostGraceRealS` of real time) for the host
// whenever the host could send — the RX buffer has room for a whole line, nothing is on the wire,
// every reply has been delivered — and the planner would otherwise run dry. A host that has
// nothing to send (its lines are done, or it waits for a reply) loses only that grace.
//
// Threads: GrblEngine is single-threaded. GrblServer runs its loop on the caller's thread (Serve)
// or its own (Start/Stop); its observers (ExecutedLines, Stats) lock.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "gbuf/base/status.h"
#include "machines/grbl.h"
#include "toolpath/toolpath.h"

namespace machines::sim {

struct GrblSimConfig {
  double baud = 115200;       // the line rate; a byte of 8N1 takes 10 bit times
  double timeScale = 1;       // virtual seconds per real second (GrblServer)
  double hostGraceRealS = 0.5;  // see the header; 0 disables it
  int rxBufferBytes = kGrblRxBufferBytes;
  int plannerBlocks = kGrblPlannerBlocks;
  int lineChars = kGrblLineChars;
  // Machine: grbl's $11, $12, $110–$112 (one rate for all axes), $120–$122.
  double accelMmPerS2 = 500;
  double maxRateMmPerMin = 5000;
  double junctionDeviationMm = 0.01;
  double arcToleranceMm = 0.002;
  int statusMask = 1;          // $10: 1 MPos; +2 the Bf field
  bool homingEnabled = false;  // $22: with homing grbl starts in alarm until $H or $X
  double homingS = 2.0;        // virtual seconds a $H takes
  std::string version = "1.1h";
};

// Faults, one shot each, keyed on the count of lines the controller has received since it
// started (resume preambles count too).
enum class FaultKind {
  kDropBytes,   // drop-bytes:LINE[:N]  the last N bytes (default 1: the line end) of line LINE are lost
  kAlarm,       // alarm:LINE[:CODE]     ALARM:CODE (default 1, hard limit) when line LINE starts to run
  kError,       // error:LINE[:CODE]     line LINE is answered error:CODE (default 20) and not run
  kDisconnect,  // disconnect:LINE       the link drops when line LINE is read (the controller keeps
                //                       running what it has)
  kStall,       // stall:LINE[:SECONDS]  the controller freezes for SECONDS of real time (default 10) when
                //                       line LINE is read: no replies, nothing moves; bytes still arrive
};
struct Fault {
  FaultKind kind = FaultKind::kError;
  int64_t line = 0;
  int arg = 0;           // N bytes, or the error/alarm code
  double seconds = 10;   // stall: real seconds
  bool fired = false;
};
// "alarm:120", "error:55:22", "stall:300:5"; kInvalidArgument naming what is wrong.
gbuf::Expected<Fault> ParseFault(const std::string& spec);

struct GrblSimStats {
  int64_t bytesReceived = 0, bytesDropped = 0, realtimeBytes = 0;
  int64_t linesReceived = 0, linesExecuted = 0, linesRejected = 0, linesAborted = 0, linesChecked = 0;
  int64_t blocksExecuted = 0;
  int maxRxBytes = 0, maxPlannerBlocks = 0;
  // Planner starvation while the job ran: the planner empty with no sync command (dwell,
  // spindle, coolant, pause) waiting, between the first block and the last.
  int64_t starvations = 0;
  double starvedS = 0, longestStarveS = 0;
  double firstBlockS = -1, lastBlockEndS = -1;  // virtual times
  double virtualS = 0;
  int64_t statusReports = 0, resets = 0, hostGraceWaits = 0;
  int alarm = 0;
  int64_t faultsFired = 0;
};

// An executed line with the program state it ran in (the parser's, after the line): what a
// resumed job must reproduce line for line.
struct ExecutedLine {
  std::string text;
  toolpath::Point3 end;  // tool tip after the line, mm
  double feedMmPerMin = 0, rpm = 0;
  toolpath::SpindleDir spindle = toolpath::SpindleDir::kOff;
  bool flood = false, inch = false, absolute = true;
  int plane = 17, motion = 0;
};

// The controller without transport: bytes in with virtual times, bytes out with release times.
class GrblEngine {
 public:
  GrblEngine(const GrblSimConfig& cfg, std::vector<Fault> faults);
  ~GrblEngine();
  GrblEngine(const GrblEngine&) = delete;
  GrblEngine& operator=(const GrblEngine&) = delete;

  // Power-up: banner (and the alarm message when homing is enabled).
  void PowerUp(double t);
  // The host wrote `bytes` at virtual time t; they arrive one byte time apart once the line is
  // free (full duplex: replies travel the other way on their own).
  void HostWrite(std::string_view bytes, double t);
  // Runs every event up to virtual time t.
  void AdvanceTo(double t);
  // The next time something happens by itself (+inf: nothing until the host writes).
  double NextEventTime() const;
  // Bytes the controller has finished sending by virtual time t; when the next are due.
  std::string TakeOutput(double t);
  double NextOutputTime() const;
  // The link dropped: replies not yet sent are lost; the controller keeps running.
  void HostDisconnected(double t);

  // For the server's host grace (see the header): the host could send now, and the planner would
  // run dry before bytes sent now could arrive.
  bool WaitingOnHost(double now, double until) const;
  // Faults the server must act on: the link to drop, a real-time stall to start.
  bool TakeDisconnectRequest();
  double TakeStallRequest();  // real seconds, 0: none
  void CountHostGrace() { ++stats_.hostGraceWaits; }
  bool stalled() const { return stalled_; }
  void SetStalled(bool s) { stalled_ = s; }

  double now() const { return now_; }
  const GrblSimStats& stats() const { return stats_; }
  const std::vector<std::string>& executedLines() const { return executed_; }
  const std::vector<ExecutedLine>& executedTrace() const { return trace_; }
  GrblState state() const { return state_; }
  toolpath::Point3 position() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double now_ = 0;
  bool stalled_ = false;
  GrblState state_ = GrblState::kIdle;
  GrblSimStats stats_;
  std::vector<std::string> executed_;
  std::vector<ExecutedLine> trace_;
  friend struct Impl;
};

// The engine behind a pty or a TCP port.
class GrblServer {
 public:
  GrblServer(const GrblSimConfig& cfg, std::vector<Fault> faults);
  ~GrblServer();

  // TCP on HOST:PORT (port 0: any free port; port() tells which). One host at a time.
  gbuf::Status ListenTcp(const std::string& host, int port);
  // A pseudo-terminal; its device path is linked (symlink) at `linkPath` when given.
  gbuf::Status OpenPty(const std::string& linkPath);
  // An existing serial device (one end of a socat pty pair, a null-modem cable).
  gbuf::Status OpenDevice(const std::string& path, int baud);
  int port() const { return port_; }
  const std::string& ptyPath() const { return ptyPath_; }  // the slave device (/dev/pts/N)

  // Serves until `stop` becomes true. `log` (may be null) gets one line per connection event.
  gbuf::Status Serve(const std::atomic<bool>& stop, const std::function<void(const std::string&)>& log = {});
  // Serve on a thread of its own.
  void Start();
  void Stop();

  std::vector<std::string> ExecutedLines();
  std::vector<ExecutedLine> ExecutedTrace();
  GrblSimStats Stats();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
  std::string ptyPath_;
};

}  // namespace machines::sim

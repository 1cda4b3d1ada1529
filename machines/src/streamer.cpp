#include "machines/streamer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <optional>
#include <thread>

namespace machines {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string Fixed1(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

// How long one pump of the link may block: short, so status polls and watchdogs run on time.
constexpr double kPumpSliceS = 0.02;

}  // namespace

const char* StopReasonName(StopReason r) {
  switch (r) {
    case StopReason::kNone: return "none";
    case StopReason::kCompleted: return "completed";
    case StopReason::kError: return "error";
    case StopReason::kAlarm: return "alarm";
    case StopReason::kLinkLost: return "link lost";
    case StopReason::kStall: return "controller stopped answering";
    case StopReason::kLostLine: return "line lost";
    case StopReason::kReset: return "controller reset";
    case StopReason::kCancelled: return "cancelled";
    case StopReason::kRefused: return "refused";
  }
  return "?";
}

gbuf::Expected<std::string> PrepareLine(const std::string& line, bool strip) {
  std::string out;
  if (strip) {
    bool paren = false;
    for (char c : line) {
      if (paren) {
        if (c == ')') paren = false;
        continue;
      }
      if (c == '(') {
        paren = true;
        continue;
      }
      if (c == ';') break;
      out += c;
    }
    while (!out.empty() && (out.back() == ' ' || out.back() == '\t')) out.pop_back();
  } else {
    out = line;
  }
  if (!out.empty() && out.back() == '\r') out.pop_back();
  for (size_t i = 0; i < out.size(); ++i) {
    const auto b = static_cast<uint8_t>(out[i]);
    if (b == '\n' || b == '\r')
      return Status(ErrorCode::kInvalidArgument, "a line break inside a line (column " + std::to_string(i + 1) + ")");
    if (IsRealtimeByte(b)) {
      std::string what = b >= 0x80 ? "a non-ASCII byte (0x" + std::string(1, "0123456789ABCDEF"[b >> 4]) +
                                         std::string(1, "0123456789ABCDEF"[b & 15]) + ")"
                                   : std::string("'") + static_cast<char>(b) + "'";
      return Status(ErrorCode::kInvalidArgument,
                    "column " + std::to_string(i + 1) + " holds " + what +
                        ", which grbl takes as a real-time command even inside a comment (a feed hold, status "
                        "query or override); remove it or send with comments stripped");
    }
  }
  return out;
}

void Streamer::SendRealtime(Realtime r) {
  std::lock_guard<std::mutex> lock(realtimeMutex_);
  realtimeQueue_ += static_cast<char>(static_cast<uint8_t>(r));
  if (r == Realtime::kFeedHold) userHold_ = true;
  if (r == Realtime::kCycleStart) userHold_ = false;
}

// One run of Stream(): the state of the conversation with the controller.
class StreamRun {
 public:
  StreamRun(Streamer& owner, Link& link, const toolpath::Program& prog, const std::string& name,
            const StreamOptions& o, const ProgressFn& fn)
      : owner_(owner), link_(link), prog_(prog), name_(name), o_(o), progress_(fn) {}

  StreamResult Run() {
    start_ = Clock::now();
    lastRx_ = start_;
    Status s = Prepare();
    if (s.ok()) s = Connect();
    if (s.ok()) s = Stream();
    res_.status = s;
    if (s.ok()) res_.reason = StopReason::kCompleted;
    res_.elapsedS = Since(start_);
    res_.lastStatus = status_;
    if (res_.reason == StopReason::kCompleted) res_.resumeLine = 0;
    Report(true);
    return std::move(res_);
  }

 private:
  struct Entry {
    std::string text;  // as sent, without the newline
    int line = 0;      // program line; 0 for preamble lines
    bool hasAxis = false;  // an X, Y or Z word outside comments
  };
  static bool HasAxisWord(const std::string& t) {
    bool paren = false;
    for (char c : t) {
      if (paren) {
        paren = c != ')';
      } else if (c == '(') {
        paren = true;
      } else if (c == ';') {
        break;
      } else if (c == 'X' || c == 'Y' || c == 'Z' || c == 'x' || c == 'y' || c == 'z') {
        return true;
      }
    }
    return false;
  }
  struct Sent {
    bool command;  // one of ours ($$, $X, $C, $H), not a stream entry
    size_t entry;  // index into entries_ (stream lines) or commands_
    int bytes;     // text + '\n'
  };

  // ---- preparing the lines ---------------------------------------------------------------
  Status Prepare() {
    const int n = static_cast<int>(prog_.lines.size());
    if (o_.firstLine < 1 || (n > 0 && o_.firstLine > n))
      return Status(ErrorCode::kInvalidArgument, "--from-line " + std::to_string(o_.firstLine) + " is outside the program's " +
                                                     std::to_string(n) + " lines");
    for (const std::string& p : o_.preamble) {
      auto t = PrepareLine(p, o_.stripComments);
      if (!t) return Status(ErrorCode::kInvalidArgument, "resume preamble line '" + p + "': " + t.status().message());
      entries_.push_back({*t, 0, HasAxisWord(*t)});
    }
    for (int line = o_.firstLine; line <= n; ++line) {
      auto t = PrepareLine(prog_.lines[static_cast<size_t>(line) - 1], o_.stripComments);
      if (!t) return LineStatus(ErrorCode::kInvalidArgument, line, t.status().message());
      if (o_.flow == FlowControl::kCharacterCounting && static_cast<int>(t->size()) + 1 > o_.rxBufferBytes)
        return LineStatus(ErrorCode::kInvalidArgument, line,
                          "the line is " + std::to_string(t->size() + 1) + " bytes with its newline, more than grbl's " +
                              std::to_string(o_.rxBufferBytes) + "-byte receive buffer holds");
      entries_.push_back({*t, line, HasAxisWord(*t)});
    }
    res_.resumeLine = o_.firstLine;
    refused_.assign(entries_.size(), false);
    return {};
  }

  // ---- bytes and replies ----------------------------------------------------------------
  Status Write(std::string_view bytes) {
    Status s = link_.Write(bytes, o_.writeTimeoutS);
    if (!s.ok()) {
      if (s.code() == ErrorCode::kLinkLost) linkLost_ = true;
      return s;
    }
    res_.bytesSent += static_cast<int64_t>(bytes.size());
    return {};
  }

  Status Realtime(machines::Realtime r) {
    const char c = static_cast<char>(static_cast<uint8_t>(r));
    if (r == machines::Realtime::kStatus) lastPoll_ = Clock::now();
    return Write(std::string_view(&c, 1));
  }

  // Reads for up to `timeoutS` (returns early once something came) and handles each complete line.
  Status Pump(double timeoutS) {
    // Queued real-time commands from other threads first.
    std::string rt;
    {
      std::lock_guard<std::mutex> lock(owner_.realtimeMutex_);
      rt.swap(owner_.realtimeQueue_);
    }
    if (!rt.empty()) GBUF_RETURN_IF_ERROR(Write(rt));
    auto n = link_.Read(rxText_, timeoutS);
    if (!n) {
      linkLost_ = true;
      return n.status();
    }
    if (*n > 0) lastRx_ = Clock::now();
    size_t nl;
    while ((nl = rxText_.find('\n')) != std::string::npos) {
      std::string line = rxText_.substr(0, nl);
      rxText_.erase(0, nl + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      Handle(ParseReply(line));
    }
    // A controller at the wrong baud rate sends bytes without line ends: do not grow forever.
    if (rxText_.size() > 4096) {
      garbage_ = rxText_.substr(0, 60);
      rxText_.clear();
    }
    return {};
  }

  void Handle(const Reply& r) {
    switch (r.kind) {
      case ReplyKind::kOk:
      case ReplyKind::kError:
        OnResponse(r);
        break;
      case ReplyKind::kStatus:
        status_ = r.status;
        hasStatus_ = true;
        ++res_.statusReports;
        snapshotAcked_ = acked_;
        snapshotQueued_ = r.status.hasBuffer ? std::max(0, kGrblPlannerBlocks - r.status.plannerFree) : -1;
        if (r.status.state == GrblState::kIdle && r.status.hasBuffer && r.status.plannerFree >= kGrblPlannerBlocks)
          snapshotQueued_ = 0;
        lastStatusAt_ = Clock::now();
        break;
      case ReplyKind::kAlarm:
        if (!res_.alarm) res_.alarm = r.code;
        alarmPending_ = true;
        break;
      case ReplyKind::kWelcome:
        ++banners_;
        res_.firmware = r.text;
        break;
      case ReplyKind::kMessage:
        res_.messages.push_back(r.text);
        break;
      case ReplyKind::kSetting:
        settings_.emplace_back(r.code, r.text);
        break;
      case ReplyKind::kFeedback:
        // "[VER:1.1h.20190830:]" from $I: the firmware version.
        if (r.text.rfind("[VER:", 0) == 0) {
          const std::string v = r.text.substr(5);
          const size_t dot2 = v.find('.', v.find('.') + 1);
          res_.firmware = v.substr(0, std::min(dot2, v.find(':')));
        }
        break;
      case ReplyKind::kOther:
        if (!r.text.empty() && garbage_.empty() && banners_ == 0 && !hasStatus_) garbage_ = r.text.substr(0, 60);
        break;
      default:
        break;
    }
  }

  void OnResponse(const Reply& r) {
    if (inflight_.empty()) {
      spuriousReply_ = true;
      return;
    }
    const Sent s = inflight_.front();
    inflight_.pop_front();
    inflightBytes_ -= s.bytes;
    lastAckAt_ = Clock::now();
    if (s.command) {
      commandDone_ = true;
      if (r.kind == ReplyKind::kError) commandError_ = r.code;
      return;
    }
    const Entry& e = entries_[s.entry];
    acked_ = s.entry + 1;
    if (e.line > 0) {
      ++res_.linesAcked;
      res_.lastAckedLine = e.line;
    }
    if (r.kind == ReplyKind::kError) {
      res_.errors.push_back({e.line, r.code, GrblErrorText(r.code)});
      if (!firstError_) firstError_ = s.entry + 1;  // 1-based, so 0 means none
      refused_[s.entry] = true;  // a refused line put nothing in the planner
    }
  }

  // Sends one of our own commands (send-response) and waits for its reply.
  Status Command(const std::string& text, double timeoutS, bool pollStatus) {
    commandDone_ = false;
    commandError_ = 0;
    GBUF_RETURN_IF_ERROR(WaitUntil([&] { return inflight_.empty(); }, o_.commandTimeoutS, pollStatus, "replies to earlier lines"));
    inflight_.push_back({true, 0, static_cast<int>(text.size()) + 1});
    inflightBytes_ += static_cast<int>(text.size()) + 1;
    GBUF_RETURN_IF_ERROR(Write(text + "\n"));
    GBUF_RETURN_IF_ERROR(WaitUntil([&] { return commandDone_; }, timeoutS, pollStatus, "the reply to '" + text + "'"));
    if (commandError_)
      return Status(ErrorCode::kControllerError, link_.Describe() + ": '" + text + "' was refused: error:" +
                                                      std::to_string(commandError_) + " (" + GrblErrorText(commandError_) + ")");
    return {};
  }

  template <class Pred>
  Status WaitUntil(Pred done, double timeoutS, bool pollStatus, const std::string& what) {
    const auto t0 = Clock::now();
    while (!done()) {
      if (Since(t0) > timeoutS)
        return Status(ErrorCode::kTimeout, link_.Describe() + ": no " + what + " within " + Fixed1(timeoutS) + " s");
      if (pollStatus && Since(lastPoll_) >= o_.statusIntervalS) GBUF_RETURN_IF_ERROR(Realtime(Realtime::kStatus));
      GBUF_RETURN_IF_ERROR(Pump(kPumpSliceS));
    }
    return {};
  }

  // Polls status until `pred(status)` holds on a report that came after this call.
  template <class Pred>
  Status WaitForState(Pred pred, double timeoutS, const std::string& what) {
    const int64_t seen = res_.statusReports;
    GBUF_RETURN_IF_ERROR(Realtime(Realtime::kStatus));
    return WaitUntil([&] { return res_.statusReports > seen && pred(status_); }, timeoutS, true, what);
  }

  // ---- connecting -------------------------------------------------------------------------
  Status Connect() {
    // Bytes from before this session (a controller still answering an earlier sender) are not
    // replies to us. A board that resets on open prints its banner only after its bootloader.
    link_.DiscardInput();
    const auto t0 = Clock::now();
    // Wait for a banner (a board that resets on open) or a status report (one that does not).
    while (Since(t0) < o_.connectWaitS && !hasStatus_) {
      if (Since(lastPoll_) >= 0.25) GBUF_RETURN_IF_ERROR(Realtime(Realtime::kStatus));
      GBUF_RETURN_IF_ERROR(Pump(kPumpSliceS));
    }
    if (!hasStatus_) {
      // Silent: a soft reset makes any grbl print its banner.
      GBUF_RETURN_IF_ERROR(Realtime(Realtime::kSoftReset));
      const int before = banners_;
      Status s = WaitUntil([&] { return banners_ > before; }, o_.resetTimeoutS, false, "banner after a soft reset");
      if (!s.ok()) {
        if (!garbage_.empty())
          return Status(ErrorCode::kProtocol, link_.Describe() + ": the device answers '" + garbage_ +
                                                  "', which is not grbl's protocol (wrong baud rate or not a grbl?)");
        return Status(ErrorCode::kTimeout, link_.Describe() + ": no grbl answered within " +
                                               Fixed1(o_.connectWaitS + o_.resetTimeoutS) +
                                               " s (not a grbl, wrong baud rate, or a board still booting)");
      }
      GBUF_RETURN_IF_ERROR(WaitForState([](const StatusReport&) { return true; }, o_.commandTimeoutS, "status report"));
    }
    // Build info ($I) names the firmware; settings ($$): $10 says whether status reports carry
    // the planner fill.
    GBUF_RETURN_IF_ERROR(Command("$I", o_.commandTimeoutS, false));
    GBUF_RETURN_IF_ERROR(Command("$$", o_.commandTimeoutS, false));
    for (const auto& [num, val] : settings_) {
      if (num == 10) statusMask_ = std::atoi(val.c_str());
    }
    if (statusMask_ >= 0 && !(statusMask_ & 2))
      res_.settingsNote = "status reports carry no planner fill ($10=" + std::to_string(statusMask_) +
                          "): a stop names an earlier, safe line to resume at; $10=" + std::to_string(statusMask_ | 2) +
                          " makes it exact";
    GBUF_RETURN_IF_ERROR(WaitForState([](const StatusReport&) { return true; }, o_.commandTimeoutS, "status report"));
    switch (status_.state) {
      case GrblState::kIdle:
        break;
      case GrblState::kAlarm:
        if (o_.home) {
          GBUF_RETURN_IF_ERROR(Command("$H", o_.homeTimeoutS, false));
        } else if (o_.unlock) {
          GBUF_RETURN_IF_ERROR(Command("$X", o_.commandTimeoutS, false));
        } else {
          res_.reason = StopReason::kRefused;
          std::string why = res_.alarm ? " (ALARM:" + std::to_string(res_.alarm) + ": " + GrblAlarmText(res_.alarm) + ")" : "";
          return Status(ErrorCode::kControllerAlarm, link_.Describe() + ": the controller is in alarm" + why +
                                                         "; home it (--home) or, where the position is known, unlock it "
                                                         "(--unlock) before sending");
        }
        res_.alarm = 0;
        break;
      case GrblState::kCheck:
        if (!o_.checkMode) {
          // Someone left check mode on: leave it (grbl resets itself after "$C").
          GBUF_RETURN_IF_ERROR(LeaveCheckMode());
        }
        break;
      default:
        res_.reason = StopReason::kRefused;
        return Status(ErrorCode::kControllerError,
                      link_.Describe() + ": the controller is busy (state " + GrblStateName(status_.state) +
                          (status_.subState >= 0 ? ":" + std::to_string(status_.subState) : "") +
                          "): wait for it to be Idle, or stop what it runs");
    }
    if (o_.checkMode && status_.state != GrblState::kCheck) GBUF_RETURN_IF_ERROR(Command("$C", o_.commandTimeoutS, false));
    alarmPending_ = false;
    bannersAtStart_ = banners_;
    return {};
  }

  Status LeaveCheckMode() {
    const int before = banners_;
    GBUF_RETURN_IF_ERROR(Command("$C", o_.commandTimeoutS, false));
    GBUF_RETURN_IF_ERROR(WaitUntil([&] { return banners_ > before; }, o_.resetTimeoutS, false, "reset after leaving check mode"));
    bannersAtStart_ = banners_;
    return {};
  }

  // ---- streaming ------------------------------------------------------------------------
  Status Stream() {
    size_t next = 0;
    const size_t stop = entries_.size();
    lastAckAt_ = Clock::now();
    idleSince_.reset();
    while (true) {
      if (owner_.cancel_.load()) return StopMachine(StopReason::kCancelled, Status(ErrorCode::kCancelled, "stopped by the user"));
      // Fill the controller's RX buffer.
      std::string batch;
      while (next < stop) {
        const int bytes = static_cast<int>(entries_[next].text.size()) + 1;
        const bool fits = o_.flow == FlowControl::kCharacterCounting ? inflightBytes_ + bytes <= o_.rxBufferBytes
                                                                      : inflight_.empty();
        if (!fits || (firstError_ && o_.stopOnError)) break;
        batch += entries_[next].text;
        batch += '\n';
        inflight_.push_back({false, next, bytes});
        inflightBytes_ += bytes;
        res_.maxBytesInFlight = std::max(res_.maxBytesInFlight, inflightBytes_);
        if (entries_[next].line > 0) ++linesSent_;
        ++next;
      }
      if (!batch.empty()) {
        if (Status s = Write(batch); !s.ok()) return LinkLost(s);
      }
      if (Since(lastPoll_) >= o_.statusIntervalS) {
        if (Status s = Realtime(Realtime::kStatus); !s.ok()) return LinkLost(s);
      }
      if (Status s = Pump(kPumpSliceS); !s.ok()) return LinkLost(s);
      Report(false);
      // What the replies said.
      if (alarmPending_) return Alarm();
      if (banners_ > bannersAtStart_)
        return Halted(StopReason::kReset, ErrorCode::kControllerAlarm,
                      "the controller restarted during the job (its banner came: a reset button, a power dip or a "
                      "USB reconnect); its buffers and position are lost");
      if (spuriousReply_)
        return StopMachine(StopReason::kLostLine,
                           Status(ErrorCode::kProtocol, "an 'ok' came with no line waiting for it: the controller read "
                                                        "more lines than were sent (a line broken in two on the wire)"));
      if (firstError_ && o_.stopOnError) return ErrorStop();
      if (Status s = Paused(); !s.ok()) return LinkLost(s);
      // Watchdogs.
      if (Since(lastRx_) > o_.silenceTimeoutS) return Stall();
      if (Status s = IdleWatch(); !s.ok()) return s;
      if (next >= stop && inflight_.empty()) break;
    }
    // Every line answered: let the machine finish what its planner holds.
    return Finish();
  }

  // A hold nobody here asked for is the program's own pause (M0): resume it if told to.
  Status Paused() {
    paused_ = hasStatus_ && status_.state == GrblState::kHold && status_.subState == 0 && !owner_.userHold_.load();
    if (paused_ && o_.resumePauses && Since(lastResume_) > 2 * o_.statusIntervalS) {
      lastResume_ = Clock::now();
      return Realtime(Realtime::kCycleStart);
    }
    return {};
  }

  // A line unanswered while the controller is Idle (or Check) was lost.
  Status IdleWatch() {
    const bool idle = hasStatus_ && (status_.state == GrblState::kIdle || status_.state == GrblState::kCheck) &&
                      Since(lastStatusAt_) < 2 * o_.statusIntervalS + 0.5;
    if (!idle || inflight_.empty()) {
      idleSince_.reset();
      return {};
    }
    if (!idleSince_ || *idleSince_ < lastAckAt_) idleSince_ = std::max(lastAckAt_, lastStatusAt_);
    const Entry& e = entries_[inflight_.front().entry];
    double limit = o_.idleReplyTimeoutS;
    if (e.line > 0 && static_cast<size_t>(e.line) <= o_.lineSeconds.size()) limit += o_.lineSeconds[static_cast<size_t>(e.line) - 1];
    if (std::chrono::duration<double>(Clock::now() - *idleSince_).count() <= limit) return {};
    return StopMachine(StopReason::kLostLine,
                       EntryStatus(ErrorCode::kTimeout, inflight_.front().entry,
                                   "no reply for " + Fixed1(limit) + " s while the controller was " +
                                       GrblStateName(status_.state) +
                                       ": the line (or its line end) was lost on the wire"));
  }

  Status Finish() {
    if (o_.checkMode) {
      GBUF_RETURN_IF_ERROR(LeaveCheckMode());
      if (!res_.errors.empty()) {
        res_.reason = StopReason::kError;
        const LineError& e = res_.errors.front();
        res_.resumeLine = 0;
        return LineStatus(ErrorCode::kControllerError, e.line,
                          "check mode: " + std::to_string(res_.errors.size()) + " line(s) refused; the first: error:" +
                              std::to_string(e.code) + " (" + e.text + ")");
      }
      return {};
    }
    // The planner drains; no byte for silenceTimeoutS is a stall, as while streaming.
    while (true) {
      if (owner_.cancel_.load()) return StopMachine(StopReason::kCancelled, Status(ErrorCode::kCancelled, "stopped by the user"));
      if (Since(lastPoll_) >= o_.statusIntervalS) {
        if (Status s = Realtime(Realtime::kStatus); !s.ok()) return LinkLost(s);
      }
      const int64_t seen = res_.statusReports;
      if (Status s = Pump(kPumpSliceS); !s.ok()) return LinkLost(s);
      Report(false);
      if (alarmPending_) return Alarm();
      if (banners_ > bannersAtStart_)
        return Halted(StopReason::kReset, ErrorCode::kControllerAlarm,
                      "the controller restarted before the job ended; its planner and position are lost");
      if (Since(lastRx_) > o_.silenceTimeoutS) return Stall();
      if (Status s = Paused(); !s.ok()) return LinkLost(s);
      if (res_.statusReports > seen && status_.state == GrblState::kIdle &&
          (!status_.hasBuffer || status_.plannerFree >= kGrblPlannerBlocks))
        return {};
    }
  }

  // ---- stopping -------------------------------------------------------------------------
  // Feed hold until the machine stands, read the planner, soft reset: nothing after the stop
  // runs, and the position is kept (a reset in Hold:0 raises no alarm).
  Status StopMachine(StopReason why, Status cause) {
    res_.reason = why;
    const int acked = static_cast<int>(acked_);
    bool exact = false;
    if (!linkLost_) {
      bool held = false;
      if (Realtime(Realtime::kFeedHold).ok()) {
        Status s = WaitForState(
            [](const StatusReport& r) {
              return (r.state == GrblState::kHold && r.subState == 0) || r.state == GrblState::kIdle ||
                     r.state == GrblState::kAlarm || r.state == GrblState::kCheck;
            },
            o_.holdTimeoutS, "stop after a feed hold");
        held = s.ok();
      }
      exact = held && snapshotQueued_ >= 0;
      const int queued = held ? snapshotQueued_ : -1;
      res_.resumeLine = ResumeLineFor(snapshotAcked_, queued);
      const int before = banners_;
      if (held || status_.state != GrblState::kAlarm) {
        if (Realtime(Realtime::kSoftReset).ok())
          (void)WaitUntil([&] { return banners_ > before; }, o_.resetTimeoutS, false, "banner after the reset");
      }
      if (alarmPending_ && why != StopReason::kAlarm) res_.positionLost = AlarmLosesPosition(res_.alarm);
    } else {
      res_.resumeLine = ResumeLineFor(static_cast<size_t>(acked), -1);
    }
    res_.resumeExact = exact && !o_.lineBlocks.empty();
    if (firstError_ && why == StopReason::kError) {
      const int errLine = entries_[firstError_ - 1].line;
      if (errLine > 0) res_.resumeLine = std::min(res_.resumeLine, errLine);
    }
    return Annotate(std::move(cause));
  }

  Status ErrorStop() {
    const size_t idx = firstError_ - 1;
    const LineError& e = res_.errors.back();
    std::string msg = "error:" + std::to_string(e.code) + " (" + e.text + ")";
    if (o_.programVerified && entries_[idx].line > 0)
      msg += "; the program's line is valid G-code, so the controller read something else: bytes were lost or "
             "garbled on the wire";
    return StopMachine(StopReason::kError, EntryStatus(ErrorCode::kControllerError, idx, msg));
  }

  Status Alarm() {
    res_.reason = StopReason::kAlarm;
    res_.positionLost = AlarmLosesPosition(res_.alarm);
    // The alarm stopped the machine; the last status before it tells what ran (a report taken
    // earlier names an earlier line: safe).
    res_.resumeLine = LineOfEntry(SafeExecutingEntry());
    res_.resumeExact = false;
    // grbl waits for a reset after a limit alarm ("[MSG:Reset to continue]").
    const int before = banners_;
    if (Realtime(Realtime::kSoftReset).ok())
      (void)WaitUntil([&] { return banners_ > before; }, o_.resetTimeoutS, false, "banner after the reset");
    const size_t at = SafeExecutingEntry();
    std::string msg = "ALARM:" + std::to_string(res_.alarm) + " (" + GrblAlarmText(res_.alarm) + ")";
    msg += res_.positionLost ? "; home the machine ($H, or send with --home)"
                             : "; unlock it ($X, or send with --unlock)";
    return Annotate(EntryStatus(ErrorCode::kControllerAlarm, std::min(at, entries_.size() - 1), msg));
  }

  Status Stall() {
    res_.reason = StopReason::kStall;
    res_.resumeLine = LineOfEntry(SafeExecutingEntry());
    // A controller that froze may wake up: hold and reset, so it does not resume on its own.
    (void)Realtime(Realtime::kFeedHold);
    (void)Realtime(Realtime::kSoftReset);
    const size_t at = SafeExecutingEntry();
    return Annotate(EntryStatus(ErrorCode::kTimeout, std::min(at, entries_.size() - 1),
                                "the controller stopped answering (no byte for " + Fixed1(o_.silenceTimeoutS) +
                                    " s, status queries included)"));
  }

  Status LinkLost(Status s) {
    res_.reason = StopReason::kLinkLost;
    linkLost_ = true;
    // Lines sent and not answered may or may not have run: resume at the first of them.
    res_.resumeLine = ResumeLineFor(acked_, 0);
    const size_t at = std::min(acked_, entries_.size() - 1);
    return Annotate(EntryStatus(ErrorCode::kLinkLost, at,
                                s.message() + "; " + std::to_string(inflight_.size()) +
                                    " sent line(s) were unanswered (the controller may still run them)"));
  }

  Status Halted(StopReason why, ErrorCode code, const std::string& msg) {
    res_.reason = why;
    res_.resumeLine = LineOfEntry(SafeExecutingEntry());
    const size_t at = SafeExecutingEntry();
    return Annotate(EntryStatus(code, std::min(at, entries_.size() - 1), msg));
  }

  Status Annotate(Status s) {
    std::string extra;
    if (res_.resumeLine > 0) {
      extra = "; resume with --from-line " + std::to_string(res_.resumeLine);
      if (!res_.resumeExact && res_.reason != StopReason::kError) extra += " (a safe estimate: lines from there may have run)";
    }
    return Status(s.code(), s.message() + extra, s.loc()).SetMove(s.move()).SetOperation(s.operation());
  }

  // ---- where the machine is in the program ------------------------------------------------
  int BlocksOf(size_t entry) const {
    const Entry& e = entries_[entry];
    if (refused_[entry]) return 0;
    if (e.line > 0 && static_cast<size_t>(e.line) <= o_.lineBlocks.size()) return o_.lineBlocks[static_cast<size_t>(e.line) - 1];
    // Unknown: one block if the line names an axis. Counting too few blocks only moves the
    // estimate earlier (safe); counting a block for a line without motion would move it later.
    return e.hasAxis ? 1 : 0;
  }

  // The first entry that may not have run, from everything known: the last status report's
  // planner fill (exact when it was taken) and, since then, the planner's size (it holds at most
  // 15 blocks, so the executing block is among the last 15 acknowledged). Both are lower bounds.
  size_t SafeExecutingEntry() const {
    return std::max(ExecutingEntry(snapshotAcked_, snapshotQueued_), ExecutingEntry(acked_, kGrblPlannerBlocks));
  }

  // The first entry not executed to its end, given that `acked` entries were answered and the
  // planner held `queued` blocks (−1: unknown, then the planner is taken as full).
  size_t ExecutingEntry(size_t acked, int queued) const {
    if (queued == 0) return acked;
    int need = queued < 0 ? kGrblPlannerBlocks : queued;
    for (size_t i = std::min(acked, entries_.size()); i-- > 0;) {
      const int b = BlocksOf(i);
      if (b <= 0) continue;
      need -= b;
      if (need <= 0) return i;
    }
    return 0;
  }

  int ResumeLineFor(size_t acked, int queued) const { return LineOfEntry(ExecutingEntry(acked, queued)); }

  int LineOfEntry(size_t i) const {
    // A preamble line is not a program line: resume where the program part began.
    while (i < entries_.size() && entries_[i].line == 0) ++i;
    if (i >= entries_.size()) return static_cast<int>(prog_.lines.size()) + 1;
    return entries_[i].line;
  }

  // ---- messages ---------------------------------------------------------------------------
  Status LineStatus(ErrorCode code, int line, const std::string& msg) const {
    std::string where = "line " + std::to_string(line);
    const int32_t move = prog_.MoveOfLine(line), op = prog_.OperationOfLine(line);
    if (move >= 0) where += ", move " + std::to_string(move);
    if (op >= 0 && !prog_.OperationName(op).empty()) where += ", operation '" + prog_.OperationName(op) + "'";
    Status s(code, "(" + where + ") " + msg, gbuf::SourceLoc{name_, line, 0});
    s.SetMove(move);
    s.SetOperation(op);
    return s;
  }

  Status EntryStatus(ErrorCode code, size_t entry, const std::string& msg) const {
    const Entry& e = entries_[entry];
    if (e.line > 0) return LineStatus(code, e.line, msg);
    return Status(code, "(resume preamble line '" + e.text + "') " + msg, gbuf::SourceLoc{name_, 0, 0});
  }

  void Report(bool final) {
    if (!progress_) return;
    if (!final && Since(lastProgress_) < o_.progressIntervalS) return;
    lastProgress_ = Clock::now();
    StreamProgress p;
    p.firstLine = o_.firstLine;
    p.lastLine = static_cast<int>(prog_.lines.size());
    p.linesSent = linesSent_;
    p.linesAcked = res_.linesAcked;
    const size_t at = SafeExecutingEntry();
    p.executingLine = at < entries_.size() && entries_[at].line > 0 ? entries_[at].line : 0;
    if (final && res_.reason == StopReason::kCompleted) p.executingLine = p.lastLine;
    p.elapsedS = Since(start_);
    if (!o_.lineSeconds.empty()) {
      double left = 0;
      const size_t from = static_cast<size_t>(std::max(p.executingLine, o_.firstLine));
      for (size_t l = from; l <= o_.lineSeconds.size(); ++l) left += o_.lineSeconds[l - 1];
      p.etaS = final && res_.reason == StopReason::kCompleted ? 0 : left;
    }
    p.bytesInFlight = inflightBytes_;
    p.status = status_;
    p.hasStatus = hasStatus_;
    p.paused = paused_;
    if (paused_ && acked_ < entries_.size()) p.pausedLine = entries_[acked_].line;
    progress_(p);
  }

  Streamer& owner_;
  Link& link_;
  const toolpath::Program& prog_;
  std::string name_;
  const StreamOptions& o_;
  ProgressFn progress_;
  StreamResult res_;

  std::vector<Entry> entries_;
  std::vector<bool> refused_;  // per entry: answered error:N
  std::deque<Sent> inflight_;
  int inflightBytes_ = 0;
  size_t acked_ = 0;  // entries answered, in order
  int64_t linesSent_ = 0;
  size_t firstError_ = 0;
  bool commandDone_ = false;
  int commandError_ = 0;
  bool spuriousReply_ = false, alarmPending_ = false, linkLost_ = false;
  int banners_ = 0, bannersAtStart_ = 0;
  std::string rxText_, garbage_;
  std::vector<std::pair<int, std::string>> settings_;
  int statusMask_ = -1;
  StatusReport status_;
  bool hasStatus_ = false, paused_ = false;
  Clock::time_point lastResume_{};
  size_t snapshotAcked_ = 0;
  int snapshotQueued_ = -1;
  Clock::time_point start_, lastRx_, lastPoll_{}, lastAckAt_, lastStatusAt_, lastProgress_{};
  std::optional<Clock::time_point> idleSince_;
};

StreamResult Streamer::Stream(Link& link, const toolpath::Program& program, const std::string& programName,
                              const StreamOptions& options, const ProgressFn& progress) {
  StreamRun run(*this, link, program, programName, options, progress);
  return run.Run();
}

}  // namespace machines

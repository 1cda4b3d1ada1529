#include "machines/plc.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "machines/grbl.h"

namespace machines {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

uint32_t U32(const std::vector<uint16_t>& r, int at) {
  return (static_cast<uint32_t>(r[static_cast<size_t>(at)]) << 16) | r[static_cast<size_t>(at) + 1];
}
double Micrometres(const std::vector<uint16_t>& r, int at) {
  return static_cast<int32_t>(U32(r, at)) / 1000.0;
}

}  // namespace

const char* PlcStateName(int state) {
  switch (state) {
    case plc::kIdle: return "idle";
    case plc::kRunning: return "running";
    case plc::kHeld: return "held";
    case plc::kAlarmState: return "alarm";
    case plc::kErrorState: return "error";
    default: return "unknown";
  }
}

gbuf::Expected<std::vector<uint16_t>> PlcBlockRegisters(uint32_t seq, const std::string& text) {
  if (text.empty() || static_cast<int>(text.size()) > kPlcBlockChars)
    return Status(ErrorCode::kInvalidArgument, "a PLC block holds 1.." + std::to_string(kPlcBlockChars) + " bytes, this one " +
                                                   std::to_string(text.size()));
  std::vector<uint16_t> r = {static_cast<uint16_t>(seq >> 16), static_cast<uint16_t>(seq & 0xFFFF),
                             static_cast<uint16_t>(text.size())};
  for (size_t i = 0; i < text.size(); i += 2) {
    const auto a = static_cast<uint8_t>(text[i]);
    const auto b = i + 1 < text.size() ? static_cast<uint8_t>(text[i + 1]) : uint8_t{0};
    if (a < 32 || a > 126 || (i + 1 < text.size() && (b < 32 || b > 126)))
      return Status(ErrorCode::kInvalidArgument, "a PLC block takes printable ASCII only (column " + std::to_string(i + 1) + ")");
    r.push_back(static_cast<uint16_t>((a << 8) | b));
  }
  return r;
}

std::string PlcBlockText(const uint16_t* lengthAndText, int registers) {
  const int len = std::min<int>(lengthAndText[0], 2 * (registers - 1));
  std::string s;
  for (int i = 0; i < len; ++i) {
    const uint16_t w = lengthAndText[1 + i / 2];
    s += static_cast<char>(i % 2 == 0 ? w >> 8 : w & 0xFF);
  }
  return s;
}

gbuf::Expected<PlcStatus> ReadPlcStatus(ModbusClient& c) {
  auto r = c.ReadInput(0, plc::kInputRegisters);
  if (!r) return r.status();
  PlcStatus s;
  s.state = (*r)[plc::kState];
  s.alarm = (*r)[plc::kAlarm];
  s.executing = U32(*r, plc::kExecuting);
  s.accepted = U32(*r, plc::kAccepted);
  s.freeSlots = (*r)[plc::kFree];
  s.capacity = (*r)[plc::kCapacity];
  s.posMm[0] = Micrometres(*r, plc::kPosX);
  s.posMm[1] = Micrometres(*r, plc::kPosY);
  s.posMm[2] = Micrometres(*r, plc::kPosZ);
  s.completed = U32(*r, plc::kCompleted);
  s.errorCode = (*r)[plc::kErrorCode];
  s.errorSeq = U32(*r, plc::kErrorSeq);
  s.version = (*r)[plc::kVersion];
  if (s.version != 1)
    return Status(ErrorCode::kProtocol, c.Describe() + ": the PLC speaks job-link protocol version " + std::to_string(s.version) +
                                            ", this gbcam version 1");
  return s;
}

Status SendPlcCommand(ModbusClient& c, plc::Command cmd) { return c.WriteRegister(plc::kCommand, cmd); }

PlcStreamResult StreamToPlc(ModbusClient& c, const toolpath::Program& program, const std::string& programName,
                            const PlcStreamOptions& opt, const std::atomic<bool>* cancel,
                            const std::function<void(const PlcStatus&, int line)>& progress) {
  PlcStreamResult res;
  const auto t0 = Clock::now();
  struct Entry {
    std::string text;
    int line;
  };
  std::vector<Entry> entries;
  for (const std::string& p : opt.preamble) entries.push_back({p, 0});
  const int n = static_cast<int>(program.lines.size());
  for (int l = std::max(1, opt.firstLine); l <= n; ++l) entries.push_back({program.lines[static_cast<size_t>(l) - 1], l});
  // Blank and comment-only lines mean nothing to a controller; a PLC block must not be empty.
  std::vector<Entry> blocks;
  for (Entry& e : entries) {
    bool any = false, paren = false;
    for (char ch : e.text) {
      if (paren) {
        paren = ch != ')';
      } else if (ch == '(') {
        paren = true;
      } else if (ch == ';') {
        break;
      } else if (ch != ' ' && ch != '\t' && ch != '\r') {
        any = true;
      }
    }
    if (any) blocks.push_back(std::move(e));
  }
  auto lineStatus = [&](ErrorCode code, uint32_t seq, const std::string& msg) {
    const int line = seq >= 1 && seq <= blocks.size() ? blocks[seq - 1].line : 0;
    std::string where = line > 0 ? "line " + std::to_string(line) : "resume preamble";
    const int32_t move = program.MoveOfLine(line), op = program.OperationOfLine(line);
    if (move >= 0) where += ", move " + std::to_string(move);
    if (op >= 0 && !program.OperationName(op).empty()) where += ", operation '" + program.OperationName(op) + "'";
    Status s(code, "(" + where + ") " + msg, gbuf::SourceLoc{programName, line, 0});
    s.SetMove(move);
    s.SetOperation(op);
    return s;
  };
  auto finish = [&](Status s, uint32_t resumeSeq) {
    res.status = std::move(s);
    const int line = resumeSeq >= 1 && resumeSeq <= blocks.size() ? blocks[resumeSeq - 1].line : 0;
    res.resumeLine = res.status.ok() ? 0 : (line > 0 ? line : std::max(1, opt.firstLine));
    if (!res.status.ok() && res.resumeLine > 0)
      res.status = Status(res.status.code(), res.status.message() + "; resume with --from-line " + std::to_string(res.resumeLine),
                          res.status.loc())
                       .SetMove(res.status.move())
                       .SetOperation(res.status.operation());
    res.elapsedS = Since(t0);
    return res;
  };
  for (uint32_t i = 0; i < blocks.size(); ++i)
    if (auto r = PlcBlockRegisters(i + 1, blocks[i].text); !r)
      return finish(lineStatus(ErrorCode::kInvalidArgument, i + 1, r.status().message()), 0);

  auto st = ReadPlcStatus(c);
  if (!st) return finish(st.status(), 0);
  if (st->state == plc::kRunning || st->state == plc::kHeld)
    return finish(Status(ErrorCode::kControllerError, c.Describe() + ": the PLC is busy (" + PlcStateName(st->state) +
                                                          "): wait for it to be idle, or abort what it runs"),
                  0);
  if (st->state == plc::kAlarmState)
    return finish(Status(ErrorCode::kControllerAlarm, c.Describe() + ": the PLC is in alarm " + std::to_string(st->alarm) +
                                                          " (" + GrblAlarmText(st->alarm) + "); clear it (--unlock) first"),
                  0);
  // A fresh job: the sequence starts at 1.
  if (Status s = SendPlcCommand(c, plc::kReset); !s.ok()) return finish(s, 0);
  size_t next = 0;
  bool started = false;
  uint32_t lastAccepted = 0, lastCompleted = 0;
  auto lastProgress = Clock::now(), lastPoll = Clock::now() - std::chrono::seconds(1);
  PlcStatus last;
  while (true) {
    if (cancel && cancel->load()) {
      (void)SendPlcCommand(c, plc::kAbort);
      return finish(Status(ErrorCode::kCancelled, "stopped by the user (the PLC was told to abort)"), last.executing);
    }
    bool busy = false;
    if (next < blocks.size()) {
      auto regs = PlcBlockRegisters(static_cast<uint32_t>(next + 1), blocks[next].text);
      Status w = c.WriteRegisters(plc::kSeq, *regs);
      if (w.ok()) {
        ++next;
        ++res.linesQueued;
        if (!started) {
          if (Status s = SendPlcCommand(c, plc::kStart); !s.ok()) return finish(s, 1);
          started = true;
        }
      } else if (c.lastException() == ModbusException::kDeviceBusy) {
        busy = true;  // the queue is full: the controller will take it after a block runs
        ++res.busyRetries;
      } else if (c.lastException() == ModbusException::kIllegalDataValue ||
                 c.lastException() == ModbusException::kDeviceFailure) {
        // Refused: read why (a refused earlier block stops the queue).
        auto s2 = ReadPlcStatus(c);
        if (s2 && s2->state == plc::kErrorState)
          return finish(lineStatus(ErrorCode::kControllerError, s2->errorSeq,
                                   "the PLC refused the block: error " + std::to_string(s2->errorCode) + " (" +
                                       GrblErrorText(s2->errorCode) + ")"),
                        s2->errorSeq);
        if (s2 && s2->state == plc::kAlarmState)
          return finish(lineStatus(ErrorCode::kControllerAlarm, s2->executing,
                                   "ALARM:" + std::to_string(s2->alarm) + " (" + GrblAlarmText(s2->alarm) + ")"),
                        s2->executing);
        return finish(lineStatus(ErrorCode::kProtocol, static_cast<uint32_t>(next + 1), w.message()), static_cast<uint32_t>(next + 1));
      } else {
        return finish(lineStatus(w.code(), static_cast<uint32_t>(next + 1), w.message()), last.executing ? last.executing : 1);
      }
    }
    const bool pollNow = busy || next >= blocks.size() || Since(lastPoll) >= opt.pollIntervalS;
    if (!pollNow) continue;
    lastPoll = Clock::now();
    auto s = ReadPlcStatus(c);
    if (!s) return finish(s.status(), last.executing ? last.executing : 1);
    last = *s;
    res.last = last;
    res.linesCompleted = last.completed;
    if (progress) {
      const uint32_t e = last.executing;
      progress(last, e >= 1 && e <= blocks.size() ? blocks[e - 1].line : 0);
    }
    if (last.accepted != lastAccepted || last.completed != lastCompleted) {
      lastAccepted = last.accepted;
      lastCompleted = last.completed;
      lastProgress = Clock::now();
    }
    if (last.state == plc::kErrorState)
      return finish(lineStatus(ErrorCode::kControllerError, last.errorSeq,
                               "the PLC refused the block: error " + std::to_string(last.errorCode) + " (" +
                                   GrblErrorText(last.errorCode) + ")"),
                    last.errorSeq);
    if (last.state == plc::kAlarmState)
      return finish(lineStatus(ErrorCode::kControllerAlarm, last.executing,
                               "ALARM:" + std::to_string(last.alarm) + " (" + GrblAlarmText(last.alarm) + ")"),
                    last.executing);
    if (next >= blocks.size() && last.completed >= blocks.size() && last.state == plc::kIdle) return finish({}, 0);
    if (last.state == plc::kHeld && opt.resumePauses) {
      if (Status s2 = SendPlcCommand(c, plc::kResume); !s2.ok()) return finish(s2, last.executing);
      lastProgress = Clock::now();
    }
    if (last.state == plc::kHeld) lastProgress = Clock::now();  // waiting for the operator is not a stall
    if (last.state == plc::kRunning && Since(lastProgress) > opt.stallTimeoutS)
      return finish(lineStatus(ErrorCode::kTimeout, last.executing,
                               "the PLC made no progress for " + std::to_string(opt.stallTimeoutS) + " s"),
                    last.executing);
    if (busy || next >= blocks.size()) std::this_thread::sleep_for(std::chrono::duration<double>(opt.pollIntervalS));
  }
}

}  // namespace machines

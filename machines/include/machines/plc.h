// The PLC-style job link: a controller that takes G-code blocks over Modbus into a queue, by
// sequence number, and reports the executing block, its state, alarms and position. The
// register table below is the whole protocol (the simulator in machines/sim serves it; a PLC
// programmer implements it). Addresses are 0-based PDU addresses; 32-bit values take two
// registers, high word first; positions are signed micrometres.
//
// Holding registers (function 03 to read, 06/16 to write):
//   0        command: 1 start (run the queue), 2 feed hold, 3 resume, 4 abort (stop, empty the
//            queue), 5 reset (clear an alarm or a refused block; the sequence starts over at 1).
//            The controller sets it back to 0 when it has acted.
//   1-2      sequence number of the block in the mailbox (u32)
//   3        the block's length in bytes (1..kPlcBlockChars)
//   4-67     the block's text, two ASCII bytes per register (first byte in the high half)
//   A block is queued by ONE write (function 16) of registers 1 .. 3 + ⌈length/2⌉. The
//   controller answers exception 6 (device busy) while its queue is full — write it again later
//   — and exception 3 (illegal data value) for a sequence number other than the last one + 1, a
//   bad length or a non-ASCII byte.
// Input registers (function 04):
//   0        state: 0 idle, 1 running, 2 held, 3 alarm, 4 error (a block was refused)
//   1        alarm code (grbl's alarm numbers), 0 none
//   2-3      sequence number of the block executing (u32; the last one done when idle)
//   4-5      last sequence number accepted (u32)
//   6        free queue slots        7   queue capacity
//   8-9, 10-11, 12-13   position X, Y, Z (i32, µm)
//   14-15    blocks completed (u32)
//   16       error code of the refused block (grbl's error numbers)   17-18  its sequence (u32)
//   19       protocol version (1)
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "machines/modbus.h"
#include "toolpath/program.h"

namespace machines {

namespace plc {
constexpr int kCommand = 0, kSeq = 1, kLength = 3, kText = 4;
constexpr int kTextRegisters = 64;
constexpr int kState = 0, kAlarm = 1, kExecuting = 2, kAccepted = 4, kFree = 6, kCapacity = 7, kPosX = 8,
              kPosY = 10, kPosZ = 12, kCompleted = 14, kErrorCode = 16, kErrorSeq = 17, kVersion = 19;
constexpr int kInputRegisters = 20;
enum Command : uint16_t { kNone = 0, kStart = 1, kHold = 2, kResume = 3, kAbort = 4, kReset = 5 };
enum State : uint16_t { kIdle = 0, kRunning = 1, kHeld = 2, kAlarmState = 3, kErrorState = 4 };
}  // namespace plc
constexpr int kPlcBlockChars = 2 * plc::kTextRegisters;

struct PlcStatus {
  int state = 0, alarm = 0;
  uint32_t executing = 0, accepted = 0, completed = 0;
  int freeSlots = 0, capacity = 0;
  double posMm[3] = {0, 0, 0};
  int errorCode = 0;
  uint32_t errorSeq = 0;
  int version = 0;
};
const char* PlcStateName(int state);

// The registers of one queued block (what a write of registers 1.. carries). kInvalidArgument for
// a block too long or with a non-ASCII byte.
gbuf::Expected<std::vector<uint16_t>> PlcBlockRegisters(uint32_t seq, const std::string& text);
// The text of a block from its length and text registers.
std::string PlcBlockText(const uint16_t* lengthAndText, int registers);

gbuf::Expected<PlcStatus> ReadPlcStatus(ModbusClient& c);
gbuf::Status SendPlcCommand(ModbusClient& c, plc::Command cmd);

struct PlcStreamOptions {
  std::vector<std::string> preamble;  // resume: sent first, not counted as program lines
  int firstLine = 1;
  double pollIntervalS = 0.1;   // status reads and retries of a busy queue
  // The controller must make progress: no block accepted or completed for this long while it
  // runs is a stall.
  double stallTimeoutS = 30;
  std::vector<double> lineSeconds;  // ETA, as for the grbl streamer
  // The controller held by the program (M0): resume it at once (simulators; see
  // StreamOptions::resumePauses). Otherwise it waits for the operator.
  bool resumePauses = false;
};

struct PlcStreamResult {
  gbuf::Status status;
  int64_t linesQueued = 0, linesCompleted = 0;
  int resumeLine = 0;
  PlcStatus last;
  int64_t busyRetries = 0;
  double elapsedS = 0;
};

// Queues the program's lines into the controller and waits until it has run them all. Stops at
// a refused block or an alarm with a Status naming the line (file:line), its move and why.
// `cancel` (may be null) is polled; on cancel the controller gets an abort.
PlcStreamResult StreamToPlc(ModbusClient& c, const toolpath::Program& program, const std::string& programName,
                            const PlcStreamOptions& opt, const std::atomic<bool>* cancel = nullptr,
                            const std::function<void(const PlcStatus&, int line)>& progress = {});

}  // namespace machines

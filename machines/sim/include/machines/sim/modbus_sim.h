// A simulated Modbus server for tests and demos, on TCP or RTU over a pty: a spindle VFD
// (machines/vfd.h register map: control word, set-point, status, output frequency ramping at the
// drive's acceleration, current, fault code) and the PLC-style job controller (machines/plc.h
// register table, running its blocks on the simulated grbl engine's planner and clock), each at
// its own unit id.
//
// Requests are answered through libmodbus (modbus_reply) after this server's own framing: RTU
// frames are cut by function code and CRC, and a frame for a unit id that is not served is
// skipped without a reply and without losing step with the next frame (libmodbus 3.1.6's own
// RTU receive stalls after such a frame, DEPS.md). Over TCP a request for an unknown unit gets
// exception 11 (gateway target failed to respond). Several TCP clients may be connected.
//
// Threads: Serve on the caller's thread, or Start/Stop; observers lock.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "machines/sim/grbl_sim.h"
#include "machines/vfd.h"

namespace machines::sim {

struct ModbusSimConfig {
  VfdMap vfd = *FindVfdPreset("generic");
  int vfdUnit = 1, plcUnit = 2;
  double timeScale = 1;          // virtual seconds per real second
  double rampHzPerS = 200;       // the drive's acceleration (400 Hz in 2 s)
  double idleAmps = 0.4, ampsPerHz = 0.01;  // output current: magnetising plus a load line
  bool refuseMultiWrite = false; // a drive that answers function 16 with "illegal function"
  int plcQueue = 16;             // blocks the PLC's queue holds
  GrblSimConfig plcMachine;      // the PLC's motion: planner, acceleration, clock
};

struct VfdSimState {
  bool running = false, reverse = false, fault = false;
  double setHz = 0, outputHz = 0;
  int faultCode = 0;
};

struct ModbusSimStats {
  int64_t requests = 0, replies = 0, exceptions = 0;
  int64_t otherUnitFrames = 0;  // RTU frames for a unit not served: skipped, not answered
  int64_t badFrames = 0;        // RTU frames with a wrong CRC or unknown function: skipped
  int64_t busyReplies = 0;      // PLC queue full
};

class ModbusSimServer {
 public:
  explicit ModbusSimServer(const ModbusSimConfig& cfg);
  ~ModbusSimServer();

  gbuf::Status ListenTcp(const std::string& host, int port);  // port 0: any free one
  // RTU on a pty linked at `linkPath` (8N1; a pty ignores baud and parity).
  gbuf::Status OpenPty(const std::string& linkPath);
  // RTU on an existing serial device (one end of a socat pty pair, an RS-485 adapter).
  gbuf::Status OpenDevice(const std::string& path, int baud);
  int port() const { return port_; }
  const std::string& ptyPath() const { return ptyPath_; }

  gbuf::Status Serve(const std::atomic<bool>& stop, const std::function<void(const std::string&)>& log = {});
  void Start();
  void Stop();

  // Inject a drive trip (fault code != 0) or clear it.
  void SetVfdFault(int code);
  VfdSimState Vfd();
  std::vector<std::string> PlcExecutedLines();
  ModbusSimStats Stats();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
  std::string ptyPath_;
};

}  // namespace machines::sim

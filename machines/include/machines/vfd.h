// A spindle VFD driven over Modbus: a register map (control word, frequency set-point and its
// scaling, status, output frequency, current, fault code) and the driver that uses it.
//
// Presets are for drives that speak standard Modbus function codes (03/04/06/16) — not the
// Huanyang HY series, whose protocol is its own. Their addresses come from the makers'
// documented register tables as open firmware (grblHAL's spindle plugins) uses them; check them
// against your drive's manual before trusting a spindle to them. A shop's own map is a TOML file
// (samples/machines/vfd-*.toml, read by app/).
//
// Writes: a drive that refuses "write multiple registers" (function 16, answered with exception
// 1, illegal function) is written one register at a time (function 06) from then on, when
// `write` is kAuto; kSingle never tries function 16.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "gbuf/base/status.h"
#include "machines/modbus.h"

namespace machines {

enum class VfdWrite { kAuto, kSingle, kMulti };

struct VfdMap {
  std::string name, description;
  // Control word (holding register) and the values that command the drive.
  int controlRegister = 0;
  uint16_t runForward = 1, runReverse = 2, stop = 0;
  // Fault reset: a register and value (the control register when faultResetRegister < 0);
  // faultResetValue 0: the drive has no reset command.
  int faultResetRegister = -1;
  uint16_t faultResetValue = 0;
  // Frequency set-point (holding register) in counts of hzPerCount.
  int setPointRegister = 1;
  double hzPerCount = 0.01;
  double maxHz = 400, minHz = 0;
  double rpmPerHz = 60;  // a 2-pole spindle: 24 000 rpm at 400 Hz
  // Readings: holding registers (function 03) or input registers (function 04); −1: absent.
  bool readInputRegisters = false;
  int statusRegister = -1;
  uint16_t runningMask = 0, reverseMask = 0, faultMask = 0;
  int outputFrequencyRegister = -1;
  double outputHzPerCount = 0.01;
  int outputCurrentRegister = -1;
  double ampsPerCount = 0.1;
  int faultCodeRegister = -1;
  VfdWrite write = VfdWrite::kAuto;
};

// Built-in maps: "gs20" (AutomationDirect DURApulse GS20 and other Delta-protocol drives),
// "yl620" (Yalang YL620-A: functions 03/06 only), "generic" (the simulator's default, a template).
const VfdMap* FindVfdPreset(const std::string& name);
std::vector<std::string> VfdPresetNames();
// Every address in 0..65535, scales > 0 and finite, max ≥ min: kInvalidArgument naming the key.
gbuf::Status CheckVfdMap(const VfdMap& m);

struct VfdStatus {
  bool running = false, reverse = false, fault = false;
  bool hasStatusWord = false;
  uint16_t statusWord = 0;
  bool hasOutput = false;
  double outputHz = 0, outputRpm = 0;
  bool hasCurrent = false;
  double currentA = 0;
  bool hasFaultCode = false;
  int faultCode = 0;
};

class Vfd {
 public:
  Vfd(ModbusClient& client, VfdMap map) : c_(client), m_(std::move(map)) {}

  // Set-point first, then the run command, so the drive never runs at a stale speed.
  // kInvalidArgument for a speed outside min..max Hz (naming both in rpm).
  gbuf::Status Run(double rpm, bool reverse);
  gbuf::Status Stop();
  gbuf::Status ResetFault();
  gbuf::Expected<VfdStatus> ReadStatus();

  // Counts the set-point register gets for `rpm` (rounded to the nearest count).
  gbuf::Expected<uint16_t> SetPointCounts(double rpm) const;
  bool singleWrites() const { return single_; }  // the driver fell back to function 06
  const VfdMap& map() const { return m_; }

 private:
  gbuf::Status WriteValues(const std::vector<std::pair<int, uint16_t>>& regs);
  gbuf::Expected<uint16_t> ReadOne(int address);

  ModbusClient& c_;
  VfdMap m_;
  bool single_ = false;
};

}  // namespace machines

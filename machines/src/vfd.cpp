#include "machines/vfd.h"

#include <cmath>

namespace machines {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

std::vector<VfdMap> MakePresets() {
  std::vector<VfdMap> v;
  {
    // Delta protocol (GS20 manual, chapter 5; the same table as Delta VFD-E/MS300): 2000H
    // command (bits 1-0: 01 stop, 10 run; bits 5-4: 01 forward, 10 reverse), 2001H frequency
    // command in 0.01 Hz, 2002H bit 1 fault reset; 2100H error code, 2101H status (bits 1-0:
    // 00 stopped, 01 decelerating, 10 standby, 11 running; bits 4-3 direction), 2103H output
    // frequency (0.01 Hz), 2104H output current (0.01 A on GS20; 0.1 A on some Delta models).
    VfdMap m;
    m.name = "gs20";
    m.description = "AutomationDirect DURApulse GS20 / Delta-protocol drives (2000H command, 2001H frequency in 0.01 Hz)";
    m.controlRegister = 0x2000;
    m.runForward = 0x12;
    m.runReverse = 0x22;
    m.stop = 0x01;
    m.faultResetRegister = 0x2002;
    m.faultResetValue = 0x02;
    m.setPointRegister = 0x2001;
    m.hzPerCount = 0.01;
    m.maxHz = 400;
    m.statusRegister = 0x2101;
    m.runningMask = 0x0003;
    m.reverseMask = 0x0010;
    m.outputFrequencyRegister = 0x2103;
    m.outputHzPerCount = 0.01;
    m.outputCurrentRegister = 0x2104;
    m.ampsPerCount = 0.01;
    m.faultCodeRegister = 0x2100;
    v.push_back(m);
  }
  {
    // Yalang YL620-A: 2000H command (bits 1-0: 01 stop, 10 run; bits 5-4: 01 forward, 10
    // reverse; bits 7-6: 01 reset a fault), 2001H frequency in 0.1 Hz, 200BH output frequency,
    // 200CH output current; the drive takes functions 03 and 06 only.
    VfdMap m;
    m.name = "yl620";
    m.description = "Yalang YL620-A (2000H command, 2001H frequency in 0.1 Hz, functions 03/06 only)";
    m.controlRegister = 0x2000;
    m.runForward = 0x12;
    m.runReverse = 0x22;
    m.stop = 0x01;
    m.faultResetValue = 0x40;
    m.setPointRegister = 0x2001;
    m.hzPerCount = 0.1;
    m.maxHz = 400;
    m.outputFrequencyRegister = 0x200B;
    m.outputHzPerCount = 0.1;
    m.outputCurrentRegister = 0x200C;
    m.ampsPerCount = 0.1;
    m.write = VfdWrite::kSingle;
    v.push_back(m);
  }
  {
    // gbcam's own neutral map (what `controller-sim modbus` serves by default): a template.
    VfdMap m;
    m.name = "generic";
    m.description = "gbcam's template: 0 command (1 forward, 2 reverse, 0 stop, 7 fault reset), 1 set-point 0.01 Hz, 16-19 status";
    m.controlRegister = 0;
    m.runForward = 1;
    m.runReverse = 2;
    m.stop = 0;
    m.faultResetValue = 7;
    m.setPointRegister = 1;
    m.hzPerCount = 0.01;
    m.maxHz = 400;
    m.statusRegister = 16;
    m.runningMask = 0x1;
    m.reverseMask = 0x2;
    m.faultMask = 0x8;
    m.outputFrequencyRegister = 17;
    m.outputHzPerCount = 0.01;
    m.outputCurrentRegister = 18;
    m.ampsPerCount = 0.1;
    m.faultCodeRegister = 19;
    v.push_back(m);
  }
  return v;
}

const std::vector<VfdMap>& Presets() {
  static const std::vector<VfdMap> kPresets = MakePresets();
  return kPresets;
}

}  // namespace

const VfdMap* FindVfdPreset(const std::string& name) {
  for (const VfdMap& m : Presets())
    if (m.name == name) return &m;
  return nullptr;
}

std::vector<std::string> VfdPresetNames() {
  std::vector<std::string> n;
  for (const VfdMap& m : Presets()) n.push_back(m.name);
  return n;
}

Status CheckVfdMap(const VfdMap& m) {
  auto addr = [&](int a, const char* key, bool optional) -> Status {
    if ((optional && a == -1) || (a >= 0 && a <= 0xFFFF)) return {};
    return Status(ErrorCode::kInvalidArgument, "VFD map '" + m.name + "': " + key + " register " + std::to_string(a) +
                                                   " is outside 0..65535");
  };
  GBUF_RETURN_IF_ERROR(addr(m.controlRegister, "control", false));
  GBUF_RETURN_IF_ERROR(addr(m.setPointRegister, "set-point", false));
  GBUF_RETURN_IF_ERROR(addr(m.faultResetRegister, "fault reset", true));
  GBUF_RETURN_IF_ERROR(addr(m.statusRegister, "status", true));
  GBUF_RETURN_IF_ERROR(addr(m.outputFrequencyRegister, "output frequency", true));
  GBUF_RETURN_IF_ERROR(addr(m.outputCurrentRegister, "output current", true));
  GBUF_RETURN_IF_ERROR(addr(m.faultCodeRegister, "fault code", true));
  auto pos = [&](double v, const char* key) -> Status {
    if (v > 0 && std::isfinite(v)) return {};
    return Status(ErrorCode::kInvalidArgument, "VFD map '" + m.name + "': " + key + " must be a number > 0");
  };
  GBUF_RETURN_IF_ERROR(pos(m.hzPerCount, "hz_per_count"));
  GBUF_RETURN_IF_ERROR(pos(m.outputHzPerCount, "output hz_per_count"));
  GBUF_RETURN_IF_ERROR(pos(m.ampsPerCount, "amps_per_count"));
  GBUF_RETURN_IF_ERROR(pos(m.rpmPerHz, "rpm_per_hz"));
  GBUF_RETURN_IF_ERROR(pos(m.maxHz, "max_hz"));
  if (!(m.minHz >= 0) || m.minHz > m.maxHz)
    return Status(ErrorCode::kInvalidArgument, "VFD map '" + m.name + "': min_hz must be in 0..max_hz");
  if (m.maxHz / m.hzPerCount > 65535)
    return Status(ErrorCode::kInvalidArgument, "VFD map '" + m.name + "': max_hz / hz_per_count exceeds a 16-bit register");
  return {};
}

gbuf::Expected<uint16_t> Vfd::SetPointCounts(double rpm) const {
  const double maxRpm = m_.maxHz * m_.rpmPerHz, minRpm = m_.minHz * m_.rpmPerHz;
  if (!std::isfinite(rpm) || rpm <= 0 || rpm > maxRpm * (1 + 1e-12) || rpm < minRpm * (1 - 1e-12))
    return Status(ErrorCode::kInvalidArgument, "spindle speed " + std::to_string(rpm) + " rpm is outside the drive's " +
                                                   std::to_string(minRpm) + " .. " + std::to_string(maxRpm) +
                                                   " rpm (min_hz .. max_hz x rpm_per_hz of map '" + m_.name + "')");
  const double counts = std::round(rpm / m_.rpmPerHz / m_.hzPerCount);
  return static_cast<uint16_t>(std::min(counts, 65535.0));
}

Status Vfd::WriteValues(const std::vector<std::pair<int, uint16_t>>& regs) {
  auto singles = [&]() -> Status {
    for (const auto& [a, v] : regs) GBUF_RETURN_IF_ERROR(c_.WriteRegister(a, v));
    return {};
  };
  if (m_.write == VfdWrite::kSingle || single_) return singles();
  // Function 16: adjacent registers in one request, in address order; others one by one.
  auto multi = [&]() -> Status {
    if (regs.size() == 2 && std::abs(regs[0].first - regs[1].first) == 1) {
      const bool firstLow = regs[0].first < regs[1].first;
      const int base = std::min(regs[0].first, regs[1].first);
      return c_.WriteRegisters(base, firstLow ? std::vector<uint16_t>{regs[0].second, regs[1].second}
                                              : std::vector<uint16_t>{regs[1].second, regs[0].second});
    }
    for (const auto& [a, v] : regs) GBUF_RETURN_IF_ERROR(c_.WriteRegisters(a, {v}));
    return {};
  };
  Status s = multi();
  if (!s.ok() && m_.write == VfdWrite::kAuto && c_.lastException() == ModbusException::kIllegalFunction) {
    single_ = true;  // the drive does not take function 16: one register at a time from now on
    return singles();
  }
  return s;
}

Status Vfd::Run(double rpm, bool reverse) {
  auto counts = SetPointCounts(rpm);
  if (!counts) return counts.status();
  return WriteValues({{m_.setPointRegister, *counts}, {m_.controlRegister, reverse ? m_.runReverse : m_.runForward}});
}

Status Vfd::Stop() { return WriteValues({{m_.controlRegister, m_.stop}}); }

Status Vfd::ResetFault() {
  if (m_.faultResetValue == 0)
    return Status(ErrorCode::kUnsupported, "VFD map '" + m_.name + "' has no fault reset command");
  return WriteValues({{m_.faultResetRegister >= 0 ? m_.faultResetRegister : m_.controlRegister, m_.faultResetValue}});
}

gbuf::Expected<uint16_t> Vfd::ReadOne(int address) {
  auto v = m_.readInputRegisters ? c_.ReadInput(address, 1) : c_.ReadHolding(address, 1);
  if (!v) return v.status();
  return (*v)[0];
}

gbuf::Expected<VfdStatus> Vfd::ReadStatus() {
  VfdStatus s;
  if (m_.statusRegister >= 0) {
    auto w = ReadOne(m_.statusRegister);
    if (!w) return w.status();
    s.hasStatusWord = true;
    s.statusWord = *w;
    s.running = m_.runningMask && (*w & m_.runningMask);
    s.reverse = m_.reverseMask && (*w & m_.reverseMask);
    s.fault = m_.faultMask && (*w & m_.faultMask);
  }
  if (m_.outputFrequencyRegister >= 0) {
    auto f = ReadOne(m_.outputFrequencyRegister);
    if (!f) return f.status();
    s.hasOutput = true;
    s.outputHz = *f * m_.outputHzPerCount;
    s.outputRpm = s.outputHz * m_.rpmPerHz;
    if (m_.statusRegister < 0) s.running = *f > 0;  // no status word: turning is running
  }
  if (m_.outputCurrentRegister >= 0) {
    auto a = ReadOne(m_.outputCurrentRegister);
    if (!a) return a.status();
    s.hasCurrent = true;
    s.currentA = *a * m_.ampsPerCount;
  }
  if (m_.faultCodeRegister >= 0) {
    auto c = ReadOne(m_.faultCodeRegister);
    if (!c) return c.status();
    s.hasFaultCode = true;
    s.faultCode = *c;
    s.fault = s.fault || *c != 0;
  }
  return s;
}

}  // namespace machines

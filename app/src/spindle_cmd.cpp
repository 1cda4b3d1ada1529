// gbcam spindle: a spindle VFD over Modbus RTU or TCP.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "jobs/machine_file.h"
#include "vfd_file.h"
#include "machines/link.h"
#include "machines/modbus.h"
#include "machines/vfd.h"
#include "machines_cmds.h"

namespace app {

int Fail(const std::string& message);

namespace {

void PrintStatus(const machines::VfdStatus& s, const machines::VfdMap& m) {
  std::printf("spindle   %s%s%s", s.running ? "running" : "stopped", s.running && s.reverse ? " (reverse)" : "",
              s.fault ? ", FAULT" : "");
  if (s.hasOutput) std::printf(", %.2f Hz = %.0f rpm", s.outputHz, s.outputRpm);
  if (s.hasCurrent) std::printf(", %.2f A", s.currentA);
  if (s.hasFaultCode) std::printf(", fault code %d", s.faultCode);
  if (s.hasStatusWord) std::printf(", status word 0x%04X", s.statusWord);
  std::printf(" (map %s)\n", m.name.c_str());
}

}  // namespace

// A drive that does not have the register asked for: most likely the wrong map.
int FailVfd(const gbuf::Status& s, const machines::VfdMap& m) {
  std::string msg = s.ToString();
  if (s.code() == gbuf::ErrorCode::kModbusException && msg.find("illegal data address") != std::string::npos)
    msg += " (the drive has no such register: is --vfd " + m.name + " the right map for it?)";
  return Fail(msg);
}

int RunSpindle(const SpindleArgs& a) {
  const int actions = (a.rpm ? 1 : 0) + (a.stop ? 1 : 0) + (a.resetFault ? 1 : 0);
  if (actions > 1) return Fail("give one of --rpm, --stop and --reset-fault");
  if (actions == 0 && !a.status) return Fail("nothing to do: give --rpm N, --stop, --reset-fault or --status");
  if (a.wait && !a.rpm) return Fail("--wait goes with --rpm");
  auto target = machines::ParseTarget(a.to, a.baud);
  if (!target) return Fail(target.status().ToString());
  if (target->protocol != machines::Protocol::kModbus)
    return Fail("--to " + a.to + ": the spindle is a Modbus device: modbus+tcp://HOST:PORT or modbus:/dev/ttyUSB0@19200");
  auto map = LoadVfdMap(a.vfd);
  if (!map) return Fail(map.status().ToString());
  machines::ModbusOptions mo;
  mo.unit = a.unit;
  mo.responseTimeoutS = a.timeoutS;
  mo.rs485 = a.rs485;
  auto client = machines::ModbusClient::Open(*target, mo);
  if (!client) return Fail(client.status().ToString());
  machines::Vfd vfd(**client, *map);
  if (a.rpm) {
    if (auto s = vfd.Run(*a.rpm, a.ccw); !s.ok()) return FailVfd(s, *map);
    std::printf("spindle   run %s at %.0f rpm (set-point %u counts of %g Hz)%s\n", a.ccw ? "reverse" : "forward", *a.rpm,
                static_cast<unsigned>(*vfd.SetPointCounts(*a.rpm)), map->hzPerCount,
                vfd.singleWrites() ? "; the drive refused function 16, so registers are written one at a time (06)" : "");
  } else if (a.stop) {
    if (auto s = vfd.Stop(); !s.ok()) return FailVfd(s, *map);
    std::printf("spindle   stop\n");
  } else if (a.resetFault) {
    if (auto s = vfd.ResetFault(); !s.ok()) return FailVfd(s, *map);
    std::printf("spindle   fault reset\n");
  }
  if (a.wait) {
    // At speed: within 2 % of the set-point (drives ramp; a spindle takes seconds to spin up).
    const double want = *a.rpm;
    const auto t0 = std::chrono::steady_clock::now();
    while (true) {
      auto st = vfd.ReadStatus();
      if (!st) return FailVfd(st.status(), *map);
      if (st->fault) {
        PrintStatus(*st, *map);
        return Fail(gbuf::Status(gbuf::ErrorCode::kDeviceFault, (*client)->Describe() + ": the drive reports a fault (code " +
                                                                     std::to_string(st->faultCode) + ") while spinning up")
                        .ToString());
      }
      if (st->hasOutput && std::fabs(st->outputRpm - want) <= 0.02 * want) {
        std::printf("spindle   at speed after %.1f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        break;
      }
      if (!st->hasOutput) return Fail("--wait needs the map's output frequency register");
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > a.waitS)
        return Fail("the spindle did not reach " + std::to_string(static_cast<long>(want)) + " rpm within " +
                    std::to_string(a.waitS) + " s (at " + std::to_string(static_cast<long>(st->outputRpm)) + " rpm)");
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  if (a.status || a.wait) {
    auto st = vfd.ReadStatus();
    if (!st) return FailVfd(st.status(), *map);
    PrintStatus(*st, *map);
    if (st->fault) {
      Fail(gbuf::Status(gbuf::ErrorCode::kDeviceFault, (*client)->Describe() + ": the drive reports a fault" +
                                                           (st->hasFaultCode ? " (code " + std::to_string(st->faultCode) + ")" : "") +
                                                           "; clear its cause, then --reset-fault")
               .ToString());
      return 4;
    }
  }
  if ((*client)->retries() > 0)
    std::printf("modbus    %lld requests, %lld retried\n", static_cast<long long>((*client)->requests()),
                static_cast<long long>((*client)->retries()));
  return 0;
}

}  // namespace app

// gbcam controller-sim: the simulated grbl controller on a pty or a TCP port, and the simulated
// Modbus devices (spindle VFD, PLC-style job controller). Runs until interrupted.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <thread>

#include "gbuf/file_io.h"
#include "machines/link.h"
#include "jobs/machine_file.h"
#include "vfd_file.h"
#include "machines/sim/grbl_sim.h"
#include "machines/sim/modbus_sim.h"
#include "machines_cmds.h"

namespace app {

int Fail(const std::string& message);

namespace {

std::atomic<bool> gStop{false};
extern "C" void OnStop(int) { gStop.store(true); }

// "[HOST:]PORT": servers listen on loopback unless told otherwise.
gbuf::Status ParseListen(const std::string& s, std::string& host, int& port) {
  if (s.find(':') == std::string::npos) {
    host = "127.0.0.1";
    char* end = nullptr;
    const long p = std::strtol(s.c_str(), &end, 10);
    if (s.empty() || *end || p < 0 || p > 65535)
      return {gbuf::ErrorCode::kInvalidArgument, "--listen '" + s + "' is not [HOST:]PORT"};
    port = static_cast<int>(p);
    return {};
  }
  return machines::ParseHostPort(s, host, port);
}

void WriteLog(const std::string& path, const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& l : lines) text += l + "\n";
  if (auto s = gbuf::WriteFileAtomic(path, text); !s.ok()) std::fprintf(stderr, "gbcam: %s\n", s.ToString().c_str());
}

int RunGrblSim(const ControllerSimArgs& a) {
  machines::sim::GrblSimConfig cfg;
  cfg.baud = a.baud;
  cfg.timeScale = a.timeScale;
  cfg.statusMask = a.statusMask;
  cfg.homingEnabled = a.homing;
  cfg.accelMmPerS2 = a.accel;
  cfg.maxRateMmPerMin = a.maxRate;
  if (!(a.timeScale > 0) || a.timeScale > 1000) return Fail("--time-scale must be in (0, 1000]");
  if (!(a.baud >= 300)) return Fail("--baud must be >= 300");
  if (!(a.accel > 0) || !(a.maxRate > 0)) return Fail("--accel and --max-rate must be > 0");
  std::vector<machines::sim::Fault> faults;
  for (const std::string& f : a.faults) {
    auto p = machines::sim::ParseFault(f);
    if (!p) return Fail(p.status().ToString());
    faults.push_back(*p);
  }
  machines::sim::GrblServer server(cfg, faults);
  std::string where;
  if (!a.serial.empty()) {
    if (auto s = server.OpenDevice(a.serial, a.baud); !s.ok()) return Fail(s.ToString());
    where = "serial device " + a.serial + ": send with --to grbl:" + a.serial;
  } else if (!a.pty.empty()) {
    if (auto s = server.OpenPty(a.pty); !s.ok()) return Fail(s.ToString());
    where = "pty " + server.ptyPath() + " (linked at " + a.pty + "): send with --to grbl:" + a.pty;
  } else {
    std::string host;
    int port = 0;
    if (auto s = ParseListen(a.listen, host, port); !s.ok()) return Fail(s.ToString());
    if (auto s = server.ListenTcp(host, port); !s.ok()) return Fail(s.ToString());
    where = host + ":" + std::to_string(server.port()) + ": send with --to grbl+tcp://" + host + ":" + std::to_string(server.port());
  }
  std::printf("controller-sim grbl %s at %d baud, time x%g, %zu fault(s); listening on %s\n", cfg.version.c_str(), a.baud,
              a.timeScale, faults.size(), where.c_str());
  std::fflush(stdout);
  gStop.store(false);
  std::signal(SIGINT, OnStop);
  std::signal(SIGTERM, OnStop);
  std::atomic<bool> stop{false};
  std::thread t([&] {
    (void)server.Serve(stop, [](const std::string& m) {
      std::printf("event     %s\n", m.c_str());
      std::fflush(stdout);
    });
  });
  const auto t0 = std::chrono::steady_clock::now();
  size_t logged = 0;
  while (!gStop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    if (a.duration > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >= a.duration) break;
    if (!a.log.empty()) {
      const auto lines = server.ExecutedLines();
      if (lines.size() != logged) {
        WriteLog(a.log, lines);
        logged = lines.size();
      }
    }
  }
  stop.store(true);
  t.join();
  const auto lines = server.ExecutedLines();
  if (!a.log.empty()) WriteLog(a.log, lines);
  const auto st = server.Stats();
  std::printf("stats     %lld lines received, %lld executed, %lld refused, %lld aborted, %lld checked ($C); %lld bytes (%lld dropped); "
              "max RX %d bytes, max planner %d blocks; %.1f s machine time; planner starved %lld times (%.3f s)\n",
              static_cast<long long>(st.linesReceived), static_cast<long long>(st.linesExecuted),
              static_cast<long long>(st.linesRejected), static_cast<long long>(st.linesAborted),
              static_cast<long long>(st.linesChecked),
              static_cast<long long>(st.bytesReceived), static_cast<long long>(st.bytesDropped), st.maxRxBytes,
              st.maxPlannerBlocks, st.virtualS, static_cast<long long>(st.starvations), st.starvedS);
  if (!a.log.empty()) std::printf("wrote     %-13s %s (%zu executed lines)\n", "log", a.log.c_str(), lines.size());
  return 0;
}

int RunModbusSim(const ControllerSimArgs& a) {
  machines::sim::ModbusSimConfig cfg;
  auto map = LoadVfdMap(a.vfd);
  if (!map) return Fail(map.status().ToString());
  cfg.vfd = *map;
  cfg.vfdUnit = a.vfdUnit;
  cfg.plcUnit = a.plcUnit;
  cfg.timeScale = a.timeScale;
  cfg.refuseMultiWrite = a.refuseMultiWrite;
  if (a.vfdUnit < 1 || a.vfdUnit > 247 || a.plcUnit < 1 || a.plcUnit > 247 || a.vfdUnit == a.plcUnit)
    return Fail("--vfd-unit and --plc-unit must be different unit ids in 1..247");
  if (!(a.timeScale > 0) || a.timeScale > 1000) return Fail("--time-scale must be in (0, 1000]");
  machines::sim::ModbusSimServer server(cfg);
  std::string where;
  if (!a.serial.empty()) {
    if (auto s = server.OpenDevice(a.serial, a.baud); !s.ok()) return Fail(s.ToString());
    where = "RTU on " + a.serial + " (8N1): --to modbus:" + a.serial;
  } else if (!a.pty.empty()) {
    if (auto s = server.OpenPty(a.pty); !s.ok()) return Fail(s.ToString());
    where = "RTU on pty " + server.ptyPath() + " (linked at " + a.pty + ", 8N1): --to modbus:" + a.pty;
  } else {
    std::string host;
    int port = 0;
    if (auto s = ParseListen(a.listen, host, port); !s.ok()) return Fail(s.ToString());
    if (auto s = server.ListenTcp(host, port); !s.ok()) return Fail(s.ToString());
    where = "TCP " + host + ":" + std::to_string(server.port()) + ": --to modbus+tcp://" + host + ":" + std::to_string(server.port());
  }
  std::printf("controller-sim modbus: VFD '%s' at unit %d, PLC job controller at unit %d; %s\n", cfg.vfd.name.c_str(),
              cfg.vfdUnit, cfg.plcUnit, where.c_str());
  std::fflush(stdout);
  gStop.store(false);
  std::signal(SIGINT, OnStop);
  std::signal(SIGTERM, OnStop);
  std::atomic<bool> stop{false};
  std::thread t([&] {
    (void)server.Serve(stop, [](const std::string& m) {
      std::printf("event     %s\n", m.c_str());
      std::fflush(stdout);
    });
  });
  const auto t0 = std::chrono::steady_clock::now();
  while (!gStop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (a.duration > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >= a.duration) break;
  }
  stop.store(true);
  t.join();
  const auto st = server.Stats();
  std::printf("stats     %lld requests, %lld replies, %lld exceptions, %lld frames for other units skipped, %lld bad frames; "
              "PLC ran %zu blocks\n",
              static_cast<long long>(st.requests), static_cast<long long>(st.replies), static_cast<long long>(st.exceptions),
              static_cast<long long>(st.otherUnitFrames), static_cast<long long>(st.badFrames), server.PlcExecutedLines().size());
  return 0;
}

}  // namespace

int RunControllerSim(const ControllerSimArgs& a) {
  if ((a.pty.empty() ? 0 : 1) + (a.listen.empty() ? 0 : 1) + (a.serial.empty() ? 0 : 1) != 1)
    return Fail("give exactly one of --listen [HOST:]PORT, --pty PATH and --serial DEVICE");
  if (a.kind == "grbl") return RunGrblSim(a);
  if (a.kind == "modbus") return RunModbusSim(a);
  return Fail("controller-sim: unknown kind '" + a.kind + "' (grbl or modbus)");
}

}  // namespace app

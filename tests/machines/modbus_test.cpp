// Modbus against real third-party peers: Debian's mbpoll reads and writes the simulated server's
// registers over TCP and over a socat pty pair (RTU, 8N1); the VFD driver controls a
// python3-pymodbus server acting as the drive (and falls back to single-register writes when the
// drive refuses function 16); an RTU request for another unit id does not stall the server; the
// PLC job link runs programs into the simulated PLC.
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fcntl.h>
#include <filesystem>
#include <spawn.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include "../child_process.h"
#include "../peers.h"
#include "machines/modbus.h"
#include "machines/plc.h"
#include "machines/sim/modbus_sim.h"
#include "machines/vfd.h"
#include "postproc/dialect.h"
#include "postproc/resume.h"
#include "sim_fixture.h"

using namespace machines;
using namespace machines::sim;

namespace {

const std::string kMbpoll = GBCAM_MBPOLL;
const std::string kSocat = GBCAM_SOCAT;
const std::string kPython = GBCAM_PYMODBUS_PYTHON;

struct ShellRun {
  int rc = -1;
  std::string out;
};

// Runs a command line (through sh) and collects its output.
ShellRun Sh(const std::string& cmd) {
  ShellRun r;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) r.out += buf;
  const int st = ::pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

using testproc::Child;

bool WaitForPath(const std::string& p, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    if (std::filesystem::exists(p)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

int FreePort() {
  // The kernel's choice for a port nobody uses now: bind port 0 and read it back.
  ModbusSimServer probe(ModbusSimConfig{});
  EXPECT_TRUE(probe.ListenTcp("127.0.0.1", 0).ok());
  return probe.port();
}

Target TcpTarget(Protocol p, int port) {
  Target t;
  t.protocol = p;
  t.transport = Transport::kTcp;
  t.host = "127.0.0.1";
  t.port = port;
  return t;
}

// The value mbpoll printed for reference `ref` ("[17]: \t20000").
long MbpollValue(const std::string& out, int ref) {
  const std::string key = "[" + std::to_string(ref) + "]:";
  const size_t at = out.find(key);
  if (at == std::string::npos) return -1;
  return std::strtol(out.c_str() + at + key.size(), nullptr, 10);
}

// A socat pty pair: two linked terminals, what socat writes to one the other reads (RTU, 8N1).
struct PtyPair {
  std::string dir = machines_test::TempPath("");
  std::string a = dir + "ttyA", b = dir + "ttyB";
  std::unique_ptr<Child> socat;
  bool Start() {
    socat = std::make_unique<Child>(std::vector<std::string>{
        kSocat, "-d", "-d", "pty,raw,echo=0,link=" + a, "pty,raw,echo=0,link=" + b});
    return socat->started() && WaitForPath(a, 5) && WaitForPath(b, 5);
  }
};

}  // namespace

TEST(Modbus, MbpollReadsAndWritesTheSimulatedServerOverTcp) {
  GBCAM_NEED_PEER(!kMbpoll.empty(), "mbpoll (scripts/setup.sh --test)");
  ModbusSimConfig cfg;  // the generic map: 0 command, 1 set-point (0.01 Hz), 16.. readings
  ModbusSimServer server(cfg);
  ASSERT_TRUE(server.ListenTcp("127.0.0.1", 0).ok());
  server.Start();
  const std::string at = " -m tcp -p " + std::to_string(server.port()) + " -a 1 -t 4 -0 -1 127.0.0.1";
  // mbpoll writes the set-point (15000 counts = 150 Hz) and the run command ...
  ShellRun w = Sh(kMbpoll + at + " -r 1 -- 15000");
  ASSERT_EQ(w.rc, 0) << w.out;
  w = Sh(kMbpoll + at + " -r 0 -- 1");
  ASSERT_EQ(w.rc, 0) << w.out;
  // ... the drive model sees them ...
  const VfdSimState v = server.Vfd();
  EXPECT_TRUE(v.running);
  EXPECT_DOUBLE_EQ(v.setHz, 150.0);  // 15000 × 0.01 Hz, exactly representable steps
  // ... and mbpoll reads back the set-point and, after the ramp (200 Hz/s: 0.75 s), the output
  // frequency equal to it and the running bit.
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  const ShellRun r = Sh(kMbpoll + at + " -r 0 -c 20");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(MbpollValue(r.out, 1), 15000) << r.out;
  EXPECT_EQ(MbpollValue(r.out, 16), 1) << r.out;      // status: running
  EXPECT_EQ(MbpollValue(r.out, 17), 15000) << r.out;  // output frequency at the set-point
  // The PLC's input registers (function 04) at unit 2: protocol version 1, idle.
  const ShellRun p = Sh(kMbpoll + " -m tcp -p " + std::to_string(server.port()) + " -a 2 -t 3 -0 -1 -r 0 -c 20 127.0.0.1");
  ASSERT_EQ(p.rc, 0) << p.out;
  EXPECT_EQ(MbpollValue(p.out, 19), 1) << p.out;
  EXPECT_EQ(MbpollValue(p.out, 0), plc::kIdle) << p.out;
  server.Stop();
}

TEST(Modbus, MbpollOverASocatPtyPairRtu) {
  GBCAM_NEED_PEER(!kMbpoll.empty() && !kSocat.empty(), "mbpoll and socat (scripts/setup.sh --test)");
  PtyPair pair;
  ASSERT_TRUE(pair.Start()) << (pair.socat ? pair.socat->output() : "");
  ModbusSimServer server(ModbusSimConfig{});
  ASSERT_TRUE(server.OpenDevice(pair.a, 19200).ok());
  server.Start();
  const std::string at = " -m rtu -b 19200 -d 8 -P none -s 1 -a 1 -t 4 -0 -1 " + pair.b;
  ShellRun w = Sh(kMbpoll + at + " -r 1 -- 24000");
  ASSERT_EQ(w.rc, 0) << w.out;
  const ShellRun r = Sh(kMbpoll + at + " -r 0 -c 2");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(MbpollValue(r.out, 1), 24000) << r.out;
  EXPECT_DOUBLE_EQ(server.Vfd().setHz, 240.0);
  server.Stop();
}

// DEPS.md: libmodbus 3.1.6's RTU server, after a request addressed to another unit, takes the
// next frame for the reply it expects and stalls. Ours skips the foreign frame and answers the
// next one at once.
TEST(Modbus, RtuRequestToAnotherUnitDoesNotStallTheServer) {
  GBCAM_NEED_PEER(!kMbpoll.empty() && !kSocat.empty(), "mbpoll and socat (scripts/setup.sh --test)");
  PtyPair pair;
  ASSERT_TRUE(pair.Start());
  ModbusSimServer server(ModbusSimConfig{});
  ASSERT_TRUE(server.OpenDevice(pair.a, 19200).ok());
  server.Start();
  // Unit 9 is nobody: no reply (mbpoll times out) ...
  const ShellRun other = Sh(kMbpoll + " -m rtu -b 19200 -P none -a 9 -t 4 -0 -1 -o 0.3 -r 0 " + pair.b);
  EXPECT_NE(other.rc, 0) << other.out;
  // ... and unit 1, asked right after, answers every time.
  Target t;
  t.protocol = Protocol::kModbus;
  t.transport = Transport::kSerial;
  t.path = pair.b;
  t.serial.baud = 19200;
  ModbusOptions mo;
  mo.unit = 9;
  mo.responseTimeoutS = 0.3;
  mo.retries = 0;
  auto c = ModbusClient::Open(t, mo);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  for (int i = 0; i < 3; ++i) {
    (*c)->SetUnit(9);
    auto none = (*c)->ReadHolding(0, 2);
    EXPECT_EQ(none.status().code(), gbuf::ErrorCode::kTimeout) << none.status().ToString();
    (*c)->SetUnit(1);
    const auto t0 = std::chrono::steady_clock::now();
    auto mine = (*c)->ReadHolding(0, 2);
    ASSERT_TRUE(mine.ok()) << "after a frame for unit 9: " << mine.status().ToString();
    // Answered well inside the 0.3 s timeout, on the first try.
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 0.2);
  }
  EXPECT_EQ((*c)->retries(), 0);
  EXPECT_EQ(server.Stats().otherUnitFrames, 4);  // mbpoll's and ours
  server.Stop();
}

class PymodbusDrive : public ::testing::Test {
 protected:
  void Start(bool refuseMulti) {
    GBCAM_NEED_PEER(!kPython.empty(), "python3-pymodbus with python3-serial-asyncio (scripts/setup.sh --test)");
    port_ = FreePort();
    std::vector<std::string> argv = {kPython, std::string(GBCAM_TEST_SOURCE) + "/machines/pymodbus_vfd.py", std::to_string(port_)};
    if (refuseMulti) argv.push_back("--refuse-multi");
    drive_ = std::make_unique<Child>(argv);
    // pymodbus takes ~2 s to start (DEPS.md).
    ASSERT_TRUE(drive_->WaitFor("ready", 20)) << drive_->output();
    ModbusOptions mo;
    auto c = ModbusClient::Open(TcpTarget(Protocol::kModbus, port_), mo);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    client_ = std::move(*c);
  }
  // Function-16 and function-06 writes the drive saw (its registers 0x3000, 0x3001).
  std::pair<int, int> WritesSeen() {
    auto r = client_->ReadHolding(0x3000, 2);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return r.ok() ? std::make_pair(static_cast<int>((*r)[0]), static_cast<int>((*r)[1])) : std::make_pair(-1, -1);
  }
  VfdStatus WaitForRpm(Vfd& vfd, double rpm) {
    VfdStatus s;
    for (int i = 0; i < 100; ++i) {
      auto st = vfd.ReadStatus();
      EXPECT_TRUE(st.ok()) << st.status().ToString();
      if (!st.ok()) break;
      s = *st;
      if (std::fabs(s.outputRpm - rpm) < 1e-9) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return s;
  }
  int port_ = 0;
  std::unique_ptr<Child> drive_;
  std::unique_ptr<ModbusClient> client_;
};

TEST_F(PymodbusDrive, VfdDriverRunsReadsAndStopsTheDrive) {
  Start(false);
  if (!client_) return;
  Vfd vfd(*client_, *FindVfdPreset("gs20"));
  ASSERT_TRUE(vfd.Run(12000, false).ok());
  // 12 000 rpm / 60 rpm per Hz = 200 Hz = 20 000 counts of 0.01 Hz, in the drive's register.
  auto sp = client_->ReadHolding(0x2000, 2);
  ASSERT_TRUE(sp.ok());
  EXPECT_EQ((*sp)[0], 0x12);   // run | forward
  EXPECT_EQ((*sp)[1], 20000);
  EXPECT_EQ(WritesSeen(), std::make_pair(1, 0));  // one function-16 write of both registers
  const VfdStatus s = WaitForRpm(vfd, 12000);
  EXPECT_TRUE(s.running);
  EXPECT_FALSE(s.reverse);
  EXPECT_FALSE(s.fault);
  EXPECT_DOUBLE_EQ(s.outputHz, 200.0);     // 20000 × 0.01: the drive's own register, read back
  EXPECT_NEAR(s.currentA, 2.5, 1e-9);      // the drive's model: 0.5 A + 0.01 A/Hz × 200 Hz
  ASSERT_TRUE(vfd.Stop().ok());
  auto cmd = client_->ReadHolding(0x2000, 1);
  ASSERT_TRUE(cmd.ok());
  EXPECT_EQ((*cmd)[0], 0x01);
  const VfdStatus stopped = WaitForRpm(vfd, 0);
  EXPECT_FALSE(stopped.running);
  // A trip: the driver reads the fault code and clears it.
  ASSERT_TRUE(client_->WriteRegister(0x3002, 1).ok());
  auto f = vfd.ReadStatus();
  ASSERT_TRUE(f.ok());
  EXPECT_TRUE(f->fault);
  EXPECT_EQ(f->faultCode, 7);
  ASSERT_TRUE(vfd.ResetFault().ok());
  f = vfd.ReadStatus();
  ASSERT_TRUE(f.ok());
  EXPECT_FALSE(f->fault);
  // Out of range: refused before anything is written.
  EXPECT_EQ(vfd.Run(30000, false).code(), gbuf::ErrorCode::kInvalidArgument);  // above 400 Hz × 60
}

TEST_F(PymodbusDrive, DriveThatRefusesFunction16GetsSingleRegisterWrites) {
  Start(true);
  if (!client_) return;
  Vfd vfd(*client_, *FindVfdPreset("gs20"));
  ASSERT_TRUE(vfd.Run(6000, true).ok());
  EXPECT_TRUE(vfd.singleWrites());
  // The refused function-16 request changed nothing; two function-06 writes did the job.
  EXPECT_EQ(WritesSeen(), std::make_pair(0, 2));
  auto sp = client_->ReadHolding(0x2000, 2);
  ASSERT_TRUE(sp.ok());
  EXPECT_EQ((*sp)[0], 0x22);   // run | reverse
  EXPECT_EQ((*sp)[1], 10000);  // 100 Hz
  const VfdStatus s = WaitForRpm(vfd, 6000);
  EXPECT_TRUE(s.running);
  EXPECT_TRUE(s.reverse);
  ASSERT_TRUE(vfd.Stop().ok());
  EXPECT_EQ(WritesSeen(), std::make_pair(0, 3));
}

TEST(Modbus, VfdSetPointScaling) {
  // Counts = rpm / rpm_per_hz / hz_per_count, to the nearest count.
  ModbusSimServer server(ModbusSimConfig{});
  ASSERT_TRUE(server.ListenTcp("127.0.0.1", 0).ok());
  server.Start();
  auto c = ModbusClient::Open(TcpTarget(Protocol::kModbus, server.port()), ModbusOptions{});
  ASSERT_TRUE(c.ok());
  VfdMap m = *FindVfdPreset("yl620");  // 0.1 Hz counts
  Vfd vfd(**c, m);
  EXPECT_EQ(*vfd.SetPointCounts(24000), 4000);  // 400 Hz
  EXPECT_EQ(*vfd.SetPointCounts(12003), 2001);  // 200.05 Hz rounds to 200.1 (half away from zero)
  EXPECT_EQ(*vfd.SetPointCounts(12002), 2000);  // 200.033 Hz rounds to 200.0
  EXPECT_EQ(vfd.SetPointCounts(24001).status().code(), gbuf::ErrorCode::kInvalidArgument);
  EXPECT_EQ(vfd.SetPointCounts(-1).status().code(), gbuf::ErrorCode::kInvalidArgument);
  EXPECT_EQ(vfd.SetPointCounts(std::nan("")).status().code(), gbuf::ErrorCode::kInvalidArgument);
  m.minHz = 100;
  Vfd vfd2(**c, m);
  EXPECT_EQ(vfd2.SetPointCounts(5999).status().code(), gbuf::ErrorCode::kInvalidArgument);
  // A map with an address out of range is refused whole.
  m.statusRegister = 70000;
  EXPECT_EQ(CheckVfdMap(m).code(), gbuf::ErrorCode::kInvalidArgument);
  server.Stop();
}

TEST(Modbus, SimulatedDriveRefusingFunction16) {
  ModbusSimConfig cfg;
  cfg.refuseMultiWrite = true;
  ModbusSimServer server(cfg);
  ASSERT_TRUE(server.ListenTcp("127.0.0.1", 0).ok());
  server.Start();
  auto c = ModbusClient::Open(TcpTarget(Protocol::kModbus, server.port()), ModbusOptions{});
  ASSERT_TRUE(c.ok());
  // A direct function-16 write: exception 1, named.
  const gbuf::Status s = (*c)->WriteRegisters(0, {1, 2});
  EXPECT_EQ(s.code(), gbuf::ErrorCode::kModbusException);
  EXPECT_EQ((*c)->lastException(), ModbusException::kIllegalFunction);
  EXPECT_NE(s.message().find("illegal function"), std::string::npos) << s.message();
  VfdMap m = *FindVfdPreset("generic");
  m.write = VfdWrite::kMulti;  // told never to fall back: the error stands
  Vfd strict(**c, m);
  EXPECT_EQ(strict.Run(6000, false).code(), gbuf::ErrorCode::kModbusException);
  m.write = VfdWrite::kAuto;
  Vfd vfd(**c, m);
  ASSERT_TRUE(vfd.Run(6000, false).ok());
  EXPECT_TRUE(vfd.singleWrites());
  EXPECT_DOUBLE_EQ(server.Vfd().setHz, 100.0);
  EXPECT_TRUE(server.Vfd().running);
  server.Stop();
}

namespace {

ModbusSimConfig FastPlc() {
  ModbusSimConfig c;
  c.timeScale = 50;
  c.plcQueue = 8;
  c.plcMachine.accelMmPerS2 = 2000;
  c.plcMachine.maxRateMmPerMin = 12000;
  return c;
}

}  // namespace

TEST(Plc, StreamsAProgramThroughTheJobLinkOverTcp) {
  ModbusSimServer server(FastPlc());
  ASSERT_TRUE(server.ListenTcp("127.0.0.1", 0).ok());
  server.Start();
  ModbusOptions mo;
  mo.unit = 2;
  auto c = ModbusClient::Open(TcpTarget(Protocol::kPlc, server.port()), mo);
  ASSERT_TRUE(c.ok());
  const toolpath::Program prog = machines_test::WaveProgram(300);
  PlcStreamOptions o;
  o.pollIntervalS = 0.01;
  const PlcStreamResult r = StreamToPlc(**c, prog, "wave.ngc", o);
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  // Every line with something to do, once and in order (the comment line is not a block).
  std::vector<std::string> expect(prog.lines.begin() + 1, prog.lines.end());
  EXPECT_EQ(server.PlcExecutedLines(), expect);
  EXPECT_EQ(r.linesQueued, static_cast<int64_t>(expect.size()));
  EXPECT_GT(r.busyRetries, 0);  // the 8-block queue filled: flow control by exception 6 worked
  EXPECT_EQ(r.last.state, plc::kIdle);
  EXPECT_NEAR(r.last.posMm[2], 5.0, 1e-3);  // the last move: G0 Z5 (µm resolution)
  server.Stop();
}

TEST(Plc, RefusedBlockNamesItsLineAndResumes) {
  ModbusSimServer server(FastPlc());
  const std::string path = machines_test::TempPath("plc");
  ASSERT_TRUE(server.OpenPty(path).ok());  // RTU this time
  server.Start();
  Target t;
  t.protocol = Protocol::kPlc;
  t.transport = Transport::kSerial;
  t.path = path;
  ModbusOptions mo;
  mo.unit = 2;
  auto c = ModbusClient::Open(t, mo);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  toolpath::Program prog = machines_test::WaveProgram(60);
  prog.lines[40] = "G1 X20 Y0 G0";  // two motion words: refused (grbl error 21)
  PlcStreamOptions o;
  o.pollIntervalS = 0.01;
  const PlcStreamResult r = StreamToPlc(**c, prog, "wave.ngc", o);
  ASSERT_FALSE(r.status.ok());
  EXPECT_EQ(r.status.code(), gbuf::ErrorCode::kControllerError);
  EXPECT_EQ(r.status.loc().line, 41) << r.status.ToString();
  EXPECT_NE(r.status.ToString().find("error 21"), std::string::npos) << r.status.ToString();
  EXPECT_EQ(r.resumeLine, 41);
  // Lines before it ran (the motion core finishes what it had); the refused one and what
  // followed did not.
  std::vector<std::string> ran;
  for (int i = 0; i < 200; ++i) {
    ran = server.PlcExecutedLines();
    if (ran.size() >= 39) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ran = server.PlcExecutedLines();
  ASSERT_EQ(ran.size(), 39u);
  EXPECT_EQ(ran.back(), prog.lines[39]);
  // Fixed and resumed from its line, the modal state (the feed) rebuilt first: the reset that
  // starts a job clears it, as it does on grbl.
  prog.lines[40] = "G1 X20 Y0";
  postproc::ResumeOptions ro;
  ro.reader.dialect = postproc::FindDialect("grbl");
  ro.dialect = ro.reader.dialect;
  auto plan = postproc::PlanResume(prog.Text(), "wave.ngc", r.resumeLine, ro);
  ASSERT_TRUE(plan.ok()) << plan.status().ToString();
  PlcStreamOptions o2 = o;
  o2.firstLine = plan->line;
  o2.preamble = plan->preamble;
  const PlcStreamResult r2 = StreamToPlc(**c, prog, "wave.ngc", o2);
  ASSERT_TRUE(r2.status.ok()) << r2.status.ToString();
  ran = server.PlcExecutedLines();
  // The preamble's comment line is no block.
  ASSERT_EQ(ran.size(), plan->preamble.size() - 1 + prog.lines.size() - 40);
  EXPECT_EQ(ran[plan->preamble.size() - 1], prog.lines[40]);
  EXPECT_EQ(ran.back(), prog.lines.back());
  server.Stop();
}

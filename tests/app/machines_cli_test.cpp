// gbcam send, controller-sim and spindle as a user runs them: one gbcam process simulating the
// controller, another sending to it; exit codes, messages, the executed-line log.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "../child_process.h"

#include "cli_util.h"

namespace fs = std::filesystem;

namespace {

using clitest::Result;
using clitest::Slurp;

Result Gbcam(const std::string& args) { return clitest::Run(args, GBCAM_BIN, "gbcam-machines-cli"); }

fs::path TempDir(const std::string& name) { return clitest::TempDir("gbcam-machines-cli", name); }

// A grbl program of `n` short moves (grbl dialect: no M6, no canned cycles).
std::string Program(int n) {
  std::string s = "(machines cli test)\nG21 G90 G17 G94\nG0 Z5\nS10000 M3\nG0 X0 Y0\nG1 Z-1 F3000\n";
  char b[64];
  for (int k = 1; k <= n; ++k) {
    std::snprintf(b, sizeof b, "G1 X%.3f Y%.3f\n", k * 0.5, 3 * std::sin(k * 0.1));
    s += b;
  }
  return s + "G0 Z5\nM5\nM2\n";
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> v;
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l)) v.push_back(l);
  return v;
}

// The port a simulator printed ("... TCP 127.0.0.1:40123: ..." or "listening on 127.0.0.1:40123").
int PortIn(const std::string& out) {
  std::smatch m;
  if (std::regex_search(out, m, std::regex(R"(127\.0\.0\.1:(\d+))"))) return std::stoi(m[1]);
  return 0;
}

std::unique_ptr<testproc::Child> Sim(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {GBCAM_BIN};
  argv.insert(argv.end(), args.begin(), args.end());
  return std::make_unique<testproc::Child>(argv);
}

}  // namespace

TEST(MachinesCli, HelpForEveryMachinesCommand) {
  for (const char* sub : {"send", "controller-sim", "controller-sim grbl", "controller-sim modbus", "spindle"}) {
    const Result r = Gbcam(std::string(sub) + " --help");
    EXPECT_EQ(r.rc, 0) << sub << ": " << r.err;
    EXPECT_NE(r.out.find("--"), std::string::npos) << sub;
  }
}

// The whole loop over a pty, two processes: controller-sim grbl writes the lines it executed, and
// they are the program.
TEST(MachinesCli, SendToControllerSimOverAPty) {
  const fs::path dir = TempDir("pty");
  const std::string prog = (dir / "job.nc").string(), pty = (dir / "grbl").string(), log = (dir / "executed.log").string();
  std::ofstream(prog) << Program(800);
  auto sim = Sim({"controller-sim", "grbl", "--pty", pty, "--time-scale", "40", "--log", log, "--duration", "120"});
  ASSERT_TRUE(sim->WaitFor("listening", 20)) << sim->output();
  const Result r = Gbcam("send " + prog + " --to grbl:" + pty);
  EXPECT_EQ(r.rc, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("done      809 lines acknowledged"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("control   grbl 1.1h"), std::string::npos) << r.out;
  EXPECT_EQ(sim->Stop(), 0);
  EXPECT_NE(sim->output().find("809 executed"), std::string::npos) << sim->output();
  EXPECT_EQ(Lines(Slurp(log)), Lines(Slurp(prog)));
}

// An error on a line: exit 4, the file:line, the move, the line to resume at; the resume runs
// the rest after rebuilding the modal state.
TEST(MachinesCli, ErrorStopsWithTheLineAndFromLineResumes) {
  const fs::path dir = TempDir("fault");
  const std::string prog = (dir / "job.nc").string(), log = (dir / "executed.log").string();
  std::ofstream(prog) << Program(600);
  auto sim = Sim({"controller-sim", "grbl", "--listen", "0", "--time-scale", "40", "--status-mask", "3", "--fault",
                  "error:300:33", "--log", log, "--duration", "120"});
  ASSERT_TRUE(sim->WaitFor("listening", 20)) << sim->output();
  const int port = PortIn(sim->output());
  ASSERT_GT(port, 0) << sim->output();
  const std::string to = " --to grbl+tcp://127.0.0.1:" + std::to_string(port);
  const Result r = Gbcam("send " + prog + to);
  EXPECT_EQ(r.rc, 4) << r.out << r.err;
  EXPECT_NE(r.err.find(prog + ":300: error E34"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("error:33"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(", move "), std::string::npos) << r.err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.err, m, std::regex(R"(--from-line (\d+))"))) << r.err;
  const int from = std::stoi(m[1]);
  EXPECT_LE(from, 300);
  const Result again = Gbcam("send " + prog + to + " --from-line " + std::to_string(from) + " --spin-up 0.5");
  EXPECT_EQ(again.rc, 0) << again.out << again.err;
  EXPECT_NE(again.out.find("resume    at line " + std::to_string(from)), std::string::npos) << again.out;
  EXPECT_NE(again.out.find("S10000 M3"), std::string::npos) << again.out;  // the spindle comes back on
  EXPECT_EQ(sim->Stop(), 0);
  // Executed: lines up to the stop, the preamble, then the rest of the program.
  const std::vector<std::string> ran = Lines(Slurp(log)), want = Lines(Slurp(prog));
  ASSERT_FALSE(ran.empty());
  EXPECT_EQ(ran.back(), want.back());
  EXPECT_EQ(ran[static_cast<size_t>(from) - 2], want[static_cast<size_t>(from) - 2]);
}

TEST(MachinesCli, SpindleAgainstTheSimulatedDrive) {
  auto sim = Sim({"controller-sim", "modbus", "--listen", "0", "--duration", "60"});
  ASSERT_TRUE(sim->WaitFor("modbus+tcp://", 20)) << sim->output();
  const int port = PortIn(sim->output());
  ASSERT_GT(port, 0);
  const std::string to = " --to modbus+tcp://127.0.0.1:" + std::to_string(port);
  Result r = Gbcam("spindle" + to + " --rpm 6000 --wait");
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("set-point 10000 counts"), std::string::npos) << r.out;  // 6000 / 60 / 0.01
  EXPECT_NE(r.out.find("at speed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("running, 100.00 Hz = 6000 rpm"), std::string::npos) << r.out;
  r = Gbcam("spindle" + to + " --stop");
  EXPECT_EQ(r.rc, 0) << r.err;
  r = Gbcam("spindle" + to + " --rpm 99999");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("outside the drive's"), std::string::npos) << r.err;
  r = Gbcam("spindle" + to + " --vfd gs20 --status");  // the wrong map for this drive
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("illegal data address"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("right map"), std::string::npos) << r.err;
  r = Gbcam("spindle" + to + " --vfd no-such-drive --status");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("no-such-drive"), std::string::npos) << r.err;
  EXPECT_EQ(sim->Stop(), 0);
}

TEST(MachinesCli, SendToThePlcJobLink) {
  const fs::path dir = TempDir("plc");
  const std::string prog = (dir / "job.nc").string();
  std::ofstream(prog) << Program(120);
  auto sim = Sim({"controller-sim", "modbus", "--listen", "0", "--time-scale", "50", "--duration", "60"});
  ASSERT_TRUE(sim->WaitFor("modbus+tcp://", 20)) << sim->output();
  const int port = PortIn(sim->output());
  const Result r = Gbcam("send " + prog + " --to plc+tcp://127.0.0.1:" + std::to_string(port));
  EXPECT_EQ(r.rc, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("done      128 blocks"), std::string::npos) << r.out;  // the comment line is no block
  EXPECT_EQ(sim->Stop(), 0);
  EXPECT_NE(sim->output().find("PLC ran 128 blocks"), std::string::npos) << sim->output();
}

TEST(MachinesCli, BadInputIsRefusedWithTheReason) {
  const fs::path dir = TempDir("bad");
  const std::string prog = (dir / "job.nc").string();
  std::ofstream(prog) << Program(5);
  Result r = Gbcam("send " + (dir / "missing.nc").string() + " --to grbl+tcp://127.0.0.1:9");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("missing.nc"), std::string::npos) << r.err;
  r = Gbcam("send " + prog + " --to serial:/dev/ttyUSB0");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("unknown kind of target"), std::string::npos) << r.err;
  r = Gbcam("send " + prog + " --to grbl+tcp://127.0.0.1:1");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("cannot connect"), std::string::npos) << r.err;
  r = Gbcam("send " + prog + " --to grbl:/dev/gbcam-no-such-port");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("/dev/gbcam-no-such-port"), std::string::npos) << r.err;
  r = Gbcam("send " + prog + " --to grbl+tcp://127.0.0.1:9 --from-line 999");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("--from-line 999"), std::string::npos) << r.err;
  r = Gbcam("controller-sim grbl --listen 0 --fault explode:3 --duration 1");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("explode"), std::string::npos) << r.err;
  r = Gbcam("controller-sim grbl --duration 1");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("--listen"), std::string::npos) << r.err;
}

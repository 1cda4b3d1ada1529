// The simulated grbl controller on its own, deterministically: a host in the same process that
// reacts the instant a reply arrives (virtual time), so every figure here is exact and repeatable.
// These check the simulator the other tests rely on, against grbl's documented behaviour.
#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <regex>

#include "machines/sim/grbl_sim.h"
#include "machines/grbl.h"

using namespace machines;
using namespace machines::sim;

namespace {

struct HostRun {
  int oks = 0, errors = 0;
  std::vector<std::string> pushed;  // everything else the controller said
  GrblSimStats stats;
  std::vector<std::string> executed;
  double endS = 0;
};

enum class HostMode { kNoFlowControl, kSendResponse, kCharacterCounting };

// A host with zero latency: it sends the moment its protocol allows.
HostRun Drive(const std::vector<std::string>& lines, HostMode mode, GrblSimConfig cfg = {}) {
  GrblEngine e(cfg, {});
  e.PowerUp(0);
  HostRun r;
  std::deque<int> inflight;
  int inflightBytes = 0;
  size_t next = 0;
  double t = 0;
  std::string rx;
  for (int guard = 0; guard < 10000000; ++guard) {
    rx += e.TakeOutput(t);
    size_t nl;
    while ((nl = rx.find('\n')) != std::string::npos) {
      std::string l = rx.substr(0, nl);
      rx.erase(0, nl + 1);
      if (!l.empty() && l.back() == '\r') l.pop_back();
      const Reply rep = ParseReply(l);
      if (rep.kind == ReplyKind::kOk || rep.kind == ReplyKind::kError) {
        (rep.kind == ReplyKind::kOk ? r.oks : r.errors)++;
        if (!inflight.empty()) {
          inflightBytes -= inflight.front();
          inflight.pop_front();
        }
      } else if (rep.kind != ReplyKind::kEmpty && rep.kind != ReplyKind::kWelcome) {
        r.pushed.push_back(l);
      }
    }
    while (next < lines.size()) {
      const int bytes = static_cast<int>(lines[next].size()) + 1;
      const bool fits = mode == HostMode::kNoFlowControl ||
                        (mode == HostMode::kSendResponse ? inflight.empty() : inflightBytes + bytes <= kGrblRxBufferBytes);
      if (!fits) break;
      e.HostWrite(lines[next] + "\n", t);
      inflight.push_back(bytes);
      inflightBytes += bytes;
      ++next;
    }
    const double te = std::min(e.NextEventTime(), e.NextOutputTime());
    if (!std::isfinite(te)) break;  // nothing more will happen
    t = std::max(t, te);
    e.AdvanceTo(t);
  }
  r.stats = e.stats();
  r.executed = e.executedLines();
  r.endS = t;
  return r;
}

std::vector<std::string> Segments(int n, double stepMm, double feed) {
  std::vector<std::string> v = {"G21 G90 G94", "G1 X0 Y0 F" + std::to_string(static_cast<int>(feed))};
  char b[64];
  for (int k = 1; k <= n; ++k) {
    std::snprintf(b, sizeof b, "X%.2fY%.2f", k * stepMm, 0.0);
    v.push_back(b);
  }
  return v;
}

}  // namespace

// A host that does not count: everything written at once. At 115 200 baud the bytes arrive far
// faster than the planner frees room, the 127-byte RX buffer fills and the rest of the bytes are
// lost on the board, so lines are lost or run into each other — the failure users of naive
// senders report (grbl's simulator: 40 lines, 39 replies).
TEST(SimEngine, WithoutFlowControlBytesAreLostAsOnTheBoard) {
  const std::vector<std::string> lines = Segments(40, 5, 600);
  int64_t bytes = 0;
  for (const auto& l : lines) bytes += static_cast<int64_t>(l.size()) + 1;
  const HostRun r = Drive(lines, HostMode::kNoFlowControl);
  EXPECT_GT(r.stats.bytesDropped, 0);
  EXPECT_EQ(r.stats.bytesReceived, bytes);
  EXPECT_LT(r.oks + r.errors, static_cast<int>(lines.size()));
  EXPECT_LT(r.executed.size(), lines.size());
  // Every line the parser saw got exactly one reply.
  EXPECT_EQ(r.oks + r.errors, r.stats.linesReceived);
  // The same program with character counting: nothing lost, all executed.
  const HostRun c = Drive(lines, HostMode::kCharacterCounting);
  EXPECT_EQ(c.stats.bytesDropped, 0);
  EXPECT_EQ(c.oks, static_cast<int>(lines.size()));
  EXPECT_EQ(c.executed, lines);
  EXPECT_LE(c.stats.maxRxBytes, kGrblRxBufferBytes);
}

// Short segments at speed: each block runs 1.2 ms (0.06 mm at 50 mm/s) and a 12-byte line takes
// 1.04 ms on the wire. Character counting keeps lines queued in the RX buffer, so the machine sets
// the pace: 90 mm at 50 mm/s, 1.8 s. Send-response waits for each reply's 4 bytes (0.35 ms)
// before the next line: 16 bytes of wire per line, 1500 × 16 × 86.8 µs = 2.08 s, and the planner
// never fills — grbl's interface document's argument, reproduced. (It runs partly empty and
// slower, not dry: a planner that sees fewer blocks plans a slower speed it can stop from.)
TEST(SimEngine, SendResponseIsBoundByTheWireCharacterCountingByTheMachine) {
  GrblSimConfig cfg;
  cfg.accelMmPerS2 = 5000;
  cfg.maxRateMmPerMin = 6000;
  const std::vector<std::string> lines = Segments(1500, 0.06, 3000);
  const HostRun cc = Drive(lines, HostMode::kCharacterCounting, cfg);
  const HostRun sr = Drive(lines, HostMode::kSendResponse, cfg);
  ASSERT_EQ(cc.executed, lines);
  ASSERT_EQ(sr.executed, lines);
  EXPECT_EQ(cc.stats.starvations, 0) << cc.stats.starvedS << " s";
  const double byteS = 10.0 / 115200;
  // Machine-bound: the path at cruise plus one acceleration and one deceleration (0.25 mm each
  // at 5000 mm/s², 0.01 s each instead of 0.005 s at cruise), within 1 %.
  EXPECT_NEAR(cc.endS, 90.0 / 50.0 + 0.01, 0.01 * 1.81);
  EXPECT_EQ(cc.stats.maxPlannerBlocks, kGrblPlannerBlocks);
  // Wire-bound: every line and its reply, back to back, within 1 %.
  EXPECT_NEAR(sr.endS, 1500 * 16 * byteS, 0.01 * 2.08);
  EXPECT_LT(sr.stats.maxPlannerBlocks, kGrblPlannerBlocks);
  std::printf("character counting %.3f s (planner up to %d blocks), send-response %.3f s (up to %d)\n", cc.endS,
              cc.stats.maxPlannerBlocks, sr.endS, sr.stats.maxPlannerBlocks);
}

// The time a long straight move takes: a trapezoid at the machine's acceleration. 100 mm at
// 3000 mm/min (50 mm/s) with 500 mm/s²: 0.1 s up, 0.1 s down (2.5 mm each), 95 mm at 50 mm/s.
TEST(SimEngine, MoveTimeIsTheTrapezoid) {
  GrblSimConfig cfg;
  cfg.accelMmPerS2 = 500;
  cfg.maxRateMmPerMin = 6000;
  const HostRun r = Drive({"G21 G90", "G1 X100 F3000"}, HostMode::kCharacterCounting, cfg);
  ASSERT_EQ(r.executed.size(), 2u);
  const double want = 0.1 + 0.1 + 95.0 / 50.0;
  // The move starts once its line has come over the wire (22 bytes, 10 bits each at 115 200
  // baud) and lasts the trapezoid, to rounding.
  EXPECT_NEAR(r.stats.lastBlockEndS - r.stats.firstBlockS, want, 1e-9);
  EXPECT_NEAR(r.stats.firstBlockS, 22 * 10.0 / 115200, 1e-9);
}

TEST(SimEngine, HoldThenResetKeepsThePositionResetInMotionAlarms) {
  GrblSimConfig cfg;
  auto run = [&](bool holdFirst) {
    GrblEngine e(cfg, {});
    e.PowerUp(0);
    e.HostWrite("G1 X200 F1200\n", 0);
    e.AdvanceTo(1.0);  // moving at 20 mm/s
    EXPECT_EQ(e.state(), GrblState::kRun);
    double t = 1.0;
    if (holdFirst) {
      e.HostWrite("!", t);
      t = 2.0;  // 20 mm/s at 500 mm/s² stops in 0.04 s
      e.AdvanceTo(t);
      EXPECT_EQ(e.state(), GrblState::kHold);
    }
    e.HostWrite("\x18", t);
    e.AdvanceTo(t + 0.1);
    return std::make_pair(e.TakeOutput(t + 1), e.state());
  };
  const auto [held, heldState] = run(true);
  EXPECT_EQ(held.find("ALARM"), std::string::npos) << held;
  EXPECT_EQ(heldState, GrblState::kIdle);
  const auto [moving, movingState] = run(false);
  EXPECT_NE(moving.find("ALARM:3"), std::string::npos) << moving;
  EXPECT_NE(moving.find("[MSG:'$H'|'$X' to unlock]"), std::string::npos) << moving;
  EXPECT_EQ(movingState, GrblState::kAlarm);
}

TEST(SimEngine, StatusReportsInGrblsFormat) {
  GrblSimConfig cfg;
  cfg.statusMask = 3;
  GrblEngine e(cfg, {});
  e.PowerUp(0);
  e.TakeOutput(1);
  e.HostWrite("G1 X10 F600\n?", 0);
  e.AdvanceTo(0.5);
  const std::string out = e.TakeOutput(1);
  const std::regex report(R"(<Run\|MPos:[-0-9.]+,[-0-9.]+,[-0-9.]+\|Bf:14,127\|FS:[0-9]+,0(\|WCO:0\.000,0\.000,0\.000)?>)");
  bool found = false;
  size_t at = 0;
  while (at < out.size()) {
    const size_t nl = out.find("\r\n", at);
    const std::string l = out.substr(at, nl - at);
    if (!l.empty() && l[0] == '<') {
      found = true;
      EXPECT_TRUE(std::regex_match(l, report)) << l;
      StatusReport s;
      EXPECT_TRUE(ParseStatusReport(l, s).ok()) << l;
    }
    if (nl == std::string::npos) break;
    at = nl + 2;
  }
  EXPECT_TRUE(found) << out;
}

TEST(SimEngine, CheckModeParsesAndRunsNothing) {
  GrblEngine e(GrblSimConfig{}, {});
  e.PowerUp(0);
  e.HostWrite("$C\nG1 X10 F100\nG1 X1 X2\nG33 Z-5 K1\n$C\n", 0);
  e.AdvanceTo(1);
  const std::string out = e.TakeOutput(2);
  EXPECT_NE(out.find("[MSG:Enabled]"), std::string::npos);
  EXPECT_NE(out.find("error:25"), std::string::npos) << out;  // the repeated X
  EXPECT_NE(out.find("error:20"), std::string::npos) << out;  // G33 (spindle-synchronised motion): grbl has none
  EXPECT_NE(out.find("[MSG:Disabled]"), std::string::npos);
  EXPECT_TRUE(e.executedLines().empty());
  EXPECT_EQ(e.stats().blocksExecuted, 0);
  EXPECT_EQ(e.state(), GrblState::kIdle);
}

TEST(SimEngine, FaultsParseAndRefuseNonsense) {
  auto f = ParseFault("stall:300:2.5");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->kind, FaultKind::kStall);
  EXPECT_EQ(f->line, 300);
  EXPECT_DOUBLE_EQ(f->seconds, 2.5);
  for (const char* bad : {"stall", "explode:3", "alarm:0", "alarm:x", "error:5:999", "disconnect:4:1", "drop-bytes:9:-1"})
    EXPECT_EQ(ParseFault(bad).status().code(), gbuf::ErrorCode::kInvalidArgument) << bad;
}

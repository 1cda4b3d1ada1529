// The streamer against the simulated grbl controller, over a pty and over TCP: every line
// executed once and in order, the RX buffer never overrun, the planner never starved.
#include <gtest/gtest.h>

#include <chrono>

#include "sim_fixture.h"

using namespace machines;
using namespace machines::sim;
using machines_test::WaveProgram;

namespace {

GrblSimConfig FastMachine(double timeScale) {
  GrblSimConfig c;
  c.timeScale = timeScale;
  c.accelMmPerS2 = 2000;
  c.maxRateMmPerMin = 12000;
  c.statusMask = 3;  // Bf in status reports: the resume line is exact
  return c;
}

struct StreamRunResult {
  StreamResult result;
  std::vector<std::string> executed;
  GrblSimStats stats;
  double wallS = 0;
};

enum class Via { kPty, kTcp };

StreamRunResult StreamThrough(Via via, const toolpath::Program& prog, GrblSimConfig cfg, std::vector<Fault> faults = {},
                  StreamOptions opt = {}) {
  StreamRunResult r;
  GrblServer server(cfg, std::move(faults));
  std::unique_ptr<Link> link;
  if (via == Via::kTcp) {
    EXPECT_TRUE(server.ListenTcp("127.0.0.1", 0).ok());
    server.Start();
    auto l = OpenTcp("127.0.0.1", server.port(), 2.0);
    EXPECT_TRUE(l.ok()) << l.status().ToString();
    if (!l.ok()) return r;
    link = std::move(*l);
  } else {
    const std::string path = machines_test::TempPath("grbl");
    EXPECT_TRUE(server.OpenPty(path).ok());
    server.Start();
    SerialOptions so;
    auto l = OpenSerial(path, so);
    EXPECT_TRUE(l.ok()) << l.status().ToString();
    if (!l.ok()) return r;
    link = std::move(*l);
  }
  const auto t0 = std::chrono::steady_clock::now();
  Streamer streamer;
  r.result = streamer.Stream(*link, prog, "wave.ngc", opt);
  r.wallS = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  link->Close();
  server.Stop();
  r.executed = server.ExecutedLines();
  r.stats = server.Stats();
  return r;
}

void ExpectWholeProgram(const StreamRunResult& r, const toolpath::Program& prog) {
  ASSERT_TRUE(r.result.status.ok()) << r.result.status.ToString();
  EXPECT_EQ(r.result.linesAcked, static_cast<int64_t>(prog.lines.size()));
  // No line lost, none repeated, all in order: the executed-line log is the program.
  ASSERT_EQ(r.executed.size(), prog.lines.size());
  for (size_t i = 0; i < prog.lines.size(); ++i) ASSERT_EQ(r.executed[i], prog.lines[i]) << "line " << i + 1;
  EXPECT_EQ(r.stats.bytesDropped, 0);
  EXPECT_LE(r.stats.maxRxBytes, kGrblRxBufferBytes);
  EXPECT_LE(r.result.maxBytesInFlight, kGrblRxBufferBytes);
}

}  // namespace

// Acceptance: 50 000 lines at a simulated 115 200 baud (11 520 bytes/s, ~1 MB: ~90 s of wire
// time) with no lost or repeated line and a planner that never runs empty while lines remain —
// measured on the simulator's virtual clock, which runs 60x faster than real time here so the
// test takes seconds (the clock waits for the host instead of counting its scheduling delays).
TEST(Stream, FiftyThousandLinesOverPty) {
  const toolpath::Program prog = WaveProgram(50000);
  const StreamRunResult r = StreamThrough(Via::kPty, prog, FastMachine(60));
  ExpectWholeProgram(r, prog);
  EXPECT_EQ(r.stats.starvations, 0) << "starved " << r.stats.starvedS << " s (longest " << r.stats.longestStarveS << " s)";
  // The wire alone takes bytes / 11 520 s; the machine cannot finish sooner.
  int64_t bytes = 0;
  for (const auto& l : prog.lines) bytes += static_cast<int64_t>(l.size()) + 1;
  EXPECT_GE(r.stats.virtualS, static_cast<double>(bytes) / 11520.0);
  std::printf("pty: %zu lines, %lld bytes, %.1f s virtual, %.1f s wall, max RX %d, max planner %d, grace waits %lld\n",
              prog.lines.size(), static_cast<long long>(bytes), r.stats.virtualS, r.wallS, r.stats.maxRxBytes,
              r.stats.maxPlannerBlocks, static_cast<long long>(r.stats.hostGraceWaits));
}

TEST(Stream, FiftyThousandLinesOverTcp) {
  const toolpath::Program prog = WaveProgram(50000);
  const StreamRunResult r = StreamThrough(Via::kTcp, prog, FastMachine(60));
  ExpectWholeProgram(r, prog);
  EXPECT_EQ(r.stats.starvations, 0) << "starved " << r.stats.starvedS << " s (longest " << r.stats.longestStarveS << " s)";
  std::printf("tcp: %zu lines, %.1f s virtual, %.1f s wall, max RX %d, max planner %d\n", prog.lines.size(),
              r.stats.virtualS, r.wallS, r.stats.maxRxBytes, r.stats.maxPlannerBlocks);
}

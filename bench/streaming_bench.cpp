// Streaming throughput and planner starvation: character counting (gbcam send's default) against
// send-response (the baseline: one line per reply), on the simulated grbl controller at 115 200
// baud with a host that answers the instant a reply arrives (so the figures are the protocol's,
// not this machine's scheduling). Programs of short straight segments at 3000 mm/min: the shorter
// the segment, the more the wire matters. Both modes must execute every line (checked before a
// figure is printed). Figures are machine seconds (the simulator's virtual clock, exact and
// repeatable); the last column is how fast the simulator itself runs, in lines per real second.
//
// Plain main (no Google Benchmark: the figures are simulated time, one run each).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <string>
#include <vector>

#include "machines/grbl.h"
#include "machines/sim/grbl_sim.h"

using namespace machines;
using namespace machines::sim;

namespace {

struct Outcome {
  double machineS = 0, realS = 0;
  GrblSimStats stats;
  bool allExecuted = false;
};

Outcome Run(const std::vector<std::string>& lines, bool characterCounting, const GrblSimConfig& cfg) {
  const auto t0 = std::chrono::steady_clock::now();
  GrblEngine e(cfg, {});
  e.PowerUp(0);
  std::deque<int> inflight;
  int bytesInFlight = 0;
  size_t next = 0;
  double t = 0;
  std::string rx;
  while (true) {
    rx += e.TakeOutput(t);
    size_t nl;
    while ((nl = rx.find('\n')) != std::string::npos) {
      std::string l = rx.substr(0, nl);
      rx.erase(0, nl + 1);
      if (!l.empty() && l.back() == '\r') l.pop_back();
      const ReplyKind k = ParseReply(l).kind;
      if ((k == ReplyKind::kOk || k == ReplyKind::kError) && !inflight.empty()) {
        bytesInFlight -= inflight.front();
        inflight.pop_front();
      }
    }
    while (next < lines.size()) {
      const int b = static_cast<int>(lines[next].size()) + 1;
      if (characterCounting ? bytesInFlight + b > kGrblRxBufferBytes : !inflight.empty()) break;
      e.HostWrite(lines[next] + "\n", t);
      inflight.push_back(b);
      bytesInFlight += b;
      ++next;
    }
    const double te = std::min(e.NextEventTime(), e.NextOutputTime());
    if (!std::isfinite(te)) break;
    t = std::max(t, te);
    e.AdvanceTo(t);
  }
  Outcome o;
  o.machineS = e.stats().lastBlockEndS - e.stats().firstBlockS;
  o.realS = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  o.stats = e.stats();
  o.allExecuted = e.executedLines() == lines;
  return o;
}

}  // namespace

int main() {
  GrblSimConfig cfg;
  cfg.accelMmPerS2 = 5000;
  cfg.maxRateMmPerMin = 6000;
  const double feed = 3000, v = feed / 60;
  const int n = 5000;
  std::printf("## Streaming to grbl (issue 23): character counting against send-response\n\n"
              "`streaming_bench`: straight segments into the simulated grbl 1.1 (machines/sim: RX buffer, planner "
              "with grbl's junction speeds) with a host that answers the instant a reply arrives, so the figures "
              "are the protocol's, in the simulator's machine time. Checked before a row is printed: both modes "
              "executed every line, and neither finished sooner than length / feed (the analytic bound at cruise).\n\n"
              "```\n");
  std::printf("streaming: %d straight segments at %.0f mm/min, 115200 baud 8N1 (86.8 us a byte), grbl RX 127 bytes, "
              "15-block planner, %.0f mm/s^2\n\n", n, feed, cfg.accelMmPerS2);
  std::printf("%8s %9s %9s | %10s %8s %8s %7s | %10s %8s %8s %7s | %8s\n", "seg_mm", "block_ms", "line_ms", "cc_mach_s",
              "cc_vs_id", "cc_stv", "cc_plan", "sr_mach_s", "sr_vs_id", "sr_stv", "sr_plan", "lines/s");
  for (double seg : {0.02, 0.04, 0.06, 0.1, 0.2, 0.5, 1.0}) {
    std::vector<std::string> lines = {"G21 G90 G94", "G1 X0 Y0 F3000"};
    char b[64];
    for (int k = 1; k <= n; ++k) {
      std::snprintf(b, sizeof b, "X%.2fY0", k * seg);
      lines.push_back(b);
    }
    const Outcome cc = Run(lines, true, cfg), sr = Run(lines, false, cfg);
    if (!cc.allExecuted || !sr.allExecuted) {
      std::fprintf(stderr, "streaming_bench: a mode lost lines (segment %.2f mm): no figures\n", seg);
      return 1;
    }
    const double ideal = n * seg / v;  // at cruise, no acceleration
    // No planner runs the program faster than at cruise all along (1e-9: the clock's rounding).
    if (cc.machineS < ideal * (1 - 1e-9) || sr.machineS < ideal * (1 - 1e-9)) {
      std::fprintf(stderr, "streaming_bench: segment %.2f mm ran in %.9g / %.9g s, below length/feed %.9g s\n", seg,
                   cc.machineS, sr.machineS, ideal);
      return 1;
    }
    const double lineMs = (std::string(b).size() + 1) * 10.0 / 115.2;
    std::printf("%8.2f %9.3f %9.3f | %10.3f %8.3f %8lld %7d | %10.3f %8.3f %8lld %7d | %8.0f\n", seg, seg / v * 1000,
                lineMs, cc.machineS, cc.machineS / ideal, static_cast<long long>(cc.stats.starvations),
                cc.stats.maxPlannerBlocks, sr.machineS, sr.machineS / ideal, static_cast<long long>(sr.stats.starvations),
                sr.stats.maxPlannerBlocks, 2.0 * static_cast<double>(lines.size()) / (cc.realS + sr.realS));
  }
  std::printf("\ncc = character counting, sr = send-response; *_mach_s: first block start to last block end, machine "
              "time; *_vs_id: that over length/feed; *_stv: times the planner ran empty with lines left; *_plan: most "
              "blocks the planner held; lines/s: simulator speed on this machine (one core)\n```\n");
  return 0;
}

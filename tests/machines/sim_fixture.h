// Shared pieces of the machines tests: programs to stream and a simulator on a pty or a port.
#pragma once

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include "machines/link.h"
#include "machines/sim/grbl_sim.h"
#include "machines/streamer.h"
#include "toolpath/program.h"

namespace machines_test {

// A wave along X: `n` short feed moves, each one planner block, plus a set-up header. The moves
// are short (0.5 mm) and fast, so the planner drains a block in ~5 ms of machine time while its
// line takes ~1.7 ms on the wire at 115 200 baud: a sender that keeps the RX buffer full keeps
// the planner full, one that waits for each reply does not.
inline toolpath::Program WaveProgram(int n, double feed = 6000, double stepMm = 0.5) {
  toolpath::Program p;
  p.operations = {"wave"};
  auto add = [&](std::string s, int move) {
    p.lines.push_back(std::move(s));
    p.moveOfLine.push_back(move);
    p.operationOfLine.push_back(move >= 0 ? 0 : -1);
  };
  add("(wave test program)", -1);
  add("G21 G90 G17 G94", -1);
  add("G0 Z5", 0);
  add("G0 X0 Y0", 1);
  char buf[96];
  std::snprintf(buf, sizeof buf, "G1 Z-1 F%.0f", feed);
  add(buf, 2);
  for (int k = 1; k <= n; ++k) {
    const double x = k * stepMm, y = 5 * std::sin(k * 0.05);
    std::snprintf(buf, sizeof buf, "G1 X%.3f Y%.3f", x, y);
    add(buf, 2 + k);
  }
  add("G0 Z5", n + 3);
  add("M2", -1);
  return p;
}

inline std::string TempPath(const std::string& stem) {
  char tmpl[] = "/tmp/gbcam-machines-XXXXXX";
  const char* d = mkdtemp(tmpl);
  return std::string(d ? d : "/tmp") + "/" + stem;
}

}  // namespace machines_test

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

namespace machines_test {

// A job with modal state worth rebuilding: spindle and coolant on, passes at two feeds with
// retracts between them, explicit arcs, an incremental section, a dwell. Lines: about 5 + n.
inline toolpath::Program RichProgram(int n) {
  toolpath::Program p;
  p.operations = {"rough", "finish"};
  auto add = [&](const std::string& s, int op) {
    p.lines.push_back(s);
    p.moveOfLine.push_back(static_cast<int32_t>(p.lines.size()) - 1);
    p.operationOfLine.push_back(op);
  };
  char buf[96];
  add("(rich test program)", -1);
  add("G21 G90 G17 G94 G91.1", -1);
  add("G0 Z5", 0);
  add("S12000 M3", 0);
  add("M8", 0);
  add("G4 P0.2", 0);
  add("G0 X0 Y0", 0);
  add("G1 Z-1 F1500", 0);
  double x = 0, y = 0, cy = 0;  // cy: where the last line left the tool in Y
  int k = 0;
  while (static_cast<int>(p.lines.size()) < n) {
    ++k;
    const int op = k * 2 < n ? 0 : 1;
    if (k % 97 == 0) {
      // Retract, move over, plunge at another feed.
      add("G0 Z5", op);
      y += 2;
      cy = y;
      std::snprintf(buf, sizeof buf, "G0 X%.3f Y%.3f", x, cy);
      add(buf, op);
      add(op == 0 ? "G1 Z-1 F800" : "G1 Z-0.5 F800", op);
      add(op == 0 ? "F1500" : "F2400", op);
    } else if (k % 41 == 0) {
      // A half circle of radius 1 in XY, its motion word on the line.
      std::snprintf(buf, sizeof buf, "G2 X%.3f Y%.3f I1 J0", x + 2, cy);
      x += 2;
      add(buf, op);
    } else if (k % 173 == 0) {
      add("G91", op);
      add("G1 X0.5 Y0.25", op);
      add("G1 X0.5 Y-0.25", op);
      add("G90", op);
      x += 1;
    } else {
      x += 0.5;
      cy = std::round((y + 0.3 * std::sin(k * 0.3)) * 1000) / 1000;
      std::snprintf(buf, sizeof buf, "G1 X%.3f Y%.3f", x, cy);
      add(buf, op);
    }
  }
  add("G0 Z5", 1);
  add("M9", 1);
  add("M5", 1);
  add("M2", -1);
  return p;
}

}  // namespace machines_test

// Resuming a program from a line: the lines to send first so that line N runs as it would have
// in the whole program — the modal state rebuilt (units, distance mode, arc centre mode, plane,
// work offset, tool and tool length offset, spindle with its speed, coolant, path mode, feed,
// motion mode) and an approach from a safe height: up to the safe Z, across in XY, down to
// where the tool stood before line N.
//
// The state comes from the strict reader (gcode_reader.h) run over lines 1 … N−1, so a program
// it refuses cannot be resumed (the error names the line). The preamble is written in the
// program's units and the dialect's words (grbl gets no M6: it has none). A line that continues
// a motion mode it does not name (a bare "X10 Y5" after G2, or a canned cycle's next hole) cannot
// follow an approach (which leaves G0 or G1 active), so the plan starts at the last line that
// names its motion word instead and says so.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gbuf/base/status.h"
#include "postproc/dialect.h"
#include "postproc/gcode_reader.h"

namespace postproc {

struct ResumeOptions {
  ReaderOptions reader;              // how the program reads (its dialect's words)
  const Dialect* dialect = nullptr;  // how to write the preamble; nullptr: reader.dialect, else linuxcnc
  // Height to travel at, mm in program (work) coordinates. Unset: the highest Z the program
  // reached before the line (its clearance plane), and never below where the tool stands.
  std::optional<double> safeZMm;
  // A dwell after starting the spindle, so it is at speed before the tool goes down (the
  // program's own dwell, if any, came before the resume line). 0: none.
  double spinUpS = 0;
};

struct ResumePlan {
  int line = 0;                       // the first program line to send after the preamble
  std::vector<std::string> preamble;  // lines to send first
  ModalState state;                   // the state before `line`
  std::vector<std::string> notes;     // what the plan changed and why (one line each)
};

// kInvalidArgument for a line outside the program; the reader's own error for a program it
// refuses before the line.
gbuf::Expected<ResumePlan> PlanResume(std::string_view text, const std::string& name, int fromLine,
                                      const ResumeOptions& opt = {});

}  // namespace postproc

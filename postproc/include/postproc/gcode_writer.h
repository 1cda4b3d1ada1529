// G-code writer: a Toolpath to a Program in one dialect.
//
// Two steps. PrepareForDialect turns the path into the dialect's vocabulary (canned cycles
// expanded where the controller has none, arcs split for R format or multi-turn, arcs the
// controller cannot take — wrong plane, radius beyond its limit, or so flat that their sagitta is
// below the output resolution — replaced by chords). WriteProgram then writes one or more lines
// per move of that path.
//
// Numbers use fixed decimals and never exponent notation (gbuf::FormatFixed). Modal words are
// suppressed: a motion word, an axis or F is written only when it changes after rounding, and an
// axis the machine's position is unknown on is written the first time a move commands it. Every
// line maps back to the move of the caller's path it came from, so a controller error can name
// the move.
//
// Tool changes: a ToolChange to the tool already in the spindle writes nothing (consecutive
// operations with one tool do not repeat T2 M6). Program stops (toolpath::Stop) are M0 / M1 in
// every dialect.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "toolpath/program.h"
#include "toolpath/toolpath.h"
#include "gbuf/base/status.h"
#include "postproc/dialect.h"
#include "postproc/machine.h"

namespace postproc {

struct PostOptions {
  std::vector<std::string> headerComments;  // written first, in the dialect's comment style
  bool inch = false;                        // G20 output (converted here, once)
  double arcChordTolMm = 0.001;             // sagitta of chords replacing arcs
  const Machine* machine = nullptr;         // refuse what leaves its envelope or limits
  // The setup. workOffset 1..6 writes G54..G59 after the preamble (0: none; the dialect must
  // have work offsets, except that G54 on one without is a comment: the controller's only
  // coordinate system). originMm: program zero in the path's coordinates — every coordinate is
  // written relative to it (the path's own stay as they are; Program::said is in program
  // coordinates).
  int workOffset = 0;
  toolpath::Point3 originMm{};
  // The header: the tools the program uses (T number and description, in order of first use),
  // its cycle time (cycleTimeS ≥ 0: the caller's plan; else length / feed with rapids at the
  // machine's rate) and the work offset.
  bool summary = false;
  double cycleTimeS = -1;
  // The dialect's park (Dialect::park) after the last move, before the program end.
  bool park = false;
};

using toolpath::PostedPath;
using toolpath::Program;

PostedPath PrepareForDialect(const toolpath::Toolpath& tp, const Dialect& d, const PostOptions& opt = {});

gbuf::Expected<Program> WriteProgram(const toolpath::Toolpath& tp, const Dialect& d,
                                     const PostOptions& opt = {});

}  // namespace postproc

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
};

using toolpath::PostedPath;
using toolpath::Program;

PostedPath PrepareForDialect(const toolpath::Toolpath& tp, const Dialect& d, const PostOptions& opt = {});

gbuf::Expected<Program> WriteProgram(const toolpath::Toolpath& tp, const Dialect& d,
                                     const PostOptions& opt = {});

}  // namespace postproc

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

#include "cam/toolpath.h"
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

struct PostedPath {
  cam::Toolpath path;
  std::vector<int32_t> origin;  // for each move of `path`, the index of the move it came from
  std::string tooLarge;         // non-empty: the path would not fit a program (path incomplete)
};

struct Program {
  std::vector<std::string> lines;
  std::vector<int32_t> moveOfLine;  // index into the caller's Toolpath moves; −1 for set-up lines
  // What the program says, as canonical moves: PrepareForDialect's path without the moves that
  // wrote nothing (a target that rounds to where the tool already is). Reading the program back
  // gives this, within the dialect's decimals.
  PostedPath said;
  std::string Text() const;  // lines joined with "\n", final newline included
};

PostedPath PrepareForDialect(const cam::Toolpath& tp, const Dialect& d, const PostOptions& opt = {});

gbuf::Expected<Program> WriteProgram(const cam::Toolpath& tp, const Dialect& d,
                                     const PostOptions& opt = {});

}  // namespace postproc

// G-code writer: a Toolpath to a Program in one dialect.
//
// Numbers use fixed decimals and never exponent notation (gbuf::FormatFixed). Modal words are
// suppressed: a motion word (G0/G1/G2/G3), an axis or F is written only when it changes after
// rounding, so the program says what the controller will do, not what the path said before
// rounding. Every line maps back to the move it came from.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "cam/toolpath.h"
#include "gbuf/base/status.h"
#include "postproc/dialect.h"

namespace postproc {

struct PostOptions {
  std::vector<std::string> headerComments;  // written first, in the dialect's comment style
};

struct Program {
  std::vector<std::string> lines;
  std::vector<int32_t> moveOfLine;  // index into the Toolpath's moves; −1 for set-up lines
  std::string Text() const;         // lines joined with "\n", final newline included
};

gbuf::Expected<Program> WriteProgram(const cam::Toolpath& tp, const Dialect& d,
                                     const PostOptions& opt = {});

}  // namespace postproc

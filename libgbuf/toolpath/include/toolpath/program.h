// Program: G-code lines, each mapped back to the move it came from and that move's operation, so
// a controller's error on a line can name the move and the operation (machines/ streams these;
// postproc writes them). PostedPath: a Toolpath as a dialect says it, with the origin of each
// of its moves.
//
// Value types only: no dialect, no I/O. Depends on toolpath.h alone.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "toolpath/toolpath.h"

namespace toolpath {

struct PostedPath {
  Toolpath path;
  std::vector<int32_t> origin;  // for each move of `path`, the index of the move it came from
  std::string tooLarge;         // non-empty: the path would not fit a program (path incomplete)
};

struct Program {
  std::vector<std::string> lines;
  std::vector<int32_t> moveOfLine;  // index into the caller's Toolpath moves; −1 for set-up lines
  // The operation of each line's move (an index into `operations`; −1 for set-up lines and
  // moves of no operation), and the operations' names, from the caller's Toolpath.
  std::vector<int32_t> operationOfLine;
  std::vector<std::string> operations;
  // What the program says, as canonical moves: the dialect's path without the moves that wrote
  // nothing (a target that rounds to where the tool already is). Reading the program back gives
  // this, within the dialect's decimals.
  PostedPath said;

  std::string Text() const;  // lines joined with "\n", final newline included

  // Line numbers are 1-based as editors and controllers count them. −1 when out of range.
  int32_t MoveOfLine(int32_t line) const {
    return line >= 1 && static_cast<size_t>(line) <= moveOfLine.size() ? moveOfLine[static_cast<size_t>(line) - 1] : -1;
  }
  int32_t OperationOfLine(int32_t line) const {
    return line >= 1 && static_cast<size_t>(line) <= operationOfLine.size() ? operationOfLine[static_cast<size_t>(line) - 1] : -1;
  }
  // The operation's name, "" for −1.
  const std::string& OperationName(int32_t op) const {
    static const std::string kNone;
    return op >= 0 && static_cast<size_t>(op) < operations.size() ? operations[static_cast<size_t>(op)] : kNone;
  }
};

}  // namespace toolpath

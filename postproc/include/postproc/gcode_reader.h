// Strict G-code reader: the RS274 subset the built-in dialects write, read the way a controller
// reads it, into canonical moves — so `verify` and `post` work on anyone's program.
//
// Subset: G0–G3, G4, G17–G19, G20/G21, G40, G43/G49, G54–G59, G61/G61.1/G64, G80–G83, G90/G91,
// G90.1/G91.1, G94, G98/G99; F, S, T, M0/M1/M2/M30, M3/M4/M5, M6, M7/M8/M9; comments in
// parentheses and after ';'; N line numbers; O program numbers; '%' tape markers. Inch programs
// (G20) are converted to mm here, once.
//
// Each block is validated whole before any modal state changes (as grbl does): a repeated word,
// two words of one modal group, an unsupported code, a feed move with no feed rate, an arc whose
// radius to the end differs from the radius to the start, a word no command uses — each is an
// error with its own code (gbuf::ErrorCode kGcode*), naming line and column. The first error
// stops the read, as it stops a controller.
//
// Arc tolerance: LinuxCNC's rule, so that what LinuxCNC runs we read — an arc fails when the two
// radii differ by more than 100·t_abs, or by more than t_abs and by more than 0.1 % of the
// radius; t_abs = 2·0.01·√2 mm in G21, 2·0.001·√2 inch in G20
// (LinuxCNC tests/interp/bad/README.arc-radius-tolerance).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "toolpath/toolpath.h"
#include "gbuf/base/status.h"
#include "postproc/dialect.h"

namespace postproc {

struct ReaderOptions {
  // Meanings of dialect-specific words (the dwell's P or S); nullptr reads as LinuxCNC.
  const Dialect* dialect = nullptr;
  // Where the tool is when the program starts. Unset: each axis is taken to start where the
  // program first puts it (so "G0 Z5" then "X0 Y0" makes no phantom move from the origin).
  std::optional<toolpath::Point3> start;
  // G54..G59 work offsets (program zero in machine coordinates), mm. Unless given, a program
  // that changes coordinate system is refused: its offsets live in the controller.
  bool workOffsetsGiven = false;
  double workOffsets[6][3] = {};
};

struct ReadResult {
  toolpath::Toolpath toolpath;  // canonical moves in mm; toolpath.line(k) is the program line of move k
  std::vector<std::string> warnings;
  int lines = 0;               // lines read
  bool programEnd = false;     // M2 or M30 seen
  bool inch = false;           // the program ended in G20
};

gbuf::Expected<ReadResult> ReadGcode(std::string_view text, const std::string& name,
                                     const ReaderOptions& opt = {});

}  // namespace postproc

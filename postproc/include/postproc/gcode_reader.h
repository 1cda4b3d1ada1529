// Strict G-code reader: the RS274 subset the built-in dialects write, read the way a controller
// reads it, into canonical moves — so `verify` and `post` work on anyone's program.
//
// Subset: G0–G3, G4, G17–G19, G20/G21, G28/G28.1, G30/G30.1, G40, G43/G43.1/G49, G52, G53,
// G54–G59, G61/G61.1/G64, G80–G83, G90/G91, G90.1/G91.1, G92/G92.1/G92.2/G92.3, G94, G98/G99;
// F, S, T, H, M0/M1/M2/M30, M3/M4/M5, M6, M7/M8/M9; comments in parentheses and after ';'; N line
// numbers; O program numbers; '%' tape markers. Inch programs (G20) are converted to mm here, once.
//
// As LinuxCNC runs them: numbered (#1..#5602) and named (#<local>, #<_global>) parameters,
// expressions in [ ] (+ - * / MOD ** EQ NE GT GE LT LE AND OR XOR; ABS ACOS ASIN ATAN[y]/[x] COS
// EXP FIX FUP ROUND LN SIN SQRT TAN EXISTS, degrees), assignments taking effect after their line;
// O-word subroutines (sub/endsub/return/call with #1..#30 arguments, local named parameters) and
// control flow (if/elseif/else/endif, while/endwhile, do/while, repeat/endrepeat, break,
// continue) — in ReadGcode only, which holds the whole program (LineReader refuses them).
// G28/G30 go through the axes' intermediate point to the stored position (ReaderOptions, or
// G28.1/G30.1), in machine coordinates; G53 moves in machine coordinates; the tool tip's Z moves
// by the change of the tool length offset (G43 H from ReaderOptions::toolLengthsMm, G43.1 Z, G49)
// as LinuxCNC's does. Machine coordinates are the reader's absolute ones: the work offsets given,
// else zero (as rs274 with an empty var file).
//
// Cutter radius compensation (G41/G42 D<tool> from ReaderOptions::toolDiametersMm, G41.1/G42.1
// D<diameter>, G40) in G17, by LinuxCNC's rules: the entry move is a line that ends its tool
// radius from its end point, square to itself; each later line or arc is offset by the radius;
// at a corner the tool goes round it on an arc of the tool's radius (outside) or stops where the
// two offset paths cross (inside); the last move before G40 ends square to itself. The moves
// are the tool's (compensated) path.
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
  // G28 and G30 stored positions in machine coordinates, mm (LinuxCNC's #5161.., #5181..).
  double g28[3] = {}, g30[3] = {};
  // Tool lengths by T number for G43 H, mm (a tool not listed: 0).
  std::vector<std::pair<int, double>> toolLengthsMm;
  // Tool diameters by T number for cutter compensation (G41/G42 D<tool>), mm.
  std::vector<std::pair<int, double>> toolDiametersMm;
  // O-word loops: the most blocks a program may execute (a loop that never ends is an error).
  int64_t maxBlocks = 10'000'000;
};

// The modal state a reader (or a controller) carries from block to block.
struct ModalState {
  bool inch = false;         // G20 (positions below are mm all the same)
  bool absolute = true;      // G90 (false: G91)
  bool arcAbsolute = false;  // G90.1 (false: G91.1, centres relative to the start)
  int plane = 17;            // 17, 18 or 19
  int coord = 0;             // 0..5: G54..G59
  bool coordSet = false;     // the program chose its work coordinate system
  int motion = 800;          // G-code × 10 (0, 10, 20, 30, 810, 820, 830); 800: none (G80)
  bool motionSet = false;    // some block gave a motion word
  int motionLine = 0;        // the last line that gave a motion word explicitly
  double feedMmPerMin = 0;
  double rpm = 0;
  toolpath::SpindleDir spindle = toolpath::SpindleDir::kOff;
  bool mist = false, flood = false;
  int tool = -1;             // T selected (−1: none)
  bool toolLength = false;   // G43 active
  int toolLengthH = 0;
  int pathMode = 0;          // 0: never set; 610 (G61), 611 (G61.1), 640 (G64)
  double pathP = -1, pathQ = -1;  // G64 P/Q as written (−1: absent)
  bool returnToInitial = true;    // G98 (false: G99)
  // The tool tip after the last block, mm, in the reader's absolute coordinates (work offsets
  // applied); NaN on an axis no block has put anywhere yet.
  toolpath::Point3 pos;
  double maxZ = -1e300;      // the highest Z the program has been at (its clearance), mm
};

struct ReadResult {
  toolpath::Toolpath toolpath;  // canonical moves in mm; toolpath.line(k) is the program line of move k
  std::vector<std::string> warnings;
  int lines = 0;               // lines read
  bool programEnd = false;     // M2 or M30 seen
  bool inch = false;           // the program ended in G20
  // The work coordinate system the program chose, 1..6 for G54..G59 (0: it never said). Without
  // ReaderOptions::workOffsetsGiven, a program may choose one (its coordinates are then read as
  // they stand: program coordinates); changing to another needs the offsets.
  int workOffset = 0;
  // The first line that moved to a machine position (G28, G30, G53; 0: none). Without the work
  // offsets (ReaderOptions) such a move's end in program coordinates is not known: it was read
  // with the offsets at zero, and a warning says so.
  int machineMoveLine = 0;
};

gbuf::Expected<ReadResult> ReadGcode(std::string_view text, const std::string& name,
                                     const ReaderOptions& opt = {});

// The same reader one line at a time (a controller's view: a simulator feeds it each line it
// receives). Read() validates the whole block before anything changes, as ReadGcode does; on an
// error the state is as before the line. After a program end (M2/M30) ended() is true and further
// lines are refused; make a new reader to start over.
class LineReader {
 public:
  LineReader(const std::string& name, const ReaderOptions& opt);
  ~LineReader();
  LineReader(const LineReader&) = delete;
  LineReader& operator=(const LineReader&) = delete;

  // Reads one line (`lineNo` for messages); the canonical moves it makes replace `moves`.
  gbuf::Status Read(std::string_view line, int lineNo, std::vector<toolpath::Move>& moves);
  ModalState State() const;
  bool ended() const;

 private:
  struct Impl;
  Impl* impl_;
};

}  // namespace postproc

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

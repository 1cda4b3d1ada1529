// G-code dialects as data: what differs between controllers, declared, not coded.
//
// The writer (gcode_writer.h) and the reader (gcode_reader.h) both take a Dialect: the writer to
// say things the controller's way, the reader to understand words whose meaning differs (a dwell's
// P is seconds on LinuxCNC, milliseconds on Fanuc; Marlin's dwell is S).
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace postproc {

enum class CommentStyle { kParens, kSemicolon };

enum class ToolChangeStyle {
  kM6WithG43,    // "T1 M6" then "G43 H1" (LinuxCNC, Fanuc, Haas, Mach3)
  kCommentPause, // grbl 1.1 has no M6 (error:20): the tool named in a comment, M5, then M0 to wait
  kPause,        // Marlin: M5, then "M0 <message>" waits for the operator
};

enum class ArcFormat {
  kIJK,   // centre offsets from the start (incremental, G91.1)
  kR,     // radius; arcs are split into pieces of at most 90°, and pieces under minRSweepDeg are
          // written with I/J/K: from R the centre moves by the rounding over sin(sweep/2)
  kNone,  // no arcs: chords within the post's chord tolerance
};

enum class DwellWord {
  kPSeconds,       // G4 P0.5 = 0.5 s (LinuxCNC, grbl, Mach3 in its default setting)
  kPMillis,        // G4 P500 = 0.5 s (Fanuc: P is a whole number of ms)
  kPPointSeconds,  // Haas: P with a decimal point is seconds, without one milliseconds
  kSSeconds,       // G4 S0.5 (Marlin)
};

struct Dialect {
  std::string name;         // the --dialect value
  std::string description;  // one line for --help

  // Program framing.
  bool percentMarkers = false;   // "%" as first and last line
  std::string programNumber;     // "O1000" (Fanuc, Haas), or empty
  std::vector<std::string> preamble;  // modal set-up after the header comments
  std::string programEnd = "M30";
  // The end-of-program park (PostOptions::park): lines written after the last move, before the
  // program end — the spindle's Z up in machine coordinates (G53) or home through G28.
  std::vector<std::string> park;
  bool workOffsets = true;        // G54..G59 (Marlin: only with CNC_COORDINATE_SYSTEMS, off by default)
  // Path blending tolerance (LinuxCNC G64 P), written after the preamble in the program's units
  // (0: none): far below the path's own tolerance, so no corner is rounded by more than the path
  // was computed to.
  double blendTolMm = 0;

  // Blocks.
  bool lineNumbers = false;
  int lineNumberStart = 10, lineNumberStep = 10, lineNumberMax = 99999;  // wraps to the start
  CommentStyle comments = CommentStyle::kParens;
  bool upperCaseComments = false;  // older Fanuc-style controls reject lower case
  int maxLineLength = 256;         // characters, newline excluded

  // Numbers. forceDecimalPoint writes "X10." because a Fanuc-style control reads "X10" as 10
  // least increments (0.010 mm), not 10 mm.
  int decimalsMm = 4, decimalsInch = 5, decimalsFeed = 1, decimalsRpm = 0, decimalsSeconds = 3;
  bool forceDecimalPoint = false;

  // Motion.
  ArcFormat arcs = ArcFormat::kIJK;
  bool arcsInAllPlanes = true;   // G18/G19 arcs (Marlin: XY only)
  bool helicalArcs = true;       // an arc may change its axis coordinate
  bool multiTurnArcs = false;    // LinuxCNC's "P" word for extra full turns
  double maxArcRadiusMm = 5000;  // larger arcs are posted as chords
  double minRSweepDeg = 15;      // R format: smaller sweeps use I/J/K (factor ≤ 1/sin 7.5° = 7.7)

  // Machine functions.
  ToolChangeStyle toolChange = ToolChangeStyle::kM6WithG43;
  DwellWord dwell = DwellWord::kPSeconds;
  bool cannedDrilling = true;    // G81/G82/G83 with G98/G99; otherwise expanded into moves
  bool mistCoolant = true;       // M7 (otherwise flood, M8, stands in)
  bool inch = true;              // G20 (Marlin's needs INCH_MODE_SUPPORT, off by default)
  bool arcDistanceWords = true;  // G90.1/G91.1 (Fanuc and Haas have none: I/J/K are incremental)
  bool marlinWords = false;      // M400 (wait), M117 (message), M0/M1 with a message
};

// The built-in dialects. nullptr for an unknown name.
const Dialect* FindDialect(std::string_view name);
std::vector<std::string> DialectNames();
// "grbl, linuxcnc, ..." for messages.
std::string DialectList();

}  // namespace postproc

#include "postproc/dialect.h"

namespace postproc {

namespace {

std::vector<Dialect> Make() {
  std::vector<Dialect> v;
  {
    Dialect d;
    d.name = "linuxcnc";
    d.description = "LinuxCNC 2.9: T M6 with G43, G64 path blending, canned drilling, helical arcs";
    // G40 cutter compensation off, G49 tool length offset off, G80 canned cycles off; then a
    // blending tolerance far below the path's own, so the controller rounds no corner by more
    // than the path was computed to.
    // G91.1: arc centres incremental, whatever the machine's MDI state left behind.
    d.preamble = {"G21 G90 G17 G94 G40 G49 G80 G91.1"};
    d.blendTolMm = 0.002;
    // Machine Z0 is the homed top of Z on a LinuxCNC mill (HOME = 0 at the upper limit).
    d.park = {"G53 G0 Z0"};
    d.multiTurnArcs = true;
    v.push_back(d);
  }
  {
    Dialect d;
    d.name = "grbl";
    d.description = "grbl 1.1 (hobby mills and routers): no M6, no canned cycles, 79-character lines";
    d.preamble = {"G21 G90 G17 G94 G91.1"};
    d.toolChange = ToolChangeStyle::kCommentPause;
    d.mistCoolant = false;  // M7 needs ENABLE_M7 at compile time (off by default): error:20
    d.cannedDrilling = false;
    // grbl 1.1 LINE_BUFFER_SIZE is 80 bytes including the terminator.
    d.maxLineLength = 79;
    // grbl homes Z to its top and pulls off $27 (1 mm by default): machine Z -1 is the homed
    // position, reachable with hard limits on.
    d.park = {"G53 G0 Z-1"};
    v.push_back(d);
  }
  {
    Dialect d;
    d.name = "fanuc";
    d.description = "Fanuc 0i/30i style: % and O number, N blocks, R arcs, 3 decimals with a point, G4 P in ms";
    d.percentMarkers = true;
    d.programNumber = "O1000";
    d.preamble = {"G21", "G90 G17 G94 G40 G49 G80"};  // units in a block of their own
    d.arcDistanceWords = false;
    d.lineNumbers = true;
    d.upperCaseComments = true;
    // IS-B least input increment 0.001 mm.
    d.decimalsMm = 3;
    d.decimalsInch = 4;
    d.forceDecimalPoint = true;
    d.arcs = ArcFormat::kR;
    d.dwell = DwellWord::kPMillis;
    d.maxLineLength = 128;
    // Z to its reference (home) position through the point where it is: incremental Z0.
    d.park = {"G91 G28 Z0.", "G90"};
    v.push_back(d);
  }
  {
    Dialect d;
    d.name = "haas";
    d.description = "Haas NGC: % and O number, IJK arcs, 3 decimals with a point, G4 P2. in seconds";
    d.percentMarkers = true;
    d.programNumber = "O01000";
    d.preamble = {"G21", "G90 G17 G94 G40 G49 G80"};
    d.dwell = DwellWord::kPPointSeconds;
    d.arcDistanceWords = false;
    d.upperCaseComments = true;
    d.decimalsMm = 3;
    d.decimalsInch = 4;
    d.forceDecimalPoint = true;
    d.park = {"G91 G28 Z0.", "G90"};  // Haas: "G28 G91 Z0." returns Z to machine zero
    v.push_back(d);
  }
  {
    Dialect d;
    d.name = "mach3";
    d.description = "Mach3/Mach4: T M6 with G43, IJK arcs, canned drilling (G4 P in seconds: Mach's default setting)";
    d.preamble = {"G21 G90 G17 G94 G40 G49 G80", "G91.1"};
    d.park = {"G53 G0 Z0"};
    v.push_back(d);
  }
  {
    Dialect d;
    d.name = "marlin";
    d.description = "Marlin 2 (CNC builds): ; comments, XY arcs only, no M30 (it deletes a file), G4 S";
    d.preamble = {"G21", "G90"};
    // Marlin's M30 deletes a file on the SD card: end with the spindle stopped and moves done.
    d.programEnd = "M400";
    d.comments = CommentStyle::kSemicolon;
    d.arcsInAllPlanes = false;
    d.toolChange = ToolChangeStyle::kPause;
    d.dwell = DwellWord::kSSeconds;
    d.cannedDrilling = false;
    d.mistCoolant = true;
    d.inch = false;
    d.arcDistanceWords = false;
    d.marlinWords = true;
    d.workOffsets = false;  // G54..G59 need CNC_COORDINATE_SYSTEMS; no G53 either: no park
    // MAX_CMD_SIZE is 96 with the terminator, and print hosts add "N123 " and "*45".
    d.maxLineLength = 80;
    v.push_back(d);
  }
  return v;
}

const std::vector<Dialect>& All() {
  static const std::vector<Dialect> kAll = Make();
  return kAll;
}

}  // namespace

const Dialect* FindDialect(std::string_view name) {
  for (const Dialect& d : All())
    if (d.name == name) return &d;
  return nullptr;
}

std::vector<std::string> DialectNames() {
  std::vector<std::string> n;
  for (const Dialect& d : All()) n.push_back(d.name);
  return n;
}

std::string DialectList() {
  std::string s;
  for (const Dialect& d : All()) s += (s.empty() ? "" : ", ") + d.name;
  return s;
}

}  // namespace postproc

// Toolpath: a program as canonical moves, in the vocabulary of LinuxCNC's canonical machining
// commands (STRAIGHT_TRAVERSE, STRAIGHT_FEED, ARC_FEED, DWELL, spindle, coolant, tool change).
//
// Units: mm, mm/min, rpm, seconds, absolute machine coordinates of the tool tip (the tool's
// lowest point on its axis). No modal state: every motion carries its own feed, so a move can be
// understood, split or rescheduled alone. Only postproc knows G-code dialects.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <variant>
#include <vector>

namespace toolpath {

struct Point3 {
  double x = 0, y = 0, z = 0;
  friend bool operator==(const Point3&, const Point3&) = default;
};

inline double Distance(const Point3& a, const Point3& b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) + (a.z - b.z) * (a.z - b.z));
}

enum class Plane { kXY, kXZ, kYZ };  // G17, G18, G19
enum class SpindleDir { kOff, kCw, kCcw };
enum class CoolantMode { kOff, kMist, kFlood };

// Which axes a straight move commands (RS274: words not given keep their value). A move that
// commands only Z, such as the first retract of a program, says nothing about X and Y — the
// post writes only the commanded axes, so the machine does not move diagonally from a position
// nobody knows. `to` always holds the full position the path assumes.
enum AxisMask : uint8_t { kAxisX = 1, kAxisY = 2, kAxisZ = 4, kAxesXYZ = 7 };

struct Rapid {
  Point3 to;
  uint8_t axes = kAxesXYZ;
};
struct Feed {
  Point3 to;
  double feedMmPerMin = 0;
  uint8_t axes = kAxesXYZ;
};
// Circular or helical move in `plane`. `center` holds the centre's two in-plane coordinates (the
// third is ignored); the axis coordinate of `to` may differ from the start (a helix). `turns` = 1
// for less than one revolution, n for n − 1 extra full revolutions (canon's `rotation`).
struct Arc {
  Point3 to;
  Point3 center;
  Plane plane = Plane::kXY;
  bool clockwise = false;
  int turns = 1;
  double feedMmPerMin = 0;
};
struct Dwell {
  double seconds = 0;
};
struct Spindle {
  SpindleDir dir = SpindleDir::kOff;
  double rpm = 0;
};
struct Coolant {
  CoolantMode mode = CoolantMode::kOff;
};
struct ToolChange {
  int number = 1;
  std::string description;
};
struct Comment {
  std::string text;
};
// A program stop the program asks for (M0; M1 optional: only where the operator's optional-stop
// switch is on), with the message a dialect may carry (Marlin's "M0 text"). Kept as a move, not
// a comment, so a post writes it back in every dialect (a grbl tool change's pause included).
struct Stop {
  bool optional = false;
  std::string message;
};

// One hole of a drilling canned cycle, with LinuxCNC's semantics (which rs274 checks). A series
// of holes shares an initial level IL: the Z where the series began (`initialZ`; NaN means this
// hole begins one, IL = the Z the tool is at). Per hole: if IL is below the retract plane R, rise
// straight to R; rapid over the hole at the current Z; rapid down to R; feed to the bottom (G83:
// in pecks of `peckMm`, rapid back to R after each and rapid down again to 0.254 mm above the last
// depth); dwell (G82); rapid up to R (G99) or to the higher of R and IL (G98, `returnToInitial`).
enum class DrillCycle { kDrill /*G81*/, kDwell /*G82*/, kPeck /*G83*/ };
struct Drill {
  DrillCycle cycle = DrillCycle::kDrill;
  double x = 0, y = 0;
  double bottomZ = 0;   // hole bottom
  double retractZ = 0;  // R plane
  double peckMm = 0;    // G83 Q
  double dwellS = 0;    // G82 P
  double feedMmPerMin = 0;
  bool returnToInitial = true;  // G98 (true) or G99
  double initialZ = std::numeric_limits<double>::quiet_NaN();  // the series' initial level
};

// LinuxCNC re-enters a peck hole this far above the last depth (0.010 inch).
constexpr double kPeckClearanceMm = 0.254;

using Move = std::variant<Rapid, Feed, Arc, Dwell, Spindle, Coolant, ToolChange, Comment, Drill, Stop>;

bool IsMotion(const Move& m);

// In-plane coordinates (u, v) and axis coordinate w of a point, right-handed for each plane:
// XY: (x, y | z); XZ (G18): (z, x | y); YZ (G19): (y, z | x). Clockwise is seen from +w.
struct PlaneCoords {
  double u = 0, v = 0, w = 0;
};
PlaneCoords ToPlane(const Point3& p, Plane plane);
Point3 FromPlane(double u, double v, double w, Plane plane);

// End point of a motion move; `current` for the others.
Point3 EndOf(const Move& m, const Point3& current);

// The straight moves and dwells one drilling cycle makes from `from` (see Drill).
std::vector<Move> ExpandDrill(const Point3& from, const Drill& d);

// Length of an arc move starting at `from`, helix included.
double ArcLength(const Point3& from, const Arc& a);

// Sweep angle of an arc (radians, > 0) from `from`, measured in its plane and direction.
double ArcSweep(const Point3& from, const Arc& a);

// The arc as chords whose sagitta (in-plane distance from chord to arc) is at most `sagittaMm`:
// the end points of the chords after `from`, the last one exactly `a.to`. A chord of angle θ on
// radius r sags r(1 − cos(θ/2)); the axis coordinate moves linearly with the angle (helix), so
// every chord point lies on the helix. At most `maxChords` chords (then the sagitta is larger).
std::vector<Point3> ArcPoints(const Point3& from, const Arc& a, double sagittaMm, int maxChords = 1 << 22);
// The arc as exactly `n` ≥ 1 chords of equal angle (the end points after `from`).
std::vector<Point3> ArcPointsN(const Point3& from, const Arc& a, int n);

struct ToolpathStats {
  int64_t moves = 0;
  int64_t rapids = 0, feeds = 0, arcs = 0;
  int64_t drills = 0;
  double feedLengthMm = 0;   // linear and arc feed moves (drilling cycles expanded)
  double rapidLengthMm = 0;
  double naiveTimeS = 0;     // length / feed, rapids at `rapidMmPerMin`; no acceleration
};

class Toolpath {
 public:
  Toolpath() = default;
  explicit Toolpath(Point3 start) : start_(start) {}

  // The tip position before the first move (the machine's position when the program starts).
  const Point3& start() const { return start_; }
  void set_start(Point3 p) { start_ = p; }

  // Appends a move. `line`: the program line it came from (−1: none); `op`: the operation it
  // belongs to, an index into operations() (−1: the path's current operation, see
  // BeginOperation).
  void Add(Move m, int32_t line = -1, int32_t op = -1);
  const std::vector<Move>& moves() const { return moves_; }
  size_t size() const { return moves_.size(); }
  bool empty() const { return moves_.empty(); }

  // Program line each move came from, when read from G-code; −1 otherwise.
  int32_t line(size_t k) const { return k < lines_.size() ? lines_[k] : -1; }

  // Operations: named stretches of the path (a job's "rough", "finish"...), so a move, and a
  // program line through Program's map, can name the operation it belongs to. Moves added
  // after BeginOperation(name) belong to it; before any, to none (−1).
  int32_t BeginOperation(std::string name);
  const std::vector<std::string>& operations() const { return operations_; }
  // The operation of move k (−1: none).
  int32_t operation(size_t k) const { return k < ops_.size() ? ops_[k] : -1; }
  // The operation's name, or "" for −1 / out of range.
  const std::string& OperationName(int32_t op) const;

  // The tip position at the end of move k (the start of move k + 1).
  std::vector<Point3> Positions() const;

  ToolpathStats Stats(double rapidMmPerMin = 5000.0) const;

  // Appends `other` (its moves only: its start is expected to be this path's end). Its
  // operations are appended to this path's, and its moves keep theirs. An axis a move of `other`
  // does not command (a Z-only retract) takes this path's position, as on the machine.
  void Append(const Toolpath& other);

  // The same program moved by `by` (every position, arc centre and drilling-cycle level; the
  // start too), lines and operations kept: a program in its own coordinates (zero at the work
  // offset) placed on the part, or back.
  Toolpath Translated(const Point3& by) const;

  // The same program with every drilling cycle replaced by its moves (source lines kept).
  Toolpath ExpandCycles() const;
  bool HasCycles() const;

 private:
  void AddKeeping(Move m, int32_t line, int32_t op);  // op stored as given (−1: none)

  Point3 start_;
  std::vector<Move> moves_;
  std::vector<int32_t> lines_;
  std::vector<int32_t> ops_;                // empty while no move has an operation
  std::vector<std::string> operations_;
  int32_t currentOp_ = -1;
};

}  // namespace toolpath

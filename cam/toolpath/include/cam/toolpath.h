// Toolpath: a program as canonical moves, in the vocabulary of LinuxCNC's canonical machining
// commands (STRAIGHT_TRAVERSE, STRAIGHT_FEED, ARC_FEED, DWELL, spindle, coolant, tool change).
//
// Units: mm, mm/min, rpm, seconds, absolute machine coordinates of the tool tip (the tool's
// lowest point on its axis). No modal state: every motion carries its own feed, so a move can be
// understood, split or rescheduled alone. Only postproc knows G-code dialects.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

namespace cam {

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

struct Rapid {
  Point3 to;
};
struct Feed {
  Point3 to;
  double feedMmPerMin = 0;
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

using Move = std::variant<Rapid, Feed, Arc, Dwell, Spindle, Coolant, ToolChange, Comment>;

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

// Length of an arc move starting at `from`, helix included.
double ArcLength(const Point3& from, const Arc& a);

// Sweep angle of an arc (radians, > 0) from `from`, measured in its plane and direction.
double ArcSweep(const Point3& from, const Arc& a);

struct ToolpathStats {
  int64_t moves = 0;
  int64_t rapids = 0, feeds = 0, arcs = 0;
  double feedLengthMm = 0;   // linear and arc feed moves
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

  void Add(Move m, int32_t line = -1);
  const std::vector<Move>& moves() const { return moves_; }
  size_t size() const { return moves_.size(); }
  bool empty() const { return moves_.empty(); }

  // Program line each move came from, when read from G-code; −1 otherwise.
  int32_t line(size_t k) const { return k < lines_.size() ? lines_[k] : -1; }

  // The tip position at the end of move k (the start of move k + 1).
  std::vector<Point3> Positions() const;

  ToolpathStats Stats(double rapidMmPerMin = 5000.0) const;

  // Appends `other` (its moves only: its start is expected to be this path's end).
  void Append(const Toolpath& other);

 private:
  Point3 start_;
  std::vector<Move> moves_;
  std::vector<int32_t> lines_;
};

}  // namespace cam

// LinuxCNC's own interpreter as a peer: run `rs274` on a program and read back the canonical
// machining calls it prints (STRAIGHT_TRAVERSE, STRAIGHT_FEED, ARC_FEED, DWELL, ...).
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "toolpath/toolpath.h"

namespace rs274 {

inline bool Available() { return std::string(GBCAM_RS274).find("NOTFOUND") == std::string::npos; }

struct Run {
  int rc = -1;
  std::string errors;      // lines that are neither canonical calls nor "executing"
  toolpath::Toolpath motions;   // Rapid / Feed / Arc / Dwell, in order
  std::vector<std::string> events;  // "tool 1", "spindle cw 12000", "spindle off", "flood", ...
  std::vector<double> toolLengthZ;  // each USE_TOOL_LENGTH_OFFSET's Z offset, mm, in order
  std::vector<int> coordinateSystems;  // each SET_G5X_OFFSET's system (1: G54 .. 6: G59), in order
};

inline std::vector<double> Args(const std::string& s) {
  std::vector<double> v;
  std::istringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) v.push_back(std::atof(item.c_str()));
  return v;
}

// varText: the parameter file's lines ("5241 3.937" ...; values in inches, as rs274 reads them,
// in ascending order); empty: all zero.
// toolTable: the tool table's text (inches, as rs274 reads it); empty: the table below.
// absolute: positions with the work offset and G92 offset in force added (rs274 prints them in
// program coordinates), as a reader with the offsets given reads them.
inline Run Execute(const std::string& programPath, const std::string& varText = "", const std::string& toolTable = "",
                   bool absolute = false) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("gbcam-rs274-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Tool 2 is 1 inch (25.4 mm) longer than tool 1 (rs274 reads the table in inches): a post that
  // forgets a tool's new height shows up as moves 25.4 mm off.
  if (!toolTable.empty()) {
    std::ofstream(dir / "tool.tbl") << toolTable;
  } else {
    std::ofstream(dir / "tool.tbl") << "T1 P1 D6 Z0 ;test tool\nT2 P2 D3 Z+1.0 ;longer test tool\n"
                                    "T3 P3 D3 Z0\nT4 P4 D3 Z0\nT5 P5 D3 Z0\nT6 P6 D3 Z0\nT7 P7 D3 Z0\nT8 P8 D3 Z0\nT9 P9 D3 Z0\n";
  }
  std::ofstream(dir / "empty.var") << varText;
  const std::string out = (dir / "out.txt").string();
  const std::string cmd = "HOME=" + dir.string() + " " GBCAM_RS274 " -g -t " + (dir / "tool.tbl").string() + " -v " +
                          (dir / "empty.var").string() + " " + programPath + " >" + out + " 2>&1 </dev/null";
  const int status = std::system(cmd.c_str());
  Run r;
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(out);
  std::string line;
  // "   12 N..... STRAIGHT_FEED(...)", or "   12 N120   STRAIGHT_FEED(...)" when the block has N.
  const std::regex canon(R"(^\s*\d+ N[.0-9 ]+ ([A-Z0-9_]+)\((.*)\)\s*$)");
  toolpath::Plane plane = toolpath::Plane::kXY;
  // The feed as the program gave it, in the units in force when it moves: LinuxCNC executes F
  // before G20/G21 in a block ("G20 F10" is 10 in/min), so it is converted at each motion.
  double feedRaw = 0, rpm = 0;
  double unit = 1;  // canonical calls come in the program's units: inch → mm here
  toolpath::Point3 pos{0, 0, 0};
  double g5x[3] = {0, 0, 0}, g92[3] = {0, 0, 0};
  while (std::getline(in, line)) {
    std::smatch m;
    if (line == "executing") continue;
    if (!std::regex_match(line, m, canon)) {
      r.errors += line + "\n";
      continue;
    }
    const std::string name = m[1];
    const std::vector<double> args = Args(m[2]);
    if (name == "USE_LENGTH_UNITS") {
      unit = m[2] == "CANON_UNITS_INCHES" ? 25.4 : 1.0;
      continue;
    }
    std::vector<double> a = args;
    const double feed = feedRaw * unit;
    if (name == "STRAIGHT_TRAVERSE" || name == "STRAIGHT_FEED" || name == "ARC_FEED")
      for (size_t k = 0; k < std::min<size_t>(a.size(), 6); ++k) a[k] *= (name == "ARC_FEED" && k == 4) ? 1 : unit;
    if (absolute && (name == "STRAIGHT_TRAVERSE" || name == "STRAIGHT_FEED")) {
      for (int k = 0; k < 3; ++k) a[static_cast<size_t>(k)] += g5x[k] + g92[k];
    } else if (absolute && name == "ARC_FEED") {
      const toolpath::PlaneCoords o = toolpath::ToPlane({g5x[0] + g92[0], g5x[1] + g92[1], g5x[2] + g92[2]}, plane);
      a[0] += o.u, a[1] += o.v, a[2] += o.u, a[3] += o.v, a[5] += o.w;
    }
    if (name == "SET_G5X_OFFSET") {
      for (int k = 0; k < 3; ++k) g5x[k] = args.at(static_cast<size_t>(k) + 1) * unit;
    } else if (name == "SET_G92_OFFSET") {
      for (int k = 0; k < 3; ++k) g92[k] = args.at(static_cast<size_t>(k)) * unit;
    }
    if (name == "STRAIGHT_TRAVERSE") {
      pos = {a[0], a[1], a[2]};
      r.motions.Add(toolpath::Rapid{pos});
    } else if (name == "STRAIGHT_FEED") {
      pos = {a[0], a[1], a[2]};
      r.motions.Add(toolpath::Feed{pos, feed});
    } else if (name == "ARC_FEED") {
      // ARC_FEED(first_end, second_end, first_axis, second_axis, rotation, axis_end_point, ...):
      // first/second are the plane's in-plane axes in the same order as toolpath::ToPlane's (u, v).
      toolpath::Arc arc;
      arc.plane = plane;
      arc.to = toolpath::FromPlane(a[0], a[1], a[5], plane);
      arc.center = toolpath::FromPlane(a[2], a[3], 0, plane);
      arc.clockwise = a[4] < 0;
      arc.turns = static_cast<int>(std::abs(a[4]));
      arc.feedMmPerMin = feed;
      pos = arc.to;
      r.motions.Add(arc);
    } else if (name == "DWELL") {
      r.motions.Add(toolpath::Dwell{args[0]});
    } else if (name == "SET_FEED_RATE") {
      feedRaw = a[0];
    } else if (name == "SELECT_PLANE") {
      plane = m[2] == "CANON_PLANE_XY" ? toolpath::Plane::kXY : m[2] == "CANON_PLANE_XZ" ? toolpath::Plane::kXZ : toolpath::Plane::kYZ;
    } else if (name == "CHANGE_TOOL") {
      r.events.push_back("tool " + std::to_string(static_cast<int>(args[0])));
    } else if (name == "SET_SPINDLE_SPEED") {
      rpm = args[1];
    } else if (name == "START_SPINDLE_CLOCKWISE" || name == "START_SPINDLE_COUNTERCLOCKWISE") {
      r.events.push_back(std::string("spindle ") + (name == "START_SPINDLE_CLOCKWISE" ? "cw " : "ccw ") +
                         std::to_string(static_cast<int>(rpm)));
    } else if (name == "STOP_SPINDLE_TURNING") {
      r.events.push_back("spindle off");
    } else if (name == "FLOOD_ON" || name == "MIST_ON") {
      r.events.push_back(name == "FLOOD_ON" ? "flood" : "mist");
    } else if (name == "FLOOD_OFF") {
      r.events.push_back("coolant off");
    } else if (name == "USE_TOOL_LENGTH_OFFSET") {
      // "(x y z, ...)": blanks inside the first triple; its third value is Z.
      std::istringstream in(m[2].str());
      double x = 0, y = 0, z = 0;
      in >> x >> y >> z;
      r.toolLengthZ.push_back(z * unit);
    } else if (name == "PROGRAM_STOP" || name == "OPTIONAL_PROGRAM_STOP") {
      r.events.push_back(name == "PROGRAM_STOP" ? "stop" : "optional stop");
    } else if (name == "SET_G5X_OFFSET") {
      r.coordinateSystems.push_back(static_cast<int>(args.at(0)));
    } else if (name == "PROGRAM_END") {
      break;
    }
  }
  std::filesystem::remove_all(dir);
  return r;
}

// The same events from one of our toolpaths.
inline std::vector<std::string> Events(const toolpath::Toolpath& tp) {
  std::vector<std::string> e;
  for (const auto& m : tp.moves()) {
    if (auto* t = std::get_if<toolpath::ToolChange>(&m)) e.push_back("tool " + std::to_string(t->number));
    if (auto* s = std::get_if<toolpath::Spindle>(&m))
      e.push_back(s->dir == toolpath::SpindleDir::kOff ? "spindle off"
                                                   : std::string("spindle ") + (s->dir == toolpath::SpindleDir::kCw ? "cw " : "ccw ") +
                                                         std::to_string(static_cast<int>(s->rpm)));
    if (auto* c = std::get_if<toolpath::Coolant>(&m))
      e.push_back(c->mode == toolpath::CoolantMode::kOff ? "coolant off" : c->mode == toolpath::CoolantMode::kMist ? "mist" : "flood");
    if (auto* s = std::get_if<toolpath::Stop>(&m)) e.push_back(s->optional ? "optional stop" : "stop");
  }
  return e;
}

// Motions only (what ARC_FEED & co. describe), cycles expanded as the interpreter does.
inline toolpath::Toolpath Motions(const toolpath::Toolpath& tp) {
  const toolpath::Toolpath e = tp.ExpandCycles();
  toolpath::Toolpath out(e.start());
  for (const auto& m : e.moves())
    if (toolpath::IsMotion(m) || std::holds_alternative<toolpath::Dwell>(m)) out.Add(m);
  return out;
}

// The first `n` motions of `tp`: a program's own moves, less the end park after them (G53 G0 Z0,
// whose position in program coordinates depends on the machine's offsets).
inline toolpath::Toolpath Head(const toolpath::Toolpath& tp, size_t n) {
  toolpath::Toolpath out(tp.start());
  for (size_t k = 0; k < n && k < tp.size(); ++k) out.Add(tp.moves()[k]);
  return out;
}

}  // namespace rs274

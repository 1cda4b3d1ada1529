#include "postproc/machine.h"

#include <cmath>
#include <numbers>

#include "gbuf/base/number_format.h"

namespace postproc {

using gbuf::ErrorCode;
using gbuf::Status;

namespace {

std::vector<Machine> Make() {
  std::vector<Machine> v;
  {
    Machine m;
    m.name = "generic";
    m.description = "no limits (the default); planner: LinuxCNC-like, 50-block look-ahead, 500 mm/s^2";
    v.push_back(m);
  }
  {
    // Haas VF-2: 762 x 406 x 508 mm travel, 8100 rpm, 16.5 m/min cutting, 25.4 m/min rapids.
    // Program zero at the table's front-left corner, Z zero 300 mm below the spindle's home.
    Machine m;
    m.name = "haas-vf2";
    m.description = "Haas VF-2 (762 x 406 x 508 mm, 8100 rpm); zero at X0 Y0 of the travel, Z 0 .. -508";
    m.dialect = "haas";
    m.minMm[0] = 0, m.maxMm[0] = 762;
    m.minMm[1] = 0, m.maxMm[1] = 406;
    m.minMm[2] = -508, m.maxMm[2] = 0;
    m.maxFeedMmPerMin = 16500;
    m.rapidMmPerMin = 25400;
    m.maxRpm = 8100;
    m.accelMmPerS2 = 3000;
    m.toolChangeS = 4;  // published chip-to-chip time 2.8 s, plus the approach
    v.push_back(m);
  }
  {
    // The common "3018" desktop router on grbl: 300 x 180 x 45 mm, 775 motor spindle.
    Machine m;
    m.name = "cnc3018";
    m.description = "3018 desktop router on grbl (300 x 180 x 45 mm, 10000 rpm, 1000 mm/min)";
    m.dialect = "grbl";
    m.minMm[0] = 0, m.maxMm[0] = 300;
    m.minMm[1] = 0, m.maxMm[1] = 180;
    m.minMm[2] = -45, m.maxMm[2] = 45;
    m.maxFeedMmPerMin = 1000;
    m.rapidMmPerMin = 1000;
    m.maxRpm = 10000;
    m.accelMmPerS2 = 100;
    m.lookaheadBlocks = 15;  // grbl's planner ring buffer: BLOCK_BUFFER_SIZE 16, one slot kept empty
    m.toolChangeS = 30;      // a person changes the bit
    v.push_back(m);
  }
  return v;
}

const std::vector<Machine>& All() {
  static const std::vector<Machine> kAll = Make();
  return kAll;
}

const char* kAxis[3] = {"X", "Y", "Z"};

// The program's extent so far along each axis. Its coordinates are the work offset's (G54..):
// the operator sets the offset so the program lies within the travel, so what the machine
// limits is the extent — the range each axis spans — against the length of its travel.
struct Extent {
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  const double* zero = nullptr;  // the work offset's zero in machine coordinates, when known
  std::string offsetName;
};

Status CheckPoint(const toolpath::Point3& p, size_t move, const Machine& m, Extent& e) {
  const double v[3] = {p.x, p.y, p.z};
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(v[a]))
      return {ErrorCode::kMachineLimit, "move " + std::to_string(move) + " takes " + kAxis[a] + " to a value that is not finite"};
    if (e.zero) {
      const double at = v[a] + e.zero[a];
      const double slack = 1e-9 * (1 + std::fabs(at));
      if (at < m.minMm[a] - slack || at > m.maxMm[a] + slack)
        return {ErrorCode::kMachineLimit,
                "move " + std::to_string(move) + " takes " + kAxis[a] + " to " + gbuf::FormatFixed(v[a], 4) + " mm in " +
                    e.offsetName + ", machine " + kAxis[a] + " " + gbuf::FormatFixed(at, 4) + " mm: outside the travel of machine '" +
                    m.name + "' (" + gbuf::FormatFixed(m.minMm[a], 4) + " .. " + gbuf::FormatFixed(m.maxMm[a], 4) + " mm)"};
      continue;
    }
    e.lo[a] = std::min(e.lo[a], v[a]);
    e.hi[a] = std::max(e.hi[a], v[a]);
    const double travel = m.maxMm[a] - m.minMm[a];
    if (e.hi[a] - e.lo[a] > travel + 1e-9 * (1 + travel))
      return {ErrorCode::kMachineLimit,
              "move " + std::to_string(move) + " takes " + kAxis[a] + " to " + gbuf::FormatFixed(v[a], 4) +
                  " mm: the program spans " + kAxis[a] + " " + gbuf::FormatFixed(e.lo[a], 4) + " .. " +
                  gbuf::FormatFixed(e.hi[a], 4) + " mm (" + gbuf::FormatFixed(e.hi[a] - e.lo[a], 4) +
                  " mm), more than the travel of machine '" + m.name + "' (" + gbuf::FormatFixed(m.minMm[a], 4) +
                  " .. " + gbuf::FormatFixed(m.maxMm[a], 4) + " mm: " + gbuf::FormatFixed(travel, 4) + " mm)"};
  }
  return {};
}

Status CheckFeed(double f, size_t move, const Machine& m) {
  if (f > m.maxFeedMmPerMin)
    return {ErrorCode::kMachineLimit, "move " + std::to_string(move) + " feeds at " + gbuf::FormatFixed(f, 1) +
                                          " mm/min, above the " + gbuf::FormatFixed(m.maxFeedMmPerMin, 1) +
                                          " mm/min of machine '" + m.name + "'"};
  return {};
}

// The points of an arc farthest along each in-plane axis: its ends and the circle's quadrant
// points inside the sweep.
Status CheckArc(const toolpath::Point3& from, const toolpath::Arc& a, size_t move, const Machine& m, Extent& ext) {
  GBUF_RETURN_IF_ERROR(CheckPoint(a.to, move, m, ext));
  const toolpath::PlaneCoords s = toolpath::ToPlane(from, a.plane), c = toolpath::ToPlane(a.center, a.plane),
                         e = toolpath::ToPlane(a.to, a.plane);
  const double r = std::hypot(s.u - c.u, s.v - c.v);
  const double a0 = std::atan2(s.v - c.v, s.u - c.u);
  const double sweep = toolpath::ArcSweep(from, a);
  for (int q = 0; q < 4; ++q) {
    const double ang = q * std::numbers::pi / 2;
    double d = a.clockwise ? a0 - ang : ang - a0;
    d = std::fmod(d, 2 * std::numbers::pi);
    if (d < 0) d += 2 * std::numbers::pi;
    if (d > sweep) continue;
    const double w = s.w + (e.w - s.w) * (sweep > 0 ? d / sweep : 0);
    GBUF_RETURN_IF_ERROR(CheckPoint(toolpath::FromPlane(c.u + r * std::cos(ang), c.v + r * std::sin(ang), w, a.plane), move, m, ext));
  }
  return {};
}

}  // namespace

const Machine* FindMachine(std::string_view name) {
  for (const Machine& m : All())
    if (m.name == name) return &m;
  return nullptr;
}

std::vector<std::string> MachineNames() {
  std::vector<std::string> n;
  for (const Machine& m : All()) n.push_back(m.name);
  return n;
}

// Returns the Status of `expr` with move k (and its operation) attached when it fails.
#define RETURN_FOR_MOVE(k, expr)                                                                 \
  do {                                                                                           \
    ::gbuf::Status st_ = (expr);                                                                 \
    if (!st_.ok()) return std::move(st_).SetMove(static_cast<int64_t>(k)).SetOperation(tp.operation(k)); \
  } while (0)

Status CheckMachine(const toolpath::Toolpath& tp, const Machine& m, int workOffset) {
  toolpath::Point3 cur = tp.start();
  Extent ext;
  if (workOffset >= 1 && workOffset <= 6 && m.workOffsetKnown[workOffset - 1]) {
    ext.zero = m.workOffsetMm[workOffset - 1];
    ext.offsetName = "G" + std::to_string(53 + workOffset);
  }
  for (size_t k = 0; k < tp.moves().size(); ++k) {
    const toolpath::Move& mv = tp.moves()[k];
    if (auto* r = std::get_if<toolpath::Rapid>(&mv)) {
      RETURN_FOR_MOVE(k, CheckPoint(r->to, k, m, ext));
    } else if (auto* f = std::get_if<toolpath::Feed>(&mv)) {
      RETURN_FOR_MOVE(k, CheckPoint(f->to, k, m, ext));
      RETURN_FOR_MOVE(k, CheckFeed(f->feedMmPerMin, k, m));
    } else if (auto* a = std::get_if<toolpath::Arc>(&mv)) {
      RETURN_FOR_MOVE(k, CheckArc(cur, *a, k, m, ext));
      RETURN_FOR_MOVE(k, CheckFeed(a->feedMmPerMin, k, m));
    } else if (auto* d = std::get_if<toolpath::Drill>(&mv)) {
      for (const toolpath::Move& e : toolpath::ExpandDrill(cur, *d)) {
        RETURN_FOR_MOVE(k, CheckPoint(toolpath::EndOf(e, cur), k, m, ext));
      }
      RETURN_FOR_MOVE(k, CheckFeed(d->feedMmPerMin, k, m));
    } else if (auto* s = std::get_if<toolpath::Spindle>(&mv)) {
      if (s->dir != toolpath::SpindleDir::kOff && (s->rpm > m.maxRpm || s->rpm < m.minRpm))
        return Status(ErrorCode::kMachineLimit, "move " + std::to_string(k) + " runs the spindle at " +
                                                    gbuf::FormatFixed(s->rpm, 0) + " rpm; machine '" + m.name +
                                                    "' runs " + gbuf::FormatFixed(m.minRpm, 0) + " .. " +
                                                    gbuf::FormatFixed(m.maxRpm, 0) + " rpm")
            .SetMove(static_cast<int64_t>(k))
            .SetOperation(tp.operation(k));
    }
    cur = toolpath::EndOf(mv, cur);
  }
  return {};
}

}  // namespace postproc

// Toolpaths that exercise every canonical move, for the post and reader tests.
#pragma once

#include <cmath>
#include <numbers>

#include "toolpath/toolpath.h"

namespace samplepath {

// Moves every dialect can say directly: retract, rapids, feeds, XY arcs < 90°, dwell, spindle,
// coolant, a tool change.
inline toolpath::Toolpath Plain() {
  using namespace toolpath;
  Toolpath tp({1, 2, 25});
  tp.Add(ToolChange{1, "ball:6"});
  tp.Add(Rapid{{1, 2, 25}, kAxisZ});
  tp.Add(Spindle{SpindleDir::kCw, 12000});
  tp.Add(Coolant{CoolantMode::kFlood});
  tp.Add(Rapid{{1, 2, 25}});
  tp.Add(Rapid{{1, 2, 3}});
  tp.Add(Feed{{1, 2, -0.5}, 300});
  tp.Add(Feed{{11.25, 2, -0.5}, 1200});
  tp.Add(Feed{{11.25, 2.0008, -0.5}, 1200});      // 0.8 µm: written, never as 8e-04
  tp.Add(Feed{{11.25, 2.00080001, -0.5}, 1200});  // nothing changes after rounding: no line
  Arc a;
  a.to = {11.25 + 2 * std::sin(1.2), 4.0008 - 2 * std::cos(1.2), -0.5};
  a.center = {11.25, 4.0008, 0};
  a.clockwise = false;
  a.feedMmPerMin = 1200;
  tp.Add(a);
  tp.Add(Feed{{20, 10, -1.25}, 800});
  tp.Add(Dwell{0.5});
  tp.Add(Rapid{{20, 10, 25}});
  tp.Add(Coolant{CoolantMode::kOff});
  tp.Add(Spindle{SpindleDir::kOff, 0});
  return tp;
}

// Everything else: arcs in G18/G19, a helix, a full circle, a big-radius arc, an arc too flat to
// tell from a line, drilling cycles (G81, G82, G83; G98 and G99), counter-clockwise spindle,
// mist, a second tool.
inline toolpath::Toolpath Rich() {
  using namespace toolpath;
  Toolpath tp = Plain();
  tp.Add(ToolChange{2, "flat:3"});
  tp.Add(Spindle{SpindleDir::kCcw, 8000});
  tp.Add(Coolant{CoolantMode::kMist});
  tp.Add(Rapid{{30, 10, 25}});  // every axis after the change, at the old height first
  tp.Add(Rapid{{30, 10, 5}});
  tp.Add(Feed{{30, 10, 0}, 400});
  Arc xz;  // G18, clockwise seen from +Y: 270°
  xz.plane = Plane::kXZ;
  xz.to = {35, 10, -5};
  xz.center = {30, 10, -5};
  xz.clockwise = true;
  xz.feedMmPerMin = 400;
  tp.Add(xz);
  Arc yz;  // G19, 200° counter-clockwise seen from +X
  yz.plane = Plane::kYZ;
  yz.center = {35, 14, -5};
  const double ang = -std::numbers::pi / 2 + 200.0 * std::numbers::pi / 180;
  yz.to = {35, 14 + 4 * std::cos(ang), -5 + 4 * std::sin(ang)};
  yz.clockwise = false;
  yz.feedMmPerMin = 400;
  // starts at (35, 10, -5): angle −90° around (y 14, z −5)
  tp.Add(yz);
  tp.Add(Feed{{40, 20, -2}, 500});
  Arc helix;  // XY full circle with Z descending 1 mm: a helix
  helix.to = {40, 20, -3};
  helix.center = {43, 20, 0};
  helix.clockwise = true;
  helix.feedMmPerMin = 500;
  tp.Add(helix);
  Arc big;  // radius 8000 mm: beyond every dialect's arc limit, posted as chords
  big.to = {50, 20, -3};
  big.center = {45, 20 - 8000, 0};
  big.clockwise = true;
  big.feedMmPerMin = 500;
  tp.Add(big);
  Arc flat;  // 10 mm chord on a 1e5 mm radius... no: 200 mm radius, 0.3 mm chord: sagitta 56 nm
  flat.to = {50.3, 20, -3};
  flat.center = {50.15, 20 - 200, 0};
  flat.clockwise = true;
  flat.feedMmPerMin = 500;
  tp.Add(flat);
  tp.Add(Rapid{{50.3, 20, 10}});
  Arc lastXz;  // an XZ arc right before the drilling: the cycle must go back to G17
  lastXz.plane = Plane::kXZ;
  lastXz.to = {54.3, 20, 10};
  lastXz.center = {52.3, 20, 10};
  lastXz.clockwise = true;
  lastXz.feedMmPerMin = 500;
  tp.Add(lastXz);
  Drill d;
  d.cycle = DrillCycle::kDrill;
  d.x = 60, d.y = 5, d.bottomZ = -4, d.retractZ = 2, d.feedMmPerMin = 150;
  tp.Add(d);
  d.x = 65;
  tp.Add(d);
  Drill dw = d;
  dw.cycle = DrillCycle::kDwell;
  dw.x = 70, dw.dwellS = 0.25, dw.returnToInitial = false;
  tp.Add(dw);
  Drill pk = d;
  pk.cycle = DrillCycle::kPeck;
  pk.x = 75, pk.y = 8, pk.bottomZ = -9, pk.peckMm = 2.5;
  tp.Add(pk);
  pk.feedMmPerMin = 120;  // the same hole again, slower: must still drill
  tp.Add(pk);
  tp.Add(Rapid{{75, 8, 30}});
  tp.Add(Coolant{CoolantMode::kOff});
  tp.Add(Spindle{SpindleDir::kOff, 0});
  return tp;
}

}  // namespace samplepath

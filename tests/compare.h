// Move-by-move comparison of two toolpaths within stated tolerances (comments are ignored).
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "toolpath/toolpath.h"

namespace cmp {

struct Tolerance {
  double mm = 1e-9;        // coordinates
  double arcCentreMm = 1e-9;
  double feed = 1e-9;      // mm/min
  double seconds = 1e-9;
  bool rCentres = false;   // R-format arcs: centre tolerance grows as 1/sin(sweep/2), see below
  double minRSweepDeg = 15;  // smaller R-format pieces are written with I/J/K
  // Compare only the axes the expected move commands (rs274 starts at the origin, so an axis a
  // first retract leaves alone differs there). Otherwise every coordinate is compared.
  bool commandedAxesOnly = false;
};

inline std::vector<const toolpath::Move*> Significant(const toolpath::Toolpath& tp) {
  std::vector<const toolpath::Move*> v;
  for (const auto& m : tp.moves())
    if (!std::holds_alternative<toolpath::Comment>(m)) v.push_back(&m);
  return v;
}

inline std::string Describe(const toolpath::Move& m) {
  std::ostringstream os;
  os.precision(10);
  if (auto* r = std::get_if<toolpath::Rapid>(&m)) os << "Rapid(" << r->to.x << ", " << r->to.y << ", " << r->to.z << " mask " << int(r->axes) << ")";
  else if (auto* f = std::get_if<toolpath::Feed>(&m)) os << "Feed(" << f->to.x << ", " << f->to.y << ", " << f->to.z << " F" << f->feedMmPerMin << ")";
  else if (auto* a = std::get_if<toolpath::Arc>(&m)) os << "Arc(" << a->to.x << ", " << a->to.y << ", " << a->to.z << " c " << a->center.x << ", " << a->center.y << ", " << a->center.z << (a->clockwise ? " cw" : " ccw") << " plane " << int(a->plane) << " turns " << a->turns << ")";
  else if (auto* d = std::get_if<toolpath::Dwell>(&m)) os << "Dwell(" << d->seconds << ")";
  else if (auto* s = std::get_if<toolpath::Spindle>(&m)) os << "Spindle(" << int(s->dir) << ", " << s->rpm << ")";
  else if (auto* c = std::get_if<toolpath::Coolant>(&m)) os << "Coolant(" << int(c->mode) << ")";
  else if (auto* t = std::get_if<toolpath::ToolChange>(&m)) os << "ToolChange(" << t->number << ")";
  else if (auto* d = std::get_if<toolpath::Drill>(&m)) os << "Drill(" << int(d->cycle) << " at " << d->x << ", " << d->y << " z " << d->bottomZ << " r " << d->retractZ << " q " << d->peckMm << " p " << d->dwellS << " F" << d->feedMmPerMin << (d->returnToInitial ? " G98" : " G99") << ")";
  return os.str();
}

// Axis k of a masked move is compared only if both commanded it.
inline void ExpectPoint(const toolpath::Point3& a, const toolpath::Point3& b, uint8_t mask, double tol, const std::string& what) {
  const double va[3] = {a.x, a.y, a.z}, vb[3] = {b.x, b.y, b.z};
  for (int k = 0; k < 3; ++k)
    if (mask & (1 << k)) {
      EXPECT_NEAR(va[k], vb[k], tol) << what << " axis " << k;
    }
}

inline void ExpectSame(const toolpath::Toolpath& want, const toolpath::Toolpath& got, const Tolerance& tol) {
  const auto a = Significant(want), b = Significant(got);
  ASSERT_EQ(a.size(), b.size()) << "move counts differ";
  toolpath::Point3 pa = want.start(), pb = got.start();
  for (size_t k = 0; k < a.size(); ++k) {
    const toolpath::Move &x = *a[k], &y = *b[k];
    const std::string what = "move " + std::to_string(k) + ": want " + Describe(x) + ", got " + Describe(y);
    ASSERT_EQ(x.index(), y.index()) << what;
    if (auto* r = std::get_if<toolpath::Rapid>(&x)) {
      const auto& s = std::get<toolpath::Rapid>(y);
      ExpectPoint(r->to, s.to, tol.commandedAxesOnly ? r->axes : static_cast<uint8_t>(toolpath::kAxesXYZ), tol.mm, what);
    } else if (auto* f = std::get_if<toolpath::Feed>(&x)) {
      const auto& g = std::get<toolpath::Feed>(y);
      ExpectPoint(f->to, g.to, tol.commandedAxesOnly ? f->axes : static_cast<uint8_t>(toolpath::kAxesXYZ), tol.mm, what);
      EXPECT_NEAR(f->feedMmPerMin, g.feedMmPerMin, tol.feed) << what;
    } else if (auto* c = std::get_if<toolpath::Arc>(&x)) {
      const auto& d = std::get<toolpath::Arc>(y);
      EXPECT_EQ(c->plane, d.plane) << what;
      EXPECT_EQ(c->clockwise, d.clockwise) << what;
      EXPECT_EQ(c->turns, d.turns) << what;
      ExpectPoint(c->to, d.to, toolpath::kAxesXYZ, tol.mm, what);
      // In-plane centre coordinates only (the third is not part of an arc).
      const toolpath::PlaneCoords cu = toolpath::ToPlane(c->center, c->plane), du = toolpath::ToPlane(d.center, d.plane);
      double ct = tol.arcCentreMm;
      const double sweep = toolpath::ArcSweep(pa, *c);
      if (tol.rCentres && sweep >= tol.minRSweepDeg * M_PI / 180) {
        // From R and the chord, the centre moves by the radius and end-point rounding divided by
        // sin(sweep/2): the conditioning of R-format arcs (why posts split them and write small
        // sweeps with I/J/K). ≤ 4·res/sin 7.5° = 31 res.
        ct = 4 * tol.mm / std::sin(std::min(sweep, M_PI) / 2);
      }
      EXPECT_NEAR(cu.u, du.u, ct) << what;
      EXPECT_NEAR(cu.v, du.v, ct) << what;
      EXPECT_NEAR(c->feedMmPerMin, d.feedMmPerMin, tol.feed) << what;
    } else if (auto* w = std::get_if<toolpath::Dwell>(&x)) {
      EXPECT_NEAR(w->seconds, std::get<toolpath::Dwell>(y).seconds, tol.seconds) << what;
    } else if (auto* s = std::get_if<toolpath::Spindle>(&x)) {
      const auto& t = std::get<toolpath::Spindle>(y);
      EXPECT_EQ(s->dir, t.dir) << what;
      if (s->dir != toolpath::SpindleDir::kOff) {
        EXPECT_NEAR(s->rpm, t.rpm, 0.5) << what;
      }
    } else if (auto* co = std::get_if<toolpath::Coolant>(&x)) {
      EXPECT_EQ(co->mode, std::get<toolpath::Coolant>(y).mode) << what;
    } else if (auto* t = std::get_if<toolpath::ToolChange>(&x)) {
      EXPECT_EQ(t->number, std::get<toolpath::ToolChange>(y).number) << what;
    } else if (auto* st = std::get_if<toolpath::Stop>(&x)) {
      EXPECT_EQ(st->optional, std::get<toolpath::Stop>(y).optional) << what;
    } else if (auto* d = std::get_if<toolpath::Drill>(&x)) {
      const auto& e = std::get<toolpath::Drill>(y);
      // The series' initial level decides the G98 retract: compare it as each side resolves it.
      EXPECT_NEAR(std::isnan(d->initialZ) ? pa.z : d->initialZ, std::isnan(e.initialZ) ? pb.z : e.initialZ, tol.mm) << what;
      EXPECT_EQ(d->cycle, e.cycle) << what;
      EXPECT_EQ(d->returnToInitial, e.returnToInitial) << what;
      for (auto [u, v] : {std::pair{d->x, e.x}, {d->y, e.y}, {d->bottomZ, e.bottomZ}, {d->retractZ, e.retractZ}, {d->peckMm, e.peckMm}})
        EXPECT_NEAR(u, v, tol.mm) << what;
      EXPECT_NEAR(d->dwellS, e.dwellS, tol.seconds) << what;
      EXPECT_NEAR(d->feedMmPerMin, e.feedMmPerMin, tol.feed) << what;
    }
    pa = toolpath::EndOf(x, pa);
    pb = toolpath::EndOf(y, pb);
  }
}

}  // namespace cmp

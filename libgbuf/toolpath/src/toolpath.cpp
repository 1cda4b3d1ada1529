#include "toolpath/toolpath.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace toolpath {

PlaneCoords ToPlane(const Point3& p, Plane plane) {
  switch (plane) {
    case Plane::kXY: return {p.x, p.y, p.z};
    case Plane::kXZ: return {p.z, p.x, p.y};
    case Plane::kYZ: return {p.y, p.z, p.x};
  }
  return {p.x, p.y, p.z};
}

Point3 FromPlane(double u, double v, double w, Plane plane) {
  switch (plane) {
    case Plane::kXY: return {u, v, w};
    case Plane::kXZ: return {v, w, u};
    case Plane::kYZ: return {w, u, v};
  }
  return {u, v, w};
}

bool IsMotion(const Move& m) {
  return std::holds_alternative<Rapid>(m) || std::holds_alternative<Feed>(m) ||
         std::holds_alternative<Arc>(m);
}

Point3 EndOf(const Move& m, const Point3& current) {
  if (auto* r = std::get_if<Rapid>(&m)) return r->to;
  if (auto* f = std::get_if<Feed>(&m)) return f->to;
  if (auto* a = std::get_if<Arc>(&m)) return a->to;
  if (auto* d = std::get_if<Drill>(&m)) {
    const double il = std::isnan(d->initialZ) ? current.z : d->initialZ;
    return {d->x, d->y, d->returnToInitial ? std::max(il, d->retractZ) : d->retractZ};
  }
  return current;
}

std::vector<Move> ExpandDrill(const Point3& from, const Drill& d) {
  std::vector<Move> out;
  Point3 p = from;
  auto rapid = [&](double x, double y, double z, bool always) {
    if (!always && x == p.x && y == p.y && z == p.z) return;  // rs274 emits no zero-length move here
    p = {x, y, z};
    out.emplace_back(std::in_place_type<Rapid>, Rapid{p, kAxesXYZ});
  };
  auto feed = [&](double z) {
    p = {d.x, d.y, z};
    out.emplace_back(std::in_place_type<Feed>, Feed{p, d.feedMmPerMin, kAxesXYZ});
  };
  const double il = std::isnan(d.initialZ) ? from.z : d.initialZ;
  const double clear = d.returnToInitial ? std::max(il, d.retractZ) : d.retractZ;
  // Below R at the series' start: straight up to R, on every hole of the series (LinuxCNC
  // repeats this move even when it has no length).
  // Then over the hole at the current Z — always a move, even of no length, as LinuxCNC's is
  // — and down to R unless already there.
  if (il < d.retractZ) rapid(p.x, p.y, d.retractZ, true);
  rapid(d.x, d.y, p.z, true);
  rapid(d.x, d.y, d.retractZ, false);
  if (d.cycle == DrillCycle::kPeck && d.peckMm > 0) {
    double depth = std::max(d.bottomZ, d.retractZ - d.peckMm);
    feed(depth);
    while (depth > d.bottomZ) {
      rapid(d.x, d.y, d.retractZ, false);
      rapid(d.x, d.y, depth + kPeckClearanceMm, false);
      depth = std::max(d.bottomZ, depth - d.peckMm);
      feed(depth);
    }
  } else {
    feed(d.bottomZ);
  }
  if (d.cycle == DrillCycle::kDwell) out.emplace_back(std::in_place_type<Dwell>, Dwell{d.dwellS});
  rapid(d.x, d.y, clear, false);
  return out;
}

double ArcSweep(const Point3& from, const Arc& a) {
  const PlaneCoords s = ToPlane(from, a.plane), e = ToPlane(a.to, a.plane), c = ToPlane(a.center, a.plane);
  const double a0 = std::atan2(s.v - c.v, s.u - c.u), a1 = std::atan2(e.v - c.v, e.u - c.u);
  constexpr double kTwoPi = 2 * std::numbers::pi;
  double d = a.clockwise ? a0 - a1 : a1 - a0;
  while (d <= 0) d += kTwoPi;  // start == end is a full circle
  while (d > kTwoPi) d -= kTwoPi;
  return d + kTwoPi * (a.turns > 1 ? a.turns - 1 : 0);
}

double ArcLength(const Point3& from, const Arc& a) {
  const PlaneCoords s = ToPlane(from, a.plane), e = ToPlane(a.to, a.plane), c = ToPlane(a.center, a.plane);
  const double r = std::hypot(s.u - c.u, s.v - c.v);
  return std::hypot(r * ArcSweep(from, a), e.w - s.w);
}

std::vector<Point3> ArcPoints(const Point3& from, const Arc& a, double sagittaMm, int maxChords) {
  const double sweep = ArcSweep(from, a);
  const PlaneCoords s = ToPlane(from, a.plane), c = ToPlane(a.center, a.plane);
  const double r = std::hypot(s.u - c.u, s.v - c.v);
  const double maxStep = r > sagittaMm ? 2 * std::acos(1 - sagittaMm / r) : sweep;
  const double want = std::ceil(sweep / std::max(maxStep, 1e-9));
  return ArcPointsN(from, a, std::clamp(static_cast<int>(std::min(want, 2e9)), 1, std::max(1, maxChords)));
}

std::vector<Point3> ArcPointsN(const Point3& from, const Arc& a, int n) {
  n = std::max(1, n);
  const double sweep = ArcSweep(from, a);
  const PlaneCoords s = ToPlane(from, a.plane), e = ToPlane(a.to, a.plane), c = ToPlane(a.center, a.plane);
  const double r = std::hypot(s.u - c.u, s.v - c.v);
  const double a0 = std::atan2(s.v - c.v, s.u - c.u);
  const double dir = a.clockwise ? -1 : 1;
  std::vector<Point3> out;
  out.reserve(static_cast<size_t>(n));
  for (int k = 1; k < n; ++k) {
    const double t = static_cast<double>(k) / n;
    const double ang = a0 + dir * sweep * t;
    out.push_back(FromPlane(c.u + r * std::cos(ang), c.v + r * std::sin(ang), s.w + (e.w - s.w) * t, a.plane));
  }
  out.push_back(a.to);
  return out;
}

void Toolpath::Add(Move m, int32_t line, int32_t op) {
  AddKeeping(std::move(m), line, op < 0 ? currentOp_ : op);
}

void Toolpath::AddKeeping(Move m, int32_t line, int32_t op) {
  if (line >= 0 || !lines_.empty()) {
    lines_.resize(moves_.size(), -1);
    lines_.push_back(line);
  }
  if (op >= 0 || !ops_.empty()) {
    ops_.resize(moves_.size(), -1);
    ops_.push_back(op);
  }
  moves_.push_back(std::move(m));
}

int32_t Toolpath::BeginOperation(std::string name) {
  operations_.push_back(std::move(name));
  currentOp_ = static_cast<int32_t>(operations_.size()) - 1;
  return currentOp_;
}

const std::string& Toolpath::OperationName(int32_t op) const {
  static const std::string kNone;
  return op >= 0 && static_cast<size_t>(op) < operations_.size() ? operations_[static_cast<size_t>(op)] : kNone;
}

std::vector<Point3> Toolpath::Positions() const {
  std::vector<Point3> out;
  out.reserve(moves_.size());
  Point3 p = start_;
  for (const Move& m : moves_) {
    p = EndOf(m, p);
    out.push_back(p);
  }
  return out;
}

ToolpathStats Toolpath::Stats(double rapidMmPerMin) const {
  ToolpathStats s;
  s.moves = static_cast<int64_t>(moves_.size());
  for (const Move& m : moves_) s.drills += std::holds_alternative<Drill>(m) ? 1 : 0;
  if (s.drills > 0) {
    ToolpathStats e = ExpandCycles().Stats(rapidMmPerMin);
    e.moves = s.moves;
    e.drills = s.drills;
    return e;
  }
  Point3 p = start_;
  for (const Move& m : moves_) {
    if (auto* r = std::get_if<Rapid>(&m)) {
      const double l = Distance(p, r->to);
      ++s.rapids;
      s.rapidLengthMm += l;
      if (rapidMmPerMin > 0) s.naiveTimeS += l / rapidMmPerMin * 60.0;
    } else if (auto* f = std::get_if<Feed>(&m)) {
      const double l = Distance(p, f->to);
      ++s.feeds;
      s.feedLengthMm += l;
      if (f->feedMmPerMin > 0) s.naiveTimeS += l / f->feedMmPerMin * 60.0;
    } else if (auto* a = std::get_if<Arc>(&m)) {
      const double l = ArcLength(p, *a);
      ++s.arcs;
      s.feedLengthMm += l;
      if (a->feedMmPerMin > 0) s.naiveTimeS += l / a->feedMmPerMin * 60.0;
    } else if (auto* d = std::get_if<Dwell>(&m)) {
      s.naiveTimeS += d->seconds;
    }
    p = EndOf(m, p);
  }
  return s;
}

void Toolpath::Append(const Toolpath& other) {
  const int32_t base = static_cast<int32_t>(operations_.size());
  operations_.insert(operations_.end(), other.operations_.begin(), other.operations_.end());
  if (other.currentOp_ >= 0) currentOp_ = base + other.currentOp_;
  // A move that commands some axes only leaves the others where the machine is: until `other`
  // commands an axis, that is this path's end, not `other`'s start.
  Point3 p = start_;
  for (const Move& m : moves_) p = EndOf(m, p);
  auto fill = [&p](Point3& to, uint8_t axes) {
    if (!(axes & kAxisX)) to.x = p.x;
    if (!(axes & kAxisY)) to.y = p.y;
    if (!(axes & kAxisZ)) to.z = p.z;
  };
  for (size_t k = 0; k < other.moves_.size(); ++k) {
    const int32_t op = other.operation(k);
    Move m = other.moves_[k];
    if (auto* r = std::get_if<Rapid>(&m)) fill(r->to, r->axes);
    if (auto* f = std::get_if<Feed>(&m)) fill(f->to, f->axes);
    p = EndOf(m, p);
    AddKeeping(std::move(m), other.line(k), op < 0 ? -1 : base + op);
  }
}

bool Toolpath::HasCycles() const {
  for (const Move& m : moves_)
    if (std::holds_alternative<Drill>(m)) return true;
  return false;
}

Toolpath Toolpath::ExpandCycles() const {
  Toolpath out(start_);
  out.operations_ = operations_;
  out.currentOp_ = currentOp_;
  Point3 p = start_;
  for (size_t k = 0; k < moves_.size(); ++k) {
    if (auto* d = std::get_if<Drill>(&moves_[k])) {
      for (Move& e : ExpandDrill(p, *d)) out.AddKeeping(std::move(e), line(k), operation(k));
    } else {
      out.AddKeeping(moves_[k], line(k), operation(k));
    }
    p = EndOf(moves_[k], p);
  }
  return out;
}

Toolpath Toolpath::Translated(const Point3& by) const {
  auto mv = [&](Point3 p) { return Point3{p.x + by.x, p.y + by.y, p.z + by.z}; };
  Toolpath out = *this;
  out.start_ = mv(start_);
  for (Move& m : out.moves_) {
    if (auto* r = std::get_if<Rapid>(&m)) r->to = mv(r->to);
    if (auto* f = std::get_if<Feed>(&m)) f->to = mv(f->to);
    if (auto* a = std::get_if<Arc>(&m)) {
      a->to = mv(a->to);
      a->center = mv(a->center);
    }
    if (auto* d = std::get_if<Drill>(&m)) {
      d->x += by.x, d->y += by.y, d->bottomZ += by.z, d->retractZ += by.z;
      if (!std::isnan(d->initialZ)) d->initialZ += by.z;
    }
  }
  return out;
}

}  // namespace toolpath
